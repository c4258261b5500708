"""Interactive campaign report (``octoftc sweep-report DIR``): one self-contained HTML file.

The page holds three plotly figures and a table:

* **survivability map**: the ring diagrams of :func:`octoftc.campaign.plots.survivability_map`
  (one ring per fault set, rotors at their azimuths seen from above, body x up; healthy rotors
  filled by spin direction; the ring coloured by the set's outcome category), with a hover
  tooltip per set: predicted mode, classification, outcome category, runs survived, position
  RMS error, largest tilt and the failure reason. Clicking a ring shows the command that
  reflies the set and jumps to its table row.
* **error distributions by set size**: position RMS error of the surviving runs, the largest
  tilt of all runs, and the fraction of runs survived, per number of healthy rotors;
  plotly dropdown menus filter them by effectiveness level, onset time, and (when the
  results have the columns) detector ``fdi`` and controller ``controller``.
* **one row per set** with its numbers, the ``octoftc sweep`` command that reflies exactly
  its runs (bit for bit, as a sweep is), and the scenario TOML of its worst run (a download
  link) with the ``octoftc run`` / ``octoftc animate`` commands that fly and draw it.

plotly.js is embedded (the file works offline); ``cdn=True`` links it from the plotly CDN.
"""

from __future__ import annotations

import html
import json
import math
import shlex
import urllib.parse
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .plots import CASE_MASKS, CATEGORIES, COLOURS, set_categories

#: Filter dimensions of the distribution figure: (column, dropdown label, value format).
FILTERS = (("effectiveness_level", "effectiveness", "{:g}"), ("onset_s", "onset [s]", "{:g}"),
           ("fdi", "detector", "{}"), ("controller", "controller", "{}"))

_CAT_TEXT = {k: t for k, _, t in CATEGORIES}
_RING_R = 0.62
_STEP = 2.0


def _require_plotly():
    try:
        import plotly  # noqa: F401
        import plotly.graph_objects as go
    except ImportError:
        raise ConfigError("octoftc sweep-report needs plotly: pip install 'octoftc[report]'", field="plotly") from None
    return go


def _num(v) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _fmt(v, spec: str, none: str = "n/a") -> str:
    f = _num(v)
    return none if f is None else format(f, spec)


# -- refly commands ------------------------------------------------------------------------
#: The comparison axes of a spec and the result column of each.
AXES = (("controllers", "controller", "--controllers"), ("winds", "wind_preset", "--wind"), ("fdis", "fdi", "--fdi"))


def _f(v) -> str:
    """A float as a CLI argument that parses back to the same float (repr, not :g)."""
    return repr(float(v))


def _sweep_args(spec: dict) -> list[str]:
    """The sweep-wide options of a stored spec as CLI arguments (not the fault set, not the
    axes): every option of ``octoftc sweep`` that decides a run."""
    a = ["--scenario", str(spec.get("scenario", "case1"))]
    if spec.get("duration_s") is not None:
        a += ["--duration", _f(spec["duration_s"])]
    if spec.get("after_s") is not None:
        a += ["--after", _f(spec["after_s"])]
    if spec.get("fdi_delay_s"):
        a += ["--fdi-delay", _f(spec["fdi_delay_s"])]
    if spec.get("wind") is False:
        a.append("--no-wind")
    if spec.get("noise") is False:
        a.append("--no-noise")
    if spec.get("rotor_speed_max_rpm") is not None:
        a += ["--rotor-speed-max", _f(spec["rotor_speed_max_rpm"])]
    if spec.get("sequence_s") is not None:
        a += ["--sequence", _f(spec["sequence_s"])]
    if spec.get("start"):
        a += ["--start", str(spec["start"])]
    return a


def is_comparison(spec: dict) -> bool:
    """A spec with a controller or wind axis (``octoftc compare``)."""
    return bool(spec.get("controllers") or spec.get("winds"))


def refly_sweep_command(label: str, g, spec: dict, axis: dict | None = None) -> str:
    """The command flying exactly the runs of one set (same levels, onsets, seeds, and the
    values ``axis`` of the comparison axes: ``{"controller": ..., "wind_preset": ..., "fdi": ...}``):
    ``octoftc sweep`` with every option of the stored spec, or ``octoftc compare`` for a
    comparison (a spec with controllers or winds)."""
    axis = axis or {}
    levels = ",".join(_f(v) for v in sorted(g["effectiveness_level"].unique()))
    onsets = ",".join(_f(v) for v in sorted(g["onset_s"].unique()))
    seeds = sorted(int(s) for s in g["seed"].unique())
    seed_args = ["--seed", str(seeds[0]), "--seeds", str(seeds[-1] - seeds[0] + 1)]
    if is_comparison(spec):
        args = ["octoftc", "compare", "--healthy", label, "--onset", onsets, *seed_args,
                "--scenario", str(spec.get("scenario", "case1"))]
        if spec.get("duration_s") is not None:
            args += ["--duration", _f(spec["duration_s"])]
        if spec.get("after_s") is not None:
            args += ["--after", _f(spec["after_s"])]
    else:
        args = ["octoftc", "sweep", "--healthy", label, "--effectiveness", levels, "--onset", onsets,
                *seed_args] + _sweep_args(spec)
    for key, col, opt in AXES:
        if spec.get(key):
            vals = [axis[col]] if col in axis else list(spec[key])
            args += [opt, ",".join(str(v) for v in vals)]
    args += ["--out", f"out/refly/{label}"]
    return " ".join(shlex.quote(a) for a in args)


def _worst_run(g):
    """The run of a set shown in its TOML link: the first diverged run, else the largest RMS."""
    div = g[~g["completed"].astype(bool)]
    if len(div):
        return div.iloc[0]
    rms = g["position_rms_error_m"].astype(float)
    if rms.notna().any():
        return g.loc[rms.idxmax()]
    return g.iloc[0]


def run_scenario_toml(spec_json: dict | None, run_index: int) -> str | None:
    """The scenario TOML of one run of a sweep (as ``spec.scenario_for``, with the log on),
    or None when the sweep's base scenario cannot be resolved here."""
    if not spec_json:
        return None
    from ..scenarios.schema import scenario_to_toml
    from .spec import spec_from_json

    try:
        spec = spec_from_json(json.dumps(spec_json))
        if not 0 <= run_index < spec.n_runs:
            return None
        sc = spec.scenario_for(spec.runs[run_index]).model_copy(update={"log_every": 1})
    except (ConfigError, KeyError, TypeError, ValueError):
        return None
    return scenario_to_toml(sc)


# -- set summaries ----------------------------------------------------------------------------
def set_summaries(df, spec: dict | None = None, axis: dict | None = None, group: int | None = None) -> list[dict]:
    """One record per fault set (in the order of first appearance): category, counts and
    statistics, the tooltip text and the refly commands. ``df`` holds one value of each
    comparison axis, ``axis`` (see :func:`axis_groups`); ``group`` numbers its table rows."""
    cats = set_categories(df.assign(mask=df["set"]))  # keyed by the set label (masks and case names)
    out = []
    for label in dict.fromkeys(df["set"]):
        g = df[df["set"] == label]
        cat, frac = cats[label]
        ok = g["completed"].astype(bool)
        rms = g.loc[ok, "position_rms_error_m"].astype(float).dropna()
        tilt = g["tilt_largest_deg"].astype(float).dropna()
        reasons = [r for r in g.loc[~ok, "failure_reason"].dropna().unique() if r]
        modes = sorted(set(str(m) for m in g["mode"].dropna()))
        first = g.iloc[0]
        worst = _worst_run(g)
        rec = {
            "set": str(label), "mask": str(first["mask"]), "n_healthy": int(first["n_healthy"]),
            "category": cat, "category_text": _CAT_TEXT.get(cat, cat), "colour": COLOURS.get(cat, "#cccccc"),
            "n_runs": int(len(g)), "n_survived": int(ok.sum()), "fraction_survived": float(frac),
            "mode_predicted": str(first["mode_predicted"]), "modes_flown": modes,
            "predicted": str(first["predicted"]), "classification_reason": str(first["classification_reason"]),
            "rms_median_m": float(rms.median()) if len(rms) else None,
            "rms_max_m": float(rms.max()) if len(rms) else None,
            "tilt_max_deg": float(tilt.max()) if len(tilt) else None,
            "failure_reason": reasons[0] if reasons else "",
            "failure_time_s": _num(worst["failure_time_s"]) if not bool(worst["completed"]) else None,
            "worst_run_index": int(worst["run_index"]), "worst_run_id": str(worst["run_id"]),
            "case": CASE_MASKS.get(str(label)) or (str(label) if str(label).startswith("case") else ""),
        }
        rec["sweep_command"] = refly_sweep_command(str(label), g, spec or {}, axis)
        rec["row_id"] = f"set-{label}" if group is None else f"set-{group}-{label}"
        rec["n_no_design"] = int((g["outcome"] == "no-design").sum()) if "outcome" in g.columns else 0
        rec["run_command"] = (f"octoftc run refly-{label}.toml --out out/refly/{label} && "
                              f"octoftc animate out/refly/{label} --out out/refly/{label}/flight.mp4")
        rec["tooltip"] = tooltip(rec)
        out.append(rec)
    return out


def tooltip(rec: dict) -> str:
    """The hover text of a set (plotly hovertext; <br> separates lines)."""
    rms = "n/a (no surviving run with metrics)" if rec["rms_median_m"] is None else (
        f"{rec['rms_median_m']:.4f} m median" + ("" if rec["n_survived"] < 2 else f", {rec['rms_max_m']:.4f} m max"))
    lines = [f"<b>set {html.escape(rec['set'])}</b>" + (f" ({html.escape(rec['case'])})" if rec["case"] else ""),
             f"healthy rotors: {rec['n_healthy']}",
             f"mode: {html.escape(rec['mode_predicted'])}" + (
                 f" (flown: {', '.join(rec['modes_flown'])})" if rec["modes_flown"] and rec["modes_flown"] != [
                     rec["mode_predicted"]] else ""),
             f"classification: {html.escape(rec['predicted'])}",
             f"outcome: {html.escape(rec['category_text'])}",
             f"survived: {rec['n_survived']} of {rec['n_runs']} runs" + (
                 f" ({rec['n_no_design']} not flown: no design)" if rec.get("n_no_design") else ""),
             f"position RMS: {rms}",
             f"largest tilt: {_fmt(rec['tilt_max_deg'], '.2f')} deg",
             f"failure: {html.escape(rec['failure_reason']) if rec['failure_reason'] else 'none'}",
             "click: refly command"]
    return "<br>".join(lines)


# -- figures --------------------------------------------------------------------------------
def _ring_layout(sets: list[dict], ncol: int) -> tuple[dict, list, float]:
    """Centres of the rings (grouped by size, most healthy first) and the group headings."""
    by_size: dict[int, list[dict]] = {}
    for r in sets:
        by_size.setdefault(r["n_healthy"], []).append(r)
    centres, heads = {}, []
    y = 0.0
    for k in sorted(by_size, reverse=True):
        group = by_size[k]
        n_ok = sum(1 for r in group if r["fraction_survived"] == 1.0)
        heads.append((y, f"{k} healthy rotor{'s' if k > 1 else ''}: {n_ok} of {len(group)} sets survive"))
        y -= 1.35
        for j, r in enumerate(group):
            col, row = j % ncol, j // ncol
            centres[r["set"]] = (col * _STEP, y - row * _STEP)
        y -= _STEP * (math.ceil(len(group) / ncol) - 1) + 1.45
    return centres, heads, y


def survivability_figure(sets: list[dict], azimuth_deg, spin, ncol: int = 14, offset: int = 0):
    """Plotly ring diagrams: per category a filled-ring trace (legend) and a hover trace (one
    point per set, its tooltip and its index in ``sets`` as customdata); then the rotor traces."""
    go = _require_plotly()
    az = np.deg2rad(np.asarray(azimuth_deg, float))
    sizes = [r["n_healthy"] for r in sets]
    ncol = max(4, min(ncol, max(sizes.count(k) for k in set(sizes))))
    centres, heads, y_end = _ring_layout(sets, ncol)
    fig = go.Figure()
    circ = np.linspace(0, 2 * np.pi, 33)
    index = {r["set"]: offset + i for i, r in enumerate(sets)}
    for key, colour, text in CATEGORIES:
        members = [r for r in sets if r["category"] == key]
        if not members:
            continue
        xs, ys = [], []
        for r in members:
            cx, cy = centres[r["set"]]
            xs += list(cx + 1.32 * _RING_R * np.sin(circ)) + [None]
            ys += list(cy + 1.32 * _RING_R * np.cos(circ)) + [None]
        fig.add_trace(go.Scatter(x=xs, y=ys, mode="lines", fill="toself", fillcolor=colour,
                                 line=dict(color="#555555", width=0.6), name=f"{text} ({len(members)})",
                                 legendgroup=key, hoverinfo="skip", meta="ring"))
        fig.add_trace(go.Scatter(
            x=[centres[r["set"]][0] for r in members], y=[centres[r["set"]][1] for r in members], mode="markers",
            marker=dict(size=34, color=colour, opacity=0.0), hovertext=[r["tooltip"] for r in members],
            hoverinfo="text", customdata=[index[r["set"]] for r in members], name=f"{key} sets",
            legendgroup=key, showlegend=False, meta="hover"))
    # rotors
    pts = {"plus": ([], []), "minus": ([], []), "failed": ([], [])}
    for r in sets:
        cx, cy = centres[r["set"]]
        for i, ch in enumerate(r["mask"]):
            x, y = cx + _RING_R * math.sin(az[i]), cy + _RING_R * math.cos(az[i])
            k = "failed" if ch != "1" else ("plus" if spin[i] > 0 else "minus")
            pts[k][0].append(x)
            pts[k][1].append(y)
    for k, name, marker in (("plus", "healthy rotor, spin +", dict(size=9, color="#111111")),
                            ("minus", "healthy rotor, spin -", dict(size=9, color="#ffffff",
                                                                    line=dict(color="#111111", width=1.2))),
                            ("failed", "failed rotor", dict(size=5, color="#999999"))):
        fig.add_trace(go.Scatter(x=pts[k][0], y=pts[k][1], mode="markers", marker=marker, name=name,
                                 hoverinfo="skip", meta="rotor"))
    labelled = [r for r in sets if r["case"]]
    if labelled:
        fig.add_trace(go.Scatter(x=[centres[r["set"]][0] for r in labelled],
                                 y=[centres[r["set"]][1] for r in labelled], mode="text",
                                 text=[CASE_MASKS.get(r["set"], r["case"]) for r in labelled],
                                 textfont=dict(size=10, color="#000000"), hoverinfo="skip", showlegend=False,
                                 name="case labels", meta="label"))
    for y, text in heads:
        fig.add_annotation(x=-1.0, y=y, text=f"<b>{html.escape(text)}</b>", showarrow=False, xanchor="left",
                           font=dict(size=12))
    width_units = ncol * _STEP + 0.8
    height_units = -y_end + 1.4
    px_per_unit = min(1150.0 / width_units, 60.0)  # about the page width, at most 60 px per unit
    fig.update_layout(
        height=int(height_units * px_per_unit) + 90, width=int(width_units * px_per_unit) + 20,
        margin=dict(l=10, r=10, t=70, b=10),
        xaxis=dict(visible=False, range=[-1.4, ncol * _STEP - 0.6]),
        yaxis=dict(visible=False, range=[y_end - 0.2, 1.2], scaleanchor="x", scaleratio=1),
        legend=dict(orientation="h", yanchor="bottom", y=1.0, x=0.0, font=dict(size=11)),
        plot_bgcolor="#ffffff", paper_bgcolor="#ffffff", hovermode="closest")
    return fig


def _filter_values(df) -> list[tuple[str, str, list]]:
    """The filter dimensions present in ``df`` with their values (all of them, sorted)."""
    out = []
    for col, label, fmt in FILTERS:
        if col not in df.columns:
            continue
        vals = sorted(v for v in df[col].dropna().unique())
        if not vals or (col in ("fdi", "controller") and len(vals) < 2):  # a detector/controller filter only
            continue                                                      # when the sweep compares several
        out.append((col, label, [(v, fmt.format(v)) for v in vals]))
    return out


def distribution_figure(df):
    """Box plots per number of healthy rotors (position RMS of surviving runs, largest tilt of
    all runs) and the fraction survived, with a dropdown per filter dimension. The buttons
    carry the filter value in ``args``; the page's script applies all filters together."""
    go = _require_plotly()
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=1, cols=3, column_widths=[0.4, 0.4, 0.2], horizontal_spacing=0.07,
                        subplot_titles=("position RMS error after the climb, surviving runs [m]",
                                        "largest tilt, all runs [deg]", "runs survived [%]"))
    ok = df["completed"].astype(bool)
    sizes = sorted(df["n_healthy"].unique(), reverse=True)
    cats = [f"{k} healthy" for k in sizes]
    x_ok = [f"{k} healthy" for k in df.loc[ok, "n_healthy"]]
    fig.add_trace(go.Box(x=x_ok, y=df.loc[ok, "position_rms_error_m"].astype(float).tolist(), name="position RMS",
                         boxpoints="all", jitter=0.4, pointpos=0, marker=dict(size=3, color="#377eb8"),
                         line=dict(color="#1f4e79"), showlegend=False, meta="rms"), row=1, col=1)
    fig.add_trace(go.Box(x=[f"{k} healthy" for k in df["n_healthy"]],
                         y=df["tilt_largest_deg"].astype(float).tolist(), name="largest tilt", boxpoints="all",
                         jitter=0.4, pointpos=0, marker=dict(size=3, color="#984ea3"), line=dict(color="#5e2f66"),
                         showlegend=False, meta="tilt"), row=1, col=2)
    frac = [100.0 * float(ok[df["n_healthy"] == k].mean()) for k in sizes]
    fig.add_trace(go.Bar(x=cats, y=frac, marker_color="#4daf4a", name="survived", showlegend=False,
                         text=[f"{v:.0f}" for v in frac], textposition="outside", meta="survived"), row=1, col=3)
    fig.update_yaxes(type="log", row=1, col=1)
    fig.update_yaxes(range=[0, 112], row=1, col=3)
    for c in (1, 2, 3):
        fig.update_xaxes(categoryorder="array", categoryarray=cats, row=1, col=c)
    menus = []
    for k, (col, label, vals) in enumerate(_filter_values(df)):
        buttons = [dict(label=f"{label}: all", method="skip", args=[{"filter": col, "value": None}])]
        buttons += [dict(label=f"{label}: {text}", method="skip", args=[{"filter": col, "value": _jsonable(v)}])
                    for v, text in vals]
        menus.append(dict(buttons=buttons, direction="down", showactive=True, active=0, x=0.0 + 0.2 * k, y=1.32,
                          xanchor="left", yanchor="top", name=col, pad=dict(t=2, b=2)))
    fig.update_layout(updatemenus=menus, height=520, margin=dict(l=50, r=20, t=130, b=50),
                      title=dict(text="Error distributions by number of healthy rotors (filters: dropdowns)",
                                 font=dict(size=14), y=0.99))
    return fig


def _jsonable(v):
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    return v


def _rows_json(df) -> list[dict]:
    cols = ["n_healthy", "completed", "position_rms_error_m", "tilt_largest_deg"] + [
        c for c, _, _ in FILTERS if c in df.columns]
    rows = []
    for rec in df[cols].to_dict("records"):
        rows.append({k: (None if isinstance(v, float) and not math.isfinite(v) else _jsonable(v))
                     for k, v in rec.items()})
    return rows


# -- the page ---------------------------------------------------------------------------------
_SCRIPT = r"""
(function () {
  var SETS = %(sets)s;
  var ROWS = %(rows)s;
  var MAPS = %(maps)s;
  var distDiv = document.getElementById('distribution');
  var box = document.getElementById('refly');
  function show(i) {
    var s = SETS[i];
    box.textContent = s.sweep_command;
    document.getElementById('refly-set').textContent = 'set ' + s.set + ': ';
    var row = document.getElementById(s.row_id);
    if (row) { row.classList.add('hit'); setTimeout(function () { row.classList.remove('hit'); }, 2500); }
  }
  MAPS.forEach(function (id) {
    var mapDiv = document.getElementById(id);
    if (mapDiv && mapDiv.on) {
      mapDiv.on('plotly_click', function (ev) {
        if (ev && ev.points && ev.points.length && ev.points[0].customdata !== undefined) {
          show(ev.points[0].customdata);
        }
      });
    }
  });
  var active = {};
  function apply() {
    var sizes = distDiv.data[2].x;
    var rmsX = [], rmsY = [], tiltX = [], tiltY = [], n = {}, nOk = {};
    ROWS.forEach(function (r) {
      for (var k in active) { if (active[k] !== null && r[k] !== active[k]) { return; } }
      var lab = r.n_healthy + ' healthy';
      n[lab] = (n[lab] || 0) + 1;
      if (r.completed) {
        nOk[lab] = (nOk[lab] || 0) + 1;
        if (r.position_rms_error_m !== null) { rmsX.push(lab); rmsY.push(r.position_rms_error_m); }
      }
      if (r.tilt_largest_deg !== null) { tiltX.push(lab); tiltY.push(r.tilt_largest_deg); }
    });
    var frac = sizes.map(function (s) { return n[s] ? 100 * (nOk[s] || 0) / n[s] : null; });
    var txt = frac.map(function (f) { return f === null ? 'no runs' : f.toFixed(0); });
    Plotly.restyle(distDiv, {x: [rmsX, tiltX], y: [rmsY, tiltY]}, [0, 1]);
    Plotly.restyle(distDiv, {y: [frac], text: [txt]}, [2]);
    var total = 0; for (var s in n) { total += n[s]; }
    document.getElementById('filter-count').textContent = total + ' of ' + ROWS.length + ' runs shown';
  }
  if (distDiv && distDiv.on) {
    distDiv.on('plotly_buttonclicked', function (ev) {
      var a = ev.button.args[0];
      active[a.filter] = a.value;
      apply();
    });
  }
  window.octoftcReport = {sets: SETS, rows: ROWS, applyFilter: function (col, value) { active[col] = value; apply(); }};
})();
"""

_CSS = """
body { font-family: system-ui, sans-serif; margin: 1.2em; color: #222; }
h1 { font-size: 1.4em; margin-bottom: 0.2em; } h2 { font-size: 1.15em; margin-top: 1.6em; }
table { border-collapse: collapse; font-size: 0.85em; }
td, th { border: 1px solid #ccc; padding: 3px 6px; vertical-align: top; }
th { background: #f0f0f0; } code, pre { font-size: 0.95em; } .sw { display: inline-block; width: 0.9em; height: 0.9em;
border: 1px solid #555; border-radius: 50%; vertical-align: middle; } tr.hit { background: #fff3b0; }
#reflybox { background: #f6f6f6; border: 1px solid #ddd; padding: 0.5em; } .meta { color: #555; font-size: 0.9em; }
"""


def sweep_vehicle(spec: dict):
    """The vehicle of a stored spec: from its resolved scenario (as the runs flew it), never
    from the scenario file as it is now (moved or edited since); storm8 without a spec."""
    if spec.get("resolved"):
        from ..scenarios.schema import parse_scenario

        return parse_scenario(spec["resolved"], source="resolved scenario of the sweep (sweep.json)").vehicle
    if not spec:
        return "storm8"
    from ..scenarios.builtin import resolve_scenario

    return resolve_scenario(spec.get("scenario", "case1")).vehicle


def axis_groups(df, spec: dict) -> list[tuple[dict, object]]:
    """The rows split by the comparison axes (controller, wind preset, detector) that hold
    more than one value, or that the spec declares: [(axis values, rows)] in order of first
    appearance; one group ``({}, df)`` without axes. A set's category and counts are never
    merged over controllers or detectors."""
    cols = [col for key, col, _ in AXES if col in df.columns and (spec.get(key) or df[col].nunique() > 1)]
    if not cols:
        return [({}, df)]
    out = []
    for key, g in df.groupby(cols, sort=False, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        out.append(({c: (None if v != v else v) for c, v in zip(cols, key)}, g))
    return out


def axis_title(axis: dict) -> str:
    names = {"controller": "controller", "wind_preset": "wind", "fdi": "detector"}
    return ", ".join(f"{names[c]} {v}" for c, v in axis.items())


def run_count_text(n_rows: int, n_sets_done: int, spec: dict, folder: str) -> str:
    """'N runs of M fault sets', or for an interrupted sweep 'N of T runs, M of S fault sets
    (interrupted; --resume)'."""
    total, total_sets = None, None
    if spec:
        try:
            from .spec import spec_from_json

            sp = spec_from_json(json.dumps(spec))
            total, total_sets = sp.n_runs, len(sp.sets)
        except (ConfigError, KeyError, TypeError, ValueError):
            pass
    if total is None or n_rows >= total:
        return f"{n_rows} runs of {n_sets_done} fault sets"
    cmd = "compare" if is_comparison(spec) else "sweep"
    return (f"{n_rows} of {total} runs, {n_sets_done} of {total_sets} fault sets (interrupted; continue with "
            f"<code>octoftc {cmd} --out {html.escape(folder)} --resume</code>)")


def _table_row(r: dict, toml_text: str | None) -> str:
    if toml_text is not None:
        href = "data:application/toml;charset=utf-8," + urllib.parse.quote(toml_text)
        toml_cell = (f'<a download="refly-{html.escape(r["set"])}.toml" href="{href}">refly-'
                     f'{html.escape(r["set"])}.toml</a> (run {html.escape(r["worst_run_id"])}), then<br>'
                     f'<code>{html.escape(r["run_command"])}</code>')
    else:
        toml_cell = "(the sweep's base scenario cannot be resolved here: use the sweep command)"
    survived = f'{r["n_survived"]}/{r["n_runs"]}' + (f' ({r["n_no_design"]} no design)' if r.get("n_no_design")
                                                     else "")
    return (f'<tr id="{html.escape(r["row_id"])}"><td><code>{html.escape(r["set"])}</code>'
            f'{" " + html.escape(r["case"]) if r["case"] else ""}</td><td>{r["n_healthy"]}</td>'
            f'<td><span class="sw" style="background:{r["colour"]}"></span> {html.escape(r["category_text"])}</td>'
            f'<td>{html.escape(r["mode_predicted"])}</td><td>{html.escape(r["predicted"])}</td>'
            f'<td>{survived}</td><td>{_fmt(r["rms_median_m"], ".4f")}</td>'
            f'<td>{_fmt(r["tilt_max_deg"], ".2f")}</td><td>{html.escape(r["failure_reason"]) or "-"}</td>'
            f'<td><code>{html.escape(r["sweep_command"])}</code><br>{toml_cell}</td></tr>')


def build_report_html(df, manifest: dict | None = None, *, cdn: bool = False, vehicle=None,
                      title: str = "octoftc campaign report", folder: str = "DIR") -> str:
    """The report page of a result frame (as :func:`octoftc.campaign.store.load_results`
    returns it) as one HTML string.

    Parameters
    ----------
    df : pandas.DataFrame
        One row per run (columns of ``campaign.store.SCHEMA``; ``fdi`` and ``controller``
        are used as filters when present).
    manifest : dict or None
        The sweep's ``sweep.json`` (its ``spec`` gives the refly commands and TOMLs).
    cdn : bool
        Link plotly.js from its CDN instead of embedding it.
    vehicle : Vehicle, preset name or None
        Rotor layout of the ring diagrams (default: the sweep scenario's vehicle).
    """
    go = _require_plotly()  # noqa: F841
    import plotly

    if len(df) == 0:
        raise ConfigError("the sweep has no result rows to report", field="DIR")
    spec = (manifest or {}).get("spec") or {}
    from ..plant.vehicle import Vehicle, load_vehicle

    if vehicle is None:
        vehicle = sweep_vehicle(spec)
    veh = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    groups = axis_groups(df, spec)
    many = len(groups) > 1
    sets_of_group, sets = [], []
    for k, (axis, g) in enumerate(groups):
        recs = set_summaries(g, spec, axis, k if many else None)
        sets_of_group.append(recs)
        sets += recs
    n_rot = len(sets[0]["mask"])
    if n_rot != veh.n_rotors:
        raise ConfigError(f"the sweep's masks have {n_rot} rotors but the vehicle '{veh.name}' has {veh.n_rotors}",
                          field="vehicle", value=veh.name)
    tomls = {}
    for r in sets:
        text = run_scenario_toml(spec, r["worst_run_index"])
        if text is not None:
            tomls[r["row_id"]] = text
    js = "cdn" if cdn else True
    cfg = {"displaylogo": False, "responsive": True}
    map_ids, maps_html, tables_html = [], [], []
    offset = 0
    for k, ((axis, _), recs) in enumerate(zip(groups, sets_of_group)):
        div_id = f"survivability-{k}" if many else "survivability"
        fig_map = survivability_figure(recs, veh.azimuth_deg, veh.spin, offset=offset)
        offset += len(recs)
        head = f"<h3>{html.escape(axis_title(axis))}</h3>" if many else ""
        maps_html.append(head + fig_map.to_html(full_html=False, include_plotlyjs=js if k == 0 else False,
                                                div_id=div_id, config=cfg))
        map_ids.append(div_id)
        rows_html = [_table_row(r, tomls.get(r["row_id"])) for r in recs]
        tables_html.append(f"""{head}<table><thead><tr><th>set</th><th>healthy</th><th>outcome</th><th>mode</th>
<th>classification</th><th>survived</th><th>RMS median [m]</th><th>largest tilt [deg]</th><th>failure</th><th>refly</th>
</tr></thead>
<tbody>
{chr(10).join(rows_html)}
</tbody></table>""")
    fig_dist = distribution_figure(df)
    div_dist = fig_dist.to_html(full_html=False, include_plotlyjs=False, div_id="distribution", config=cfg)
    first = df.iloc[0]
    ok = df["completed"].astype(bool)
    n_ok = int(ok.sum())
    n_nd = int((df["outcome"] == "no-design").sum()) if "outcome" in df.columns else 0
    n_sets_done = len(dict.fromkeys(df["set"]))
    meta_bits = [run_count_text(len(df), n_sets_done, spec, folder)
                 + f"; {n_ok} survived, {len(df) - n_ok - n_nd} diverged"
                 + (f", {n_nd} not flown (no design)" if n_nd else ""),
                 f"scenario {html.escape(str(spec.get('scenario', first['scenario'])))}, vehicle "
                 f"{html.escape(veh.name)}",
                 f"{first['duration_s']:g} s at dt = {first['dt_s']:g} s, wind {'on' if first['wind'] else 'off'}, "
                 f"noise {'on' if first['noise'] else 'off'}, FDI delay {first['fdi_delay_s']:g} s",
                 f"effectiveness level(s) {', '.join(f'{v:g}' for v in sorted(df['effectiveness_level'].unique()))}; "
                 f"onset(s) {', '.join(f'{v:g}' for v in sorted(df['onset_s'].unique()))} s; "
                 f"{df['seed'].nunique()} seed(s)"]
    if many:
        meta_bits.append("one map and one table per " + ", ".join(
            {"controller": "controller", "wind_preset": "wind preset", "fdi": "detector"}[c] for c in groups[0][0]))
    if manifest:
        meta_bits.append(f"octoftc {html.escape(str(manifest.get('octoftc_version', '?')))}, sweep digest "
                         f"{html.escape(str(manifest.get('digest', '?')))}")
    safe_sets = [{k: r[k] for k in ("set", "sweep_command", "run_command", "category", "n_healthy", "row_id")}
                 for r in sets]
    script = _SCRIPT % {"sets": _script_json(safe_sets), "rows": _script_json(_rows_json(df)),
                        "maps": _script_json(map_ids)}
    div_map = "\n".join(maps_html)
    tables = "\n".join(tables_html)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<meta name="generator" content="octoftc sweep-report (plotly {plotly.__version__})">
<style>{_CSS}</style></head>
<body>
<h1>{html.escape(title)}</h1>
<p class="meta">{'<br>'.join(meta_bits)}</p>
<h2>Survivability map</h2>
<p class="meta">One ring per fault set, seen from above (body x up), grouped by the number of healthy rotors and
coloured by the outcome; hover a ring for its numbers, click it for the command that reflies it.</p>
<div id="reflybox"><b>refly</b> <span id="refly-set">(click a ring)</span><code id="refly"></code></div>
{div_map}
<h2>Error distributions by set size</h2>
<p class="meta" id="filter-count">{len(df)} of {len(df)} runs shown</p>
{div_dist}
<h2>Fault sets</h2>
<p class="meta">The sweep command flies the set's runs again (a sweep is bit for bit reproducible); the TOML is the
scenario of the set's worst run (the first diverged one, else the largest position RMS error) with the log on, for
<code>octoftc run</code> and <code>octoftc animate</code>.</p>
{tables}
<script>{script}</script>
</body></html>
"""


def _script_json(obj) -> str:
    """JSON safe inside a <script> element."""
    return json.dumps(obj).replace("</", "<\\/")


def write_sweep_report(sweep_dir: str | Path, out: str | Path | None = None, *, cdn: bool = False) -> Path:
    """Read a sweep folder (``load_results`` and ``sweep.json``) and write the report.

    Returns the path written (default ``DIR/report.html``)."""
    from .store import ResultStore, load_results

    d = Path(sweep_dir)
    if not d.exists():
        raise ConfigError(f"invalid sweep-report argument DIR = '{d}': the folder does not exist (give the --out "
                          "folder of `octoftc sweep`)",
                          field="DIR", value=str(d))
    from ..analysis.io import atomic_write, check_out_file

    out = Path(out) if out is not None else d / "report.html"
    if out.suffix.lower() not in (".html", ".htm"):
        raise ConfigError(f"invalid sweep-report option --out = '{out}': the file must end in .html",
                          field="--out", value=str(out))
    df = load_results(d)
    man = ResultStore(d if d.name != "results.parquet" else d.parent).read_manifest()
    check_out_file(out)  # before the work: an unwritable --out is exit 4 naming it
    text = build_report_html(df, man, cdn=cdn, title=f"octoftc campaign report: {d.name}", folder=str(d))
    return atomic_write(out, lambda p: p.write_text(text, encoding="utf-8"))
