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

#: The Numba releases (major.minor) whose internals the patches below are written for and tested on
#: (tests/test_numba.py fails on any other); pyproject.toml pins numba to them. To move on: run
#: tests/test_numba.py and tests/sim/test_conformance.py on the new release, then widen both.
NUMBA_TESTED = ("0.68",)

#: Why a patch of Numba's internals could not be applied (empty when every one is), filled in below.
PATCH_PROBLEMS: list[str] = []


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


def borrowed(x):
    """``x`` with every array inside it (and every random generator) *borrowed*: the same data,
    shapes and strides, but no reference count of its own (a NULL meminfo), recursively through
    tuples and NamedTuples. The type is unchanged, so every kernel compiles exactly as before.

    Why: Numba reference-counts each array (and each record of arrays) that a compiled function
    binds, passes or receives, with an atomic add on the array's meminfo, and its pruning pass
    removes a pair only when nothing lies between them. In the closed loop that was a quarter of
    a step's time (docs/benchmarks/loop_stages.md). ``NRT_incref`` returns at once for a NULL
    meminfo, so on borrowed arrays each of those operations is a test and a return.

    Only for values whose owner outlives every use of the borrowed copy: the loop borrows its
    context, which the caller's typed List keeps alive for the whole call. A borrowed array must
    not be returned to Python or stored beyond the call. With the JIT disabled this is the
    identity (Python counts its references itself)."""
    return x


if not JIT_DISABLED:
    from numba.core import cgutils, ir_utils, types
    from numba.extending import intrinsic, overload

    def _borrow_value(context, builder, ty, val):
        if isinstance(ty, types.Array):
            ary = context.make_array(ty)(context, builder, value=val)
            ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
            ary.parent = cgutils.get_null_value(ary.parent.type)
            return ary._getvalue()
        if isinstance(ty, types.NumPyRandomGeneratorType):
            gen = cgutils.create_struct_proxy(ty)(context, builder, value=val)
            gen.meminfo = cgutils.get_null_value(gen.meminfo.type)
            gen.parent = cgutils.get_null_value(gen.parent.type)
            return gen._getvalue()
        if isinstance(ty, types.BaseTuple):
            items = [_borrow_value(context, builder, t, builder.extract_value(val, i)) for i, t in enumerate(ty.types)]
            return context.make_tuple(builder, ty, items)
        context.nrt.incref(builder, ty, val)  # anything else: returned as a new reference, as usual
        return val

    @intrinsic
    def _borrowed(typingctx, x):
        def codegen(context, builder, sig, args):
            return _borrow_value(context, builder, sig.args[0], args[0])

        return x(x), codegen

    @overload(borrowed)
    def _borrowed_overload(x):
        return lambda x: _borrowed(x)

    def _borrowed_aliases(lhs, args, alias_map, arg_aliases):
        # The result shares every array of its argument. Without this, Numba's alias analysis
        # (numba.core.ir_utils.find_potential_aliases, used by the dead-code elimination that
        # runs after a stage is inlined) takes a write to a borrowed array for a write to a
        # fresh local that nobody reads, and removes it (seen: the FDI report never written).
        ir_utils._add_alias(lhs, args[0].name, alias_map, arg_aliases)

    if isinstance(getattr(ir_utils, "alias_func_extensions", None), dict) and hasattr(ir_utils, "_add_alias"):
        ir_utils.alias_func_extensions[("borrowed", __name__)] = _borrowed_aliases
    else:  # the loop would compile, but its inlined stages' writes could be dropped: tests/test_numba.py fails
        PATCH_PROBLEMS.append(f"numba {numba.__version__}: numba.core.ir_utils has no alias_func_extensions dict or "
                              "no _add_alias, so borrowed()'s alias cannot be registered")


def _install_inline_copy_with_one_memo() -> bool:
    """Make Numba's IR-level inlining copy a callee's IR with one deepcopy memo, not one per block.

    ``numba.core.inline_closurecall.InlineWorker.inline_ir`` copies the callee's IR (twice) with
    ``copy.deepcopy`` of each block separately. Every block refers to the function's one
    ``ir.Scope``, which holds every variable, so each block's copy copied the whole scope again:
    the cost grows as blocks x variables. Inlining the loop's large stages (the residual
    detectors, with their own inlined sub-kernels) into the loop spent most of its compile there
    (cProfile of a cold compile: 105 of 197 s in ``deepcopy`` for the smo loop;
    docs/architecture.md, "Compile time").

    The fix: during one ``inline_ir``, the ``copy`` module that ``inline_closurecall`` uses is
    replaced by a stand-in whose ``deepcopy`` shares one memo. The copied blocks then share one
    copied scope, as the blocks of any Numba IR share one scope; Numba asserts that a callee has
    a single scope (by equality), and replaces the inlined blocks' scope with the caller's. The
    compiled code is unchanged (the conformance suite compares every kind with the JIT off).
    Set ``OCTOFTC_NUMBA_INLINE_COPY=0`` for Numba's own behaviour. Returns whether it is installed.
    """
    if os.environ.get("OCTOFTC_NUMBA_INLINE_COPY", "1") in ("0", ""):
        return False
    import copy as _copy

    from numba.core import inline_closurecall as icc

    worker = getattr(icc, "InlineWorker", None)
    original = getattr(worker, "inline_ir", None)
    if getattr(original, "_octoftc_one_memo", False):
        return True
    if original is None or getattr(icc, "copy", None) is not _copy:
        PATCH_PROBLEMS.append(f"numba {numba.__version__}: numba.core.inline_closurecall "
                              + ("has no InlineWorker.inline_ir" if original is None else
                                 "no longer uses the copy module") + ", so the one-memo inline copy is not installed "
                              "(compiles are slower, results unchanged)")
        return False

    class _OneMemoCopy:
        """``copy`` for one ``inline_ir`` call: ``deepcopy`` with a shared memo."""

        def __init__(self):
            self._memo = {}

        def deepcopy(self, x, memo=None):
            return _copy.deepcopy(x, self._memo if memo is None else memo)

        def __getattr__(self, name):
            return getattr(_copy, name)

    def inline_ir(self, *args, **kwargs):
        saved = icc.copy
        icc.copy = _OneMemoCopy()
        try:
            return original(self, *args, **kwargs)
        finally:
            icc.copy = saved

    inline_ir._octoftc_one_memo = True
    inline_ir.__doc__ = original.__doc__
    worker.inline_ir = inline_ir
    return True


INLINE_COPY_WITH_ONE_MEMO = False if JIT_DISABLED else _install_inline_copy_with_one_memo()
