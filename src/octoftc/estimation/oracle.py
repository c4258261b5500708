"""FDI kind ``oracle``: the true fault schedule, reported after ``delay_s`` (the paper's
assumption, D7), optionally with a wrong value (``reported_effectiveness``).

It reads the true fault events (it is the oracle) and nothing of the flight. A ramped
(degrading) fault is reported as it ramps, each time the value has moved by
``quantum`` or reached its final value, so the allocator re-mixes a bounded number of times.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field

from .._numba import inline_kernel
from ..scenarios.stage_config import StageConfig

_Unit = Field(ge=0.0, le=1.0)

#: Hook: this kind is told the truth; the engine passes the run's true fault record to ``build``
#: (``faults=``). The only stage besides the plant's actuators that reads it.
READS_FAULTS = True


class Config(StageConfig):
    """``[fdi] kind = "oracle"`` (default): told the truth, ``delay_s`` late."""

    kind: Literal["oracle"] = "oracle"
    delay_s: float = Field(0.0, ge=0.0, allow_inf_nan=False,
                           description="the report follows the true fault after this delay [s]")
    reported_effectiveness: list[float] | None = Field(
        None, description="effectiveness reported after detection, one per rotor in [0, 1]; None = the true value")
    quantum: float = Field(0.01, gt=0.0, le=1.0, allow_inf_nan=False,
                           description="a ramping fault is re-reported each time it moved by this much")


class Params(NamedTuple):
    t_report: np.ndarray  # (n,) s: onset + delay per rotor (inf = never)
    ramp_s: np.ndarray  # (n,) s
    w_final: np.ndarray  # (n,) reported value once the fault has developed
    quantum: float


class State(NamedTuple):
    w: np.ndarray  # (n,) scratch


def build(config: Config, vehicle, dt, B, faults=None) -> Params:
    """``faults``: the run's true fault record (:class:`octoftc.sim.loop.FaultParams`)."""
    from ..errors import ConfigError

    n = vehicle.n_rotors
    onset = np.asarray(faults.onset_s, dtype=float)
    w_final = np.asarray(faults.w_final, dtype=float).copy()
    if config.reported_effectiveness is not None:
        rep = np.asarray(config.reported_effectiveness, dtype=float)
        if rep.shape != (n,) or np.any(~np.isfinite(rep) | (rep < 0) | (rep > 1)):
            raise ConfigError(f"field 'fdi.reported_effectiveness' = {config.reported_effectiveness!r}: must list {n} "
                              "values in [0, 1] (one per rotor)", field="fdi.reported_effectiveness",
                              value=config.reported_effectiveness)
        # a wrong report takes effect where the truth has a fault, and for every rotor
        # whose reported value differs from the truth (a false report) at the first onset
        first = float(onset[np.isfinite(onset)].min()) if np.any(np.isfinite(onset)) else 0.0
        onset = np.where(np.isfinite(onset) | (rep != 1.0), np.where(np.isfinite(onset), onset, first), np.inf)
        w_final = rep
    return Params(t_report=onset + config.delay_s, ramp_s=np.asarray(faults.ramp_s, dtype=float), w_final=w_final,
                  quantum=float(config.quantum))


def init_state(params: Params) -> State:
    return State(np.ones(params.w_final.shape[0]))


@inline_kernel
def step(params, state, t, dt, meas, u_cmd, report):
    """Report the true schedule shifted by the delay; bump the version on a change."""
    n = params.w_final.shape[0]
    changed = False
    for i in range(n):
        wf = params.w_final[i]
        wv = 1.0
        t0 = params.t_report[i]
        if t >= t0:
            r = params.ramp_s[i]
            if r > 0.0 and t < t0 + r:
                wv = 1.0 + (wf - 1.0) * (t - t0) / r
            else:
                wv = wf
        if wv != report.w[i] and (abs(wv - report.w[i]) >= params.quantum or wv == wf):
            changed = True
        state.w[i] = wv
    if changed:
        for i in range(n):
            report.w[i] = state.w[i]
            report.w_hat[i] = state.w[i]
        report.version[0] += 1
