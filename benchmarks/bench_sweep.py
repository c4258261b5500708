"""Benchmark: campaign throughput on 1 and 2 workers, and the full 255-set sweep end to end.

Usage::

    .venv/bin/python benchmarks/bench_sweep.py [--repeats 3] [--healthy all] [--duration 65]
        [--json docs/benchmarks/sweep.json]

1. **Throughput** (run-steps per second of flying, worker start-up excluded) of the sweep
   ``--healthy all`` (the 255 non-empty healthy sets, paper manoeuvre, wind and noise on),
   on the local executor with 1 and with 2 workers, interleaved, ``--repeats`` times each;
   medians and the scaling ratio (target >= 1.9x on 2 cores). A run-step is one 1 ms step
   of one run (runs that diverge stop early and count only the steps they flew).
2. **The full sweep end to end**: ``octoftc sweep --quiet --out TMP`` as a fresh process
   (Python start, imports, worker start-up, flying, Parquet, compaction), ``--repeats``
   times; median wall time (target <= 20 s on this 2-core machine, compiled kernels cached).

On a shared machine other processes steal cores and spoil a scaling measurement. Each
measurement therefore records the *foreign* CPU time in its window (busy time of the whole
machine from /proc/stat minus the CPU time of this process and its children) and is kept
only if that stays below ``--max-foreign`` (default 5 %) of the machine's capacity; it is
repeated otherwise (up to ``--max-tries`` per measurement), and the script waits for a quiet
moment before each one. The JSON keeps every measurement with its foreign share.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CLI = "import sys; from octoftc.cli import main; sys.exit(main(sys.argv[1:]))"
NCPU = os.cpu_count() or 1


def _busy_s() -> float:
    """CPU seconds the whole machine has been busy (user+nice+system+irq+softirq+steal)."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    return (v[0] + v[1] + v[2] + v[5] + v[6] + v[7]) / os.sysconf("SC_CLK_TCK")


def _own_s() -> float:
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def wait_quiet(limit: float, timeout: float = 120.0) -> float:
    """Wait until others use less than ``limit`` of the machine over 1 s; returns their share."""
    t_end = time.monotonic() + timeout
    while True:
        b0, o0, t0 = _busy_s(), _own_s(), time.perf_counter()
        time.sleep(1.0)
        share = max(0.0, (_busy_s() - b0) - (_own_s() - o0)) / ((time.perf_counter() - t0) * NCPU)
        if share < limit or time.monotonic() > t_end:
            return share


def measured(fn, limit: float, tries: int):
    """Call ``fn`` until its window had a foreign CPU share below ``limit`` (at most ``tries``)."""
    for k in range(tries):
        wait_quiet(limit)
        b0, o0, t0 = _busy_s(), _own_s(), time.perf_counter()
        r = fn()
        wall = time.perf_counter() - t0
        r["foreign_share"] = max(0.0, (_busy_s() - b0) - (_own_s() - o0)) / (wall * NCPU)
        r["clean"] = r["foreign_share"] < limit
        r["try"] = k + 1
        if r["clean"]:
            return r
    return r


def throughput(spec, workers: int, tmp: Path) -> dict:
    from octoftc.campaign import run_sweep

    out = tmp / f"w{workers}-{time.monotonic_ns()}"
    rep = run_sweep(spec, out, workers=workers)
    shutil.rmtree(out, ignore_errors=True)
    return {"workers": workers, "steps": rep.steps, "flying_s": rep.flying_s, "startup_s": rep.startup_s,
            "wall_s": rep.wall_time_s, "steps_per_s": rep.steps_per_s}


def cli_sweep(args: list[str], tmp: Path) -> dict:
    out = tmp / f"cli-{time.monotonic_ns()}"
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", CLI, "sweep", *args, "--quiet", "--out", str(out)], capture_output=True,
                       text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"octoftc sweep failed: {r.stderr}")
    s = json.loads((out / "summary.json").read_text())
    shutil.rmtree(out, ignore_errors=True)
    return {"process_wall_s": wall, "sweep_wall_s": s["wall_time_s"], "startup_s": s["startup_s"],
            "flying_s": s["flying_s"], "steps": s["steps"], "n_runs": s["n_runs"], "counts": s["counts"]["by_outcome"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--healthy", default="all")
    ap.add_argument("--duration", type=float, default=None, help="[s] (default: the scenario's, 65 s)")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    ap.add_argument("--max-foreign", type=float, default=0.05, help="largest share of the machine other processes "
                    "may use during a kept measurement")
    ap.add_argument("--max-tries", type=int, default=4)
    args = ap.parse_args()
    from octoftc.campaign import build_spec

    spec = build_spec(healthy=args.healthy, duration_s=args.duration)
    cli_args = ["--healthy", args.healthy] + (["--duration", str(args.duration)] if args.duration else [])
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        cli_sweep(cli_args + ["--workers", "2"], tmp)  # compiles the kernels into the cache if needed
        rows = []
        for k in range(args.repeats):
            for w in (1, 2):
                rows.append(measured(lambda w=w: throughput(spec, w, tmp), args.max_foreign, args.max_tries))
                r = rows[-1]
                print(f"[{k + 1}/{args.repeats}] {w} worker(s): {r['steps'] / 1e6:.2f} M run-steps in "
                      f"{r['flying_s']:.2f} s flying (+{r['startup_s']:.2f} s start-up) = "
                      f"{r['steps_per_s'] / 1e6:.3f} M run-steps/s (others used {r['foreign_share']:.1%}"
                      f"{'' if r['clean'] else ', NOT clean'}, try {r['try']})", flush=True)
        full = []
        for k in range(args.repeats):
            full.append(measured(lambda: cli_sweep(cli_args, tmp), args.max_foreign, args.max_tries))
            r = full[-1]
            print(f"[{k + 1}/{args.repeats}] octoftc sweep {' '.join(cli_args)}: {r['process_wall_s']:.2f} s "
                  f"(process), {r['sweep_wall_s']:.2f} s (sweep), {r['n_runs']} runs (others used "
                  f"{r['foreign_share']:.1%}{'' if r['clean'] else ', NOT clean'})", flush=True)
    med = {w: statistics.median(r["steps_per_s"] for r in rows if r["workers"] == w) for w in (1, 2)}
    res = {
        "machine": {"platform": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count(),
                    "load_avg_1min_at_end": os.getloadavg()[0]},
        "sweep": {"healthy": args.healthy, "n_runs": spec.n_runs, "duration_s": spec.base.duration_s,
                  "dt_s": spec.base.dt_s, "wind": True, "noise": True},
        "throughput_run_steps_per_s_median": {"1": med[1], "2": med[2]},
        "scaling_ratio_2_over_1": med[2] / med[1],
        "full_sweep_process_wall_s_median": statistics.median(r["process_wall_s"] for r in full),
        "full_sweep_inner_wall_s_median": statistics.median(r["sweep_wall_s"] for r in full),
        "all_clean": all(r["clean"] for r in rows + full), "max_foreign_share": args.max_foreign,
        "runs": rows, "full_sweeps": full,
        "command": "benchmarks/bench_sweep.py " + " ".join(sys.argv[1:]),
    }
    print(f"\nthroughput (median of {args.repeats}): 1 worker {med[1] / 1e6:.3f} M run-steps/s, 2 workers "
          f"{med[2] / 1e6:.3f} M run-steps/s; scaling {res['scaling_ratio_2_over_1']:.2f}x (target >= 1.9x)")
    print(f"full sweep ({spec.n_runs} runs of {spec.base.duration_s:g} s, wind and noise on), `octoftc sweep` on "
          f"every core: {res['full_sweep_process_wall_s_median']:.2f} s end to end (median of {args.repeats}; "
          f"{res['full_sweep_inner_wall_s_median']:.2f} s inside the sweep); target <= 20 s")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(res, indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
