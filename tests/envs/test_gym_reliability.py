"""Issue 25: the Gymnasium surfaces refuse bad inputs by name and record the episode flown."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("gymnasium")

import gymnasium as gym  # noqa: E402

import octoftc.envs  # noqa: E402,F401
from octoftc.envs import OctoEnv, OctoVectorEnv  # noqa: E402
from octoftc.errors import ConfigError  # noqa: E402
from octoftc.sim.engine import Simulator  # noqa: E402


def test_result_records_the_episode_seed_and_faults():
    """Item 1: after reset(seed=5) with fault_mode={'count': 2} the simulator's result says the
    episode's seed and its two faults, and its scenario flies the episode again."""
    env = OctoEnv("track", fault_mode={"count": 2, "onset_s": (0.1, 0.2)})
    env.reset(seed=5)
    a = env.core.initial_action().astype(np.float32)
    for _ in range(30):
        env.step(a)
    res = env.unwrapped.simulator.result()
    faults, seed = env.core.episode[0]
    assert res.scenario.seed == seed != 1 and res.metrics["seed"] == seed
    assert len(res.scenario.faults.events) == 2
    sim = Simulator(res.scenario)
    for _ in range(30):
        sim.advance(10, a.astype(float) * env.core.u_max)
    np.testing.assert_array_equal(sim.true_state, env.simulator.true_state)


@pytest.mark.parametrize("bad", [np.full(8, np.nan, np.float32), np.r_[np.zeros(7), np.inf].astype(np.float32)])
def test_nan_actions_are_refused(bad):
    """Item 8: a NaN action was a silent 'motor off' scoring about the best reward."""
    env = OctoEnv("hover")
    env.reset(seed=0)
    with pytest.raises(ConfigError) as e:
        env.step(bad)
    assert e.value.field == "action"
    venv = OctoVectorEnv(2, "hover")
    venv.reset(seed=0)
    with pytest.raises(ConfigError):
        venv.step(np.stack([bad, bad]))


@pytest.mark.parametrize("kw,field", [({"thrust_max_weights": float("nan")}, "thrust_max_weights"),
                                      ({"thrust_max_weights": -3}, "thrust_max_weights"),
                                      ({"omega_max_rpm": 1e154}, "omega_max_rpm"),
                                      ({"omega_max_rpm": float("inf")}, "omega_max_rpm"),
                                      ({"rate_max_radps": (1.0, 2.0)}, "rate_max_radps"),
                                      ({"k_rate": (1.0, float("nan"), 1.0)}, "k_rate[1]"),
                                      ({"physics_dt_s": "0.001"}, "physics_dt_s"),
                                      ({"duration_s": -1.0}, "duration_s"),
                                      ({"max_episode_steps": 2.5}, "max_episode_steps")])
def test_constructor_values_are_validated(kw, field):
    """Items 11, 12: thrust_max_weights NaN or -3 and an overflowing omega_max_rpm were accepted."""
    with pytest.raises(ConfigError) as e:
        OctoEnv("hover", **kw)
    assert e.value.field == field and field in str(e.value)


@pytest.mark.parametrize("action", [np.zeros(3, np.float32), np.zeros((2, 8), np.float32), "abc", None])
def test_action_shape_errors_are_named(action):
    """Item 23: shape errors were raw numpy errors."""
    env = OctoEnv("hover")
    env.reset(seed=0)
    with pytest.raises(ConfigError) as e:
        env.step(action)
    assert e.value.field == "action"


@pytest.mark.parametrize("kw,field", [({"seed": -1}, "seed"), ({"seed": 2**63}, "seed"), ({"seed": 1.5}, "seed"),
                                      ({"options": "abc"}, "options"), ({"options": 5}, "options"),
                                      ({"options": {"fault_mode": "off"}}, "options"),
                                      ({"options": {"sim_seed": -2}}, "sim_seed")])
def test_reset_errors_are_named(kw, field):
    """Item 23: option errors were raw dict errors (dict('abc'))."""
    env = OctoEnv("hover")
    with pytest.raises(ConfigError) as e:
        env.reset(**kw)
    assert e.value.field == field


def test_vector_reset_errors_are_named():
    venv = OctoVectorEnv(2, "hover")
    for kw, field in (({"seed": [1, 2, 3]}, "seed"), ({"seed": [1, -1]}, "seed[1]"), ({"seed": "12"}, "seed"),
                      ({"options": {"x": 1}}, "options"), ({"seed": 2**63 - 1}, "seed")):
        with pytest.raises(ConfigError) as e:
            venv.reset(**kw)
        assert e.value.field == field
    with pytest.raises(ConfigError) as e:
        venv.step(np.zeros((3, 8), np.float32))
    assert e.value.field == "actions"


def test_stepping_an_ended_episode_warns_and_pays_nothing():
    """Item 34: a terminated OctoEnv stepped again returned the terminal penalty again, silently."""
    env = OctoEnv("hover", fault_mode="off")
    env.reset(seed=0)
    zero = np.zeros(8, np.float32)
    for _ in range(1000):
        _, r, te, tr, _ = env.step(zero)
        if te or tr:
            break
    assert te
    with pytest.warns(RuntimeWarning, match="reset"):
        _, r2, te2, tr2, _ = env.step(zero)
    assert r2 == 0.0 and te2 and not tr2
    env.reset(seed=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.step(zero)


def test_make_vec_refuses_a_render_mode():
    """Item 35: make_vec(..., render_mode='rgb_array') dropped the render mode silently."""
    with pytest.raises(ConfigError) as e:
        gym.make_vec("octoftc/Hover-v0", num_envs=2, render_mode="rgb_array")
    assert e.value.field == "render_mode"
    gym.make_vec("octoftc/Hover-v0", num_envs=2).close()
