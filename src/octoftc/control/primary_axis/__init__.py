"""Primary-axis (reduced-attitude) controller for flight with yaw given up (controller kind
``primary-axis``; Mueller & D'Andrea, ICRA 2014 / IJRR 2016). Design: :mod:`.design`; docs/spinning.md.

Controller contract (:mod:`octoftc.sim.contracts`): ``Config``, ``Params``, ``State``,
``build(config, vehicle, dt, B)``, ``init_state(params)`` and
``step(params, state, t, dt, meas, ref, report, out)``.

Per step:

1. position loop (PID in NED):  a = a_d + K_p (p_d - p) + K_d (v_d - v) + K_i int (p_d - p),
   horizontal part limited to g tan(tilt_cmd_max); v = R^T (V_b - sigma V_b,bar) without the
   equilibrium's orbit velocity V_b,bar (constant in body axes, a circle of a few mm at the spin
   rate in the world);
2. desired primary axis (world, up):  n_des = f / |f| with the specific force f = a - g e_3;
   in body axes nu = R n_des;
3. reduced attitude LQR:  (L, M) = (L_bar, M_bar) - E K s,  s = (p - p_bar, q - q_bar,
   nu_x - n_x, nu_y - n_y);
4. thrust from n_z:  the thrust's component along n_des carries m |f|:  F_z = m |f| / nu_z
   (nu_z < 0), limited by nu_z <= -cos(axis_error_max) ;
5. out.wrench = (F_z, L, M, 0): **yaw is free**. The allocator must map (F_z, L, M) only: in the
   loop, the joint allocator in no-yaw / roll-only mode (weighted pseudo-inverse of the healthy
   columns); a full-rank set reaches no-yaw mode with ``modes.select = "trim"``, and with
   ``rotors = "trim"`` the ``trim-subset`` allocator maps over the same subset; ``out.priority`` =
   (1, 1, 1, 0).

out.att_d = (phi_d, theta_d, psi_d): the attitude nearest the measured one that points the operating
point's primary axis (body) along n_des (:func:`desired_attitude`; for the log only); out.diag =
(nu_x - n_x, nu_y - n_y, e_x, e_y, e_z) (axis error, position error [m]).

The design is for one fault set (``Config.effectiveness``, or ``build_for(..., w)``, which the
engine calls with the set the run's FDI will report): the equilibrium and the gain depend on it.
The report is not read by the kernel. No design for the set: :class:`octoftc.errors.DesignError`.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from ...plant.dynamics import dcm_body_from_earth
from ..._numba import inline_kernel, kernel
from ...errors import ConfigError, DesignError
from ...plant.vehicle import Vehicle
from ...scenarios.stage_config import StageConfig
from .design import PrimaryAxisDesign, primary_axis_lqr

KIND = "primary-axis"

#: out.diag[0:2] = nu - n (axis error), out.diag[2:5] = p_d - p (their maxima: the metrics
#: inner_s_max, outer_s_max).
DIAG_NAMES = (("axis error", ""), ("per-axis position error", "m"))


#: Fault set the conformance suite (tests/sim/test_conformance.py) hovers this kind on: it is for
#: yaw-free flight and cannot hold a healthy octorotor's yaw (Case 5's opposite pair of storm8).
CONFORMANCE_SET = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)


class Config(StageConfig):
    """Parameters of the primary-axis controller (``[controller]`` table, kind ``primary-axis``)."""

    kind: Literal["primary-axis"] = "primary-axis"
    effectiveness: list[float] | None = Field(None, description="fault set the design is for (w_i in [0, 1]); "
                                              "None = the set the run's FDI will report (the oracle's final "
                                              "report, or the scenario's faults)")
    q_rate: float = Field(1.0, gt=0, description="LQR weight on the p, q deviations [1/(rad/s)^2]")
    q_axis: float = Field(400.0, gt=0, description="LQR weight on the axis error nu_x, nu_y [-]")
    r_moment: float = Field(25.0, gt=0, description="LQR weight on the moment input [1/(N m)^2]")
    schedule_points: int = Field(5, ge=2, le=32, description="LQR designs on the spin-up schedule, "
                                 "sigma = r / r_bar in [0, 1]")
    speed_min_fraction: float = Field(0.15, ge=0, lt=1,
                                      description="equilibrium: every healthy rotor >= this x equal-share speed")
    relaxed_speed_min_fraction: float = Field(
        0.5, ge=0, lt=1, description="speed_min_fraction for a design about the relaxed hover alone (schedule "
        "'hover'): the whole flight runs about this operating point, so its weakest rotor needs more room")
    thrust_headroom: float = Field(
        0.05, ge=0, lt=1, description="with a rotor speed limit: the operating point's rotors each keep this "
        "fraction of their largest thrust in reserve (Omega_i^2 <= (1 - this) Omega_max^2), so that the LQR can "
        "push every way; a set whose hovers all lie closer to the limit keeps the largest reserve it has "
        "(with_thrust_headroom)")
    position_scale: float | Literal["auto"] = Field(
        "auto", description="the position loop's gains frequency-scaled by s (K_p s^2, K_d s, K_i s^3: every outer "
        "pole times s); 'auto': the engine picks the first s of 1, 0.71, 0.5, 0.35, 0.25 for which the coupled "
        "loop about the hover is stable (octoftc.sim.coupled; build_for alone takes 'auto' as 1)")
    pos_kp: float = Field(4.0, ge=0, description="position P gain [1/s^2]")

    @field_validator("position_scale", mode="before")
    @classmethod
    def _scale(cls, v):
        if v == "auto" and isinstance(v, str):
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0.0 < float(v) <= 1.0):
            raise ValueError(f"must be 'auto' or a number in (0, 1] (got {v!r})")
        return float(v)
    pos_kd: float = Field(3.6, ge=0, description="position D gain [1/s]")
    pos_ki: float = Field(0.5, ge=0, description="position I gain [1/s^3]")
    int_max_m_s: float = Field(2.0, gt=0, description="clamp of each position integral [m s]")
    tilt_cmd_max_deg: float = Field(30.0, gt=0, lt=80, description="largest tilt of n_des from vertical [deg]")
    axis_error_max_deg: float = Field(60.0, gt=0, lt=85, description="nu_z <= -cos(this) in the thrust [deg]")
    yaw_state: bool = Field(True, description="design on (p, q, nu_x, nu_y, r) with the inputs through the "
                            "allocator (the yaw coupling of the rotor-speed changes) instead of M&D's 4 states")
    q_yaw: float = Field(0.01, ge=0, description="LQR weight on the yaw-rate deviation (yaw_state) [1/(rad/s)^2]")
    schedule: Literal["auto", "spin-up", "hover"] = Field(
        "auto", description="'spin-up': gains, operating point and trim moments scheduled on sigma = r / r_bar "
        "from the level yaw-free trim (sigma = 0) to the relaxed hover (sigma = 1); 'hover': one design about "
        "the relaxed hover, sigma = 1 always (r is regulated to r_bar); 'auto': spin-up where a level yaw-free "
        "trim exists, else hover (a relaxed set has no sigma = 0 operating point)")
    rotors: Literal["all", "trim"] = Field("all", description="'all': allocate over every healthy rotor; 'trim': "
                                           "only over those that run in the least-|N| level yaw-free trim "
                                           "(Params.w_alloc; the allocator must use it)")
    q_climb: float = Field(4.0, gt=0, description="single-rotor design: LQR weight on the climb-rate error "
                           "[1/(m/s)^2]")
    q_height: float = Field(4.0, gt=0, description="single-rotor design: LQR weight on the height error [1/m^2]")
    q_height_int: float = Field(1.0, gt=0, description="single-rotor design: LQR weight on the height error's "
                                "integral [1/(m s)^2]")
    r_thrust: float = Field(0.04, gt=0, description="single-rotor design: LQR weight on the thrust input "
                            "[1/N^2]")


class Params(NamedTuple):
    """A table of designs, one slot per fault set (leading axis S of every per-set field).

    ``fixed`` >= 0: the kernel flies that slot always (a design named for one set: ``build_for``,
    ``controller.effectiveness``; S = 1). ``fixed`` = -1: it flies the slot of the reported set,
    ``report.design[0]`` (the healthy-set index the loop's reconfiguration stage writes; S = 2^n),
    filled in flight by :func:`install_set` from the design table (:mod:`octoftc.sim.design_table`).
    """

    mass: float  # kg
    g: float  # m/s^2
    int_max: float
    a_h_max: float  # m/s^2
    nu_z_max: float  # -cos(axis_error_max)
    fixed: int  # the slot flown always (>= 0), or -1: the reported set's slot
    ready: np.ndarray  # (S,) int64: 1 = designed, -1 = no design exists for the set, 0 = not yet installed
    K: np.ndarray  # (S, G, 2, 5) gains on the schedule, state (p, q, nu_x, nu_y, r) (zero row/col unused)
    E: np.ndarray  # (S, G, 2, 2) (L, M) per input at each schedule point (zero column when only one)
    s_bar: np.ndarray  # (S, G, 5) (p_bar, q_bar, n_x, n_y, r_bar) on the schedule; row G-1 = the relaxed hover
    LM_bar: np.ndarray  # (S, G, 2) trim moments [N m]
    r_bar: np.ndarray  # (S,) equilibrium yaw rate [rad/s]; schedule variable sigma = clip(r / r_bar, 0, 1)
    vb_bar: np.ndarray  # (S, 3) the equilibrium's orbit velocity in body axes [m/s] (removed, x sigma)
    kp: np.ndarray  # (S,) position gains after the set's position scale [1/s^2]
    kd: np.ndarray  # (S,) [1/s]
    ki: np.ndarray  # (S,) [1/s^3]
    w_design: np.ndarray  # (S, n) the fault set of the design
    w_alloc: np.ndarray  # (S, n) the effectiveness the allocator must use (= w_design unless rotors = "trim")
    spin_up: np.ndarray  # (S,) bool: sigma = clip(r / r_bar, 0, 1) (the spin-up schedule); else sigma = 1
    single: np.ndarray  # (S,) bool: the single-rotor design (thrust input, Kt, col; K, E, thrust from n_z unused)
    Kt: np.ndarray  # (S, 8) single-rotor gain on (p, q, nu_x, nu_y, r, w_up, h_up, int h_up) [N per unit]
    col: np.ndarray  # (S, 3) single-rotor (F_z, L, M) per N of F_z [-, m, m]
    Fz_bar: np.ndarray  # (S,) single-rotor hover thrust [N] (< 0: up)
    scale: np.ndarray  # (S,) the position scale of the slot's gains (recorded; already in kp, kd, ki)


#: The per-set fields of :class:`Params` (leading axis S), in :func:`set_design`'s dict.
SET_FIELDS = ("K", "E", "s_bar", "LM_bar", "r_bar", "vb_bar", "kp", "kd", "ki", "w_design", "w_alloc", "spin_up",
              "single", "Kt", "col", "Fz_bar", "scale")


class State(NamedTuple):
    xi: np.ndarray  # (3,) position integral [m s]
    e: np.ndarray  # (5,) scratch: reduced-attitude error (p, q, nu_x, nu_y, r)
    nd: np.ndarray  # (3,) scratch: n_des (world)
    R: np.ndarray  # (3, 3) scratch: DCM of the measured attitude (body <- earth)


def build_for(config: Config, vehicle: Vehicle, dt: float, B, effectiveness) -> Params:
    """Params of one design, named for fault set ``effectiveness`` (n,) (``config.effectiveness``,
    when given, takes precedence): a table of one slot, flown whatever the report says. A
    study of a known set (docs/spinning.md); in-flight designs come from :func:`set_design`.
    ``position_scale = "auto"`` is taken as 1 here (the engine resolves it first).
    DesignError if the set has no relaxed hover."""
    w_true = design_set(config, vehicle, effectiveness)
    ps = 1.0 if config.position_scale == "auto" else float(config.position_scale)
    return _table(config, vehicle, [design_slot(config, vehicle, w_true, ps)], fixed=0)


def design_slot(config: Config, vehicle: Vehicle, w_true, position_scale: float) -> dict:
    """The per-set fields (:data:`SET_FIELDS`) of the design for fault set ``w_true`` (n,): the
    relaxed hover and LQR of :mod:`.design` on the spin schedule, position gains at
    ``position_scale``. DesignError if the set has no relaxed hover."""
    from ...plant.geometry import effectiveness_matrix
    from .design import lqr_about, moment_directions, spin_schedule

    w_true = np.asarray(w_true, dtype=float)
    w = rotor_subset(config, vehicle, w_true)
    Bm = effectiveness_matrix(vehicle)
    spin_up = scheduled_spin_up(config, vehicle, w)
    des = design(config, vehicle, w, spin_up)
    h = des.hover
    single = des.col is not None
    spin_up = spin_up and not single
    G = config.schedule_points
    sig = np.linspace(0.0, 1.0, G) if spin_up else np.ones(G)
    pts = spin_schedule(vehicle, w, h, sig)
    K = np.zeros((G, 2, 5))
    E = np.zeros((G, 2, 2))
    sb = np.zeros((G, 5))
    LM = np.zeros((G, 2))
    qd = [config.q_rate, config.q_rate, config.q_axis, config.q_axis] + ([config.q_yaw] if config.yaw_state else [])
    Q = np.diag(qd)
    ns = len(qd)
    share = math.sqrt(vehicle.weight_N / (vehicle.thrust_coeff_N_per_rpm2 * max(float(w.sum()), 1e-9)))
    Kprev, Eprev = (np.zeros((1, ns)), np.zeros((2, 1))) if single else (des.K, des.E)
    for j in range(G - 1, -1, -1):  # from the equilibrium down to sigma = 0
        pt = pts[j]
        sb[j] = (pt.body_rate[0], pt.body_rate[1], pt.axis[0], pt.axis[1], pt.body_rate[2])
        LM[j] = pt.wrench[1:3]
        if j < G - 1 and spin_up:
            # the inputs of this point: rotors whose quasi-trim speed leaves two-sided authority
            active = pt.rotor_speed_rpm >= 0.5 * config.speed_min_fraction * share
            Ej = moment_directions(Bm, w * active)
            if Ej.shape[1] == 0:
                Ej = des.E
            try:
                dj = lqr_about(vehicle, w, pt, Q, config.r_moment * np.eye(Ej.shape[1]), E=Ej,
                               yaw=config.yaw_state)
                Kprev, Eprev = dj.K, Ej
            except DesignError:
                pass  # not stabilisable (a pair at rest): keep the next point's gain
        m = Kprev.shape[0]
        K[j, :m, :ns] = Kprev
        E[j, :, :m] = Eprev
    ps = float(position_scale)
    return {"K": K, "E": E, "s_bar": sb, "LM_bar": LM, "r_bar": float(h.body_rate[2]),
            "vb_bar": np.asarray(h.body_velocity, dtype=float).copy(),
            "kp": float(config.pos_kp * ps ** 2), "kd": float(config.pos_kd * ps), "ki": float(config.pos_ki * ps ** 3),
            "w_design": w_true.copy(), "w_alloc": w.copy(), "spin_up": bool(spin_up), "single": bool(single),
            "Kt": des.K[0].copy() if single else np.zeros(8), "col": des.col.copy() if single else np.zeros(3),
            "Fz_bar": float(h.wrench[0]) if single else 0.0, "scale": ps}


def _table(config: Config, vehicle: Vehicle, slots: list, fixed: int, size: int | None = None) -> Params:
    """A Params table of ``size`` slots (default: len(slots)), slot j filled from ``slots[j]`` (a
    :func:`design_slot` dict, ready) where given; the rest empty (ready 0)."""
    n = vehicle.n_rotors
    G = config.schedule_points
    S = len(slots) if size is None else size
    z = np.zeros
    shapes = {"K": (G, 2, 5), "E": (G, 2, 2), "s_bar": (G, 5), "LM_bar": (G, 2), "r_bar": (), "vb_bar": (3,),
              "kp": (), "kd": (), "ki": (), "w_design": (n,), "w_alloc": (n,), "spin_up": (), "single": (),
              "Kt": (8,), "col": (3,), "Fz_bar": (), "scale": ()}
    arr = {f: z((S, *shapes[f]), dtype=np.bool_ if f in ("spin_up", "single") else float) for f in SET_FIELDS}
    ready = z(S, np.int64)
    for j, d in enumerate(slots):
        for f in SET_FIELDS:
            arr[f][j] = d[f]
        ready[j] = 1
    return Params(mass=float(vehicle.mass_kg), g=float(vehicle.gravity_mps2), int_max=float(config.int_max_m_s),
                  a_h_max=float(vehicle.gravity_mps2 * math.tan(math.radians(config.tilt_cmd_max_deg))),
                  nu_z_max=-math.cos(math.radians(config.axis_error_max_deg)), fixed=int(fixed), ready=ready, **arr)


def in_flight_table(config: Config, vehicle: Vehicle) -> Params:
    """Params with one empty slot per healthy-set index (2^n, :func:`octoftc.sim.design_table.set_index`),
    flown from the reported set's slot (``fixed`` = -1); the slots are filled in flight by
    :func:`install_set` as sets are reported."""
    return _table(config, vehicle, [], fixed=-1, size=2 ** vehicle.n_rotors)


def set_design(config: Config, ctx, w) -> dict | None:
    """Hook of the design table (:mod:`octoftc.sim.design_table`): the design for reported set ``w``
    (n,) as arrays (:func:`design_slot`), or None when the set has no relaxed hover. With
    ``position_scale = "auto"`` the scale is the first whose coupled loop is stable
    (``ctx.position_scale``, :func:`octoftc.sim.coupled.choose_position_scale`)."""
    cfg = config.model_copy(update={"effectiveness": None})
    try:
        slot = design_slot(cfg, ctx.vehicle, w, 1.0)
    except DesignError:
        return None
    if config.position_scale == "auto":
        scale = ctx.position_scale(cfg, w)
        if scale != 1.0:
            slot = design_slot(cfg, ctx.vehicle, w, scale)
    elif float(config.position_scale) != 1.0:
        slot = design_slot(cfg, ctx.vehicle, w, float(config.position_scale))
    return slot


def install_set(params: Params, s: int, data: dict | None) -> None:
    """Write the design ``data`` (:func:`set_design`; None: no design) into slot ``s`` of an in-flight
    table (in place: the compiled loop reads the same arrays)."""
    if data is None:
        params.ready[s] = -1
        return
    for f in SET_FIELDS:
        getattr(params, f)[s] = data[f]
    params.ready[s] = 1


def scheduled_spin_up(config: Config, vehicle: Vehicle, w) -> bool:
    """Whether :func:`build_for` schedules on the spin (``config.schedule``; ``"auto"``: where the
    set ``w`` (n,) has a level hover that can be held with yaw free,
    :func:`octoftc.plant.equilibria.holds_level`: a level trim with roll/pitch margin, or a level
    yaw-free trim that spins). A ``relaxed`` set has none, so the spin-up schedule would
    interpolate towards an operating point that cannot be held; below r_bar it would also move the
    yaw set point with r (e_r = 0), which leaves a decaying spin unopposed. Its design is then the
    hover's alone."""
    if config.schedule != "auto":
        return config.schedule == "spin-up"
    from ...plant.equilibria import holds_level

    return bool(holds_level(vehicle, np.asarray(w, dtype=float)))


def rotor_subset(config: Config, vehicle: Vehicle, w) -> np.ndarray:
    """The effectiveness the design and the allocator use: ``w`` itself, or with ``rotors = "trim"``
    only the rotors that run (> 1 rpm) in the least-|N| level yaw-free trim (if no yaw-holding
    level hover exists, a level yaw-free trim does and it leaves at least two rotors):
    :func:`octoftc.allocation.trim_subset.subset_mask`, the allocator kind ``trim-subset``'s rule."""
    w = np.asarray(w, dtype=float)
    if config.rotors == "all":
        return w
    from ...allocation.trim_subset import subset_mask

    return w * subset_mask(vehicle, w)  # the same rule as the trim-subset allocator


def design(config: Config, vehicle: Vehicle, effectiveness, spin_up: bool | None = None) -> PrimaryAxisDesign:
    """The LQR about the operating point for set ``effectiveness`` (n,): rotor margin
    ``config.speed_min_fraction`` with the spin-up schedule, ``config.relaxed_speed_min_fraction``
    without it (``spin_up``; default :func:`scheduled_spin_up`); rotor thrusts at most
    ``1 - config.thrust_headroom`` of the vehicle's limit, if it has one (the engine passes the
    run's, :func:`octoftc.sim.engine.design_vehicle`), or the largest reserve the set allows
    (:func:`with_thrust_headroom`): a least-tilt hover otherwise sits on the limit, where the LQR
    cannot raise that rotor (docs/spinning.md, "With a rotor limit")."""
    w = np.asarray(effectiveness, dtype=float)
    if spin_up is None:
        spin_up = scheduled_spin_up(config, vehicle, w)
    # the position loop's scale does not enter the design: one search serves every scale tried
    return _design(config.model_dump_json(exclude={"position_scale"}), vehicle, tuple(w.tolist()), bool(spin_up))


@lru_cache(maxsize=32)
def _design(config_json: str, vehicle: Vehicle, w: tuple, spin_up: bool) -> PrimaryAxisDesign:
    """:func:`design`, memoised: a run's start (:func:`operating_point`) and its controller
    (:func:`build_for`) need the same design, whose relaxed-hover search takes seconds. The result
    is shared between callers, which only read it."""
    from .design import thrust_input_lqr

    config = Config.model_validate_json(config_json)
    w = np.asarray(w, dtype=float)
    n_in = _n_inputs(vehicle, w)
    frac = config.speed_min_fraction if spin_up else config.relaxed_speed_min_fraction
    c = config
    if n_in == 0 and np.count_nonzero(w > 0) == 1:  # one rotor: its thrust is the only input
        Q = np.diag([c.q_rate, c.q_rate, c.q_axis, c.q_axis, c.q_yaw, c.q_climb, c.q_height, c.q_height_int])

        def solve(u_max):
            return thrust_input_lqr(vehicle, w, Q=Q, R=[[c.r_thrust]], speed_min_fraction=c.relaxed_speed_min_fraction,
                                    u_max=u_max)
    else:
        qd = [c.q_rate, c.q_rate, c.q_axis, c.q_axis] + ([c.q_yaw] if c.yaw_state else [])
        R = c.r_moment * np.eye(2 if n_in == 2 else 1)

        def solve(u_max):
            return primary_axis_lqr(vehicle, w, Q=np.diag(qd), R=R, speed_min_fraction=frac, u_max=u_max,
                                    yaw=c.yaw_state)
    u_lim = vehicle.rotor_speed_sq_max
    if not math.isfinite(u_lim):
        return solve(None)
    return with_thrust_headroom(solve, u_lim, c.thrust_headroom)


#: Halvings of the thrust-headroom interval when the full headroom leaves no hover (resolution
#: thrust_headroom / 2^4: 0.3 % of the largest thrust at the default 5 %).
HEADROOM_BISECTIONS = 4


def with_thrust_headroom(solve, u_lim: float, headroom: float):
    """``solve(u_max)`` (a design about the least-tilt hover with every Omega_i^2 <= u_max [rpm^2])
    at ``u_max = (1 - h) u_lim`` for the largest reserve h <= ``headroom`` that leaves a hover: h =
    ``headroom`` if it can, else the largest h found by :data:`HEADROOM_BISECTIONS` halvings of
    [0, headroom]. A least-tilt hover under a binding limit runs a rotor *at* the limit, where the
    LQR cannot raise it (storm8 {1, 2} at 10 000 rpm falls within 4 s in still air); a set whose
    hovers all lie that close to the limit keeps what reserve there is. DesignError if no hover
    exists within the limit itself."""
    try:
        return solve((1.0 - headroom) * u_lim)
    except DesignError:
        if headroom == 0.0:
            raise
    best = solve(u_lim)  # DesignError: none within the limit either
    lo, hi = 0.0, headroom
    for _ in range(HEADROOM_BISECTIONS):
        mid = 0.5 * (lo + hi)
        try:
            best, lo = solve((1.0 - mid) * u_lim), mid
        except DesignError:
            hi = mid
    return best


def operating_point(config: Config, vehicle: Vehicle, effectiveness):
    """The relaxed hover (:class:`~octoftc.plant.equilibria.RelaxedHover`) that :func:`build_for`
    linearises about for set ``effectiveness`` (n,) (``config.effectiveness`` takes precedence):
    where a run with ``initial.state = "relaxed-hover"`` starts. Raises DesignError if none."""
    w = rotor_subset(config, vehicle, design_set(config, vehicle, effectiveness))
    return design(config, vehicle, w).hover


def design_set(config: Config, vehicle: Vehicle, effectiveness) -> np.ndarray:
    """The fault set (n,) the design is for: ``config.effectiveness`` when given, else
    ``effectiveness`` (the set the run's FDI will report); ConfigError if it is not n values in [0, 1]."""
    if config.effectiveness is not None:
        effectiveness = config.effectiveness
    return _check_set(np.asarray(effectiveness, dtype=float), vehicle)


def _n_inputs(vehicle: Vehicle, w) -> int:
    from ...plant.geometry import effectiveness_matrix
    from .design import moment_directions

    return moment_directions(effectiveness_matrix(vehicle), w).shape[1]


def build(config: Config, vehicle: Vehicle, dt: float, B) -> Params:
    """Contract entry point: the design named by ``config.effectiveness`` (a study of a known set),
    else a table filled in flight from the reported sets (:func:`in_flight_table`)."""
    if config.effectiveness is None:
        return in_flight_table(config, vehicle)
    return build_for(config, vehicle, dt, B, config.effectiveness)


#: Hook: the kind designs per reported set (the engine fills :func:`install_set` from
#: :func:`set_design` through the design table) when its Params follow the report.
def follows_report(params: Params) -> bool:
    return params.fixed < 0


#: Hook: a reported set without a design ends the run (status NO_DESIGN): this kind has no other
#: controller to fly it with.
NEEDS_DESIGN = True


def resolve(config: Config, position_scale) -> Config:
    """Hook, before the flight: a design named for one set (``effectiveness``) with
    ``position_scale = "auto"`` gets the number ``position_scale(config, w)`` chooses (recorded in the
    resolved scenario). In-flight designs keep "auto": each set's scale is chosen with its design."""
    if config.effectiveness is None or config.position_scale != "auto":
        return config
    return config.model_copy(update={"position_scale": float(position_scale(config, config.effectiveness))})


def hover_config(config: Config) -> Config:
    """Hook: the Config whose operating point a relaxed-hover start uses."""
    return config


def named_sets(config: Config) -> list:
    """Hook: the fields of ``config`` that name a fault set before the flight."""
    return ["controller.effectiveness"] if config.effectiveness is not None else []


def _check_set(w: np.ndarray, vehicle: Vehicle) -> np.ndarray:
    if w.shape != (vehicle.n_rotors,) or np.any(~np.isfinite(w) | (w < 0) | (w > 1)):
        raise ConfigError(f"field 'controller.effectiveness' = {w.tolist()!r}: must list {vehicle.n_rotors} values "
                          "in [0, 1] (one per rotor)", field="controller.effectiveness", value=w.tolist())
    return w


def init_state(params: Params) -> State:
    return State(xi=np.zeros(3), e=np.zeros(5), nd=np.zeros(3), R=np.zeros((3, 3)))


@inline_kernel
def _least_rotation_apply(kx, ky, kz, c, vx, vy, vz):
    """Q v for the least rotation Q taking unit a onto unit b, given k = a x b and c = a . b
    (Rodrigues: Q v = v + k x v + k x (k x v) / (1 + c))."""
    wx = ky * vz - kz * vy
    wy = kz * vx - kx * vz
    wz = kx * vy - ky * vx
    f = 1.0 / (1.0 + c)
    return (vx + wx + f * (ky * wz - kz * wy), vy + wy + f * (kz * wx - kx * wz), vz + wz + f * (kx * wy - ky * wx))


@kernel
def desired_attitude(R, nbx, nby, nd, att_d):
    """att_d = (phi_d, theta_d, psi_d) [rad] of the attitude nearest R (body <- earth, 3x3) that
    points the body axis n_bar = (nbx, nby, -sqrt(1 - nbx^2 - nby^2)) along the world axis nd
    (3,): R_d = R Q^T with Q the least rotation taking R^T n_bar onto nd; 3-2-1 angles of R_d
    (eq. 5 with E1). With n_bar = (0, 0, -1) (a level hover) it is the level vehicle's roll and
    pitch; in a relaxed hover (n_bar tilted in the body) it is the hover's own tilted attitude."""
    nbz = -math.sqrt(max(0.0, 1.0 - nbx * nbx - nby * nby))
    ax = R[0, 0] * nbx + R[1, 0] * nby + R[2, 0] * nbz
    ay = R[0, 1] * nbx + R[1, 1] * nby + R[2, 1] * nbz
    az = R[0, 2] * nbx + R[1, 2] * nby + R[2, 2] * nbz
    kx = ay * nd[2] - az * nd[1]
    ky = az * nd[0] - ax * nd[2]
    kz = ax * nd[1] - ay * nd[0]
    c = ax * nd[0] + ay * nd[1] + az * nd[2]
    if c < -1.0 + 1e-9:  # opposite axes: no least rotation; report the measured attitude
        kx = ky = kz = 0.0
        c = 1.0
    d00, d01, d02 = _least_rotation_apply(kx, ky, kz, c, R[0, 0], R[0, 1], R[0, 2])
    d10, d11, d12 = _least_rotation_apply(kx, ky, kz, c, R[1, 0], R[1, 1], R[1, 2])
    d20, d21, d22 = _least_rotation_apply(kx, ky, kz, c, R[2, 0], R[2, 1], R[2, 2])
    att_d[0] = math.atan2(d12, d22)
    att_d[1] = -math.asin(min(1.0, max(-1.0, d02)))
    att_d[2] = math.atan2(d01, d00)


@kernel
def step(params, state, t, dt, meas, ref, report, out):
    """One control step (module docstring). ``meas.x`` is the measured 12-state, ``ref`` the
    guidance vector (p_d, v_d, a_d NED, psi_d, psi-dot_d); writes ``out`` (ControllerOutput)."""
    x = meas.x
    # the design flown: the named one, or the reported set's (the loop's reconfiguration stage
    # installs it before the report reaches the controller)
    j_s = params.fixed if params.fixed >= 0 else report.design[0]
    r_bar = params.r_bar[j_s]
    vb_bar = params.vb_bar[j_s]
    kp = params.kp[j_s]
    kd = params.kd[j_s]
    ki = params.ki[j_s]
    single = params.single[j_s]
    # R (body <- earth), eq. (5) with E1: the plant's one function
    R = state.R
    dcm_body_from_earth(x[0], x[1], x[2], R)
    r00, r01, r02 = R[0, 0], R[0, 1], R[0, 2]
    r10, r11, r12 = R[1, 0], R[1, 1], R[1, 2]
    r20, r21, r22 = R[2, 0], R[2, 1], R[2, 2]
    # spin schedule: sigma = r / r_bar in [0, 1], linear between the G designs
    G = params.s_bar.shape[1]
    sg = x[8] / r_bar if (params.spin_up[j_s] and r_bar != 0.0) else 1.0
    if sg < 0.0:
        sg = 0.0
    elif sg > 1.0:
        sg = 1.0
    fj = sg * (G - 1)
    j0 = int(fj)
    if j0 >= G - 1:
        j0 = G - 2
    c1 = fj - j0
    c0 = 1.0 - c1
    # body velocity less the equilibrium's orbit (a body-fixed velocity at the spin rate, which the
    # position loop must not fight)
    Ub = x[3] - sg * vb_bar[0]
    Vb = x[4] - sg * vb_bar[1]
    Wb = x[5] - sg * vb_bar[2]
    vn = r00 * Ub + r10 * Vb + r20 * Wb
    ve = r01 * Ub + r11 * Vb + r21 * Wb
    vd = r02 * Ub + r12 * Vb + r22 * Wb
    ex = ref[0] - x[9]
    ey = ref[1] - x[10]
    ez = ref[2] - x[11]
    xi = state.xi
    ax = ref[6] + kp * ex + kd * (ref[3] - vn) + ki * xi[0]
    ay = ref[7] + kp * ey + kd * (ref[4] - ve) + ki * xi[1]
    az = ref[8] + kp * ez + kd * (ref[5] - vd) + ki * xi[2]
    if single:
        az = ref[8]  # the single-rotor LQR holds the height itself (states w_up, h_up, int h_up)
    ah = math.sqrt(ax * ax + ay * ay)
    if ah > params.a_h_max:
        ax *= params.a_h_max / ah
        ay *= params.a_h_max / ah
    # specific force demand f = a - g e3 (NED); never point the axis below the horizon
    fx = ax
    fy = ay
    fz = az - params.g
    if fz > -0.2 * params.g:
        fz = -0.2 * params.g
    fn = math.sqrt(fx * fx + fy * fy + fz * fz)
    nd = state.nd
    nd[0] = fx / fn
    nd[1] = fy / fn
    nd[2] = fz / fn
    # desired axis in body axes
    nux = r00 * nd[0] + r01 * nd[1] + r02 * nd[2]
    nuy = r10 * nd[0] + r11 * nd[1] + r12 * nd[2]
    nuz = r20 * nd[0] + r21 * nd[1] + r22 * nd[2]
    sb = params.s_bar[j_s]
    K = params.K[j_s]
    LMb = params.LM_bar[j_s]
    e = state.e
    e[0] = x[6] - (c0 * sb[j0, 0] + c1 * sb[j0 + 1, 0])
    e[1] = x[7] - (c0 * sb[j0, 1] + c1 * sb[j0 + 1, 1])
    nbx = c0 * sb[j0, 2] + c1 * sb[j0 + 1, 2]  # the scheduled primary axis n_bar (body), x and y
    nby = c0 * sb[j0, 3] + c1 * sb[j0 + 1, 3]
    e[2] = nux - nbx
    e[3] = nuy - nby
    e[4] = x[8] - (c0 * sb[j0, 4] + c1 * sb[j0 + 1, 4])
    E = params.E[j_s]
    Lm = c0 * LMb[j0, 0] + c1 * LMb[j0 + 1, 0]
    Mm = c0 * LMb[j0, 1] + c1 * LMb[j0 + 1, 1]
    for jj in range(2):
        jg = j0 + jj
        cj = c0 if jj == 0 else c1
        v0 = 0.0
        v1 = 0.0
        for i in range(5):
            v0 -= K[jg, 0, i] * e[i]
            v1 -= K[jg, 1, i] * e[i]
        Lm += cj * (E[jg, 0, 0] * v0 + E[jg, 0, 1] * v1)
        Mm += cj * (E[jg, 1, 0] * v0 + E[jg, 1, 1] * v1)
    if single:
        # one rotor: v = -Kt s on (p, q, nu_x, nu_y, r, w_up, h_up, int h_up); the wrench is its column
        Kt = params.Kt[j_s]
        v = -(Kt[0] * e[0] + Kt[1] * e[1] + Kt[2] * e[2] + Kt[3] * e[3] + Kt[4] * e[4]
              + Kt[5] * (ref[5] - vd) + Kt[6] * ez + Kt[7] * xi[2])
        Fz = params.Fz_bar[j_s] * fn / params.g + v
        Lm = Fz * params.col[j_s, 1]
        Mm = Fz * params.col[j_s, 2]
    else:
        nz_t = nuz if nuz < params.nu_z_max else params.nu_z_max
        Fz = params.mass * fn / nz_t
    out.wrench[0] = Fz
    out.wrench[1] = Lm
    out.wrench[2] = Mm
    out.wrench[3] = 0.0
    out.priority[0] = 1.0
    out.priority[1] = 1.0
    out.priority[2] = 1.0
    out.priority[3] = 0.0
    out.zeta[0] = 0.0
    out.zeta[1] = 0.0
    # log only: the attitude nearest the measured one that points the operating point's primary axis
    # n_bar (body) along n_des (world), as (phi_d, theta_d, psi_d): R_d = R Q^T, Q the least rotation
    # taking n_w = R^T n_bar onto n_des (:func:`desired_attitude`)
    desired_attitude(R, nbx, nby, nd, out.att_d)
    out.diag[0] = e[2]
    out.diag[1] = e[3]
    out.diag[2] = ex
    out.diag[3] = ey
    out.diag[4] = ez
    # integrators (forward Euler), clamped
    for i in range(3):
        ei = ex if i == 0 else (ey if i == 1 else ez)
        v = xi[i] + dt * ei
        if v > params.int_max:
            v = params.int_max
        elif v < -params.int_max:
            v = -params.int_max
        xi[i] = v
