"""octoftc._numba: the compile settings' helpers (borrowed views of a context)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba.extending import overload

from octoftc._numba import JIT_DISABLED, borrowed, inline_kernel, kernel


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
