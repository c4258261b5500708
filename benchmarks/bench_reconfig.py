"""What the reconfiguration stage costs (docs/spinning.md, "In-flight reconfiguration", Speed).

    python benchmarks/bench_reconfig.py [--repeats 5]

1. Per step while the report does not change: Case 1 (metrics only, 20 s) flown with the table
   off (``modes.select = "rank"``: the stage is the old mode rule) and on (``"trim"``: the table is
   consulted on a report change only), interleaved, best of ``--repeats``.
2. A pause: the loop stops on a reported set it has not installed, the engine installs the entry
   (from memory: designed once before the timing), and the step resumes. Timed as the extra cost of
   the ``advance(1)`` that contains it over a plain ``advance(1)``.
3. The same report change flown without a table (controller smc, ``modes.select = "rank"``): the
   re-allocation every report change costs, pause or not; (2) minus (3) is what the pause adds.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim.engine import Simulator


def per_step(sc, n):
    sim = Simulator(sc)
    sim.advance(1)  # compiled, and the first report installed
    t0 = time.perf_counter()
    sim.advance(n - 1)
    return (time.perf_counter() - t0) / (n - 1)


def pause_cost(repeats, controller="auto", select=None):
    """Extra time of the step on which rotors 1-3 are reported lost, over a plain step. With the
    default (kind auto: the design table) that step pauses, installs the set and resumes; with
    ``controller="smc", select="rank"`` (no table) the same report change re-allocates without a
    pause, which isolates what the pause itself adds."""
    ev = [{"rotor": r, "onset_s": 1.0, "effectiveness": 0.0} for r in (1, 2, 3)]
    changes = {"controller": {"kind": controller}, "duration_s": 2.0, "log_every": 0, "faults.events": ev}
    if select:
        changes["modes.select"] = select
    sc = builtin_scenario("case1").with_(**changes)
    Simulator(sc).advance(2000)  # compiled, and every entry of this flight designed and kept in memory
    extra = []
    for _ in range(repeats):
        sim = Simulator(sc)
        sim.advance(999)
        t0 = time.perf_counter()
        sim.advance(1)  # step 999 -> t = 0.999 s: no change
        plain = time.perf_counter() - t0
        t0 = time.perf_counter()
        sim.advance(1)  # t = 1.0 s: the loss is reported (kind auto: the loop pauses on {4..8}, installs, resumes)
        paused = time.perf_counter() - t0
        assert len(sim.reconfigurations) == (2 if controller == "auto" else 0)
        extra.append(paused - plain)
    return min(extra), float(np.median(extra))


def pause_breakdown(n=200):
    """Where a pause's time goes: medians over ``n`` flights of the step that pauses, timed piece by
    piece with perf_counter (the compiled call up to the pause, ``Simulator._reconfigure`` and the
    ``install`` inside it, the compiled call that resumes the step)."""
    import octoftc.sim.engine as E

    ev = [{"rotor": r, "onset_s": 1.0, "effectiveness": 0.0} for r in (1, 2, 3)]
    sc = builtin_scenario("case1").with_(controller={"kind": "auto"}, duration_s=2.0, log_every=0,
                                         **{"faults.events": ev})
    Simulator(sc).advance(2000)
    sims = []
    for _ in range(n):
        sim = Simulator(sc)
        sim.advance(1000)
        sims.append(sim)
    t_inst, t_rec, calls, tot = [], [], [], []
    orig_install, orig_rec = E.install, Simulator._reconfigure

    def timed_install(prep, s):
        t0 = time.perf_counter()
        r = orig_install(prep, s)
        t_inst.append(time.perf_counter() - t0)
        return r

    def timed_rec(self, s):
        t0 = time.perf_counter()
        orig_rec(self, s)
        t_rec.append(time.perf_counter() - t0)

    E.install, Simulator._reconfigure = timed_install, timed_rec
    try:
        for sim in sims:
            f, mine = sim._advance, []

            def wrapped(*args, f=f, mine=mine):
                t0 = time.perf_counter()
                r = f(*args)
                mine.append(time.perf_counter() - t0)
                return r

            sim._advance = wrapped
            t0 = time.perf_counter()
            sim.advance(1)
            tot.append(time.perf_counter() - t0)
            calls.append(mine)
    finally:
        E.install, Simulator._reconfigure = orig_install, orig_rec
    med = lambda x: float(np.median(x)) * 1e6  # noqa: E731
    print(f"the step with a pause, piece by piece (medians of {n}, timers included): advance(1) {med(tot):.1f} us = "
          f"compiled call to the pause {med([c[0] for c in calls]):.1f} + _reconfigure {med(t_rec):.1f} (install "
          f"{med(t_inst):.1f}) + compiled call resuming the step {med([c[1] for c in calls]):.1f} + the rest")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--breakdown", action="store_true", help="also time the pieces of a pause")
    a = ap.parse_args(argv)
    base = builtin_scenario("case1").with_(duration_s=a.seconds, log_every=0)
    off, on = base, base.with_(**{"modes.select": "trim"})
    n = int(round(a.seconds / base.dt_s))
    t_off, t_on = [], []
    for _ in range(a.repeats):
        t_off.append(per_step(off, n))
        t_on.append(per_step(on, n))
    print(f"per step, Case 1, metrics only, best of {a.repeats} interleaved: table off {min(t_off) * 1e6:.3f} us, "
          f"table on {min(t_on) * 1e6:.3f} us (difference {(min(t_on) - min(t_off)) * 1e6:+.3f} us)")
    best, med = pause_cost(a.repeats)
    print(f"a pause on a new reported set, entry in memory: {best * 1e6:.1f} us best, {med * 1e6:.1f} us median "
          f"(over a plain step)")
    c_best, c_med = pause_cost(a.repeats, "smc", "rank")
    print(f"the same report change without a table (smc, rank rule: re-allocation, no pause): {c_best * 1e6:.1f} us "
          f"best, {c_med * 1e6:.1f} us median; so the pause itself adds {(best - c_best) * 1e6:.1f} us (best) and "
          f"{(med - c_med) * 1e6:.1f} us (median)")
    if a.breakdown:
        pause_breakdown()


if __name__ == "__main__":
    main()
