"""Simulation engine: a Scenario in, a Simulator (stepping) or one SimResult out.

:func:`build_context` turns a scenario into the explicit state of the compiled loop
(:class:`octoftc.sim.loop.Context`: constant parameters, mutable state, and the Params and
State of the controller, FDI and allocator kinds it names). :class:`Simulator` advances it
from Python, in the manner of Drake's ``Simulator::AdvanceTo`` over a Context;
:func:`simulate` is one :meth:`Simulator.advance` over the whole run.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .._numba import JIT_DISABLED, bound_entry
from ..allocation.modes import MODE_FULL, MODES, control_mode
from ..environment.dryden import discretize, dryden_initial_state, dryden_preset
from ..environment.noise import noise_sigma
from ..errors import ConfigError, DesignError
from ..plant.dynamics import STATE_NAMES, plant_params, rk4_work
from ..plant.equilibria import equilibrium_state
from ..plant.geometry import effectiveness_matrix
from ..plant.vehicle import Vehicle, load_vehicle
from ..scenarios.schema import Scenario
from ..scenarios.trajectory import TrajParams
from . import loop as L
from .budget import check_log_budget, log_rows
from . import records as R
from .contracts import new_controller_output, new_measured, new_report
from .design_table import trim_aware_mode
from .registry import kind_module
from ..sensors.stage import real_params, real_state



@lru_cache(maxsize=64)
def _discretize(spec, dt: float):
    return discretize(spec, dt)


def rotor_speed_sq_max(sc: Scenario, vehicle: Vehicle) -> float:
    """Omega_max^2 [rpm^2] of a run: the scenario's limit, else the vehicle's (inf = none)."""
    lim = sc.limits.rotor_speed_max_rpm
    return float(lim) ** 2 if lim is not None else vehicle.rotor_speed_sq_max


def design_vehicle(sc: Scenario, vehicle: Vehicle) -> Vehicle:
    """The vehicle a kind that designs for its fault set (``build_for``) and the relaxed-hover start
    see: ``vehicle`` with the run's rotor limit (``limits.rotor_speed_max_rpm``, when set), so that
    their operating points respect the limit the plant enforces."""
    lim = sc.limits.rotor_speed_max_rpm
    return vehicle if lim is None else vehicle.replace(rotor_speed_max_rpm=float(lim))


def effective_mode_select(sc: Scenario) -> str:
    """The mode rule the run flies with: the controller kind's own (hook ``MODE_SELECT`` of its module;
    kind ``auto``: ``"trim"``), else ``modes.select``."""
    return getattr(kind_module("controller", sc.controller.kind), "MODE_SELECT", None) or sc.modes.select


def named_design_config(sc: Scenario):
    """The primary-axis Config whose operating point a relaxed-hover start uses (controller hook
    ``hover_config(config)``; None: the kind has none, the least-tilt relaxed hover is used)."""
    hook = getattr(kind_module("controller", sc.controller.kind), "hover_config", None)
    return None if hook is None else hook(sc.controller)


def initial_hover(sc: Scenario, vehicle: Vehicle, F: L.FaultParams):
    """The relaxed hover a run starts in (``initial.state``, docs/scenarios.md), or None to start
    level at rest.

    ``F`` are the run's faults; a non-level start needs each present from t = 0 (ConfigError naming
    ``initial.state`` otherwise), and the hover is one for their effectiveness. The hover is the controller's own
    operating point when it has one (kinds ``primary-axis`` and ``auto``:
    :func:`octoftc.control.primary_axis.operating_point`, hook ``hover_config``), else the least-tilt relaxed hover of
    :func:`octoftc.control.primary_axis.design.select_hover`. ``auto`` starts there only when no
    level hover can be held even with yaw free (:func:`octoftc.plant.equilibria.holds_level`: class
    ``relaxed``, within the rotor limit) and a relaxed hover exists. Refused before the flight
    (:func:`_check_relaxed_start`): a report that is not the
    flown set from t = 0, a ring-designed kind on another geometry (ConfigError naming
    ``initial.state``), and a mode at t = 0 that holds yaw (DesignError naming ``modes.select``).
    ``relaxed-hover`` with no relaxed hover is a DesignError naming ``initial.state``; a hover
    tilted at or beyond ``limits.tilt_max_deg`` (the run's divergence guard) is a DesignError
    naming that field. A DesignError is a sweep's ``no-design`` row."""
    from ..control import primary_axis as pa
    from ..control.primary_axis.design import select_hover
    from ..plant.equilibria import holds_level

    state = sc.initial.state
    if state == "level":
        return None
    late = [i + 1 for i in range(len(F.w_final)) if F.w_final[i] < 1.0 and (F.onset_s[i] > 0 or F.ramp_s[i] > 0)]
    if late:
        raise ConfigError(f"field 'initial.state' = {state!r}: a start in the relaxed hover needs every fault present "
                          f"from t = 0, but rotor {late[0]}'s starts at {F.onset_s[late[0] - 1]:g} s (ramp "
                          f"{F.ramp_s[late[0] - 1]:g} s); use state = 'level'", field="initial.state", value=state)
    w = np.asarray(F.w_final, dtype=float)
    u_max = rotor_speed_sq_max(sc, vehicle)
    if state == "auto" and holds_level(vehicle, w, u_max, sc.geometry):
        return None
    cfg = named_design_config(sc)
    _check_relaxed_start(sc, vehicle, F, state, cfg is not None)
    try:
        if cfg is not None:
            h = pa.operating_point(cfg, design_vehicle(sc, vehicle), w)
        else:
            h = select_hover(vehicle, w, sc.geometry, u_max=None if not math.isfinite(u_max) else u_max)
    except DesignError as exc:
        if state == "auto":
            return None
        raise DesignError(f"field 'initial.state' = 'relaxed-hover': {exc} (use state = 'level' or 'auto')",
                          field="initial.state", value=state) from None
    tilt = math.degrees(h.tilt_rad)
    if tilt >= sc.limits.tilt_max_deg:
        # the run's divergence guard would stop it at the first step: say so before flying
        raise DesignError(f"field 'limits.tilt_max_deg' = {sc.limits.tilt_max_deg:g}: the relaxed hover this run "
                          f"starts in is tilted {tilt:.1f} deg, at or beyond the run's tilt bound; set "
                          f"limits.tilt_max_deg above it (< 90)", field="limits.tilt_max_deg",
                          value=sc.limits.tilt_max_deg)
    return h


def _check_relaxed_start(sc: Scenario, vehicle: Vehicle, F: L.FaultParams, state: str, designed: bool) -> None:
    """What a start in flight on the faults ``F`` needs besides their onset at t = 0: the vehicle is
    already flying that set, so the report must be it from the first step (the oracle, no delay,
    no other reported set), the mode at t = 0 must give up yaw (a relaxed hover spins), and a
    kind that designs on the ring geometry (primary-axis, auto) must fly it."""
    w = np.asarray(F.w_final, dtype=float)
    fdi = sc.fdi
    rep = getattr(fdi, "reported_effectiveness", None)
    told = getattr(kind_module("fdi", fdi.kind), "READS_FAULTS", False)  # the oracle: told the truth
    cause = (("fdi.kind", fdi.kind, "'oracle'") if not told else
             ("fdi.delay_s", fdi.delay_s, "0") if getattr(fdi, "delay_s", 0.0) > 0 else
             ("fdi.reported_effectiveness", rep, "absent or the faults' effectiveness")
             if rep is not None and not np.array_equal(rep, w) else None)
    if cause is not None:  # name the field that is the cause (issue 25 item 31)
        raise ConfigError(f"field '{cause[0]}' = {cause[1]!r}: initial.state = {state!r} (a start in the relaxed "
                          f"hover) needs the report to be the flown set from t = 0, so {cause[0]} must be {cause[2]}",
                          field=cause[0], value=cause[1])
    if designed and sc.geometry != "ring":
        raise ConfigError(f"field 'initial.state' = {state!r}: controller kind {sc.controller.kind!r} designs on the "
                          f"ring geometry; a start in its hover needs geometry = 'ring', not {sc.geometry!r}",
                          field="initial.state", value=state)
    B = effectiveness_matrix(vehicle, sc.geometry)
    # the report is w (checked above): the mode it starts in
    if effective_mode_select(sc) == "trim":
        m = trim_aware_mode(B, w, vehicle.weight_N, rotor_speed_sq_max(sc, vehicle))
    else:
        m = control_mode(B, w)
    if m == MODE_FULL and effective_mode_select(sc) == "trim":  # issue 25 item 32: not "set what is set"
        raise DesignError(f"field 'initial.state' = {state!r}: with modes.select = 'trim' this set holds yaw in a "
                          "level hover, so its mode at t = 0 is full while a relaxed hover spins; start level "
                          "(initial.state = 'level' or 'auto')", field="initial.state", value=state)
    if m == MODE_FULL:
        raise DesignError(f"field 'modes.select' = {sc.modes.select!r}: this set is full rank, so the report's mode "
                          "holds yaw at t = 0, but its relaxed hover spins; a relaxed-hover start needs "
                          "modes.select = 'trim'", field="modes.select", value=sc.modes.select)


def fault_params(sc: Scenario, n: int) -> L.FaultParams:
    """The true fault events of a scenario as per-rotor arrays (shorthand and events merged)."""
    onset = np.full(n, np.inf)
    w_final = np.ones(n)
    ramp = np.zeros(n)
    kind = np.zeros(n, np.int64)
    f = sc.faults
    w = np.asarray(f.effectiveness if f.effectiveness is not None else np.ones(n), dtype=float)
    for i in np.flatnonzero(w != 1.0):
        onset[i], w_final[i], kind[i] = f.onset_s, w[i], L.FAULT_KINDS.index(f.kind)
    for ev in f.events:
        i = ev.rotor - 1
        onset[i], w_final[i], ramp[i], kind[i] = ev.onset_s, ev.effectiveness, ev.ramp_s, L.FAULT_KINDS.index(ev.kind)
    return L.FaultParams(onset_s=onset, w_final=w_final, ramp_s=ramp, kind=kind)


@dataclass
class Prepared:
    """Everything built from a scenario before the flight (no randomness drawn)."""

    scenario: Scenario
    vehicle: Vehicle
    lp: L.LoopParams
    cp: object
    fp: object
    ap: object
    modules: tuple
    wind_spec: object
    n_channels: int
    n_log: int
    x0: np.ndarray  # (12,) the state at t = 0 (zeros: level at rest; else the relaxed hover)
    u0: np.ndarray  # (n,) the rotor commands Omega^2 at t = 0 [rpm^2]
    start: str  # "level" | "relaxed-hover": the resolved initial.state
    table: object = None  # the DesignTable the reconfiguration stage is served from (None: not used)
    foreknowledge: tuple = ()  # the scenario fields that named a fault set before the flight


def position_scale_of(sc: Scenario, pa_config, w) -> float:
    """The primary-axis position scale for set ``w`` (n,) under design options ``pa_config`` (a
    primary-axis Config): the first scale whose coupled loop about the set's hover is stable
    (:func:`octoftc.sim.coupled.choose_position_scale`, flying this scenario's vehicle, limits and
    allocator with the design named for ``w``); 1 where the set has no hover to analyse."""
    from .coupled import choose_position_scale

    base = sc.with_(**{"controller": {**pa_config.model_dump(), "kind": "primary-axis",
                                      "effectiveness": [float(v) for v in w]},
                       "modes.select": effective_mode_select(sc)})
    try:
        scale, _ = choose_position_scale(base, w, simulator=Simulator)
    except DesignError:
        scale = 1.0
    return scale


#: The scenario fields that do not enter a design (the run's own: its faults, FDI, wind, noise...).
_RUN_FIELDS = ("name", "description", "seed", "wind", "noise", "trajectory", "duration_s", "faults", "fdi",
               "initial", "log_every", "after_s", "disturbance")


def design_table(sc: Scenario, veh: Vehicle, modules, cp, ap):
    """The :class:`~octoftc.sim.design_table.DesignTable` of a run whose controller or allocator
    follows the report (hook ``follows_report(params)``) or that flies the trim-aware mode rule;
    None otherwise. Its key digests the design options: the scenario less its run fields, the
    vehicle's every field, the mode rule."""
    from .design_table import MAX_TABLE_ROTORS, DesignContext, DesignTable, options_key

    cm, _, am = modules
    follow_c = getattr(cm, "follows_report", lambda p: False)(cp)
    follow_a = getattr(am, "follows_report", lambda p: False)(ap)
    select = effective_mode_select(sc)
    if not (follow_c or follow_a or select == "trim"):
        return None
    n = veh.n_rotors
    if n > MAX_TABLE_ROTORS:
        raise ConfigError(f"field 'controller.kind' = {sc.controller.kind!r}: in-flight reconfiguration (designs per "
                          f"reported set, modes.select = 'trim') supports at most {MAX_TABLE_ROTORS} rotors; this "
                          f"vehicle has {n}", field="controller.kind", value=sc.controller.kind)
    veh_d = design_vehicle(sc, veh)
    d = sc.model_dump(mode="json")
    for k in _RUN_FIELDS:
        d.pop(k, None)
    key = options_key({"scenario": d, "vehicle": repr(veh_d), "select": select, "follow": [follow_c, follow_a]})
    ctx = DesignContext(vehicle=veh_d, B=effectiveness_matrix(veh_d, sc.geometry), dt=float(sc.dt_s),
                        position_scale=lambda cfg, w: position_scale_of(sc, cfg, w))
    return DesignTable(key, n, select, ctx, controller=(cm, sc.controller) if follow_c else None,
                       allocation=(am, sc.allocation) if follow_a else None)


def _reconfig_params(table, n: int) -> L.ReconfigParams:
    if table is None:
        return L.ReconfigParams(enabled=False, known=np.zeros(1, np.int64), mode=np.full(1, -1, np.int64))
    return L.ReconfigParams(enabled=True, known=np.zeros(2 ** n, np.int64), mode=np.full(2 ** n, -1, np.int64))


def foreknowledge(sc: Scenario, start: str) -> tuple:
    """The scenario fields that named a fault set before the flight (a study of a known set, kept
    out of in-flight survival counts): the controller's named design set (hook ``named_sets``)
    and a start in the relaxed hover of the run's faults."""
    hook = getattr(kind_module("controller", sc.controller.kind), "named_sets", None)
    names = list(hook(sc.controller)) if hook is not None else []
    if start != "level":
        names.append("initial.state")
    return tuple(names)


def prepare(sc: Scenario) -> Prepared:
    """The constant inputs of the compiled loop for scenario ``sc``. Nothing here reads the true
    faults but the plant's fault record ``F`` and the kinds that declare ``READS_FAULTS`` (the
    oracle); the designs that depend on the fault set come in flight, from the report
    (:func:`design_table`)."""
    veh = load_vehicle(sc.vehicle)
    n = veh.n_rotors
    P = plant_params(veh, sc.geometry)
    B = np.asarray(P.B)
    tr = sc.trajectory
    T = TrajParams(omega_d=tr.omega_radps, z_des=tr.z_des_m, climb_s=tr.climb_s, ramp_s=tr.ramp_s,
                   amplitude_m=tr.amplitude_m, psi_d=math.radians(tr.psi_d_deg))
    F = fault_params(sc, n)
    cm = kind_module("controller", sc.controller.kind)
    fm = kind_module("fdi", sc.fdi.kind)
    am = kind_module("allocation", sc.allocation.kind)
    select = effective_mode_select(sc)
    if select != sc.modes.select:
        sc = sc.with_(**{"modes.select": select})  # the resolved scenario says which rule was flown
    resolve = getattr(cm, "resolve", None)  # e.g. a named design's position scale "auto" -> a number
    if resolve is not None:
        sc = sc.with_(controller=resolve(sc.controller, lambda cfg, w: position_scale_of(sc, cfg, w)))
    tm = sc.telemetry
    every = max(1, int(round(1.0 / (tm.rate_hz * sc.dt_s))))
    delay = int(round(tm.delay_s / (every * sc.dt_s)))
    telem = L.TelemetryParams(enabled=bool(tm.enabled), sigma_rpm=float(tm.noise_rpm), every=every, delay=delay)
    spec = dryden_preset(sc.wind.preset, altitude_m=sc.wind.altitude_m, airspeed_mps=sc.wind.airspeed_mps)
    D = _discretize(spec, sc.dt_s)
    sig = noise_sigma(sc.noise.variance) if sc.noise.enabled else np.zeros(12)
    n_total = int(round(sc.duration_s / sc.dt_s))
    t_after = sc.after_s if sc.after_s is not None else sc.trajectory.climb_s
    tilt = math.radians(sc.limits.tilt_max_deg)
    veh_d = design_vehicle(sc, veh)
    cp = cm.build(sc.controller, veh_d, sc.dt_s, B)
    fp = build_fdi(fm, sc.fdi, veh, sc.dt_s, B, F)
    ap = am.build(sc.allocation, veh_d, sc.dt_s, B)
    table = design_table(sc, veh, (cm, fm, am), cp, ap)
    dist = sc.disturbance
    lp = L.LoopParams(P=P, T=T, F=F, telem=telem, D=D, dt=float(sc.dt_s), n_total=n_total,
                      wind_on=bool(sc.wind.enabled), noise_sigma=sig, cos_tilt_max=math.cos(tilt), tilt_max_rad=tilt,
                      pos_err_max_m=float(sc.limits.position_error_max_m),
                      u_max=float(rotor_speed_sq_max(sc, veh)), pair_axis=sc.modes.two_rotor_axis == "pair",
                      t_after=float(t_after), t_half=0.5 * sc.duration_s, log_every=int(sc.log_every),
                      rc=_reconfig_params(table, n),
                      dist_onset_s=math.inf if dist is None else float(dist.onset_s),
                      dist_air=np.zeros(6) if dist is None else np.array([*dist.wind_mps, *dist.gust_radps], float),
                      real=real_params(sc, veh, float(sc.dt_s)))  # real: issue 22, IMU, fixes, estimator, electrics
    n_channels = len(R.log_channels(n))
    check_log_budget(sc, n_channels)
    n_log = log_rows(n_total, sc.log_every)
    h = initial_hover(sc, veh, F)
    if h is None:
        x0, u0, start = np.zeros(12), np.full(n, veh.hover_speed_rpm ** 2), "level"
    else:
        x0, u0, start = equilibrium_state(h.axis, h.body_rate, h.body_velocity), h.rotor_speed_rpm ** 2, "relaxed-hover"
    return Prepared(sc, veh, lp, cp, fp, ap, (cm, fm, am), spec, n_channels, n_log, x0, u0, start, table,
                    foreknowledge(sc, start))


def build_fdi(fm, config, vehicle: Vehicle, dt: float, B, F: L.FaultParams):
    """The FDI kind's Params: only a kind that is told the truth (hook ``READS_FAULTS``: the oracle)
    gets the run's fault record ``F``."""
    if getattr(fm, "READS_FAULTS", False):
        return fm.build(config, vehicle, dt, B, faults=F)
    return fm.build(config, vehicle, dt, B)


def install(prep: Prepared, s: int) -> tuple[bool, dict]:
    """Install the designs and mode of healthy-set index ``s`` from the run's design table into its
    loop parameters (in place; the loop is paused on ``s``). Returns (installed, the entry):
    installed is False when the controller kind has no design for the set and needs one (hook
    ``NEEDS_DESIGN``): the run then ends (status NO_DESIGN), and ``s`` stays uninstalled."""
    e = prep.table.entry(s)
    cm, _, am = prep.modules
    rc = prep.lp.rc
    rc.mode[s] = e["mode"]
    if "allocation" in e:
        am.install_set(prep.ap, s, e["allocation"])
    if "controller" in e:
        cm.install_set(prep.cp, s, e["controller"])
        if e["controller"] is None and getattr(cm, "NEEDS_DESIGN", False):
            return False, e
    rc.known[s] = 1
    return True, e


def _speed0(prep: Prepared) -> np.ndarray:
    """Motor speeds at t = 0 [rpm]: the hover's for a relaxed-hover start (the rotors are already
    turning; matters with a motor lag); 0 for a level start, as before initial.state existed (the
    ESC telemetry's first samples and a lagged spin-up depend on it)."""
    return np.zeros(len(prep.u0)) if prep.start == "level" else np.sqrt(prep.u0)


def _new_state(prep: Prepared, seed: int) -> L.LoopState:
    n = prep.vehicle.n_rotors
    lp = prep.lp
    ss_noise, ss_wind, ss_telem = np.random.SeedSequence(seed).spawn(3)
    rng_noise = np.random.Generator(np.random.PCG64(ss_noise))
    rng_wind = np.random.Generator(np.random.PCG64(ss_wind))
    rng_telem = np.random.Generator(np.random.PCG64(ss_telem))
    xw = dryden_initial_state(lp.D, rng_wind)
    i64 = lambda v: np.full(1, v, np.int64)  # noqa: E731
    ls = L.LoopState(
        k=i64(0), status=i64(L.RUNNING), fail_t=np.zeros(1), fail_idx=i64(-1), fail_val=np.zeros(1),
        x=prep.x0.copy(), xn=np.zeros(12), work=rk4_work(), xw=xw, wbuf=np.zeros(lp.D.Ld.shape[1]), y6=np.zeros(6),
        wind_b=np.zeros(6), Rt=np.zeros((3, 3)), rng_wind=rng_wind, rng_noise=rng_noise, rng_telem=rng_telem,
        meas=_measured_at_hover(prep), report=new_report(n), mode_version=i64(-1), ref=np.zeros(11),
        cout=new_controller_output(), u=np.zeros(n), u_app=np.zeros(n), speed_rpm=_speed0(prep),
        speed_act=_speed0(prep), w_true=np.ones(n), w_plant=np.ones(n), f5=np.zeros(5),
        telem_buf=np.zeros((lp.telem.delay + 1 if lp.telem.enabled else 1, n)),  # off: no delay buffer
        acc=R.new_accumulators(n), clip=np.zeros(n, np.int64), log=np.empty((prep.n_log, prep.n_channels)),
        i_log=i64(0), pending=i64(-1))
    return ls._replace(real=real_state(lp.real, prep.scenario, prep.x0, seed, n, lp.telem.delay))


def _measured_at_hover(prep: Prepared):
    """The sensors' record at t = 0: the last commands are those of the starting hover (the
    healthy hover speeds for a level start; incremental controllers, INDI, build on them)."""
    m = new_measured(prep.vehicle.n_rotors)
    m.u_last[:] = prep.u0
    return m


def _context(prep: Prepared, seed: int) -> L.Context:
    cm, fm, am = prep.modules
    return L.Context(lp=prep.lp, ls=_new_state(prep, seed), cp=prep.cp, cs=cm.init_state(prep.cp), fp=prep.fp,
                     fs=fm.init_state(prep.fp), ap=prep.ap, as_=am.init_state(prep.ap))


def context_lists(contexts):
    """The contexts in the container :func:`octoftc.sim.loop.advance` flies: a
    :class:`~octoftc.sim.loop.ContextLists` (one typed List per record, of borrowed copies
    built by cached kernels, :func:`~octoftc.sim.loop.record_list`) in a one-item typed List
    (:func:`~octoftc.sim.loop.lists_handle`). The caller keeps ``contexts`` alive as long as the
    lists; plain lists without the JIT."""
    # field by field, by name: ContextLists has one list per field of Context
    columns = {f: [getattr(c, f) for c in contexts] for f in L.ContextLists._fields}
    if JIT_DISABLED:
        return [L.ContextLists(**columns)]
    lists = {}
    for f, rs in columns.items():
        lst = L.record_list(rs[0])
        for r in rs[1:]:
            L.record_list_append(lst, r)
        lists[f] = lst
    return L.lists_handle(L.ContextLists(**lists))


@dataclass
class SimResult:
    """Everything one run produced.

    Attributes
    ----------
    scenario : Scenario (fully resolved); vehicle : Vehicle
    completed : bool; failure : None or {"time_s", "reason", "state"?, "value", "unit"}
    log : (N, C) ndarray of the logged channels (see ``channels``); empty if log_every = 0
    channels : list of (name, unit)
    raw_metrics : accumulators from the kernel (see :mod:`octoftc.sim.records`)
    clip_count : (n,) number of steps each rotor command was clipped
    report : the fault report at the end {"w", "mode", "healthy_rotors", "version"}
    wall_time_s : wall time of the compiled loop; compile_time_s : of loading/compiling it
    start : "level" or "relaxed-hover", where the run began (``initial.state`` resolved)
    foreknowledge : the scenario fields that named a fault set before the flight (empty: every design
        came from the report in flight; :func:`foreknowledge`)
    steps : steps flown; partial : True if the run was interrupted before its end
    """

    scenario: Scenario
    vehicle: Vehicle
    completed: bool
    failure: dict | None
    log: np.ndarray
    channels: list[tuple[str, str]]
    raw_metrics: np.ndarray
    clip_count: np.ndarray
    report: dict
    wall_time_s: float
    steps: int
    compile_time_s: float = 0.0
    partial: bool = False
    extra: dict = field(default_factory=dict)
    start: str = "level"  # the resolved initial.state: "level" or "relaxed-hover"
    foreknowledge: list = field(default_factory=list)  # scenario fields that named a fault set before the flight

    def channel(self, name: str) -> np.ndarray:
        names = [c[0] for c in self.channels]
        return self.log[:, names.index(name)]

    @property
    def metrics(self) -> dict:
        """metrics.json content (keys: :data:`METRIC_KEYS`); never NaN or infinite."""
        sc = self.scenario
        num = R.metrics_from_accumulators(self.raw_metrics, self.vehicle.n_rotors, sc.dt_s)
        out = {"scenario": sc.name, "seed": sc.seed, "start": self.start, "foreknowledge": list(self.foreknowledge),
               "duration_s": sc.duration_s, "dt_s": sc.dt_s,
               "completed": bool(self.completed), "failure": self.failure, "partial": bool(self.partial),
               "mode": R.mode_at_end(self.raw_metrics), "healthy_rotors": self.report["healthy_rotors"], **num,
               "wall_time_s": float(self.wall_time_s), "compile_time_s": float(self.compile_time_s)}
        F = fault_params(sc, self.vehicle.n_rotors)
        events = R.fdi_events(self.raw_metrics, self.vehicle.n_rotors, F.onset_s, F.w_final)
        out["fdi"] = {"kind": sc.fdi.kind, "events": events, "false_alarms": num["fdi_false_alarms"],
                      "effectiveness_rms_error": [e["effectiveness_rms_error"] for e in events]}
        return {k: out[k] for k in METRIC_KEYS}


#: The keys of metrics.json, in order.
METRIC_KEYS = ("scenario", "seed", "start", "foreknowledge", "duration_s", "dt_s", "completed", "failure", "partial",
               "mode",
               "healthy_rotors",
               *R.METRIC_NAMES, "fdi", "wall_time_s", "compile_time_s")


def _failure(sc: Scenario, status: int, t_fail: float, idx: int, val: float) -> dict | None:
    if status in (L.RUNNING, L.DONE):
        return None
    if status == L.NO_DESIGN:
        healthy = [i + 1 for i in range(64) if (idx >> i) & 1]
        return {"time_s": t_fail, "reason": f"no design: controller kind {sc.controller.kind!r} has no design for "
                f"the reported set of healthy rotors {healthy} (no relaxed hover)", "value": float(idx), "unit": "",
                "healthy_rotors": healthy}
    if status == L.NON_FINITE:
        name = STATE_NAMES[idx]
        return {"time_s": t_fail, "reason": f"non-finite state {name} ({val!r})", "value": val, "unit": "",
                "state": name}
    if status == L.TILT:
        tilt = math.degrees(val)
        return {"time_s": t_fail, "reason": f"tilt {tilt:.1f} deg beyond the bound {sc.limits.tilt_max_deg:g} deg",
                "value": tilt, "unit": "deg"}
    return {"time_s": t_fail, "reason": f"position error {val:.2f} m beyond the bound "
            f"{sc.limits.position_error_max_m:g} m", "value": val, "unit": "m"}


class Simulator:
    """A scenario's closed loop with explicit state, advanced from Python.

    >>> sim = Simulator(builtin_scenario("case1"))
    >>> sim.reset(seed=3)
    >>> sim.advance(1000)                       # 1 s of the SMC flying
    >>> sim.advance(10, rotor_commands=u)       # or your own commands [rpm^2] (external controller)

    ``advance`` with ``rotor_commands`` bypasses the controller and allocator stages for
    those steps: the commands (n,) are held, clipped to [0, Omega_max^2] (each clip counted
    in ``clip_count``). Every other stage (air, sensors, FDI, actuators, plant, envelope)
    runs as usual. A call costs a few microseconds plus 0.5-1 us per step.
    """

    def __init__(self, scenario: Scenario, seed: int | None = None):
        self.prepared = prepare(scenario)
        self.scenario = self.prepared.scenario  # as resolved (e.g. controller.position_scale = "auto")
        self.vehicle = self.prepared.vehicle
        self.n_rotors = self.vehicle.n_rotors
        self._u_ext = np.zeros(self.n_rotors)
        self.compile_time_s = 0.0
        self.wall_time_s = 0.0
        self.reset(scenario.seed if seed is None else seed)

    def reset(self, seed: int | None = None) -> None:
        """Back to t = 0 with fresh generators from ``seed`` (default: the last seed given, at
        first the scenario's). :meth:`result` records the seed flown."""
        if seed is not None:
            self.seed = check_seed(seed)
        self.context = _context(self.prepared, self.seed)
        self._list = context_lists([self.context])
        self.reconfigurations = []  # the sets installed in flight: {"time_s", "healthy_rotors", "mode", "design"}
        if self.compile_time_s == 0.0:
            t0 = time.perf_counter()
            # compile or load from the disk cache; later calls skip the dispatcher's typing
            self._advance = bound_entry(L.advance_one, self._list, 0, 0, self._u_ext, False)
            self._advance(self._list, 0, 0, self._u_ext, False)
            self.compile_time_s = time.perf_counter() - t0
        self.wall_time_s = 0.0

    def result_scenario(self) -> Scenario:
        """The scenario of the flight being flown: the resolved scenario with the seed of the
        last :meth:`reset` (the Gymnasium core replaces this with the episode's faults too)."""
        sc = self.scenario
        return sc if sc.seed == self.seed else sc.model_copy(update={"seed": self.seed})

    # -- stepping ----------------------------------------------------------------------
    def advance(self, n_steps: int, rotor_commands=None) -> int:
        """Fly up to ``n_steps`` steps of dt; returns the steps flown (fewer once the run ends).
        ``n_steps``: an integer >= 0; ``rotor_commands``: finite, shape (n,) [rpm^2]."""
        n_steps = check_steps(n_steps)
        ext = rotor_commands is not None
        if ext:
            self._u_ext[:] = check_commands(rotor_commands, (self.n_rotors,))
        t0 = time.perf_counter()
        flown = self._advance(self._list, 0, n_steps, self._u_ext, bool(ext))
        ls = self.context.ls
        while ls.pending[0] >= 0 and flown < n_steps and ls.status[0] == L.RUNNING:
            self._reconfigure(int(ls.pending[0]))
            flown += self._advance(self._list, 0, n_steps - flown, self._u_ext, bool(ext))
        self.wall_time_s += time.perf_counter() - t0
        return int(flown)

    def _reconfigure(self, s: int) -> None:
        """The loop paused on healthy-set index ``s``, whose designs it has not installed: install
        them from the design table (designed now if no table holds them yet; a function of the set
        alone) and record it, or end the run if the controller has no design for the set."""
        ls = self.context.ls
        t = float(ls.k[0] * self.scenario.dt_s)
        ok, e = install(self.prepared, s)
        c = e.get("controller")
        healthy = [i + 1 for i in range(self.n_rotors) if (s >> i) & 1]
        self.reconfigurations.append({"time_s": t, "healthy_rotors": healthy,
                                      "mode": MODES[e["mode"]] if e["mode"] >= 0 else "rank rule",
                                      "design": None if c is None else {"position_scale": float(c.get("scale", 1.0))}})
        if not ok:
            ls.status[0] = L.NO_DESIGN
            ls.fail_t[0] = t
            ls.fail_idx[0] = s
            ls.pending[0] = -1

    # -- what a user reads -------------------------------------------------------------
    @property
    def t(self) -> float:
        return float(self.context.ls.k[0] * self.scenario.dt_s)

    @property
    def steps(self) -> int:
        return int(self.context.ls.k[0])

    @property
    def done(self) -> bool:
        return int(self.context.ls.status[0]) != L.RUNNING

    @property
    def status(self) -> int:
        return int(self.context.ls.status[0])

    @property
    def true_state(self) -> np.ndarray:
        return self.context.ls.x.copy()

    @property
    def measured_state(self) -> np.ndarray:
        return self.context.ls.meas.x.copy()

    @property
    def report(self) -> dict:
        r = self.context.ls.report
        return {"w": r.w.tolist(), "w_hat": r.w_hat.tolist(), "mode": MODES[int(r.mode[0])],
                "healthy_rotors": [int(i) + 1 for i in np.flatnonzero(r.w > 0)], "version": int(r.version[0])}

    @property
    def reference(self) -> np.ndarray:
        return self.context.ls.ref.copy()

    @property
    def rotor_speeds_rpm(self) -> np.ndarray:
        return self.context.ls.speed_act.copy()

    @property
    def log(self) -> np.ndarray:
        ls = self.context.ls
        return ls.log[: int(ls.i_log[0])]

    @property
    def channels(self) -> list[tuple[str, str]]:
        return R.log_channels(self.n_rotors)

    def result(self) -> SimResult:
        """The run so far as a SimResult (``partial`` if it has not ended)."""
        ls = self.context.ls
        sc = self.result_scenario()
        status = int(ls.status[0])
        failure = _failure(sc, status, float(ls.fail_t[0]), int(ls.fail_idx[0]), float(ls.fail_val[0]))
        # an ended run's log rows can no longer change (reset makes a new buffer): shared, not copied
        log = self.log.copy() if status == L.RUNNING else self.log
        return SimResult(scenario=sc, vehicle=self.vehicle, completed=status == L.DONE, failure=failure,
                         log=log, channels=self.channels, raw_metrics=ls.acc.copy(),
                         clip_count=ls.clip.copy(), report=self.report, wall_time_s=self.wall_time_s,
                         steps=int(ls.k[0]), compile_time_s=self.compile_time_s, partial=status == L.RUNNING,
                         extra={"wind_spec": self.prepared.wind_spec.to_dict(),
                                "reconfigurations": list(self.reconfigurations)}, start=self.prepared.start,
                         foreknowledge=list(self.prepared.foreknowledge))


class BatchSimulator:
    """Many independent vehicles of one scenario type advanced in one compiled call.

    All scenarios must give the same kinds and rotor count (one compiled type). Each
    vehicle's numbers equal a single :class:`Simulator`'s bit for bit.
    """

    def __init__(self, scenarios: list[Scenario]):
        self.sims = [Simulator(sc) for sc in scenarios]
        n = {s.n_rotors for s in self.sims}
        if len(n) != 1:
            raise ConfigError("all scenarios of a batch must have the same number of rotors", field="scenarios")
        self.n_rotors = n.pop()
        self._u_ext = np.zeros((len(self.sims), self.n_rotors))
        self.reset()

    def reset(self, seeds=None) -> None:
        """Every vehicle back to t = 0; ``seeds``: None or one seed per vehicle."""
        if seeds is not None:
            if isinstance(seeds, (str, bytes)) or not hasattr(seeds, "__len__") or len(seeds) != len(self.sims):
                raise ConfigError(f"seeds = {seeds!r}: give one seed per vehicle ({len(self.sims)}) or None",
                                  field="seeds", value=seeds)
            seeds = [check_seed(v, f"seeds[{i}]") for i, v in enumerate(seeds)]
        for i, s in enumerate(self.sims):
            s.reset(None if seeds is None else seeds[i])
        self._list = context_lists([s.context for s in self.sims])
        self._advance = bound_entry(L.advance, self._list, 0, self._u_ext, False)

    def advance(self, n_steps: int, rotor_commands=None) -> None:
        """Fly every vehicle up to ``n_steps`` steps; ``rotor_commands``: finite, (vehicles, n) [rpm^2]."""
        n_steps = check_steps(n_steps)
        ext = rotor_commands is not None
        if ext:
            self._u_ext[:] = check_commands(rotor_commands, self._u_ext.shape)
        n = n_steps
        k0 = [s.steps for s in self.sims]
        self._advance(self._list, n, self._u_ext, bool(ext))
        for i, s in enumerate(self.sims):  # a vehicle paused on a set to install: finished on its own
            ls = s.context.ls
            if ls.pending[0] >= 0 and ls.status[0] == L.RUNNING and s.steps - k0[i] < n:
                s._reconfigure(int(ls.pending[0]))
                s.advance(n - (s.steps - k0[i]), self._u_ext[i] if ext else None)

    def __len__(self):
        return len(self.sims)


def simulate(sc: Scenario, chunk_steps: int | None = None) -> SimResult:
    """Fly scenario ``sc`` and return its :class:`SimResult` (never raises on divergence:
    ``completed`` is False and ``failure`` says when, which state and why).

    One :meth:`Simulator.advance` over the whole run, or chunks of ``chunk_steps`` (so
    that a signal handler can interrupt between chunks)."""
    if chunk_steps is not None:
        chunk_steps = check_steps(chunk_steps, "chunk_steps", 1)
    sim = Simulator(sc)
    n = sim.prepared.lp.n_total
    if chunk_steps is None:
        sim.advance(n)
    else:
        while not sim.done:
            sim.advance(chunk_steps)
    return sim.result()


#: The largest step count of one advance call (the kernel's int64).
STEPS_MAX = 2**63 - 1


def check_seed(seed, field: str = "seed") -> int:
    """A seed as int: an integer in [0, 2^63 - 1] (not a bool, not a float); else ConfigError."""
    from ..scenarios.schema import SEED_MAX

    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or not 0 <= seed <= SEED_MAX:
        raise ConfigError(f"{field} = {seed!r}: must be an integer in [0, 2^63 - 1]", field=field, value=seed)
    return int(seed)


def check_steps(n, field: str = "n_steps", lo: int = 0) -> int:
    """A step count as int: an integer in [lo, 2^63 - 1] (not a bool, float or string); else ConfigError."""
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or not lo <= n <= STEPS_MAX:
        raise ConfigError(f"{field} = {n!r}: must be an integer in [{lo}, 2^63 - 1]", field=field, value=n)
    return int(n)


def check_commands(u, shape: tuple, field: str = "rotor_commands") -> np.ndarray:
    """Rotor commands [rpm^2] as a float array of exactly ``shape``, every entry finite; else ConfigError."""
    try:
        a = np.asarray(u, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{field} = {u!r}: must be numbers [rpm^2] of shape {shape}", field=field,
                          value=u) from None
    if a.shape != tuple(shape):
        raise ConfigError(f"{field} has shape {a.shape}; expected {tuple(shape)} [rpm^2]", field=field, value=u)
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise ConfigError(f"{field}{list(bad.tolist())} = {a[tuple(bad)]!r}: every command must be finite [rpm^2] "
                          "(NaN is not 'motor off'; use 0)", field=field, value=u)
    return a
