"""Figures of a campaign (``octoftc sweep-plot DIR``).

* ``campaign_survivability.png``: one ring diagram per healthy-rotor set (the eight rotors
  at their azimuths, healthy ones filled and coloured by spin direction), grouped by the
  number of healthy rotors and coloured by the outcome; the sets of the paper's cases are
  labelled.
* ``campaign_error_by_set.png``: the distribution over seeds of the position RMS error and
  the largest tilt, per fault set (for sweeps of up to 24 sets, such as ``--healthy cases``).
* ``campaign_error_by_size.png``: position RMS error of every surviving run against the
  number of healthy rotors, coloured by the controllable mode.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

#: Outcome categories of a set, in legend order: (key, colour, legend text).
CATEGORIES = (
    ("full", "#4daf4a", "survived, full control (yaw held)"),
    ("no-yaw", "#377eb8", "survived, yaw given up (spinning)"),
    ("roll-only", "#984ea3", "survived, one moment axis (spinning)"),
    ("degraded", "#a6d8f0", "survived, degraded: RMS error > 0.1 m"),
    ("spin-survived", "#fdb462", "survived spinning, yaw cannot be balanced"),
    ("mixed", "#ffd92f", "survived some runs only"),
    ("fail-hover", "#e41a1c", "diverged although a level hover is feasible"),
    ("fail-spin", "#ff7f00", "diverged: yaw cannot be balanced (spin-only)"),
    ("fail-nohover", "#d0d0d0", "diverged: no level hover exists"),
    ("no-design", "#737373", "not flown: no controller design exists (outcome no-design)"),
)
COLOURS = {k: c for k, c, _ in CATEGORIES}

#: A surviving set whose median position RMS error is above this is "degraded" [m].
DEGRADED_RMS_M = 0.1

#: Healthy masks of the Table 4 cases (Case 2's mask with its partial effectiveness).
CASE_MASKS = {"11111111": "C1", "10111101": "C2*", "10100101": "C3", "00010011": "C4", "10001000": "C5"}


def set_categories(df) -> dict[str, tuple[str, float]]:
    """{mask: (category, fraction survived)} over all runs of each mask-labelled set."""
    out = {}
    for mask, g in df.groupby("mask"):
        frac = float(g["completed"].mean())
        if "outcome" in g.columns and (g["outcome"] == "no-design").all():  # never flown: not a divergence
            out[mask] = ("no-design", frac)
            continue
        pred = g["predicted"].iloc[0]
        mode = g["mode_predicted"].iloc[0]
        err = g["position_rms_error_m"].median()
        if frac == 1.0:
            if pred == "spin-only":
                cat = "spin-survived"
            elif err == err and err > DEGRADED_RMS_M:
                cat = "degraded"
            else:
                cat = mode if mode in COLOURS else "mixed"
        elif frac > 0.0:
            cat = "mixed"
        else:
            cat = {"hover": "fail-hover", "spin-only": "fail-spin"}.get(pred, "fail-nohover")
        out[mask] = (cat, frac)
    return out


def _ring(ax, cx, cy, r, mask, az_deg, spin, colour, label=None, frac=None):
    import matplotlib.patches as mp

    ax.add_patch(mp.Circle((cx, cy), r * 1.32, facecolor=colour, edgecolor="#555555", lw=0.5, zorder=1))
    ax.add_patch(mp.Circle((cx, cy), r, facecolor="none", edgecolor="#777777", lw=0.4, zorder=2))
    for i, ch in enumerate(mask):
        a = math.radians(az_deg[i])
        x, y = cx + r * math.sin(a), cy + r * math.cos(a)  # body x up, body y right
        if ch == "1":
            fc = "#111111" if spin[i] > 0 else "#ffffff"
            ax.add_patch(mp.Circle((x, y), r * 0.27, facecolor=fc, edgecolor="#111111", lw=0.8, zorder=3))
        else:
            ax.add_patch(mp.Circle((x, y), r * 0.12, facecolor="#999999", edgecolor="none", zorder=3))
    if label:
        ax.text(cx, cy, label, ha="center", va="center", fontsize=7, fontweight="bold", zorder=4)
    elif frac is not None and 0 < frac < 1:
        ax.text(cx, cy, f"{frac:.0%}", ha="center", va="center", fontsize=5.5, zorder=4)


def survivability_map(df, path: str | Path, vehicle: str = "storm8", ncol: int = 14) -> Path:
    """Ring diagrams of every mask in ``df`` grouped by size, coloured by outcome."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from ..plant.vehicle import load_vehicle

    veh = load_vehicle(vehicle)
    az, spin = list(veh.azimuth_deg), list(veh.spin)
    cats = set_categories(df)
    n = len(az)
    by_size: dict[int, list[str]] = {}
    for m in cats:
        by_size.setdefault(m.count("1"), []).append(m)
    sizes = sorted(by_size, reverse=True)
    rows = sum(math.ceil(len(by_size[k]) / ncol) for k in sizes)
    fig_h = 0.95 * rows + 0.45 * len(sizes) + 1.8
    fig, ax = plt.subplots(figsize=(ncol * 0.95, fig_h))
    ax.set_aspect("equal")
    ax.axis("off")
    y = 0.0
    step = 2.0
    for k in sizes:
        masks = sorted(by_size[k], reverse=True)
        n_ok = sum(1 for m in masks if cats[m][1] == 1.0)
        ax.text(-1.0, y, f"{k} healthy rotor{'s' if k > 1 else ''}: {n_ok} of {len(masks)} sets survive",
                fontsize=9, va="center", ha="left", fontweight="bold")
        y -= 1.35
        for j, m in enumerate(masks):
            col, row = j % ncol, j // ncol
            cat, frac = cats[m]
            _ring(ax, col * step, y - row * step, 0.62, m, az, spin, COLOURS[cat], CASE_MASKS.get(m), frac)
        y -= step * (math.ceil(len(masks) / ncol) - 1) + 1.45
    ax.set_xlim(-1.4, ncol * step - 0.6)
    ax.set_ylim(y - 0.2, 1.2)
    handles = [Patch(facecolor=c, edgecolor="#555555", label=t) for key, c, t in CATEGORIES
               if any(v[0] == key for v in cats.values())]
    handles += [plt.Line2D([], [], marker="o", ls="", mfc="#111111", mec="#111111", label="healthy rotor, spin +"),
                plt.Line2D([], [], marker="o", ls="", mfc="#ffffff", mec="#111111", label="healthy rotor, spin -"),
                plt.Line2D([], [], marker="o", ls="", mfc="#999999", mec="none", ms=4, label="failed rotor")]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=3, fontsize=8, frameon=False)
    first = df.iloc[0]
    ax.set_title(f"Survivability of {len(cats)} healthy-rotor sets ({n} rotors, seen from above, body x up)\n"
                 f"{first['duration_s']:g} s paper manoeuvre, wind {'on' if first['wind'] else 'off'}, noise "
                 f"{'on' if first['noise'] else 'off'}, {df['seed'].nunique()} seed(s), effectiveness level(s) "
                 f"{', '.join(f'{v:g}' for v in sorted(df['effectiveness_level'].unique()))}, fault onset "
                 f"{', '.join(f'{v:g}' for v in sorted(df['onset_s'].unique()))} s, FDI delay "
                 f"{first['fdi_delay_s']:g} s\n"
                 "C1, C3-C5: the Table 4 cases; C2*: Case 2's healthy set", fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _save_small(fig, path, dpi=100)
    plt.close(fig)
    return path


def _save_small(fig, path: Path, dpi: int) -> None:
    """Save as a palette PNG (few flat colours: a fraction of the RGBA size)."""
    import io

    from ..analysis.io import atomic_write

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    try:
        from PIL import Image

        buf.seek(0)
        im = Image.open(buf).convert("RGB").quantize(colors=96, dither=Image.Dither.NONE)
        atomic_write(path, lambda p: im.save(p, format="PNG", optimize=True))
    except ImportError:  # pragma: no cover (Pillow missing): keep the plain PNG
        atomic_write(path, lambda p: p.write_bytes(buf.getvalue()))


def error_by_set(df, path: str | Path) -> Path:
    """Box plots over seeds (one box per fault set) of the position RMS error and largest tilt."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(dict.fromkeys(df["set"]))
    fig, axes = plt.subplots(1, 2, figsize=(max(8.0, 1.2 * len(labels) + 4), 4.2))
    for ax, col, ylab in ((axes[0], "position_rms_error_m", "position RMS error after the climb [m]"),
                          (axes[1], "tilt_largest_deg", "largest tilt [deg]")):
        data, pos = [], []
        for i, lab in enumerate(labels):
            g = df[df["set"] == lab]
            v = g.loc[g["completed"], col].dropna().to_numpy(float)
            data.append(v if len(v) else np.array([np.nan]))
            pos.append(i)
            n_div = int((~g["completed"]).sum())
            if n_div:
                ax.annotate(f"{n_div} diverged", (i, 1.0), xycoords=("data", "axes fraction"), ha="center",
                            va="top", fontsize=7, color="#e41a1c")
        ax.boxplot(data, positions=pos, widths=0.55, showfliers=False)
        rng = np.random.default_rng(0)
        for i, v in zip(pos, data):
            ax.plot(i + rng.uniform(-0.15, 0.15, len(v)), v, ".", color="#377eb8", alpha=0.6, ms=4)
        ticks = [f"{lab}\n{int(df[df['set'] == lab]['completed'].sum())}/{int((df['set'] == lab).sum())} survived"
                 for lab in labels]
        ax.set_xticks(pos, ticks, rotation=30 if len(labels) > 6 else 0, fontsize=8)
        ax.set_ylabel(ylab)
        ax.grid(alpha=0.3, axis="y")
    first = df.iloc[0]
    fig.suptitle(f"Distribution over {df['seed'].nunique()} wind/noise seeds ({first['duration_s']:g} s, wind "
                 f"{'on' if first['wind'] else 'off'}, noise {'on' if first['noise'] else 'off'})", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _atomic_savefig(fig, path, dpi=120)
    plt.close(fig)
    return path


def error_by_size(df, path: str | Path) -> Path:
    """Position RMS error of every surviving run against the number of healthy rotors."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    ok = df[df["completed"] & df["position_rms_error_m"].notna()]
    rng = np.random.default_rng(0)
    for mode, colour in (("full", COLOURS["full"]), ("no-yaw", COLOURS["no-yaw"]),
                         ("roll-only", COLOURS["roll-only"])):
        for spin_only in (False, True):
            g = ok[(ok["mode_predicted"] == mode) & ((ok["predicted"] == "spin-only") == spin_only)]
            if len(g):
                lab = f"{mode}, yaw cannot be balanced" if spin_only else mode
                ax.plot(g["n_healthy"] + rng.uniform(-0.2, 0.2, len(g)), g["position_rms_error_m"],
                        "x" if spin_only else "o", ms=4 if spin_only else 3.5, color=colour, alpha=0.75,
                        label=f"{lab} ({len(g)} runs)")
    for mask, lab in CASE_MASKS.items():
        g = ok[(ok["mask"] == mask) & (ok["effectiveness_level"] == 1.0)]
        if len(g):
            ax.annotate(lab, (mask.count("1"), float(g["position_rms_error_m"].median())), fontsize=7,
                        xytext=(8, 0), textcoords="offset points", va="center")
    ax.set_yscale("log")
    ax.set_xlabel("healthy rotors")
    ax.set_ylabel("position RMS error after the climb [m]")
    ax.set_xticks(range(1, 9))
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("Tracking error of the surviving runs", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    _atomic_savefig(fig, path, dpi=120)
    plt.close(fig)
    return path


def make_figures(df, out_dir: str | Path, vehicle: str = "storm8", suffix: str = "") -> list[Path]:
    """Every figure that fits the sweep in ``df`` (``campaign_<kind><suffix>.png``); returns
    the paths written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    masks = df[df["set"] == df["mask"]]
    if len(masks) and masks["mask"].nunique() > 1:
        paths.append(survivability_map(masks, out_dir / f"campaign_survivability{suffix}.png", vehicle))
        paths.append(error_by_size(masks, out_dir / f"campaign_error_by_size{suffix}.png"))
    if df["set"].nunique() <= 24:
        paths.append(error_by_set(df, out_dir / f"campaign_error_by_set{suffix}.png"))
    return paths


def _atomic_savefig(fig, path, **kw) -> None:
    """``fig.savefig`` into a temporary file renamed onto ``path`` (never a half-written figure;
    an OSError is an OutputError naming the path)."""
    from ..analysis.io import atomic_write

    atomic_write(path, lambda p: fig.savefig(p, **kw))
