"""Offline acceptance of the FDI detectors (issue 8), by replay over flights of today's engine.

Usage::

    PYTHONPATH=src .venv/bin/python benchmarks/eval_fdi.py --detector kalman --seeds 10 --healthy-seeds 100
    ... --detector smo | thrust-balance;  --telemetry motor (synthesised ESC telemetry, motor faults)
    ... --roc out.json  (sweep the isolation thresholds; see docs/fdi.md)

Flights: built-in ``case1`` (the rose manoeuvre), noise on, wind ``paper-indoor`` and
``moderate``, one rotor failing at 20 s (to 0, 0.5, 0.8), 25 s long; healthy flights 65 s.
The controller is *not* told the fault (``fdi.delay_s = 1000``): the detector sees the
uncompensated fault the whole time, as in a loop before its own report (``--oracle-delay``
changes it, e.g. 0.1: the oracle reallocates 100 ms after the onset). Seeds: faults use
seeds 11..10+S, healthy flights 1001..1000+H (disjoint from the seeds used for tuning: 1-3, 101-104).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from octoftc.estimation import detector_config
from octoftc.estimation.replay import TelemetryConfig, replay, score_replay
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim.engine import simulate

WINDS = ("paper-indoor", "moderate")
LEVELS = (0.0, 0.5, 0.8)


def flight(rotor, w_final, wind, seed, oracle_delay, duration, onset=20.0):
    eff = [1.0] * 8
    if rotor is not None:
        eff[rotor] = w_final
    sc = builtin_scenario("case1").with_(**{
        "faults.effectiveness": eff, "faults.onset_s": onset, "fdi.delay_s": oracle_delay, "wind.preset": wind,
        "duration_s": duration, "seed": seed, "name": "fdi-eval"})
    return simulate(sc)


def faults_eval(kind, cfg, seeds, oracle_delay, tel_kind, levels=LEVELS, winds=WINDS):
    out = {}
    for wind in winds:
        for w0 in levels:
            rows = []
            for seed in seeds:
                for rot in range(8):
                    res = flight(rot, w0, wind, seed, oracle_delay, 25.0)
                    tel = None if tel_kind is None else TelemetryConfig(kind=tel_kind, seed=seed)
                    s = score_replay(replay(kind, cfg, res, tel), 20.0)
                    e = s["events"][0]
                    rows.append((e["delay_s"], e["isolated_correctly"], e["rms"], s["false_alarms"]))
            d = np.array([np.nan if r[0] is None else r[0] for r in rows]) * 1e3
            ok = np.isfinite(d)
            out[f"{wind}/{w0}"] = {
                "runs": len(rows), "missed": int((~ok).sum()),
                "isolated_correctly": int(sum(r[1] for r in rows)),
                "delay_ms_median": float(np.median(d[ok])) if ok.any() else None,
                "delay_ms_max": float(np.max(d[ok])) if ok.any() else None,
                "within_100ms": int((d[ok] <= 100).sum()), "within_500ms": int((d[ok] <= 500).sum()),
                "rms_1to5s_median": float(np.median([r[2] for r in rows])),
                "rms_1to5s_max": float(np.max([r[2] for r in rows])),
                "false_alarms_in_fault_runs": int(sum(r[3] for r in rows))}
    return out


def healthy_eval(kind, cfg, seeds, tel_kind, winds=WINDS):
    out = {}
    for wind in winds:
        fa, mins = [], []
        for seed in seeds:
            res = flight(None, 1.0, wind, seed, 1e3, 65.0)
            tel = None if tel_kind is None else TelemetryConfig(kind=tel_kind, seed=seed)
            s = score_replay(replay(kind, cfg, res, tel), 1e9)
            fa.append(s["false_alarms"])
            mins.append(s["min_w_hat_healthy"])
        out[wind] = {"flights": len(seeds), "flights_with_false_alarm": int(np.count_nonzero(fa)),
                     "false_alarms": int(sum(fa)), "min_w_hat": float(min(mins))}
    return out


def roc(kind, scales, fault_seeds, healthy_seeds, tel_kind):
    """Sweep both isolation thresholds (fast and slow) by a common factor."""
    base = detector_config(kind)
    pts = []
    for s in scales:
        cfg = base.model_copy(update={"glr_threshold": base.glr_threshold * s,
                                      "glr_slow_threshold": base.glr_slow_threshold * s})
        h = healthy_eval(kind, cfg, healthy_seeds, tel_kind)
        f = faults_eval(kind, cfg, fault_seeds, 1e3, tel_kind, levels=(0.8, 0.5))
        nf = sum(v["flights"] for v in h.values())
        pfa = sum(v["flights_with_false_alarm"] for v in h.values()) / nf
        pd = {k: v["within_500ms"] / v["runs"] for k, v in f.items()}
        pts.append({"scale": s, "p_false_alarm": pfa, "p_detect_500ms": pd,
                    "min_w_hat_healthy": {k: v["min_w_hat"] for k, v in h.items()}})
        print(json.dumps(pts[-1]), flush=True)
    return pts


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--detector", default="kalman")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--healthy-seeds", type=int, default=100)
    ap.add_argument("--oracle-delay", type=float, default=1e3)
    ap.add_argument("--telemetry", choices=("off", "propeller", "motor"), default="off")
    ap.add_argument("--roc", default=None, help="write the threshold sweep to this JSON file instead")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    tel = None if a.telemetry == "off" else a.telemetry
    t0 = time.time()
    if a.roc:
        scales = [0.25, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0, 3.0, 5.0]
        pts = roc(a.detector, scales, range(11, 11 + a.seeds), range(1001, 1001 + a.healthy_seeds), tel)
        with open(a.roc, "w") as fh:
            json.dump({"detector": a.detector, "telemetry": a.telemetry, "points": pts}, fh, indent=1)
        return
    cfg = detector_config(a.detector)
    res = {"detector": a.detector, "telemetry": a.telemetry, "oracle_delay_s": a.oracle_delay,
           "faults": faults_eval(a.detector, cfg, range(11, 11 + a.seeds), a.oracle_delay, tel)}
    if a.healthy_seeds > 0:
        res["healthy"] = healthy_eval(a.detector, cfg, range(1001, 1001 + a.healthy_seeds), tel)
    res["wall_s"] = time.time() - t0
    txt = json.dumps(res, indent=1)
    print(txt)
    if a.out:
        with open(a.out, "w") as fh:
            fh.write(txt)


if __name__ == "__main__":
    main()
