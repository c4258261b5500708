"""The one decision layer of every FDI detector: raw estimate w_hat in, reported w out.

Every detector (``kalman``, ``smo``, ``thrust-balance``) produces a raw effectiveness
estimate ``w_hat`` (n,) in [0, 1] and, optionally, a per-rotor isolation score. This module
turns them into the report the allocator reads (``report.w``), per rotor, with one state
machine::

    HEALTHY --(w_hat < w_on, score >= score_on, for dwell_on_s)--> PARTIAL  (report w_hat, quantised)
    HEALTHY/PARTIAL --(w_hat < w_total for dwell_total_s)-------> TOTAL    (report 0, latched)
    HEALTHY/PARTIAL --(the detector asserts a total loss)--------> TOTAL    (at once, latched)
    PARTIAL --(w_hat > w_off for dwell_off_s)--------------------> HEALTHY  (report 1)

* thresholds with hysteresis: ``w_on < w_off`` (enter below w_on, leave above w_off);
* persistence: a condition must hold for ``dwell_*_s`` without interruption (a counter in
  steps; any step that breaks it resets the counter);
* latching: a total loss is never revoked (``latch_total = True``), so a rotor that the
  allocator then switches off (and that no longer shows in the motion) stays reported failed;
* quantisation of partial losses: on entering PARTIAL the report is w_hat rounded to
  ``quantum``; afterwards it is updated only when w_hat has *settled* (it stays within
  ``quantum`` of its own running mean over ``settle_s``) and differs from the report by more
  than ``quantum``.
  The allocator's matrix is therefore recomputed a few times per fault, not every step;
* healthy set: rotors whose report is > 0. The loop computes mode and axis from it (D8/D9)
  whenever ``report.version`` changes; this layer writes ``report.w``, ``report.w_hat`` and
  bumps ``report.version[0]``; it never touches ``report.mode`` / ``report.axis``.

A detector with its own confirmed test for a total loss (``kalman``'s single-step test on the
unfiltered residual) asserts it by setting ``ds.total_now[i] = 1`` before :func:`decide`: the
rotor goes to TOTAL in that step, without the w_hat dwell (the test has its own persistence);
the layer clears the flag.

The score gate (``score_on``) lets a detector say "this rotor is the one that explains the
residual" (e.g. the Kalman detector's single-rotor likelihood ratio); with ``score_on = 0``
the gate is open and only w_hat decides.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from .._numba import inline_kernel

HEALTHY, PARTIAL, TOTAL = 0, 1, 2


class DecisionConfig(BaseModel):
    """Thresholds of the decision layer (a sub-table ``[fdi.decision]`` of every detector)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    w_on: float = Field(0.9, gt=0.0, lt=1.0, allow_inf_nan=False,
                        description="a rotor is reported faulty when w_hat stays below this")
    w_off: float = Field(0.95, gt=0.0, le=1.0, allow_inf_nan=False,
                         description="a partial fault is cleared when w_hat stays above this (> w_on)")
    w_total: float = Field(0.25, ge=0.0, lt=1.0, allow_inf_nan=False,
                           description="below this for dwell_total_s the rotor is reported lost (0), latched")
    dwell_on_s: float = Field(0.01, ge=0.0, le=5.0, allow_inf_nan=False, description="persistence to enter [s]")
    dwell_total_s: float = Field(0.01, ge=0.0, le=5.0, allow_inf_nan=False,
                                 description="persistence to declare a total loss [s]")
    dwell_off_s: float = Field(0.3, ge=0.0, le=30.0, allow_inf_nan=False, description="persistence to clear [s]")
    quantum: float = Field(0.02, gt=0.0, le=0.5, allow_inf_nan=False,
                           description="partial losses are reported on this grid and updated by more than it")
    settle_s: float = Field(0.1, ge=0.0, le=5.0, allow_inf_nan=False,
                            description="w_hat must move less than quantum over this window to update the report")
    latch_total: bool = Field(True, description="a total loss is never cleared")
    score_on: float = Field(0.0, ge=0.0, le=1e9, allow_inf_nan=False,
                            description="detector score needed to enter a fault (0 = no gate)")

    @model_validator(mode="after")
    def _order(self):
        if not self.w_off > self.w_on:
            raise ValueError(f"w_off = {self.w_off} must exceed w_on = {self.w_on} (hysteresis)")
        if not self.w_total < self.w_on:
            raise ValueError(f"w_total = {self.w_total} must be below w_on = {self.w_on}")
        return self


class DecisionParams(NamedTuple):
    w_on: float
    w_off: float
    w_total: float
    n_on: int  # steps
    n_total: int
    n_off: int
    quantum: float
    a_settle: float  # dt / (settle_s + dt)
    latch_total: bool
    score_on: float


class DecisionState(NamedTuple):
    """status (n,) int64 HEALTHY/PARTIAL/TOTAL; counters (n,) int64 of the running dwell
    conditions; w_mean (n,) running mean of w_hat (settling test); score (n,): the detector
    writes its per-rotor score here before calling :func:`decide`."""

    status: np.ndarray
    c_on: np.ndarray
    c_total: np.ndarray
    c_off: np.ndarray
    w_mean: np.ndarray
    score: np.ndarray
    total_now: np.ndarray


def _steps(s: float, dt: float) -> int:
    return max(1, int(math.ceil(s / dt - 1e-9)))


def build_decision(cfg: DecisionConfig, dt: float) -> DecisionParams:
    return DecisionParams(w_on=float(cfg.w_on), w_off=float(cfg.w_off), w_total=float(cfg.w_total),
                          n_on=_steps(cfg.dwell_on_s, dt), n_total=_steps(cfg.dwell_total_s, dt),
                          n_off=_steps(cfg.dwell_off_s, dt), quantum=float(cfg.quantum),
                          a_settle=dt / (cfg.settle_s + dt), latch_total=bool(cfg.latch_total),
                          score_on=float(cfg.score_on))


def init_decision(dp: DecisionParams, n: int) -> DecisionState:
    z = np.zeros(n, np.int64)
    return DecisionState(status=z.copy(), c_on=z.copy(), c_total=z.copy(), c_off=z.copy(), w_mean=np.ones(n),
                         score=np.zeros(n), total_now=z.copy())


@inline_kernel
def _quantise(v, q):
    return min(1.0, max(0.0, q * math.floor(v / q + 0.5)))


@inline_kernel
def decide(dp, ds, w_hat, t, report):
    """One step of the decision layer (module docstring): writes ``report.w`` and
    ``report.w_hat`` and bumps ``report.version[0]`` when ``report.w`` changed.

    Parameters
    ----------
    dp : DecisionParams;  ds : DecisionState (``ds.score`` filled by the detector)
    w_hat : (n,) raw estimate in [0, 1];  t : time [s] (unused, kept for the log/contract)
    report : contracts.Report

    Returns
    -------
    bool : True if the report changed this step.
    """
    # arrays bound once (attribute access on a NamedTuple inside a loop costs a refcount pair)
    status = ds.status
    c_on = ds.c_on
    c_total = ds.c_total
    c_off = ds.c_off
    w_mean = ds.w_mean
    a_settle = dp.a_settle
    score = ds.score
    total_now = ds.total_now
    rw = report.w
    rwh = report.w_hat
    w_on = dp.w_on
    w_off = dp.w_off
    w_total = dp.w_total
    n_on = dp.n_on
    n_total = dp.n_total
    n_off = dp.n_off
    quantum = dp.quantum
    latch = dp.latch_total
    score_on = dp.score_on
    n = w_hat.shape[0]
    changed = False
    for i in range(n):
        wh = w_hat[i]
        rwh[i] = wh
        w_mean[i] += a_settle * (wh - w_mean[i])
        st = status[i]
        asserted = total_now[i] != 0
        total_now[i] = 0
        if st == 2:  # TOTAL, latched
            if latch:
                continue
        gate = score[i] >= score_on
        # total-loss dwell
        if wh < w_total and (gate or st != 0):
            c_total[i] += 1
        else:
            c_total[i] = 0
        if (c_total[i] >= n_total or asserted) and st != 2:
            status[i] = 2
            if rw[i] != 0.0:
                rw[i] = 0.0
                changed = True
            c_on[i] = 0
            c_off[i] = 0
            continue
        if st == 0:
            if wh < w_on and gate:
                c_on[i] += 1
            else:
                c_on[i] = 0
            if c_on[i] >= n_on:
                status[i] = 1
                c_on[i] = 0
                v = min(_quantise(wh, quantum), w_on)
                if rw[i] != v:
                    rw[i] = v
                    changed = True
        elif st == 1:
            if wh > w_off:
                c_off[i] += 1
            else:
                c_off[i] = 0
            if c_off[i] >= n_off:
                status[i] = 0
                c_off[i] = 0
                if rw[i] != 1.0:
                    rw[i] = 1.0
                    changed = True
                continue
            if abs(wh - w_mean[i]) < quantum and abs(wh - rw[i]) > quantum:
                v = _quantise(wh, quantum)
                if rw[i] != v:
                    rw[i] = v
                    changed = True
        else:  # TOTAL and not latched: clear like a partial
            if wh > w_off:
                c_off[i] += 1
            else:
                c_off[i] = 0
            if c_off[i] >= n_off:
                status[i] = 0
                c_off[i] = 0
                rw[i] = 1.0
                changed = True
    if changed:
        report.version[0] += 1
    return changed
