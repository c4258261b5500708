"""``thrust-balance``: the heuristic baseline of ArduPilot, plus a PX4-style telemetry check.

Inputs used: the rotor commands only (``u_cmd`` = ``meas.u_last``), and the rotor-speed
telemetry ``meas.rotor_rpm`` where it is finite. Not the measured state.

1. ArduPilot ``AP_MotorsMatrix::check_for_failed_motor`` (read in ArduPilot master): each
   motor's thrust output is low-pass filtered with ``alpha = dt / (dt + tau)``, tau = 0.5 s;
   ``balance = n * max_i(out_f,i) / sum_i(out_f,i)``; on frames with >= 6 motors the thrust is
   declared unbalanced when balance >= 1.5 and balanced again when balance <= 1.25; the motor
   with the highest filtered output (frozen while unbalanced) is the lost one. Here the thrust
   output is the command Omega^2 (proportional to thrust). While unbalanced the raw estimate is
   0 for that motor (the heuristic says nothing about partial losses), else 1.
2. PX4 ``FailureDetector`` motor check (ESC telemetry against the command, latched after a
   timeout): with telemetry, the ratio (rpm^2 / command) of each rotor is low-pass filtered
   (``tau_telemetry_s``); the raw estimate of that rotor is min(ratio, heuristic). A ``motor``
   fault (rotor slows) shows here; a ``propeller`` fault (rotor keeps its speed) does not.
   The command is delayed by ``telemetry_delay_s`` before the comparison, to align it with the
   telemetry. The decision layer's dwell is the timeout and its latch the PX4 latch.
"""

from __future__ import annotations

from ..scenarios.stage_config import StageConfig

import math
from typing import NamedTuple

import numpy as np
from pydantic import ConfigDict, Field

from .._numba import kernel
from .decision import (DecisionConfig, DecisionParams, DecisionState, build_decision, decide, init_decision)

KIND = "thrust-balance"


class Config(StageConfig):
    """``[fdi]`` table of ``kind = "thrust-balance"``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: str = Field("thrust-balance", pattern="^thrust-balance$")
    tau_s: float = Field(0.5, gt=0.0, le=10.0, allow_inf_nan=False, description="output filter [s] (ArduPilot: 0.5)")
    balance_on: float = Field(1.5, gt=1.0, le=100.0, allow_inf_nan=False, description="unbalanced at or above")
    balance_off: float = Field(1.25, gt=1.0, le=100.0, allow_inf_nan=False, description="balanced again at or below")
    min_motors: int = Field(6, ge=1, le=64, description="the check runs only with at least this many motors")
    tau_telemetry_s: float = Field(0.01, gt=0.0, le=10.0, allow_inf_nan=False,
                                   description="filter of the telemetry ratio (rpm^2 / command) [s]")
    telemetry_delay_s: float = Field(0.002, ge=0.0, le=0.5, allow_inf_nan=False,
                                     description="the command is delayed by this before comparing with telemetry [s]")
    decision: DecisionConfig = DecisionConfig(w_on=0.9, w_off=0.95, w_total=0.25, dwell_on_s=0.1, dwell_total_s=0.1)


class Params(NamedTuple):
    alpha: float
    alpha_tel: float
    balance_on: float
    balance_off: float
    min_motors: int
    n_delay: int
    n: int  # rotors
    dec: DecisionParams


class State(NamedTuple):
    out_f: np.ndarray  # (n,) filtered outputs
    ratio: np.ndarray  # (n,) filtered telemetry ratio
    ubuf: np.ndarray  # (n_delay + 1, n) command ring buffer
    k: np.ndarray  # (1,) int64 step counter
    balanced: np.ndarray  # (1,) int64 (1 = balanced)
    lost: np.ndarray  # (1,) int64 motor lost index
    w: np.ndarray  # (n,) raw estimate
    stat: np.ndarray  # (2,) [balance, min ratio]
    dec: DecisionState


def build(config: Config, vehicle, dt: float, B) -> Params:
    return Params(alpha=dt / (dt + config.tau_s), alpha_tel=dt / (dt + config.tau_telemetry_s),
                  balance_on=config.balance_on, balance_off=config.balance_off, min_motors=config.min_motors,
                  n_delay=int(round(config.telemetry_delay_s / dt)), n=int(vehicle.n_rotors),
                  dec=build_decision(config.decision, dt))


def init_state(params: Params) -> State:
    n = params.n
    return State(out_f=np.zeros(n), ratio=np.ones(n), ubuf=np.zeros((params.n_delay + 1, n)), k=np.zeros(1, np.int64),
                 balanced=np.ones(1, np.int64), lost=np.zeros(1, np.int64), w=np.ones(n), stat=np.array([1.0, 1.0]),
                 dec=init_decision(params.dec, n))


@kernel
def step(params, state, t, dt, meas, u_cmd, report):
    """One FDI step (contract of :mod:`octoftc.sim.contracts`)."""
    n = u_cmd.shape[0]
    k = state.k[0]
    if k == 0:
        for i in range(n):
            state.out_f[i] = u_cmd[i]
    a = params.alpha
    hi = 0.0
    tot = 0.0
    imax = 0
    for i in range(n):
        state.out_f[i] += a * (u_cmd[i] - state.out_f[i])
        tot += state.out_f[i]
        if state.out_f[i] > hi:
            hi = state.out_f[i]
            imax = i
    if state.balanced[0] == 1:
        state.lost[0] = imax
    bal = hi * n / tot if tot > 0.0 else 1.0
    if n >= params.min_motors and bal >= params.balance_on and state.balanced[0] == 1:
        state.balanced[0] = 0
    if bal <= params.balance_off and state.balanced[0] == 0:
        state.balanced[0] = 1
    # telemetry: ratio against the delayed command
    H = state.ubuf.shape[0]
    slot = k % H
    for i in range(n):
        state.ubuf[slot, i] = u_cmd[i]
    old = (k + 1) % H if k + 1 >= H else 0
    rmin = 1.0
    for i in range(n):
        rpm = meas.rotor_rpm[i]
        uc = state.ubuf[old, i]
        if math.isfinite(rpm) and uc > 0.0:
            r = min(1.5, rpm * rpm / uc)
            state.ratio[i] += params.alpha_tel * (r - state.ratio[i])
        rmin = min(rmin, state.ratio[i])
    state.k[0] = k + 1
    for i in range(n):
        wb = 0.0 if (state.balanced[0] == 0 and i == state.lost[0]) else 1.0
        state.w[i] = min(wb, min(1.0, max(0.0, state.ratio[i])))
    state.stat[0] = bal
    state.stat[1] = rmin
    decide(params.dec, state.dec, state.w, t, report)
