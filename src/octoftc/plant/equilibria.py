"""Hover equilibria of a multirotor with any set of effective rotors: level, level-spinning, relaxed.

Mueller & D'Andrea ("Stability and control of a quadrocopter despite the complete loss of one,
two, or three propellers", ICRA 2014; "Relaxed hover solutions for multicopters", IJRR 2016)
show that a vehicle that gives up yaw can hover while it turns at a constant body rate
omega = omega_s n about a *primary axis* n that is fixed in the body and points straight up in
the world. Three classes are searched here, best first:

(a) **level**: omega = 0, thrust = weight, L = M = N = 0 (:func:`level_hover`);
(b) **level-spinning**: n = body up (0, 0, -1), omega = (0, 0, r), L = M = 0, and the yaw
    moment balanced by the yaw damping, N = D_r,z r (:func:`level_spinning_hover`);
(c) **relaxed**: n tilted by alpha from body up, omega = omega_s n, with the body's
    gyroscopic torque omega x I omega, the rotors' J_r Omega_r terms and the rotational damping
    D_r omega in the moment balance (:func:`relaxed_hovers`), least tilt first.

Every residual is evaluated by the plant's own kernels (:func:`octoftc.plant.dynamics.rotor_forces`
and :func:`~octoftc.plant.dynamics.rigid_body_derivative`), so there is one model. Frames and
units as in :mod:`octoftc.plant.dynamics` (body z down, rotor commands Omega^2 in rpm^2).

Equilibrium conditions of (c), in the body frame (IJRR 2016, eq. 10-12, with the plant's
gyroscopic and damping terms):

    0 = -omega x (I omega) + J_r Omega_r (q, -p, 0) + (L, M, N) - D_r omega      (rate derivative)
    0 = n . (F_z e_3 / m - g n)   i.e.  F_z n_z = m g                                (vertical force)
    omega = omega_s n,  |n| = 1,  n_z < 0,  0 <= Omega_i <= Omega_max,  Omega_i = 0 if w_i = 0

with (F_z, L, M, N) = B W Omega^2 and Omega_r = sum_i spin_i Omega_i. The thrust component
normal to n turns with the body: the mass centre runs on a circle of radius
a_perp / omega_s^2 (a few mm) with a body-fixed velocity V_b that :func:`steady_body_velocity`
solves; the vertical velocity and acceleration are zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .._numba import kernel
from ..errors import ConfigError, ShapeError
from .dynamics import N_STATES, plant_params, rigid_body_derivative, rotor_forces, state_derivative
from .geometry import effectiveness_matrix, hover_trim, moment_margins
from .vehicle import Vehicle

#: Hover classes, best first.
HOVER_CLASSES = ("level", "level-spinning", "relaxed", "none")
#: Largest tilt the relaxed search allows [deg].
TILT_MAX_DEG = 80.0
#: Equilibrium tolerance on the rate derivatives [rad/s^2] and the vertical acceleration [m/s^2].
TOL_RATE = 1e-6
TOL_ACC = 1e-6


# ----------------------------------------------------------------------------------------
# result records
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LevelHover:
    """(a) level hover without yaw: omega = 0, (F_z, L, M, N) = (-m g, 0, 0, 0)."""

    rotor_speed_rpm: np.ndarray  # (n,)
    wrench: np.ndarray  # (4,) F_z [N], L, M, N [N m]
    residual: float  # ||B W u - (-m g, 0, 0, 0)||

    hover_class = "level"

    def state(self) -> np.ndarray:
        return np.zeros(N_STATES)

    def to_dict(self) -> dict:
        return {"class": self.hover_class, "rotor_speed_rpm": self.rotor_speed_rpm.tolist(),
                "wrench": self.wrench.tolist(), "residual": self.residual}


@dataclass(frozen=True)
class SpinningHover:
    """(b) level hover while spinning: omega = (0, 0, r) with r = N / D_r,z (least |r| of all
    level yaw-free trims)."""

    rotor_speed_rpm: np.ndarray  # (n,)
    yaw_rate_radps: float  # r
    wrench: np.ndarray  # (4,)
    residual: float

    hover_class = "level-spinning"

    def state(self) -> np.ndarray:
        x = np.zeros(N_STATES)
        x[8] = self.yaw_rate_radps
        return x

    def to_dict(self) -> dict:
        return {"class": self.hover_class, "rotor_speed_rpm": self.rotor_speed_rpm.tolist(),
                "yaw_rate_dps": math.degrees(self.yaw_rate_radps), "wrench": self.wrench.tolist(),
                "residual": self.residual}


@dataclass(frozen=True)
class RelaxedHover:
    """(c) relaxed hover: body rate omega = omega_s n about the body-fixed primary axis n.

    axis : (3,) unit n in body axes (world up at the equilibrium; level = (0, 0, -1))
    spin_radps : omega_s [rad/s], signed (omega = omega_s n)
    tilt_rad : angle between n and body up (0, 0, -1), i.e. acos(-n_z)
    rotor_speed_rpm : (n,) Omega_i
    body_rate : (3,) (p, q, r) = omega_s n [rad/s]
    body_velocity : (3,) steady body velocity V_b [m/s] (the small orbit, normal to n)
    orbit_radius_m : radius of the mass centre's circle [m]
    wrench : (4,) (F_z, L, M, N) = B W u
    residual_rate : max |(p, q, r)-dot| at the equilibrium [rad/s^2]
    residual_acc : |vertical acceleration| [m/s^2]
    """

    axis: np.ndarray
    spin_radps: float
    tilt_rad: float
    rotor_speed_rpm: np.ndarray
    body_rate: np.ndarray
    body_velocity: np.ndarray
    orbit_radius_m: float
    wrench: np.ndarray
    residual_rate: float
    residual_acc: float

    hover_class = "relaxed"

    @property
    def tilt_deg(self) -> float:
        return math.degrees(self.tilt_rad)

    @property
    def spin_dps(self) -> float:
        return math.degrees(self.spin_radps)

    def state(self, psi: float = 0.0) -> np.ndarray:
        """The 12-state at the equilibrium, with Euler angles that put n along world up."""
        return equilibrium_state(self.axis, self.body_rate, self.body_velocity, psi)

    def to_dict(self) -> dict:
        return {"class": self.hover_class, "axis": self.axis.tolist(), "spin_dps": self.spin_dps,
                "tilt_deg": self.tilt_deg, "rotor_speed_rpm": self.rotor_speed_rpm.tolist(),
                "body_rate_dps": np.degrees(self.body_rate).tolist(),
                "body_velocity_mps": self.body_velocity.tolist(), "orbit_radius_m": self.orbit_radius_m,
                "wrench": self.wrench.tolist(), "residual_rate": self.residual_rate,
                "residual_acc": self.residual_acc}


@dataclass(frozen=True)
class HoverAnalysis:
    """All hover classes of one effectiveness vector; ``hover_class`` is the best that exists."""

    vehicle: str
    effectiveness: np.ndarray
    u_max: float
    level: LevelHover | None
    spinning: SpinningHover | None
    relaxed: tuple[RelaxedHover, ...] = field(default_factory=tuple)
    #: a level trim that exists but cannot be held: its roll/pitch margin is 0 (see analyse_hover)
    level_without_margin: LevelHover | None = None
    #: roll/pitch margin [N m] of the level trim (``moment_margins``; nan where no level trim exists)
    level_margin_Nm: float = math.nan

    @property
    def hover_class(self) -> str:
        if self.level is not None:
            return "level"
        if self.spinning is not None:
            return "level-spinning"
        if self.relaxed:
            return "relaxed"
        return "none"

    @property
    def best_relaxed(self) -> RelaxedHover | None:
        return self.relaxed[0] if self.relaxed else None

    def to_dict(self) -> dict:
        return {"vehicle": self.vehicle, "effectiveness": self.effectiveness.tolist(),
                "rotor_speed_max_rpm": None if not math.isfinite(self.u_max) else math.sqrt(self.u_max),
                "hover_class": self.hover_class,
                "level": None if self.level is None else self.level.to_dict(),
                "level_spinning": None if self.spinning is None else self.spinning.to_dict(),
                "relaxed": [h.to_dict() for h in self.relaxed],
                "level_margin_Nm": None if not math.isfinite(self.level_margin_Nm) else self.level_margin_Nm,
                "level_without_margin": None if self.level_without_margin is None
                else self.level_without_margin.to_dict()}


# ----------------------------------------------------------------------------------------
# geometry helpers
# ----------------------------------------------------------------------------------------
def axis_from_tilt(alpha: float, beta: float) -> np.ndarray:
    """Primary axis n = (sin a cos b, sin a sin b, -cos a) in body axes (a = tilt from body up)."""
    return np.array([math.sin(alpha) * math.cos(beta), math.sin(alpha) * math.sin(beta), -math.cos(alpha)])


def euler_from_axis(n) -> tuple[float, float]:
    """(phi, theta) of a 3-2-1 attitude at which the body vector ``n`` points to world up.

    Gravity in body axes is g R e_3 = g (-s theta, s phi c theta, c phi c theta) (eq. 5, E1), which
    must equal -g n."""
    n = np.asarray(n, dtype=float)
    theta = math.asin(max(-1.0, min(1.0, float(n[0]))))
    phi = math.atan2(-float(n[1]), -float(n[2]))
    return phi, theta


def equilibrium_state(n, body_rate, body_velocity=(0.0, 0.0, 0.0), psi: float = 0.0) -> np.ndarray:
    x = np.zeros(N_STATES)
    x[0], x[1] = euler_from_axis(n)
    x[2] = psi
    x[3:6] = body_velocity
    x[6:9] = body_rate
    return x


# ----------------------------------------------------------------------------------------
# residual kernel (the plant's own functions)
# ----------------------------------------------------------------------------------------
@kernel
def _residual(z, idx, w_eff, P, speed_ref, spin_ref, x, u, f5, wind, xdot, res):
    """Scaled equilibrium residual of a relaxed hover; z = (Omega_idx / speed_ref, alpha, beta,
    omega_s / spin_ref).

    Rows 0-2: the torques I omega-dot [N m] divided by ``m g * 0.1 m``; row 3: the vertical
    specific force -n . V_b-dot [m/s^2] (at V_b = 0, exact for isotropic drag) divided by g.
    The state has Euler angles that put n to world up and body rates omega_s n.
    """
    k = idx.shape[0]
    for i in range(u.shape[0]):
        u[i] = 0.0
    for j in range(k):
        s = z[j] * speed_ref
        u[idx[j]] = s * s
    a = z[k]
    b = z[k + 1]
    om = z[k + 2] * spin_ref
    nx = math.sin(a) * math.cos(b)
    ny = math.sin(a) * math.sin(b)
    nz = -math.cos(a)
    for j in range(12):
        x[j] = 0.0
    x[1] = math.asin(nx)
    x[0] = math.atan2(-ny, -nz)
    x[6] = om * nx
    x[7] = om * ny
    x[8] = om * nz
    rotor_forces(u, w_eff, P, f5)
    rigid_body_derivative(x, f5, wind, P, xdot)
    tq = P.mass * P.g * 0.1
    res[0] = P.Ixx * xdot[6] / tq
    res[1] = P.Iyy * xdot[7] / tq
    res[2] = P.Izz * xdot[8] / tq
    res[3] = -(nx * xdot[3] + ny * xdot[4] + nz * xdot[5]) / P.g


@kernel
def _residual_jac(z, idx, w_eff, P, speed_ref, spin_ref, x, u, f5, wind, xdot, res, zt, rp, rm, jac):
    """Residual and its central-difference Jacobian (4 x len(z)), both in one compiled call."""
    nz_ = z.shape[0]
    for j in range(nz_):
        zt[j] = z[j]
    for j in range(nz_):
        h = 1e-6 * max(1.0, abs(z[j]))
        zt[j] = z[j] + h
        _residual(zt, idx, w_eff, P, speed_ref, spin_ref, x, u, f5, wind, xdot, rp)
        zt[j] = z[j] - h
        _residual(zt, idx, w_eff, P, speed_ref, spin_ref, x, u, f5, wind, xdot, rm)
        zt[j] = z[j]
        for i in range(4):
            jac[i, j] = (rp[i] - rm[i]) / (2.0 * h)
    _residual(z, idx, w_eff, P, speed_ref, spin_ref, x, u, f5, wind, xdot, res)


class _Problem:
    """Buffers and scaling of one relaxed-hover search (Python side; calls the kernels)."""

    def __init__(self, vehicle: Vehicle, w: np.ndarray, geometry: str):
        self.P = plant_params(vehicle, geometry)
        self.w = np.ascontiguousarray(w, dtype=float)
        self.idx = np.flatnonzero(self.w > 0).astype(np.int64)
        k = self.idx.size
        n = self.w.size
        wsum = float(self.w.sum())
        self.speed_ref = math.sqrt(vehicle.weight_N / (vehicle.thrust_coeff_N_per_rpm2 * max(wsum, 1e-9)))
        self.spin_ref = 20.0
        self.x = np.zeros(N_STATES)
        self.u = np.zeros(n)
        self.f5 = np.zeros(5)
        self.wind = np.zeros(6)
        self.xdot = np.zeros(N_STATES)
        self.res = np.zeros(4)
        self.zt = np.zeros(k + 3)
        self.rp = np.zeros(4)
        self.rm = np.zeros(4)
        self.jac = np.zeros((4, k + 3))
        self._zkey = None

    def _eval(self, z):
        z = np.ascontiguousarray(z, dtype=float)
        key = z.tobytes()
        if key != self._zkey:
            _residual_jac(z, self.idx, self.w, self.P, self.speed_ref, self.spin_ref, self.x, self.u, self.f5,
                          self.wind, self.xdot, self.res, self.zt, self.rp, self.rm, self.jac)
            self._zkey = key
        return self.res, self.jac

    def fun(self, z):
        return self._eval(z)[0].copy()

    def jacobian(self, z):
        return self._eval(z)[1].copy()


# ----------------------------------------------------------------------------------------
# (a), (b): linear problems
# ----------------------------------------------------------------------------------------
def _prepare(vehicle: Vehicle, effectiveness, u_max, geometry):
    n = vehicle.n_rotors
    w = np.ones(n) if effectiveness is None else np.asarray(effectiveness, dtype=float)
    if w.shape != (n,):
        raise ShapeError(f"effectiveness must have shape ({n},), got {w.shape}")
    if not np.all(np.isfinite(w)) or np.any((w < 0) | (w > 1)):
        raise ConfigError(f"effectiveness must lie in [0, 1], got {w.tolist()}", field="effectiveness",
                          value=w.tolist())
    umax = vehicle.rotor_speed_sq_max if u_max is None else float(u_max)
    if not umax > 0:
        raise ConfigError(f"u_max must be > 0 rpm^2, got {umax!r}", field="u_max", value=umax)
    B = effectiveness_matrix(vehicle, geometry)
    return w, umax, B


def level_hover(vehicle: Vehicle, effectiveness=None, u_max: float | None = None,
                geometry: str = "ring") -> LevelHover | None:
    """(a) Level hover holding yaw: B W u = (-m g, 0, 0, 0), 0 <= u <= u_max (``hover_trim``).

    ``u_max`` is Omega_max^2 [rpm^2] (None = the vehicle's limit)."""
    w, umax, B = _prepare(vehicle, effectiveness, u_max, geometry)
    if not np.any(w > 0):
        return None
    ok, u, resid = hover_trim(B, vehicle.weight_N, w, (0, 1, 2, 3), umax)
    if not ok:
        return None
    return LevelHover(np.sqrt(np.maximum(u, 0.0)), (B * w) @ u, resid)


def level_spinning_hover(vehicle: Vehicle, effectiveness=None, u_max: float | None = None,
                         geometry: str = "ring") -> SpinningHover | None:
    """(b) Level hover with yaw free: B_{FLM} W u = (-m g, 0, 0), 0 <= u <= u_max; the yaw moment N
    left over spins the vehicle at r = N / D_r,z (p = q = 0, so no gyroscopic term). Of all such
    trims, the one with the least |N| (two linear programmes: min N and max N). None if no level
    yaw-free trim exists, or if N != 0 and D_r,z = 0 (the spin would grow without bound)."""
    from scipy.optimize import linprog

    w, umax, B = _prepare(vehicle, effectiveness, u_max, geometry)
    h = w > 0
    if not np.any(h):
        return None
    P = plant_params(vehicle, geometry)
    A = (B * w)[:, h]
    uref = vehicle.weight_N / (vehicle.thrust_coeff_N_per_rpm2 * max(float(w.sum()), 1e-9))
    sc = 1.0 / np.maximum(np.abs(A).max(axis=1), 1e-300)
    Aeq = A[:3] * sc[:3, None] * uref
    beq = np.array([-vehicle.weight_N, 0.0, 0.0]) * sc[:3]
    ub = umax / uref if math.isfinite(umax) else None
    best = None
    for sign in (1.0, -1.0):
        res = linprog(sign * A[3] * sc[3] * uref, A_eq=Aeq, b_eq=beq, bounds=[(0.0, ub)] * int(h.sum()),
                      method="highs")
        if res.status != 0:
            return None
        uh = res.x * uref
        u = np.zeros(w.size)
        u[h] = uh
        wr = (B * w) @ u
        if best is None or abs(wr[3]) < abs(best[1][3]):
            best = (u, wr)
    u, wr = best
    resid = float(np.linalg.norm(wr[:3] - np.array([-vehicle.weight_N, 0.0, 0.0])))
    if resid > 1e-6 * vehicle.weight_N:
        return None
    Dz = float(P.Dr[2])
    if Dz <= 0.0:
        if abs(wr[3]) > 1e-9:
            return None
        r = 0.0
    else:
        r = float(wr[3]) / Dz
    return SpinningHover(np.sqrt(np.maximum(u, 0.0)), r, wr, resid)


# ----------------------------------------------------------------------------------------
# (c): relaxed hovers
# ----------------------------------------------------------------------------------------
def steady_body_velocity(vehicle: Vehicle, n, body_rate, F_z: float) -> np.ndarray:
    """Body velocity V_b with V_b-dot = 0 and no climb: the mass centre's small orbit.

    V_b-dot = -omega x V_b - g n + (F_z e_3 - D_t V_b)/m (eq. 1 rows 4-6, D1, gravity = -g n in
    body axes). With the vertical balance F_z n_z = m g the in-plane part solves
    (omega x + D_t/m) V_b = F_z (e_3 - n_z n)/m (exact for isotropic D_t, as in all presets)."""
    n = np.asarray(n, dtype=float)
    om = np.asarray(body_rate, dtype=float)
    m = vehicle.mass_kg
    Dt = np.diag(np.asarray(vehicle.drag_translational_Nspm, dtype=float)) / m
    W = np.array([[0.0, -om[2], om[1]], [om[2], 0.0, -om[0]], [-om[1], om[0], 0.0]])
    e3 = np.array([0.0, 0.0, 1.0])
    rhs = F_z * (e3 - n[2] * n) / m
    M = W + Dt
    # solve in the plane normal to n (least squares keeps V_b . n = 0 when M is singular along n)
    Pn = np.eye(3) - np.outer(n, n)
    A = np.vstack([M @ Pn, n[None, :]])
    b = np.concatenate([rhs, [0.0]])
    return np.linalg.lstsq(A, b, rcond=None)[0]


def _start_points(k: int, rng: np.random.Generator, n_starts: int):
    starts = []
    for alpha in (0.05, 0.3, 0.7, 1.1):
        for beta in np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False):
            for sgn in (1.0, -1.0):
                starts.append((alpha, beta, sgn))
    rng.shuffle(starts)
    return starts[:n_starts]


def relaxed_hovers(vehicle: Vehicle, effectiveness=None, u_max: float | None = None, geometry: str = "ring",
                   n_starts: int = 32, seed: int = 0, speed_min_fraction: float = 0.0,
                   tilt_max_deg: float = TILT_MAX_DEG, first_only: bool = False, maxiter: int = 60,
                   allocation: str = "free") -> tuple[RelaxedHover, ...]:
    """(c) Relaxed hovers (Mueller & D'Andrea, IJRR 2016, Sec. 3), least tilt first.

    Solves   min alpha   s.t.  rate derivatives = 0, vertical specific force = 0 (module docstring),
    over the healthy rotor speeds Omega_i in [Omega_min, Omega_max], the tilt alpha of the primary
    axis n from body up, its azimuth beta and the spin omega_s, by SLSQP from ``n_starts``
    multi-starts (seeded). The residuals come from the plant's ``rotor_forces`` and
    ``rigid_body_derivative``; every returned equilibrium is re-checked by the public
    :func:`~octoftc.plant.dynamics.state_derivative` at the full steady state (orbit velocity
    included) and kept only if max |omega-dot| <= TOL_RATE and |vertical acceleration| <= TOL_ACC.

    Parameters
    ----------
    vehicle : Vehicle
    effectiveness : (n,) array_like in [0, 1], optional (None = all healthy)
    u_max : float, optional
        Omega_max^2 [rpm^2]; None = the vehicle's limit (inf if none).
    speed_min_fraction : float
        Lower bound on each healthy rotor's speed as a fraction of the equal-share hover speed
        sqrt(m g / (b sum w)) (0 = physical bound; a margin keeps every rotor off zero, which a
        controller that needs two-sided authority may ask for).
    first_only : bool
        Stop at the first (least-tilt of the first converged batch) equilibrium.
    allocation : {"free", "pinv"}
        ``"free"``: any rotor speeds (the physical ceiling). ``"pinv"``: only rotor commands
        that the yaw-free pseudo-inverse allocator W B^T (B W^2 B^T)^+ can produce, u = W B_FLM^T
        lambda (lambda in R^3): the operating points such an allocator can hold for a controller that
        demands (F_z, L, M) (the same set for <= 3 healthy rotors). Needs
        ``speed_min_fraction`` > 0.

    Returns
    -------
    tuple of RelaxedHover, sorted by tilt, distinct (spin sign, axis).
    """
    from scipy.optimize import minimize

    w, umax, B = _prepare(vehicle, effectiveness, u_max, geometry)
    if not np.any(w > 0):
        return ()
    pb = _Problem(vehicle, w, geometry)
    k = pb.idx.size
    smax = math.sqrt(umax) / pb.speed_ref if math.isfinite(umax) else 10.0
    smin = float(speed_min_fraction)
    if smin >= smax:
        return ()
    # quick necessary condition: thrust >= weight needs sum b w Omega_max^2 >= m g
    if math.isfinite(umax) and vehicle.thrust_coeff_N_per_rpm2 * float(w.sum()) * umax < vehicle.weight_N * (1 - 1e-9):
        return ()
    amax = math.radians(tilt_max_deg)
    bounds = [(smin, smax)] * k + [(0.0, amax), (-4 * math.pi, 4 * math.pi), (-10.0, 10.0)]
    if allocation not in ("free", "pinv"):
        raise ConfigError(f"allocation must be free or pinv, got {allocation!r}", field="allocation", value=allocation)
    lin = None
    if allocation == "pinv" and k > 3:
        if smin <= 0:
            raise ConfigError("allocation='pinv' needs speed_min_fraction > 0", field="speed_min_fraction",
                              value=smin)
        lin = _PinvMap(pb, B, w, smin, smax)
    rng = np.random.default_rng(seed)
    found: list[RelaxedHover] = []
    for alpha0, beta0, sgn in _start_points(k, rng, n_starts):
        z0 = np.concatenate([np.full(k, max(1.0 / math.sqrt(math.cos(alpha0)), smin)), [alpha0, beta0, sgn]])
        z0[:k] = np.minimum(z0[:k], smax)
        try:
            if lin is None:
                sol = minimize(lambda z: z[k], z0, jac=lambda z: np.eye(k + 3)[k], method="SLSQP", bounds=bounds,
                               constraints=[{"type": "eq", "fun": pb.fun, "jac": pb.jacobian}],
                               options={"maxiter": maxiter, "ftol": 1e-12})
                z = sol.x
            else:
                y0 = lin.start(z0)
                sol = minimize(lambda y: y[3], y0, jac=lambda y: np.eye(6)[3], method="SLSQP",
                               bounds=[(None, None)] * 3 + bounds[k:], constraints=lin.constraints(),
                               options={"maxiter": maxiter, "ftol": 1e-12})
                z = lin.z(sol.x)
        except (ValueError, FloatingPointError):
            continue
        if np.max(np.abs(pb.fun(z))) > 1e-6:
            continue
        if lin is None:
            # Newton polish on the residual (minimum-norm steps), keeps the bounds
            z = _polish(pb, z, bounds)
        hov = _make_relaxed(vehicle, w, geometry, pb, z)
        if hov is None:
            continue
        if not any(_same(hov, h) for h in found):
            found.append(hov)
        if first_only and found:
            break
    found.sort(key=lambda h: (round(h.tilt_rad, 6), -h.spin_radps))
    return tuple(found)


class _PinvMap:
    """Rotor speeds on the pseudo-inverse allocator's range: Omega_i^2 / Omega_ref^2 = (G y)_i with
    G = W B_FLM^T (healthy columns, scaled); y = (lambda (3), alpha, beta, omega_s / ref)."""

    def __init__(self, pb: _Problem, B, w, smin, smax):
        self.pb = pb
        k = pb.idx.size
        G = (w[:, None] * B[:3].T)[pb.idx]
        self.G = G / np.abs(G).max(axis=0, keepdims=True)
        self.k = k
        self.lo = smin**2
        self.hi = smax**2

    def z(self, y):
        q = np.maximum(self.G @ y[:3], 1e-12)
        return np.concatenate([np.sqrt(q), y[3:]])

    def start(self, z0):
        lam = np.linalg.lstsq(self.G, z0[: self.k] ** 2, rcond=None)[0]
        return np.concatenate([lam, z0[self.k:]])

    def constraints(self):
        k = self.k
        G = self.G

        def feq(y):
            return self.pb.fun(self.z(y))

        def jeq(y):
            z = self.z(y)
            J = self.pb.jacobian(z)
            dz = np.zeros((k + 3, 6))
            dz[:k, :3] = G / (2.0 * z[:k, None])
            dz[k:, 3:] = np.eye(3)
            return J @ dz

        def fin(y):
            q = G @ y[:3]
            return np.concatenate([q - self.lo, self.hi - q])

        Jin = np.zeros((2 * k, 6))
        Jin[:k, :3] = G
        Jin[k:, :3] = -G
        return [{"type": "eq", "fun": feq, "jac": jeq}, {"type": "ineq", "fun": fin, "jac": lambda y: Jin}]


def _polish(pb: _Problem, z, bounds, iters: int = 8):
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    for _ in range(iters):
        r, J = pb._eval(z)
        if np.max(np.abs(r)) < 1e-13:
            break
        step = np.linalg.lstsq(J, -r, rcond=None)[0]
        z = np.clip(z + step, lo, hi)
    return z


def _same(a: RelaxedHover, b: RelaxedHover) -> bool:
    return (np.sign(a.spin_radps) == np.sign(b.spin_radps) and abs(a.tilt_rad - b.tilt_rad) < 1e-3
            and np.linalg.norm(a.axis - b.axis) < 1e-3)


#: Largest orbit radius [m] of the mass centre in a relaxed hover. A tilted equilibrium with almost no
#: spin satisfies the rate and vertical balances while its horizontal thrust drives a steady drift
#: (radius a_perp / omega^2 without bound): a numerical neighbour of a level trim, not a hover.
ORBIT_MAX_M = 1.0
#: Least spin [rad/s] of a relaxed hover: below it the equilibrium is the level trim (no tilt, found
#: by the multistart search as a round-off copy of class (a)) or a tilted drift.
SPIN_MIN_RADPS = 1e-6


def _make_relaxed(vehicle: Vehicle, w, geometry, pb: _Problem, z) -> RelaxedHover | None:
    k = pb.idx.size
    speeds = np.zeros(w.size)
    speeds[pb.idx] = z[:k] * pb.speed_ref
    alpha = float(z[k])
    beta = float(z[k + 1]) % (2 * math.pi)
    om_s = float(z[k + 2]) * pb.spin_ref
    n = axis_from_tilt(alpha, beta)
    if alpha < 1e-9:
        n = np.array([0.0, 0.0, -1.0])
    rate = om_s * n
    B = effectiveness_matrix(vehicle, geometry)
    u = speeds**2
    wrench = (B * w) @ u
    V = steady_body_velocity(vehicle, n, rate, float(wrench[0]))
    x = equilibrium_state(n, rate, V)
    umax = vehicle.rotor_speed_sq_max
    if np.any(u > umax):  # rounding at the upper bound
        u = np.minimum(u, umax)
    xd = state_derivative(x, u, vehicle, effectiveness=w, geometry=geometry)
    res_rate = float(np.max(np.abs(xd[6:9])))
    res_vb = float(np.max(np.abs(xd[3:6])))
    # vertical (world) velocity is x-dot[11]; vertical acceleration = -n . V_b-dot (omega x V_b is normal to n)
    res_acc = float(abs(np.dot(n, xd[3:6])))
    if res_rate > TOL_RATE or res_acc > TOL_ACC or res_vb > 1e-4 or abs(xd[11]) > 1e-6:
        return None
    a_perp = float(np.linalg.norm(wrench[0] * (np.array([0, 0, 1.0]) - n[2] * n))) / vehicle.mass_kg
    if abs(om_s) < SPIN_MIN_RADPS:  # no spin: the level trim itself (class a) or a drift, not a relaxed hover
        return None
    radius = a_perp / om_s**2
    if not radius <= ORBIT_MAX_M:  # a steady drift (tilted, barely spinning), not a hover in place
        return None
    return RelaxedHover(n, om_s, alpha, speeds, rate, V, radius, wrench, res_rate, res_acc)


# ----------------------------------------------------------------------------------------
# everything at once
# ----------------------------------------------------------------------------------------
#: Least roll/pitch margin [N m] of a level trim of class (a) (``moment_margins``); below it the
#: trim lies on the boundary of the attainable moments (the linear programmes give 0 to ~1e-12).
LEVEL_MARGIN_MIN_NM = 1e-6


def analyse_hover(vehicle: Vehicle, effectiveness=None, u_max: float | None = None, geometry: str = "ring",
                  relaxed: str = "always", n_starts: int = 32, seed: int = 0) -> HoverAnalysis:
    """Classify one effectiveness vector: (a) level, (b) level-spinning, (c) relaxed, or none.

    relaxed : {"always", "if-needed", "never"}
        Search relaxed hovers always (the trim command), only when (a) and (b) do not exist
        (the classification), or never.
    """
    if relaxed not in ("always", "if-needed", "never"):
        raise ConfigError(f"relaxed must be always, if-needed or never, got {relaxed!r}", field="relaxed",
                          value=relaxed)
    w, umax, B = _prepare(vehicle, effectiveness, u_max, geometry)
    lev = level_hover(vehicle, w, umax, geometry)
    lev_nm, margin = None, math.nan
    if lev is not None:
        # A level trim on the boundary of the attainable (F_z, L, M) set cannot be held without
        # spinning: no rotor command moves the roll/pitch moment away from it in some direction
        # (e.g. a hexarotor with two adjacent rotors lost). Class (a) needs a positive margin.
        margin = moment_margins(B, w, vehicle.weight_N, umax)[0]
        if margin <= LEVEL_MARGIN_MIN_NM:
            lev_nm, lev = lev, None
    spn = None if lev is not None and relaxed == "if-needed" else level_spinning_hover(vehicle, w, umax, geometry)
    if (lev is not None or lev_nm is not None) and spn is not None and abs(spn.yaw_rate_radps) < 1e-9:
        spn = None  # the least-spin yaw-free trim is the level one (held or, without margin, not)
    rel: tuple[RelaxedHover, ...] = ()
    if relaxed == "always" or (relaxed == "if-needed" and lev is None and spn is None):
        rel = relaxed_hovers(vehicle, w, umax, geometry, n_starts=n_starts, seed=seed)
    return HoverAnalysis(vehicle.name, w, umax, lev, spn, rel, lev_nm, margin)


def holds_level(vehicle: Vehicle, effectiveness=None, u_max: float | None = None, geometry: str = "ring") -> bool:
    """Whether set ``effectiveness`` (n,) has a level hover that can be held: class (a), a level
    trim with a positive roll/pitch margin, or class (b), a level yaw-free trim that spins
    (:func:`analyse_hover` without the relaxed search). Where it has none, its hovers are relaxed
    ones, which a level start cannot reach (:func:`spin_up_tilt`): ``initial.state = "auto"`` then
    starts in the relaxed hover, and the primary-axis design has no spin-up schedule. A level
    yaw-free trim without margin and without spin (a hexarotor with two adjacent rotors lost, or
    an opposite pair whose yaw moments cancel) is not held. ``u_max`` [rpm^2] as in
    :func:`analyse_hover`. Memoised per process: a run's start, its design and its schedule ask
    it of the same set (and a sweep of every seed of it)."""
    w = np.ones(vehicle.n_rotors) if effectiveness is None else np.asarray(effectiveness, dtype=float)
    return _holds_level(vehicle, tuple(w.tolist()), None if u_max is None else float(u_max), geometry)


@lru_cache(maxsize=512)
def _holds_level(vehicle: Vehicle, w: tuple, u_max: float | None, geometry: str) -> bool:
    a = analyse_hover(vehicle, np.array(w), u_max, geometry, relaxed="never")
    return a.level is not None or a.spinning is not None


# ----------------------------------------------------------------------------------------
# spin-up from a level start (why the relaxed sets need a spinning launch)
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SpinUpBound:
    """How far a set tips while it spins up from rest (:func:`spin_up_tilt`).

    ratio : rho, the least lateral angular acceleration along the separating direction per unit
        yaw angular acceleration, over every rotor command u >= 0 [rad/rad]; 0 when a command
        with no lateral moment along some direction exists (the level classes)
    direction : (2,) the body direction d of (p-dot, q-dot) that attains it
    coupling : c = max(|I_zz - I_yy| / I_xx, |I_zz - I_xx| / I_yy), the gyroscopic coefficient
        the estimate neglects
    """

    ratio: float
    direction: np.ndarray
    coupling: float
    yaw_sign: float = 0.0  # s, the sign of the yaw acceleration that attains rho (+1 or -1; 0: no rotor)

    def yaw_at_tilt_deg(self, tilt_deg: float) -> float:
        """The yaw angle turned from rest when the tilt along d reaches ``tilt_deg`` [deg]
        (tilt / rho; inf for rho = 0)."""
        return math.inf if self.ratio <= 0 else tilt_deg / self.ratio

    def neglected_at_tilt(self, tilt_deg: float) -> float:
        """The neglected gyroscopic term over the kept one when the tilt reaches ``tilt_deg``, at
        a constant yaw acceleration from rest (r^2 = 2 r-dot psi, q ~ rho r): 2 c psi."""
        return 2.0 * self.coupling * math.radians(self.yaw_at_tilt_deg(tilt_deg))


def spin_up_tilt(vehicle: Vehicle, effectiveness=None, geometry: str = "ring", n_directions: int = 3600) -> SpinUpBound:
    """The tilt a set must accept to spin up from a level start, from the rigid body (eq. 1-4).

    With a_i = (L_i / I_xx, M_i / I_yy) and n_i = N_i / I_zz the angular accelerations of rotor
    i's column of B W (per rpm^2) and u >= 0 the commands, a set whose thrust centre lies outside
    the healthy rotors' hull (class ``relaxed``) has a body direction d with d . a_i > 0 for every
    healthy rotor. For such d and a yaw of sign s, the least of d . A u over u >= 0 with s n . u = 1
    is the vertex value min over {i : s n_i > 0} of (d . a_i) / (s n_i), so

        rho_s = max over d of  min_{i: s n_i > 0} (d . a_i) / (s n_i),     rho = min over s of rho_s

    (the controller picks the yaw direction), and d . (p-dot, q-dot) >= rho_s s r-dot_thrust at
    every instant of a spin-up in direction s, whatever the controller does.
    Neglecting the gyroscopic coupling (I_yy - I_zz) q r, ... (which is what stabilises the
    hover once the spin is there) and with the yaw damping only slowing the spin, the tilt along
    d from rest is at least rho times the yaw angle turned: the tilt bound is reached after
    :meth:`SpinUpBound.yaw_at_tilt_deg`. The estimate is not a proof: it holds while the
    neglected term (:meth:`SpinUpBound.neglected_at_tilt`) is small; docs/spinning.md lists both.

    ``n_directions`` directions of d are tried on the unit circle (the bound is that maximum).
    """
    w, _, B = _prepare(vehicle, effectiveness, None, geometry)
    Ixx, Iyy, Izz = (float(v) for v in vehicle.inertia_kgm2)
    on = w > 0
    c = max(abs(Izz - Iyy) / Ixx, abs(Izz - Ixx) / Iyy)
    if not np.any(on):
        return SpinUpBound(0.0, np.zeros(2), c)
    a = np.stack([B[1] * w / Ixx, B[2] * w / Iyy])[:, on]  # (2, k) rad/s^2 per rpm^2
    nz = (B[3] * w / Izz)[on]
    beta = np.linspace(0.0, 2 * math.pi, n_directions, endpoint=False)
    D = np.stack([np.cos(beta), np.sin(beta)], axis=1)  # (m, 2)
    da = D @ a  # (m, k)
    sep = np.all(da > 0, axis=1)  # d separates every healthy rotor's lateral acceleration from 0
    best, arg, sign = math.inf, np.zeros(2), 0.0
    for s in (1.0, -1.0):  # the controller picks the yaw direction that tips it least
        sel = s * nz > 0
        if not np.any(sel):
            continue  # no rotor yaws this way
        if not np.any(sep):
            rho_s, d_s = 0.0, np.zeros(2)
        else:
            rho = np.where(sep, np.min(da[:, sel] / (s * nz[sel]), axis=1), -np.inf)
            j = int(np.argmax(rho))
            rho_s, d_s = float(rho[j]), D[j].copy()
        if rho_s < best:
            best, arg, sign = rho_s, d_s, s
    return SpinUpBound(best, arg, c, sign)
