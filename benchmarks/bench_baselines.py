"""Benchmark: per-step cost of the baseline stages (controller + allocator), compiled.

Usage::

    .venv/bin/python benchmarks/bench_baselines.py [--steps 200000] [--repeats 5]

Two measurements per baseline (``px4`` + ``seqdesat``, ``indi`` + ``wls``):

* closed loop: the real loop (:class:`octoftc.sim.engine.Simulator`, every stage of
  docs/architecture.md) flies storm8 in hover at the origin (``tests/control/baseline_scenarios.py``:
  the trajectory with amplitude 0, no climb) with D4 sensor noise, still air and a 2 m/s
  ``[disturbance]`` wind step at t = 1 s, ``--steps`` steps of 1 ms, metrics only (``log_every = 0``).
  From its time per step the time of the same loop with the controller and allocator stages
  bypassed (``Simulator.advance(n, rotor_commands=hover)``: the hover commands held, no step, so
  it stays in hover) is subtracted: the two stages' cost per step as the loop pays it;
* alone: the controller fed a recorded sequence of true states (from the flight above, with the
  hover trim as u_last), and the allocator fed a fixed hover demand, each in a compiled loop.
  The fault rows use the Table 4 effectiveness of Cases 2 and 4 (the WLS active set runs
  every step in Case 4, where yaw is infeasible).

Times are CPU time of the process (``time.process_time``), median of ``--repeats`` runs
after one warm-up, so that other processes on a shared machine inflate them less than a
wall clock. Target (issue 10): <= 1 us per 1-ms step for controller + allocator.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "control"))

from baseline_scenarios import hover  # noqa: E402
from octoftc._numba import JIT_DISABLED, kernel  # noqa: E402
from octoftc.allocation import seqdesat, wls  # noqa: E402
from octoftc.control import indi, px4  # noqa: E402
from octoftc.plant.geometry import hover_trim  # noqa: E402
from octoftc.sim.contracts import REF_SIZE, new_controller_output, new_measured, new_report  # noqa: E402
from octoftc.sim.engine import Simulator, prepare  # noqa: E402


@kernel
def _loop_px4(X, n, dt, cp, cs, ap, ast, meas, ref, rep, cout, u_max, u, clip, mode):
    k_rec = X.shape[0]
    for k in range(n):
        xr = X[k % k_rec]
        for j in range(12):
            meas.x[j] = xr[j]
        if mode != 2:
            px4.step(cp, cs, k * dt, dt, meas, ref, rep, cout)
        if mode != 1:
            seqdesat.step(ap, ast, rep, cout, u_max, u, clip)
        for i in range(u.shape[0]):
            meas.u_last[i] = u[i]


@kernel
def _loop_indi(X, n, dt, cp, cs, ap, ast, meas, ref, rep, cout, u_max, u, clip, mode):
    k_rec = X.shape[0]
    for k in range(n):
        xr = X[k % k_rec]
        for j in range(12):
            meas.x[j] = xr[j]
        if mode != 2:
            indi.step(cp, cs, k * dt, dt, meas, ref, rep, cout)
        if mode != 1:
            wls.step(ap, ast, rep, cout, u_max, u, clip)
        for i in range(u.shape[0]):
            meas.u_last[i] = u[i]


CASES = {"healthy": None, "case2": [1, 0, 0.7, 0.5, 1, 0.3, 0, 1], "case4": [0, 0, 0, 1, 0, 0, 1, 1]}


def setup(kind: str, w=None) -> dict:
    """The kinds' records of the hover scenario (``engine.prepare``), fresh states, and the
    contract records with the report ``w`` (None: healthy) and u_last at its hover trim."""
    prep = prepare(hover(kind, 1.0))
    cm, _, am = prep.modules
    v = prep.vehicle
    B = np.asarray(prep.lp.P.B)
    meas = new_measured(v.n_rotors)
    rep = new_report(v.n_rotors)
    if w is not None:
        rep.w[:] = w
        rep.w_hat[:] = w
    _, trim, _ = hover_trim(B, v.weight_N, rep.w, rows=(0, 1, 2, 3) if w is None else (0, 1, 2))
    meas.u_last[:] = trim
    return dict(cp=prep.cp, cs=cm.init_state(prep.cp), ap=prep.ap, ast=am.init_state(prep.ap), meas=meas, rep=rep,
                cout=new_controller_output(), ref=np.zeros(REF_SIZE), vehicle=v, trim=trim)


def recorded_states(kind: str) -> np.ndarray:
    """(N, 12) true states of 4 s of the hover with the wind step at 1 s, through the real loop."""
    sim = Simulator(hover(kind, 4.0, wind_step=[2.0, 0.0, 0.0], onset_s=1.0))
    sim.advance(sim.prepared.lp.n_total)
    res = sim.result()
    return np.ascontiguousarray(np.column_stack([res.channel(c) for c, _ in res.channels[1:13]]))


def bench(kind: str, case: str, steps: int, repeats: int, X: np.ndarray) -> dict:
    loop = _loop_px4 if kind == "px4" else _loop_indi
    out = {}
    for mode, name in ((1, "controller"), (2, "allocator")):
        times = []
        for _ in range(repeats + 1):
            s = setup(kind, w=CASES[case])
            u = s["trim"].copy()  # the controller alone sees the hover trim as u_last
            clip = np.zeros(8, np.int64)
            if mode == 2:  # the allocator alone: a fixed hover demand
                s["cout"].wrench[:] = [-s["vehicle"].weight_N, 0.01, -0.01, 0.002]
            t0 = time.process_time()
            loop(X, steps, 1e-3, s["cp"], s["cs"], s["ap"], s["ast"], s["meas"], s["ref"], s["rep"], s["cout"],
                 s["vehicle"].rotor_speed_sq_max, u, clip, mode)
            times.append((time.process_time() - t0) / steps * 1e9)
        out[name] = statistics.median(times[1:])  # the first run compiles / loads the cache
    return out


def closed_loop(kind: str, steps: int, repeats: int) -> tuple[float, float, int, int]:
    """(ns per closed-loop step, ns per step with the controller and allocator bypassed, steps flown by each)."""
    T = steps * 1e-3 + 1.0
    loop_sc = hover(kind, T, wind_step=[2.0, 0.0, 0.0], onset_s=1.0, log_every=0)
    bare_sc = hover(kind, T, log_every=0)
    sim, bare = Simulator(loop_sc), Simulator(bare_sc)
    u_hover = bare.context.ls.meas.u_last.copy()  # the level hover's commands (engine: u0)
    t_loop, t_bare = [], []
    flown = flown_bare = 0
    for _ in range(repeats + 1):
        sim.reset()
        t0 = time.process_time()
        flown = sim.advance(steps)
        t_loop.append((time.process_time() - t0) / steps * 1e9)
        bare.reset()
        t0 = time.process_time()
        flown_bare = bare.advance(steps, rotor_commands=u_hover)
        t_bare.append((time.process_time() - t0) / steps * 1e9)
    return statistics.median(t_loop[1:]), statistics.median(t_bare[1:]), flown, flown_bare


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    print(f"# bench_baselines: {platform.processor() or platform.machine()}, python {platform.python_version()}, "
          f"JIT {'off' if JIT_DISABLED else 'on'}, {a.steps} steps x {a.repeats}")
    print("closed loop (Simulator: healthy hover, wind step), ns per 1-ms step:")
    print(f"{'baseline':<18}{'loop':>8}{'bypassed':>10}{'stages':>9}{'steps flown':>13}")
    for kind, label in (("px4", "px4+seqdesat"), ("indi", "indi+wls")):
        tl, tb, flown, flown_b = closed_loop(kind, a.steps, a.repeats)
        print(f"{label:<18}{tl:>8.0f}{tb:>10.0f}{tl - tb:>9.0f}{flown:>8d}/{flown_b:d}")
    print("alone, ns per call:")
    print(f"{'baseline':<18}{'case':<9}{'ctrl ns':>10}{'alloc ns':>10}{'sum':>8}")
    for kind, label in (("px4", "px4+seqdesat"), ("indi", "indi+wls")):
        X = recorded_states(kind)
        for case in CASES:
            r = bench(kind, case, a.steps, a.repeats, X)
            print(f"{label:<18}{case:<9}{r['controller']:>10.0f}{r['allocator']:>10.0f}"
                  f"{r['controller'] + r['allocator']:>8.0f}")


if __name__ == "__main__":
    main()
