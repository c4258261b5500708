"""Weighted-least-squares allocation (``allocation.kind = "wls"``), Paparazzi style.

Learned from Paparazzi (GPL; ``sw/airborne/firmwares/rotorcraft/stabilization/wls/
wls_alloc.c``, after Härkegård, "Efficient active set algorithms for solving constrained
least squares problems in aircraft control allocation", CDC 2002), written anew:

    min_u  || W_u (x - x_p) ||^2 + gamma || W_v (G x - nu) ||^2     s.t.  lo <= x <= hi

with x = u / u_ref (normalised Omega^2, u_ref = :func:`octoftc.control.px4.rotor_max_sq`),
G = D B W_rep u_ref the effectiveness in accelerations (D = diag(1/m, 1/Ixx, 1/Iyy,
1/Izz): rows vertical specific force [m/s^2] and p-, q-, r-dot [rad/s^2], as Paparazzi's
G1), nu = D wrench, bounds lo = 0 and hi = u_max / u_ref (0 for rotors reported failed),
x_p = 0 (minimum-effort tie break). The priorities W_v = ``priorities`` (thrust, roll,
pitch, yaw) times ``cout.priority`` default to Paparazzi's (100, 1000, 1000, 1): roll and
pitch before thrust before yaw, so yaw is shed first.

Solver: the unconstrained minimiser x* = K nu (K computed with the effectiveness, once per
report version) is tried first; if it lies within the bounds it is the optimum (the
problem is convex). Otherwise the primal active-set method runs from the projection of
x*, each least-squares sub-problem solved by Householder QR on the free columns.

State.allocated (4,) holds B W_rep u of the last step; State.n_recompute (1,) counts the
recomputations of G and K (one per report version seen); State.iters (1,) the active-set
iterations of the last step.
"""

from __future__ import annotations

from ..scenarios.stage_config import StageConfig

import math
from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field

from .._numba import kernel
from ..errors import ShapeError
from ..plant.dynamics import allocated_wrench


class Config(StageConfig):

    kind: Literal["wls"] = "wls"

    priorities: tuple[float, float, float, float] = (100.0, 1000.0, 1000.0, 1.0)
    gamma: float = Field(1e6, gt=0.0)
    W_u: float = Field(1.0, gt=0.0)
    max_iter: int = Field(100, ge=1)
    thrust_to_weight: float = Field(2.0, gt=1.0)


class Params(NamedTuple):
    B: np.ndarray  # (4, n) per rpm^2
    D: np.ndarray  # (4,) (1/m, 1/Ixx, 1/Iyy, 1/Izz) [1/kg, 1/(kg m^2)]
    wv: np.ndarray  # (4,) the priorities W_v (thrust, roll, pitch, yaw)
    u_ref: float  # rpm^2
    sqrt_gamma: float
    W_u: float
    max_iter: int


class State(NamedTuple):
    """The allocator's memory (each array owned by the kernel and updated in place)."""

    G: np.ndarray  # (4, n): accelerations per normalised rotor, D B W_rep u_ref
    Kt: np.ndarray  # (4, n): K^T, the unconstrained map
    A: np.ndarray  # (4 + n, n): the least-squares matrix [sqrt(gamma) W_v G; W_u I]
    R: np.ndarray  # (4 + n, n): the QR work array
    b: np.ndarray  # (4 + n,) right-hand side
    d: np.ndarray  # (4 + n,) residual / work vector
    x: np.ndarray  # (n,) the normalised solution (warm start)
    p: np.ndarray  # (n,) the step of the active-set iteration
    hi: np.ndarray  # (n,) upper bounds (0 for rotors reported failed)
    nu: np.ndarray  # (4,) the demand in accelerations, D wrench
    ws: np.ndarray  # (n,) int64 working set: -1 lower, +1 upper, 0 free
    free: np.ndarray  # (n,) int64 list of the free rotors
    version_seen: np.ndarray  # (1,) int64: the report version G and K were made for (-1 = never)
    n_recompute: np.ndarray  # (1,) int64: recomputations of G and K
    iters: np.ndarray  # (1,) int64: active-set iterations of the last step
    allocated: np.ndarray  # (4,) N, N m: B W_rep u of the last step


def build(config: Config, vehicle, dt: float, B) -> Params:
    from ..control.px4 import rotor_max_sq

    B = np.ascontiguousarray(np.asarray(B, dtype=float))
    if B.ndim != 2 or B.shape[0] != 4:
        raise ShapeError(f"B must have shape (4, n), got {B.shape}")
    I = vehicle.inertia_kgm2
    D = np.array([1.0 / vehicle.mass_kg, 1.0 / I[0], 1.0 / I[1], 1.0 / I[2]])
    return Params(B=B, D=D, wv=np.ascontiguousarray(np.asarray(config.priorities, float)),
                  u_ref=rotor_max_sq(vehicle, config.thrust_to_weight), sqrt_gamma=math.sqrt(config.gamma),
                  W_u=float(config.W_u), max_iter=int(config.max_iter))


def init_state(params: Params) -> State:
    n = params.B.shape[1]
    i1 = lambda v: np.full(1, v, np.int64)  # noqa: E731
    return State(G=np.zeros((4, n)), Kt=np.zeros((4, n)), A=np.zeros((4 + n, n)), R=np.zeros((4 + n, n)),
                 b=np.zeros(4 + n), d=np.zeros(4 + n), x=np.zeros(n), p=np.zeros(n), hi=np.zeros(n), nu=np.zeros(4),
                 ws=np.zeros(n, np.int64), free=np.zeros(n, np.int64), version_seen=i1(-1), n_recompute=i1(0),
                 iters=i1(0), allocated=np.zeros(4))


@kernel
def _ls_free(A, rhs, free, nf, R, d, p):
    """p[free] = argmin ||A[:, free] p - rhs|| by Householder QR (p elsewhere untouched)."""
    m = A.shape[0]
    for c in range(nf):
        for r in range(m):
            R[r, c] = A[r, free[c]]
    for r in range(m):
        d[r] = rhs[r]
    for c in range(nf):
        nrm = 0.0
        for r in range(c, m):
            nrm += R[r, c] * R[r, c]
        nrm = math.sqrt(nrm)
        if nrm == 0.0:
            continue
        alpha = -nrm if R[c, c] >= 0.0 else nrm
        # v = x - alpha e1 stored in R[c:, c]
        R[c, c] -= alpha
        vn = 0.0
        for r in range(c, m):
            vn += R[r, c] * R[r, c]
        if vn > 0.0:
            for k in range(c + 1, nf):
                s = 0.0
                for r in range(c, m):
                    s += R[r, c] * R[r, k]
                f = 2.0 * s / vn
                for r in range(c, m):
                    R[r, k] -= f * R[r, c]
            s = 0.0
            for r in range(c, m):
                s += R[r, c] * d[r]
            f = 2.0 * s / vn
            for r in range(c, m):
                d[r] -= f * R[r, c]
        R[c, c] = alpha  # diagonal of the triangular factor (below-diagonal entries unused)
    for c in range(nf - 1, -1, -1):
        s = d[c]
        for k in range(c + 1, nf):
            s -= R[c, k] * p[free[k]]
        p[free[c]] = s / R[c, c]


@kernel
def _fill_A(params, state, wv):
    """A = [sqrt(gamma) W_v G; W_u I]."""
    n = params.B.shape[1]
    A = state.A
    G = state.G
    for r in range(4):
        for j in range(n):
            A[r, j] = params.sqrt_gamma * wv[r] * G[r, j]
    for i in range(n):
        for j in range(n):
            A[4 + i, j] = params.W_u if i == j else 0.0


@kernel
def update_effectiveness(params, state, w):
    """G = D B W_rep u_ref and the unconstrained map K (n x 4) for W_v = priorities."""
    n = params.B.shape[1]
    G = state.G
    Kt = state.Kt
    D = params.D
    wv = params.wv
    for r in range(4):
        for j in range(n):
            G[r, j] = D[r] * params.B[r, j] * w[j] * params.u_ref
    _fill_A(params, state, wv)
    free = state.free
    for j in range(n):
        free[j] = j
    b = state.b
    p = state.p
    for k in range(4):
        for r in range(4 + n):
            b[r] = 0.0
        b[k] = params.sqrt_gamma * wv[k]
        _ls_free(state.A, b, free, n, state.R, state.d, p)
        for j in range(n):
            Kt[k, j] = p[j]
    state.n_recompute[0] += 1


@kernel
def step(params, state, report, cout, u_max, u_out, clip_count):
    """u = u_ref * WLS(cout.wrench); returns the number of healthy rotors at a bound whose
    unconstrained optimum lay outside it (each counted in clip_count)."""
    n = params.B.shape[1]
    if report.version[0] != state.version_seen[0]:
        update_effectiveness(params, state, report.w)
        state.version_seen[0] = report.version[0]
    D = params.D
    wvb = params.wv
    G = state.G
    Kt = state.Kt
    nu = state.nu
    for r in range(4):
        nu[r] = D[r] * cout.wrench[r]
    hi = state.hi
    for i in range(n):
        hi[i] = u_max / params.u_ref if report.w[i] > 0.0 else 0.0
    x = state.x
    same_w = True
    for r in range(4):
        if cout.priority[r] != 1.0:
            same_w = False
    # fast path: the unconstrained optimum with the base weights
    feasible = same_w
    if same_w:
        for i in range(n):
            s = Kt[0, i] * nu[0] + Kt[1, i] * nu[1] + Kt[2, i] * nu[2] + Kt[3, i] * nu[3]
            x[i] = s
            if report.w[i] <= 0.0:
                x[i] = 0.0
            elif s < 0.0 or s > hi[i]:
                feasible = False
    nclip = 0
    state.iters[0] = 0
    if not feasible:
        A = state.A
        b = state.b
        for r in range(4):
            wr = params.sqrt_gamma * wvb[r] * cout.priority[r]
            for j in range(n):
                A[r, j] = wr * G[r, j]
            b[r] = wr * nu[r]
        for i in range(n):
            b[4 + i] = 0.0
            for j in range(n):
                A[4 + i, j] = params.W_u if i == j else 0.0
        ws = state.ws
        free = state.free
        if not same_w:
            for i in range(n):
                x[i] = 0.0
        for i in range(n):
            if x[i] <= 0.0:
                x[i] = 0.0
                ws[i] = -1
            elif x[i] >= hi[i]:
                x[i] = hi[i]
                ws[i] = 1
            else:
                ws[i] = 0
            if hi[i] <= 0.0:
                x[i] = 0.0
                ws[i] = -1
        p = state.p
        d = state.d
        m = 4 + n
        it = 0
        while it < params.max_iter:
            it += 1
            # residual rhs = b - A x
            for r in range(m):
                s = b[r]
                for j in range(n):
                    s -= A[r, j] * x[j]
                d[r] = s
            nf = 0
            for i in range(n):
                p[i] = 0.0
                if ws[i] == 0:
                    free[nf] = i
                    nf += 1
            _ls_free(A, d, free, nf, state.R, d, p)  # d is rhs and work vector
            # feasibility of x + p
            alpha = 1.0
            block = -1
            bside = 0
            for c in range(nf):
                i = free[c]
                xi = x[i] + p[i]
                if xi < 0.0 and p[i] < 0.0:
                    a = -x[i] / p[i]
                    if a < alpha:
                        alpha = a
                        block = i
                        bside = -1
                elif xi > hi[i] and p[i] > 0.0:
                    a = (hi[i] - x[i]) / p[i]
                    if a < alpha:
                        alpha = a
                        block = i
                        bside = 1
            for c in range(nf):
                i = free[c]
                x[i] += alpha * p[i]
            if block >= 0:
                x[block] = 0.0 if bside < 0 else hi[block]
                ws[block] = bside
                continue
            # optimal on this working set: multipliers from the gradient A^T (A x - b)
            for r in range(m):
                s = -b[r]
                for j in range(n):
                    s += A[r, j] * x[j]
                d[r] = s
            worst = -1
            worst_mu = -1e-12
            for i in range(n):
                if ws[i] == 0 or hi[i] <= 0.0:
                    continue
                g = 0.0
                for r in range(m):
                    g += A[r, i] * d[r]
                mu = g if ws[i] < 0 else -g
                if mu < worst_mu:
                    worst_mu = mu
                    worst = i
            if worst < 0:
                break
            ws[worst] = 0
        state.iters[0] = it
        for i in range(n):
            if report.w[i] > 0.0 and ws[i] != 0:
                nclip += 1
                clip_count[i] += 1
    for i in range(n):
        v = x[i] * params.u_ref
        if report.w[i] <= 0.0 or v < 0.0:
            v = 0.0
        elif v > u_max:
            v = u_max
        u_out[i] = v
    allocated_wrench(params.B, report.w, u_out, state.allocated)
    return nclip
