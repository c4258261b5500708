"""The shared conformance suite: every registered controller, FDI and allocator kind.

For each kind: hover holds, the run is deterministic, the compiled and the uncompiled
(NUMBA_DISABLE_JIT=1) loops agree, and bad parameters are rejected naming the field.
A kind added to :mod:`octoftc.sim.registry` is picked up here without an edit; a kind registered
at run time (a test's throwaway kind: tests/sim/test_throwaway_kind.py) runs the same checks
through :func:`combo` and the functions below.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from octoftc.errors import ConfigError
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim import registry
from octoftc.sim.engine import simulate

#: The allocator each controller kind is flown with (the pairs of docs/baselines.md);
#: any other controller kind is flown with the default allocator.
PAIRS = {"px4": "seqdesat", "indi": "wls"}
CONTROLLER_FOR_ALLOCATOR = {"blocks": "smc", "joint": "smc", "seqdesat": "px4", "wls": "indi"}


def conformance_set(c):
    """The fault set a controller kind is flown on: healthy, unless the kind module names the
    set it is meant for (``CONFORMANCE_SET``; e.g. primary-axis, for yaw-free flight)."""
    w = getattr(registry.kind_module("controller", c), "CONFORMANCE_SET", None)
    return {} if w is None else {"faults.effectiveness": [float(v) for v in w], "faults.onset_s": 0.0}


def combo(stage, kind):
    """(stage, kind, scenario changes) of one registered kind: how the suite flies it."""
    if stage == "controller":
        return (stage, kind, {"controller": {"kind": kind}, "allocation": {"kind": PAIRS.get(kind, "joint")},
                              **conformance_set(kind)})
    if stage == "allocation":
        return (stage, kind, {"controller": {"kind": CONTROLLER_FOR_ALLOCATOR.get(kind, "smc")},
                              "allocation": {"kind": kind}})
    return (stage, kind, {stage: {"kind": kind}})


def combos():
    """Every kind of the registry's tables as they are now (a kind registered later, e.g. by a
    test's fixture, is flown through :func:`combo` and the check functions below)."""
    return [combo(stage, k) for stage, table in (("controller", registry.CONTROLLERS),
                                                 ("allocation", registry.ALLOCATORS), ("fdi", registry.FDI_KINDS))
            for k in table]


COMBOS = combos()
IDS = [f"{s}-{k}" for s, k, _ in COMBOS]


def hover(changes, **kw):
    """A hover at the origin (the start point): no climb, no rose."""
    sc = builtin_scenario("case1").with_(**{"trajectory.amplitude_m": 0.0, "trajectory.climb_s": 0.0,
                                            "trajectory.z_des_m": 0.0, "trajectory.ramp_s": 0.0, "after_s": 0.0})
    return sc.with_(**changes, **kw)


@pytest.mark.parametrize("stage,kind,changes", COMBOS, ids=IDS)
def test_hover_holds(stage, kind, changes):
    if not getattr(registry.kind_module(stage, kind), "CONFORMANCE_HOVER", True):
        pytest.skip(f"{stage} kind {kind!r} holds set points given from outside, not a position "
                    "(its own tests fly it: tests/envs)")
    res = simulate(hover(changes, duration_s=3.0, **{"wind.enabled": False, "noise.enabled": False}))
    assert res.completed, res.failure
    m = res.metrics
    assert m["position_max_error_m"] < 0.01, m["position_max_error_m"]
    assert m["tilt_max_deg"] < 0.5
    # in gusts and noise it stays close too
    res = simulate(hover(changes, duration_s=3.0))
    assert res.completed and res.metrics["position_max_error_m"] < 0.1


@pytest.mark.parametrize("stage,kind,changes", COMBOS, ids=IDS)
def test_deterministic(stage, kind, changes):
    a = simulate(hover(changes, duration_s=1.0, seed=7))
    b = simulate(hover(changes, duration_s=1.0, seed=7))
    c = simulate(hover(changes, duration_s=1.0, seed=8))
    assert np.array_equal(a.log, b.log) and np.array_equal(a.raw_metrics, b.raw_metrics)
    assert not np.array_equal(a.log, c.log)  # the seed matters (wind and noise)


def test_jit_equals_no_jit():
    """One subprocess with the JIT disabled flies every combination for 0.1 s."""
    check_jit_equals_no_jit(COMBOS)


def check_jit_equals_no_jit(combos):
    """Fly ``combos`` for 0.1 s with the JIT on here and off in a subprocess: the logs agree. The
    subprocess is given the kinds registered at run time (``registry.added_kinds``) and ``sys.path``."""
    kinds = registry.added_kinds()
    code = ("import json, sys; sys.path += json.loads(sys.argv[1]); from octoftc.sim import registry;"
            "registry.add_kinds(json.loads(sys.argv[2])); from tests.sim.test_conformance import hover;"
            "from octoftc.sim.engine import simulate;"
            "print(json.dumps([simulate(hover(ch, duration_s=0.1)).log.tolist() for ch in json.loads(sys.argv[3])]))")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    args = [json.dumps([p for p in sys.path if p]), json.dumps(kinds), json.dumps([ch for _, _, ch in combos])]
    out = subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True, text=True, timeout=600,
                         cwd=root)
    assert out.returncode == 0, out.stderr[-2000:]
    logs = json.loads(out.stdout)
    assert len(logs) == len(combos)
    for (stage, kind, ch), py in zip(combos, logs):
        jit = simulate(hover(ch, duration_s=0.1)).log
        np.testing.assert_allclose(np.array(py), jit, rtol=1e-9, atol=1e-9, err_msg=f"{stage} {kind}")


@pytest.mark.parametrize("stage,kind,changes", COMBOS, ids=IDS)
def test_bad_parameters_rejected_naming_the_field(stage, kind, changes):
    with pytest.raises(ConfigError) as e:
        hover({stage: {"kind": kind, "no_such_parameter": 1.0}})
    assert f"{stage}.no_such_parameter" in str(e.value)
    cls = registry.kind_config_class(stage, kind)
    floats = [n for n, f in cls.model_fields.items() if f.annotation in (float,) or "float" in str(f.annotation)]
    if floats:
        with pytest.raises(ConfigError) as e:
            hover({stage: {"kind": kind, floats[0]: float("nan")}})
        assert f"{stage}.{floats[0]}" in str(e.value)


@pytest.mark.parametrize("stage", ["controller", "fdi", "allocation"])
def test_unknown_kind_lists_the_known_ones(stage):
    with pytest.raises(ConfigError) as e:
        hover({stage: {"kind": "no-such-kind"}})
    msg = str(e.value)
    assert f"{stage}.kind" in msg
    for k in registry.STAGES[stage]:
        assert k in msg
