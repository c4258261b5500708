"""Issue 25, property-based: any argument to the Python API (Simulator.advance / reset,
BatchSimulator, simulate) either works as documented or raises a ConfigError naming the
argument -- never a raw numpy/Numba error, a hang or a silent misreading (2.9 steps, NaN
commands). A flight that diverges is a result (failure set), not an exception.
Together with tests/envs/test_gym_hypothesis.py: 400 examples, well under 60 s once compiled."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from octoftc.analysis.io import dumps_json
from octoftc.errors import ConfigError
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim.engine import BatchSimulator, Simulator, simulate

SC = builtin_scenario("case1").with_(duration_s=0.05)  # 50 steps
N = 8
SETTINGS = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

scalars = st.one_of(
    st.integers(min_value=-(10**3), max_value=10**3),
    st.sampled_from([0, 1, 49, 50, 51, 2**63 - 1, 2**63, -(2**63), 10**30, -1]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(), st.none(), st.text(max_size=4), st.just([3]), st.just(np.int64(7)), st.just(np.float64(2.0)),
)
entries = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(min_value=0, max_value=4e7),
                    st.sampled_from([0.0, -1.0, 1e300, math.nan, math.inf]))
commands = st.one_of(
    st.lists(entries, min_size=N, max_size=N),
    st.lists(entries, min_size=0, max_size=12),
    st.lists(st.lists(entries, min_size=N, max_size=N), min_size=1, max_size=3),
    st.sampled_from(["abc", None, 5.0, {"a": 1}]),
)


@pytest.fixture(scope="module")
def sim():
    return Simulator(SC)


@pytest.fixture(scope="module")
def batch():
    return BatchSimulator([SC, SC.with_(seed=2)])


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _result_is_sound(s):
    res = s.result()
    json.loads(dumps_json(res.metrics))  # strict JSON whatever happened
    assert res.completed or res.partial or res.failure is not None


@SETTINGS
@given(n=scalars, u=st.one_of(st.none(), commands))
def test_advance(sim, n, u):
    if sim.done:
        sim.reset()
    k0 = sim.steps
    try:
        flown = sim.advance(n, rotor_commands=u)
    except ConfigError as exc:
        assert exc.field in ("n_steps", "rotor_commands"), exc
        assert sim.steps == k0  # nothing flown
        if exc.field == "n_steps":
            assert not (_is_int(n) and 0 <= n < 2**63)
        return
    assert _is_int(n) and 0 <= n < 2**63
    assert flown == sim.steps - k0 and (flown == min(n, 50 - k0) or sim.done)  # done: diverged
    if u is not None:
        a = np.asarray(u, float)
        assert a.shape == (N,) and np.isfinite(a).all()
    _result_is_sound(sim)


@SETTINGS
@given(seed=scalars)
def test_reset(sim, seed):
    try:
        sim.reset(seed=seed)
    except ConfigError as exc:
        assert exc.field == "seed" and not (_is_int(seed) and 0 <= seed < 2**63)
        return
    assert seed is None or (_is_int(seed) and sim.result().scenario.seed == seed)
    assert sim.steps == 0


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seeds=st.one_of(st.none(), st.lists(scalars, min_size=0, max_size=3), scalars),
       n=scalars, u=st.one_of(st.none(), commands))
def test_batch(batch, seeds, n, u):
    try:
        batch.reset(seeds=seeds)
    except ConfigError as exc:
        assert exc.field == "seeds" or exc.field.startswith("seeds[")
        return
    try:
        batch.advance(n, rotor_commands=u)
    except ConfigError as exc:
        assert exc.field in ("n_steps", "rotor_commands")
        assert all(s.steps == 0 for s in batch.sims)
        return
    for s in batch.sims:
        assert s.steps == min(n, 50) or s.done
        _result_is_sound(s)


@settings(max_examples=40, deadline=None)
@given(chunk=st.one_of(st.none(), scalars, st.integers(min_value=1, max_value=60)))
def test_simulate_chunks(chunk):
    try:
        res = simulate(SC, chunk_steps=chunk)
    except ConfigError as exc:
        assert exc.field == "chunk_steps" and not (_is_int(chunk) and 1 <= chunk < 2**63)
        return
    assert res.steps == 50 or res.failure is not None
