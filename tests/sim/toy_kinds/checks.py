"""The checks of tests/sim/test_throwaway_kind.py (issue 24, item 1): a throwaway kind, registered
only here, passes the conformance suite, ``octoftc compare`` and ``octoftc design`` with no other
file edited.

Not collected by a plain ``pytest`` run (the file name does not match ``test_*.py``):
test_throwaway_kind.py runs this file in a child pytest with a Numba cache of its own, because
Numba's index of a cached function lists the argument types of every compiled signature, pickled
by reference: once the loop had been compiled for a kind of ``toy_kinds``, every other process
using that cache (the rest of the suite, a sweep's workers) failed on reading the loop's index
(``ModuleNotFoundError: No module named 'toy_kinds'``).

The kinds (``toy-pd``, a PD hover controller; ``toy-pinv``, a damped weighted pseudo-inverse
allocator) are added to the tables of :mod:`octoftc.sim.registry` by the fixture
:func:`toy_kinds` for one test; nothing in ``src`` names them. Every behaviour that differs by
kind is read from their modules through the declared hooks (``DIAG_NAMES``,
``design_report``/``design_text``), the rest from the hooks' defaults.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
import test_conformance as conformance  # the shared suite (tests/sim is on sys.path, as for pytest's own import)

from octoftc.campaign.store import load_results
from octoftc.cli import main
from octoftc.errors import ConfigError
from octoftc.sim import registry

if "throwaway-" not in Path(os.environ.get("OCTOFTC_CACHE_DIR", "")).name:  # not the shared cache (docstring)
    pytest.skip("run through tests/sim/test_throwaway_kind.py, which gives it a Numba cache of its own",
                allow_module_level=True)

HERE = Path(__file__).resolve().parent.parent  # tests/sim: the folder toy_kinds is imported from
TOYS = {"controller": {"toy-pd": "toy_kinds.toy_pd"}, "allocation": {"toy-pinv": "toy_kinds.toy_pinv"}}
CASES = [(stage, kind) for stage, table in TOYS.items() for kind in table]
IDS = [f"{s}-{k}" for s, k in CASES]


@pytest.fixture
def toy_kinds(monkeypatch):
    """The throwaway kinds, registered for one test (the tables are restored after it)."""
    monkeypatch.syspath_prepend(str(HERE))
    for stage, table in TOYS.items():
        for kind, path in table.items():
            monkeypatch.setitem(registry.STAGES[stage], kind, path)
    return TOYS


def test_the_kinds_are_registered_only_by_the_fixture(tmp_path, capsys):
    for stage, kind in CASES:
        assert kind not in registry.STAGES[stage]
        with pytest.raises(ConfigError) as e:
            conformance.hover({stage: {"kind": kind}})
        assert f"{stage}.kind" in str(e.value)
    assert registry.added_kinds() == {}
    assert main(["compare", "--controllers", "smc,toy-pd", "--out", str(tmp_path / "c"), "--quiet"]) == 2
    assert "'toy-pd'" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_the_registry_reports_the_added_kinds(toy_kinds):
    assert registry.added_kinds() == TOYS
    from toy_kinds import toy_pd

    assert registry.diag_names("toy-pd") == toy_pd.DIAG_NAMES  # hook read from the kind's module
    assert registry.default_allocation("toy-pd") is None  # hook absent: the scenario's default


# -- the conformance suite's checks, for the throwaway kinds --------------------------------

@pytest.mark.parametrize("stage,kind", CASES, ids=IDS)
def test_conformance_hover_holds(toy_kinds, stage, kind):
    conformance.test_hover_holds(*conformance.combo(stage, kind))


@pytest.mark.parametrize("stage,kind", CASES, ids=IDS)
def test_conformance_deterministic(toy_kinds, stage, kind):
    conformance.test_deterministic(*conformance.combo(stage, kind))


@pytest.mark.parametrize("stage,kind", CASES, ids=IDS)
def test_conformance_bad_parameters_rejected_naming_the_field(toy_kinds, stage, kind):
    conformance.test_bad_parameters_rejected_naming_the_field(*conformance.combo(stage, kind))


@pytest.mark.parametrize("stage", sorted(TOYS))
def test_conformance_unknown_kind_lists_the_known_ones(toy_kinds, stage):
    conformance.test_unknown_kind_lists_the_known_ones(stage)  # the toy kinds among the known ones


def test_conformance_jit_equals_no_jit(toy_kinds):
    conformance.check_jit_equals_no_jit([conformance.combo(s, k) for s, k in CASES])


def test_the_toy_kinds_fly_together_and_are_honest(toy_kinds):
    """Both throwaway kinds in one loop, on case1's climb and rose with wind and noise; and the
    allocator follows the report: with rotor 1 reported failed, the other seven make the whole
    demanded wrench (the log's demand minus B W_reported u is nil) and the flight holds."""
    from octoftc.scenarios.builtin import builtin_scenario
    from octoftc.sim import records as R
    from octoftc.sim.engine import simulate

    sc = builtin_scenario("case1").with_(duration_s=4.0, after_s=1.0, controller={"kind": "toy-pd"},
                                         allocation={"kind": "toy-pinv"})
    res = simulate(sc)
    assert res.completed, res.failure
    m = res.metrics
    assert math.isfinite(m["position_rms_error_m"]) and m["position_max_error_m"] < 0.2, m["position_max_error_m"]
    assert m["tilt_max_deg"] < 10.0
    sc1 = sc.with_(**{"faults.effectiveness": [0.0] + [1.0] * 7, "faults.onset_s": 1.0})
    res1 = simulate(sc1)
    assert res1.completed, res1.failure
    assert res1.metrics["position_max_error_m"] < 0.2
    names = [c for c, _ in R.log_channels(8)]
    col = {c: i for i, c in enumerate(names)}
    after = res1.log[:, col["t"]] > 1.01
    assert after.sum() > 1000 and np.all(res1.log[after, col["fdi_w1"]] == 0.0)
    assert np.all(res1.log[after, col["rotor1_speed"]] == 0.0)
    unalloc = res1.log[after][:, [col[f"{a}_unallocated"] for a in ("Fz", "L", "M", "N")]]
    assert np.abs(unalloc).max() < 1e-6 * np.abs(res1.log[after, col["Fz_demand"]]).max()


# -- octoftc compare and octoftc design ------------------------------------------------------

def test_compare_flies_the_throwaway_controller(toy_kinds, tmp_path):
    """``octoftc compare`` with the throwaway controller beside the SMC, on a spawned worker (which
    is given the kinds registered here): its rows, its kind, finite metrics, its name in the report."""
    out = tmp_path / "cmp"
    argv = ["compare", "--controllers", "smc,toy-pd", "--healthy", "11111111", "--wind", "paper-indoor",
            "--seeds", "1", "--duration", "3", "--after", "1", "--workers", "1", "--quiet", "--out", str(out)]
    assert main(argv) == 0
    df = load_results(out)
    assert sorted(df["controller"]) == ["smc", "toy-pd"]
    toy = df[df["controller"] == "toy-pd"].iloc[0]
    assert toy["controller_kind"] == "toy-pd" and toy["allocation"] == "joint"
    assert bool(toy["completed"]), toy["failure_reason"]
    assert math.isfinite(toy["position_rms_error_m"]) and toy["position_rms_error_m"] < 0.1
    report = (out / "report.md").read_text()
    rows = [ln for ln in report.splitlines() if ln.startswith("| toy-pd |")]
    assert rows and "throwaway PD hover controller" in rows[0]  # the kind's own description (its docstring)
    survival = report.split("## Survival by set size")[1].split("##")[0]
    assert "| toy-pd | 100 % |" in survival  # its run survived, counted in the report's own table
    assert "| set | smc | toy-pd |" in report  # and its RMS column beside the SMC's
    spec = json.loads((out / "sweep.json").read_text())["spec"]
    assert spec["controller_changes"]["toy-pd"] == {"controller": {"kind": "toy-pd"}}


def test_design_prints_the_throwaway_controllers_design(toy_kinds, tmp_path, capsys):
    sc = tmp_path / "toy.toml"
    sc.write_text('name = "toy"\n\n[controller]\nkind = "toy-pd"\nk_att = 144.0\nd_att = 19.2\n')
    assert main(["design", str(sc), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["kind"] == "toy-pd"
    att = data["loops"]["attitude"]
    assert att["kp"] == 144.0 and att["natural_frequency_radps"] == pytest.approx(12.0)
    assert att["damping_ratio"] == pytest.approx(0.8)
    for loop in data["loops"].values():  # every loop's poles are in the left half plane
        assert all(re < 0 for re, _ in loop["poles"])
    assert main(["design", str(sc)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("toy-pd design") and "wn = 12 rad/s" in text
    # an allocator-only throwaway changes nothing of the controller's design (the smc's, hook present)
    sc.write_text('name = "toy2"\n\n[allocation]\nkind = "toy-pinv"\n')
    assert main(["design", str(sc), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) != data
