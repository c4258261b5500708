"""The one place that decides how octoftc kernels are compiled.

All kernels are decorated with :func:`kernel`, which is ``numba.njit(cache=True,
fastmath=False)``. Set ``NUMBA_DISABLE_JIT=1`` to run the very same functions as plain
Python for debugging (there is no second copy of any equation).

Numba's on-disk cache keys a compiled function on its own source file only: a kernel
that calls a kernel in another file (the closed loop calls the plant, the controllers and
the allocator) would keep stale machine code after that other file changes. octoftc
therefore caches into a folder named after a digest of all of its source files, so any
edit anywhere in the package starts a fresh cache. The folder is
``$OCTOFTC_CACHE_DIR`` or ``$NUMBA_CACHE_DIR`` or ``~/.cache/octoftc``, then
``numba-<digest>``.
"""

from __future__ import annotations

import hashlib
import os
from functools import lru_cache
from pathlib import Path

import numba

JIT_DISABLED = os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0")


@lru_cache(maxsize=1)
def _source_digest() -> str:
    root = Path(__file__).resolve().parent
    h = hashlib.sha256(numba.__version__.encode())
    for p in sorted(root.rglob("*.py")):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    base = os.environ.get("OCTOFTC_CACHE_DIR") or os.environ.get("NUMBA_CACHE_DIR")
    base_path = Path(base) if base else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "octoftc"
    return base_path / f"numba-{_source_digest()}"


numba.config.CACHE_DIR = str(cache_dir())


def kernel(fn):
    """Compile ``fn`` with Numba in nopython mode, cached on disk across processes."""
    return numba.njit(cache=True, fastmath=False, error_model="numpy")(fn)


def inline_kernel(fn):
    """As :func:`kernel`, inlined into its callers at the Numba IR level (for the loop's
    per-step body, which receives the whole context: a call would copy and reference-count
    every array of it once per step)."""
    return numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")(fn)


def bound_entry(dispatcher, *args):
    """The compiled entry point of ``dispatcher`` for the types of ``args``, compiling (or
    loading from the disk cache) if needed; with the JIT disabled, the Python function.

    A caller that makes many calls with arguments of fixed types (``Simulator.advance``, the
    Gymnasium step) calls the entry point directly: it skips the dispatcher's typing of every
    argument and its overload lookup on each call (about 2-3 us for the loop's nested
    context types, measured in docs/benchmarks/loop_stages.md). The arguments of each call
    must then have exactly these types (the entry point still unboxes and checks them).
    """
    if JIT_DISABLED or not hasattr(dispatcher, "overloads"):
        return dispatcher
    sig = tuple(dispatcher.typeof_pyval(a) for a in args)
    if sig not in dispatcher.overloads:
        dispatcher.compile(sig)
    return dispatcher.overloads[sig].entry_point
