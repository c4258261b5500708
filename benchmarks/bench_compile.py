"""Cold compile time of the closed loop, per combination of kinds (issue 7; the suite's time).

Numba compiles one closed loop per combination of controller, FDI and allocator kinds (static
dispatch on the Params types, docs/architecture.md). This script flies 10 ms of Case 1 for each
combination given, in order, in one fresh process with an empty Numba cache, and prints the
wall time of each first flight: the first includes every shared kernel (plant, wind, mode
rule, ...), the later ones what one more combination costs. With ``--against REV`` it does the
same for git revision REV (a temporary worktree), alternately, so both trees see the same load.

Usage: .venv/bin/python benchmarks/bench_compile.py [--combos smc/oracle/joint,smc/oracle/seqdesat,...]
       [--against REV] [--rounds N] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

FLY = ("import json, sys, time; from octoftc.scenarios.builtin import builtin_scenario;"
       "from octoftc.sim.engine import simulate; out = []\n"
       "for combo in sys.argv[1].split(','):\n"
       "    c, f, a = combo.split('/'); t = time.perf_counter()\n"
       "    simulate(builtin_scenario('case1').with_(duration_s=0.01, controller={'kind': c}, fdi={'kind': f},"
       " allocation={'kind': a}))\n"
       "    out.append(round(time.perf_counter() - t, 2))\n"
       "print(json.dumps(out))")

DEFAULT = "smc/oracle/joint,smc/oracle/seqdesat,smc/kalman/joint,px4/oracle/joint"


def cold(src: str, combos: str) -> list[float]:
    """Wall times [s] of the first flight of each combination, in one process, empty cache."""
    with tempfile.TemporaryDirectory(prefix="octoftc-cc-") as cache:
        env = dict(os.environ, PYTHONPATH=src, OCTOFTC_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", FLY, combos], env=env, capture_output=True, text=True)
        if out.returncode != 0:
            raise SystemExit(f"compile run failed in {src}:\n{out.stderr[-2000:]}")
        return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--combos", default=DEFAULT, help="controller/fdi/allocation kinds, comma-separated")
    ap.add_argument("--against", help="a git revision to compare with, flown alternately")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--json")
    args = ap.parse_args()
    for combo in args.combos.split(","):
        if combo.count("/") != 2:
            raise SystemExit(f"--combos: {combo!r} is not controller/fdi/allocation")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    trees = {"this tree": os.path.join(root, "src")}
    ref_dir = None
    if args.against:
        ref_dir = tempfile.mkdtemp(prefix="octoftc-ref-")
        subprocess.run(["git", "-C", root, "worktree", "add", "--detach", ref_dir, args.against], check=True,
                       capture_output=True)
        trees[args.against] = os.path.join(ref_dir, "src")
    try:
        res = {k: [] for k in trees}
        for _ in range(args.rounds):
            for name, src in trees.items():
                res[name].append(cold(src, args.combos))
    finally:
        if ref_dir:
            subprocess.run(["git", "-C", root, "worktree", "remove", "--force", ref_dir], capture_output=True)
    combos = args.combos.split(",")
    print(f"{'combination (first flight, cold cache)':42s}" + "".join(f"{k:>16s}" for k in trees))
    for i, combo in enumerate(combos):
        label = combo + (" (with shared kernels)" if i == 0 else "")
        print(f"{label:42s}" + "".join(f"{min(r[i] for r in res[k]):15.1f}s" for k in trees))
    print(f"{'total':42s}" + "".join(f"{min(sum(r) for r in res[k]):15.1f}s" for k in trees))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"combos": combos, "seconds": res}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
