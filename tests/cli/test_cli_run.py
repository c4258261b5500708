"""The CLI: run writes the documented outputs, exit codes 2 (invalid) and 3 (diverged),
and a run repeats bit for bit from the scenario.toml it wrote."""

import json
import subprocess
import sys

import numpy as np

from octoftc.analysis.metrics import METRIC_KEYS
from octoftc.cli import main

OCTOFTC = [sys.executable, "-m", "octoftc.cli"]


def test_run_writes_outputs_and_repeats_from_its_scenario(tmp_path):
    out = tmp_path / "a"
    assert main(["run", "case2", "--out", str(out), "--duration", "3", "--seed", "4"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert tuple(m.keys()) == METRIC_KEYS
    assert m["seed"] == 4 and m["duration_s"] == 3.0 and m["completed"] is True
    for f in ("position", "attitude", "switching", "rotors", "wind"):
        assert (out / "figures" / f"{f}.png").stat().st_size > 10_000
    import xarray as xr

    ds = xr.open_dataset(out / "timeseries.nc")
    assert ds["phi"].attrs["units"] == "rad" and ds["rotor1_speed"].attrs["units"] == "rpm"
    assert ds.sizes["time"] == 3000
    out2 = tmp_path / "b"
    assert main(["run", str(out / "scenario.toml"), "--out", str(out2), "--no-plots"]) == 0
    m2 = json.loads((out2 / "metrics.json").read_text())
    for k in ("wall_time_s", "compile_time_s"):
        m.pop(k)
        m2.pop(k)
    assert m == m2
    ds2 = xr.open_dataset(out2 / "timeseries.nc")
    assert np.array_equal(ds["z_e"].values, ds2["z_e"].values)


def test_invalid_input_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[faults]\neffectiveness = [1, 1, 1]\n')
    r = subprocess.run(OCTOFTC + ["run", str(bad), "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2
    assert "faults.effectiveness" in r.stderr
    r = subprocess.run(OCTOFTC + ["run", "case42"], capture_output=True, text=True)
    assert r.returncode == 2 and "case42" in r.stderr


def test_diverged_run_exit_3(tmp_path):
    out = tmp_path / "p"
    r = subprocess.run(OCTOFTC + ["run", "case3-printed", "--out", str(out), "--no-plots"], capture_output=True,
                       text=True)
    assert r.returncode == 3
    m = json.loads((out / "metrics.json").read_text())
    assert m["completed"] is False and "tilt" in m["failure"]["reason"] and m["failure"]["time_s"] > 0


def test_cases_and_design_commands(capsys):
    assert main(["cases"]) == 0
    assert "case5-paper" in capsys.readouterr().out
    assert main(["design", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert np.allclose(d["inner"]["M"], [[-0.774597, 0, 6.445929, 0], [0, -0.774597, 0, 6.445929]], atol=1e-5)
    assert np.allclose(d["outer"]["M"][0][:4], [-0.01, 0, 0, 1.00995], atol=1e-4)


def test_run_names_the_controllers_own_diagnostics(tmp_path, capsys):
    """The summary line names what inner_s_max / outer_s_max measure for the kind that flew
    (the SMC's switching functions, the primary-axis controller's axis and position errors)."""
    from octoftc.sim.registry import CONTROLLERS, diag_names

    for kind in CONTROLLERS:  # every kind says what its two diagnostics are
        names = diag_names(kind)
        assert len(names) == 2 and all(len(p) == 2 and p[0] for p in names), (kind, names)
    assert main(["run", "case5-spin", "--out", str(tmp_path / "pa"), "--duration", "11", "--no-plots"]) == 0
    out = capsys.readouterr().out
    assert "axis error max" in out and "per-axis position error max" in out and "inner s" not in out
    m = json.loads((tmp_path / "pa" / "metrics.json").read_text())
    assert f"position error max {m['outer_s_max']:.3g} m" in out
