"""PX4's control allocator as an allocator stage (``allocation.kind = "seqdesat"``).

Learned from PX4-Autopilot (BSD-3), written anew:

* ``control_allocator/ActuatorEffectiveness/ActuatorEffectivenessRotors.cpp``: the
  effectiveness from geometry (here the B of :func:`octoftc.effectiveness_matrix`,
  passed to :func:`build`); failed motors' columns are zeroed;
* ``ControlAllocation/ControlAllocationPseudoInverse.cpp``: the mix M = E^+, recomputed
  only when the effectiveness changes (``_mix_update_needed``; here: when
  ``report.version`` differs from the version last seen), PX4's column normalisation
  (roll/pitch share sqrt(max |M_col|^2 / (n/2)), yaw max(M_N), thrust the mean |M_Fz|),
  kept from the healthy configuration when a motor fails (PX4 updates the scale only on
  a configuration change), and small entries (< 1e-3 normalised) set to zero;
* ``ControlAllocation/ControlAllocationSequentialDesaturation.cpp``, airmode 0
  (``mixAirmodeDisabled``): mix without yaw; desaturate along the thrust column (only
  ever reducing thrust); then along roll and pitch; then add yaw and desaturate along
  the yaw column with the upper bound raised by 15 % of the range; finally reduce thrust
  only, and clip;
* PX4 PR #28589 ("drop control axes that are not independently achievable"): after
  zeroing failed columns, the rows of E are taken in priority order thrust, roll,
  pitch, yaw, each normalised to unit length and orthogonalised (Gram-Schmidt) against
  the rows already kept; a row whose residual norm (the sine of its angle to their span)
  is below ``axis_drop_tol`` is dropped (its demand is ignored, its mix column is zero).
  The PR's text (public) gives the rule and the hexarotor case; its code was not
  available, so the tolerance and the order are ours (documented in docs/baselines.md).

Units: the allocator works in Omega^2 [rpm^2] with bounds [0, u_max]. The mix maps the
physical wrench (F_z [N], L, M, N [N m]) to Omega^2; the normalisation is scale free, so
the desaturation thresholds of PX4 (0.2 on the normalised column entries) carry over.

State.allocated (4,) holds B W_rep u of the last step (the wrench the rotors are asked
for, with the reported effectiveness): PX4's ``_control_allocated``.
State.n_recompute (1,) counts mix recomputations (one per report version seen).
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
from .matrices import PINV_RCOND, weighted_pinv_kernel

#: Wrench rows and PX4's axis priority for the Gram-Schmidt axis drop.
ROWS = ("F_z", "L", "M", "N")
PRIORITY_ORDER = (0, 1, 2, 3)


class Config(StageConfig):
    """``MC_AIRMODE`` (only 0 is implemented: PX4's default) and the axis-drop tolerance."""

    kind: Literal["seqdesat"] = "seqdesat"

    MC_AIRMODE: int = Field(0, ge=0, le=0)
    axis_drop_tol: float = Field(0.05, gt=0.0, lt=1.0)
    desat_min_entry: float = Field(0.2, ge=0.0)
    small_entry: float = Field(1e-3, ge=0.0)
    yaw_headroom: float = Field(0.15, ge=0.0)


class Params(NamedTuple):
    B: np.ndarray  # (4, n) per rpm^2
    scale: np.ndarray  # (4,) PX4 column normalisation of the healthy mix [1/N, 1/(N m)]
    axis_drop_tol: float
    desat_min_entry: float
    small_entry: float
    yaw_headroom: float


class State(NamedTuple):
    """The allocator's memory (each array owned by the kernel and updated in place)."""

    mix: np.ndarray  # (n, 4) normalised mix: u = mix @ (scale * wrench)
    allocated: np.ndarray  # (4,) N, N m: B W_rep u of the last step
    version_seen: np.ndarray  # (1,) int64: the report version the mix was made for (-1 = never)
    n_recompute: np.ndarray  # (1,) int64: mix recomputations
    kept: np.ndarray  # (4,) 1.0 = the axis is independently achievable (PX4 PR #28589)
    c: np.ndarray  # (4,) rpm^2: normalised demand, scale * wrench
    v: np.ndarray  # (n,) scratch: the mix column being desaturated along
    hi: np.ndarray  # (n,) rpm^2: per-rotor upper bound (0 for rotors reported failed)
    E: np.ndarray  # (4, n) scratch of the recomputation: B diag(w)
    Q: np.ndarray  # (4, n) scratch: the kept rows, orthonormalised
    Bk: np.ndarray  # (4, n) scratch: the kept rows of B
    idx: np.ndarray  # (4,) int64 scratch: which rows are kept


def _healthy_scale(B: np.ndarray) -> np.ndarray:
    M = np.linalg.pinv(B)  # (n, 4)
    n = B.shape[1]
    s = np.ones(4)
    s[1] = s[2] = math.sqrt(max(M[:, 1] @ M[:, 1], M[:, 2] @ M[:, 2]) / (n / 2.0))
    s[3] = float(np.max(M[:, 3]))
    s[0] = float(np.mean(np.abs(M[:, 0])))
    return s


def build(config: Config, vehicle, dt: float, B) -> Params:
    B = np.ascontiguousarray(np.asarray(B, dtype=float))
    if B.ndim != 2 or B.shape[0] != 4:
        raise ShapeError(f"B must have shape (4, n), got {B.shape}")
    return Params(B=B, scale=_healthy_scale(B), axis_drop_tol=float(config.axis_drop_tol),
                  desat_min_entry=float(config.desat_min_entry), small_entry=float(config.small_entry),
                  yaw_headroom=float(config.yaw_headroom))


def init_state(params: Params) -> State:
    n = params.B.shape[1]
    return State(mix=np.zeros((n, 4)), allocated=np.zeros(4), version_seen=np.full(1, -1, np.int64),
                 n_recompute=np.zeros(1, np.int64), kept=np.ones(4), c=np.zeros(4), v=np.zeros(n), hi=np.zeros(n),
                 E=np.zeros((4, n)), Q=np.zeros((4, n)), Bk=np.zeros((4, n)),
                 idx=np.zeros(4, np.int64))


@kernel
def update_mix(params, state, w):
    """Rebuild the mix for the effectiveness B diag(w): axis drop, pseudo-inverse, PX4
    normalisation with the healthy scale, small entries zeroed."""
    B = params.B
    n = B.shape[1]
    E = state.E
    Q = state.Q
    kept = state.kept
    nk = 0
    for r in range(4):
        # unit row, orthogonalised against the kept rows (modified Gram-Schmidt, twice)
        nrm = 0.0
        for j in range(n):
            E[r, j] = B[r, j] * w[j]
            nrm += E[r, j] * E[r, j]
        nrm = math.sqrt(nrm)
        kept[r] = 0.0
        if nrm <= 0.0:
            continue
        for j in range(n):
            Q[nk, j] = E[r, j] / nrm
        for _ in range(2):
            for k in range(nk):
                d = 0.0
                for j in range(n):
                    d += Q[nk, j] * Q[k, j]
                for j in range(n):
                    Q[nk, j] -= d * Q[k, j]
        res = 0.0
        for j in range(n):
            res += Q[nk, j] * Q[nk, j]
        res = math.sqrt(res)
        if res < params.axis_drop_tol:
            continue
        for j in range(n):
            Q[nk, j] /= res
        kept[r] = 1.0
        nk += 1
    # pseudo-inverse of the kept rows, M = (B_k W)^+ (full row rank by the rule): the allocation
    # kernel's weighted pseudo-inverse W B_k^T (B_k W^2 B_k^T)^+ (eq. 67)
    Bk = state.Bk
    idx = state.idx
    m = 0
    for r in range(4):
        if kept[r] > 0.0:
            idx[m] = r
            for j in range(n):
                Bk[m, j] = B[r, j]
            m += 1
    mix = state.mix
    for j in range(n):
        for r in range(4):
            mix[j, r] = 0.0
    if m > 0:  # with every axis dropped (no healthy rotor) the mix stays zero
        M = weighted_pinv_kernel(Bk[:m], w, True, PINV_RCOND)
        for j in range(n):
            for a in range(m):
                # normalised mix column idx[a]: the physical column divided by the scale
                val = M[j, a] / params.scale[idx[a]]
                mix[j, idx[a]] = val if abs(val) >= params.small_entry else 0.0
    state.n_recompute[0] += 1


@kernel
def _gain(vec, u, lo, hi, min_entry):
    """PX4 computeDesaturationGain: k_min + k_max over the actuators outside [lo, hi]."""
    kmin = 0.0
    kmax = 0.0
    for i in range(u.shape[0]):
        if abs(vec[i]) < min_entry:
            continue
        if u[i] < lo:
            k = (lo - u[i]) / vec[i]
            kmin = min(kmin, k)
            kmax = max(kmax, k)
        if u[i] > hi[i]:
            k = (hi[i] - u[i]) / vec[i]
            kmin = min(kmin, k)
            kmax = max(kmax, k)
    return kmin + kmax


@kernel
def _desaturate(mix, col, u, lo, hi, min_entry, increase_only, v):
    """PX4 desaturateActuators along mix column ``col`` (in units of u)."""
    n = u.shape[0]
    for i in range(n):
        v[i] = mix[i, col]
    k = _gain(v, u, lo, hi, min_entry)
    if increase_only and k < 0.0:
        return
    for i in range(n):
        u[i] += k * v[i]
    k = 0.5 * _gain(v, u, lo, hi, min_entry)
    for i in range(n):
        u[i] += k * v[i]


@kernel
def step(params, state, report, cout, u_max, u_out, clip_count):
    """u = PX4 airmode-0 allocation of cout.wrench; returns the number of rotors whose
    command lay outside [0, u_max] before desaturation (each counted in clip_count)."""
    if report.version[0] != state.version_seen[0]:
        update_mix(params, state, report.w)
        state.version_seen[0] = report.version[0]
    B = params.B
    n = B.shape[1]
    mix = state.mix
    c = state.c
    # normalised demand: c = scale * wrench (PX4's normalised thrust/torque set-points)
    for r in range(4):
        c[r] = params.scale[r] * cout.wrench[r]
    # c carries units of rpm^2 and the normalised mix is dimensionless (entries O(1)), so
    # PX4's gain arithmetic and its 0.2 entry threshold apply unchanged
    hi = state.hi  # per-rotor upper bound (0 for rotors reported failed)
    for i in range(n):
        hi[i] = u_max if report.w[i] > 0.0 else 0.0
    v = state.v
    for i in range(n):
        u_out[i] = mix[i, 0] * c[0] + mix[i, 1] * c[1] + mix[i, 2] * c[2]
    nclip = 0
    for i in range(n):
        s = u_out[i] + mix[i, 3] * c[3]
        if report.w[i] > 0.0 and (s < -1e-9 * abs(c[0]) or s > u_max):
            nclip += 1
            clip_count[i] += 1
    if nclip == 0:
        # fast path: nothing outside the bounds, so every desaturation gain below is zero
        # and PX4's result is the linear mix
        for i in range(n):
            u_out[i] += mix[i, 3] * c[3]
            if report.w[i] <= 0.0 or u_out[i] < 0.0:
                u_out[i] = 0.0
        allocated_wrench(B, report.w, u_out, state.allocated)
        return 0
    _desaturate(mix, 0, u_out, 0.0, hi, params.desat_min_entry, True, v)
    _desaturate(mix, 1, u_out, 0.0, hi, params.desat_min_entry, False, v)
    _desaturate(mix, 2, u_out, 0.0, hi, params.desat_min_entry, False, v)
    for i in range(n):
        u_out[i] += mix[i, 3] * c[3]
    if math.isfinite(u_max):
        for i in range(n):
            hi[i] = u_max * (1.0 + params.yaw_headroom) if report.w[i] > 0.0 else 0.0
    _desaturate(mix, 3, u_out, 0.0, hi, params.desat_min_entry, False, v)
    for i in range(n):
        hi[i] = u_max if report.w[i] > 0.0 else 0.0
    _desaturate(mix, 0, u_out, 0.0, hi, params.desat_min_entry, True, v)
    for i in range(n):
        if report.w[i] <= 0.0:
            u_out[i] = 0.0
        elif u_out[i] < 0.0:
            u_out[i] = 0.0
        elif u_out[i] > u_max:
            u_out[i] = u_max
    allocated_wrench(B, report.w, u_out, state.allocated)
    return nclip
