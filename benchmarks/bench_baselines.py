"""Benchmark: per-step cost of the baseline stages (controller + allocator), compiled.

Usage::

    .venv/bin/python benchmarks/bench_baselines.py [--steps 200000] [--repeats 5]

For each baseline (``px4`` + ``seqdesat``, ``indi`` + ``wls``) a compiled loop feeds the
controller a recorded sequence of measured states (hover in D4 noise with a 2 m/s wind
step, flown beforehand by the test harness) and passes its wrench to the allocator, as
the stage loop will. Reported: median ns per step over ``--repeats`` runs of the
controller and allocator together and of each alone. The fault rows use the Table 4
effectiveness of Cases 2 and 4 (the WLS active set then runs every step in Case 4).
Target (issue 10): <= 1 us per 1-ms step for controller + allocator.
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
    for mode, name in ((0, "both"), (1, "controller"), (2, "allocator")):
        times = []
        for _ in range(repeats + 1):
            s = h.setup(kind, w=CASES[case])
            u = np.zeros(8)
            clip = np.zeros(8, np.int64)
            if mode == 2:  # the allocator alone: a fixed hover demand
                s["cout"].wrench[:] = [-s["vehicle"].weight_N, 0.01, -0.01, 0.002]
            t0 = time.process_time()
            loop(X, steps, 1e-3, s["cp"], s["cs"], s["ap"], s["ast"], s["meas"], s["ref"], s["rep"], s["cout"],
                 s["vehicle"].rotor_speed_sq_max, u, clip, mode)
            times.append((time.process_time() - t0) / steps * 1e9)
        out[name] = statistics.median(times[1:])  # the first run compiles / loads the cache
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    print(f"# bench_baselines: {platform.processor() or platform.machine()}, python {platform.python_version()}, "
          f"JIT {'off' if JIT_DISABLED else 'on'}, {a.steps} steps x {a.repeats}")
    print(f"{'baseline':<18}{'case':<9}{'ctrl+alloc ns':>15}{'ctrl ns':>10}{'alloc ns':>10}")
    for kind, label in (("px4", "px4+seqdesat"), ("indi", "indi+wls")):
        for case in CASES:
            r = bench(kind, case, a.steps, a.repeats)
            print(f"{label:<18}{case:<9}{r['both']:>15.0f}{r['controller']:>10.0f}{r['allocator']:>10.0f}")


if __name__ == "__main__":
    main()
