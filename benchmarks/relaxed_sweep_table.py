"""Issue 9's acceptance counts from a sweep folder (docs/spinning.md, section 5b).

    octoftc sweep --healthy all --scenario case4-spin-trim --start auto --seeds 6 --out out/sweep-pa-auto
    python benchmarks/relaxed_sweep_table.py out/sweep-pa-auto
    python benchmarks/relaxed_sweep_table.py --hold-toml hold.toml --masks out/sweep-pa-auto   # the sets to hold

Per hover class (and, for ``relaxed``, split at the issue's 30-degree tilt): the sets, how many
complete on every seed, the completed count per seed, and the worst position RMS of a completed
run. Then each set that does not complete on every seed, with its tilt and the first reason, and
each that completes on every seed but with a position RMS above 0.10 m.
"""

from __future__ import annotations

import sys

import pandas as pd

from octoftc.campaign.store import load_results

TILT_SCOPE_DEG = 30.0  # issue 9: "every set classed relaxed with tilt <= 30 deg completes"
RMS_SCOPE_M = 0.10  # issue 9: the level classes complete "with position RMS <= 0.10 m after the climb"


def group_of(row) -> str:
    if row["hover_class"] != "relaxed":
        return row["hover_class"]
    return f"relaxed, tilt <= {TILT_SCOPE_DEG:g} deg" if row["relaxed_tilt_deg"] <= TILT_SCOPE_DEG else \
        f"relaxed, tilt > {TILT_SCOPE_DEG:g} deg"


def tables(folder: str) -> str:
    d = load_results(folder).copy()
    d["group"] = d.apply(group_of, axis=1)
    d["completed"] = d["completed"].astype(bool)
    seeds = sorted(d["seed"].unique())
    head = "| group | sets | complete on every seed | " + " | ".join(f"seed {s}" for s in seeds) + \
        " | worst pos RMS of a completed run [m] |"
    lines = [f"{folder}: {len(d)} runs, seeds {', '.join(str(s) for s in seeds)}", "", head,
             "|---|---|---|" + "---|" * len(seeds) + "---|"]
    per_set = d.groupby("mask")["completed"].all()
    order = ["level", "level-spinning", f"relaxed, tilt <= {TILT_SCOPE_DEG:g} deg",
             f"relaxed, tilt > {TILT_SCOPE_DEG:g} deg", "none"]
    for g in order:
        dg = d[d["group"] == g]
        if dg.empty:
            continue
        masks = dg["mask"].unique()
        by_seed = [int(dg[dg["seed"] == s]["completed"].sum()) for s in seeds]
        worst = dg[dg["completed"]]["position_rms_error_m"].max()
        lines.append(f"| {g} | {len(masks)} | {int(per_set[masks].sum())} | " + " | ".join(map(str, by_seed)) +
                     f" | {worst:.3f} |")
    lines.append(f"| all | {d['mask'].nunique()} | {int(per_set.sum())} | " +
                 " | ".join(str(int(d[d['seed'] == s]['completed'].sum())) for s in seeds) + " | |")
    lines += ["", "| set (healthy) | class | tilt [deg] | completed seeds | first reason |", "|---|---|---|---|---|"]
    for m, ok in per_set.items():
        if ok:
            continue
        dm = d[d["mask"] == m]
        bad = dm[~dm["completed"]].iloc[0]
        healthy = "{" + ",".join(str(i + 1) for i, c in enumerate(m) if c == "1") + "}"
        reason = str(bad["failure_reason"])
        if bad["outcome"] != "no-design" and pd.notna(bad["failure_time_s"]):
            reason += f" at {bad['failure_time_s']:.3f} s"
        lines.append(f"| {healthy} | {bad['hover_class']} | {bad['relaxed_tilt_deg']:.1f} | "
                     f"{int(dm['completed'].sum())}/{len(dm)} | {reason} |")
    worst = d[d["completed"]].groupby("mask")["position_rms_error_m"].max()
    lag = worst[(worst > RMS_SCOPE_M) & per_set[worst.index]]
    if len(lag):
        lines += ["", f"Complete on every seed, but with a position RMS above {RMS_SCOPE_M:g} m (they lag the "
                  "reference: fly them in a hold):", "", "| set (healthy) | class | tilt [deg] | worst pos RMS [m] |",
                  "|---|---|---|---|"]
        for m, rms in lag.items():
            r = d[d["mask"] == m].iloc[0]
            healthy = "{" + ",".join(str(i + 1) for i, c in enumerate(m) if c == "1") + "}"
            lines.append(f"| {healthy} | {r['hover_class']} | {r['relaxed_tilt_deg']:.1f} | {rms:.3f} |")
    return "\n".join(lines)


def retry_masks(folder: str) -> str:
    """The sets to fly again in a hover hold, as ``--healthy`` takes them: those that do not complete
    on every seed, and those that complete with a position RMS above RMS_SCOPE_M."""
    d = load_results(folder).copy()
    d["completed"] = d["completed"].astype(bool)
    ok = d.groupby("mask")["completed"].all()
    worst = d[d["completed"]].groupby("mask")["position_rms_error_m"].max().reindex(ok.index)
    return ",".join(m for m in ok.index if not ok[m] or worst[m] > RMS_SCOPE_M)


def write_hold_toml(path: str, builtin: str = "case4-spin-trim") -> None:
    """``builtin`` written out as a hover hold at its start point (no climb, no rose)."""
    from octoftc.scenarios.builtin import builtin_scenario
    from octoftc.scenarios.schema import scenario_to_toml

    sc = builtin_scenario(builtin).with_(**{"trajectory.amplitude_m": 0.0, "trajectory.climb_s": 0.0,
                                            "trajectory.z_des_m": 0.0, "trajectory.ramp_s": 0.0})
    with open(path, "w") as f:
        f.write(scenario_to_toml(sc))


if __name__ == "__main__":
    args = sys.argv[1:]
    if args[:1] == ["--hold-toml"]:  # --hold-toml FILE: write case4-spin-trim as a hover hold
        write_hold_toml(args[1])
        args = args[2:]
    if args[:1] == ["--masks"]:  # --masks FOLDER: the sets to fly again in a hold, for --healthy
        print(retry_masks(args[1]))
        args = args[2:]
    for f in args:
        print(tables(f))
        print()
