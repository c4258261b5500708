"""Faults in flight, unannounced, over every healthy set: survival by hover class and set size.

The in-flight configuration (``[controller] kind = "auto"``: the SMC while the report's trim-aware
mode holds yaw, the primary-axis design of the *reported* set otherwise, from the design table;
allocation ``trim-subset``) flies the paper's 65-s manoeuvre in paper-indoor wind with noise. The
failed rotors of each set fail at ``--onset`` (all at once), or one by one ``--gap`` s apart in
``--orders`` random orders per set (``numpy.random.default_rng(order_seed)`` permutations). Nothing
is designed before the flight: every design comes from the report (metrics ``foreknowledge`` is
checked empty).

    python benchmarks/inflight_sets.py --fdi oracle,kalman --seeds 3 --out out/inflight_sim.json
    python benchmarks/inflight_sets.py --fdi oracle,kalman --seeds 3 --orders 5 --gap 4 --out out/inflight_seq.json
    python benchmarks/inflight_sets.py --table out/inflight_sim.json     # print the tables again

The design table is built first, in parallel (``--workers``), then the runs. Classes come from the
equilibrium analysis (``octoftc trim``; :func:`octoftc.campaign.classify.classify_mask`).
"""

from __future__ import annotations

import argparse
import collections
import json
import multiprocessing as mp
import os
import sys
import time

import numpy as np

CLASSES = ("level", "level-spinning", "relaxed", "none")


def base_scenario(vehicle: str, fdi: str, scenario: str = "case1"):
    from octoftc.scenarios.builtin import builtin_scenario

    sc = builtin_scenario(scenario).with_(vehicle=vehicle, **{"faults.effectiveness": None})
    return sc.with_(controller={"kind": "auto"}, fdi={"kind": fdi})


def events_for(mask: str, onset: float, gap: float | None, order_rng: np.random.Generator | None):
    failed = [i + 1 for i, c in enumerate(mask) if c == "0"]
    if gap is None:
        return [{"rotor": r, "onset_s": onset, "effectiveness": 0.0} for r in failed]
    order = [failed[j] for j in order_rng.permutation(len(failed))]
    return [{"rotor": r, "onset_s": onset + k * gap, "effectiveness": 0.0} for k, r in enumerate(order)]


def _entry(args):
    vehicle, s = args
    from octoftc.sim.engine import prepare

    prep = prepare(base_scenario(vehicle, "oracle"))
    prep.table.entry(s)
    return s


def _fly(job):
    from octoftc.sim.engine import simulate

    vehicle, fdi, mask, seed, onset, gap, order_seed, order_index = job
    rng = np.random.default_rng([order_seed, int(mask, 2), order_index]) if gap is not None else None
    ev = events_for(mask, onset, gap, rng)
    sc = base_scenario(vehicle, fdi).with_(seed=seed, **{"faults.events": ev})
    t0 = time.perf_counter()
    res = simulate(sc)
    m = res.metrics
    f = m["failure"] or {}
    wrong = sum(1 for e in m["fdi"]["events"] if e["detected_s"] is not None and not e["isolated_correctly"])
    return {"fdi": fdi, "mask": mask, "seed": seed, "order": order_index, "events": ev,
            "completed": m["completed"], "failure_time_s": f.get("time_s"), "failure_reason": f.get("reason"),
            "rms_m": m["position_rms_error_m"], "false_alarms": m["fdi_false_alarms"],
            "isolated": m["fdi_isolated"], "faults": m["fdi_faults"], "wrong_isolations": wrong,
            "foreknowledge": m["foreknowledge"], "final_healthy": m["healthy_rotors"],
            "reconfigurations": len(res.extra["reconfigurations"]), "wall_s": time.perf_counter() - t0}


def summarise(rows, classes):
    """{fdi: {"class": {cls: [flown, n]}, "size": {k: [flown, n]}, ...}} over the level and level-spinning
    sets (a set flies when every run of it completes)."""
    out = {}
    by = collections.defaultdict(list)
    for r in rows:
        by[(r["fdi"], r["mask"])].append(r)
    for fdi in sorted({r["fdi"] for r in rows}):
        cls_c = {c: [0, 0] for c in CLASSES}
        size_c = collections.defaultdict(lambda: [0, 0])
        runs = [0, 0]
        fa = wrong = 0
        lost = []
        for (f, mask), rs in by.items():
            if f != fdi:
                continue
            c = classes[mask]
            ok = all(r["completed"] for r in rs)
            cls_c[c][0] += ok
            cls_c[c][1] += 1
            runs[0] += sum(r["completed"] for r in rs)
            runs[1] += len(rs)
            fa += sum(r["false_alarms"] for r in rs)
            wrong += sum(r["wrong_isolations"] for r in rs)
            if c in ("level", "level-spinning"):
                k = mask.count("1")
                size_c[k][0] += ok
                size_c[k][1] += 1
                if not ok:
                    lost.append(mask)
        target = [cls_c["level"][0] + cls_c["level-spinning"][0], cls_c["level"][1] + cls_c["level-spinning"][1]]
        out[fdi] = {"class": cls_c, "size": dict(sorted(size_c.items())), "target_sets": target, "runs": runs,
                    "false_alarms": fa, "wrong_isolations": wrong, "lost_sets": sorted(lost)}
    return out


def print_tables(summary):
    for fdi, s in summary.items():
        t = s["target_sets"]
        print(f"\n{fdi}: level + level-spinning sets flown {t[0]} of {t[1]} (every seed/order); runs completed "
              f"{s['runs'][0]}/{s['runs'][1]}; false alarms {s['false_alarms']}, "
              f"wrong isolations {s['wrong_isolations']}")
        print("  by class:   " + ", ".join(f"{c} {v[0]}/{v[1]}" for c, v in s["class"].items()))
        print("  by size (level + level-spinning): " + ", ".join(f"{k}: {v[0]}/{v[1]}" for k, v in s["size"].items()))
        if s["lost_sets"]:
            print("  lost: " + " ".join(s["lost_sets"]))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--vehicle", default="storm8")
    ap.add_argument("--fdi", default="oracle,kalman")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--onset", type=float, default=20.0)
    ap.add_argument("--gap", type=float, default=None, help="sequential failures this many s apart")
    ap.add_argument("--orders", type=int, default=1, help="random orders per set (with --gap)")
    ap.add_argument("--order-seed", type=int, default=2026)
    ap.add_argument("--classes", default="level,level-spinning", help="hover classes flown (the rest are counted)")
    ap.add_argument("--masks", default=None, help="only these masks (comma separated)")
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--out", default=None)
    ap.add_argument("--table", default=None, help="print the tables of an earlier --out and exit")
    a = ap.parse_args(argv)
    if a.table:
        d = json.load(open(a.table))
        print_tables(d["summary"])
        return 0
    from octoftc.campaign.classify import classify_mask
    from octoftc.plant.vehicle import load_vehicle

    n = load_vehicle(a.vehicle).n_rotors
    masks = a.masks.split(",") if a.masks else [format(s, f"0{n}b")[::-1] for s in range(1, 2 ** n)]
    classes = {m: classify_mask(m, vehicle=a.vehicle).hover_class for m in masks}
    flown = [m for m in masks if classes[m] in a.classes.split(",")]
    t0 = time.perf_counter()
    ctx = mp.get_context("spawn")
    with ctx.Pool(a.workers) as pool:
        sets = sorted({int(m[::-1], 2) for m in flown})
        for _ in pool.imap_unordered(_entry, [(a.vehicle, s) for s in sets], chunksize=1):
            pass
        t_table = time.perf_counter() - t0
        print(f"design table: {len(sets)} final sets ready in {t_table:.0f} s", file=sys.stderr, flush=True)
        jobs = [(a.vehicle, fdi, m, seed, a.onset, a.gap, a.order_seed, o) for fdi in a.fdi.split(",") for m in flown
                for seed in range(1, a.seeds + 1) for o in range(a.orders if a.gap is not None else 1)]
        rows = []
        for i, r in enumerate(pool.imap_unordered(_fly, jobs, chunksize=4)):
            rows.append(r)
            if (i + 1) % 200 == 0:
                print(f"  {i + 1}/{len(jobs)} runs ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    assert all(not r["foreknowledge"] for r in rows), "a run named a fault set before the flight"
    summary = summarise(rows, classes)
    wall = time.perf_counter() - t0
    print_tables(summary)
    print(f"\n{len(rows)} runs in {wall:.0f} s (design table {t_table:.0f} s), {a.workers} workers")
    if a.out:
        os.makedirs(os.path.dirname(a.out) or ".", exist_ok=True)
        json.dump({"argv": sys.argv[1:], "summary": summary, "rows": rows, "classes": classes, "wall_s": wall},
                  open(a.out, "w"), indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
