"""Issue 25: the Python API records the flight it flew and refuses bad arguments by name."""

import json
import math

import numpy as np
import pytest

from octoftc.analysis.io import write_run
from octoftc.errors import ConfigError
from octoftc.scenarios.builtin import builtin_scenario, resolve_scenario
from octoftc.sim.engine import BatchSimulator, Simulator, simulate


def short(name="case1", **kw):
    return builtin_scenario(name).with_(duration_s=0.5, **kw)


def test_reset_seed_is_recorded_and_refly_repeats_the_flight(tmp_path):
    """Item 1: Simulator.reset(seed) -> metrics.json and scenario.toml say seed 7, and the
    stored scenario flies the same flight bit for bit."""
    s = Simulator(short())
    s.reset(seed=7)
    s.advance(500)
    res = s.result()
    assert res.scenario.seed == 7 and res.metrics["seed"] == 7
    out = tmp_path / "seed7"
    write_run(res, out, plots=False)
    assert json.loads((out / "metrics.json").read_text())["seed"] == 7
    again = simulate(resolve_scenario(str(out / "scenario.toml")))
    assert np.array_equal(again.log, res.log) and np.array_equal(again.raw_metrics, res.raw_metrics)
    s.reset()  # the last seed given stays
    assert s.result().scenario.seed == 7


@pytest.mark.parametrize("bad", [2.9, "10", True, -5, 10**30, float("nan"), None, np.float64(3.0)])
def test_advance_refuses_non_integer_step_counts(bad):
    """Item 13: anything but an integer >= 0 is a ConfigError naming n_steps."""
    s = Simulator(short())
    with pytest.raises(ConfigError) as e:
        s.advance(bad)
    assert e.value.field == "n_steps" and "n_steps" in str(e.value)
    assert s.steps == 0
    assert s.advance(np.int64(3)) == 3 and s.advance(0) == 0


@pytest.mark.parametrize("u", [np.full(8, np.nan), np.r_[np.ones(7), np.inf], ["a"] * 8, np.ones((2, 8))])
def test_advance_refuses_non_finite_or_misshapen_commands(u):
    """Item 8: a NaN command is not a silent 'motor off'."""
    s = Simulator(short())
    with pytest.raises(ConfigError) as e:
        s.advance(1, rotor_commands=u)
    assert e.value.field == "rotor_commands" and s.steps == 0


@pytest.mark.parametrize("seed", [2**63, -1, 1.0, True, "3"])
def test_seeds_out_of_range_are_refused(seed):
    """Item 13: seeds above 2^63 - 1 (the schema's bound) are refused by the API too."""
    s = Simulator(short())
    with pytest.raises(ConfigError) as e:
        s.reset(seed=seed)
    assert e.value.field == "seed"


def test_batch_errors_are_named():
    """Item 13: BatchSimulator shape and seed errors name the argument."""
    b = BatchSimulator([short(), short(seed=2)])
    with pytest.raises(ConfigError, match="seeds"):
        b.reset(seeds=[1, 2, 3])
    with pytest.raises(ConfigError, match=r"seeds\[1\]"):
        b.reset(seeds=[1, 2**63])
    for u in (np.ones(8), np.ones((3, 8)), np.ones(16), np.full((2, 8), np.nan)):
        with pytest.raises(ConfigError) as e:
            b.advance(1, rotor_commands=u)
        assert e.value.field == "rotor_commands"
    with pytest.raises(ConfigError, match="n_steps"):
        b.advance(1.5)
    b.reset(seeds=[5, 6])
    assert [s.result().scenario.seed for s in b.sims] == [5, 6]


@pytest.mark.parametrize("chunk", [0, -1, 0.5, "10", True, math.inf])
def test_simulate_refuses_chunk_steps_that_never_end(chunk):
    """Item 14: chunk_steps = 0, -1 or 0.5 hung forever."""
    with pytest.raises(ConfigError) as e:
        simulate(short(), chunk_steps=chunk)
    assert e.value.field == "chunk_steps"


def test_relaxed_start_with_trim_already_set_does_not_say_to_set_it():
    """Item 32: with modes.select = 'trim' set, the error said to set modes.select = 'trim'."""
    from octoftc.errors import DesignError
    from octoftc.sim.engine import prepare

    sc = builtin_scenario("case4-spin-trim").with_(**{"faults.effectiveness": [1.0] * 8,
                                                      "initial.state": "relaxed-hover"})
    assert sc.modes.select == "trim"
    with pytest.raises(DesignError) as e:
        prepare(sc)
    assert e.value.field == "initial.state" and "set modes.select" not in str(e.value)
    assert "needs modes.select = 'trim'" not in str(e.value) and "start level" in str(e.value)
