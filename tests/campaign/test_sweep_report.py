"""The interactive campaign report (octoftc sweep-report): traces, tooltips, refly commands,
offline file, CLI. The browser check is test_sweep_report_browser.py."""

from __future__ import annotations

import json
import re
import shlex

import numpy as np
import pytest

pytest.importorskip("plotly")

from octoftc.campaign import report_html as R  # noqa: E402
from octoftc.campaign.plots import set_categories  # noqa: E402
from octoftc.campaign.executors import InlineExecutor  # noqa: E402

HEALTHY = "11111110,10001000,11000000,case2"




def make_small_sweep(out):
    """4 sets (one diverging, Case 2 with partial effectiveness) x 2 levels x 2 onsets, 2 s."""
    from octoftc.campaign import build_spec, run_sweep

    spec = build_spec(healthy=HEALTHY, effectiveness="1,0.6", onsets="0,1", duration_s=2.0, after_s=0.5)
    run_sweep(spec, out, executor=InlineExecutor())
    return spec


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    from octoftc.campaign.store import ResultStore, load_results

    d = tmp_path_factory.mktemp("sweep")
    spec = make_small_sweep(d)
    return d, spec, load_results(d), ResultStore(d).read_manifest()


def plotly_figures(text: str) -> dict:
    """{div id: (traces, layout)} parsed from the Plotly.newPlot calls of a page."""
    out = {}
    dec = json.JSONDecoder()
    for m in re.finditer(r'Plotly\.newPlot\(\s*"([^"]+)",\s*', text):
        traces, end = dec.raw_decode(text, m.end())
        rest = text[end:].lstrip().lstrip(",").lstrip()
        layout, _ = dec.raw_decode(rest)
        out[m.group(1)] = (traces, layout)
    return out


def test_one_trace_per_category_and_rotor_kind(sweep):
    d, spec, df, man = sweep
    text = R.build_report_html(df, man)
    figs = plotly_figures(text)
    assert set(figs) == {"survivability", "distribution"}
    traces, layout = figs["survivability"]
    cats = {k: v[0] for k, v in set_categories(df.assign(mask=df["set"])).items()}
    present = sorted(set(cats.values()))
    assert len(present) >= 2  # the small sweep has survivors and a divergence
    rings = [t for t in traces if t.get("meta") == "ring"]
    hovers = [t for t in traces if t.get("meta") == "hover"]
    rotors = [t for t in traces if t.get("meta") == "rotor"]
    assert len(rings) == len(hovers) == len(present)
    assert sorted(t["legendgroup"] for t in hovers) == present
    assert [t["name"] for t in rotors] == ["healthy rotor, spin +", "healthy rotor, spin -", "failed rotor"]
    # one hover point per set, in the trace of its category; rotor markers: 8 per set
    assert sum(len(t["x"]) for t in hovers) == df["set"].nunique()
    for t in hovers:
        assert all(cats[R.set_summaries(df)[i]["set"]] == t["legendgroup"] for i in t["customdata"])
    masks = df.drop_duplicates("set")["mask"]
    n_healthy = sum(m.count("1") for m in masks)
    assert len(rotors[0]["x"]) + len(rotors[1]["x"]) == n_healthy
    assert len(rotors[2]["x"]) == 8 * len(masks) - n_healthy
    # distribution: RMS, tilt, survived fraction
    dtr, dlay = figs["distribution"]
    assert [t["meta"] for t in dtr] == ["rms", "tilt", "survived"]
    ok = df["completed"]
    assert len(dtr[0]["y"]) == int(ok.sum()) and len(dtr[1]["y"]) == len(df)
    for lab, frac in zip(dtr[2]["x"], dtr[2]["y"]):
        k = int(lab.split()[0])
        assert frac == pytest.approx(100 * ok[df["n_healthy"] == k].mean())


def test_tooltips_hold_the_set_values(sweep):
    d, spec, df, man = sweep
    traces, _ = plotly_figures(R.build_report_html(df, man))["survivability"]
    tips = {}
    for t in traces:
        if t.get("meta") == "hover":
            for tip in t["hovertext"]:
                tips[re.search(r"set (\S+)</b>", tip).group(1)] = tip
    assert set(tips) == set(df["set"])
    for label, g in df.groupby("set"):
        tip = tips[label]
        assert f"mode: {g['mode_predicted'].iloc[0]}" in tip
        assert f"classification: {g['predicted'].iloc[0]}" in tip
        assert f"survived: {int(g['completed'].sum())} of {len(g)} runs" in tip
        assert f"largest tilt: {g['tilt_largest_deg'].max():.2f} deg" in tip
        rms = g.loc[g["completed"], "position_rms_error_m"].dropna()
        if len(rms):
            assert f"position RMS: {rms.median():.4f} m median" in tip
        if not g["completed"].all():
            reason = g.loc[~g["completed"], "failure_reason"].iloc[0]
            assert reason and f"failure: {reason}" in tip
        else:
            assert "failure: none" in tip
    assert "diverged" in df["outcome"].values  # the sweep exercises the failure text


def test_filters_by_effectiveness_onset_and_optional_columns(sweep):
    d, spec, df, man = sweep
    _, lay = plotly_figures(R.build_report_html(df, man))["distribution"]
    menus = {m["name"]: m for m in lay["updatemenus"]}
    assert set(menus) == {"effectiveness_level", "onset_s"}
    assert [b["args"][0]["value"] for b in menus["effectiveness_level"]["buttons"]] == [None, 0.6, 1.0]
    assert [b["args"][0]["value"] for b in menus["onset_s"]["buttons"]] == [None, 0.0, 1.0]
    df2 = df.assign(fdi=np.where(df["run_index"] % 2 == 0, "oracle", "thau"),
                    controller=np.where(df["run_index"] % 3 == 0, "smc", "indi"))
    text = R.build_report_html(df2, man)
    _, lay2 = plotly_figures(text)["distribution"]
    menus2 = {m["name"]: m for m in lay2["updatemenus"]}
    assert set(menus2) == {"effectiveness_level", "onset_s", "fdi", "controller"}
    assert [b["args"][0]["value"] for b in menus2["fdi"]["buttons"]] == [None, "oracle", "thau"]
    # the rows the page script filters carry those columns
    rows = json.loads(re.search(r"var ROWS = (\[.*?\]);\n", text).group(1))
    assert len(rows) == len(df2) and {r["fdi"] for r in rows} == {"oracle", "thau"}
    assert sum(r["effectiveness_level"] == 0.6 for r in rows) == int((df2["effectiveness_level"] == 0.6).sum())


def test_offline_by_default_cdn_on_request(sweep, tmp_path):
    d, spec, df, man = sweep
    off = R.write_sweep_report(d, tmp_path / "off.html")
    on = R.write_sweep_report(d, tmp_path / "on.html", cdn=True)
    t_off, t_on = off.read_text(), on.read_text()
    srcs_off = re.findall(r"<script[^>]*\ssrc=[\"']([^\"']+)", t_off)
    srcs_on = re.findall(r"<script[^>]*\ssrc=[\"']([^\"']+)", t_on)
    assert srcs_off == []  # plotly.js is inline
    import plotly.offline

    assert re.search(r"plotly\.js v\d+\.\d+\.\d+", t_off)  # the library itself is in the page
    assert plotly.offline.get_plotlyjs()[:2000] in t_off
    assert len(srcs_on) == 1 and srcs_on[0].startswith("https://cdn.plot.ly/")
    assert off.stat().st_size > 1_000_000 > on.stat().st_size


class _Stop(Exception):
    pass


def cli_spec(cmd: str, monkeypatch):
    """The SweepSpec that the command line ``cmd`` (octoftc sweep or compare) builds, parsed by
    the real CLI (run_sweep replaced by a stub: nothing is flown or written)."""
    from octoftc.campaign import driver
    from octoftc.cli import main

    got = {}

    def fake(spec, out, **kw):
        got["spec"] = spec
        raise _Stop

    monkeypatch.setattr(driver, "run_sweep", fake)
    args = shlex.split(cmd)
    assert args[0] == "octoftc" and args[1] in ("sweep", "compare")
    with pytest.raises(_Stop):
        main(args[1:] + ["--quiet"])
    return got["spec"]


def test_refly_commands_rebuild_the_same_runs(sweep, monkeypatch):
    from octoftc.scenarios.schema import parse_scenario
    from octoftc.sim.engine import simulate

    d, spec, df, man = sweep
    sets = R.set_summaries(df, man["spec"])
    by_run = {(r.label, r.level, r.onset_s, r.seed): r for r in spec.runs}
    for rec in sets:
        new = cli_spec(rec["sweep_command"], monkeypatch)
        assert new.n_runs == int((df["set"] == rec["set"]).sum())
        for run in new.runs:
            old = by_run[(run.label, run.level, run.onset_s, run.seed)]
            a = new.scenario_for(run).model_dump()
            b = spec.scenario_for(old).model_dump()
            a.pop("name"), b.pop("name")
            assert a == b
    # the TOML of the diverged set's worst run flies to the same end as its row
    rec = next(r for r in sets if r["failure_reason"])
    import tomllib

    text = R.run_scenario_toml(man["spec"], rec["worst_run_index"])
    sc = parse_scenario(tomllib.loads(text))
    assert sc.log_every == 1
    res = simulate(sc)
    row = df[df["run_index"] == rec["worst_run_index"]].iloc[0]
    assert not res.completed and not row["completed"]
    assert res.failure["reason"] == row["failure_reason"]
    assert res.failure["time_s"] == row["failure_time_s"]
    # and a surviving one to the same metrics
    rec = next(r for r in sets if not r["failure_reason"])
    res = simulate(parse_scenario(tomllib.loads(R.run_scenario_toml(man["spec"], rec["worst_run_index"]))))
    row = df[df["run_index"] == rec["worst_run_index"]].iloc[0]
    assert res.metrics["position_rms_error_m"] == row["position_rms_error_m"]
    assert rec["run_command"].startswith(f"octoftc run refly-{rec['set']}.toml")


def test_cli(sweep, tmp_path, capsys):
    from octoftc.cli import main

    d, *_ = sweep
    out = tmp_path / "r.html"
    assert main(["sweep-report", str(d), "--out", str(out)]) == 0
    assert out.is_file() and "wrote" in capsys.readouterr().out
    assert main(["sweep-report", str(d), "--out", str(tmp_path / "r.txt")]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["sweep-report", str(tmp_path / "none")]) == 2
    assert "DIR" in capsys.readouterr().err


# -- issue 25 -----------------------------------------------------------------------------
def _frame_of(spec):
    """The result columns the refly commands read, for every run of ``spec`` (nothing flown)."""
    import pandas as pd

    return pd.DataFrame([{"set": r.label, "effectiveness_level": r.level, "onset_s": r.onset_s, "seed": r.seed,
                          "controller": spec.controller_of(r), "wind_preset": spec.wind_of(r),
                          "fdi": r.fdi or spec.base.fdi.kind, "run_index": r.index} for r in spec.runs])


REFLY_SPECS = [
    dict(healthy="case4,10001000", sequence_s=1.0, onsets="0.5", duration_s=6.0, fdis="oracle,kalman",
         fdi_delay_s=0.01),
    dict(healthy="case4", start="auto", effectiveness="1,0.7", duration_s=2.5, after_s=0.3, seeds=2, seed=11,
         wind=False, noise=False, rotor_speed_max_rpm=9123.456789),
    dict(healthy="11111111,case5", onsets="0,0.25", duration_s=1.2345678, fdis="smo"),
    dict(healthy="case4", controllers="smc,px4", winds="paper-indoor,light", duration_s=2.0, after_s=0.5),
]


@pytest.mark.parametrize("kw", REFLY_SPECS)
def test_refly_command_keeps_every_option(kw, monkeypatch):
    """Item 2: the refly command dropped --sequence, --start, --fdi, --wind and the controller
    (and printed floats with :g). Parsed by the real CLI, it builds every run of the set with
    the same scenario (a run is a pure function of its scenario: bit for bit)."""
    from octoftc.campaign import build_spec
    from octoftc.campaign.compare import build_compare_spec

    spec = (build_compare_spec if "controllers" in kw else build_spec)(**kw)
    sj = json.loads(spec.to_json())
    df = _frame_of(spec)
    old = {(r.label, r.level, r.onset_s, r.seed, spec.controller_of(r), spec.wind_of(r), r.fdi): r for r in spec.runs}
    groups = R.axis_groups(df, sj)
    assert len(groups) == max(1, len(spec.controllers)) * max(1, len(spec.winds)) * max(1, len(spec.fdis))
    for axis, g in groups:
        for label in dict.fromkeys(g["set"]):
            cmd = R.refly_sweep_command(label, g[g["set"] == label], sj, axis)
            new = cli_spec(cmd, monkeypatch)
            assert new.n_runs == int((g["set"] == label).sum())
            for run in new.runs:
                o = old[(run.label, run.level, run.onset_s, run.seed, new.controller_of(run), new.wind_of(run),
                         run.fdi)]
                a, b = new.scenario_for(run).model_dump(), spec.scenario_for(o).model_dump()
                a.pop("name"), b.pop("name")
                assert a == b, cmd


def test_report_vehicle_comes_from_the_stored_scenario(tmp_path):
    """Item 3: the vehicle was read from the scenario file as it is now (moved: exit 2; edited:
    another vehicle, silently)."""
    from octoftc.campaign import build_spec

    f = tmp_path / "hexa.toml"
    f.write_text('name = "h"\nvehicle = "hexa"\nduration_s = 1.0\n')
    spec = json.loads(build_spec(scenario=str(f), healthy="111111").to_json())
    f.write_text('name = "h"\nvehicle = "quad-x"\nduration_s = 1.0\n')  # edited
    assert R.sweep_vehicle(spec).n_rotors == 6
    f.unlink()  # moved
    assert R.sweep_vehicle(spec).n_rotors == 6


def test_axes_get_one_map_and_table_each(sweep):
    """Item 4: a folder with two detectors (or controllers) merged them in one ring and one row."""
    import pandas as pd

    d, spec, df, man = sweep
    other = df.assign(fdi="kalman", run_index=df["run_index"] + len(df), completed=False,
                      outcome="diverged", failure_reason="tilt")
    both = pd.concat([df, other], ignore_index=True)
    text = R.build_report_html(both, man)
    figs = plotly_figures(text)
    assert "survivability-0" in figs and "survivability-1" in figs and "survivability" not in figs
    assert "detector oracle" in text and "detector kalman" in text
    n = int((df["set"] == "11111110").sum())
    assert '<tr id="set-0-11111110">' in text and '<tr id="set-1-11111110">' in text
    assert f"<td>{n}/{n}</td>" in text and f"<td>0/{n}</td>" in text  # not {n}/{2n}


def test_no_design_has_its_own_category(sweep):
    """Item 5: a set whose runs have no controller design was shown as diverged."""
    d, spec, df, man = sweep
    nd = df.copy()
    sel = nd["set"] == "11000000"
    nd.loc[sel, ["completed", "outcome"]] = [False, "no-design"]
    cats = set_categories(nd.assign(mask=nd["set"]))
    assert cats["11000000"][0] == "no-design"
    text = R.build_report_html(nd, man)
    assert "not flown: no controller design exists" in text and "not flown (no design)" in text


def test_interrupted_sweep_says_so(sweep):
    """Item 6: an interrupted sweep's report said 'N runs of N fault sets'."""
    d, spec, df, man = sweep
    part = df[df["set"].isin(["11111110", "10001000"])]
    text = R.build_report_html(part, man, folder="out/s")
    assert f"{len(part)} of {spec.n_runs} runs, 2 of 4 fault sets (interrupted" in text
    assert "octoftc sweep --out out/s --resume" in text
    assert f"{len(df)} runs of 4 fault sets" in R.build_report_html(df, man)


def test_unwritable_out_is_exit_4_and_the_write_is_atomic(sweep, tmp_path, capsys, monkeypatch):
    """Items 21, 28: an unwritable --out gave a traceback after the work; the write was not atomic."""
    import pathlib

    from octoftc.cli import main

    d, *_ = sweep
    f = tmp_path / "file"
    f.write_text("x")
    (tmp_path / "dir.html").mkdir()
    for out in (f / "r.html", tmp_path / "dir.html", pathlib.Path("/proc/octoftc/r.html")):
        assert main(["sweep-report", str(d), "--out", str(out)]) == 4
        assert str(out) in capsys.readouterr().err
    good = tmp_path / "r.html"
    assert main(["sweep-report", str(d), "--out", str(good)]) == 0
    before = good.read_bytes()
    real = pathlib.Path.write_text

    def half(self, text, *a, **k):
        real(self, text[:100], *a, **k)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pathlib.Path, "write_text", half)
    assert main(["sweep-report", str(d), "--out", str(good)]) == 4
    assert good.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["dir.html", "file", "r.html"]
