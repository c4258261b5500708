"""Issue 12: campaigns that cannot mix, cannot collide and cannot be corrupted by a kill.

The fault-injection test kills a small sweep with SIGKILL at several points (the main
process alone, and the whole process group, while it flies and right after a stored chunk;
the main process alone at two moments of the final merge), resumes it each time, and
compares the results with an uninterrupted sweep."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import psutil
import pyarrow as pa
import pytest

from octoftc.campaign.executors import capped_workers, default_workers, make_executor
from octoftc.campaign.spec import build_spec
from octoftc.campaign.store import SCHEMA, ResultStore, bitwise_differences, load_results
from octoftc.cli import main

CLI = "import sys; from octoftc.cli import main; sys.exit(main(sys.argv[1:]))"


def _run(args, capsys):
    rc = main(args)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return rc, err


def _scenario(path: Path, preset="paper-indoor", vehicle=None, duration=0.05):
    text = f'name = "b"\nduration_s = {duration}\n'
    if vehicle is not None:
        text += f'vehicle = "{vehicle}"\n'
    path.write_text(text + f'[wind]\npreset = "{preset}"\n')


def _started(out: Path, scenario: Path, **kw):
    """A sweep folder as left by a sweep killed before its first chunk (nothing flown)."""
    spec = build_spec(scenario=str(scenario), healthy="11111111,11110000", **kw)
    ResultStore(out).prepare(spec, resume=False)
    return spec


# -- item 1: --resume never mixes two campaigns ------------------------------------------
def test_resume_refuses_an_edited_scenario_or_vehicle_naming_the_change(tmp_path, capsys, monkeypatch):
    from importlib import resources

    veh = tmp_path / "v.toml"
    veh.write_text((resources.files("octoftc") / "presets" / "vehicles" / "storm8.toml").read_text())
    b = tmp_path / "b.toml"
    _scenario(b, vehicle="v.toml")
    out = tmp_path / "S"
    _started(out, b)
    man = json.loads((out / "sweep.json").read_text())
    assert man["spec"]["resolved"]["wind"]["preset"] == "paper-indoor"
    assert man["spec"]["resolved"]["vehicle"]["mass_kg"] == 1.214 and len(man["scenario_digest"]) == 16
    _scenario(b, preset="severe", vehicle="v.toml")
    rc, err = _run(["sweep", "--out", str(out), "--resume", "--quiet"], capsys)
    assert rc == 2 and "wind.preset was 'paper-indoor', now 'severe'" in err
    _scenario(b, vehicle="v.toml")
    veh.write_text(veh.read_text().replace("mass_kg = 1.214", "mass_kg = 1.3"))
    rc, err = _run(["sweep", "--out", str(out), "--resume", "--quiet"], capsys)
    assert rc == 2 and "vehicle.mass_kg was 1.214, now 1.3" in err
    assert not (out / "results.parquet").exists()


def test_resume_from_another_folder_with_defaults_given_explicitly(tmp_path, capsys, monkeypatch):
    b = tmp_path / "b.toml"
    _scenario(b)
    monkeypatch.chdir(tmp_path)
    spec = build_spec(scenario="b.toml", healthy="11111111")
    assert spec.duration_s == 0.05  # the default, resolved before it is stored
    ResultStore(tmp_path / "S").prepare(spec, resume=False)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    _scenario(elsewhere / "b.toml", preset="severe")  # another b.toml here is not the sweep's
    rc, err = _run(["sweep", "--out", str(tmp_path / "S"), "--resume", "--duration", "0.05", "--workers", "1",
                    "--quiet"], capsys)
    assert rc == 0, err
    df = load_results(tmp_path / "S")
    assert len(df) == 1 and df["duration_s"].tolist() == [0.05]


def test_explicit_defaults_give_the_same_spec():
    a = build_spec(healthy="11111111")
    b = build_spec(healthy="11111111", duration_s=65.0, after_s=10.0)
    assert a.digest == b.digest and a.duration_s == 65.0


# -- item 15, 13: folders that are not (or no longer) sweeps ---------------------------------
def test_resume_of_a_folder_that_is_not_a_sweep(tmp_path, capsys):
    for out in (tmp_path / "empty", tmp_path / "missing"):
        if out.name == "empty":
            out.mkdir()
        rc, err = _run(["sweep", "--out", str(out), "--resume", "--quiet"], capsys)
        assert rc == 2 and "holds no sweep" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"] and not any((tmp_path / "empty").iterdir())


def test_corrupt_manifest_and_file_out(tmp_path, capsys):
    b = tmp_path / "b.toml"
    _scenario(b)
    out = tmp_path / "S"
    _started(out, b)
    (out / "sweep.json").write_text('{"spec": {"scen')
    for args in (["sweep", "--out", str(out), "--resume"], ["sweep", "--out", str(out), "--scenario", str(b)],
                 ["sweep-plot", str(out)]):
        rc, err = _run(args + (["--quiet"] if args[0] == "sweep" else []), capsys)
        assert rc == 2 and ("corrupt" in err or "no sweep results" in err)
    f = tmp_path / "file"
    f.write_text("x")
    rc, err = _run(["sweep", "--out", str(f), "--scenario", str(b), "--quiet"], capsys)
    assert rc == 2 and "is a file" in err and f.read_text() == "x"


# -- item 10: no 64 workers on 2 cores by accident ------------------------------------------
def test_workers_capped_at_the_cores_unless_asked():
    n = default_workers()
    w, warning = capped_workers(n + 62)
    assert w == n and "--oversubscribe" in warning
    assert capped_workers(n + 62, oversubscribe=True) == (n + 62, None)
    assert capped_workers(None) == (n, None)
    assert make_executor(None, n + 1).workers == n
    with pytest.raises(Exception, match="--workers"):
        capped_workers(True)


# -- item 11: two sweeps into one folder ---------------------------------------------------
def test_second_sweep_into_a_locked_folder_exits_2_naming_the_first(tmp_path, capsys):
    b = tmp_path / "b.toml"
    _scenario(b)
    out = tmp_path / "S"
    _started(out, b)
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time\nfrom octoftc.campaign.store import "
                                                     "ResultStore\n"
                               f"s = ResultStore({str(out)!r}); s.lock(); print('locked', flush=True); time.sleep(60)"],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        for args in (["--scenario", str(b), "--healthy", "11111111,11110000"], ["--resume"]):
            rc, err = _run(["sweep", "--out", str(out), "--quiet", *args], capsys)
            assert rc == 2 and f"pid {holder.pid}" in err and "another sweep is running" in err
    finally:
        holder.kill()
        holder.wait()
    s = ResultStore(out)
    s.lock()  # released by the holder's death
    s.unlock()


# -- the fault-injection test: items 9 and 12, and resume after SIGKILL anywhere ---------------
HEALTHY = "11111111,11110000,10101010,01010101,11001100,00110011"
# long enough runs (about 0.1 s of compiled flight each) that a kill lands mid-sweep
ARGS = ["--healthy", HEALTHY, "--duration", "150", "--after", "10", "--chunk-size", "1", "--workers", "2",
        "--quiet"]


def _start(out: Path, *extra, failpoint: str | None = None) -> subprocess.Popen:
    env = dict(os.environ)
    env.pop("OCTOFTC_FAILPOINT", None)
    if failpoint:
        env["OCTOFTC_FAILPOINT"] = failpoint
    return subprocess.Popen([sys.executable, "-c", CLI, "sweep", *ARGS, "--out", str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)


def _watch(proc: subprocess.Popen, until=None, timeout: float = 120.0) -> set[int]:
    """Poll ``proc`` until it ends (or ``until()`` is true); return every descendant seen."""
    seen: set[int] = set()
    t0 = time.monotonic()
    me = psutil.Process(proc.pid)
    while proc.poll() is None:
        try:
            seen.update(c.pid for c in me.children(recursive=True))
        except psutil.NoSuchProcess:
            pass
        if until is not None and until():
            break
        if time.monotonic() - t0 > timeout:
            os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail("sweep did not reach the kill point")
        time.sleep(0.02)
    return seen


def _no_orphans(pids: set[int], within_s: float = 5.0) -> None:
    t0 = time.monotonic()
    alive = set(pids)
    while alive and time.monotonic() - t0 < within_s:
        alive = {p for p in alive if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE}
        time.sleep(0.05)
    assert not alive, f"workers {sorted(alive)} survived their sweep by {within_s} s"


def _readers_see_no_duplicates(out: Path) -> int:
    d = out / "results.parquet"
    if not d.exists():
        return 0
    df = pd.read_parquet(d)
    assert not df["run_index"].duplicated().any(), "pd.read_parquet sees duplicate rows"
    return len(df)


@pytest.mark.slow
def test_sigkill_anywhere_then_resume_equals_an_uninterrupted_sweep(tmp_path):
    from octoftc.campaign.runner import run_chunk

    spec = build_spec(healthy=HEALTHY, duration_s=150.0, after_s=10.0)
    rows = run_chunk(spec.to_json(), list(range(spec.n_runs)))  # the uninterrupted sweep (no executor)
    reference = pa.Table.from_pylist(rows, schema=SCHEMA).to_pandas()
    out = tmp_path / "S"
    store = ResultStore(out)

    # 1. SIGKILL to the main process alone while it flies: its workers must follow it
    p = _start(out)
    pids = _watch(p, until=lambda: len(store.parts()) >= 1)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    assert pids
    _no_orphans(pids)
    n1 = _readers_see_no_duplicates(out)
    assert 1 <= n1 < spec.n_runs

    # 2. SIGKILL to the whole process group, once one more chunk is stored
    before = len(store.parts())
    p = _start(out, "--resume")
    pids = _watch(p, until=lambda: len(store.parts()) > before)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    _no_orphans(pids)
    n2 = _readers_see_no_duplicates(out)
    assert n1 < n2

    # 3. the main process killed in the merge: the merged file written, not yet in place
    p = _start(out, "--resume", failpoint="merge-written")
    pids = _watch(p)
    assert p.returncode == -signal.SIGKILL, p.stderr.read()
    _no_orphans(pids)
    assert _readers_see_no_duplicates(out) == spec.n_runs
    assert len(store.parts()) > 1  # still the parts: the merge never took effect

    # 4. killed in the merge once the merged file is in place, before the old parts are removed
    p = _start(out, "--resume", failpoint="merge-swapped,merge-between-renames")
    _watch(p)
    assert p.returncode == -signal.SIGKILL
    assert _readers_see_no_duplicates(out) in (0, spec.n_runs)  # two renames: briefly absent, never doubled

    # 5. resume: nothing left to fly, the folder repaired
    p = _start(out, "--resume")
    _watch(p)
    assert p.returncode == 0, p.stderr.read()
    assert _readers_see_no_duplicates(out) == spec.n_runs
    assert [q.name for q in store.parts()] == ["part-all.parquet"]
    assert not [q.name for q in out.iterdir() if q.name.startswith(".")]
    assert bitwise_differences(load_results(out), reference) == []


def test_part_write_error_is_an_output_error_and_leaves_no_temporary(tmp_path, monkeypatch):
    import errno

    import octoftc.campaign.store as store_mod
    from octoftc.errors import OutputError

    def full(table, where, **kw):
        Path(where).write_bytes(b"PAR1 half")
        raise OSError(errno.ENOSPC, "No space left on device", str(where))

    monkeypatch.setattr(store_mod.pq, "write_table", full)
    s = ResultStore(tmp_path / "S")
    row = {k: None for k in SCHEMA.names} | {"run_index": 0}
    with pytest.raises(OutputError, match="No space left") as e:
        s.write_part([row])
    assert "results.parquet" in str(e.value)
    assert list((tmp_path / "S" / "results.parquet").iterdir()) == []


# -- issue 25 -----------------------------------------------------------------------------
@pytest.mark.parametrize("command", ["sweep", "compare"])
def test_sweep_or_compare_into_a_run_folder_is_refused(tmp_path, capsys, command):
    """Item 24: compare and sweep --out into an existing run folder exited 0 and mixed their
    files with the run's."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text("{}")
    args = [command, "--out", str(out), "--healthy", "11111111", "--duration", "0.05", "--quiet"]
    rc, err = _run(args, capsys)
    assert rc == 2 and "holds no sweep" in err and "metrics.json" in err
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json"]


def test_relaxed_start_with_a_detector_is_refused_before_anything_is_written(tmp_path, capsys):
    """Item 26: --start relaxed-hover --fdi kalman failed after the sweep had started and left a
    folder that blocked both a new sweep and --resume."""
    out = tmp_path / "S"
    for extra in (["--fdi", "kalman"], ["--fdi", "oracle,smo"], ["--fdi-delay", "0.1"]):
        rc, err = _run(["sweep", "--out", str(out), "--healthy", "case4", "--start", "relaxed-hover",
                        "--duration", "0.05", "--quiet", *extra], capsys)
        assert rc == 2 and "relaxed hover" in err and ("--fdi" in err or "delay" in err), err
        assert not out.exists()


def test_a_corrupt_part_is_named_and_resume_flies_its_runs_again(tmp_path, capsys):
    """Item 19: a corrupt Parquet part was a traceback in sweep-report and sweep --resume."""
    b = tmp_path / "b.toml"
    _scenario(b)
    out, ref = tmp_path / "S", tmp_path / "R"
    args = ["--scenario", str(b), "--healthy", "11111111,11110000,10001000", "--chunk-size", "1", "--workers", "1",
            "--quiet"]
    assert _run(["sweep", "--out", str(ref), *args], capsys)[0] == 0
    store = ResultStore(out)
    spec = build_spec(scenario=str(b), healthy="11111111,11110000,10001000")
    store.prepare(spec, resume=False)
    from octoftc.campaign.runner import run_chunk

    for i in range(3):
        store.write_part(run_chunk(spec.to_json(), [i]))
    part = store.parts()[1]
    part.write_bytes(part.read_bytes()[:50])  # truncated
    for cmd in (["sweep-report", str(out), "--out", str(tmp_path / "r.html")], ["sweep-plot", str(out)]):
        rc, err = _run(cmd, capsys)
        assert rc == 2 and part.name in err and "unreadable" in err
    with pytest.warns(UserWarning, match="unreadable"):
        rc, err = _run(["sweep", "--out", str(out), "--resume", "--quiet"], capsys)
    assert rc == 0
    assert bitwise_differences(load_results(out), load_results(ref)) == []
