"""Train PPO (stable-baselines3) on octoftc/Hover-v0 with one random total rotor failure.

Optional dependencies, not installed by octoftc (and not run in CI):

    pip install "octoftc[gym]" stable-baselines3   # pulls in torch
    PYTHONPATH=src python examples/train_ppo.py --steps 2000000 --num-envs 64

It trains through the vector entry point (all sub-environments in one compiled call), then
scores the policy and the sliding-mode baseline (controller="smc") on the same faults and
seeds, and writes the learning curve (mean episode return per rollout) to ppo_hover.csv.
"""

from __future__ import annotations

import argparse
import csv
import time

import numpy as np


def evaluate(policy, env, episodes: int, seed: int):
    """Mean return and survival over ``episodes`` (policy(obs) -> action; None = the env's controller)."""
    returns, survived = [], 0
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        ret, done = 0.0, False
        while not done:
            a = env.action_space.sample() if policy is None else policy(obs)
            obs, r, te, tr, _ = env.step(a)
            ret += r
            done = te or tr
        returns.append(ret)
        survived += int(tr)
    return float(np.mean(returns)), survived / episodes


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=2_000_000)
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--out", default="ppo_hover.csv")
    args = ap.parse_args()

    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecEnvWrapper
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    import octoftc.envs  # noqa: F401  (registers octoftc/Hover-v0)

    faults = {"count": 1, "effectiveness": 0.0, "onset_s": (1.0, 5.0)}
    venv = gym.make_vec("octoftc/Hover-v0", num_envs=args.num_envs, fault_mode=faults)

    class SB3Vec(VecEnv):
        """A gymnasium VectorEnv (NEXT_STEP autoreset) as an SB3 VecEnv (same-step reset)."""

        def __init__(self, v):
            self.v = v
            super().__init__(v.num_envs, v.single_observation_space, v.single_action_space)
            self._ret = np.zeros(v.num_envs)
            self._len = np.zeros(v.num_envs, int)

        def reset(self):
            obs, _ = self.v.reset(seed=0)
            return obs

        def step_async(self, actions):
            self._a = actions

        def step_wait(self):
            obs, rew, te, tr, _ = self.v.step(self._a)
            done = te | tr
            infos = [{} for _ in range(self.num_envs)]
            self._ret += rew
            self._len += 1
            for i in np.flatnonzero(done):  # SB3 resets in the same step: reset sub-env i now
                infos[i] = {"terminal_observation": obs[i].copy(),
                            "TimeLimit.truncated": bool(tr[i] and not te[i]),
                            "episode": {"r": float(self._ret[i]), "l": int(self._len[i])}}
                self.v.core.reset_one(int(i), self.v._rngs[i])
                self.v._autoreset[i] = False
                obs[i] = self.v.core.obs[i]
                self._ret[i] = 0.0
                self._len[i] = 0
            return obs, rew, done, infos

        def close(self):
            pass

        def get_attr(self, name, indices=None):
            return [getattr(self.v, name)] * self.num_envs

        def set_attr(self, name, value, indices=None):
            pass

        def env_method(self, *a, **k):
            return [None] * self.num_envs

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * self.num_envs

        def seed(self, seed=None):
            return [None] * self.num_envs

    curve = []

    class Curve(BaseCallback):
        def _on_rollout_end(self):
            ep = [e["r"] for e in self.model.ep_info_buffer]
            if ep:
                curve.append((self.num_timesteps, time.perf_counter() - t0, float(np.mean(ep))))
                print(f"{self.num_timesteps:>10d} steps  {curve[-1][1]:7.0f} s  mean return {curve[-1][2]:8.1f}")

        def _on_step(self):
            return True

    model = PPO("MlpPolicy", SB3Vec(venv), n_steps=256, batch_size=4096, learning_rate=3e-4, gamma=0.99, verbose=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps, callback=Curve())
    wall = time.perf_counter() - t0
    with open(args.out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["agent_steps", "wall_s", "mean_return"])
        w.writerows(curve)
    print(f"trained {args.steps} agent steps in {wall:.0f} s; curve in {args.out}")

    env = gym.make("octoftc/Hover-v0", fault_mode=faults)
    ppo = evaluate(lambda o: model.predict(o, deterministic=True)[0], env, 20, seed=10_000)
    smc = evaluate(None, gym.make("octoftc/Hover-v0", fault_mode=faults, controller="smc"), 20, seed=10_000)
    print(f"PPO: mean return {ppo[0]:.1f}, survived {ppo[1]:.0%} | SMC baseline: {smc[0]:.1f}, {smc[1]:.0%}")


if __name__ == "__main__":
    main()
