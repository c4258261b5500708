"""Allocator kinds ``joint`` (the default, E6b) and ``blocks`` (the paper's eq. 96): a
weighted pseudo-inverse of the healthy columns with redistribution at the zero-speed bound.

Like PX4's ``ControlAllocationPseudoInverse``: a new fault report only marks the mix as out
of date (its version differs from the one the allocator saw); :func:`step` then recomputes
the (n x 6) matrix in compiled code, once (about 6 us), and the redistribution matrix of a
rotor only when that rotor's command first goes negative.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field

from .._numba import inline_kernel
from ..scenarios.stage_config import StageConfig
from .matrices import allocation_matrix_kernel


class JointConfig(StageConfig):
    """``[allocation] kind = "joint"`` (default): one weighted pseudo-inverse over the rows the mode keeps (E6b)."""

    kind: Literal["joint"] = "joint"
    redistribute: bool = Field(True, description="re-allocate when a rotor command falls below zero (E3, Case 4)")


class BlocksConfig(StageConfig):
    """``[allocation] kind = "blocks"``: the paper's separate blocks of eq. (96) (the paper option)."""

    kind: Literal["blocks"] = "blocks"
    weighting: Literal["exact", "printed"] = Field(
        "exact", description="E6: W B^T (B W^2 B^T)^-1 ('exact') or (34)/(99) as printed ('printed')")
    redistribute: bool = Field(True, description="re-allocate when a rotor command falls below zero")


class Params(NamedTuple):
    B: np.ndarray  # (4, n) per rpm^2
    Ixx: float  # kg m^2
    Iyy: float
    Izz: float
    joint: bool
    exact_weighting: bool
    redistribute: bool


class State(NamedTuple):
    A: np.ndarray  # (n, 6) u = A d for the report last seen
    A_minus: np.ndarray  # (n, n, 6) the same with rotor i taken out (filled on demand)
    have_minus: np.ndarray  # (n,) int64: 1 where A_minus[i] is up to date
    version_seen: np.ndarray  # (1,) int64: the report version A was computed for (-1 = none)
    d: np.ndarray  # (6,) virtual demand [F_z, N, v1, v2, zeta1, zeta2]
    n_updates: np.ndarray  # (1,) int64: how many times A was recomputed


def build(config, vehicle, dt, B) -> Params:
    Ixx, Iyy, Izz = (float(v) for v in vehicle.inertia_kgm2)
    joint = config.kind == "joint"
    exact = True if joint else config.weighting == "exact"
    return Params(B=np.ascontiguousarray(B, dtype=float), Ixx=Ixx, Iyy=Iyy, Izz=Izz, joint=joint, exact_weighting=exact,
                  redistribute=bool(config.redistribute))


def init_state(params: Params) -> State:
    n = params.B.shape[1]
    return State(A=np.zeros((n, 6)), A_minus=np.zeros((n, n, 6)), have_minus=np.zeros(n, np.int64),
                 version_seen=np.full(1, -1, np.int64), d=np.zeros(6), n_updates=np.zeros(1, np.int64))


@inline_kernel
def step(params, state, report, cout, u_max, u_out, clip_count):
    """u = A d, then bounds [0, u_max] (D5); returns the number of rotors at a bound.

    d = [F_z, N, L/Ixx + zeta1, M/Iyy + zeta2, zeta1, zeta2] from the controller's wrench
    and matched terms. With ``redistribute``, a rotor whose command falls below zero is set
    to zero and the demand is re-allocated over the other healthy rotors with A_minus[i]
    (one step of the cascaded generalised inverse): the rows the others can still make are
    met exactly and no thrust is lost to the clip. What still lies outside the bounds is
    clipped. Every rotor at a bound is counted in ``clip_count``. Rotors the report gives
    as failed (w = 0) take no command (not counted as a clip).
    """
    w_rep = report.w
    if report.version[0] != state.version_seen[0]:
        allocation_matrix_kernel(params.B, w_rep, report.mode[0], params.Ixx, params.Iyy, params.Izz, params.joint,
                                 params.exact_weighting, report.axis, state.A)
        state.have_minus[:] = 0
        state.version_seen[0] = report.version[0]
        state.n_updates[0] += 1
    d = state.d
    wr = cout.wrench
    z = cout.zeta
    d[0] = wr[0]
    d[1] = wr[3]
    d[2] = wr[1] / params.Ixx + z[0]
    d[3] = wr[2] / params.Iyy + z[1]
    d[4] = z[0]
    d[5] = z[1]
    A = state.A
    n = A.shape[0]
    worst = -1
    worst_val = -1e-9
    for i in range(n):
        s = 0.0
        for j in range(6):
            s += A[i, j] * d[j]
        u_out[i] = s
        if s < worst_val and w_rep[i] > 0.0:
            worst_val = s
            worst = i
    nclip = 0
    if params.redistribute and worst >= 0:
        if state.have_minus[worst] == 0:
            wi = w_rep.copy()  # once per rotor and report, not per step
            wi[worst] = 0.0
            allocation_matrix_kernel(params.B, wi, report.mode[0], params.Ixx, params.Iyy, params.Izz, params.joint,
                                     params.exact_weighting, report.axis, state.A_minus[worst])
            state.have_minus[worst] = 1
        Am = state.A_minus[worst]
        for i in range(n):
            s = 0.0
            for j in range(6):
                s += Am[i, j] * d[j]
            u_out[i] = s
        u_out[worst] = 0.0
        clip_count[worst] += 1
        nclip += 1
    for i in range(n):
        s = u_out[i]
        if w_rep[i] <= 0.0:
            u_out[i] = 0.0
            continue
        if s < 0.0:
            # exact zeros (failed rotors) are not clips; tiny negatives are round-off
            if s < -1e-9:
                clip_count[i] += 1
                nclip += 1
            s = 0.0
        elif s > u_max:
            clip_count[i] += 1
            nclip += 1
            s = u_max
        u_out[i] = s
    return nclip
