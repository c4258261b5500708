"""The controller comparison (``octoftc compare``, issue 10): every controller x wind preset
x fault set x onset x seed, flown through the sweep machinery (:func:`run_sweep`), then a
report (``DIR/report.md`` with figures in ``DIR/figures``) computed from the Parquet rows.

A controller *name* is a documented set of scenario changes applied to the base scenario
(``case1`` by default): :data:`~octoftc.campaign.presets.CONTROLLER_PRESETS` (re-exported here),
or a registered controller kind with its defaults (:func:`~octoftc.campaign.presets.controller_preset`).

    from octoftc.campaign.compare import build_compare_spec, run_compare
    if __name__ == "__main__":
        spec = build_compare_spec(controllers="smc,px4", healthy="cases", seeds=3)
        run_compare(spec, "out/compare")           # DIR/results.parquet, DIR/report.md
"""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import ConfigError
from .presets import CONTROLLER_PRESETS, ControllerPreset, controller_names, controller_preset  # noqa: F401


#: Wind presets from mildest to most severe (the wind-severity curve's axis).
WIND_ORDER = ("none", "paper-indoor", "light", "moderate", "severe")

#: Default in-flight onset [s] of the issue's onset comparison.
DEFAULT_INFLIGHT_ONSET_S = 20.0


def build_compare_spec(*, controllers="smc,smc-paper,px4,indi", healthy: str = "cases", winds="paper-indoor",
                       seeds: int = 1, seed: int = 1, onsets="0", scenario: str = "case1", **kw):
    """A :class:`~octoftc.campaign.spec.SweepSpec` with a controllers axis and a wind-preset
    axis (``build_spec`` with ``controllers`` and ``winds``; ``kw`` as :func:`build_spec`).

    Raises ConfigError naming the option (an unknown controller lists the known ones)."""
    from .spec import build_spec

    if controllers is None or (isinstance(controllers, str) and not controllers.strip()):
        raise ConfigError(f"invalid compare option --controllers = {controllers!r}: give one or more of "
                          f"{', '.join(controller_names())}", field="--controllers", value=controllers)
    if winds is None or (isinstance(winds, str) and not winds.strip()):
        raise ConfigError(f"invalid compare option --wind = {winds!r}: give one or more of "
                          f"{', '.join(WIND_ORDER[1:])}", field="--wind", value=winds)
    return build_spec(scenario=scenario, healthy=healthy, seeds=seeds, seed=seed, onsets=onsets,
                      controllers=controllers, winds=winds, **kw)


# -- the report ------------------------------------------------------------------------------

#: The SMC names, in preference order, the report measures the baselines against.
SMC_NAMES = ("smc", "smc-paper")


def _order(values, reference) -> list:
    ref = list(reference)
    vals = list(dict.fromkeys(values))
    return sorted(vals, key=lambda v: (ref.index(v) if v in ref else len(ref), str(v)))


def controllers_of(df) -> list[str]:
    """The controller names of a result frame, in the order they were flown."""
    return list(dict.fromkeys(df.sort_values("run_index")["controller"]))


def winds_of(df) -> list[str]:
    """The wind presets of a result frame, mildest first."""
    return _order(df["wind_preset"].dropna().unique(), WIND_ORDER)


def reference_wind(df) -> str:
    """The wind of the set-by-set figures: paper-indoor if flown, else the mildest flown."""
    w = winds_of(df)
    return "paper-indoor" if "paper-indoor" in w else w[0]


def sets_of(df) -> list[str]:
    return list(dict.fromkeys(df.sort_values("run_index")["set"]))


def reference_onset(df) -> float:
    """The onset of the set-by-set figures: 0 (faults from the start) if flown, else the earliest."""
    on = sorted(float(t) for t in df["onset_s"].unique())
    return 0.0 if 0.0 in on else on[0]


def _onset_words(t: float) -> str:
    return "faults from the start" if t == 0 else f"faults in flight at {t:g} s"


def _base(df, wind=None, onset=None):
    """Rows at one wind preset (default: the reference wind) and one onset (default: the
    reference onset)."""
    wind = reference_wind(df) if wind is None else wind
    onset = reference_onset(df) if onset is None else onset
    return df[(df["wind_preset"] == wind) & (df["onset_s"] == onset)]


def survival_by_size(df, wind=None, onset: float | None = None):
    """Fraction of runs completed, controller x number of healthy rotors (DataFrame)."""
    d = _base(df, wind, onset)
    tab = d.groupby(["controller", "n_healthy"])["completed"].mean().unstack("n_healthy")
    tab = tab.reindex(index=[c for c in controllers_of(df) if c in tab.index])
    return tab[sorted(tab.columns, reverse=True)]


def set_outcomes(df, wind=None, onset: float | None = None):
    """Per controller and set: runs, runs completed, flies (every seed completed), median,
    25 % and 75 % of the position RMS error of the completed runs [m]."""
    d = _base(df, wind, onset)
    rows = []
    for (c, s), g in d.groupby(["controller", "set"], sort=False):
        e = g.loc[g["completed"], "position_rms_error_m"].dropna()
        rows.append({"controller": c, "set": s, "n_healthy": int(g["n_healthy"].iloc[0]), "runs": len(g),
                     "completed": int(g["completed"].sum()), "flies": bool(g["completed"].all()),
                     "rms_median_m": float(e.median()) if len(e) else math.nan,
                     "rms_q25_m": float(e.quantile(0.25)) if len(e) else math.nan,
                     "rms_q75_m": float(e.quantile(0.75)) if len(e) else math.nan,
                     "first_failure": _first_failure(g)})
    import pandas as pd

    return pd.DataFrame(rows)


def _first_failure(g) -> str:
    f = g[~g["completed"]]
    if f.empty:
        return ""
    r = f.sort_values("failure_time_s").iloc[0]
    return f"{r['failure_reason']} at {r['failure_time_s']:.2f} s" if r["failure_reason"] else "diverged"


def wind_curve(df, onset: float | None = None, sets=None):
    """Per controller: the fraction of runs completed at each wind preset (over the sets
    flown; the Table 4 cases when they were flown) and the largest preset at which the
    controller still completes every run of those sets (at that preset and every milder one
    flown; None if it fails already at the mildest).

    ``sets``: only these sets instead.

    Returns (fractions DataFrame controller x preset, {controller: preset or None}, sets)."""
    from ..scenarios.builtin import TABLE4

    if sets is None:
        cases = [s for s in sets_of(df) if s in TABLE4]
        sets = cases if cases else sets_of(df)
    onset = reference_onset(df) if onset is None else onset
    d = df[(df["onset_s"] == onset) & (df["set"].isin(sets))]
    winds = winds_of(d)
    frac = d.groupby(["controller", "wind_preset"])["completed"].mean().unstack("wind_preset")
    frac = frac.reindex(index=[c for c in controllers_of(df) if c in frac.index], columns=winds)
    largest = {}
    for c in frac.index:
        best = None
        for w in winds:
            if frac.loc[c, w] == 1.0:
                best = w
            else:
                break
        largest[c] = best
    return frac, largest, sets


def onset_comparison(df, wind=None):
    """Per controller, set and onset: runs completed and median RMS (at the reference wind)."""
    import pandas as pd

    wind = reference_wind(df) if wind is None else wind
    out = []
    for t in sorted(df["onset_s"].unique()):
        o = set_outcomes(df, wind, float(t))
        o.insert(2, "onset_s", float(t))
        out.append(o)
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame()


def flies_matrix(df, wind=None, onset: float | None = None):
    """{(A, B): [sets that A flies (every seed) and B does not]} for every ordered pair."""
    o = set_outcomes(df, wind, onset)
    flies = {c: set(g.loc[g["flies"], "set"]) for c, g in o.groupby("controller")}
    order = sets_of(df)
    ctrls = [c for c in controllers_of(df) if c in flies]
    return {(a, b): [s for s in order if s in flies[a] and s not in flies[b]] for a in ctrls for b in ctrls if a != b}


def reference_smc(df) -> str | None:
    c = controllers_of(df)
    for n in SMC_NAMES:
        if n in c:
            return n
    return next((x for x in c if x.startswith("smc")), None)


def baseline_wins(df) -> list[str]:
    """Sentences, computed from the rows, naming every place where a baseline (a controller
    not named smc*) beats the reference SMC (:data:`SMC_NAMES`): more runs survived at a set
    size, a set flown that the SMC does not fly, a lower median position RMS error on a set
    both fly, a more severe wind preset still completed, more runs survived with the
    in-flight onset."""
    ref = reference_smc(df)
    if ref is None:
        return []
    base = [c for c in controllers_of(df) if not c.startswith("smc")]
    out = []
    surv = survival_by_size(df)
    o = set_outcomes(df)
    fm = flies_matrix(df)
    frac, largest, _ = wind_curve(df)
    wl = winds_of(df)
    for b in base:
        for k in surv.columns:
            fb, fr = surv.loc[b, k], surv.loc[ref, k]
            if fb == fb and fr == fr and fb > fr:
                out.append(f"**{b}** survives more runs than **{ref}** with {k} healthy rotors "
                           f"({100 * fb:.0f} % against {100 * fr:.0f} %).")
        only = fm.get((b, ref), [])
        if only:
            out.append(f"**{b}** flies {len(only)} set(s) that **{ref}** does not: {_list(only)}.")
        for w in wl:
            ow = o if w == reference_wind(df) else set_outcomes(df, w)
            where = "" if w == reference_wind(df) else f"In the {w} wind, "
            out += _rms_wins(ow, b, ref, where)
            if w != reference_wind(df):
                d = _base(df, w)
                pb = d.loc[d["controller"] == b, "completed"].mean()
                pr = d.loc[d["controller"] == ref, "completed"].mean()
                if pb > pr:
                    out.append(f"{where}**{b}** survives more runs than **{ref}** ({100 * pb:.0f} % against "
                               f"{100 * pr:.0f} %).")
        lb, lr = largest.get(b), largest.get(ref)
        if len(wl) > 1 and (lb is not None) and (lr is None or wl.index(lb) > wl.index(lr)):
            out.append(f"**{b}** still completes every run up to the **{lb}** wind, **{ref}** only up to "
                       f"**{lr or 'none of the presets flown'}**.")
        onsets = sorted(t for t in df["onset_s"].unique() if t > 0)
        for t in onsets:
            d = _base(df, None, t)
            pb, pr = d.loc[d["controller"] == b, "completed"].mean(), d.loc[d["controller"] == ref, "completed"].mean()
            if pb > pr:
                out.append(f"With the rotors failing in flight at {t:g} s, **{b}** survives more runs than **{ref}** "
                           f"({100 * pb:.0f} % against {100 * pr:.0f} %).")
    return out


def _rms_wins(o, b: str, ref: str, where: str = "") -> list[str]:
    """Sentences for the sets both fly on which ``b``'s median position RMS is lower."""
    import numpy as np

    ob, orf = o[o["controller"] == b].set_index("set"), o[o["controller"] == ref].set_index("set")
    both = [s for s in ob.index if s in orf.index and ob.loc[s, "flies"] and orf.loc[s, "flies"]]
    better = [s for s in both if ob.loc[s, "rms_median_m"] < orf.loc[s, "rms_median_m"]]
    pre = where + "**"
    if len(better) <= 5:
        return [f"{pre}{b}** tracks {s} more closely than **{ref}**: median position RMS "
                f"{ob.loc[s, 'rms_median_m']:.4f} m against {orf.loc[s, 'rms_median_m']:.4f} m." for s in better]
    ratio = float(np.median([ob.loc[s, "rms_median_m"] / orf.loc[s, "rms_median_m"] for s in better]))
    return [f"{pre}{b}** tracks {len(better)} of the {len(both)} sets both fly more closely than **{ref}** "
            f"(median ratio of the position RMS {ratio:.2g}; median "
            f"{float(np.median(ob.loc[better, 'rms_median_m'])):.4f} m "
            f"against {float(np.median(orf.loc[better, 'rms_median_m'])):.4f} m), e.g. {_list(better, 6)}."]


def _list(sets, n: int = 12) -> str:
    s = ", ".join(f"`{x}`" for x in sets[:n])
    return s + (f" and {len(sets) - n} more" if len(sets) > n else "")


# -- figures ---------------------------------------------------------------------------------

def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _colours(ctrls) -> dict:
    cyc = ["#1b9e77", "#7570b3", "#d95f02", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666"]
    return {c: cyc[i % len(cyc)] for i, c in enumerate(ctrls)}


def fig_survival_by_size(df, path: Path) -> Path:
    plt = _plt()
    tab = survival_by_size(df)
    col = _colours(controllers_of(df))
    sizes = list(tab.columns)
    fig, ax = plt.subplots(figsize=(max(5.0, 0.9 * len(sizes) + 3), 3.6))
    n = len(tab.index)
    width = 0.8 / max(n, 1)
    for i, c in enumerate(tab.index):
        x = [j + (i - (n - 1) / 2) * width for j in range(len(sizes))]
        ax.bar(x, [100 * v for v in tab.loc[c]], width=width, color=col[c], label=c)
    ax.set_xticks(range(len(sizes)), [str(s) for s in sizes])
    ax.set_xlabel("healthy rotors")
    ax.set_ylabel("runs survived [%]")
    ax.set_ylim(0, 105)
    ax.set_title(f"Survival by set size ({reference_wind(df)} wind, {_onset_words(reference_onset(df))})")
    ax.legend(fontsize=8, ncol=min(4, n))
    fig.tight_layout()
    _atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


def fig_rms_by_set(df, path: Path, max_sets: int = 24) -> Path | None:
    """Position RMS error of the completed runs per set and controller (one box per pair:
    the spread over seeds); an x marks a pair with diverged runs."""
    plt = _plt()
    d = _base(df)
    sets = sets_of(d)[:max_sets]
    ctrls = controllers_of(df)
    col = _colours(ctrls)
    n = len(ctrls)
    width = 0.8 / max(n, 1)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(sets) * max(1, n) / 2 + 2), 4.0))
    failed = []
    for i, c in enumerate(ctrls):
        data, pos = [], []
        for j, s in enumerate(sets):
            g = d[(d["controller"] == c) & (d["set"] == s)]
            x = j + (i - (n - 1) / 2) * width
            e = g.loc[g["completed"], "position_rms_error_m"].dropna().to_numpy()
            e = e[e > 0]
            if len(e):
                data.append(e)
                pos.append(x)
                ax.scatter([x] * len(e), e, color=col[c], s=8, zorder=3)
            if (~g["completed"]).any():
                failed.append((x, c))
        if data:
            bp = ax.boxplot(data, positions=pos, widths=width * 0.85, patch_artist=True, manage_ticks=False,
                            showfliers=False, medianprops={"color": "k"})
            for b in bp["boxes"]:
                b.set_facecolor(col[c])
                b.set_alpha(0.45)
        ax.plot([], [], color=col[c], lw=6, label=c)
    ax.set_yscale("log")
    lo = ax.get_ylim()[0]
    for x, c in failed:
        ax.scatter([x], [lo], marker="x", color=col[c], s=40, zorder=4, clip_on=False)
    ax.plot([], [], "kx", label="runs diverged (at the axis)")
    ax.set_xticks(range(len(sets)), sets, rotation=45 if len(sets) > 6 else 0,
                  ha="right" if len(sets) > 6 else "center")
    ax.set_ylabel("position RMS error [m] (completed runs)")
    ax.set_title(f"Position RMS error per set, spread over seeds ({reference_wind(df)} wind)")
    ax.legend(fontsize=8, ncol=min(5, n + 1))
    fig.tight_layout()
    _atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


def fig_wind_curve(df, path: Path) -> Path:
    plt = _plt()
    frac, largest, sets = wind_curve(df)
    col = _colours(controllers_of(df))
    winds = list(frac.columns)
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    for k, c in enumerate(frac.index):
        y = [100 * v for v in frac.loc[c]]
        ax.plot(range(len(winds)), [v + (k - len(frac.index) / 2) * 0.6 for v in y], "o-", color=col[c],
                label=f"{c} (completes all up to: {largest[c] or '-'})")
    ax.set_xticks(range(len(winds)), winds)
    ax.set_xlabel("wind preset")
    ax.set_ylabel("runs completed [%]")
    ax.set_ylim(-3, 105)
    cases = all(s.startswith("case") for s in sets)
    ax.set_title("Wind severity: " + (f"Cases {', '.join(s[4:] for s in sets)}" if cases else f"{len(sets)} sets"))
    ax.legend(fontsize=8)
    fig.tight_layout()
    _atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


def fig_onset(df, path: Path) -> Path:
    """Survival and median RMS per set and controller: faults from the start against each
    in-flight onset (the reference wind)."""
    plt = _plt()
    o = onset_comparison(df)
    ctrls = controllers_of(df)
    sets = sets_of(df)[:24]
    onsets = sorted(o["onset_s"].unique())
    col = _colours(ctrls)
    fig, axes = plt.subplots(2, 1, figsize=(max(6.0, 0.9 * len(sets) + 3), 6.0), sharex=True)
    n = len(ctrls) * len(onsets)
    width = 0.8 / max(n, 1)
    i = 0
    for c in ctrls:
        for t in onsets:
            g = o[(o["controller"] == c) & (o["onset_s"] == t)].set_index("set")
            x = [j + (i - (n - 1) / 2) * width for j in range(len(sets))]
            fr = [100 * g.loc[s, "completed"] / g.loc[s, "runs"] if s in g.index else math.nan for s in sets]
            rm = [g.loc[s, "rms_median_m"] if s in g.index else math.nan for s in sets]
            hatch = None if t == 0 else "//"
            lab = f"{c}, {'from the start' if t == 0 else f'in flight at {t:g} s'}"
            axes[0].bar(x, fr, width=width, color=col[c], hatch=hatch, edgecolor="k", lw=0.3, label=lab)
            axes[1].scatter(x, rm, color=col[c], marker="o" if t == 0 else "^", s=18, label=lab)
            i += 1
    axes[0].set_ylabel("runs survived [%]")
    axes[0].set_ylim(0, 105)
    axes[0].legend(fontsize=7, ncol=min(4, n), loc="lower center", bbox_to_anchor=(0.5, 1.1))
    import numpy as np

    rms = o["rms_median_m"].to_numpy(dtype=float)
    if (np.isfinite(rms) & (rms > 0)).any():  # a log axis with no positive value raised in tight_layout
        axes[1].set_yscale("log")
    else:
        axes[1].text(0.5, 0.5, "no completed run with a measured RMS", ha="center", va="center",
                     transform=axes[1].transAxes)
    axes[1].set_ylabel("median position RMS [m]")
    axes[1].set_xticks(range(len(sets)), sets, rotation=45 if len(sets) > 6 else 0)
    axes[0].set_title(f"Faults from the start against in flight ({reference_wind(df)} wind)")
    fig.tight_layout()
    _atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


def fig_flies_matrix(df, path: Path) -> Path:
    """Counts of the sets that the row controller flies (every seed) and the column one
    does not."""
    plt = _plt()
    fm = flies_matrix(df)
    ctrls = [c for c in controllers_of(df)]
    import numpy as np

    m = np.zeros((len(ctrls), len(ctrls)))
    for (a, b), sets in fm.items():
        m[ctrls.index(a), ctrls.index(b)] = len(sets)
    fig, ax = plt.subplots(figsize=(1.1 * len(ctrls) + 2.5, 1.0 * len(ctrls) + 1.5))
    ax.imshow(m, cmap="Oranges")
    for i in range(len(ctrls)):
        for j in range(len(ctrls)):
            ax.text(j, i, "-" if i == j else f"{int(m[i, j])}", ha="center", va="center", fontsize=10)
    ax.set_xticks(range(len(ctrls)), ctrls)
    ax.set_yticks(range(len(ctrls)), ctrls)
    ax.set_xlabel("... and this one does not")
    ax.set_ylabel("sets this controller flies ...")
    ax.set_title("Sets one controller flies and another does not", fontsize=10)
    fig.tight_layout()
    _atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


# -- report.md -------------------------------------------------------------------------------

def _md_table(header: list[str], rows: list[list]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(v) for v in r) + " |" for r in rows]
    return "\n".join(out)


def _pct(v) -> str:
    return "" if v != v else f"{100 * v:.0f} %"


def _m(v) -> str:
    """A length in m to 4 decimals; ``n/a`` where there is no value (NaN, None)."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        return "n/a"
    return "n/a" if f != f else f"{f:.4f}"


def write_report(out: str | Path, df=None, command: str | None = None) -> Path:
    """Write ``out/report.md`` and its figures (``out/figures/compare_*.png``) from the
    results in ``out`` (or ``df``). Every number and every "beats" sentence is computed from
    the rows. Returns the report's path."""
    import json

    from .store import load_results

    out = Path(out)
    if df is None:
        df = load_results(out)
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    ctrls = controllers_of(df)
    winds = winds_of(df)
    onsets = sorted(float(t) for t in df["onset_s"].unique())
    ref_w = reference_wind(df)
    ref_o = _onset_words(reference_onset(df))
    summary = {}
    try:
        summary = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        pass
    L = ["# Controller comparison", ""]
    if command:
        L += ["```", command, "```", ""]
    L += [f"{len(df)} runs: controllers {', '.join(ctrls)}; {len(sets_of(df))} fault set(s); wind "
          f"{', '.join(winds)}; onset {', '.join(f'{t:g} s' for t in onsets)}; "
          f"{df['seed_index'].nunique()} seed(s) per combination; {df['duration_s'].iloc[0]:g} s per run."]
    if summary.get("wall_time_s") is not None:
        L[-1] += (f" Last invocation: {summary.get('n_flown')} run(s) flown in {summary['wall_time_s']:.1f} s on "
                  f"{summary.get('workers')} worker(s).")
    L += ["", "Controllers (`octoftc.campaign.compare.CONTROLLER_PRESETS`, or a controller kind with its defaults):",
          ""]
    L += [_md_table(["name", "controller kind", "allocator", "what"],
                    [[c, _kind(df, c, "controller_kind"), _kind(df, c, "allocation"), _description(c)]
                     for c in ctrls]), ""]
    ref = reference_smc(df)
    L += ["## Where a baseline beats the SMC", ""]
    wins = baseline_wins(df)
    if ref is None:
        L += ["No SMC (smc, smc-paper) was flown: nothing to compare against.", ""]
    elif not wins:
        base = [c for c in ctrls if not c.startswith("smc")]
        L += [f"Nowhere in these runs: no baseline ({', '.join(base) or 'none flown'}) survives more runs at a set "
              f"size, flies a set that **{ref}** does not, tracks a set both fly more closely, completes a more severe "
              f"wind or survives more in-flight failures than **{ref}**.", ""]
    else:
        L += [f"Computed from the rows against **{ref}**:", ""] + [f"- {w}" for w in wins] + [""]

    L += ["## Survival by set size", "", "![survival by set size](figures/compare_survival_by_size.png)", ""]
    fig_survival_by_size(df, figdir / "compare_survival_by_size.png")
    tab = survival_by_size(df)
    L += [f"Runs completed ({ref_w} wind, {ref_o}):", "",
          _md_table(["controller"] + [f"{k} healthy" for k in tab.columns],
                    [[c] + [_pct(v) for v in tab.loc[c]] for c in tab.index]), ""]

    o = set_outcomes(df)
    L += ["## Position RMS error per set, with the spread over seeds", ""]
    if len(sets_of(df)) <= 24:
        fig_rms_by_set(df, figdir / "compare_rms_by_set.png")
        L += ["![position RMS per set](figures/compare_rms_by_set.png)", ""]
        rows = []
        for s in sets_of(df):
            r = [f"`{s}`"]
            for c in ctrls:
                g = o[(o["controller"] == c) & (o["set"] == s)]
                if g.empty:
                    r.append("n/a")
                    continue
                g = g.iloc[0]
                cell = (f"{_m(g['rms_median_m'])} [{_m(g['rms_q25_m'])}, {_m(g['rms_q75_m'])}]"
                        if g["completed"] and _m(g["rms_median_m"]) != "n/a" else "n/a" if g["completed"] else "")
                if g["completed"] < g["runs"]:
                    cell += f" {g['completed']}/{g['runs']} survived ({g['first_failure']})"
                r.append(cell.strip())
            rows.append(r)
        L += [f"Median [25 %, 75 %] over the completed runs [m], {ref_w} wind, {ref_o}:", "",
              _md_table(["set"] + ctrls, rows), ""]
    else:
        L += [f"{len(sets_of(df))} sets: per-set boxes are drawn for sweeps of at most 24 sets; by controller "
              "(median over the completed runs of every set):", ""]
        L += [_md_table(["controller", "sets flown (every seed)", "median RMS [m]"],
                        [[c, int(o.loc[o["controller"] == c, "flies"].sum()),
                          _m(df.loc[(df["controller"] == c) & df["completed"], "position_rms_error_m"].median())]
                         for c in ctrls]), ""]

    L += ["## Wind severity", ""]
    frac, largest, wsets = wind_curve(df)
    if len(winds) > 1:
        fig_wind_curve(df, figdir / "compare_wind_curve.png")
        L += ["![wind severity](figures/compare_wind_curve.png)", ""]
    else:
        L += [f"Only the {winds[0]} wind was flown; add `--wind paper-indoor,light,moderate,severe` for the curve.", ""]
    what = (f"Cases {', '.join(s[4:] for s in wsets)}" if all(s.startswith("case") for s in wsets)
            else f"the {len(wsets)} sets flown")
    wd = df[(df["onset_s"] == reference_onset(df)) & df["set"].isin(wsets)]
    first_fail = {}
    for c in frac.index:
        for w in winds:
            g = wd[(wd["controller"] == c) & (wd["wind_preset"] == w)]
            bad = list(dict.fromkeys(g.loc[~g["completed"], "set"]))
            if bad:
                first_fail[c] = f"{w}: {_list(bad, 6)}"
                break
    L += [f"Largest preset at which each controller still completes every run of {what} (at it and every milder "
          f"preset flown; {ref_o}), the runs completed at each preset, and the sets that fail first:",
          "", _md_table(["controller", "completes all up to"] + winds + ["first failures"],
                        [[c, largest[c] or "none"] + [_pct(v) for v in frac.loc[c]] + [first_fail.get(c, "")]
                         for c in frac.index]), ""]
    full = [s for s in wsets if s in ("case1", "case2", "case3")]
    if len(winds) > 1 and full and len(full) < len(wsets):
        _, lf, _ = wind_curve(df, sets=full)
        L += [f"The same for the full-rank Cases {', '.join(s[4:] for s in full)} only: "
              + "; ".join(f"**{c}** completes every run up to **{lf[c] or 'none'}**" for c in lf) + ".", ""]

    L += ["## Faults in flight against faults from the start", ""]
    if len(onsets) > 1:
        fig_onset(df, figdir / "compare_onset.png")
        L += ["![onset](figures/compare_onset.png)", ""]
        oc = onset_comparison(df)
        rows = []
        for c in ctrls:
            for t in onsets:
                g = oc[(oc["controller"] == c) & (oc["onset_s"] == t)]
                e = df.loc[(df["controller"] == c) & (df["onset_s"] == t) & (df["wind_preset"] == ref_w)
                           & df["completed"], "position_rms_error_m"]
                rows.append([c, "from the start" if t == 0 else f"in flight at {t:g} s",
                             f"{int(g['completed'].sum())}/{int(g['runs'].sum())}", int(g["flies"].sum()),
                             _m(e.median())])
        L += [f"{ref_w} wind:", "", _md_table(["controller", "onset", "runs survived", "sets flown (every seed)",
                                               "median RMS [m]"], rows), ""]
    else:
        L += [f"Only onset {onsets[0]:g} s was flown; add `--onset 0,{DEFAULT_INFLIGHT_ONSET_S:g}` for this "
              "comparison.", ""]

    L += ["## Sets one controller flies and another does not", ""]
    if len(ctrls) > 1:
        fig_flies_matrix(df, figdir / "compare_flies_matrix.png")
        L += ["![flies matrix](figures/compare_flies_matrix.png)", "",
              f"A set is *flown* when every seed completes ({ref_w} wind, {ref_o}).", ""]
        fm = flies_matrix(df)
        for (a, b), s in fm.items():
            if s:
                L.append(f"- **{a}** flies, **{b}** does not ({len(s)}): {_list(s)}")
        if not any(fm.values()):
            L.append("- every controller flies the same sets.")
        L.append("")
    path = out / "report.md"
    from .store import _atomic_write_bytes

    _atomic_write_bytes(path, ("\n".join(L) + "\n").encode())
    return path


def _description(name: str) -> str:
    """The report's "what" of controller ``name`` ("" for a name known here no more)."""
    try:
        preset = controller_preset(name)
    except ImportError:  # a registered kind whose module cannot be imported here
        preset = None
    return "" if preset is None else preset.description


def _kind(df, c, col) -> str:
    return ", ".join(sorted(df.loc[df["controller"] == c, col].dropna().unique()))


def run_compare(spec, out: str | Path, *, command: str | None = None, **kw):
    """Fly the comparison ``spec`` into ``out`` (:func:`run_sweep`, ``kw`` as there:
    ``workers``, ``resume``, ``progress``, ...), then write ``out/report.md``.
    Returns (SweepReport, report path)."""
    from .driver import run_sweep

    rep = run_sweep(spec, out, **kw)
    return rep, write_report(out, command=command)


def _atomic_savefig(fig, path, **kw) -> None:
    """``fig.savefig`` into a temporary file renamed onto ``path`` (never a half-written figure;
    an OSError is an OutputError naming the path)."""
    from ..analysis.io import atomic_write

    atomic_write(path, lambda p: fig.savefig(p, **kw))
