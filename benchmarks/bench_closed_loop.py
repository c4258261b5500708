"""Closed-loop speed of the stage loop (issue 7), measured in one run.

Reports, in CPU time of this process (time.process_time, so other load on the machine
inflates the numbers less than wall time would):
  * Case 1 (wind and noise on, 65 s at 1 kHz) per 1-ms step, metrics only and with the full log;
  * the stages alone: the plant/air/sensor path with external commands (the controller
    and allocator bypassed), and each stage kernel called in a loop on a real context;
  * ``Simulator.advance(10)`` called from Python (call overhead + 10 steps);
  * a report change that triggers a re-allocation (mode rule + allocator matrix);
  * with ``--against REV``: the same Case 1 numbers of git revision REV (e.g. the last
    monolithic loop, b847175), flown alternately with this tree in fresh processes, so both
    see the same load: the reference the issue asks to compare with.

Usage: .venv/bin/python benchmarks/bench_closed_loop.py [--repeats N] [--against REV] [--json FILE]
       [--scenario case1@controller=px4+allocation=seqdesat] [--steps-only]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

CASE1 = ("import time, sys, json; from octoftc.scenarios.builtin import builtin_scenario;"
         "from octoftc.campaign.spec import apply_changes;"
         "from octoftc.sim.engine import simulate; name, _, kinds = sys.argv[2].partition('@');"
         "sc = builtin_scenario(name);"
         "ch = {k: {'kind': v} for k, v in (p.split('=') for p in kinds.split('+'))} if kinds else {};"
         "sc = apply_changes(sc, ch) if ch else sc;"
         "steps = round(sc.duration_s / sc.dt_s); simulate(sc.with_(duration_s=1.0)); out = {};"
         "exec(\"for lab, s in (('log0', sc.with_(log_every=0)), ('log1', sc)):\\n"
         "    best = 1e9\\n"
         "    for _ in range(int(sys.argv[1])):\\n"
         "        t = time.process_time(); simulate(s); best = min(best, time.process_time() - t)\\n"
         "    out[lab] = best / steps * 1e6\");"
         "print(json.dumps(out))")


def case1_in(src: str | None, repeats: int, scenario: str = "case1") -> dict:
    env = dict(os.environ)
    if src:
        env["PYTHONPATH"] = src
    out = subprocess.run([sys.executable, "-c", CASE1, str(repeats), scenario], env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def stage_costs(repeats: int) -> dict:
    import numba
    import numpy as np

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from bench_refcounts import alloc1 as b_alloc  # the one-call stage drivers
    from bench_refcounts import ctrl1 as b_ctrl
    from bench_refcounts import fdi1 as b_fdi

    from octoftc.scenarios.builtin import builtin_scenario
    from octoftc.sim.engine import Simulator
    from octoftc.sim.registry import allocator_step

    out = {}
    sc = builtin_scenario("case1").with_(log_every=0)
    sim = Simulator(sc)
    sim.advance(15000)
    c = sim.context
    for name, f in (("controller smc", b_ctrl), ("allocator joint", b_alloc), ("fdi oracle", b_fdi)):
        f(c, 10)
        best = 1e9
        for _ in range(repeats):
            t = time.process_time()
            f(c, 100_000)
            best = min(best, time.process_time() - t)
        out[f"stage {name} [us/call]"] = best / 100_000 * 1e6
    # the loop with the controller and allocator bypassed (air, sensors, fdi, actuators, plant, books)
    # (open loop, the vehicle drifts until the envelope ends the run: divide by the steps flown)
    u = np.full(8, sim.vehicle.hover_speed_rpm ** 2)
    best = 1e9
    for _ in range(repeats):
        sim.reset(1)
        t = time.process_time()
        flown = sim.advance(20_000, rotor_commands=u)
        best = min(best, (time.process_time() - t) / flown)
    out["loop with external commands [us/step]"] = best * 1e6
    out["loop with external commands: steps flown before the envelope"] = flown
    # advance(10) from Python
    sim.reset(1)
    n = 20_000
    t = time.perf_counter()
    for _ in range(n // 10):
        sim.advance(10)
    out["advance(10) from Python [us/call]"] = (time.perf_counter() - t) / (n // 10) * 1e6
    t = time.perf_counter()
    for _ in range(5000):
        sim.advance(0)
    out["advance(0) from Python [us/call]"] = (time.perf_counter() - t) / 5000 * 1e6
    # a report change: the mode rule and the allocator's matrix recomputed in compiled code
    from octoftc.allocation.modes import decide_mode

    @numba.njit
    def b_change(c, n):
        ls = c.ls
        P = c.lp.P
        r = ls.report
        s = 0
        for k in range(n):
            r.w[k % 8] = 0.0 if r.w[k % 8] > 0 else 1.0
            r.version[0] += 1
            r.mode[0] = decide_mode(P.B, r.w, P.Ixx, P.Iyy, True, -1, r.axis)
            s += allocator_step(c.ap, c.as_, r, ls.cout, 1e300, ls.u, ls.clip)
        return s

    b_change(c, 2)
    best = 1e9
    for _ in range(repeats):
        t = time.process_time()
        b_change(c, 2000)
        best = min(best, time.process_time() - t)
    out["report change: mode rule + re-allocation [us]"] = best / 2000 * 1e6
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--against", default=None, help="git revision of the reference loop (e.g. b847175)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--scenario", default="case1",
                    help="the flight timed per step: a built-in, optionally with kinds as in metrics_json.py "
                         "(case1@controller=px4+allocation=seqdesat); the stage rows always use case1")
    ap.add_argument("--steps-only", action="store_true", help="only the per-step rows (no stage costs)")
    args = ap.parse_args()
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    res = {}
    ref_dir = None
    if args.against:
        ref_dir = tempfile.mkdtemp(prefix="octoftc-ref-")
        subprocess.run(["git", "-C", root, "worktree", "add", "--detach", ref_dir, args.against], check=True,
                       capture_output=True)
    try:
        rounds = 2
        for _ in range(rounds):
            cur = case1_in(None, args.repeats, args.scenario)
            for k, v in cur.items():
                key = f"{args.scenario} {k} [us/step]"
                res[key] = min(v, res.get(key, 1e9))
            if ref_dir:
                ref = case1_in(os.path.join(ref_dir, "src"), args.repeats, args.scenario)
                for k, v in ref.items():
                    key = f"reference {args.against} {args.scenario} {k} [us/step]"
                    res[key] = min(v, res.get(key, 1e9))
        if not args.steps_only:
            res.update(stage_costs(args.repeats))
    finally:
        if ref_dir:
            subprocess.run(["git", "-C", root, "worktree", "remove", "--force", ref_dir], capture_output=True)
    for k, v in res.items():
        print(f"{k:55s} {v:8.3f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)


if __name__ == "__main__":
    main()
