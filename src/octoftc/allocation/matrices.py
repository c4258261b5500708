"""The allocation matrices of the paper and of the defaults (eq. 25-36, 67, 96-100; E5, E6,
E6b; D9), as compiled kernels that an allocator calls whenever the fault report changes.

The controller's demand is turned into the *virtual demand*

    d = [F_z, N, v1, v2, zeta1, zeta2]

(thrust [N], yaw moment [N m], the inner loop's virtual control v_hat [rad/s^2] and the
matched nonlinear terms zeta = (c1 q r, c2 p r) [rad/s^2] of eq. 10). Every structure of the
paper and of the defaults is linear in d, so an allocation is one (n x 6) matrix ``A`` with
u = A d. For a wrench demand (F_z, L, M, N) the virtual control is v = (L/Ixx, M/Iyy) + zeta.
"""

from __future__ import annotations

import numpy as np

from .._numba import kernel
from ..errors import ShapeError
from .modes import MODE_FULL, MODE_NO_YAW, MODE_NONE, MODE_ROLL_ONLY, moment_axis_kernel

PINV_RCOND = 1e-10


@kernel
def weighted_pinv_kernel(B, w, exact, rcond):
    """Weighted right pseudo-inverse of B (k x n) for effectiveness W = diag(w).

    exact=True:  W B^T (B W^2 B^T)^+   (eq. 67; E6: then B W B^+_W tau = tau exactly)
    exact=False: W B^T (B W B^T)^+     (eq. 34 and 99 as printed)

    The Moore-Penrose inverse (E5) handles a rank-deficient B W^2 B^T. Returns (n, k).
    """
    k, n = B.shape
    G = np.zeros((k, k))
    for a in range(k):
        for b in range(k):
            s = 0.0
            for i in range(n):
                wi = w[i] * w[i] if exact else w[i]
                s += B[a, i] * wi * B[b, i]
            G[a, b] = s
    Gp = np.linalg.pinv(G, rcond)
    out = np.zeros((n, k))
    for i in range(n):
        for b in range(k):
            s = 0.0
            for a in range(k):
                s += w[i] * B[a, i] * Gp[a, b]
            out[i, b] = s
    return out


@kernel
def allocation_matrix_kernel(B, w, mode, Ixx, Iyy, Izz, joint, exact_weighting, axis, A):
    """Fill A (n x 6) with the allocation u = A d of mode ``mode`` (D8) for reported
    effectiveness w, in roll-only mode about the unit axis ``axis`` (2,).

    joint (default, E6b): one weighted pseudo-inverse over the stacked rows the mode keeps
    (thrust [N] and the angular accelerations [rad/s^2]), so B W u equals the demanded
    wrench. Otherwise eq. (96): separate blocks B_Fz^+ F_z + B_N^+ N + u_p with the printed
    weighting (34)/(99) unless ``exact_weighting``, (67) with W^2, and u_F = -B^+ E zeta
    unweighted (25-26, E5). Mode none (no moment axis: one healthy rotor, or none) maps the
    thrust alone when ``joint`` (a single rotor's L, M and N then follow its thrust; the
    primary-axis controller's single-rotor design demands exactly such a wrench), and nothing
    with the separate blocks.
    """
    n = B.shape[1]
    A[:, :] = 0.0
    if mode == MODE_NONE and not joint:
        return
    e0 = axis[0]
    e1 = axis[1]
    if joint:
        if mode == MODE_NONE:  # no moment axis (one healthy rotor): the thrust alone, u = W B_F^T (B_F W^2 B_F^T)^+ F_z
            PF = weighted_pinv_kernel(B[0:1, :].copy(), w, True, PINV_RCOND)
            for i in range(n):
                A[i, 0] = PF[i, 0]
            return
        if mode == MODE_FULL:
            rows = np.empty((4, n))
            for i in range(n):
                rows[0, i] = B[0, i]
                rows[1, i] = B[1, i] / Ixx
                rows[2, i] = B[2, i] / Iyy
                rows[3, i] = B[3, i] / Izz
            P = weighted_pinv_kernel(rows, w, True, PINV_RCOND)
            for i in range(n):
                A[i, 0] = P[i, 0]
                A[i, 1] = P[i, 3] / Izz
                A[i, 2] = P[i, 1]
                A[i, 3] = P[i, 2]
                A[i, 4] = -P[i, 1]
                A[i, 5] = -P[i, 2]
        elif mode == MODE_NO_YAW:
            rows = np.empty((3, n))
            for i in range(n):
                rows[0, i] = B[0, i]
                rows[1, i] = B[1, i] / Ixx
                rows[2, i] = B[2, i] / Iyy
            P = weighted_pinv_kernel(rows, w, True, PINV_RCOND)
            for i in range(n):
                A[i, 0] = P[i, 0]
                A[i, 2] = P[i, 1]
                A[i, 3] = P[i, 2]
                A[i, 4] = -P[i, 1]
                A[i, 5] = -P[i, 2]
        else:  # roll-only: thrust and the axis e
            rows = np.empty((2, n))
            for i in range(n):
                rows[0, i] = B[0, i]
                rows[1, i] = e0 * (B[1, i] / Ixx) + e1 * (B[2, i] / Iyy)
            P = weighted_pinv_kernel(rows, w, True, PINV_RCOND)
            for i in range(n):
                A[i, 0] = P[i, 0]
                A[i, 2] = P[i, 1] * e0
                A[i, 3] = P[i, 1] * e1
                A[i, 4] = -P[i, 1] * e0
                A[i, 5] = -P[i, 1] * e1
        return
    # eq. (96): separate blocks
    PF = weighted_pinv_kernel(B[0:1, :].copy(), w, exact_weighting, PINV_RCOND)
    for i in range(n):
        A[i, 0] = PF[i, 0]
    if mode == MODE_FULL:
        PN = weighted_pinv_kernel(B[3:4, :].copy(), w, exact_weighting, PINV_RCOND)
        for i in range(n):
            A[i, 1] = PN[i, 0]
    if mode == MODE_ROLL_ONLY:
        B2k = np.empty((1, n))  # (100): top row of B2 when e = (1, 0)
        for i in range(n):
            B2k[0, i] = e0 * (B[1, i] / Ixx) + e1 * (B[2, i] / Iyy)
    else:
        B2k = np.empty((2, n))
        for i in range(n):
            B2k[0, i] = B[1, i] / Ixx
            B2k[1, i] = B[2, i] / Iyy
    Pv = weighted_pinv_kernel(B2k, w, True, PINV_RCOND)  # eq. (67), W^2 as printed
    Pu = -np.linalg.pinv(B2k)  # u_F = -B^+ E zeta, unweighted (eq. 25-26, E5)
    if mode == MODE_ROLL_ONLY:
        for i in range(n):
            A[i, 2] = Pv[i, 0] * e0
            A[i, 3] = Pv[i, 0] * e1
            A[i, 4] = Pu[i, 0] * e0
            A[i, 5] = Pu[i, 0] * e1
    else:
        for i in range(n):
            A[i, 2] = Pv[i, 0]
            A[i, 3] = Pv[i, 1]
            A[i, 4] = Pu[i, 0]
            A[i, 5] = Pu[i, 1]


def weighted_pinv(B, w, exact: bool = True, rcond: float = PINV_RCOND) -> np.ndarray:
    """Weighted right pseudo-inverse of B for effectiveness W = diag(w) (eq. 34, 67; E5, E6);
    see :func:`weighted_pinv_kernel`.

    Parameters
    ----------
    B : (k, n) array_like
    w : (n,) array_like in [0, 1]

    Returns
    -------
    (n, k) ndarray
    """
    B = np.ascontiguousarray(np.atleast_2d(np.asarray(B, dtype=float)))
    w = np.ascontiguousarray(w, dtype=float)
    if w.shape != (B.shape[1],):
        raise ShapeError(f"w must have shape ({B.shape[1]},), got {w.shape}")
    return weighted_pinv_kernel(B, w, bool(exact), float(rcond))


def allocation_matrix(B, w, mode: int, inertia, joint: bool = True, exact_weighting: bool = True,
                      pair_axis: bool = True, axis=None) -> tuple[np.ndarray, np.ndarray]:
    """The (n x 6) matrix mapping the virtual demand d to rotor commands u = A d, and the
    axis e (2,) the inner loop controls in roll-only mode ((1, 0) unless ``pair_axis``).

    Parameters
    ----------
    B : (4, n) effectiveness [per rpm^2]; w : (n,) reported effectiveness;
    mode : one of MODE_*; inertia : (Ixx, Iyy, Izz) [kg m^2]
    joint, exact_weighting : the default (E6b, E6) or the paper's blocks (96) and weighting (99)
    pair_axis : roll-only axis of the pair (D9) or roll as printed (100)
    axis : (2,), optional; the roll-only axis to use instead of the pair's own
    """
    B = np.ascontiguousarray(B, dtype=float)
    w = np.ascontiguousarray(w, dtype=float)
    n = B.shape[1]
    Ixx, Iyy, Izz = (float(v) for v in inertia)
    e = np.array([1.0, 0.0])
    if mode == MODE_ROLL_ONLY and pair_axis:
        if axis is None:
            moment_axis_kernel(B, w, Ixx, Iyy, e)
        else:
            e = np.asarray(axis, dtype=float).copy()
    A = np.zeros((n, 6))
    allocation_matrix_kernel(B, w, int(mode), Ixx, Iyy, Izz, bool(joint), bool(exact_weighting), e, A)
    return A, e
