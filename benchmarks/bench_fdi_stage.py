"""Benchmark: the FDI stage alone, on the loop's own context (ns per call, and the
reference-count operations Numba left in the compiled loop body).

Usage::

    PYTHONPATH=src .venv/bin/python benchmarks/bench_fdi_stage.py [--kinds kalman,smo] [--calls 100000] [--update]
        [--in-loop] [--rounds 40] [--set FIELD=VALUE]

``--set`` applies to every kind but the oracle (so ``--kinds kalman --set update_every=4``);
``KIND:FIELD=VALUE`` sets a field of one kind (``--kinds kalman:update_every=1,kalman,smo``).

For each detector kind, prepares the built-in ``case1`` scenario with ``[fdi] kind = KIND``
(the engine's ``prepare`` and ``_context``: the same Params/State records the loop passes),
then a compiled driver calls ``fdi_step`` ``--calls`` times on a hover-like input (the
measured state of the context, rotor commands 1e7 rpm^2): the steady, fault-free path of one
1-ms step, without the replay's copying and logging (``benchmarks/bench_fdi.py`` times the
replay of a recorded flight with a fault). Best of 5 wall-clock runs after a warm-up. The
second figure counts ``NRT_incref`` calls in the driver's loop body (LLVM IR): each is an
atomic reference-count update (about 2.6 ns) that Numba could not prune. ``--update`` also
times ``kalman.measurement_update`` alone (the covariance arithmetic: the floor of the step).
"""

from __future__ import annotations

import argparse
import re
import time

import numba
from _fields import kind_and_fields, parse_fields

from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim import engine as E
try:
    from octoftc.estimation.kalman import measurement_update
except ImportError:  # a tree without it (the comparison with an older checkout)
    measurement_update = None
from octoftc.sim.registry import fdi_step

try:
    from octoftc._numba import borrowed
except ImportError:  # an older tree: nothing borrowed
    borrowed = numba.njit(lambda x: x)


@numba.njit
def drive(context, n):
    c = borrowed(context)  # as the loop runs it (no atomic reference counts on its arrays)
    ls = c.ls
    for _ in range(n):
        fdi_step(c.fp, c.fs, 15.0, 0.001, ls.meas, ls.meas.u_last, ls.report)


@numba.njit
def drive_update(c, n):
    """kalman's measurement update alone (with its random-walk predict, so P stays put)."""
    fs = c.fs
    P = fs.P
    for _ in range(n):
        for i in range(P.shape[0]):
            P[i, i] = min(P[i, i] + c.fp.q_dt, c.fp.p_max)
        measurement_update(P, fs.H, fs.w, fs.Ph, fs.r_inv2, fs.front.y, fs.bias, 1.0)


def _best(fn, c, calls):
    fn(c, 10)
    best = 1e9
    for _ in range(5):
        t0 = time.perf_counter()
        fn(c, calls)
        best = min(best, time.perf_counter() - t0)
    return best / calls * 1e9


def loop_increfs(fn) -> int:
    ir = fn.inspect_llvm(fn.signatures[-1])
    m = re.search(r'define [^@]*@"?_ZN8__main__5drive[^\n]*\n(.*?)^}', ir, re.S | re.M)
    if m is None:
        return -1
    body = m.group(1)
    entry = body[:body.find("\n\n")]
    return body.count("@NRT_incref(") - entry.count("@NRT_incref(")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--kinds", default="kalman,smo")
    ap.add_argument("--calls", type=int, default=100_000)
    ap.add_argument("--update", action="store_true", help="also time kalman's measurement update alone")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a field of the [fdi] table of every kind but the oracle (e.g. update_every=4); repeatable")
    ap.add_argument("--in-loop", action="store_true",
                    help="also fly Case 1 (65 s, wind and noise, metrics only) with each kind and with the oracle: "
                         "the per-step difference is what the detector adds to the closed loop. A kind may carry "
                         "fields of its table: kalman:update_every=4")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds of the in-loop flights")
    a = ap.parse_args()
    extra = parse_fields(a.set)

    def table(kind):
        name, fields = kind_and_fields(kind)  # kalman:update_every=4 = the kind with a field of its table
        return {"kind": name, **(extra if name != "oracle" else {}), **fields}
    if a.in_loop:
        from octoftc.sim.engine import simulate

        variants = ["oracle"] + a.kinds.split(",")
        scenarios = {v: builtin_scenario("case1").with_(log_every=0, fdi=table(v)) for v in variants}
        for sc in scenarios.values():
            simulate(sc.with_(duration_s=0.01))  # compile or load
        times = {v: [] for v in variants}
        for _ in range(a.rounds):  # interleaved, so that a slow spell of the machine hits every variant
            for v in variants:
                t0 = time.process_time()
                r = simulate(scenarios[v])
                times[v].append((time.process_time() - t0) / r.steps * 1e6)
        base = min(times["oracle"])
        print(f"{'oracle':15s} Case 1 in the loop: {base:.3f} us/step (best of {a.rounds})")
        for v in variants[1:]:
            paired = sorted(t - o for t, o in zip(times[v], times["oracle"]))
            print(f"{v:15s} Case 1 in the loop: {min(times[v]):.3f} us/step, adds {min(times[v]) - base:+.3f} us/step "
                  f"to the oracle's loop (best minus best; paired rounds: median {paired[len(paired) // 2]:+.3f})")
    for kind in a.kinds.split(","):
        sc = builtin_scenario("case1").with_(log_every=0, fdi=table(kind))
        label, kind = kind, kind_and_fields(kind)[0]
        c = E._context(E.prepare(sc), 1)
        c.ls.u[:] = 1e7
        c.ls.meas.u_last[:] = 1e7
        ns = _best(drive, c, a.calls)
        print(f"{label:15s} {ns:7.1f} ns/call   increfs in the loop body: {loop_increfs(drive)}")
        if kind == "kalman" and a.update and measurement_update is not None:
            c.fs.H[:, :] = c.fp.front.B * 1e7  # the regressor of the commands above
            print(f"{'  its update':15s} {_best(drive_update, c, a.calls):7.1f} ns/call (4 sequential scalar updates "
                  f"of the 8x8 P)")


if __name__ == "__main__":
    main()
