"""Issue 8 acceptance, with the detector IN THE LOOP (the allocator and the mode switch
driven by the report; no oracle). Flights of Case 1's manoeuvre, noise on.

  single  : each total loss of one rotor at 20 s, 8 rotors x SEEDS seeds x 2 winds
  partial : loss to 0.5 and 0.8 of each rotor at 20 s (detected within 0.5 s; reported w
            within 0.05 RMS of the truth from 1 s after the detection)
  healthy : HEALTHY seeds x 2 winds of 65-s healthy flights: false alarms
  sequence: failures 5 s apart from 20 s down to each of the paper's five cases; position RMS
            from 2 s after the last failure

Usage: .venv/bin/python benchmarks/eval_fdi_loop.py --kind kalman [--seeds 10] [--healthy 100] [--json F]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

WINDS = ("paper-indoor", "moderate")
CASE_SETS = {"case2": None, "case3": [2, 4, 5, 7], "case4": [1, 2, 3, 5, 6], "case5": [2, 3, 4, 6, 7, 8]}


def _fly(args):
    kind, wind, seed, events, duration, after = args
    from octoftc.scenarios.builtin import builtin_scenario
    from octoftc.sim.engine import simulate

    sc = builtin_scenario("case1").with_(duration_s=duration, log_every=0, seed=seed, fdi={"kind": kind},
                                         faults={"events": events}, **{"wind.preset": wind})
    if after is not None:
        sc = sc.with_(after_s=after)
    r = simulate(sc)
    m = r.metrics
    return {"wind": wind, "seed": seed, "completed": r.completed, "failure": r.failure, "events": m["fdi"]["events"],
            "false_alarms": m["fdi_false_alarms"], "rms": m["position_rms_error_m"], "steps": r.steps,
            "wall": r.wall_time_s}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--kind", default="kalman")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--healthy", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    jobs = {"single": [], "partial": [], "healthy": [], "sequence": []}
    for wind in WINDS:
        for s in range(11, 11 + a.seeds):
            for rotor in range(1, 9):
                jobs["single"].append((a.kind, wind, s, [{"rotor": rotor, "onset_s": 20.0, "effectiveness": 0.0}], 25.0,
                                       None))
        for s in range(11, 11 + max(1, a.seeds // 5)):
            for rotor in range(1, 9):
                for w in (0.5, 0.8):
                    jobs["partial"].append((a.kind, wind, s, [{"rotor": rotor, "onset_s": 20.0, "effectiveness": w}],
                                            25.0, None))
        for s in range(1001, 1001 + a.healthy):
            jobs["healthy"].append((a.kind, wind, s, [], 65.0, None))
    from octoftc.scenarios.builtin import TABLE4

    for case, order in CASE_SETS.items():
        w = TABLE4[case][1]
        failed = order or [i + 1 for i, v in enumerate(w) if v < 1]
        ev = [{"rotor": r, "onset_s": 20.0 + 5.0 * k, "effectiveness": float(w[r - 1])} for k, r in enumerate(failed)]
        last = 20.0 + 5.0 * (len(failed) - 1)
        jobs["sequence"].append((a.kind, "paper-indoor", 1, ev, 65.0, last + 2.0))
    out = {}
    t0 = time.perf_counter()
    with ProcessPoolExecutor(a.workers) as ex:
        for key, js in jobs.items():
            out[key] = list(ex.map(_fly, js, chunksize=4))
    wall = time.perf_counter() - t0
    summary = {"kind": a.kind, "wall_s": wall}
    for key in ("single", "partial"):
        ev = [e for r in out[key] for e in r["events"]]
        det = [e for e in ev if e["delay_s"] is not None]
        d = [e["delay_s"] for e in det]
        summary[key] = {"faults": len(ev), "detected": len(det), "isolated": sum(e["isolated_correctly"] for e in ev),
                        "delay_median_s": statistics.median(d) if d else None, "delay_max_s": max(d) if d else None,
                        "completed": sum(r["completed"] for r in out[key]), "runs": len(out[key]),
                        "false_alarms": sum(r["false_alarms"] for r in out[key])}
        if key == "partial":
            errs = [e["effectiveness_rms_error"] for e in ev if e["effectiveness_rms_error"] is not None]
            summary[key]["w_rms_max"] = max(errs) if errs else None
            summary[key]["w_rms_median"] = statistics.median(errs) if errs else None
    h = out["healthy"]
    summary["healthy"] = {"runs": len(h), "false_alarms": sum(r["false_alarms"] for r in h),
                          "runs_with_false_alarm": sum(r["false_alarms"] > 0 for r in h),
                          "completed": sum(r["completed"] for r in h)}
    summary["sequence"] = [{"case": c, "completed": r["completed"], "rms_after_last_2s": r["rms"],
                            "failure": r["failure"], "detected": sum(e["delay_s"] is not None for e in r["events"]),
                            "faults": len(r["events"])} for c, r in zip(CASE_SETS, out["sequence"])]
    steps = sum(r["steps"] for v in out.values() for r in v)
    summary["us_per_step_wall"] = sum(r["wall"] for v in out.values() for r in v) / steps * 1e6
    print(json.dumps(summary, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"summary": summary}, f, indent=1)


if __name__ == "__main__":
    main()
