"""Cost per call of each stage kind, and the reference-count operations it leaves in the loop.

Numba reference-counts every array it takes out of a record (a NamedTuple of arrays), copies
into an inlined function's arguments, or passes across a call; each count is an atomic
increment or decrement (``NRT_incref`` / ``NRT_decref``, about 2.6 ns each on this machine).
LLVM's reference-count pruning removes a pair only when nothing else happens between them,
so a stage's step can leave many pairs in the loop. This script compiles, for every registered
kind, a driver that calls the stage once per loop iteration and one that calls it twice; the
difference of the ``NRT_incref`` call sites in their optimised LLVM IR is the count one call
adds to the loop, plus the sites in the kind's own step function where it is a called kernel
(static counts: a site inside a loop counts once; the kernels a step calls are not counted). It also times the
one-call driver (ns per call, best of 5, CPU time). The drivers borrow the context, as the loop does
(``octoftc._numba.borrowed``): the sites are still there, but on arrays without a meminfo each one is a
test and a return instead of an atomic operation.

Usage: PYTHONPATH=src python benchmarks/bench_refcounts.py [--stage controller|fdi|allocation] [--json FILE]

The shares of the whole loop (Case 1) are measured with Linux perf, where available:
    perf record -F 5000 -p PID -- sleep 8; perf report --sort dso,sym
on a process flying Case 1 repeatedly; gdb's ``info symbol`` names the JIT addresses
(NRT_incref / NRT_decref). See docs/benchmarks/loop_stages.md.
"""

from __future__ import annotations

import argparse
import json
import re
import time

import numba

from octoftc._numba import borrowed
from octoftc.plant.dynamics import rk4_step
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim import engine as E
from octoftc.sim.registry import ALLOCATORS, CONTROLLERS, FDI_KINDS, allocator_step, controller_step, fdi_step


@numba.njit
def ctrl1(context, n):
    c = borrowed(context)  # as the loop runs it
    ls = c.ls
    for _ in range(n):
        controller_step(c.cp, c.cs, 15.0, 0.001, ls.meas, ls.ref, ls.report, ls.cout)


@numba.njit
def ctrl2(context, n):
    c = borrowed(context)  # as the loop runs it
    ls = c.ls
    for _ in range(n):
        controller_step(c.cp, c.cs, 15.0, 0.001, ls.meas, ls.ref, ls.report, ls.cout)
        controller_step(c.cp, c.cs, 15.0, 0.001, ls.meas, ls.ref, ls.report, ls.cout)


@numba.njit
def alloc1(context, n):
    c = borrowed(context)  # as the loop runs it
    ls = c.ls
    s = 0
    for _ in range(n):
        s += allocator_step(c.ap, c.as_, ls.report, ls.cout, 1e300, ls.u, ls.clip)
    return s


@numba.njit
def alloc2(context, n):
    c = borrowed(context)  # as the loop runs it
    ls = c.ls
    s = 0
    for _ in range(n):
        s += allocator_step(c.ap, c.as_, ls.report, ls.cout, 1e300, ls.u, ls.clip)
        s += allocator_step(c.ap, c.as_, ls.report, ls.cout, 1e300, ls.u, ls.clip)
    return s


@numba.njit
def fdi1(context, n):
    c = borrowed(context)  # as the loop runs it
    ls = c.ls
    for _ in range(n):
        fdi_step(c.fp, c.fs, 15.0, 0.001, ls.meas, ls.meas.u_last, ls.report)


@numba.njit
def fdi2(context, n):
    c = borrowed(context)  # as the loop runs it
    ls = c.ls
    for _ in range(n):
        fdi_step(c.fp, c.fs, 15.0, 0.001, ls.meas, ls.meas.u_last, ls.report)
        fdi_step(c.fp, c.fs, 15.0, 0.001, ls.meas, ls.meas.u_last, ls.report)


@numba.njit
def plant1(context, n):
    c = borrowed(context)  # as the loop runs it
    ls = c.ls
    for _ in range(n):
        rk4_step(ls.x, ls.u_app, ls.w_plant, ls.wind_b, c.lp.P, 0.001, ls.work, ls.xn)


@numba.njit
def plant2(context, n):
    c = borrowed(context)  # as the loop runs it
    ls = c.ls
    for _ in range(n):
        rk4_step(ls.x, ls.u_app, ls.w_plant, ls.wind_b, c.lp.P, 0.001, ls.work, ls.xn)
        rk4_step(ls.x, ls.u_app, ls.w_plant, ls.wind_b, c.lp.P, 0.001, ls.work, ls.xn)


DRIVERS = {"controller": (ctrl1, ctrl2), "fdi": (fdi1, fdi2), "allocation": (alloc1, alloc2), "plant": (plant1, plant2)}


def increfs(dispatcher, module: str = "__main__") -> int:
    """NRT_incref call sites in the body of ``dispatcher``'s last compiled function."""
    ir = dispatcher.inspect_llvm(dispatcher.signatures[-1])  # the types just compiled
    mangled = "".join(f"{len(p)}{p}" for p in module.split("."))
    m = re.search(r"define [^@]*@\"?_ZN" + mangled + r"[^\n]*\n(.*?)^}", ir, re.S | re.M)
    return m.group(1).count("@NRT_incref(")


def own_increfs(stage: str, kind: str) -> int:
    """Sites in the kind's own step function when it is a called (not inlined) kernel."""
    from octoftc.sim.registry import kind_module

    step = rk4_step if stage == "plant" else kind_module(stage, kind).step
    if getattr(step, "targetoptions", {}).get("inline") == "always" or not step.signatures:
        return 0
    fresh = numba.njit(step.py_func)  # the disk-cached copy carries no LLVM IR to inspect
    fresh.compile(step.signatures[-1])
    return increfs(fresh, step.py_func.__module__)


def measure(stage: str, kind: str, repeats: int = 5, n: int = 100_000) -> dict:
    sc = builtin_scenario("case1").with_(log_every=0)
    if stage != "plant":
        sc = sc.with_(**{stage: {"kind": kind}})
    c = E._context(E.prepare(sc), 1)
    c.ls.u[:] = c.ls.u_app[:] = 1e7  # a hover-like command for the plant driver
    one, two = DRIVERS[stage]
    one(c, 10)
    two(c, 1)
    best = 1e9
    for _ in range(repeats):
        t0 = time.process_time()
        one(c, n)
        best = min(best, time.process_time() - t0)
    return {"stage": stage, "kind": kind, "ns_per_call": round(best / n * 1e9, 1),
            "increfs_per_call": increfs(two) - increfs(one) + own_increfs(stage, kind)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stage", choices=["controller", "fdi", "allocation", "plant"], action="append")
    ap.add_argument("--json")
    a = ap.parse_args()
    kinds = {"controller": CONTROLLERS, "fdi": FDI_KINDS, "allocation": ALLOCATORS, "plant": {"rk4": None}}
    rows = []
    for stage in a.stage or ["plant", "controller", "fdi", "allocation"]:
        for kind in kinds[stage]:
            try:
                r = measure(stage, kind)
            except Exception as exc:  # a kind that needs a set-designed scenario (trim-subset, primary-axis)
                print(f"{stage:10s} {kind:14s} not measured on Case 1: {type(exc).__name__}: {str(exc)[:80]}")
                continue
            rows.append(r)
            print(f"{stage:10s} {kind:14s} {r['ns_per_call']:8.1f} ns/call   {r['increfs_per_call']:4d} NRT_incref "
                  f"sites per call")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
