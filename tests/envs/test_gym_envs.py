"""Gymnasium environments: the checker, determinism, the vector entry point, in-place resets,
the fault distribution and the sliding-mode baseline (PyFlyt's tests/test_gym_envs.py pattern)."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import octoftc.envs  # noqa: E402,F401  (registers the envs)
from gymnasium.utils.env_checker import check_env  # noqa: E402

from octoftc.envs import OctoEnv, OctoVectorEnv, fault_distribution, draw_faults  # noqa: E402
from octoftc.errors import ConfigError  # noqa: E402
from octoftc.scenarios.builtin import TABLE4, builtin_scenario  # noqa: E402
from octoftc.sim.engine import Simulator, simulate  # noqa: E402

ENV_IDS = ["octoftc/Hover-v0", "octoftc/Track-v0"]
CONFIGS = [{}, {"action_mode": "rates"}, {"controller": "smc"}, {"fdi_obs": True, "fault_mode": "off"}]


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("kwargs", CONFIGS, ids=["rotors", "rates", "smc", "fdi_obs"])
def test_check_env(env_id, kwargs):
    render = env_id.endswith("Hover-v0") and not kwargs  # the render check builds a figure: once
    env = gym.make(env_id, render_mode="rgb_array" if render else None, **kwargs)
    check_env(env.unwrapped, skip_render_check=not render)
    env.close()


def test_registered_with_vector_entry_point():
    for env_id in ENV_IDS:
        spec = gym.spec(env_id)
        assert spec.vector_entry_point == "octoftc.envs.env:OctoVectorEnv"
    venv = gym.make_vec("octoftc/Hover-v0", num_envs=3)
    assert isinstance(venv, OctoVectorEnv) and venv.num_envs == 3
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (3,) + venv.single_observation_space.shape
    assert venv.single_observation_space.contains(obs[0])


def _rollout(env, seed, n=100):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    traj = [obs]
    rews = []
    for _ in range(n):
        a = env.core.initial_action() + 0.05 * rng.standard_normal(env.action_space.shape)
        obs, r, te, tr, _ = env.step(np.clip(a, env.action_space.low, env.action_space.high).astype(np.float32))
        traj.append(obs)
        rews.append(r)
        if te or tr:
            break
    return np.array(traj), np.array(rews), env.simulator.true_state


@pytest.mark.parametrize("action_mode", ["rotors", "rates"])
def test_deterministic_100_steps(action_mode):
    a = OctoEnv("hover", action_mode=action_mode, fault_mode={"count": 1, "onset_s": 0.9})
    b = OctoEnv("hover", action_mode=action_mode, fault_mode={"count": 1, "onset_s": 0.9})
    ta, ra, xa = _rollout(a, 7)
    tb, rb, xb = _rollout(b, 7)
    assert len(ta) == 101
    np.testing.assert_array_equal(ta, tb)
    np.testing.assert_array_equal(ra, rb)
    np.testing.assert_array_equal(xa, xb)
    tc, _, _ = _rollout(b, 8)  # another seed: other wind, noise and fault
    assert not np.array_equal(ta, tc)
    assert a.core.episode[0][0][1].min() < 1.0  # one rotor did fail


def test_vector_equals_single_envs_bit_for_bit():
    m = 3
    venv = OctoVectorEnv(m, task="hover", fault_mode={"count": [1, 2], "onset_s": (0.0, 0.3)})
    singles = [OctoEnv("hover", fault_mode={"count": [1, 2], "onset_s": (0.0, 0.3)}) for _ in range(m)]
    vo, _ = venv.reset(seed=11)
    so = np.array([e.reset(seed=11 + i)[0] for i, e in enumerate(singles)])
    np.testing.assert_array_equal(vo, so)
    rng = np.random.default_rng(0)
    for k in range(100):  # noqa: B007  (k is read after the loop)
        act = np.clip(singles[0].core.initial_action() + 0.05 * rng.standard_normal((m, 8)), 0, 1).astype(np.float32)
        vo, vr, vte, vtr, _ = venv.step(act)
        res = [e.step(act[i]) for i, e in enumerate(singles)]
        np.testing.assert_array_equal(vo, np.array([r[0] for r in res]))
        np.testing.assert_array_equal(vr, np.array([r[1] for r in res]))
        np.testing.assert_array_equal(vte, np.array([r[2] for r in res]))
        if vte.any():  # then the vector env auto-resets that one, the single env does not
            break
    assert k >= 30


def test_vector_autoreset_next_step():
    venv = OctoVectorEnv(2, task="hover", fault_mode="off", max_episode_steps=5)
    venv.reset(seed=0)
    act = np.tile(venv.core.initial_action(), (2, 1)).astype(np.float32)
    for _ in range(5):
        _, _, te, tr, _ = venv.step(act)
    assert tr.all() and not te.any()  # the time limit only
    obs, rew, te, tr, _ = venv.step(act)  # the reset step
    assert not (te.any() or tr.any()) and np.all(rew == 0.0)
    assert np.all(venv.core.out[:, 2] == 0.0)  # t = 0 again


@pytest.mark.parametrize("controller", ["agent", "smc"])
def test_in_place_reset_equals_episode_scenario(controller):
    """Resetting in place (no rebuild) flies exactly the Simulator of the episode's Scenario."""
    env = OctoEnv("track", controller=controller, fault_mode={"count": 2, "onset_s": (0.1, 0.2)})
    for seed in (3, 4):  # the second reset reuses the arrays of the first episode
        env.reset(seed=seed)
        a = env.core.initial_action().astype(np.float32)
        for _ in range(40):
            env.step(a)
        sim = Simulator(env.episode_scenario())
        for _ in range(40):
            sim.advance(10, None if controller == "smc" else a.astype(float) * env.core.u_max)
        np.testing.assert_array_equal(sim.true_state, env.simulator.true_state)
        np.testing.assert_array_equal(sim.measured_state, env.simulator.measured_state)
        assert sim.report == env.simulator.report


def test_terminated_on_divergence_not_on_time():
    env = OctoEnv("hover", fault_mode="off")
    env.reset(seed=0)
    zero = np.zeros(8, np.float32)  # rotors off: it falls out of the 10 m bound
    for _ in range(1000):
        _, r, te, tr, info = env.step(zero)
        if te or tr:
            break
    assert te and not tr
    assert env.simulator.status == 3 and env.simulator.result().failure["value"] > 10.0  # POSITION
    assert 1.0 < info["t"] < 2.0  # free fall 10 m takes 1.43 s


def test_fault_distribution_and_modes():
    rng = np.random.default_rng(0)
    d = fault_distribution("random", 8, (1.0, 5.0))
    counts = []
    for _ in range(300):
        onset, w, ramp, kind = draw_faults(d, rng)
        k = np.isfinite(onset)
        counts.append(k.sum())
        assert np.all(w[~k] == 1.0) and np.all(w[k] < 0.9 + 1e-12)
        assert np.all((onset[k] >= 1.0) & (onset[k] <= 5.0))
        assert len(set(onset[k])) <= 1
    assert set(counts) == {0, 1, 2}
    off = fault_distribution("off", 8, (1.0, 5.0))
    assert np.all(np.isinf(draw_faults(off, rng)[0]))
    fixed = fault_distribution({"rotors": [2, 5], "effectiveness": 0.0, "onset_s": 0.0}, 8, (1.0, 5.0))
    onset, w, _, _ = draw_faults(fixed, rng)
    assert list(np.flatnonzero(np.isfinite(onset))) == [1, 4] and np.all(w[[1, 4]] == 0.0)
    with pytest.raises(ConfigError) as e:
        fault_distribution({"rotor": 1}, 8, (1, 5))
    assert e.value.field == "fault_mode.rotor"
    with pytest.raises(ConfigError):
        fault_distribution({"effectiveness": [1, 0]}, 8, (1, 5))
    with pytest.raises(ConfigError):
        OctoEnv("hover", reward_weights={"position": "big"})
    with pytest.raises(ConfigError):
        OctoEnv("hover", action_mode="rpm")


def test_rates_mode_holds_hover():
    """The rates stage + joint allocation: zero rates at hover thrust keep the vehicle level."""
    env = OctoEnv("hover", action_mode="rates", fault_mode={"rotors": [1], "effectiveness": 0.0, "onset_s": 0.5})
    env.reset(seed=2)
    a = env.core.initial_action().astype(np.float32)
    for _ in range(200):
        obs, r, te, tr, _ = env.step(a)
    assert not te
    x = env.simulator.true_state
    assert abs(x[0]) < 0.05 and abs(x[1]) < 0.05  # level
    assert np.all(np.abs(x[6:9]) < 0.2)  # rates held near zero with rotor 1 failed


def test_render_rgb_array():
    env = OctoEnv("hover", render_mode="rgb_array", fault_mode={"rotors": [3], "effectiveness": 0.0,
                                                                "onset_s": 0.0})
    env.reset(seed=0)
    env.step(env.core.initial_action().astype(np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (480, 640, 3) and frame.std() > 0
    env.close()


@pytest.mark.parametrize("case", list(TABLE4))
def test_smc_baseline_scores_like_the_sliding_mode_runs(case):
    """Track-v0 with controller='smc' and Case N's faults, flown with the scenario's seed
    (wind and noise of seed 1): the RMS of the agent-step samples is within 10 % of
    simulate(caseN), the run metrics agree to 1e-9 (short version: 15 s;
    benchmarks/bench_gym.py --smc runs the full 65 s)."""
    dur = 15.0
    ref = simulate(builtin_scenario(case).with_(duration_s=dur, log_every=0)).metrics["position_rms_error_m"]
    env = OctoEnv("track", controller="smc", duration_s=dur,
                  fault_mode={"effectiveness": [float(v) for v in TABLE4[case][1]], "onset_s": 0.0})
    env.reset(seed=0, options={"sim_seed": builtin_scenario(case).seed})
    a = env.action_space.sample()
    sq = []
    while True:
        _, _, te, tr, info = env.step(a)
        if info["t"] > 10.0 + 1e-9:  # after the climb, as the run metrics
            sq.append(info["position_error_m"] ** 2)
        if te or tr:
            break
    assert tr and not te
    rms = float(np.sqrt(np.mean(sq)))
    assert abs(rms - ref) < 0.10 * ref, (rms, ref)
    assert env.episode_metrics()["position_rms_error_m"] == pytest.approx(ref, rel=1e-9)


_JIT_SCRIPT = """
import numpy as np, sys
import octoftc.envs
from octoftc.envs import OctoEnv
out = []
for mode in ("rotors", "rates"):
    env = OctoEnv("hover", action_mode=mode, fault_mode={"count": 1, "onset_s": 0.01})
    obs, _ = env.reset(seed=3)
    a = env.core.initial_action().astype(np.float32)
    for i in range(5):
        obs, r, te, tr, _ = env.step(a)
    out += [obs.astype(float), [r]]
np.save(sys.argv[1], np.concatenate(out))
"""


def test_jit_equals_no_jit(tmp_path):
    """The env kernels run the same functions with NUMBA_DISABLE_JIT=1, with the same numbers."""
    import os
    import subprocess
    import sys

    script = tmp_path / "run.py"
    script.write_text(_JIT_SCRIPT)
    res = {}
    for flag in ("0", "1"):
        env = {**os.environ, "NUMBA_DISABLE_JIT": flag}
        subprocess.run([sys.executable, str(script), str(tmp_path / f"{flag}.npy")], check=True, env=env,
                       timeout=120)
        res[flag] = np.load(tmp_path / f"{flag}.npy")
    np.testing.assert_array_equal(res["0"], res["1"])
