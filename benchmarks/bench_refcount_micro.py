"""Micro-benchmark: how Numba's reference counting prices three ways of writing a stage step.

A record of 10 arrays (a NamedTuple, as the stages' State) is used by a step that updates a
few of them in loops and calls one small kernel. Variants, each called 2e6 times in a loop:

  d_tuple  the step as a called kernel, fields read at the point of use
  d_inl    the step inlined (inline="always"), fields read at the point of use
  d_inlb   the step inlined, every field bound to a local at the top
  d_flat   the same arithmetic on one flat array with constant offsets, called
  d_flati  the same, inlined

Usage: python benchmarks/bench_refcount_micro.py   (ns per call, best of 5; docs/architecture.md)
"""
import numba
import numpy as np
import time
from typing import NamedTuple
class T(NamedTuple):
    a: np.ndarray; b: np.ndarray; c: np.ndarray; d: np.ndarray; e: np.ndarray
    f: np.ndarray; g: np.ndarray; h: np.ndarray; i: np.ndarray; j: np.ndarray
@numba.njit
def leaf(x, y, out):
    for k in range(3):
        out[k] = x[k] * 2.0 + y[k]
@numba.njit
def callee_tuple(S, t):
    # uses fields in loops + calls a leaf
    for k in range(3):
        S.a[k] += t * S.b[k]
    leaf(S.c, S.d, S.e)
    if S.f[0] > 0.5:
        S.g[0] += 1.0
    for k in range(3):
        S.h[k] = S.i[k] + S.j[k]
@numba.njit(inline='always')
def callee_inl(S, t):
    for k in range(3):
        S.a[k] += t * S.b[k]
    leaf(S.c, S.d, S.e)
    if S.f[0] > 0.5:
        S.g[0] += 1.0
    for k in range(3):
        S.h[k] = S.i[k] + S.j[k]
@numba.njit(inline='always')
def callee_inl_bound(S, t):
    a=S.a; b=S.b; c=S.c; d=S.d; e=S.e; f=S.f; g=S.g; h=S.h; i=S.i; j=S.j
    for k in range(3):
        a[k] += t * b[k]
    leaf(c, d, e)
    if f[0] > 0.5:
        g[0] += 1.0
    for k in range(3):
        h[k] = i[k] + j[k]
@numba.njit
def callee_flat(buf, t):
    for k in range(3):
        buf[k] += t * buf[3+k]
    for k in range(3):
        buf[12+k] = buf[6+k]*2.0 + buf[9+k]
    if buf[15] > 0.5:
        buf[16] += 1.0
    for k in range(3):
        buf[17+k] = buf[20+k] + buf[23+k]
@numba.njit(inline='always')
def callee_flat_inl(buf, t):
    for k in range(3):
        buf[k] += t * buf[3+k]
    for k in range(3):
        buf[12+k] = buf[6+k]*2.0 + buf[9+k]
    if buf[15] > 0.5:
        buf[16] += 1.0
    for k in range(3):
        buf[17+k] = buf[20+k] + buf[23+k]
@numba.njit
def d_tuple(S, n):
    for _ in range(n):
        callee_tuple(S, 1e-3)
        if S.a[0] > 1e300: break
@numba.njit
def d_inl(S, n):
    for _ in range(n):
        callee_inl(S, 1e-3)
        if S.a[0] > 1e300: break
@numba.njit
def d_inlb(S, n):
    for _ in range(n):
        callee_inl_bound(S, 1e-3)
        if S.a[0] > 1e300: break
@numba.njit
def d_flat(buf, n):
    for _ in range(n):
        callee_flat(buf, 1e-3)
        if buf[0] > 1e300: break
@numba.njit
def d_flati(buf, n):
    for _ in range(n):
        callee_flat_inl(buf, 1e-3)
        if buf[0] > 1e300: break
S = T(*(np.zeros(3) for _ in range(10)))
buf = np.zeros(30)
for f, a in ((d_tuple, S), (d_inl, S), (d_inlb, S), (d_flat, buf), (d_flati, buf)):
    f(a, 10); best = 1e9
    for _ in range(5):
        t0 = time.perf_counter(); f(a, 2000000); best = min(best, time.perf_counter() - t0)
    print(f.__name__, round(best / 2e6 * 1e9, 1), 'ns/call')
