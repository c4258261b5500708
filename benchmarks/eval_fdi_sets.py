"""Issue 8: all 255 healthy sets reached in flight, with each detector in the loop.

For every set, the failed rotors fail one by one (``--spacing`` s apart from 20 s, in
rotor order) or all at once (``--simultaneous``); the 65-s manoeuvre, wind paper-indoor,
noise on, seed 1. Survival per detector, by set size, and the sets where a detector and the
oracle differ.

Usage: .venv/bin/python benchmarks/eval_fdi_sets.py --kinds oracle,kalman [--simultaneous] [--seed S] [--json F]

A kind ``KIND:FIELD=VALUE[:FIELD=VALUE]`` sets fields of its ``[fdi]`` table (e.g.
``kalman:update_every=4``). A kind ``oracle@D`` is the oracle told D seconds after each onset (e.g.
``oracle@0.013``, the detectors' typical delay): the reference a detector with that delay could reach at best.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor

from _fields import kind_and_fields


def _fly(args):
    kind, healthy, spacing, seed = args
    from octoftc.scenarios.builtin import builtin_scenario
    from octoftc.sim.engine import simulate

    failed = [r for r in range(1, 9) if r not in healthy]
    name, fields = kind_and_fields(kind)  # kalman:update_every=4 = the kind with fields of its [fdi] table
    fdi = {"kind": name, **fields}
    if kind.startswith("oracle@"):  # the oracle told after a delay [s]: oracle@0.013
        fdi = {"kind": "oracle", "delay_s": float(kind.split("@", 1)[1])}
    ev = [{"rotor": r, "onset_s": 20.0 + spacing * k, "effectiveness": 0.0} for k, r in enumerate(failed)]
    sc = builtin_scenario("case1").with_(log_every=0, seed=seed, fdi=fdi, faults={"events": ev})
    r = simulate(sc)
    m = r.metrics
    return {"kind": kind, "set": "".join("1" if i in healthy else "0" for i in range(1, 9)), "n": len(healthy),
            "completed": r.completed, "rms": m["position_rms_error_m"],
            "detected": m["fdi_detected"], "isolated": m["fdi_isolated"], "false_alarms": m["fdi_false_alarms"],
            "failure": (r.failure or {}).get("reason")}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--kinds", default="oracle,kalman")
    ap.add_argument("--spacing", type=float, default=5.0)
    ap.add_argument("--simultaneous", action="store_true")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    spacing = 0.0 if a.simultaneous else a.spacing
    sets = [set(c) for k in range(1, 9) for c in itertools.combinations(range(1, 9), k)]
    jobs = [(kind, s, spacing, a.seed) for kind in a.kinds.split(",") for s in sets]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(a.workers) as ex:
        rows = list(ex.map(_fly, jobs, chunksize=8))
    wall = time.perf_counter() - t0
    table = {}
    for kind in a.kinds.split(","):
        rk = [r for r in rows if r["kind"] == kind]
        by = Counter(r["n"] for r in rk if r["completed"])
        table[kind] = {"survived": sum(r["completed"] for r in rk), "of": len(rk),
                       "by_size": {n: by.get(n, 0) for n in range(1, 9)},
                       "false_alarms": sum(r["false_alarms"] for r in rk)}
    ref = {r["set"]: r["completed"] for r in rows if r["kind"] == "oracle"}
    diff = {kind: [r["set"] for r in rows if r["kind"] == kind and r["set"] in ref and r["completed"] != ref[r["set"]]]
            for kind in a.kinds.split(",") if kind != "oracle"}
    out = {"mode": "simultaneous" if a.simultaneous else f"sequential, {a.spacing:g} s apart", "seed": a.seed,
           "wall_s": wall,
           "table": table, "differs_from_oracle": diff}
    print(json.dumps(out, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"summary": out, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
