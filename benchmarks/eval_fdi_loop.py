"""Issue 8 acceptance, with the detector IN THE LOOP (the allocator and the mode switch
driven by the report; no oracle). Flights of Case 1's manoeuvre, noise on.

  single  : each total loss of one rotor at 20 s, 8 rotors x SEEDS seeds x 2 winds
  partial : loss to 0.5 and 0.8 of each rotor at 20 s (detected within 0.5 s; reported w
            within 0.05 RMS of the truth from 1 s after the detection)
  healthy : HEALTHY seeds x 2 winds of 65-s healthy flights: false alarms
  sequence: failures 5 s apart from 20 s down to each of the paper's five cases; position RMS
            from 2 s after the last failure

Usage: .venv/bin/python benchmarks/eval_fdi_loop.py --kind kalman [--seeds 10] [--healthy 100] [--json F]
       [--set FIELD=VALUE ...]   (fields of the detector's [fdi] table, e.g. --set update_every=4)
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from _fields import parse_fields

WINDS = ("paper-indoor", "moderate")
CASE_SETS = ("case2", "case3", "case4", "case5")


def flyable_order(w_final):
    """The first order (lexicographic) in which the failed rotors can fail one by one so that
    every intermediate set keeps the level hover of its mode (with yaw in full mode: the
    sets without it are the 'spin-only' sets the SMC cannot hold, docs/campaigns.md)."""
    import itertools

    import octoftc
    from octoftc.allocation.modes import MODE_FULL, MODE_NO_YAW, control_mode
    from octoftc.plant.geometry import hover_trim

    veh = octoftc.load_vehicle("storm8")
    B = octoftc.effectiveness_matrix(veh)
    failed = [i for i, v in enumerate(w_final) if v < 1]
    for perm in itertools.permutations(failed):
        ok = True
        w = np.ones(8)
        for i in perm[:-1]:
            w[i] = w_final[i]
            m = control_mode(B, w)
            rows = (0, 1, 2, 3) if m == MODE_FULL else (0, 1, 2) if m == MODE_NO_YAW else None
            if rows is None or not hover_trim(B, veh.weight_N, w, rows=rows)[0]:
                ok = False
                break
        if ok:
            return [i + 1 for i in perm]
    return [i + 1 for i in failed]


def _fly(args):
    kind, wind, seed, events, duration, after, extra = args
    from octoftc.scenarios.builtin import builtin_scenario
    from octoftc.sim.engine import simulate

    sc = builtin_scenario("case1").with_(duration_s=duration, log_every=0, seed=seed, fdi={"kind": kind, **extra},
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
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a field of the detector's [fdi] table (repeatable)")
    a = ap.parse_args()
    extra = parse_fields(a.set)
    jobs = {"single": [], "partial": [], "healthy": [], "sequence": []}
    for wind in WINDS:
        for s in range(11, 11 + a.seeds):
            for rotor in range(1, 9):
                jobs["single"].append((a.kind, wind, s, [{"rotor": rotor, "onset_s": 20.0, "effectiveness": 0.0}], 25.0,
                                       None, extra))
        for s in range(11, 11 + max(1, a.seeds // 5)):
            for rotor in range(1, 9):
                for w in (0.5, 0.8):
                    jobs["partial"].append((a.kind, wind, s, [{"rotor": rotor, "onset_s": 20.0, "effectiveness": w}],
                                            25.0, None, extra))
        for s in range(1001, 1001 + a.healthy):
            jobs["healthy"].append((a.kind, wind, s, [], 65.0, None, extra))
    from octoftc.scenarios.builtin import TABLE4

    orders = {}
    for case in CASE_SETS:
        w = TABLE4[case][1]
        failed = orders[case] = flyable_order(w)
        ev = [{"rotor": r, "onset_s": 20.0 + 5.0 * k, "effectiveness": float(w[r - 1])} for k, r in enumerate(failed)]
        last = 20.0 + 5.0 * (len(failed) - 1)
        jobs["sequence"].append((a.kind, "paper-indoor", 1, ev, 65.0, last + 2.0, extra))
    out = {}
    t0 = time.perf_counter()
    with ProcessPoolExecutor(a.workers) as ex:
        for key, js in jobs.items():
            out[key] = list(ex.map(_fly, js, chunksize=4))
    wall = time.perf_counter() - t0
    summary = {"kind": a.kind, "fdi": extra, "wall_s": wall}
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
    summary["sequence"] = [{"case": c, "order": orders[c], "completed": r["completed"], "rms_after_last_2s": r["rms"],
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
