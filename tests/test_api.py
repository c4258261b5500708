"""The public API at the top level (issue 24, item 6; docs/api.md): ``octoftc.Simulator``,
``BatchSimulator``, ``simulate``, ``load_scenario`` and ``Scenario``."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import pytest

import octoftc
from octoftc.errors import ConfigError
from octoftc.scenarios import schema
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim import engine

PUBLIC = ("Simulator", "BatchSimulator", "simulate", "load_scenario", "Scenario")


@pytest.mark.parametrize("name", PUBLIC)
def test_public_names_are_at_the_top_level_with_numpydoc_docstrings(name):
    obj = getattr(octoftc, name)
    assert name in octoftc.__all__ and name in dir(octoftc)
    doc = inspect.getdoc(obj)
    sections = re.findall(r"^(\w[\w ]*)\n-{3,}$", doc, re.M)
    assert "Examples" in sections, (name, sections)
    assert ("Parameters" in sections) or ("Attributes" in sections), (name, sections)
    if inspect.isfunction(obj):
        assert "Returns" in sections and "Raises" in sections, (name, sections)
    summary = doc.splitlines()[0]
    assert summary.endswith(".") and len(summary) <= 100, summary


def test_the_top_level_objects_are_the_engines():
    assert octoftc.Scenario is schema.Scenario
    assert issubclass(octoftc.Simulator, engine.Simulator)
    assert issubclass(octoftc.BatchSimulator, engine.BatchSimulator)
    assert octoftc.SimResult is engine.SimResult
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        octoftc.nope  # noqa: B018


def test_load_scenario_takes_a_builtin_name():
    sc = octoftc.load_scenario("case3")
    assert isinstance(sc, octoftc.Scenario)
    assert sc == builtin_scenario("case3")


def test_load_scenario_takes_a_file(tmp_path):
    sc = builtin_scenario("case2").with_(seed=7, name="mine")
    path = tmp_path / "mine.toml"
    path.write_text(schema.scenario_to_toml(sc))
    for src in (path, str(path)):
        got = octoftc.load_scenario(src)
        assert got.name == "mine" and got.seed == 7 and got.faults.effectiveness == sc.faults.effectiveness
    other = tmp_path / "no_suffix"  # an existing file is read whatever its name
    other.write_text(schema.scenario_to_toml(sc))
    assert octoftc.load_scenario(str(other)).seed == 7


def test_load_scenario_takes_a_dict_and_a_scenario():
    sc = octoftc.load_scenario({"name": "d", "seed": 3, "faults": {"effectiveness": [1, 1, 1, 1, 1, 1, 1, 0]}})
    assert sc.name == "d" and sc.seed == 3 and sc.faults.effectiveness[-1] == 0.0
    assert sc.controller.kind == "smc"  # the defaults fill the rest
    assert octoftc.load_scenario({}).faults.effectiveness == [1.0] * 8
    assert octoftc.load_scenario(sc) is sc


@pytest.mark.parametrize("source,field,named", [
    ("nope", "scenario", "'nope'"),  # not a built-in: the known ones are listed
    ("missing.toml", "scenario", "'missing.toml'"),
    ({"seed": -1}, "seed", "'seed'"),
    ({"bogus": 1}, "bogus", "'bogus'"),
    ({"controller": {"kind": "nope"}}, "controller.kind", "'nope'"),
    (42, "scenario", "42"),
    (None, "scenario", "None"),
    (["case1"], "scenario", "['case1']"),
    ("x" * 5000, "scenario", "'xxxx"),  # a name the file system refuses: no OSError
])
def test_load_scenario_errors_name_the_input(source, field, named):
    with pytest.raises(ConfigError) as ei:
        octoftc.load_scenario(source)
    assert ei.value.field == field
    assert named in str(ei.value)
    assert len(str(ei.value)) < 2000


def test_load_scenario_refuses_an_invalid_file_naming_it(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("seed = [")
    with pytest.raises(ConfigError, match="bad.toml.*not valid TOML"):
        octoftc.load_scenario(bad)
    wrong = tmp_path / "wrong.toml"
    wrong.write_text("seed = -2\n")
    with pytest.raises(ConfigError, match=r"(?s)wrong\.toml.*'seed'") as ei:
        octoftc.load_scenario(str(wrong))
    assert ei.value.field == "seed"


def test_simulator_and_simulate_accept_what_load_scenario_accepts(monkeypatch):
    """The wrappers pass the loaded scenario to the engine (no flight: the engine is stubbed)."""
    seen = []
    monkeypatch.setattr(engine.Simulator, "__init__", lambda self, sc, seed=None: seen.append((sc, seed)))
    monkeypatch.setattr(engine, "simulate", lambda sc, chunk_steps=None: ("flown", sc, chunk_steps))
    octoftc.Simulator("case5", seed=4)
    assert seen[-1] == (builtin_scenario("case5"), 4)
    octoftc.Simulator({"name": "d"})
    assert seen[-1][0].name == "d"
    flown, sc, chunk = octoftc.simulate("case4", chunk_steps=100)
    assert sc == builtin_scenario("case4") and chunk == 100
    with pytest.raises(ConfigError, match="expected a list of scenarios"):
        octoftc.BatchSimulator("case1")
    with pytest.raises(ConfigError, match="unknown scenario 'nope'"):
        octoftc.Simulator("nope")


def test_simulate_flies_as_the_engine_does():
    sc = octoftc.load_scenario("case1").with_(duration_s=0.2, log_every=0)
    res = octoftc.simulate(sc)
    ref = engine.simulate(sc)
    assert res.completed and res.steps == 200
    timing = ("compile_time_s", "wall_time_s")
    assert {k: v for k, v in res.metrics.items() if k not in timing} == \
        {k: v for k, v in ref.metrics.items() if k not in timing}
    sim = octoftc.Simulator(sc)
    assert sim.advance(50) == 50 and abs(sim.t - 0.05) < 1e-12


def test_readme_python_examples_use_the_public_api():
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, re.S)
    assert blocks
    for block in blocks:
        assert "octoftc.sim." not in block and "octoftc.scenarios." not in block, block
