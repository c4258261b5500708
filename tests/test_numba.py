"""octoftc._numba: the compile settings' helpers (borrowed views of a context)."""

from __future__ import annotations

import os
from typing import NamedTuple

import numpy as np
import pytest
from numba.extending import overload

from octoftc._numba import JIT_DISABLED, NUMBA_TESTED, PATCH_PROBLEMS, borrowed, inline_kernel, kernel


def test_numba_is_a_release_the_patches_are_tested_on():
    """octoftc/_numba.py patches Numba internals (the borrowed alias, the one-memo inline copy):
    another release must be checked before it is used, not trusted silently."""
    import numba

    release = ".".join(numba.__version__.split(".")[:2])
    assert release in NUMBA_TESTED, (
        f"numba {numba.__version__} is not a release the patches of octoftc/_numba.py are tested on "
        f"({', '.join(NUMBA_TESTED)}; pyproject.toml pins them): run tests/test_numba.py and "
        "tests/sim/test_conformance.py on it, then widen NUMBA_TESTED and the pin")


def test_every_numba_patch_applies():
    """A patch that no longer applies fails here with the reason, instead of silently changing
    what the loop compiles to (or how long it takes)."""
    if JIT_DISABLED:
        pytest.skip("the patches apply to compiled code; NUMBA_DISABLE_JIT=1 compiles nothing")
    assert not PATCH_PROBLEMS, "patches of Numba internals that do not apply: " + "; ".join(PATCH_PROBLEMS)


class _Inner(NamedTuple):
    w: np.ndarray
    k: np.ndarray
    gain: float


class _Outer(NamedTuple):
    inner: _Inner
    m: np.ndarray  # 2-D
    rng: np.random.Generator


@kernel
def _fly(context, n):
    """The loop's pattern: borrow the argument under a new name, bind, write in a loop."""
    c = borrowed(context)
    inner = c.inner
    w = inner.w
    s = 0.0
    for _ in range(n):
        for i in range(w.shape[0]):
            w[i] += inner.gain
            c.m[i, 1] = w[i]
        inner.k[0] += 1
        s += c.rng.standard_normal()
    return s


def _context(seed):
    return _Outer(_Inner(np.zeros(3), np.zeros(1, np.int64), 0.5), np.zeros((3, 2)),
                  np.random.Generator(np.random.PCG64(seed)))


def test_borrowed_writes_reach_the_owner():
    c = _context(1)
    _fly(c, 4)
    np.testing.assert_array_equal(c.inner.w, [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(c.m[:, 1], [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(c.m[:, 0], 0.0)
    assert c.inner.k[0] == 4


def test_a_borrowed_generator_draws_the_owners_stream():
    c = _context(7)
    s = _fly(c, 5)
    ref = np.random.Generator(np.random.PCG64(7))
    assert s == sum(ref.standard_normal() for _ in range(5))  # same draws, same order of sums
    # the owner's generator moved on: its next draw is the sixth of the stream
    assert c.rng.standard_normal() == ref.standard_normal()


def test_owners_survive_many_borrowed_calls():
    """No reference is lost or freed: the owner's arrays stay valid after a million binds."""
    c = _context(3)
    _fly(c, 1_000_000 if not JIT_DISABLED else 100)
    assert np.all(np.isfinite(c.inner.w)) and c.inner.w[0] == c.inner.k[0] * 0.5


def test_from_python_it_is_the_identity():
    """Called from Python (and everywhere with NUMBA_DISABLE_JIT=1) nothing is borrowed."""
    c = _context(1)
    assert borrowed(c) is c


# -- the loop's exact pattern: an inlined _run borrows, an inline overload dispatches to an
# -- inlined stage that writes its record's arrays in a loop (Numba's dead-code elimination
# -- removed those writes until the result of ``borrowed`` was declared an alias of its argument)

class _Report(NamedTuple):
    w: np.ndarray
    version: np.ndarray


class _Params(NamedTuple):
    t0: np.ndarray


class _Ctx(NamedTuple):
    report: _Report
    scratch: np.ndarray
    params: _Params


@inline_kernel
def _stage(params, scratch, t, report):
    changed = False
    for i in range(scratch.shape[0]):
        wv = 0.5 if t >= params.t0[i] else 1.0
        if wv != report.w[i]:
            changed = True
        scratch[i] = wv
    if changed:
        for i in range(scratch.shape[0]):
            report.w[i] = scratch[i]
        report.version[0] += 1


def _dispatch(params, scratch, t, report):
    return _stage(params, scratch, t, report)


@overload(_dispatch, inline="always")
def _ol_dispatch(params, scratch, t, report):
    return lambda params, scratch, t, report: _stage(params, scratch, t, report)


@inline_kernel
def _run(context, n):
    c = borrowed(context)
    for k in range(n):
        _dispatch(c.params, c.scratch, 0.1 * k, c.report)
    return c.report.version[0]


@kernel
def _advance(contexts, n):
    v = 0
    for m in range(len(contexts)):
        v += _run(contexts[m], n)
    return v


def test_writes_of_an_inlined_stage_into_a_borrowed_record_are_kept():
    c = _Ctx(_Report(np.ones(3), np.zeros(1, np.int64)), np.ones(3), _Params(np.array([0.0, 0.15, 9.0])))
    contexts = [c]
    if not JIT_DISABLED:
        from numba.typed import List

        contexts = List()
        contexts.append(c)
    assert _advance(contexts, 4) == 2  # changes at t = 0 (rotor 1) and t = 0.2 (rotor 2)
    np.testing.assert_array_equal(c.report.w, [0.5, 0.5, 1.0])
    np.testing.assert_array_equal(c.scratch, [0.5, 0.5, 1.0])


# -- the inlining copy with one memo (octoftc._numba._install_inline_copy_with_one_memo) ----------

def _branchy(x, n):
    """Many blocks (branches, loops) and variables: what an inlined stage looks like to Numba."""
    s = 0.0
    for i in range(n):
        if x[i] > 1.0:
            s += x[i] * 2.0
        elif x[i] < -1.0:
            s -= x[i]
        else:
            for j in range(i):
                s += 0.5 * x[j]
    if s > 10.0:
        s = 10.0 + 0.1 * (s - 10.0)
    return s


def test_an_inlined_many_block_function_compiles_to_the_python_result_and_copies_its_scope_once():
    """With the one-memo copy, Numba copies the callee's scope once per copy of its IR (twice per
    inlining), not once per block, and the inlined code computes what the Python function does
    (the whole loop's JIT = no-JIT comparison: tests/sim/test_conformance.py)."""
    if JIT_DISABLED:
        pytest.skip("Numba's inlining does not run with NUMBA_DISABLE_JIT=1")
    import copy

    import numba
    from numba.core import inline_closurecall as icc
    from numba.core import ir

    from octoftc._numba import INLINE_COPY_WITH_ONE_MEMO, PATCH_PROBLEMS

    if os.environ.get("OCTOFTC_NUMBA_INLINE_COPY", "1") in ("0", ""):
        pytest.skip("turned off with OCTOFTC_NUMBA_INLINE_COPY=0")
    assert INLINE_COPY_WITH_ONE_MEMO, ("the one-memo inline copy (octoftc/_numba.py) is not installed: "
                                       + "; ".join(PATCH_PROBLEMS))
    assert icc.InlineWorker.inline_ir._octoftc_one_memo
    callee = numba.njit(inline="always")(_branchy)  # not cached: compiled here, so the copies are seen

    def caller_py(x, n):
        return callee(x, n) + callee(x[::-1], n)

    caller = numba.njit(caller_py)
    scope_copies, inlines = [], []
    original_inline_ir = icc.InlineWorker.inline_ir

    def counting_inline_ir(self, caller_ir, block, i, callee_ir, *args, **kwargs):
        inlines.append(len(callee_ir.blocks))
        return original_inline_ir(self, caller_ir, block, i, callee_ir, *args, **kwargs)

    def counting_scope_copy(self, memo):
        scope_copies.append(1)
        new = object.__new__(type(self))
        memo[id(self)] = new
        new.__dict__.update(copy.deepcopy(self.__dict__, memo))
        return new

    icc.InlineWorker.inline_ir = counting_inline_ir
    ir.Scope.__deepcopy__ = counting_scope_copy
    try:
        x = np.array([2.0, -3.0, 0.5, 0.25, -0.5, 4.0, 0.1])
        got = caller(x, x.shape[0])
    finally:
        icc.InlineWorker.inline_ir = original_inline_ir
        del ir.Scope.__deepcopy__
    assert got == _branchy(x, 7) + _branchy(x[::-1], 7)
    assert len(inlines) == 2 and min(inlines) >= 6  # two inlinings of a callee with many blocks
    # each inlining copies the callee's IR twice, and each copy copies the scope and its parent
    # once (Numba's own per-block copy: twice per block, 112 here with OCTOFTC_NUMBA_INLINE_COPY=0)
    assert len(scope_copies) <= 2 * 2 * len(inlines) < sum(inlines)
