"""Benchmark: per-step cost of the baseline stages (controller + allocator), compiled.

Usage::

    .venv/bin/python benchmarks/bench_baselines.py [--steps 200000] [--repeats 5]

Two measurements per baseline (``px4`` + ``seqdesat``, ``indi`` + ``wls``):

* closed loop: the test harness (tests/control/baseline_harness.py) flies storm8 in hover
  with D4 sensor noise and a 2 m/s wind step at t = 1 s, ``--steps`` steps of 1 ms; from
  its time per step the time of the same loop without the stages (sensing + RK4 plant at
  the hover trim) is subtracted: the stages' cost per step as a loop pays it;
* alone: the controller fed a recorded sequence of measured states (with the hover trim
  as u_last), and the allocator fed a fixed hover demand, each in a compiled loop. The
  fault rows use the Table 4 effectiveness of Cases 2 and 4 (the WLS active set runs
  every step in Case 4, where yaw is infeasible).

Times are CPU time of the process (``time.process_time``), median of ``--repeats`` runs
after one warm-up, so that other processes on a shared machine inflate them less than a
wall clock. Target (issue 10): <= 1 us per 1-ms step for controller + allocator.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "control"))

import baseline_harness as h  # noqa: E402
from octoftc._numba import JIT_DISABLED, kernel  # noqa: E402
from octoftc.allocation import seqdesat, wls  # noqa: E402
from octoftc.control import indi, px4  # noqa: E402
from octoftc.plant.dynamics import rk4_step  # noqa: E402


@kernel
def _loop_plant(x, n, dt, P, u, w, sigma, rng, xm):
    work = (np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(5))
    xn = np.zeros(12)
    wind = np.zeros(6)
    for _ in range(n):
        h._sense(x, sigma, rng, xm)
        rk4_step(x, u, w, wind, P, dt, work, xn)
        for j in range(12):
            x[j] = xn[j]


@kernel
def _loop_px4(X, n, dt, cp, cs, ap, ast, meas, ref, rep, cout, u_max, u, clip, mode):
    k_rec = X.shape[0]
    for k in range(n):
        xr = X[k % k_rec]
        for j in range(12):
            meas.x[j] = xr[j]
        if mode != 2:
            px4.step(cp, cs, k * dt, dt, meas, ref, rep, cout)
        if mode != 1:
            seqdesat.step(ap, ast, rep, cout, u_max, u, clip)
        for i in range(u.shape[0]):
            meas.u_last[i] = u[i]


@kernel
def _loop_indi(X, n, dt, cp, cs, ap, ast, meas, ref, rep, cout, u_max, u, clip, mode):
    k_rec = X.shape[0]
    for k in range(n):
        xr = X[k % k_rec]
        for j in range(12):
            meas.x[j] = xr[j]
        if mode != 2:
            indi.step(cp, cs, k * dt, dt, meas, ref, rep, cout)
        if mode != 1:
            wls.step(ap, ast, rep, cout, u_max, u, clip)
        for i in range(u.shape[0]):
            meas.u_last[i] = u[i]


CASES = {"healthy": None, "case2": [1, 0, 0.7, 0.5, 1, 0.3, 0, 1], "case4": [0, 0, 0, 1, 0, 0, 1, 1]}


def bench(kind: str, case: str, steps: int, repeats: int) -> dict:
    traj, _, _ = h.run(kind, T=4.0, wind_step=[2.0, 0, 0, 0, 0, 0], t_step=1.0, sigma=3e-7**0.5)
    X = np.ascontiguousarray(traj[:, :12])
    loop = _loop_px4 if kind == "px4" else _loop_indi
    out = {}
    for mode, name in ((1, "controller"), (2, "allocator")):
        times = []
        for _ in range(repeats + 1):
            s = h.setup(kind, w=CASES[case])
            u = s["trim"].copy()  # the controller alone sees the hover trim as u_last
            clip = np.zeros(8, np.int64)
            if mode == 2:  # the allocator alone: a fixed hover demand
                s["cout"].wrench[:] = [-s["vehicle"].weight_N, 0.01, -0.01, 0.002]
            t0 = time.process_time()
            loop(X, steps, 1e-3, s["cp"], s["cs"], s["ap"], s["ast"], s["meas"], s["ref"], s["rep"], s["cout"],
                 s["vehicle"].rotor_speed_sq_max, u, clip, mode)
            times.append((time.process_time() - t0) / steps * 1e9)
        out[name] = statistics.median(times[1:])  # the first run compiles / loads the cache
    return out


def closed_loop(kind: str, steps: int, repeats: int) -> tuple[float, float, int]:
    """(ns per closed-loop step, ns per plant+sensing step, steps flown)."""
    sigma = 3e-7**0.5
    t_loop, t_plant = [], []
    flown = 0
    for _ in range(repeats + 1):
        s = h.setup(kind)
        x = np.zeros(12)
        traj = np.empty((steps, 23))
        nclip = np.zeros(1, np.int64)
        wd = np.array([2.0, 0, 0, 0, 0, 0])
        t0 = time.process_time()
        flown = s["fly"](x, steps, 1e-3, s["P"], s["cp"], s["cs"], s["ap"], s["ast"], s["meas"], s["ref"], s["rep"],
                         s["cout"], s["vehicle"].rotor_speed_sq_max, s["rep"].w.copy(), sigma,
                         np.random.default_rng(0), 1000, wd, traj, nclip, h.TrajParams(0.1, 0.0, 0.0, 0.0, 0.0), False,
                         np.zeros((0, 6)))
        t_loop.append((time.process_time() - t0) / steps * 1e9)
        x = np.zeros(12)
        t0 = time.process_time()
        _loop_plant(x, steps, 1e-3, s["P"], s["trim"], s["rep"].w.copy(), sigma, np.random.default_rng(0),
                    np.zeros(12))
        t_plant.append((time.process_time() - t0) / steps * 1e9)
    return statistics.median(t_loop[1:]), statistics.median(t_plant[1:]), flown


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    print(f"# bench_baselines: {platform.processor() or platform.machine()}, python {platform.python_version()}, "
          f"JIT {'off' if JIT_DISABLED else 'on'}, {a.steps} steps x {a.repeats}")
    print("closed loop (healthy hover, wind step), ns per 1-ms step:")
    print(f"{'baseline':<18}{'loop':>8}{'plant+sensing':>15}{'stages':>9}{'steps flown':>13}")
    for kind, label in (("px4", "px4+seqdesat"), ("indi", "indi+wls")):
        tl, tp, flown = closed_loop(kind, a.steps, a.repeats)
        print(f"{label:<18}{tl:>8.0f}{tp:>15.0f}{tl - tp:>9.0f}{flown:>13d}")
    print("alone, ns per call:")
    print(f"{'baseline':<18}{'case':<9}{'ctrl ns':>10}{'alloc ns':>10}{'sum':>8}")
    for kind, label in (("px4", "px4+seqdesat"), ("indi", "indi+wls")):
        for case in CASES:
            r = bench(kind, case, a.steps, a.repeats)
            print(f"{label:<18}{case:<9}{r['controller']:>10.0f}{r['allocator']:>10.0f}"
                  f"{r['controller'] + r['allocator']:>8.0f}")


if __name__ == "__main__":
    main()
