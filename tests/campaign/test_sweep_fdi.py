"""Issue 8: `octoftc sweep --fdi KIND,... --sequence S` (detectors as an axis, sequential failures)."""

import pandas as pd

from octoftc.campaign.spec import build_spec
from octoftc.cli import main


def test_sequence_makes_one_event_per_failed_rotor():
    spec = build_spec(healthy="01101111", onsets="2", duration_s=4.0, sequence_s=0.5, fdis="oracle,kalman")
    assert spec.n_runs == 2 and [r.fdi for r in spec.runs] == ["oracle", "kalman"]
    sc = spec.scenario_for(spec.runs[1])
    assert sc.fdi.kind == "kalman"
    assert [(e.rotor, e.onset_s, e.effectiveness) for e in sc.faults.events] == [(1, 2.0, 0.0), (4, 2.5, 0.0)]
    assert sc.faults.effectiveness == [1.0] * 8


def test_sweep_with_detectors_in_the_loop(tmp_path, capsys):
    out = tmp_path / "s"
    rc = main(["sweep", "--healthy", "01111111", "--fdi", "oracle,kalman", "--onset", "1", "--duration", "2",
               "--sequence", "0.5", "--out", str(out), "--quiet", "--workers", "1"])
    assert rc == 0
    df = pd.read_parquet(out / "results.parquet").sort_values("run_index")
    assert list(df["fdi"]) == ["oracle", "kalman"]
    assert df["completed"].all()
    assert list(df["fdi_faults"]) == [1, 1] and list(df["fdi_detected"]) == [1, 1]
    assert df["fdi_false_alarms"].sum() == 0
    assert df.loc[df["fdi"] == "kalman", "fdi_delay_max_s"].iloc[0] < 0.1  # the detector is fast
    assert df.loc[df["fdi"] == "oracle", "fdi_delay_max_s"].iloc[0] == 0.0


def test_unknown_detector_exits_2(tmp_path, capsys):
    rc = main(["sweep", "--healthy", "01111111", "--fdi", "oracel", "--out", str(tmp_path / "x"), "--quiet"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--fdi" in err and "kalman" in err
