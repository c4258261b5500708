"""Issue 25, acceptance: the report's refly command and each run's own `scenario.toml`
reproduce the sweep's rows bit for bit, for every option that decides a run -- --sequence,
--start, --fdi (an axis), --wind (compare's axis), the controller (compare's axis) and
--effectiveness -- and for failures (reason and time) as well as survivors.

Three tiny sweeps are flown through the real CLI (sweep, sweep, compare; the chunks inline,
the executors' own equivalence is tests/campaign/test_sweep_executors.py). Then, for every
fault set of each, the refly command the report prints is run through the real CLI into a
new folder, and a sample of rows is flown again from `run_scenario_toml` (the TOML the
report links) with `octoftc run`: every metric, the outcome, the failure reason, time and
value, the mode and the start must equal the stored row's, float bit patterns included
(test_refly_command_keeps_every_option in test_sweep_report.py compares the rebuilt
scenarios without flying)."""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from unittest import mock

import numpy as np
import pytest

pytest.importorskip("plotly")

from octoftc.campaign import report_html as R  # noqa: E402
from octoftc.cli import main  # noqa: E402
from octoftc.sim.records import METRIC_NAMES  # noqa: E402
from octoftc.campaign.executors import InlineExecutor  # noqa: E402

#: The sweeps: each command line exercises some of the options (all of them together).
SWEEPS = {
    # sequential failures in flight, two detectors (an axis), two effectiveness levels, an FDI
    # delay, a rotor speed limit
    "sequence-fdi-effectiveness": ["sweep", "--healthy", "case4,10001000", "--sequence", "0.08", "--onset", "0.1",
                                   "--fdi", "oracle,kalman", "--effectiveness", "1,0.7", "--fdi-delay", "0.01",
                                   "--rotor-speed-max", "9123.456789", "--duration", "0.8", "--after", "0.2"],
    # the relaxed start (11000000 starts relaxed and diverges), two seeds, still air
    "start": ["sweep", "--healthy", "case5,11000000", "--start", "auto", "--seeds", "2", "--seed", "11",
              "--no-wind", "--no-noise", "--duration", "0.6", "--after", "0.2"],
    # compare: two controllers x two wind presets, in flight and from the start
    "controller-wind": ["compare", "--healthy", "case4,10001000", "--controllers", "smc,px4", "--wind",
                        "paper-indoor,light", "--onset", "0,0.2", "--duration", "0.6", "--after", "0.2"],
}
#: The columns a rebuilt run must reproduce: what it flew and everything it measured.
ROW_COLUMNS = ("set", "mask", "effectiveness_level", "effectiveness", "onset_s", "seed", "duration_s", "dt_s",
               "fdi_delay_s", "controller", "controller_kind", "wind_preset", "fdi", "allocation", "wind", "noise",
               "start", "foreknowledge", "completed", "outcome", "failure_time_s", "failure_reason",
               "failure_value", "failure_unit", "failure_state", "mode", "healthy_rotors", "tilt_largest_deg",
               *METRIC_NAMES)
#: The keys of a row that `octoftc run` writes to metrics.json (as the same quantities).
RUN_KEYS = ("start", "completed", "mode", "healthy_rotors", *METRIC_NAMES)
#: The run's own identity: where the refly puts it (its index in the smaller sweep).
KEY = ("set", "effectiveness_level", "onset_s", "seed", "controller", "wind_preset", "fdi")




def cli(args: list[str]) -> int:
    with mock.patch("octoftc.campaign.executors.make_executor", lambda *a, **k: InlineExecutor()):
        return main(args)


def bits(v):
    """A value compared bit for bit: floats by their IEEE-754 pattern, arrays element-wise,
    None and NaN alike (a missing value)."""
    if isinstance(v, (list, tuple, np.ndarray)):
        return tuple(bits(e) for e in v)
    if isinstance(v, (np.bool_, bool)):
        return ("v", bool(v))
    if isinstance(v, (float, np.floating, int, np.integer)):  # an integer stored as a float is the same
        return ("nan",) if v != v else ("f", np.float64(v).view(np.int64).item())
    if v is None:
        return ("nan",)
    return ("v", v)


def differences(row, other: dict, columns) -> dict:
    return {c: (row[c], other.get(c)) for c in columns if bits(row[c]) != bits(other.get(c))}


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    from octoftc.campaign.store import ResultStore, load_results

    base = tmp_path_factory.mktemp("refly")
    out = {}
    for name, args in SWEEPS.items():
        d = base / name
        assert cli(args + ["--out", str(d), "--quiet"]) == 0
        out[name] = (d, load_results(d), ResultStore(d).read_manifest()["spec"])
    return base, out


def test_the_sweeps_exercise_every_option(sweeps):
    """The property below is only as strong as the rows: sequential faults, the relaxed start,
    both detectors, both controllers and winds, two levels, failures and survivors."""
    _, s = sweeps
    seq = s["sequence-fdi-effectiveness"][1]
    assert set(seq["fdi"]) == {"oracle", "kalman"} and set(seq["effectiveness_level"]) == {1.0, 0.7}
    st = s["start"][1]
    assert set(st["start"]) == {"level", "relaxed-hover"} and set(st["seed"]) == {11, 12}
    assert not st["wind"].any() and not st["noise"].any()
    cw = s["controller-wind"][1]
    assert set(cw["controller"]) == {"smc", "px4"} and set(cw["wind_preset"]) == {"paper-indoor", "light"}
    rows = [df for _, df, _ in s.values()]
    assert any((~df["completed"]).any() for df in rows) and all(df["completed"].any() for df in rows)
    assert any(df["failure_reason"].fillna("").str.startswith("tilt").any() for df in rows)


@pytest.mark.parametrize("name", list(SWEEPS))
def test_refly_command_reproduces_every_row_bit_for_bit(sweeps, name, tmp_path):
    """Every set's refly command (as the report prints it, one per set and axis value),
    run through the real CLI, flies exactly the set's rows again, bit for bit."""
    _, s = sweeps
    d, df, spec = s[name]
    seen = set()
    for axis, g in R.axis_groups(df, spec):
        for rec in R.set_summaries(g, spec, axis):
            args = shlex.split(rec["sweep_command"])
            assert args[0] == "octoftc" and args[-2] == "--out"
            out = tmp_path / f"r{len(seen)}"
            assert cli(args[1:-1] + [str(out), "--quiet"]) == 0, rec["sweep_command"]
            from octoftc.campaign.store import load_results

            new = load_results(out)
            mine = g[g["set"] == rec["set"]]
            assert len(new) == len(mine), rec["sweep_command"]
            by_key = {tuple(r[k] for k in KEY): r for _, r in new.iterrows()}
            for _, row in mine.iterrows():
                k = tuple(row[c] for c in KEY)
                assert k in by_key, (k, rec["sweep_command"])
                diff = differences(row, by_key[k].to_dict(), ROW_COLUMNS)
                assert not diff, (rec["sweep_command"], k, diff)
                seen.add(int(row["run_index"]))
    assert seen == set(df["run_index"])  # every row of the sweep was reflown


@pytest.mark.parametrize("name", list(SWEEPS))
def test_the_runs_scenario_toml_reproduces_its_row_bit_for_bit(sweeps, name, tmp_path, capsys):
    """The TOML the report links for a run (`run_scenario_toml`, as `octoftc run` reads it)
    flies the row again: `octoftc run` exits 0 for a survivor and 3 for a failure, and its
    metrics.json has the row's values, bit for bit, failure reason and time included."""
    import pandas as pd

    _, s = sweeps
    d, df, spec = s[name]
    sample = pd.concat([df[~df["completed"]],
                        df[df["completed"]].drop_duplicates(["controller", "wind_preset", "fdi", "start",
                                                             "effectiveness_level"])])
    assert len(sample) >= 2
    for _, row in sample.iterrows():
        text = R.run_scenario_toml(spec, int(row["run_index"]))
        assert text is not None
        f = tmp_path / f"run{int(row['run_index'])}.toml"
        f.write_text(text)
        out = tmp_path / f"o{int(row['run_index'])}"
        rc = main(["run", str(f), "--out", str(out), "--no-plots"])
        assert rc == (0 if row["completed"] else 3), capsys.readouterr().err
        m = json.loads((out / "metrics.json").read_text())
        got = {k: m[k] for k in RUN_KEYS}
        fail = m["failure"] or {}
        got.update(failure_reason=fail.get("reason"), failure_time_s=fail.get("time_s"),
                   failure_value=fail.get("value"), failure_unit=fail.get("unit"))
        cols = RUN_KEYS + ("failure_reason", "failure_time_s", "failure_value", "failure_unit")
        diff = differences(row, got, cols)
        assert not diff, (name, int(row["run_index"]), diff)
        assert m["seed"] == row["seed"] and m["duration_s"] == row["duration_s"]
        assert Path(out / "scenario.toml").is_file()


def test_a_sequence_that_ends_after_the_run_is_refused(tmp_path, capsys):
    """`sweep --sequence 0.15 --onset 0.1 --duration 0.8` on a set of 6 failed rotors flew
    runs whose last failure (0.85 s) never happened, and the scenario.toml the report links
    for them was refused by `octoftc run` (exit 2, faults.events[5].onset_s): the refly of
    the row failed. The sweep refuses it now, naming --sequence, before writing anything."""
    from octoftc.campaign.spec import build_spec
    from octoftc.errors import ConfigError

    out = tmp_path / "s"
    assert cli(["sweep", "--healthy", "10001000", "--sequence", "0.15", "--onset", "0.1", "--duration", "0.8",
                "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--sequence" in err and "0.85" in err and not out.exists()
    # at a level below 1 every rotor fails in turn (8 events): 0.1 + 7 x 0.1 = 0.8 s is the end
    with pytest.raises(ConfigError) as e:
        build_spec(healthy="11111110", effectiveness="0.5", sequence_s=0.1, onsets="0.1", duration_s=0.8)
    assert e.value.field == "--sequence"
    spec = build_spec(healthy="11111110", effectiveness="0.5", sequence_s=0.1, onsets="0.1", duration_s=0.81)
    sc = spec.scenario_for(spec.runs[0])
    assert len(sc.faults.events) == 8 and max(ev.onset_s for ev in sc.faults.events) < sc.duration_s
