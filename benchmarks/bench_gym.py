"""Throughput of the Gymnasium environments (not a test).

    PYTHONPATH=src taskset -c 0 python benchmarks/bench_gym.py            # throughput + reset cost
    PYTHONPATH=src taskset -c 0 python benchmarks/bench_gym.py --smc      # + SMC baseline, Cases 1-5, 65 s

Agent steps/s with wind and noise on (the defaults), 10 physics steps of 1 ms per agent step:
one OctoEnv (raw env, and through gymnasium.make with its wrappers) and OctoVectorEnv with
64 sub-environments (gymnasium.make_vec, the vector entry point). The action is the hover
command (rotors mode) plus small noise; episodes end (divergence or time) and are reset as
a training loop would, so resets are included in the rate.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


class Rate(float):
    """Agent steps per second of wall time; ``.cpu`` per second of this process's CPU time
    (the machine is shared: the CPU-time rate is what one free core would give)."""

    def __format__(self, spec):
        return f"{format(float(self), spec)} (cpu {format(self.cpu, spec)})"


def _rate(n, t0, c0):
    r = Rate(n / (time.perf_counter() - t0))
    r.cpu = n / (time.process_time() - c0)
    return r


def bench_single(env, n_steps: int, action) -> Rate:
    env.reset(seed=0)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n_steps):
        _, _, te, tr, _ = env.step(action)
        if te or tr:
            env.reset()
    return _rate(n_steps, t0, c0)


def bench_vector(venv, n_steps: int, action) -> Rate:
    venv.reset(seed=0)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n_steps):
        venv.step(action)
    return _rate(n_steps * venv.num_envs, t0, c0)


def bench_split(num_envs: int, subs=(1, 10, 100), physics_steps: int = 3000) -> tuple[float, float]:
    """Where the vector step's time goes: the compiled step of ``num_envs`` vehicles (no faults, the
    hover action, no resets: every run stays within its envelope for the 3 s flown) at agent steps of
    1, 10 and 100 physics steps, fitted as CPU time per vehicle and agent step = a + b n_sub.
    Returns (a [us]: per vehicle and call -- taking its records out of the typed lists, the run's
    set-up, the observation and reward; b [us]: per physics step)."""
    from octoftc.envs import kernels as K
    from octoftc.envs.core import Core
    from octoftc.sim.loop import RUNNING

    ys = []
    for n_sub in subs:
        c = Core(num_envs, task="hover", fault_mode="off", agent_dt_s=0.001 * n_sub, duration_s=1000.0)
        rng = np.random.default_rng(0)
        a = np.tile(c.initial_action(), (num_envs, 1))
        best = float("inf")
        for _ in range(5):
            for i in range(num_envs):
                c.reset_one(i, rng)
            c.step(a)  # bound entry, warm
            c0 = time.process_time()
            for _ in range(physics_steps // n_sub):
                c.step(a)
            best = min(best, time.process_time() - c0)
            assert (c.out[:, K.OUT_STATUS] == RUNNING).all()
        ys.append(best / (physics_steps // n_sub) / num_envs * 1e6)
    b, a = np.polyfit(np.asarray(subs, float), ys, 1)
    return float(a), float(b)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=100_000, help="agent steps for one env")
    ap.add_argument("--vec-steps", type=int, default=5_000, help="vector steps (x 64 agent steps)")
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--smc", action="store_true", help="also score the SMC baseline on Cases 1-5 (65 s)")
    args = ap.parse_args()

    import gymnasium as gym

    import octoftc.envs  # noqa: F401
    from octoftc.envs import OctoEnv, OctoVectorEnv

    for task, env_id in (("hover", "octoftc/Hover-v0"), ("track", "octoftc/Track-v0")):
        for mode in ("rotors", "rates"):
            raw = OctoEnv(task, action_mode=mode)
            a = raw.core.initial_action().astype(np.float32)
            bench_single(raw, 2000, a)  # warm up (compile / cache load)
            r_raw = bench_single(raw, args.steps, a)
            wrapped = gym.make(env_id, action_mode=mode)
            r_wrap = bench_single(wrapped, args.steps // 2, a)
            venv = gym.make_vec(env_id, num_envs=args.num_envs, action_mode=mode)
            av = np.tile(a, (args.num_envs, 1))
            bench_vector(venv, 200, av)
            r_vec = bench_vector(venv, args.vec_steps, av)
            print(f"{env_id:18s} {mode:6s}  one env raw {r_raw:7.0f} /s   gym.make {r_wrap:7.0f} /s   "
                  f"make_vec({args.num_envs}) {r_vec:7.0f} agent steps/s")

    # a policy that does not crash: no faults, the hover action, 4-s episodes (reset every 400 steps)
    # and the SMC baseline flying Track-v0 with the default random faults (65-s episodes)
    for label, kw in (("Hover-v0 faults off, 400-step episodes", {"task": "hover", "fault_mode": "off",
                                                                   "max_episode_steps": 400}),
                      ("Track-v0 controller=smc, random faults", {"task": "track", "controller": "smc"})):
        raw = OctoEnv(**kw)
        a = raw.core.initial_action().astype(np.float32)
        bench_single(raw, 2000, a)
        r_raw = bench_single(raw, args.steps, a)
        venv = OctoVectorEnv(args.num_envs, **kw)
        av = np.tile(a, (args.num_envs, 1))
        bench_vector(venv, 200, av)
        r_vec = bench_vector(venv, args.vec_steps, av)
        print(f"{label:42s} one env raw {r_raw:7.0f} /s   vector({args.num_envs}) {r_vec:7.0f} agent steps/s")

    a, b = bench_split(args.num_envs)
    print(f"vector step of {args.num_envs} (CPU time per vehicle and agent step = a + b n_sub): a = {a:.2f} us per "
          f"vehicle and call, b = {b:.3f} us per physics step; at n_sub = 10: {a + 10 * b:.2f} us "
          f"({1e6 / (a + 10 * b):.0f} agent steps/s)")

    env = OctoEnv("hover")
    env.reset(seed=0)
    t0 = time.perf_counter()
    for i in range(500):
        env.reset(seed=i)
    print(f"reset (in place, new faults + seed): {1e6 * (time.perf_counter() - t0) / 500:.0f} us")
    from octoftc.sim.engine import Simulator

    t0 = time.perf_counter()
    for _ in range(20):
        Simulator(env.episode_scenario())
    print(f"for comparison, a new Simulator per episode: {1e6 * (time.perf_counter() - t0) / 20:.0f} us")

    if args.smc:
        from octoftc.scenarios.builtin import TABLE4, builtin_scenario
        from octoftc.sim.engine import simulate

        for case, (_, w) in TABLE4.items():
            sc = builtin_scenario(case)
            ref = simulate(sc.with_(log_every=0)).metrics["position_rms_error_m"]
            env = OctoEnv("track", controller="smc", fault_mode={"effectiveness": [float(v) for v in w],
                                                                 "onset_s": 0.0})
            rms = []
            for opts in ({"sim_seed": sc.seed}, None):
                env.reset(seed=0, options=opts)
                sq = []
                while True:
                    _, _, te, tr, info = env.step(env.action_space.sample())
                    if info["t"] > sc.trajectory.climb_s + 1e-9:
                        sq.append(info["position_error_m"] ** 2)
                    if te or tr:
                        break
                rms.append((float(np.sqrt(np.mean(sq))), env.episode_metrics()["position_rms_error_m"], tr))
            (a1, m1, ok1), (a2, m2, ok2) = rms
            print(f"{case}: simulate RMS {ref:.5f} m | env smc, scenario seed: steps {a1:.5f} (x{a1 / ref:.3f}), "
                  f"metrics {m1:.5f}, completed {ok1} | env smc, drawn seed: {a2:.5f} (x{a2 / ref:.3f}), "
                  f"completed {ok2}")


if __name__ == "__main__":
    main()
