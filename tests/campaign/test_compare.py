"""``octoftc compare``: Parquet rows and columns, resume, the report with its figures, bad
controller names; the comparison axes of the sweep spec; the computed "beats" sentences."""

from __future__ import annotations

import re

import pandas as pd
import pytest

from octoftc.campaign import load_results
from octoftc.campaign.compare import CONTROLLER_PRESETS, baseline_wins, build_compare_spec, wind_curve
from octoftc.campaign.driver import run_sweep
from octoftc.campaign.runner import run_chunk
from octoftc.campaign.store import ResultStore
from octoftc.cli import main

SMALL = ["--healthy", "11111111,10001000", "--controllers", "smc,px4", "--wind", "paper-indoor,light", "--seeds", "2",
         "--onset", "0,0.5", "--duration", "1", "--after", "0.2", "--workers", "1", "--quiet"]
N_SMALL = 2 * 2 * 2 * 2 * 2  # controllers x winds x sets x onsets x seeds


class InlineExecutor:
    """Flies the chunks in this process; raises KeyboardInterrupt after ``stop_after`` chunks."""

    name = "inline"
    workers = 1

    def __init__(self, stop_after: int | None = None):
        self.stop_after = stop_after

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def map_chunks(self, spec_json, chunks):
        for k, ch in enumerate(chunks):
            if self.stop_after is not None and k >= self.stop_after:
                raise KeyboardInterrupt
            yield k, run_chunk(spec_json, ch)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp") / "c"
    assert main(["compare", *SMALL, "--out", str(out)]) == 0
    return out


def test_rows_and_columns(small):
    df = load_results(small)
    assert len(df) == N_SMALL
    assert df["run_id"].is_unique and sorted(df["run_index"]) == list(range(N_SMALL))
    for col in ("controller", "controller_kind", "allocation", "wind_preset", "wind", "set", "onset_s", "seed",
                "completed", "position_rms_error_m"):
        assert col in df.columns
    combos = df.groupby(["controller", "wind_preset", "set", "onset_s"]).size()
    assert len(combos) == 16 and (combos == 2).all()  # every combination, once per seed
    # the controller name maps to the preset's stage kinds
    assert set(df.loc[df["controller"] == "px4", "controller_kind"]) == {"px4"}
    assert set(df.loc[df["controller"] == "px4", "allocation"]) == {"seqdesat"}
    assert set(df.loc[df["controller"] == "smc", "allocation"]) == {"joint"}
    assert set(df["wind_preset"]) == {"paper-indoor", "light"}
    # the light wind is stronger than the indoor one, on the same seeds
    g = df.groupby("wind_preset")["wind_speed_max_mps"].max()
    assert g["light"] > g["paper-indoor"]


def test_report_written_with_its_figures(small):
    text = (small / "report.md").read_text()
    for head in ("Where a baseline beats the SMC", "Survival by set size", "Position RMS error per set",
                 "Wind severity", "Faults in flight", "Sets one controller flies"):
        assert f"## {head}" in text
    figs = re.findall(r"\]\((figures/[^)]+\.png)\)", text)
    assert len(figs) == 5
    for f in figs:
        p = small / f
        assert p.is_file() and p.read_bytes()[:4] == b"\x89PNG"


def test_resume_flies_only_the_missing_runs(tmp_path):
    out = tmp_path / "r"
    spec = build_compare_spec(controllers="smc,indi", healthy="11111111", winds="paper-indoor", seeds=3,
                              duration_s=0.5, after_s=0.1)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, executor=InlineExecutor(stop_after=1), chunk_size=2)
    kept = pd.concat([pd.read_parquet(p) for p in ResultStore(out).parts()])
    assert len(kept) == 2
    # a different controller list is refused on resume, naming the option
    assert main(["compare", "--out", str(out), "--resume", "--controllers", "smc,px4", "--quiet"]) == 2
    assert main(["compare", "--out", str(out), "--resume", "--workers", "1", "--quiet"]) == 0
    df = load_results(out)
    assert len(df) == spec.n_runs == 6 and df["run_id"].is_unique
    # the runs stored before the interruption were kept, not flown again
    before = kept.set_index("run_index")["wall_time_s"]
    assert (df.set_index("run_index").loc[before.index, "wall_time_s"] == before).all()
    assert (out / "report.md").is_file()


def test_unknown_controller_exits_2_naming_the_known_ones(tmp_path, capsys):
    out = tmp_path / "x"
    assert main(["compare", "--controllers", "smc,pid", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--controllers" in err and "'pid'" in err
    for name in CONTROLLER_PRESETS:
        assert name in err
    assert not out.exists()
    assert main(["compare", "--wind", "gale", "--out", str(out), "--quiet"]) == 2
    assert "severe" in capsys.readouterr().err


def test_spec_axes_order_and_scenarios():
    spec = build_compare_spec(controllers="smc-paper,indi", healthy="case1,case5", winds="light,severe", seeds=2,
                              duration_s=1.0)
    assert spec.n_runs == 2 * 2 * 2 * 2 == len(spec.runs)
    r = spec.runs[-1]
    assert (r.controller, r.wind, r.label, r.seed_index) == ("indi", "severe", "case5", 1)
    assert r.run_id == "indi-severe-case5-L1-t0-s2"
    sc = spec.scenario_for(r)
    assert (sc.controller.kind, sc.allocation.kind, sc.wind.preset) == ("indi", "wls", "severe")
    sp = spec.scenario_for(spec.runs[0])
    assert sp.allocation.kind == "blocks" and sp.allocation.weighting == "printed"  # the paper option
    assert sp.wind.preset == "light" and sp.duration_s == 1.0
    # without the comparison axes the run ids are those of `octoftc sweep`
    from octoftc.campaign import build_spec

    plain = build_spec(healthy="case1", duration_s=1.0)
    assert plain.runs[0].run_id == "case1-L1-t0-s1" and plain.n_runs == 1


def _frame(rows):
    base = {"onset_s": 0.0, "wind_preset": "paper-indoor", "seed_index": 0, "duration_s": 1.0}
    df = pd.DataFrame([{**base, **r} for r in rows])
    df["run_index"] = range(len(df))
    return df


def test_beats_sentences_are_computed():
    rows = []
    for c, err, ok5 in (("smc", 0.02, True), ("px4", 0.01, False)):
        rows.append({"controller": c, "set": "case1", "n_healthy": 8, "completed": True, "position_rms_error_m": err,
                     "failure_reason": None, "failure_time_s": None})
        rows.append({"controller": c, "set": "case5", "n_healthy": 2, "completed": ok5,
                     "position_rms_error_m": 0.05 if ok5 else None, "failure_reason": None if ok5 else "tilt",
                     "failure_time_s": None if ok5 else 3.0})
    wins = baseline_wins(_frame(rows))
    assert any("px4** tracks case1 more closely" in w and "0.0100 m against 0.0200 m" in w for w in wins)
    assert not any("case5" in w for w in wins)  # px4 loses case5: no sentence says otherwise
    # equal results: nothing to report
    rows2 = [dict(r, position_rms_error_m=0.02) if r["set"] == "case1" else dict(r) for r in rows]
    for r in rows2:
        if r["set"] == "case5":
            r.update(completed=True, position_rms_error_m=0.05, failure_reason=None, failure_time_s=None)
    assert baseline_wins(_frame(rows2)) == []


def test_wind_curve_largest_preset():
    rows = []
    for w, ok_smc, ok_px4 in (("paper-indoor", True, True), ("light", True, False), ("moderate", False, True)):
        for c, ok in (("smc", ok_smc), ("px4", ok_px4)):
            rows.append({"controller": c, "set": "case1", "n_healthy": 8, "completed": ok, "wind_preset": w,
                         "position_rms_error_m": 0.1})
    frac, largest, sets = wind_curve(_frame(rows))
    assert sets == ["case1"] and list(frac.columns) == ["paper-indoor", "light", "moderate"]
    # px4 fails at light: "still completes" stops there even though it completes moderate
    assert largest == {"smc": "light", "px4": "paper-indoor"}


def test_report_without_onset_zero(small, tmp_path):
    """Only in-flight faults flown: the set-by-set sections use that onset and say so."""
    from octoftc.campaign.compare import write_report

    df = load_results(small)
    df = df[df["onset_s"] == 0.5]
    text = write_report(tmp_path, df=df).read_text()
    assert "wind, faults in flight at 0.5 s)" in text and "wind, faults from the start)" not in text
    assert "Only onset 0.5 s was flown" in text
    assert (tmp_path / "figures" / "compare_survival_by_size.png").is_file()


def test_report_prints_na_where_there_is_no_value(small, tmp_path):
    """Issue 25 item 7: a completed set without an RMS (no sample after the climb) printed '[, ]'."""
    from octoftc.campaign.compare import write_report

    df = load_results(small)
    df.loc[df["controller"] == "px4", "position_rms_error_m"] = float("nan")
    text = write_report(tmp_path, df=df).read_text()
    assert "[, ]" not in text and "| n/a" in text
