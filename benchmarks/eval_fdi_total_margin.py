"""Margin of ``kalman``'s fast total-loss test: its threshold ``total_glr`` scaled by a factor,
in the loop (Case 1's manoeuvre, noise on). Per factor: false alarms in healthy 65-s flights in
``moderate`` (seeds 1001..), and the total losses of each rotor at 20 s (seed 11, moderate)
that the fast test itself catches (delay <= 2 ms) or that fall to the filtered path.

Usage: .venv/bin/python benchmarks/eval_fdi_total_margin.py [--factors 0.05,0.1,0.25,0.5,1,2,4] [--healthy 20]
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

GLR = 200.0  # kalman.Config.total_glr default


def _fly(args):
    factor, seed, events, duration = args
    from octoftc.scenarios.builtin import builtin_scenario
    from octoftc.sim.engine import simulate

    sc = builtin_scenario("case1").with_(duration_s=duration, log_every=0, seed=seed,
                                         fdi={"kind": "kalman", "total_glr": GLR * factor},
                                         faults={"events": events}, **{"wind.preset": "moderate"})
    r = simulate(sc)
    return {"factor": factor, "seed": seed, "false_alarms": r.metrics["fdi_false_alarms"],
            "delays": [e["delay_s"] for e in r.metrics["fdi"]["events"]], "completed": r.completed}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--factors", default="0.05,0.1,0.25,0.5,1,2,4")
    ap.add_argument("--healthy", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    factors = [float(f) for f in a.factors.split(",")]
    jobs = [(f, s, [], 65.0) for f in factors for s in range(1001, 1001 + a.healthy)]
    jobs += [(f, 11, [{"rotor": r, "onset_s": 20.0, "effectiveness": 0.0}], 25.0) for f in factors for r in range(1, 9)]
    with ProcessPoolExecutor(a.workers) as ex:
        rows = list(ex.map(_fly, jobs, chunksize=4))
    out = []
    for f in factors:
        h = [r for r in rows if r["factor"] == f and not r["delays"]]
        ft = [r for r in rows if r["factor"] == f and r["delays"]]
        d = [r["delays"][0] for r in ft]
        out.append({"factor": f, "total_glr": GLR * f, "healthy_flights": len(h),
                    "flights_with_false_alarm": sum(r["false_alarms"] > 0 for r in h),
                    "losses": len(ft), "fast (<= 2 ms)": sum(x is not None and x <= 0.0025 for x in d),
                    "delay_max_s": max((x for x in d if x is not None), default=None)})
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
