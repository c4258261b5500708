"""Benchmark: microseconds per FDI step (compiled), on a recorded flight.

Usage::

    PYTHONPATH=src .venv/bin/python benchmarks/bench_fdi.py [--repeats 5] [--telemetry]

Records one 25-s ``case1`` flight (moderate wind, noise on, rotor 3 lost at 20 s, the
controller not told), then times each detector's compiled replay driver ``run_log`` over its
25 000 rows: per row it copies the measured state, telemetry and previous commands into the
``Measured`` record, calls ``step`` (front end, estimator, decision layer) and stores w_hat, w,
the version and two statistics. The figure is therefore an upper bound on the step itself.
Target (issue 8): <= 0.5 us per 1-ms step. Median of ``--repeats`` runs, after a warm-up.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

from octoftc.estimation import DETECTORS, detector_config, detector_module
from octoftc.estimation.replay import TelemetryConfig, log_arrays, synth_telemetry
from octoftc.plant.dynamics import plant_params
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim.contracts import new_measured, new_report
from octoftc.sim.engine import simulate


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--telemetry", action="store_true", help="replay with synthesised motor-fault telemetry")
    a = ap.parse_args()
    eff = [1.0] * 8
    eff[2] = 0.0
    res = simulate(builtin_scenario("case1").with_(**{
        "faults.effectiveness": eff, "faults.onset_s": 20.0, "fdi.delay_s": 1e3, "wind.preset": "moderate",
        "duration_s": 25.0, "seed": 7}))
    t, X, U = log_arrays(res)
    RPM = synth_telemetry(res, TelemetryConfig(kind="motor") if a.telemetry else None)
    B = np.asarray(plant_params(res.vehicle).B)
    N = t.shape[0]
    print(f"{platform.processor() or platform.machine()}, {N} steps, telemetry {'on' if a.telemetry else 'off'}")
    for kind in DETECTORS:
        mod = detector_module(kind)
        p = mod.build(detector_config(kind), res.vehicle, 0.001, B)
        outs = (np.zeros((N, 8)), np.zeros((N, 8)), np.zeros(N, np.int64), np.zeros((N, 2)))
        times = []
        for r in range(a.repeats + 1):
            s = mod.init_state(p)
            meas, rep = new_measured(8), new_report(8)
            t0 = time.process_time()
            mod.run_log(p, s, X, U, RPM, 0.0, 0.001, meas, rep, *outs)
            if r > 0:
                times.append(time.process_time() - t0)
        us = statistics.median(times) / N * 1e6
        print(f"{kind:15s} {us:6.3f} us/step (median of {a.repeats}; min {min(times) / N * 1e6:.3f})")


if __name__ == "__main__":
    main()
