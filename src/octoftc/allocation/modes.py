"""Modes of Table 1 decided from the rank of the healthy columns of B (D8), and the axis
the inner loop keeps in roll-only mode (D9). Compiled kernels, so the loop re-decides the
mode whenever the fault report changes (one source: the Python helpers call the kernels).
"""

from __future__ import annotations

import numpy as np

from .._numba import kernel

#: Modes of Table 1 / D8.
MODES = ("full", "no-yaw", "roll-only", "none")
MODE_FULL, MODE_NO_YAW, MODE_ROLL_ONLY, MODE_NONE = range(4)
#: ``modes.select``: the rank rule (D8) or the trim-aware refinement.
MODE_RULES = ("rank", "trim")
#: ``modes.two_rotor_axis``: the pair's own moment axis (D9) or roll as printed (eq. 100).
AXIS_RULES = ("pair", "roll")
RANK_TOL = 1e-9


@kernel
def _rank_rows(Bs, r0, r1, h, tol):
    """Numerical rank of rows r0..r1-1 of Bs restricted to the columns with h[i] (scaled)."""
    k = 0
    for i in range(h.shape[0]):
        if h[i]:
            k += 1
    if k == 0:
        return 0
    X = np.zeros((r1 - r0, k))
    j = 0
    for i in range(h.shape[0]):
        if h[i]:
            for r in range(r0, r1):
                X[r - r0, j] = Bs[r, i]
            j += 1
    mx = 0.0
    for r in range(X.shape[0]):
        for c in range(k):
            mx = max(mx, abs(X[r, c]))
    if mx == 0.0:
        return 0
    X /= mx
    s = np.linalg.svd(X)[1]
    n = 0
    for v in s:
        if v > tol:
            n += 1
    return n


@kernel
def control_mode_kernel(B, w, tol):
    """Mode of Table 1 from the rank of the healthy (w > 0) columns of B (D8).

    full: rank [F_z L M N] = 4; no-yaw: rank [F_z L M] = 3; roll-only: rank [F_z L M] = 2
    with thrust in the column space; none otherwise. Rows are scaled by their largest
    entry over all columns so that thrust [N] and moments [N m] are compared alike.
    """
    n = B.shape[1]
    h = w > 0.0
    Bs = np.empty((4, n))
    for r in range(4):
        m = 0.0
        for i in range(n):
            m = max(m, abs(B[r, i]))
        m = max(m, 1e-300)
        for i in range(n):
            Bs[r, i] = B[r, i] / m
    if _rank_rows(Bs, 0, 4, h, tol) == 4:
        return MODE_FULL
    r3 = _rank_rows(Bs, 0, 3, h, tol)
    if r3 == 3:
        return MODE_NO_YAW
    if r3 == 2 and _rank_rows(Bs, 0, 1, h, tol) == 1:
        return MODE_ROLL_ONLY
    return MODE_NONE


@kernel
def moment_axis_kernel(B, w, Ixx, Iyy, e_out):
    """Unit vector e (2,) of the angular acceleration (p-dot, q-dot) that the healthy rotors
    can make at constant thrust, in roll-only mode (D9: the kept axis follows the pair).

    It spans the image under diag(1/Ixx, 1/Iyy) B_[L,M] W of the null space of B_Fz W;
    sign: largest component positive, so that e = (1, 0) for a pure roll pair.
    """
    n = B.shape[1]
    k = 0
    for i in range(n):
        if w[i] > 0.0:
            k += 1
    Bh = np.zeros((3, k))
    j = 0
    for i in range(n):
        if w[i] > 0.0:
            for r in range(3):
                Bh[r, j] = B[r, i] * w[i]
            j += 1
    vt = np.linalg.svd(Bh[0:1, :].copy())[2]
    null = vt[1:, :].T.copy()  # directions with no thrust change
    acc = np.zeros((2, null.shape[1]))
    for r in range(2):
        inv = 1.0 / (Ixx if r == 0 else Iyy)
        for c in range(null.shape[1]):
            s = 0.0
            for i in range(k):
                s += Bh[1 + r, i] * null[i, c]
            acc[r, c] = s * inv
    U = np.linalg.svd(acc)[0]
    e0 = U[0, 0]
    e1 = U[1, 0]
    if (abs(e0) >= abs(e1) and e0 < 0.0) or (abs(e1) > abs(e0) and e1 < 0.0):
        e0 = -e0
        e1 = -e1
    e_out[0] = e0
    e_out[1] = e1


@kernel
def decide_mode(B, w, Ixx, Iyy, pair_axis, mode_hint, axis_out):
    """The report's mode and kept axis for reported effectiveness ``w``: the rank rule
    (D8), or ``mode_hint`` when it is >= 0 (the trim-aware mode of the reported set, from the
    loop's reconfiguration table, ``modes.select = "trim"``);
    the axis is the pair's (D9) in roll-only mode with ``pair_axis``, else (1, 0)."""
    mode = control_mode_kernel(B, w, RANK_TOL) if mode_hint < 0 else mode_hint
    axis_out[0] = 1.0
    axis_out[1] = 0.0
    if mode == MODE_ROLL_ONLY and pair_axis:
        moment_axis_kernel(B, w, Ixx, Iyy, axis_out)
    return mode


def control_mode(B, w, tol: float = RANK_TOL) -> int:
    """Mode of Table 1 from the rank of the healthy columns of B (D8); see
    :func:`control_mode_kernel`.

    Parameters
    ----------
    B : (4, n) effectiveness [N or N m per rpm^2]; w : (n,) effectiveness in [0, 1]
    """
    B = np.ascontiguousarray(B, dtype=float)
    return int(control_mode_kernel(B, np.ascontiguousarray(w, dtype=float), float(tol)))


def moment_axis(B, w, inertia) -> np.ndarray:
    """The roll-only axis e (2,) of :func:`moment_axis_kernel`; inertia (Ixx, Iyy, Izz) [kg m^2]."""
    e = np.zeros(2)
    moment_axis_kernel(np.ascontiguousarray(B, dtype=float), np.ascontiguousarray(w, dtype=float),
                       float(inertia[0]), float(inertia[1]), e)
    return e
