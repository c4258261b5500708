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

HEALTHY = "11111110,10001000,11000000,case2"


class InlineExecutor:
    """Flies the chunks in this process (no worker start-up): the same run_chunk as the pools."""

    name = "inline"
    workers = 1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def map_chunks(self, spec_json, chunks):
        from octoftc.campaign.runner import run_chunk

        for k, ch in enumerate(chunks):
            yield k, run_chunk(spec_json, ch)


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


def _spec_kwargs(cmd: str) -> dict:
    args = shlex.split(cmd)
    assert args[:2] == ["octoftc", "sweep"]
    names = {"--healthy": "healthy", "--effectiveness": "effectiveness", "--onset": "onsets", "--seed": "seed",
             "--seeds": "seeds", "--scenario": "scenario", "--duration": "duration_s", "--after": "after_s",
             "--fdi-delay": "fdi_delay_s", "--rotor-speed-max": "rotor_speed_max_rpm"}
    kw, i = {}, 2
    while i < len(args):
        a = args[i]
        if a == "--out":
            i += 2
            continue
        if a == "--no-wind":
            kw["wind"] = False
        elif a == "--no-noise":
            kw["noise"] = False
        else:
            v = args[i + 1]
            kw[names[a]] = int(v) if a in ("--seed", "--seeds") else (float(v) if a in (
                "--duration", "--after", "--fdi-delay", "--rotor-speed-max") else v)
            i += 1
        i += 1
    return kw


def test_refly_commands_rebuild_the_same_runs(sweep):
    from octoftc.campaign import build_spec
    from octoftc.scenarios.schema import parse_scenario
    from octoftc.sim.engine import simulate

    d, spec, df, man = sweep
    sets = R.set_summaries(df, man["spec"])
    by_run = {(r.label, r.level, r.onset_s, r.seed): r for r in spec.runs}
    for rec in sets:
        new = build_spec(**_spec_kwargs(rec["sweep_command"]))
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
