"""What taking a context's records out of the loop's typed lists costs (not a test).

    PYTHONPATH=src python benchmarks/bench_record_fetch.py

``loop.advance_one`` takes the eight records of context m out of its ContextLists
(``borrowed(cl.lp[m])``, ``borrowed(cl.ls[m])``, ...) once per call, and the environments'
observation takes the LoopState again. A typed List returns a copy of its item, so the cost grows
with the record's size: the LoopState has about 60 arrays. This prints CPU time per context for
the LoopState alone (borrowed and not), the LoopParams alone and all eight records, on the
records of 16 Hover-v0 vehicles.
"""

from __future__ import annotations

import time

import numba
import numpy as np

from octoftc._numba import borrowed
from octoftc.envs.core import Core


@numba.njit
def fetch(h, reps, which):
    """Take records out of the lists reps times per context: which = 0 the LoopState (borrowed),
    1 the LoopState (not borrowed), 2 the LoopParams (borrowed), 3 all eight (borrowed)."""
    cl = h[0]
    s = 0.0
    for _ in range(reps):
        for m in range(len(cl.ls)):
            if which == 0:
                s += borrowed(cl.ls[m]).status[0]
            elif which == 1:
                s += cl.ls[m].status[0]
            elif which == 2:
                s += borrowed(cl.lp[m]).dt
            else:
                lp = borrowed(cl.lp[m])
                S = borrowed(cl.ls[m])
                borrowed(cl.cp[m])
                borrowed(cl.cs[m])
                borrowed(cl.fp[m])
                borrowed(cl.fs[m])
                borrowed(cl.ap[m])
                borrowed(cl.as_[m])
                s += lp.dt + S.status[0]
    return s


def main(m: int = 16, reps: int = 20_000) -> None:
    c = Core(m, task="hover", fault_mode="off")
    rng = np.random.default_rng(0)
    for i in range(m):
        c.reset_one(i, rng)
    for which, label in enumerate(("LoopState, borrowed", "LoopState, not borrowed", "LoopParams, borrowed",
                                   "all eight records, borrowed")):
        fetch(c.list, 1, which)  # compile
        best = float("inf")
        for _ in range(3):
            t = time.process_time()
            fetch(c.list, reps, which)
            best = min(best, time.process_time() - t)
        print(f"{label:30s} {best / (reps * m) * 1e9:6.0f} ns per context")


if __name__ == "__main__":
    main()
