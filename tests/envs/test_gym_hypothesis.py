"""Issue 25, property-based: any action, seed or reset option given to the Gymnasium
environments either steps as documented (finite reward, observation within the space) or
raises a ConfigError naming the argument -- never a raw numpy or dict error, and never a
NaN action silently flown as 'motor off'."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("gymnasium")

from octoftc.envs import OctoEnv, OctoVectorEnv  # noqa: E402
from octoftc.errors import ConfigError  # noqa: E402

SETTINGS = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
N = 8

entries = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32), st.floats(min_value=0, max_value=1),
                    st.sampled_from([math.nan, -math.inf, 1e30, -5.0]))
actions = st.one_of(
    st.lists(st.floats(min_value=0, max_value=1), min_size=N, max_size=N),
    st.lists(entries, min_size=N, max_size=N),
    st.lists(entries, min_size=0, max_size=10),
    st.lists(st.lists(entries, min_size=N, max_size=N), min_size=1, max_size=3),
    st.sampled_from(["abc", None, 0.5, {"a": 1}, [[0.5] * N]]),
)
seeds = st.one_of(st.none(), st.integers(min_value=-5, max_value=2**64), st.floats(), st.booleans(),
                  st.text(max_size=3), st.lists(st.integers(min_value=-2, max_value=9), max_size=3))
options = st.one_of(st.none(), st.just({}), st.text(max_size=3), st.integers(),
                    st.dictionaries(st.sampled_from(["sim_seed", "fault_mode", "x"]),
                                    st.one_of(st.integers(min_value=-3, max_value=2**64), st.text(max_size=2)),
                                    max_size=2))


@pytest.fixture(scope="module")
def env():
    e = OctoEnv("hover", max_episode_steps=20)
    e.reset(seed=0)
    return e


@pytest.fixture(scope="module")
def venv():
    v = OctoVectorEnv(2, "hover", max_episode_steps=20)
    v.reset(seed=0)
    return v


def _valid_action(a, shape) -> bool:
    try:
        x = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        return False
    return x.shape == shape and bool(np.isfinite(x).all())


@SETTINGS
@given(a=actions)
def test_step(env, a):
    if env._ended:
        env.reset(seed=1)
    try:
        obs, r, te, tr, info = env.step(a)
    except ConfigError as exc:
        assert exc.field == "action" and not _valid_action(a, (N,))
        return
    assert _valid_action(a, (N,))
    assert math.isfinite(r) and env.observation_space.contains(obs)


@SETTINGS
@given(seed=seeds, opts=options)
def test_reset(env, seed, opts):
    try:
        obs, info = env.reset(seed=seed, options=opts)
    except ConfigError as exc:
        assert exc.field in ("seed", "options", "sim_seed"), exc
        return
    assert seed is None or (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**63)
    assert env.observation_space.contains(obs)


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=seeds, a=actions)
def test_vector(venv, seed, a):
    try:
        venv.reset(seed=seed)
    except ConfigError as exc:
        assert exc.field == "seed" or exc.field.startswith("seed[")
        return
    try:
        obs, r, te, tr, _ = venv.step(a)
    except ConfigError as exc:
        assert exc.field == "actions" and not _valid_action(a, (2, N))
        return
    assert _valid_action(a, (2, N)) and np.isfinite(r).all()
