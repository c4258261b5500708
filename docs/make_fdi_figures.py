"""Figures of docs/fdi.md.

Usage (after the threshold sweeps of benchmarks/eval_fdi.py --roc, see docs/fdi.md)::

    PYTHONPATH=src .venv/bin/python docs/make_fdi_figures.py --roc out/fdi/roc_kalman.json out/fdi/roc_smo.json

Writes docs/figures/fdi_roc.png (false-alarm and detection rates against the threshold scale)
and docs/figures/fdi_estimate.png / fdi_estimate_pair.png (true, estimated and reported
effectiveness of every rotor, kalman, moderate wind: rotor 3 to 0.5; rotors 3 and 6 at once).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

OUT = Path(__file__).resolve().parent / "figures"


def roc_figure(paths):
    fig, axes = plt.subplots(1, len(paths), figsize=(5.5 * len(paths), 4), squeeze=False)
    for ax, p in zip(axes[0], paths):
        d = json.loads(Path(p).read_text())
        pts = d["points"]
        s = [q["scale"] for q in pts]
        ax.plot(s, [q["p_false_alarm"] for q in pts], "k-o", label="healthy flights with a false alarm")
        for key, st in (("moderate/0.8", "r-s"), ("paper-indoor/0.8", "b-^"), ("moderate/0.5", "m--s"),
                        ("paper-indoor/0.5", "c--^")):
            ax.plot(s, [q["p_detect_500ms"][key] for q in pts], st, label=f"detected <= 0.5 s, w -> {key}")
        ax.axvline(1.0, color="g", lw=1)
        ax.set_xscale("log")
        ax.minorticks_off()
        ax.set_xticks(s)
        ax.set_xticklabels([f"{v:g}" for v in s])
        ax.set_xlabel("isolation thresholds / default (glr_threshold, glr_slow_threshold)")
        ax.set_ylabel("rate")
        ax.set_title(f"{d['detector']}: threshold sweep (default = 1, green)")
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(0.0, 0.62))
    fig.tight_layout()
    OUT.mkdir(exist_ok=True)
    fig.savefig(OUT / "fdi_roc.png", dpi=120)


def estimate_figure(faults: dict, name: str, title: str):
    from octoftc.estimation import detector_config
    from octoftc.estimation.replay import replay
    from octoftc.scenarios.builtin import builtin_scenario
    from octoftc.sim.engine import simulate

    eff = [1.0] * 8
    for rotor, w in faults.items():
        eff[rotor - 1] = w
    res = simulate(builtin_scenario("case1").with_(**{
        "faults.effectiveness": eff, "faults.onset_s": 20.0, "fdi.delay_s": 1e3, "wind.preset": "moderate",
        "duration_s": 24.0, "seed": 21}))
    rp = replay("kalman", detector_config("kalman"), res)
    k = rp.t >= 19.5
    fig, axes = plt.subplots(2, 4, figsize=(12, 5), sharex=True, sharey=True)
    for i, ax in enumerate(axes.flat):
        ax.plot(rp.t[k], rp.w_true[k, i], "k-", lw=2, label="true")
        ax.plot(rp.t[k], rp.w_hat[k, i], "b-", lw=1, label="w_hat (kalman)")
        ax.plot(rp.t[k], rp.w[k, i], "r--", lw=1, label="reported w")
        ax.set_title(f"rotor {i + 1}")
        ax.set_ylim(-0.05, 1.1)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(OUT / name, dpi=110)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--roc", nargs="+", required=True)
    a = ap.parse_args()
    roc_figure(a.roc)
    estimate_figure({3: 0.5}, "fdi_estimate.png",
                    "rotor 3 -> 0.5 at 20 s, moderate wind, noise on, controller not told (replay, seed 21)")
    estimate_figure({3: 0.5, 6: 0.0}, "fdi_estimate_pair.png",
                    "simultaneous faults at 20 s (rotor 3 -> 0.5, rotor 6 -> 0): mis-isolated (see docs/fdi.md)")


if __name__ == "__main__":
    main()
