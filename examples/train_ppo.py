"""Train PPO (stable-baselines3) on octoftc/Hover-v0 with one random total rotor failure,
then score it against the sliding-mode baseline on the same faults and seeds.

Optional dependencies, not installed by octoftc's CI. Install a CPU-only torch first (PyTorch's
CPU wheel index), so that stable-baselines3 does not pull the multi-GB CUDA build; see docs/gym.md:

    pip install torch==2.13.0          # the CPU build, where your pip resolves it to one
    pip install -e ".[gym,rl]"         # gymnasium and stable-baselines3
    python examples/train_ppo.py --total-timesteps 10000000 --n-envs 64 --seed 0 \
        --reward-weight alive=10 --out-dir runs/ppo      # 15 min on one core; results in docs/gym.md

Training runs through the vector entry point (all sub-environments in one compiled call)
wrapped as an SB3 ``VecEnv`` (same-step reset) and ``VecNormalize`` (running observation and
return normalisation; its statistics are saved with the model). The evaluation flies
``--eval-episodes`` episodes of the policy (mean and sampled actions) and of ``controller="smc"`` (the
env's baseline policy: the paper's sliding-mode controller, the action is ignored) with the
same reset seeds, hence the same fault (rotor, onset) and the same wind and noise.

Writes to ``--out-dir``:

* ``model.zip`` (PPO) and ``vecnormalize.pkl`` (the normalisation statistics);
* ``learning_curve.csv``: agent steps, wall time, mean return of the last 100 training episodes;
* ``eval.csv``: one row per (policy, episode): return, steps, crashed, position RMS [m], the
  failed rotor and its onset; policies ``ppo`` (deterministic: the mean action),
  ``ppo_stochastic`` (sampled actions, as in training) and ``smc``;
* ``summary.json``: the options, the training wall time and throughput, and per policy the
  mean return, crash rate and position RMS over the episodes.

``--load DIR`` evaluates the saved model of an earlier run (more episodes, say) without training.

Bad options exit with status 2 and a message naming the option, the value and what is allowed.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time

import numpy as np

FAULTS = {"count": 1, "effectiveness": 0.0, "onset_s": (1.0, 5.0)}  # one random total failure at 1-5 s
ENV_ID = "octoftc/Hover-v0"


def _int_at_least(name, lo):
    def parse(text):
        what = "a positive integer (>= 1)" if lo == 1 else f"an integer >= {lo}"
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be {what}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"{name} = {v}: must be {what}")
        return v
    return parse


def _positive(name):
    return _int_at_least(name, 1)


def _nonnegative(name):
    return _int_at_least(name, 0)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--total-timesteps", "--steps", type=_positive("--total-timesteps"), default=2_000_000,
                    help="agent steps of training, all sub-envs together (default 2 000 000)")
    ap.add_argument("--n-envs", "--num-envs", type=_positive("--n-envs"), default=64,
                    help="sub-environments of the vector env (default 64)")
    ap.add_argument("--seed", type=_nonnegative("--seed"), default=0,
                    help="seed of PPO (torch, sampling) and of the training env resets (default 0)")
    ap.add_argument("--action-mode", choices=("rotors", "rates"), default="rotors",
                    help="the env's action_mode: rotor commands (default) or collective thrust + body rates")
    ap.add_argument("--reward-weight", action="append", default=[], metavar="TERM=VALUE",
                    help="override one of the env's reward weights (octoftc.envs.REWARD_WEIGHTS: alive, "
                         "position, attitude, rate, yaw_rate, effort); repeatable, e.g. --reward-weight alive=10")
    ap.add_argument("--n-steps", type=_positive("--n-steps"), default=256,
                    help="PPO rollout length per sub-env (default 256)")
    ap.add_argument("--batch-size", type=_positive("--batch-size"), default=None,
                    help="PPO minibatch (default: n_steps * n_envs / 4)")
    ap.add_argument("--eval-episodes", type=_nonnegative("--eval-episodes"), default=20,
                    help="evaluation episodes per policy (default 20; seeds 10 000 + k)")
    ap.add_argument("--threads", type=_positive("--threads"), default=1,
                    help="torch CPU threads (default 1)")
    ap.add_argument("--load", metavar="DIR", default=None,
                    help="evaluate the model.zip + vecnormalize.pkl of an earlier run in DIR instead of training "
                         "(give the same --action-mode and --reward-weight)")
    ap.add_argument("--out-dir", default="ppo_hover", help="output folder (default ./ppo_hover)")
    args = ap.parse_args(argv)
    weights = {}
    for item in args.reward_weight:
        name, sep, value = item.partition("=")
        try:
            weights[name.strip()] = float(value) if sep else None
        except ValueError:
            weights[name.strip()] = None
        if weights[name.strip()] is None:
            ap.error(f"--reward-weight = {item!r}: must be TERM=NUMBER, e.g. alive=10")
    args.reward_weights = weights
    if args.batch_size is None:
        args.batch_size = max(1, args.n_steps * args.n_envs // 4)
    if args.batch_size > args.n_steps * args.n_envs:
        ap.error(f"--batch-size = {args.batch_size}: must be <= n_steps * n_envs = {args.n_steps * args.n_envs}")
    return args


def make_sb3_vec(venv, VecEnv):
    """A gymnasium :class:`~octoftc.envs.OctoVectorEnv` (NEXT_STEP autoreset) as an SB3
    ``VecEnv`` (SB3 resets a finished sub-env in the same step and returns its last
    observation in ``info["terminal_observation"]``)."""

    class SB3Vec(VecEnv):
        def __init__(self, v):
            self.v = v
            super().__init__(v.num_envs, v.single_observation_space, v.single_action_space)
            self._ret = np.zeros(v.num_envs)
            self._len = np.zeros(v.num_envs, int)

        def reset(self):
            seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
            obs, _ = self.v.reset(seed=seeds)
            self._reset_seeds()
            self._ret[:] = 0.0
            self._len[:] = 0
            return obs

        def step_async(self, actions):
            self._a = actions

        def step_wait(self):
            obs, rew, te, tr, _ = self.v.step(self._a)
            done = te | tr
            infos = [{} for _ in range(self.num_envs)]
            self._ret += rew
            self._len += 1
            for i in np.flatnonzero(done):  # reset sub-env i now (its own generator goes on)
                infos[i] = {"terminal_observation": obs[i].copy(),
                            "TimeLimit.truncated": bool(tr[i] and not te[i]),
                            "episode": {"r": float(self._ret[i]), "l": int(self._len[i])}}
                self.v.core.reset_one(int(i), self.v._rngs[i])
                self.v._autoreset[i] = False
                obs[i] = self.v.core.obs[i]
                self._ret[i] = 0.0
                self._len[i] = 0
            return obs, rew.astype(np.float32), done, infos

        def close(self):
            self.v.close()

        def get_attr(self, name, indices=None):
            return [getattr(self.v, name, None)] * len(self._get_indices(indices))

        def set_attr(self, name, value, indices=None):
            raise AttributeError(f"set_attr({name!r}) is not supported by this wrapper")

        def env_method(self, method_name, *a, indices=None, **k):
            raise AttributeError(f"env_method({method_name!r}) is not supported by this wrapper")

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._get_indices(indices))

    return SB3Vec(venv)


def evaluate(policy, env, episodes: int, seed: int):
    """Fly ``episodes`` episodes (reset seeds ``seed + k``); ``policy(obs) -> action``, or None
    for ``controller="smc"`` (the env ignores the action). One dict per episode."""
    rows = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        ret, steps, done, te = 0.0, 0, False, False
        while not done:
            a = env.action_space.sample() if policy is None else policy(obs)
            obs, r, te, tr, _ = env.step(a)
            ret += r
            steps += 1
            done = te or tr
        u = env.unwrapped
        rotor = int(np.flatnonzero(np.isfinite(u.core.episode[0][0][0]))[0]) + 1
        onset = float(u.core.episode[0][0][0][rotor - 1])
        rows.append({"seed": seed + k, "return": ret, "steps": steps, "crashed": bool(te),
                     "position_rms_m": float(u.episode_metrics()["position_rms_error_m"]),
                     "failed_rotor": rotor, "onset_s": onset})
    return rows


def summarise(rows):
    if not rows:
        return {}
    ret = np.array([r["return"] for r in rows])
    crashed = np.array([r["crashed"] for r in rows])
    rms = np.array([r["position_rms_m"] for r in rows])
    steps = np.array([r["steps"] for r in rows])
    out = {"episodes": len(rows), "mean_return": float(ret.mean()), "std_return": float(ret.std()),
           "crash_rate": float(crashed.mean()), "mean_steps": float(steps.mean()),
           "mean_position_rms_m": float(rms.mean()), "max_position_rms_m": float(rms.max()),
           "mean_position_rms_m_survivors": float(rms[~crashed].mean()) if (~crashed).any() else None}
    return out


def main(argv=None):
    args = parse_args(argv)
    try:
        import gymnasium as gym
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.callbacks import BaseCallback
        from stable_baselines3.common.vec_env import VecNormalize
        from stable_baselines3.common.vec_env.base_vec_env import VecEnv
    except ImportError as exc:
        print(f"train_ppo.py needs gymnasium, torch and stable-baselines3 ({exc}); see docs/gym.md", file=sys.stderr)
        return 1
    import octoftc.envs  # noqa: F401  (registers octoftc/Hover-v0)
    from octoftc.errors import ConfigError

    try:
        return _run(args, gym, torch, PPO, BaseCallback, VecNormalize, VecEnv)
    except ConfigError as exc:  # a bad env option (e.g. an unknown reward term): name it, exit 2
        print(f"train_ppo.py: error: {exc}", file=sys.stderr)
        return 2


def _run(args, gym, torch, PPO, BaseCallback, VecNormalize, VecEnv):
    torch.set_num_threads(args.threads)
    os.makedirs(args.out_dir, exist_ok=True)
    env_kw = {"fault_mode": FAULTS, "action_mode": args.action_mode, "reward_weights": args.reward_weights}

    venv = gym.make_vec(ENV_ID, num_envs=1 if args.load else args.n_envs, **env_kw)
    vec = VecNormalize(make_sb3_vec(venv, VecEnv), norm_obs=True, norm_reward=True, gamma=0.99)

    curve = []
    timing = {"rollout_s": 0.0, "rollout_steps": 0}

    class Curve(BaseCallback):
        def _on_rollout_start(self):
            self._t_roll, self._n_roll = time.perf_counter(), self.num_timesteps

        def _on_rollout_end(self):
            timing["rollout_s"] += time.perf_counter() - self._t_roll
            timing["rollout_steps"] += self.num_timesteps - self._n_roll
            ep = [e["r"] for e in self.model.ep_info_buffer]
            if ep:
                curve.append((self.num_timesteps, time.perf_counter() - t0, float(np.mean(ep)),
                              float(np.mean([e["l"] for e in self.model.ep_info_buffer]))))
                print(f"{self.num_timesteps:>10d} steps {curve[-1][1]:7.0f} s  mean return {curve[-1][2]:8.1f}"
                      f"  mean length {curve[-1][3]:6.0f}", flush=True)

        def _on_step(self):
            return True

    if args.load:  # evaluate a saved run: no training
        from stable_baselines3.common.vec_env import VecNormalize as VN

        for name in ("model.zip", "vecnormalize.pkl"):
            if not os.path.isfile(os.path.join(args.load, name)):
                print(f"train_ppo.py: error: --load = {args.load!r}: no {name} there (written by a training run)",
                      file=sys.stderr)
                return 2
        model = PPO.load(os.path.join(args.load, "model.zip"), device="cpu")
        if model.observation_space != vec.observation_space or model.action_space != vec.action_space:
            print(f"train_ppo.py: error: --load = {args.load!r}: the model's spaces (obs "
                  f"{model.observation_space.shape}, "
                  f"action {model.action_space.shape}) differ from the env's (obs {vec.observation_space.shape}, "
                  f"action {vec.action_space.shape}); pass the --action-mode it was trained with", file=sys.stderr)
            return 2
        vec = VN.load(os.path.join(args.load, "vecnormalize.pkl"), vec.venv)
        trained, wall, collect = int(model.num_timesteps), None, None
    else:
        model = PPO("MlpPolicy", vec, n_steps=args.n_steps, batch_size=args.batch_size, learning_rate=3e-4,
                    gamma=0.99, seed=args.seed, device="cpu", verbose=0)
        t0 = time.perf_counter()
        model.learn(total_timesteps=args.total_timesteps, callback=Curve())
        wall = time.perf_counter() - t0
        trained = int(model.num_timesteps)
        model.save(os.path.join(args.out_dir, "model.zip"))
        vec.save(os.path.join(args.out_dir, "vecnormalize.pkl"))
        with open(os.path.join(args.out_dir, "learning_curve.csv"), "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["agent_steps", "wall_s", "mean_return_last100", "mean_length_last100"])
            w.writerows(curve)
        collect = timing["rollout_steps"] / timing["rollout_s"] if timing["rollout_s"] > 0 else None
        print(f"trained {trained} agent steps in {wall:.0f} s ({trained / wall:.0f} steps/s overall; "
              f"{collect or 0:.0f} steps/s while collecting rollouts)")

    vec.training, vec.norm_reward = False, False

    def ppo_policy(obs, deterministic=True):
        return model.predict(vec.normalize_obs(obs[None]), deterministic=deterministic)[0][0]

    seed0 = 10_000
    t1 = time.perf_counter()
    rows = {"ppo": evaluate(ppo_policy, gym.make(ENV_ID, **env_kw), args.eval_episodes, seed0),
            "ppo_stochastic": evaluate(lambda o: ppo_policy(o, deterministic=False), gym.make(ENV_ID, **env_kw),
                                       args.eval_episodes, seed0),
            "smc": evaluate(None, gym.make(ENV_ID, fault_mode=FAULTS, controller="smc",
                                     reward_weights=args.reward_weights), args.eval_episodes, seed0)}
    with open(os.path.join(args.out_dir, "eval.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["policy", "seed", "return", "steps", "crashed", "position_rms_m", "failed_rotor", "onset_s"])
        for name, rs in rows.items():
            for r in rs:
                w.writerow([name, r["seed"], f"{r['return']:.3f}", r["steps"], int(r["crashed"]),
                            f"{r['position_rms_m']:.5f}", r["failed_rotor"], f"{r['onset_s']:.3f}"])
    summary = {"env": ENV_ID, "env_kwargs": {**env_kw, "fault_mode": {**FAULTS, "onset_s": list(FAULTS["onset_s"])}},
               "args": vars(args), "torch": torch.__version__, "torch_threads": torch.get_num_threads(),
               "loaded_from": args.load, "trained_steps": trained, "train_wall_s": wall,
               "train_steps_per_s": trained / wall if wall else None,
               "rollout_steps_per_s": collect, "eval_wall_s": time.perf_counter() - t1,
               "eval_seeds": [seed0, seed0 + args.eval_episodes - 1],
               **{name: summarise(rs) for name, rs in rows.items()}}
    with open(os.path.join(args.out_dir, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    for name in rows:
        s = summary[name]
        if s:
            surv = s["mean_position_rms_m_survivors"]
            print(f"{name}: mean return {s['mean_return']:.1f} (sd {s['std_return']:.1f}), crashed "
                  f"{s['crash_rate']:.0%}, mean steps {s['mean_steps']:.0f}/1000, position RMS "
                  f"{s['mean_position_rms_m']:.3f} m (survivors: {'-' if surv is None else f'{surv:.3f} m'})")
    print(f"wrote {args.out_dir}/" + ("eval.csv, summary.json" if args.load else
                                      "model.zip, vecnormalize.pkl, learning_curve.csv, eval.csv, summary.json"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
