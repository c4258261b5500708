"""benchmarks/compare_sweeps.py, the bit-for-bit comparison of two sweep folders behind the
"255-set sweep identical before and after" figures (docs/architecture.md, "Stage contracts"):
identical tables pass, a last-bit change in one float or a different run fails and is named,
and the wall time and worker are not compared."""

import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import compare_sweeps  # noqa: E402


def _write(folder: Path, rmse, wall, worker, run_ids=("a", "b", "c")) -> str:
    folder.mkdir()
    pq.write_table(pa.table({"run_id": list(run_ids), "position_rms_error_m": rmse, "completed": [True, False, True],
                             "wall_time_s": wall, "worker": worker}), folder / "results.parquet")
    return str(folder)


def test_identical_tables_pass_and_timing_columns_are_left_out(tmp_path, monkeypatch, capsys):
    a = _write(tmp_path / "a", [0.02, np.nan, 0.5], [1.0, 2.0, 3.0], [0, 1, 0])
    b = _write(tmp_path / "b", [0.02, np.nan, 0.5], [9.0, 8.0, 7.0], [1, 1, 1])
    monkeypatch.setattr(sys, "argv", ["compare_sweeps.py", a, b])
    assert compare_sweeps.main() == 0
    assert "identical" in capsys.readouterr().out


def test_a_last_bit_difference_fails_naming_the_column_and_run(tmp_path, monkeypatch, capsys):
    x = 0.02
    a = _write(tmp_path / "a", [x, 0.1, 0.5], [1.0] * 3, [0] * 3)
    b = _write(tmp_path / "b", [x, np.nextafter(0.1, 1.0), 0.5], [1.0] * 3, [0] * 3)
    monkeypatch.setattr(sys, "argv", ["compare_sweeps.py", a, b])
    assert compare_sweeps.main() == 1
    out = capsys.readouterr().out
    assert "'position_rms_error_m' differs" in out and "'b'" in out and "DIFFERENT" in out


def test_different_runs_fail(tmp_path, monkeypatch):
    a = _write(tmp_path / "a", [0.1, 0.2, 0.3], [1.0] * 3, [0] * 3)
    b = _write(tmp_path / "b", [0.1, 0.2, 0.3], [1.0] * 3, [0] * 3, run_ids=("a", "b", "d"))
    monkeypatch.setattr(sys, "argv", ["compare_sweeps.py", a, b])
    assert compare_sweeps.main() == 1
