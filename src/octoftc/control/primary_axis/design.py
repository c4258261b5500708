"""Design of the primary-axis (reduced-attitude) controller: linearisation about a relaxed hover
and its LQR (Mueller & D'Andrea, ICRA 2014, Sec. IV-V; IJRR 2016, Sec. 5).

State s = (p, q, nu_x, nu_y) - (p_bar, q_bar, n_x, n_y), where nu = R n_des is the desired
primary-axis direction (world) expressed in body axes and n the body-fixed primary axis of the
equilibrium. Inputs: the moment deviations (L, M) - (L_bar, M_bar) [N m] along the directions the
healthy rotors can make at constant thrust (one direction for an opposite pair, two otherwise).
Yaw is not controlled: r stays at its equilibrium value r_bar in the model (its dynamics are the
slow, damped yaw balance N = D_r,z r).

    p-dot, q-dot : from the plant's rigid_body_derivative (gyroscopic J_r Omega_r, body
                   omega x I omega and damping D_r), differentiated numerically
    nu-dot       : -omega x nu (nu is fixed in the world), with nu_z = -sqrt(1 - nu_x^2 - nu_y^2)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ...errors import DesignError, ShapeError
from ...plant.dynamics import N_STATES, plant_params, rigid_body_derivative, rotor_forces
from ...plant.equilibria import RelaxedHover, relaxed_hovers
from ...plant.geometry import effectiveness_matrix
from ...plant.vehicle import Vehicle


class PrimaryAxisDesign(NamedTuple):
    """Result of :func:`primary_axis_lqr` (unpacks as K, A, B, poles, ...).

    K : (m, 4) gain, moment input [N m] = -K s
    A : (4, 4) linearisation, s-dot = A s + B v
    B : (4, m)
    poles : (4,) closed-loop eigenvalues of A - B K [1/s]
    S : (4, 4) Riccati solution
    E : (2, m) moment directions (L, M) per unit input [N m / N m]
    hover : the RelaxedHover linearised about
    col : None, or for the single-rotor design (:func:`thrust_input_lqr`; K (1, 8), A (8, 8),
        B (8, 1), m = 0 moment directions) the (F_z, L, M) per N of thrust change (3,)
    """

    K: np.ndarray
    A: np.ndarray
    B: np.ndarray
    poles: np.ndarray
    S: np.ndarray
    E: np.ndarray
    hover: RelaxedHover
    col: np.ndarray | None = None


def moment_directions(B, w, tol: float = 1e-9) -> np.ndarray:
    """Orthonormal (L, M) directions (2 x m) the healthy rotors make at constant thrust.

    The moments of the rotor-command changes in the null space of the thrust row of the healthy
    columns of B W (4 x n). m = 2 for a rank-3 set, 1 for a pair (D9's kept axis, in N m)."""
    B = np.asarray(B, dtype=float)
    w = np.asarray(w, dtype=float)
    if B.ndim != 2 or B.shape[0] != 4 or w.shape != (B.shape[1],):
        raise ShapeError(f"B must be (4, n) and w (n,), got {B.shape} and {w.shape}")
    Bh = (B * w)[:, w > 0]
    if Bh.shape[1] < 2:
        return np.zeros((2, 0))
    f = Bh[0] / np.linalg.norm(Bh[0])
    N0 = np.linalg.svd(np.eye(Bh.shape[1]) - np.outer(f, f))[0][:, : Bh.shape[1] - 1]
    Mm = Bh[1:3] @ N0
    U, s, _ = np.linalg.svd(Mm)
    m = int(np.sum(s > tol * max(s.max(), 1e-300)))
    return U[:, :m]


def primary_axis_linearisation(vehicle: Vehicle, effectiveness, hover: RelaxedHover,
                               geometry: str = "ring", E=None, yaw: bool = False
                               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linearisation (A, B, E) of the reduced attitude about ``hover`` (Mueller & D'Andrea 2014,
    eq. 15-18 with the plant's J_r, drag and inertia terms).

    With ``yaw=True`` the yaw rate is a fifth state, s = (p, q, nu_x, nu_y, r), and the inputs act
    through the yaw-free pseudo-inverse allocator: a moment input v_j changes the rotor commands by
    du = W B_FLM^T (B_FLM W^2 B_FLM^T)^+ (0, E_j), and the plant's rate derivatives are
    differentiated along du (so the input's yaw moment and its change of J_r Omega_r enter B).

    Returns
    -------
    A : (4, 4) for s = (p, q, nu_x, nu_y) deviations [rad/s, rad/s, -, -]  ((5, 5) with yaw)
    B : (4, m), inputs = moment deviations along the columns of E [N m]  ((5, m) with yaw)
    E : (2, m) (L, M) directions, from :func:`moment_directions` (or the ``E`` given)
    """
    w = np.asarray(effectiveness, dtype=float)
    Bm = effectiveness_matrix(vehicle, geometry)
    if w.shape != (Bm.shape[1],):
        raise ShapeError(f"effectiveness must have shape ({Bm.shape[1]},), got {w.shape}")
    P = plant_params(vehicle, geometry)
    u = np.ascontiguousarray(hover.rotor_speed_rpm**2)
    f5 = np.zeros(5)
    rotor_forces(u, np.ascontiguousarray(w), P, f5)
    x0 = hover.state()
    wind = np.zeros(6)
    out_p = np.zeros(N_STATES)

    def rates(x, f):
        rigid_body_derivative(x, f, wind, P, out_p)
        return out_p[6:8].copy()

    Apq = np.zeros((2, 2))
    for j, col in enumerate((6, 7)):
        h = 1e-6
        xp = x0.copy()
        xp[col] += h
        xm = x0.copy()
        xm[col] -= h
        Apq[:, j] = (rates(xp, f5) - rates(xm, f5)) / (2 * h)
    Bpq = np.zeros((2, 2))
    for j in range(2):
        fp = f5.copy()
        fp[1 + j] += 1e-3
        fm = f5.copy()
        fm[1 + j] -= 1e-3
        Bpq[:, j] = (rates(x0, fp) - rates(x0, fm)) / 2e-3
    n = hover.axis
    p, q, r = hover.body_rate
    nx, ny, nz = n
    # nu-dot = -omega x nu: nu_x-dot = r nu_y - q nu_z, nu_y-dot = p nu_z - r nu_x, nu_z(nu_x, nu_y)
    dz_dx, dz_dy = -nx / nz, -ny / nz
    A = np.zeros((4, 4))
    A[0:2, 0:2] = Apq
    A[2, 1] = -nz
    A[2, 2] = -q * dz_dx
    A[2, 3] = r - q * dz_dy
    A[3, 0] = nz
    A[3, 2] = p * dz_dx - r
    A[3, 3] = p * dz_dy
    E = moment_directions(Bm, w) if E is None else np.asarray(E, dtype=float)
    B = np.zeros((4, E.shape[1]))
    B[0:2] = Bpq @ E
    if not yaw:
        return A, B, E
    from ...allocation.matrices import weighted_pinv

    def rates3(x, uu):
        return _plant_rates(x, uu, w, P)

    A5 = np.zeros((5, 5))
    A5[:4, :4] = A
    # columns p, q and r of the rate rows, from the plant (r: the yaw damping and the p q term)
    for j, col in ((0, 6), (1, 7), (4, 8)):
        h = 1e-6
        xp = x0.copy()
        xp[col] += h
        xm = x0.copy()
        xm[col] -= h
        d3 = (rates3(xp, u) - rates3(xm, u)) / (2 * h)
        A5[0, j], A5[1, j], A5[4, j] = d3
    A5[2, 4] = ny  # nu_x-dot = r nu_y - q nu_z
    A5[3, 4] = -nx  # nu_y-dot = p nu_z - r nu_x
    Pinv = weighted_pinv(Bm[:3], w)
    B5 = np.zeros((5, E.shape[1]))
    for j in range(E.shape[1]):
        du = Pinv @ np.array([0.0, E[0, j], E[1, j]])
        sc = 1e-3
        d3 = (rates3(x0, np.maximum(u + sc * du, 0.0)) - rates3(x0, np.maximum(u - sc * du, 0.0))) / (2 * sc)
        B5[0, j], B5[1, j], B5[4, j] = d3
    return A5, B5, E


def _plant_rates(x, u, w, P) -> np.ndarray:
    """(p, q, r)-dot [rad/s^2] from the plant's ``rigid_body_derivative`` at state ``x`` (12,) with
    rotor commands ``u`` (n,) [rpm^2] of effectiveness ``w`` (n,), in still air."""
    f = np.zeros(5)
    rotor_forces(np.ascontiguousarray(u, dtype=float), np.ascontiguousarray(w, dtype=float), P, f)
    out = np.zeros(N_STATES)
    rigid_body_derivative(x, f, np.zeros(6), P, out)
    return out[6:9].copy()


def quasi_trim_moments(vehicle: Vehicle, effectiveness, hover: RelaxedHover, geometry: str = "ring") -> np.ndarray:
    """(L, M) [N m] that hold p-dot = q-dot = 0 at the state and rotor speeds of ``hover`` with the
    rotors' own (L, M) replaced: minus the plant's gyroscopic, inertial and damping torques."""
    w = np.ascontiguousarray(effectiveness, dtype=float)
    P = plant_params(vehicle, geometry)
    f5 = np.zeros(5)
    rotor_forces(np.ascontiguousarray(hover.rotor_speed_rpm**2), w, P, f5)
    f5[1] = 0.0
    f5[2] = 0.0
    out = np.zeros(N_STATES)
    rigid_body_derivative(hover.state(), f5, np.zeros(6), P, out)
    return -np.array([P.Ixx * out[6], P.Iyy * out[7]])


def spin_schedule(vehicle: Vehicle, effectiveness, hover: RelaxedHover, sigmas, geometry: str = "ring"):
    """Quasi-steady operating points for the spin-up: at fraction sigma of the equilibrium rate,
    rates sigma omega_bar, axis between body up and n (normalised), rotor speeds between the level
    yaw-free trim and the hover's, and the (L, M) of :func:`quasi_trim_moments`.

    Returns a list of RelaxedHover-like records (not equilibria for sigma < 1; used only to
    linearise and to trim the controller while the spin builds up)."""
    from dataclasses import replace

    from ...plant.geometry import hover_trim

    w = np.asarray(effectiveness, dtype=float)
    Bm = effectiveness_matrix(vehicle, geometry)
    ok, u0, _ = hover_trim(Bm, vehicle.weight_N, w, (0, 1, 2), vehicle.rotor_speed_sq_max)
    s0 = np.sqrt(np.maximum(u0, 0.0)) if ok else hover.rotor_speed_rpm
    up = np.array([0.0, 0.0, -1.0])
    pts = []
    for sg in sigmas:
        n = (1 - sg) * up + sg * hover.axis
        n = n / np.linalg.norm(n)
        speeds = (1 - sg) * s0 + sg * hover.rotor_speed_rpm
        h = replace(hover, axis=n, body_rate=sg * hover.body_rate, rotor_speed_rpm=speeds,
                    tilt_rad=float(np.arccos(-n[2])), spin_radps=sg * hover.spin_radps,
                    body_velocity=np.zeros(3))
        L, M = quasi_trim_moments(vehicle, w, h, geometry) if sg < 1 else hover.wrench[1:3]
        wr = hover.wrench.copy()
        wr[1], wr[2] = L, M
        pts.append(replace(h, wrench=wr))
    return pts


def controllability_rank(A, B, tol: float = 1e-9) -> int:
    """Rank of [B, AB, A^2 B, A^3 B] (columns normalised)."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n = A.shape[0]
    if B.shape[1] == 0:
        return 0
    blocks = [B]
    for _ in range(n - 1):
        blocks.append(A @ blocks[-1])
    C = np.hstack(blocks)
    C = C / np.maximum(np.linalg.norm(C, axis=0), 1e-300)
    s = np.linalg.svd(C, compute_uv=False)
    return int(np.sum(s > tol * s.max()))


def primary_axis_lqr(vehicle: Vehicle, effectiveness, Q=None, R=None, hover: RelaxedHover | None = None,
                     geometry: str = "ring", speed_min_fraction: float = 0.15,
                     u_max: float | None = None, yaw: bool = False) -> PrimaryAxisDesign:
    """LQR on the reduced attitude (p, q, nu_x, nu_y) about a relaxed hover (Mueller & D'Andrea,
    ICRA 2014, Sec. V-A: infinite-horizon LQR on the linearisation eq. 17-18).

    Minimises  int s^T Q s + v^T R v dt  for  s-dot = A s + B v;  K = R^-1 B^T S with S from the
    continuous algebraic Riccati equation A^T S + S A - S B R^-1 B^T S + Q = 0.

    Parameters
    ----------
    vehicle : Vehicle
    effectiveness : (n,) array_like, the fault set flown (w_i in [0, 1])
    Q : (4, 4) array_like, optional. State weight; default diag(1, 1, 400, 400)
        (1 rad/s of rate error weighs like 0.05 of axis error).
    R : (m, m) array_like, optional. Input weight [1/(N m)^2]; default 25 I (0.2 N m).
    hover : RelaxedHover, optional. The equilibrium; default: the least-tilt relaxed hover whose
        healthy rotors all run at >= ``speed_min_fraction`` of the equal-share hover speed (so that
        every rotor can both speed up and slow down), or if none, the least-tilt one.
    u_max : float, optional. Omega_max^2 [rpm^2] for the equilibrium search.
    yaw : bool. Add the yaw rate as a fifth state (s = (p, q, nu_x, nu_y, r), Q (5, 5), default
        weight 0.01 on r) with the inputs through the allocator (:func:`primary_axis_linearisation`).

    Returns
    -------
    PrimaryAxisDesign (K, A, B, poles, S, E, hover).

    Raises
    ------
    DesignError (a ConfigError) if no relaxed hover exists, or if (A, B) is not stabilisable.
    """
    w = np.asarray(effectiveness, dtype=float)
    if hover is None:
        hover = select_hover(vehicle, w, geometry, speed_min_fraction, u_max)
    return lqr_about(vehicle, w, hover, Q, R, geometry, yaw=yaw)


def lqr_about(vehicle: Vehicle, w, hover: RelaxedHover, Q=None, R=None, geometry: str = "ring",
              E=None, yaw: bool = False) -> PrimaryAxisDesign:
    """The LQR of :func:`primary_axis_lqr` about a given operating point ``hover`` (inputs along
    ``E`` (2, m) if given, else all the moment directions of the healthy rotors)."""
    w = np.asarray(w, dtype=float)
    A, B, E = primary_axis_linearisation(vehicle, w, hover, geometry, E, yaw)
    ns = A.shape[0]
    m = B.shape[1]
    if m == 0:
        raise DesignError("the healthy rotors make no moment at constant thrust: the primary axis cannot be "
                          "controlled", field="effectiveness", value=w.tolist())
    Q = np.diag([1.0, 1.0, 400.0, 400.0, 0.01][:ns]) if Q is None else Q
    R = 25.0 * np.eye(m) if R is None else R
    K, S, poles = _lqr(A, B, Q, R, w)
    return PrimaryAxisDesign(K=K, A=A, B=B, poles=poles, S=S, E=E, hover=hover)


def _lqr(A, B, Q, R, w):
    """(K, S, poles) of the continuous LQR for s-dot = A s + B v: K = R^-1 B^T S with S from the
    algebraic Riccati equation; shapes checked against A (ns, ns) and B (ns, m). DesignError
    naming ``effectiveness`` (the set ``w``) if (A, B) is not stabilisable."""
    from scipy.linalg import solve_continuous_are

    ns, m = B.shape
    Q = np.asarray(Q, dtype=float)
    R = np.atleast_2d(np.asarray(R, dtype=float))
    if Q.shape != (ns, ns):
        raise ShapeError(f"Q must be ({ns}, {ns}), got {Q.shape}")
    if R.shape != (m, m):
        raise ShapeError(f"R must be ({m}, {m}) for this fault set, got {R.shape}")
    try:
        S = solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"no stabilising LQR for this fault set ({exc}); controllability rank "
                          f"{controllability_rank(A, B)} of {ns}", field="effectiveness",
                          value=np.asarray(w).tolist()) from None
    K = np.linalg.solve(R, B.T @ S)
    return K, S, np.linalg.eigvals(A - B @ K)


def select_hover(vehicle: Vehicle, w, geometry: str = "ring", speed_min_fraction: float = 0.15,
                 u_max: float | None = None) -> RelaxedHover:
    """The operating point of the controller: the least-tilt relaxed hover with every healthy rotor
    at >= ``speed_min_fraction`` x the equal-share speed, on the range of the yaw-free
    pseudo-inverse allocator (``allocation="pinv"``, so that the allocator of (F_z, L, M) gives
    back its rotor speeds); the least-tilt free one if none has that margin."""
    for frac, alloc in ((speed_min_fraction, "pinv"), (0.0, "free")):
        if alloc == "pinv" and frac <= 0:
            continue
        hov = relaxed_hovers(vehicle, w, u_max, geometry, speed_min_fraction=frac, allocation=alloc)
        if hov:
            return hov[0]
    raise DesignError(f"no relaxed hover exists for effectiveness {np.asarray(w).tolist()} (octoftc trim)",
                      field="effectiveness", value=np.asarray(w).tolist())


#: States of the single-rotor design (:func:`thrust_input_linearisation`), in order.
THRUST_INPUT_STATES = ("p", "q", "nu_x", "nu_y", "r", "w_up", "h_up", "int_h_up")


def thrust_input_linearisation(vehicle: Vehicle, effectiveness, hover: RelaxedHover, geometry: str = "ring"
                               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linearisation (A, B, col) about ``hover`` of a set whose rotors make no moment at constant
    thrust (one healthy rotor), with the thrust change itself as the input (the monospinner of
    Zhang, Mueller & D'Andrea, ICRA 2016; Mueller & D'Andrea, IJRR 2016, Sec. 6).

    A single rotor's thrust, roll and pitch moments and yaw drag move together, so the input
    v = F_z - F_z,bar [N] (F_z < 0 is upward thrust) also drives the height: the state adds the
    vertical channel, s = (p, q, nu_x, nu_y, r, w_up, h_up, int h_up), with w_up and h_up the
    upward velocity and height errors [m/s, m] and

        w_up-dot = (n_z v + F_z,bar d nu_z) / m,   d nu_z = -(n_x d nu_x + n_y d nu_y) / n_z

    (the thrust's component along the world up, n in body axes). The rate rows are central
    differences of the plant's ``rigid_body_derivative`` along the state and along the rotor's
    own Omega^2 (so the input's yaw moment and its change of J_r Omega_r enter B); the axis rows
    are those of :func:`primary_axis_linearisation` with r.

    Returns
    -------
    A : (8, 8) for s = :data:`THRUST_INPUT_STATES` deviations [rad/s, rad/s, -, -, rad/s, m/s, m, m s]
    B : (8, 1), input v [N]
    col : (3,) (F_z, L, M) per unit v [N/N, N m/N]: the wrench the controller demands is
        F_z,bar col / col[0] + v col (col[0] = 1)
    """
    w = np.asarray(effectiveness, dtype=float)
    Bm = effectiveness_matrix(vehicle, geometry)
    if w.shape != (Bm.shape[1],):
        raise ShapeError(f"effectiveness must have shape ({Bm.shape[1]},), got {w.shape}")
    Bw = Bm * w
    if np.count_nonzero(w > 0) < 1 or abs(Bw[0]).sum() == 0:
        raise DesignError("the set has no thrust", field="effectiveness", value=w.tolist())
    # the direction of rotor-command change that moves the thrust: the healthy columns' thrust row
    du = np.where(w > 0, Bw[0], 0.0)
    du = du / (du @ Bw[0])  # d(F_z) / d(du) = 1 per N
    col = Bw[:3] @ du
    # the first five rows and columns: the yaw-state linearisation, with no moment input
    A5, _, _ = primary_axis_linearisation(vehicle, w, hover, geometry, E=np.zeros((2, 0)), yaw=True)
    P = plant_params(vehicle, geometry)
    u0 = hover.rotor_speed_rpm**2
    x0 = hover.state()
    n = hover.axis
    A = np.zeros((8, 8))
    A[:5, :5] = A5
    Fz = float(hover.wrench[0])
    m = vehicle.mass_kg
    A[5, 2] = -Fz * n[0] / n[2] / m
    A[5, 3] = -Fz * n[1] / n[2] / m
    A[6, 5] = 1.0
    A[7, 6] = 1.0
    B = np.zeros((8, 1))
    sc = 1e-2  # N
    B[0, 0], B[1, 0], B[4, 0] = (_plant_rates(x0, np.maximum(u0 + sc * du, 0.0), w, P)
                                 - _plant_rates(x0, np.maximum(u0 - sc * du, 0.0), w, P)) / (2 * sc)
    B[5, 0] = n[2] / m
    return A, B, col


def thrust_input_lqr(vehicle: Vehicle, effectiveness, Q=None, R=None, hover: RelaxedHover | None = None,
                     geometry: str = "ring", speed_min_fraction: float = 0.5,
                     u_max: float | None = None) -> PrimaryAxisDesign:
    """LQR of a set without a moment at constant thrust (one healthy rotor), on
    :func:`thrust_input_linearisation` about a relaxed hover (Zhang, Mueller & D'Andrea, ICRA 2016:
    the monospinner's LQR on its linearised hover, here on the reduced attitude, the yaw rate and
    the height channel).

    Minimises  int s^T Q s + v^T R v dt  for  s-dot = A s + B v  (s: :data:`THRUST_INPUT_STATES`);
    K = R^-1 B^T S with S from the continuous algebraic Riccati equation.

    Parameters
    ----------
    vehicle : Vehicle
    effectiveness : (n,) array_like, the fault set (w_i in [0, 1])
    Q : (8, 8) array_like, optional. Default diag(1, 1, 400, 400, 0.01, 4, 4, 1): the reduced
        attitude weighs as in :func:`primary_axis_lqr`; 0.5 m/s of climb rate or of height
        error weighs like 0.05 of axis error, and 1 m s of its integral like 0.5 m/s.
    R : (1, 1) array_like, optional. Input weight [1/N^2]; default 0.04 (5 N of thrust change).
    hover, speed_min_fraction, u_max : as in :func:`primary_axis_lqr`.

    Returns
    -------
    PrimaryAxisDesign with K (1, 8), A (8, 8), B (8, 1), E (2, 0) and ``col`` (3,).

    Raises
    ------
    DesignError if no relaxed hover exists or (A, B) is not stabilisable.
    """
    w = np.asarray(effectiveness, dtype=float)
    if hover is None:
        hover = select_hover(vehicle, w, geometry, speed_min_fraction, u_max)
    A, B, col = thrust_input_linearisation(vehicle, w, hover, geometry)
    Q = np.diag([1.0, 1.0, 400.0, 400.0, 0.01, 4.0, 4.0, 1.0]) if Q is None else Q
    R = np.array([[0.04]]) if R is None else R
    K, S, poles = _lqr(A, B, Q, R, w)
    return PrimaryAxisDesign(K=K, A=A, B=B, poles=poles, S=S, E=np.zeros((2, 0)), hover=hover, col=col)
