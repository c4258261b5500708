"""Issue 12: `octoftc run` under hostile use -- atomic, isolated outputs; every bad input a
clean exit 2 naming the field; write errors exit 4; metrics.json is strict JSON."""

import errno
import json
from pathlib import Path

import numpy as np
import pytest

from octoftc.cli import main

SHORT = ["--duration", "0.05", "--no-plots"]


def _strict_json(path: Path):
    def no_constant(name):
        raise AssertionError(f"{path} holds {name}, which is not JSON")

    return json.loads(path.read_text(), parse_constant=no_constant)


def _siblings(out: Path) -> list[str]:
    """Temporary folders left beside ``out``."""
    return sorted(p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.tmp-"))


def _run(args, capsys):
    rc = main(args)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return rc, err


# -- item 2: atomic, isolated run folder ------------------------------------------------
def test_second_run_refused_then_overwrite_replaces_the_folder_whole(tmp_path, capsys):
    out = tmp_path / "r"
    rc, _ = _run(["run", "case1", "--out", str(out), "--duration", "0.05"], capsys)
    assert rc == 0 and (out / "figures").is_dir() and (out / "timeseries.nc").is_file()
    first = (out / "metrics.json").read_bytes()
    rc, err = _run(["run", "case2", "--out", str(out)] + SHORT, capsys)
    assert rc == 2 and "--overwrite" in err and str(out) in err
    assert (out / "metrics.json").read_bytes() == first  # untouched
    rc, _ = _run(["run", "case2", "--out", str(out), "--overwrite"] + SHORT, capsys)
    assert rc == 0
    assert not (out / "figures").exists()  # nothing of the first run survives beside the second
    assert _strict_json(out / "metrics.json")["scenario"] == "case2"
    assert _siblings(out) == []


def test_write_error_exits_4_naming_the_path_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    import octoftc.analysis.io as io

    out = tmp_path / "full"
    real = io.to_dataset

    class FullDisk:  # the dataset, whose writing fails half-way as on a full disk
        def __init__(self, ds):
            self.data_vars = ds.data_vars

        def to_netcdf(self, path, **kw):
            Path(path).write_bytes(b"\x89HDF half")
            raise OSError(errno.ENOSPC, "No space left on device", str(path))

    def disk_full(res):
        return FullDisk(real(res))

    monkeypatch.setattr(io, "to_dataset", disk_full)
    rc, err = _run(["run", "case1", "--out", str(out)] + SHORT, capsys)
    assert rc == 4 and "No space left" in err and str(out) in err
    assert not out.exists() and _siblings(out) == []
    # with an existing run in place, the failed overwrite leaves that run whole
    monkeypatch.setattr(io, "to_dataset", real)
    assert _run(["run", "case1", "--out", str(out)] + SHORT, capsys)[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    monkeypatch.setattr(io, "to_dataset", disk_full)
    assert _run(["run", "case2", "--out", str(out), "--overwrite"] + SHORT, capsys)[0] == 4
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before and _siblings(out) == []


@pytest.mark.parametrize("where", ["file", "under-file", "proc", "long", "cwd"])
def test_unusable_out_exits_2_before_flying(tmp_path, capsys, monkeypatch, where):
    monkeypatch.chdir(tmp_path)
    f = tmp_path / "afile"
    f.write_text("x")
    out = {"file": f, "under-file": f / "sub", "proc": Path("/proc/octoftc-no/out"),
           "long": tmp_path / ("x" * 300), "cwd": Path(".")}[where]
    rc, err = _run(["run", "case1", "--out", str(out)] + SHORT, capsys)
    assert rc == 2 and "--out" in err
    assert "flying" not in capsys.readouterr().out
    assert f.read_text() == "x"


# -- item 3: the scenario name is not a path ---------------------------------------------
@pytest.mark.parametrize("name", ["../../x", "/tmp/abs", "a b", "x" * 300, ".hidden", ""])
def test_unsafe_scenario_name_exits_2(tmp_path, capsys, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    p = tmp_path / "s.toml"
    p.write_text(f"name = {json.dumps(name)}\n")
    rc, err = _run(["run", str(p)] + SHORT, capsys)
    assert rc == 2 and "'name'" in err
    assert sorted(q.name for q in tmp_path.iterdir()) == ["s.toml"]  # nothing written, anywhere here


# -- item 5: scenario.toml carries the vehicle ----------------------------------------
def test_written_scenario_repeats_bit_for_bit_from_any_folder(tmp_path, capsys, monkeypatch):
    import xarray as xr

    from octoftc.plant.vehicle import vehicle_presets  # noqa: F401

    a = tmp_path / "a"
    a.mkdir()
    veh = (Path(__file__).parents[2] / "src/octoftc/presets/vehicles/storm8.toml").read_text()
    (a / "heavy.toml").write_text(veh.replace("mass_kg = 1.214", "mass_kg = 1.3").replace('"storm8"', '"heavy"'))
    (a / "s.toml").write_text('name = "heavy-run"\nvehicle = "heavy.toml"\nduration_s = 0.2\n')
    monkeypatch.chdir(tmp_path)  # the vehicle path is relative to the scenario file, not to here
    assert _run(["run", "a/s.toml", "--out", "r1", "--no-plots"], capsys)[0] == 0
    written = (tmp_path / "r1" / "scenario.toml").read_text()
    assert "mass_kg = 1.3" in written and "heavy.toml" not in written
    (a / "heavy.toml").unlink()  # the written scenario depends on no other file
    other = tmp_path / "elsewhere"
    other.mkdir()
    monkeypatch.chdir(other)
    assert _run(["run", str(tmp_path / "r1" / "scenario.toml"), "--out", "r2", "--no-plots"], capsys)[0] == 0
    m1, m2 = (_strict_json(d / "metrics.json") for d in (tmp_path / "r1", other / "r2"))
    m1.pop("wall_time_s"), m2.pop("wall_time_s"), m1.pop("compile_time_s"), m2.pop("compile_time_s")
    assert m1 == m2
    assert (other / "r2" / "scenario.toml").read_text() == written
    d1, d2 = xr.open_dataset(tmp_path / "r1" / "timeseries.nc"), xr.open_dataset(other / "r2" / "timeseries.nc")
    for v in d1.data_vars:
        assert np.array_equal(d1[v].values, d2[v].values, equal_nan=True), v


# -- item 6: strict JSON ------------------------------------------------------------------
def test_non_finite_metrics_are_null_with_a_reason(tmp_path, capsys):
    p = tmp_path / "wild.toml"
    p.write_text('name = "wild"\nduration_s = 0.3\n[controller.outer]\nrho = 1e300\n')  # diverges to NaN/inf
    out = tmp_path / "o"
    rc, err = _run(["run", str(p), "--out", str(out), "--no-plots"], capsys)
    assert rc == 3
    m = _strict_json(out / "metrics.json")
    assert m["failure"]["value"] is None and m["non_finite"]["failure.value"].startswith("nan")
    assert m["rotor_speed_max_rpm"][0] is None and m["non_finite"]["rotor_speed_max_rpm[0]"].startswith("inf")
    _strict_json(out / "details.json")
    assert "null" in err


# -- item 7: no MemoryError for a huge log ------------------------------------------------
def test_huge_duration_exits_2_with_memory_and_log_every(tmp_path, capsys):
    rc, err = _run(["run", "case1", "--out", str(tmp_path / "o"), "--duration", "1e6"], capsys)
    assert rc == 2 and "GiB" in err and "log_every >=" in err
    assert not (tmp_path / "o").exists()


def test_check_log_budget(monkeypatch):
    from octoftc.errors import ConfigError
    from octoftc.scenarios.builtin import builtin_scenario
    from octoftc.sim.budget import MAX_STEPS, check_log_budget, log_bytes

    sc = builtin_scenario("case1")
    check_log_budget(sc, 40)  # 65 s x 40 channels = 20.8 MB: fits
    monkeypatch.setenv("OCTOFTC_LOG_BUDGET_BYTES", str(10**6))
    with pytest.raises(ConfigError) as e:
        check_log_budget(sc, 40)
    assert e.value.field == "log_every" and str(log_bytes(sc, 40)) in str(e.value)
    k = int(str(e.value).split("log_every >= ")[1].split()[0])
    check_log_budget(sc.with_(log_every=k), 40)  # the value suggested fits ...
    with pytest.raises(ConfigError):
        check_log_budget(sc.with_(log_every=k - 1), 40)  # ... and is the smallest that does
    check_log_budget(sc.with_(log_every=0), 40)
    with pytest.raises(ConfigError, match="steps") as e:
        check_log_budget(sc.with_(duration_s=(MAX_STEPS + 10) * sc.dt_s, log_every=0), 40)
    assert e.value.field == "duration_s"


# -- items 13, 14: every bad input a clean exit 2 naming the field ------------------------
BAD_SCENARIOS = {
    "controller.inner.Phi": "[controller.inner]\nPhi = -inf\n",
    "controller.inner.Q": "[controller.inner]\nQ = [1e300, 1, 1, 1, 1, 1]\n",
    "trajectory.z_des_m": "[trajectory]\nz_des_m = nan\n",
    "controller.yaw.psi_d_deg": "[controller.yaw]\npsi_d_deg = inf\n",
    "seed": "seed = true\n",
    "duration_s": 'duration_s = "1"\n',
    "wind.enabled": "[wind]\nenabled = 1\n",
    "log_every": "log_every = 2.5\n",
}


@pytest.mark.parametrize("field", sorted(BAD_SCENARIOS))
def test_meaningless_scenario_values_exit_2(tmp_path, capsys, field):
    p = tmp_path / "s.toml"
    p.write_text(BAD_SCENARIOS[field])
    rc, err = _run(["run", str(p), "--out", str(tmp_path / "o")] + SHORT, capsys)
    assert rc == 2 and f"'{field}" in err
    assert not (tmp_path / "o").exists()


def test_bad_files_and_flags_exit_2(tmp_path, capsys):
    p = tmp_path / "latin1.toml"
    p.write_bytes('description = "caf\xe9"\n'.encode("latin-1"))
    rc, err = _run(["run", str(p), "--out", str(tmp_path / "o")] + SHORT, capsys)
    assert rc == 2 and "UTF-8" in err
    v = tmp_path / "v.toml"
    v.write_bytes(b"name = \"v\xff\"\n")
    p.write_text(f'vehicle = "{v}"\n')
    rc, err = _run(["run", str(p), "--out", str(tmp_path / "o")] + SHORT, capsys)
    assert rc == 2 and "UTF-8" in err and "vehicle" in err
    ring = tmp_path / "ring.toml"
    veh = (Path(__file__).parents[2] / "src/octoftc/presets/vehicles/storm8.toml").read_text()
    assert "count = 8\n" in veh
    ring.write_text(veh.replace("count = 8\n", "count = 8.7\n"))
    p.write_text(f'vehicle = "{ring}"\n')
    rc, err = _run(["run", str(p), "--out", str(tmp_path / "o")] + SHORT, capsys)
    assert rc == 2 and "ring.count" in err
    for seed in ("1e23", str(10**23), "-1"):
        rc, err = _run(["run", "case1", "--out", str(tmp_path / "o"), "--seed", seed] + SHORT, capsys)
        assert rc == 2 and "seed" in err.lower()
    assert not (tmp_path / "o").exists()


def test_wind_out_unwritable_exits_2(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    for bad in (f / "w.csv", Path("/proc/octoftc-no/w.csv"), tmp_path / ("w" * 300 + ".csv")):
        rc, err = _run(["wind", "--duration", "1", "--out", str(bad)], capsys)
        assert rc == 2 and "--out" in err
    out = tmp_path / "w" / "w.csv"
    assert _run(["wind", "--duration", "1", "--out", str(out)], capsys)[0] == 0
    assert sorted(p.name for p in out.parent.iterdir()) == ["w.csv", "w.json"]


def test_design_without_solution_exits_2(tmp_path, capsys, monkeypatch):
    import octoftc.control.smc as smc

    def no_solution(*args, **kw):
        raise np.linalg.LinAlgError("Failed to find a finite solution.")

    smc._designs.cache_clear()
    monkeypatch.setattr(smc, "design_loop", no_solution)
    rc, err = _run(["run", "case1", "--out", str(tmp_path / "o")] + SHORT, capsys)
    assert rc == 2 and "controller" in err and "no solution" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args", [
    ["run", "x" * 300], ["run", "x" * 300 + ".toml"], ["design", "x" * 300], ["sweep", "--scenario", "x" * 300, "-q"],
    ["sweep", "--out", "x" * 300, "--healthy", "11111111", "-q"], ["sweep-plot", "x" * 300],
])
def test_300_character_names_and_paths_exit_2(tmp_path, capsys, monkeypatch, args):
    monkeypatch.chdir(tmp_path)
    rc, err = _run(args, capsys)
    assert rc == 2 and "error:" in err
    assert list(tmp_path.iterdir()) == []


def test_temporary_folder_of_a_killed_writer_is_removed(tmp_path, capsys):
    out = tmp_path / "r"
    dead = tmp_path / ".r.tmp-999999999-deadbeef"  # no such pid: its writer died (e.g. SIGKILL)
    dead.mkdir()
    (dead / "timeseries.nc").write_bytes(b"half")
    assert _run(["run", "case1", "--out", str(out)] + SHORT, capsys)[0] == 0
    assert not dead.exists() and _siblings(out) == []


# -- issue 25 -----------------------------------------------------------------------------
@pytest.mark.parametrize("body, field", [
    ('[faults]\neffectiveness = [1.0, 1, 1, 1, 1, 1, 1, 0]\nonset_s = 5.0\n', "faults.onset_s"),
    ('[[faults.events]]\nrotor = 2\nonset_s = 0.01\n[[faults.events]]\nrotor = 3\nonset_s = 0.05\n',
     "faults.events[1].onset_s"),
])
def test_fault_onsets_after_the_end_exit_2(tmp_path, capsys, body, field):
    """Item 15: run accepted onsets after the end and flew fault-free, where sweep refuses them."""
    f = tmp_path / "s.toml"
    f.write_text('name = "s"\nduration_s = 0.05\n' + body)
    out = tmp_path / "o"
    rc, err = _run(["run", str(f), "--out", str(out), "--no-plots"], capsys)
    assert rc == 2 and field in err and "fault-free" in err and not out.exists()


@pytest.mark.parametrize("body, words", [('log_every = 0\n', "log_every = 0"),
                                         ('log_every = 100\n', "1 row(s)")])
def test_run_animate_without_a_usable_log_exits_2_before_flying(tmp_path, capsys, body, words):
    """Item 27: --animate on a one-row log exited 2 after the run folder was written; with
    log_every = 0 it wrote no animation, without a word."""
    f = tmp_path / "s.toml"
    f.write_text('name = "s"\nduration_s = 0.05\n' + body)
    out = tmp_path / "o"
    rc, err = _run(["run", str(f), "--out", str(out), "--no-plots", "--animate"], capsys)
    assert rc == 2 and "--animate" in err and words in err and not out.exists()


def test_write_run_of_a_partial_result_draws_its_figures(tmp_path):
    """Item 22: write_run of a partial Simulator.result() crashed in plots.py (failure is None)."""
    from octoftc.analysis.io import write_run
    from octoftc.scenarios.builtin import builtin_scenario
    from octoftc.sim.engine import Simulator

    s = Simulator(builtin_scenario("case1").with_(duration_s=0.5))
    s.advance(100)
    res = s.result()
    assert res.partial and res.failure is None
    m = write_run(res, tmp_path / "p", plots=True)
    assert m["partial"] and (tmp_path / "p" / "figures" / "position.png").is_file()
