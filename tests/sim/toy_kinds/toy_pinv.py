"""Allocator kind ``toy-pinv``: a throwaway damped weighted pseudo-inverse, registered only by
tests/sim/test_throwaway_kind.py.

u = W B^T (B W B^T + eps I)^-1 (F_z, L, M, N), W = diag(reported w), eps = ``damping`` x trace / 4;
then each command within [0, Omega_max^2]. The mix is recomputed when the report's version
changes; the mode and the kept axis are ignored (the damping keeps a rank-deficient mix finite).
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field

from octoftc._numba import inline_kernel, kernel
from octoftc.scenarios.stage_config import Pos, StageConfig


class Config(StageConfig):
    """``[allocation] kind = "toy-pinv"``: damped weighted pseudo-inverse (a test's throwaway kind)."""

    kind: Literal["toy-pinv"] = "toy-pinv"
    damping: Pos = Field(1e-9, lt=1.0, description="Tikhonov damping, relative to trace(B W B^T) / 4")


class Params(NamedTuple):
    B: np.ndarray  # (4, n) per rpm^2
    damping: float


class State(NamedTuple):
    A: np.ndarray  # (n, 4) u = A wrench, for the report last seen
    version_seen: np.ndarray  # (1,) int64 (-1 = none)


def build(config: Config, vehicle, dt, B) -> Params:
    return Params(np.ascontiguousarray(B, dtype=float), float(config.damping))


def init_state(params: Params) -> State:
    return State(np.zeros((params.B.shape[1], 4)), np.full(1, -1, np.int64))


@kernel
def mix(B, w, damping, A):
    """A = W B^T (B W B^T + eps I)^-1 (module docstring), in place."""
    BW = B * w.reshape(1, -1)
    M = BW @ B.T
    eps = damping * np.trace(M) / 4.0
    for i in range(4):
        M[i, i] += eps
    A[:, :] = BW.T @ np.linalg.inv(M)


@inline_kernel
def step(params, state, report, cout, u_max, u_out, clip_count):
    """u = A wrench within [0, u_max]; returns the number of rotors at a bound (failed ones excepted)."""
    if report.version[0] != state.version_seen[0]:
        mix(params.B, report.w, params.damping, state.A)
        state.version_seen[0] = report.version[0]
    A = state.A
    wr = cout.wrench
    nclip = 0
    for i in range(A.shape[0]):
        if report.w[i] <= 0.0:
            u_out[i] = 0.0
            continue
        s = A[i, 0] * wr[0] + A[i, 1] * wr[1] + A[i, 2] * wr[2] + A[i, 3] * wr[3]
        if s < 0.0:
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
