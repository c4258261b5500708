"""Flown outcomes per hover class (docs/spinning.md) for sweeps with different controllers.

    octoftc sweep --healthy all --scenario case1 --out out/sweep-smc
    octoftc sweep --healthy all --scenario case4-spin --out out/sweep-pa
    python benchmarks/spin_sweep_table.py smc=out/sweep-smc primary-axis=out/sweep-pa

"target" = completed with position RMS <= 0.15 m and tilt RMS <= 5 deg after the climb.
"""

from __future__ import annotations

import sys


from octoftc.campaign.store import load_results

CLASSES = ("level", "level-spinning", "relaxed", "none")


def table(folders: dict[str, str]) -> str:
    lines = ["| class | sets | " + " | ".join(f"{k}: survived / target / no-design" for k in folders) + " |",
             "|---|---|" + "---|" * len(folders)]
    dfs = {k: load_results(v) for k, v in folders.items()}
    for c in CLASSES:
        cells, n = [], None
        for df in dfs.values():
            d = df[df["hover_class"] == c]
            n = len(d)
            ok = d["completed"].astype(bool)
            tgt = ok & (d["position_rms_error_m"] <= 0.15) & (d["tilt_rms_deg"] <= 5.0)
            cells.append(f"{int(ok.sum())} / {int(tgt.sum())} / {int((d['outcome'] == 'no-design').sum())}")
        if n:
            lines.append(f"| {c} | {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(table(dict(a.split("=", 1) for a in sys.argv[1:])))
