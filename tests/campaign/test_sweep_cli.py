"""`octoftc sweep` / `octoftc sweep-plot` end to end, and invalid options (exit code 2)."""

from __future__ import annotations

import json
import subprocess
import sys

import pandas as pd
import pytest

from octoftc.cli import main

CLI = "import sys; from octoftc.cli import main; sys.exit(main(sys.argv[1:]))"


def test_small_sweep_end_to_end(tmp_path):
    out = tmp_path / "sweep"
    res = subprocess.run([sys.executable, "-c", CLI, "sweep", "--healthy", "11111111,00010011,10001000,11000000",
                          "--effectiveness", "1,0.8", "--seeds", "2", "--duration", "3", "--after", "1",
                          "--onset", "0,0.5", "--workers", "2", "--out", str(out), "--plots"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "32 run(s) flown" in res.stdout
    assert "2 healthy: diverged 8, survived 8" in res.stdout  # {1,5} survives, {1,2} does not
    df = pd.read_parquet(out / "results.parquet")  # plain pandas reads the dataset
    assert len(df) == 32 and df["run_index"].tolist() == list(range(32))
    for col in ("mask", "seed", "onset_s", "effectiveness_level", "mode_predicted", "hover_feasible", "predicted",
                "completed", "position_rms_error_m", "tilt_max_deg", "tilt_largest_deg", "rotor_speed_mean_rpm",
                "wall_time_s"):
        assert col in df.columns
    assert set(df["mask"]) == {"11111111", "00010011", "10001000", "11000000"}
    row = df[(df["mask"] == "10001000") & (df["effectiveness_level"] == 0.8)].iloc[0]
    assert list(row["effectiveness"]) == [0.8, 0, 0, 0, 0.8, 0, 0, 0]
    assert row["mode_predicted"] == "roll-only" and row["completed"]
    assert (df[df["mask"] == "11000000"]["outcome"] == "diverged").all()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_runs"] == 32 and summary["counts"]["by_outcome"] == {"diverged": 8, "survived": 24}
    # beside the rank rule's prediction, the equilibrium analysis' class of every run, against its outcome
    by_class = summary["counts"]["hover_class_vs_outcome"]
    assert sum(sum(row.values()) for row in by_class.values()) == 32
    for cls, n in df.groupby("hover_class").size().items():
        assert sum(by_class[cls].values()) == n
    assert "hover class (equilibrium analysis" in res.stdout
    assert json.loads((out / "sweep.json").read_text())["n_runs"] == 32
    assert (out / "figures" / "campaign_survivability.png").stat().st_size > 10_000
    assert (out / "figures" / "campaign_error_by_set.png").stat().st_size > 10_000
    # sweep-plot into another folder
    figs = tmp_path / "figs"
    assert main(["sweep-plot", str(out), "--out", str(figs)]) == 0
    assert {p.name for p in figs.iterdir()} >= {"campaign_survivability.png", "campaign_error_by_set.png"}


def test_cases_quiet(tmp_path, capsys):
    out = tmp_path / "cases"
    assert main(["sweep", "--cases", "--duration", "1", "--after", "0.5", "--workers", "1", "--quiet",
                 "--out", str(out)]) == 0
    assert capsys.readouterr().out == ""
    df = pd.read_parquet(out / "results.parquet")
    assert df["set"].tolist() == ["case1", "case2", "case3", "case4", "case5"]
    assert df["mode_predicted"].tolist() == ["full", "full", "full", "no-yaw", "roll-only"]


@pytest.mark.parametrize("args, option, value", [
    (["--healthy", "1020"], "--healthy", "1020"),
    (["--healthy", "size:0"], "--healthy", "size:0"),
    (["--healthy", "00000000"], "--healthy", "00000000"),
    (["--effectiveness", "0,1"], "--effectiveness", "0,1"),
    (["--effectiveness", "x"], "--effectiveness", "x"),
    (["--onset", "100"], "--onset", "100"),
    (["--seeds", "0"], "--seeds", "0"),
    (["--duration", "0"], "--duration", "0"),
    (["--workers", "0"], "--workers", "0"),
    (["--scheduler", "nowhere"], "--scheduler", "nowhere"),
    (["--chunk-size", "0"], "--chunk-size", "0"),
    (["--scenario", "nosuch"], "--scenario", "nosuch"),
    (["--cases", "--healthy", "11111111"], "--cases", "11111111"),
])
def test_bad_options_exit_2(args, option, value, tmp_path, capsys):
    out = tmp_path / "bad"
    assert main(["sweep", *args, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert option in err and value in err, err
    assert not out.exists()  # nothing written for an invalid sweep


def test_sweep_plot_of_missing_folder(tmp_path, capsys):
    assert main(["sweep-plot", str(tmp_path / "none")]) == 2
    assert "no sweep results" in capsys.readouterr().err
