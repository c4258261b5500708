"""Case 1 per step: the stage loop against the compact reference loop, interleaved (issue 23).

In one process, R rounds of, in turn (the order rotated each round, so that neither side always
runs first after the other):

  * the reference loop (benchmarks/reference_loop.py) for N steps, its wind and noise drawn
    once before the rounds (``--redraw``: again before each of its flights, outside the timing;
    a flight over just-drawn arrays runs slower, docs/benchmarks/reference_loop.md);
  * the project's :class:`~octoftc.sim.engine.Simulator` on Case 1 with metrics only
    (``log_every = 0``), ``advance(N)``;
  * the same with the full log (``log_every = 1``, the scenario's default).

Each is timed in CPU time of this process (``time.process_time``; other load on the machine
inflates it less than wall time), from a fresh ``reset`` (outside the timing) to the end of its N
steps: the timing covers the flight only, not the set-up (``prepare``, the records, the draws).
Printed: per-step us of each (best and median over the rounds) and the ratios stage loop /
reference (of the bests, and the median of the per-round ratios), against issue 23's targets
(<= 1.3 metrics only, <= 1.5 with the full log). This is how bench_closed_loop.py times Case 1
(metrics only against the full log), with the Simulator's own advance instead of simulate()'s
set-up and the reference in the same process instead of another revision in another.

Usage: PYTHONPATH=src .venv/bin/python benchmarks/bench_reference.py [--steps N] [--rounds R] [--seed S]
       [--redraw] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

#: Issue 23's acceptance: stage loop / reference per step.
TARGETS = {"metrics only": 1.3, "full log": 1.5}


def _timed(run) -> float:
    t = time.process_time()
    flown = run()
    return (time.process_time() - t) / flown * 1e6


def measure(steps: int, rounds: int, seed: int = 1, scenario: str = "case1", redraw: bool = False) -> dict:
    from reference_loop import Reference

    from octoftc.scenarios.builtin import builtin_scenario
    from octoftc.sim.engine import Simulator

    sc = builtin_scenario(scenario)
    steps = min(steps, int(round(sc.duration_s / sc.dt_s)))  # a run ends at its duration
    ref = Reference(sc.with_(log_every=0))
    sims = {"metrics only": Simulator(sc.with_(log_every=0), seed), "full log": Simulator(sc.with_(log_every=1), seed)}

    def run_ref():
        return ref.run()

    def prep_ref():
        ref.reset(seed, steps, redraw=redraw)

    entries = [("reference", prep_ref, run_ref)]
    for label, sim in sims.items():
        entries.append((label, lambda s=sim: s.reset(seed), lambda s=sim: s.advance(steps)))
    # compile (or load from the disk cache) and warm up: one short flight of each
    t0 = time.perf_counter()
    ref.reset(seed, min(steps, 100))
    ref.run()
    for sim in sims.values():
        sim.reset(seed)
        sim.advance(min(steps, 100))
    warm_s = time.perf_counter() - t0
    per = {label: [] for label, _, _ in entries}
    for r in range(rounds):
        k = r % len(entries)
        for label, prep, run in entries[k:] + entries[:k]:
            prep()
            per[label].append(_timed(run))
    # the same flight: the reference's position error against the stage loop's (same draws)
    check = {}
    if ref.acc[0] > 0:
        m = sims["metrics only"].result().metrics
        check = {"reference position RMS after the climb [m]": ref.position_rms_m,
                 "stage loop position RMS after the climb [m]": m["position_rms_error_m"]}
    out = {"scenario": scenario, "seed": seed, "steps": steps, "rounds": rounds, "redraw": redraw,
           "compile/load + warm-up [s]": warm_s, "per round [us/step]": per}
    ref_best = min(per["reference"])
    for label in sims:
        best = min(per[label])
        ratios = [a / b for a, b in zip(per[label], per["reference"])]
        out[label] = {"best [us/step]": best, "median [us/step]": statistics.median(per[label]),
                      "ratio of bests": best / ref_best, "median ratio": statistics.median(ratios),
                      "target": TARGETS[label]}
    out["reference"] = {"best [us/step]": ref_best, "median [us/step]": statistics.median(per["reference"])}
    out.update(check)
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=65000, help="steps per flight (default: all of Case 1, 65 s)")
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--redraw", action="store_true",
                    help="draw the reference's wind and noise again before each of its flights (still untimed)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    load0 = os.getloadavg()
    res = measure(args.steps, args.rounds, args.seed, redraw=args.redraw)
    res["machine"] = {"cpus": os.cpu_count(), "load average before": load0, "load average after": os.getloadavg(),
                      "python": platform.python_version(), "command": " ".join(["bench_reference.py", *(
                          argv if argv is not None else sys.argv[1:])])}
    print(f"Case 1, {res['steps']} steps x {res['rounds']} rounds, interleaved"
          f"{', reference redrawn each flight' if args.redraw else ''}; CPU time per step "
          f"(load average before {load0[0]:.2f}, after {res['machine']['load average after'][0]:.2f})")
    print(f"{'':14s} {'best us':>9s} {'median us':>10s} {'ratio(best)':>12s} {'median ratio':>13s} {'target':>7s}")
    r = res["reference"]
    print(f"{'reference':14s} {r['best [us/step]']:9.3f} {r['median [us/step]']:10.3f}")
    for label in TARGETS:
        r = res[label]
        met = "met" if r["median ratio"] <= r["target"] else "NOT met"
        if args.redraw:
            met += " (reference redrawn: not the acceptance comparison)"
        print(f"{label:14s} {r['best [us/step]']:9.3f} {r['median [us/step]']:10.3f} {r['ratio of bests']:12.2f} "
              f"{r['median ratio']:13.2f} {r['target']:7.1f}  {met}")
    for k in ("reference position RMS after the climb [m]", "stage loop position RMS after the climb [m]"):
        if k in res:
            print(f"{k}: {res[k]:.6f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)
    return res


if __name__ == "__main__":
    main()
