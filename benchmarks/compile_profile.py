"""Where a cold compile of the closed loop goes (issue 23): per compiled function, and in LLVM.

Flies 10 ms of Case 1 with each combination of kinds given, in order, in this process, and prints
for the *last* one:

* the compile time of each function Numba compiled for it, exclusive of the functions it compiled
  in turn (Numba's ``numba:compile`` events), largest first;
* the loop's (``advance_one``) time in Numba's compiler lock and in LLVM (its ``timers``), and,
  with ``NUMBA_LLVM_PASS_TIMINGS=1`` set, LLVM's pass groups on the loop's own module.

Use an empty cache for a first run, or the cache of an earlier run to see what one more
combination costs:

    OCTOFTC_CACHE_DIR=$(mktemp -d) NUMBA_LLVM_PASS_TIMINGS=1 \
        .venv/bin/python benchmarks/compile_profile.py smc/oracle/joint
    OCTOFTC_CACHE_DIR=SAME_DIR NUMBA_LLVM_PASS_TIMINGS=1 \
        .venv/bin/python benchmarks/compile_profile.py px4/oracle/joint

Numbers: docs/benchmarks/loop_stages.md, "Compile time".
"""

from __future__ import annotations

import argparse
import collections
import re
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("combos", help="controller/fdi/allocation kinds, comma-separated (the last is profiled)")
    ap.add_argument("--top", type=int, default=25)
    args = ap.parse_args(argv)
    combos = args.combos.split(",")
    for c in combos:
        if c.count("/") != 2:
            raise SystemExit(f"combos: {c!r} is not controller/fdi/allocation")

    from numba.core import event

    from octoftc.scenarios.builtin import builtin_scenario
    from octoftc.sim import loop as L
    from octoftc.sim.engine import simulate

    def fly(combo):
        c, f, a = combo.split("/")
        sc = builtin_scenario("case1").with_(duration_s=0.01, controller={"kind": c}, fdi={"kind": f},
                                             allocation={"kind": a})
        t0 = time.perf_counter()
        simulate(sc)
        return time.perf_counter() - t0

    for c in combos[:-1]:
        print(f"{c}: {fly(c):.2f} s (not profiled)")
    before = set(L.advance_one.signatures)
    with event.install_recorder("numba:compile") as rec:
        wall = fly(combos[-1])
    print(f"{combos[-1]}: {wall:.2f} s wall")
    excl: collections.Counter = collections.Counter()
    stack: list[str] = []
    last = None
    for ts, ev in rec.buffer:
        fn = ev.data["dispatcher"].py_func
        name = f"{fn.__module__}.{fn.__qualname__}"
        if last is not None and stack:
            excl[stack[-1]] += ts - last
        last = ts
        if ev.is_start:
            stack.append(name)
        else:
            stack.pop()
    print(f"compiled: {len(rec.buffer) // 2} functions, {sum(excl.values()):.2f} s (exclusive times, largest first)")
    for name, s in excl.most_common(args.top):
        print(f"  {s:7.2f} s  {name}")
    for sig in set(L.advance_one.signatures) - before:
        timers = L.advance_one.get_metadata(sig)["timers"]
        print("advance_one: " + ", ".join(f"{k} {v:.2f} s" for k, v in timers.items()))
        for name, info in L.advance_one.overloads[sig].library._recorded_timings:
            m = re.search(r"Total ([0-9.]+)s", info.summary() if hasattr(info, "summary") else str(info))
            if m and float(m.group(1)) > 0.05:
                label = "function passes (advance_one)" if name.startswith("Function passes") else name
                print(f"  LLVM {label}: {float(m.group(1)):.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
