"""Benchmark: microseconds per step of the primary-axis controller (compiled), median of repeats.

Usage::

    .venv/bin/python benchmarks/bench_primary_axis.py [--steps 1000000] [--repeats 5] [--set 00010011]

Calls :func:`octoftc.control.primary_axis.step` from a compiled loop (as the loop's controller
stage does), for a storm8 set (default Case 4's {4, 7, 8}; ``--set 01000000`` measures the
single-rotor design) in its relaxed hover with a moving measured state (so that the schedule
interpolation and the clamps take their usual branches). The records are borrowed
(:func:`octoftc._numba.borrowed`), as in the loop: without that, Numba's reference counts of the
Params' arrays dominate (docs/spinning.md, "Speed"). Target: <= 1 us/step.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

from octoftc import effectiveness_matrix, load_vehicle
from octoftc._numba import JIT_DISABLED, borrowed, kernel
from octoftc.control.primary_axis import Config, build, init_state, step
from octoftc.sim.contracts import REF_SIZE, Measured, new_controller_output, new_report


@kernel
def _loop(P, st, meas, ref, rep, out, x0, n, dt):
    # the records borrowed, as the closed loop's advance_one does (no reference counts of their own)
    P = borrowed(P)
    st = borrowed(st)
    meas = borrowed(meas)
    out = borrowed(out)
    acc = 0.0
    for k in range(n):
        t = k * dt
        for i in range(12):
            meas.x[i] = x0[i]
        meas.x[9] = 0.01 * np.sin(t)
        meas.x[6] += 1e-3 * np.cos(7.0 * t)
        step(P, st, t, dt, meas, ref, rep, out)
        acc += out.wrench[0] + out.wrench[1]
    return acc


def bench(steps: int, repeats: int, dt: float = 1e-3, mask: str = "00010011") -> tuple[float, list[float]]:
    veh = load_vehicle("storm8")
    w = [float(c) for c in mask]
    P = build(Config(effectiveness=w), veh, dt, effectiveness_matrix(veh))
    st = init_state(P)
    meas = Measured(np.zeros(12), np.full(8, np.nan), np.zeros(8))
    ref = np.zeros(REF_SIZE)
    ref[2] = -10.0
    rep = new_report(8)
    out = new_controller_output()
    x0 = np.zeros(12)
    x0[8] = P.r_bar[0] * 0.97
    x0[11] = -10.0
    _loop(P, st, meas, ref, rep, out, x0, 10, dt)  # compile
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _loop(P, st, meas, ref, rep, out, x0, steps, dt)
        runs.append((time.perf_counter() - t0) / steps * 1e6)
    return statistics.median(runs), runs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--set", default="00010011", help="healthy rotors of storm8 (8 chars 0/1; default Case 4)")
    a = ap.parse_args()
    if len(a.set) != 8 or set(a.set) - {"0", "1"}:
        ap.error(f"--set must be 8 characters 0/1 (char i = rotor i+1), got {a.set!r}")
    med, runs = bench(a.steps, a.repeats, mask=a.set)
    print(f"primary-axis controller step (storm8 set {a.set}, compiled loop): {med:.3f} us/step "
          f"(median of {a.repeats} x {a.steps} steps; runs {', '.join(f'{r:.3f}' for r in runs)})"
          + ("  [NUMBA_DISABLE_JIT=1]" if JIT_DISABLED else ""))
    print(f"target <= 1 us/step: {'met' if med <= 1.0 else 'NOT met'}")
    print(f"machine: {platform.machine()}  python {platform.python_version()}")


if __name__ == "__main__":
    main()
