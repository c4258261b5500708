"""The compiled closed loop as a sequence of stages over an explicit state.

One step of dt, in order (contracts: :mod:`octoftc.sim.contracts`, docs/architecture.md):

    faults (true) -> air -> sensors -> fdi -> reconfiguration (on a new report: the reported
    set's designs and mode) -> guidance -> controller -> allocator -> actuators ->
    books (metrics, log) -> plant (RK4) -> envelope

The reconfiguration stage sees only the report. When the report's version changes it looks the
reported set up in the per-set table (:class:`ReconfigParams`); a set whose designs are not yet
installed pauses the loop (``LoopState.pending``: the step is finished after the engine has
installed them from the design table, :mod:`.design_table`), so what is flown never depends on
when, or whether, a design was made before the flight.

:func:`advance` flies ``n_steps`` steps of every context in a :class:`ContextLists` (one
for a :class:`~octoftc.sim.engine.Simulator`, many for a batch) and returns the steps flown.
Each context is a :class:`Context`: the constant :class:`LoopParams`, the mutable
:class:`LoopState` and the Params/State of the controller, FDI and allocator kinds. Which
kernel each kind runs is fixed at compile time by its Params type (:mod:`.registry`). This
file wires the stages and keeps the books; every equation lives in the kernels it calls.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba.typed import List

from .._numba import borrowed, inline_kernel, kernel
from ..allocation.modes import decide_mode
from ..environment.dryden import DrydenDiscrete, dryden_step
from ..plant.dynamics import PlantParams, RK4Work, dcm_body_from_earth, motor_lag_step, rk4_step, rotor_forces
from ..plant.motor import duty_target_sq
from ..scenarios.trajectory import TrajParams, reference
from ..sensors.stage import RealParams, RealState, current_telemetry, sensors_real
from . import records as R
from .contracts import ControllerOutput, Measured, Report
from .design_table import set_index_kernel
from .registry import allocator_step, controller_step, fdi_step

#: Exit status of a run (LoopState.status). NO_DESIGN is set by the engine: the controller kind has
#: no design for the reported set (fail_idx holds the set index).
RUNNING, DONE, NON_FINITE, TILT, POSITION, NO_DESIGN = -1, 0, 1, 2, 3, 4
FAULT_PROPELLER, FAULT_MOTOR = 0, 1
FAULT_KINDS = ("propeller", "motor")


class FaultParams(NamedTuple):
    """True rotor faults (the actuator stage): one event per rotor at most.

    onset_s (n,) [s] (inf = never); w_final (n,) effectiveness once developed; ramp_s (n,)
    [s] linear ramp from 1 to w_final (0 = a step); kind (n,) int64: FAULT_PROPELLER (thrust
    and drag torque scale by w, the motor keeps its speed) or FAULT_MOTOR (the rotor turns
    at sqrt(w) times its speed, so thrust and torque scale by w; 0 = stopped).
    """

    onset_s: np.ndarray
    w_final: np.ndarray
    ramp_s: np.ndarray
    kind: np.ndarray


class TelemetryParams(NamedTuple):
    """ESC rotor-speed telemetry: sigma_rpm noise, a new sample every ``every`` steps,
    ``delay`` steps late. Off: Measured.rotor_rpm stays NaN."""

    enabled: bool
    sigma_rpm: float
    every: int
    delay: int


class ReconfigParams(NamedTuple):
    """The per-set table of the reconfiguration stage, indexed by the healthy-set index
    (:func:`octoftc.sim.design_table.set_index`; 2^n entries, or 1 when ``enabled`` is False).

    enabled : the loop consults the table (a kind follows the report, or modes.select = "trim")
    known : (2^n,) int64, 1 once the set's designs and mode are installed (written by the engine
        while the loop is paused; the loop only reads it)
    mode : (2^n,) int64, the set's trim-aware mode, or -1: the rank rule (D8)
    """

    enabled: bool
    known: np.ndarray
    mode: np.ndarray


class LoopParams(NamedTuple):
    P: PlantParams
    T: TrajParams
    F: FaultParams
    telem: TelemetryParams
    D: DrydenDiscrete
    dt: float  # s
    n_total: int  # steps of the whole run
    wind_on: bool
    noise_sigma: np.ndarray  # (12,)
    cos_tilt_max: float
    tilt_max_rad: float
    pos_err_max_m: float
    u_max: float  # rpm^2 (inf = none)
    pair_axis: bool  # D9
    t_after: float  # s: metrics "after the climb"
    t_half: float  # s: second-half window
    log_every: int
    rc: ReconfigParams
    dist_onset_s: float  # s: the deterministic air step of [disturbance] acts from t >= dist_onset_s (inf = none)
    dist_air: np.ndarray  # (6,) that step in body axes: wind velocity [m/s], gust angular rates [rad/s]
    real: RealParams = None  # IMU, fixes, estimator, motor electrics (octoftc.sensors.stage; set by engine.prepare)


class LoopState(NamedTuple):
    k: np.ndarray  # (1,) int64 steps flown
    status: np.ndarray  # (1,) int64: RUNNING, DONE or a failure code
    fail_t: np.ndarray  # (1,) s
    fail_idx: np.ndarray  # (1,) int64 state index (non-finite)
    fail_val: np.ndarray  # (1,) the offending value (tilt [rad], error [m], state)
    x: np.ndarray  # (12,) true state
    xn: np.ndarray  # (12,)
    work: RK4Work
    xw: np.ndarray  # Dryden filter state
    wbuf: np.ndarray
    y6: np.ndarray  # (6,) air in the turbulence (earth) frame
    wind_b: np.ndarray  # (6,) air in body axes
    Rt: np.ndarray  # (3, 3)
    rng_wind: np.random.Generator
    rng_noise: np.random.Generator
    rng_telem: np.random.Generator
    meas: Measured
    report: Report
    mode_version: np.ndarray  # (1,) int64: report version the mode was decided for
    ref: np.ndarray  # (11,)
    cout: ControllerOutput
    u: np.ndarray  # (n,) commands [rpm^2]
    u_app: np.ndarray  # (n,) applied speeds squared [rpm^2]
    speed_rpm: np.ndarray  # (n,) motor speeds (lag state) [rpm]
    speed_act: np.ndarray  # (n,) actual rotor speeds (motor faults) [rpm]
    w_true: np.ndarray  # (n,)
    w_plant: np.ndarray  # (n,)
    telem_buf: np.ndarray  # (delay + 1, n)
    f5: np.ndarray  # (5,) scratch: the log's rotor_forces (B W_rep u in [0:4])
    acc: np.ndarray  # metric accumulators (records.ACCUMULATORS)
    clip: np.ndarray  # (n,) int64
    log: np.ndarray  # (N, C): rows [0, i_log) written, the rest never read (np.empty)
    i_log: np.ndarray  # (1,) int64
    pending: np.ndarray  # (1,) int64: the set index the loop paused on (its step resumes after the fdi), or -1
    real: RealState = None  # the realistic sensors' state (octoftc.sensors.stage; set by engine._new_state)


class Context(NamedTuple):
    lp: LoopParams
    ls: LoopState
    cp: object  # controller Params
    cs: object  # controller State
    fp: object  # FDI Params
    fs: object  # FDI State
    ap: object  # allocator Params
    as_: object  # allocator State


class ContextLists(NamedTuple):
    """The container :func:`advance` flies: one ``numba.typed.List`` per field of
    :class:`Context`, item m of each being context m's record (a *borrowed* copy, see
    :func:`record_list`). Built by :func:`octoftc.sim.engine.context_lists`.

    Why a list per record and not one list of Contexts: Numba compiles a typed list's
    methods, and every function that returns or stores a value, for the item's type, and
    LLVM's code generation of a returned or stored aggregate grows faster than its size. A
    whole Context (146 leaves) cost about 28 s of compile per combination of kinds (its list,
    its item access and its borrowed copy; docs/architecture.md); the records' lists are
    compiled once per record type (LoopParams and LoopState once for all kinds, each kind's
    Params and State once) and kept in the disk cache."""
    lp: object
    ls: object
    cp: object
    cs: object
    fp: object
    fs: object
    ap: object
    as_: object


@kernel
def true_effectiveness(t, F, w_out):
    """w_i(t) of the true fault events: 1 before onset, a linear ramp, then w_final."""
    for i in range(F.onset_s.shape[0]):
        t0 = F.onset_s[i]
        if t < t0:
            w_out[i] = 1.0
        elif F.ramp_s[i] > 0.0 and t < t0 + F.ramp_s[i]:
            w_out[i] = 1.0 + (F.w_final[i] - 1.0) * (t - t0) / F.ramp_s[i]
        else:
            w_out[i] = F.w_final[i]


@kernel
def actuators(F, w_true, speed_rpm, u_app, speed_act, w_plant):
    """Apply the true faults to the lagged motor speeds: a ``propeller`` fault scales
    thrust and torque through w (the rotor keeps its speed); a ``motor`` fault turns the
    rotor at sqrt(w) times its speed (u_app *= w), which also changes Omega_r and telemetry."""
    for i in range(w_true.shape[0]):
        if F.kind[i] == FAULT_MOTOR:
            u_app[i] *= w_true[i]
            speed_act[i] = speed_rpm[i] * math.sqrt(w_true[i])
            w_plant[i] = 1.0
        else:
            speed_act[i] = speed_rpm[i]
            w_plant[i] = w_true[i]


# -- the stages of one step, in the order of the module's diagram --------------------------------
# Each stage takes the arrays it reads and writes (its ports), bound once by advance_one, and is
# inlined into it: the step compiles to the same code as one body. Passing whole records instead
# doubles the compile of the loop (LLVM's SROA splits every copy of a record that an inlined
# call's argument makes) and a called stage would count its arrays' references at run time.

@inline_kernel
def air_stage(wind_on, D, x, xw, rng_wind, wbuf, y6, Rt, wind_b, t, dist_onset_s, dist_air):
    """Air: the Dryden gusts y6 (turbulence frame = earth axes), rotated into body axes (wind_b);
    then the deterministic step of [disturbance] (``dist_air``, body axes) from t >= dist_onset_s
    (inf: none): added to the gusts with the wind on, the whole air input with it off (wind_b is
    zero otherwise)."""
    if wind_on:
        dcm_body_from_earth(x[0], x[1], x[2], Rt)
        dryden_step(xw, D, rng_wind, wbuf, y6)
        for i in range(3):
            wind_b[i] = Rt[i, 0] * y6[0] + Rt[i, 1] * y6[1] + Rt[i, 2] * y6[2]
            wind_b[3 + i] = Rt[i, 0] * y6[3] + Rt[i, 1] * y6[4] + Rt[i, 2] * y6[5]
    if t >= dist_onset_s:
        for i in range(6):
            wind_b[i] = (wind_b[i] if wind_on else 0.0) + dist_air[i]


@inline_kernel
def sensors_stage(rp, rs, tp, k, dt, P, x, u_app, w_plant, wind_b, speed_act, sig, rng_noise, rng_telem,
                  telem_buf, meas):
    """Sensors (D4): the flight controller sees x + noise in ``meas.x``, or with an [imu] or a real
    [estimator] (issue 22) the IMU, the fixes and the estimate; ESC rpm telemetry (``tp``) and
    current telemetry (optional), ``delay`` samples late."""
    if rp.on:
        sensors_real(rp, rs, k, dt, x, u_app, w_plant, wind_b, P, sig, rng_noise, meas)
    else:
        xm = meas.x
        for j in range(12):
            xm[j] = x[j] + sig[j] * rng_noise.standard_normal() if sig[j] > 0.0 else x[j]
    if tp.enabled:
        rotor_rpm = meas.rotor_rpm
        n = rotor_rpm.shape[0]
        d = telem_buf.shape[0]
        if k % tp.every == 0:
            slot = (k // tp.every) % d
            for i in range(n):
                noise = tp.sigma_rpm * rng_telem.standard_normal() if tp.sigma_rpm > 0 else 0.0
                telem_buf[slot, i] = speed_act[i] + noise
            old = (k // tp.every - tp.delay) % d
            if k // tp.every >= tp.delay:
                for i in range(n):
                    rotor_rpm[i] = telem_buf[old, i]
    if rp.current_on:  # ESC current telemetry (issue 22), on the rpm telemetry's schedule
        current_telemetry(rp, rs, k, tp.every, tp.delay, speed_act, w_plant, meas.current)


@inline_kernel
def reconfiguration_stage(rc, P, pair_axis, report, mode_version, pending):
    """Reconfiguration: on a new report, the reported set's designs and mode (D8, D9). Returns
    False to pause the loop: the reported set's designs are not installed yet (``pending`` holds
    its index; the engine installs them and the step resumes here)."""
    if report.version[0] != mode_version[0]:
        rep_w = report.w
        hint = -1
        if rc.enabled:
            s_rep = set_index_kernel(rep_w)
            if rc.known[s_rep] == 0:
                pending[0] = s_rep
                return False
            pending[0] = -1
            report.design[0] = s_rep
            hint = rc.mode[s_rep]
        report.mode[0] = decide_mode(P.B, rep_w, P.Ixx, P.Iyy, pair_axis, hint, report.axis)
        mode_version[0] = report.version[0]
    return True


@inline_kernel
def external_commands(u_ext, u_max, u, clip):
    """Rotor commands from outside (a Gymnasium agent) into ``u``, clipped to [0, u_max] [rpm^2];
    each clip counted in ``clip``. Returns the number clipped."""
    nclip = 0
    for i in range(u.shape[0]):
        s = u_ext[i]
        if not (s >= 0.0):  # negative or NaN
            s = 0.0
            clip[i] += 1
            nclip += 1
        elif s > u_max:
            s = u_max
            clip[i] += 1
            nclip += 1
        u[i] = s
    return nclip


@inline_kernel
def actuator_stage(motor, F, tau, dt, u, u_last, u_esc, w_true, speed_rpm, u_app, speed_act, w_plant):
    """Actuators: the commands sent (``u_last``), the motor lag (D5; an open-loop ESC towards the
    speed its voltage gives under the true load), then the true faults."""
    for i in range(u.shape[0]):
        u_last[i] = u[i]
    if motor.open_loop:
        duty_target_sq(motor, u, w_true, F.kind, u_esc)
        motor_lag_step(speed_rpm, u_esc, tau, dt, u_app)
    else:
        motor_lag_step(speed_rpm, u, tau, dt, u_app)
    actuators(F, w_true, speed_rpm, u_app, speed_act, w_plant)


@inline_kernel
def metrics_stage(acc, t, x, ref, mode, nclip, wind_on, y6, t_after, t_half, diag, att_d, speed_act, w_true,
                  rep_w, onset):
    """Books, the metrics (records.ACC_*): error, tilt, modes, saturation, wind and rotor speeds,
    and the FDI scored against the truth (detection, isolation, false alarms, estimate error)."""
    n = w_true.shape[0]
    ex = x[9] - ref[0]
    ey = x[10] - ref[1]
    ez = x[11] - ref[2]
    epos = math.sqrt(ex * ex + ey * ey + ez * ez)
    ct = math.cos(x[0]) * math.cos(x[1])
    tilt = math.acos(min(1.0, max(-1.0, ct)))
    acc[R.ACC_STEPS] += 1.0
    acc[R.ACC_MODE_STEPS + mode] += 1.0
    acc[R.ACC_MODE_LAST] = mode
    if nclip > 0:
        acc[R.ACC_SAT_STEPS] += 1.0
    if wind_on:
        ws = math.sqrt(y6[0] * y6[0] + y6[1] * y6[1] + y6[2] * y6[2])
        gs = math.sqrt(y6[3] * y6[3] + y6[4] * y6[4] + y6[5] * y6[5])
        acc[R.ACC_WIND_MAX] = max(acc[R.ACC_WIND_MAX], ws)
        acc[R.ACC_GUST_MAX] = max(acc[R.ACC_GUST_MAX], gs)
    if t >= t_after:
        acc[R.ACC_N_AFTER] += 1.0
        acc[R.ACC_POS_SQ] += epos * epos
        acc[R.ACC_POS_MAX] = max(acc[R.ACC_POS_MAX], epos)
        acc[R.ACC_Z_SQ] += ez * ez
        for i in range(2):
            acc[R.ACC_S_IN_MAX] = max(acc[R.ACC_S_IN_MAX], abs(diag[i]))
        for i in range(3):
            acc[R.ACC_S_OUT_MAX] = max(acc[R.ACC_S_OUT_MAX], abs(diag[2 + i]))
        acc[R.ACC_R_SUM] += x[8]
        acc[R.ACC_R_ABS_MAX] = max(acc[R.ACC_R_ABS_MAX], abs(x[8]))
        acc[R.ACC_PHID_SUM] += abs(att_d[0])
        acc[R.ACC_THETAD_SUM] += abs(att_d[1])
        acc[R.ACC_TILT_SQ] += tilt * tilt
        acc[R.ACC_TILT_MAX] = max(acc[R.ACC_TILT_MAX], tilt)
    if t >= t_half:
        acc[R.ACC_N_HALF] += 1.0
    for i in range(n):
        om = speed_act[i]
        if t >= t_half:
            acc[R.ACC_ROTOR + i] += om
        acc[R.ACC_ROTOR + n + i] = max(acc[R.ACC_ROTOR + n + i], om)
    fb = R.ACC_FIXED
    for i in range(n):
        faulty = w_true[i] < 1.0
        flag = rep_w[i] < 1.0
        if faulty:
            acc[fb + R.ACC_B_FAULTED * n + i] = 1.0
        if flag and not faulty and acc[fb + R.ACC_B_FLAG * n + i] == 0.0:
            acc[R.ACC_FDI_FALSE] += 1.0
        acc[fb + R.ACC_B_FLAG * n + i] = 1.0 if flag else 0.0
        if faulty and flag and acc[fb + R.ACC_B_DELAY * n + i] < 0.0:
            acc[fb + R.ACC_B_DELAY * n + i] = t - onset[i]
            for j in range(n):
                if j != i and rep_w[j] < 1.0 and w_true[j] >= 1.0:
                    acc[fb + R.ACC_B_WRONG * n + i] = 1.0
        dly = acc[fb + R.ACC_B_DELAY * n + i]
        if dly >= 0.0 and t >= onset[i] + dly + R.FDI_SETTLE_S:
            e = rep_w[i] - w_true[i]  # the decision the allocator uses
            acc[fb + R.ACC_B_ERR_SQ * n + i] += e * e
            acc[fb + R.ACC_B_ERR_N * n + i] += 1.0


@inline_kernel
def log_stage(log, i_log, t, x, xm, ref, cout, u, rep_w, rep_w_hat, P, f5, wind_b, mode, version, speed_act,
              w_true):
    """Books, the log: one row (records.LOG_*) at row ``i_log``; the caller decides when."""
    n = u.shape[0]
    att_d = cout.att_d
    diag = cout.diag
    wrench = cout.wrench
    row = log[i_log[0]]
    row[R.LOG_T] = t
    for j in range(12):
        row[R.LOG_X + j] = x[j]
        row[R.LOG_XM + j] = xm[j]
    for j in range(3):
        row[R.LOG_PD + j] = ref[j]
        row[R.LOG_VD + j] = ref[3 + j]
        row[R.LOG_ATT_D + j] = att_d[j]
    for j in range(5):
        row[R.LOG_DIAG + j] = diag[j]
    rotor_forces(u, rep_w, P, f5)  # B W u with the reported W (plant.dynamics.allocated_wrench)
    for j in range(4):
        row[R.LOG_DEMAND + j] = wrench[j]
        row[R.LOG_UNALLOC + j] = wrench[j] - f5[j]
    for j in range(6):
        row[R.LOG_WIND + j] = wind_b[j]
    row[R.LOG_MODE] = mode
    row[R.LOG_VERSION] = version
    base = R.LOG_FIXED
    for i in range(n):
        row[base + R.LOG_SPEED * n + i] = speed_act[i]
        row[base + R.LOG_W_TRUE * n + i] = w_true[i]
        row[base + R.LOG_FDI_W * n + i] = rep_w[i]
        row[base + R.LOG_FDI_W_HAT * n + i] = rep_w_hat[i]
    i_log[0] += 1


@inline_kernel
def envelope_stage(xn, ref, t1, cos_tilt_max, pos_err_max_m, status, fail_t, fail_idx, fail_val):
    """Envelope: divergence checks on the new state ``xn`` at t1 (non-finite, tilt, position error
    against this step's reference: the next step's differs by v_d dt, < 1 mm). Returns False,
    with ``status`` and the fail_* records set, when the flight has left the envelope."""
    for j in range(12):
        if not math.isfinite(xn[j]):
            status[0] = NON_FINITE
            fail_t[0] = t1
            fail_idx[0] = j
            fail_val[0] = xn[j]
            return False
    ct = math.cos(xn[0]) * math.cos(xn[1])
    if ct < cos_tilt_max:
        status[0] = TILT
        fail_t[0] = t1
        fail_val[0] = math.acos(min(1.0, max(-1.0, ct)))
        return False
    ex = xn[9] - ref[0]
    ey = xn[10] - ref[1]
    ez = xn[11] - ref[2]
    epos = math.sqrt(ex * ex + ey * ey + ez * ez)
    if epos > pos_err_max_m:
        status[0] = POSITION
        fail_t[0] = t1
        fail_val[0] = epos
        return False
    return True


@kernel
def advance_one(h, m, n_steps, u_ext, external):
    """Fly up to ``n_steps`` steps of dt of context ``m`` of ``h`` (the one-item typed List of
    :func:`lists_handle`); returns the steps flown (0 if its run has ended). ``u_ext`` (n,):
    rotor commands [rpm^2], used with ``external``.

    One step is the module's diagram, a named stage call each (the stages above, inlined); the
    kinds' stages are chosen by the type of their Params (:mod:`.registry`). This function is the
    one call :class:`~octoftc.sim.engine.Simulator` makes (its arguments are the lists and an
    index: nothing to copy); :func:`advance` and the environments' step call it per context."""
    # The records are borrowed (octoftc._numba.borrowed: no reference counts; the caller's Contexts
    # own them for the whole call) and bound once, one name a line (bound by one tuple-unpacking
    # assignment, the compiled loop lost the oracle's report writes; JIT off did not: architecture.md).
    # Borrowed again here, although the lists hold borrowed copies: the intrinsic writes a constant
    # NULL meminfo, so LLVM folds every count away (a NULL loaded from a list costs a test each).
    cl = h[0]
    lp = borrowed(cl.lp[m])
    S = borrowed(cl.ls[m])
    cp = borrowed(cl.cp[m])
    cs = borrowed(cl.cs[m])
    fp = borrowed(cl.fp[m])
    fs = borrowed(cl.fs[m])
    ap = borrowed(cl.ap[m])
    as_ = borrowed(cl.as_[m])
    status = S.status
    if status[0] != RUNNING:
        return 0
    P = lp.P
    F = lp.F
    rp = lp.real
    rs = S.real
    dt = lp.dt
    x = S.x
    xn = S.xn
    work = S.work
    ref = S.ref
    k_arr = S.k
    meas = S.meas
    report = S.report
    cout = S.cout
    u = S.u
    u_app = S.u_app
    speed_rpm = S.speed_rpm
    speed_act = S.speed_act
    w_true = S.w_true
    w_plant = S.w_plant
    y6 = S.y6
    wind_b = S.wind_b
    Rt = S.Rt
    xw = S.xw
    wbuf = S.wbuf
    acc = S.acc
    log = S.log
    i_log = S.i_log
    rng_wind = S.rng_wind
    rng_noise = S.rng_noise
    rng_telem = S.rng_telem
    telem_buf = S.telem_buf
    clip = S.clip
    mode_version = S.mode_version
    pending = S.pending
    fail_t = S.fail_t
    fail_idx = S.fail_idx
    fail_val = S.fail_val
    rep_w = report.w
    rep_w_hat = report.w_hat
    rep_mode = report.mode
    rep_version = report.version
    xm = meas.x
    u_last = meas.u_last
    u_esc = rs.u_esc
    sig = lp.noise_sigma
    dist_onset_s = lp.dist_onset_s
    dist_air = lp.dist_air
    onset = F.onset_s
    diag = cout.diag
    att_d = cout.att_d
    flown = 0
    resume = pending[0] >= 0  # the first step resumes after its fdi stage (its designs now installed)
    for _ in range(n_steps):
        k = k_arr[0]
        t = k * dt
        flown += 1
        if resume:
            resume = False
        else:
            true_effectiveness(t, F, w_true)  # faults (true): w_i(t)
            air_stage(lp.wind_on, lp.D, x, xw, rng_wind, wbuf, y6, Rt, wind_b, t, dist_onset_s, dist_air)
            sensors_stage(rp, rs, lp.telem, k, dt, P, x, u_app, w_plant, wind_b, speed_act, sig, rng_noise,
                          rng_telem, telem_buf, meas)
            fdi_step(fp, fs, t, dt, meas, u_last, report)
        if not reconfiguration_stage(lp.rc, P, lp.pair_axis, report, mode_version, pending):
            return flown - 1  # paused: the engine installs the reported set's designs, then resumes
        mode = rep_mode[0]
        reference(t, lp.T, ref)  # guidance
        if external:
            nclip = external_commands(u_ext, lp.u_max, u, clip)
        else:
            controller_step(cp, cs, t, dt, meas, ref, report, cout)
            nclip = allocator_step(ap, as_, report, cout, lp.u_max, u, clip)
        actuator_stage(rp.motor, F, P.motor_tau, dt, u, u_last, u_esc, w_true, speed_rpm, u_app, speed_act,
                       w_plant)
        metrics_stage(acc, t, x, ref, mode, nclip, lp.wind_on, y6, lp.t_after, lp.t_half, diag, att_d, speed_act,
                      w_true, rep_w, onset)
        if lp.log_every > 0 and k % lp.log_every == 0 and i_log[0] < log.shape[0]:
            log_stage(log, i_log, t, x, xm, ref, cout, u, rep_w, rep_w_hat, P, S.f5, wind_b, mode,
                      rep_version[0], speed_act, w_true)
        rk4_step(x, u_app, w_plant, wind_b, P, dt, work, xn)  # plant: RK4, input and air held over the step
        k_arr[0] = k + 1
        if not envelope_stage(xn, ref, t + dt, lp.cos_tilt_max, lp.pos_err_max_m, status, fail_t, fail_idx,
                              fail_val):
            return flown
        for j in range(12):
            x[j] = xn[j]
        if k + 1 >= lp.n_total:
            status[0] = DONE
            fail_t[0] = t + dt
            return flown
    return flown


@kernel
def advance(h, n_steps, u_ext, external):
    """Fly up to ``n_steps`` steps of every context (a run stops early when it ends).

    h : the one-item typed List holding the :class:`ContextLists` (:func:`lists_handle`)
    u_ext : (m, n) rotor commands [rpm^2] for context m, used with ``external``
    Returns the steps flown by the first context.
    """
    flown0 = 0
    for m in range(len(h[0].ls)):
        flown = advance_one(h, m, n_steps, u_ext[m], external)
        if m == 0:
            flown0 = flown
    return flown0


@kernel
def record_list(r):
    """A ``numba.typed.List`` holding a *borrowed* copy of record ``r`` (one field of a
    :class:`ContextLists`): the caller must keep ``r`` itself alive as long as the list
    (Simulator, BatchSimulator and the environments' core do: they own the contexts).

    Borrowed (:func:`octoftc._numba.borrowed`) so that taking a record out of the list, once
    per record per call of :func:`advance`, does not reference-count its arrays. Built in
    compiled code so that the list's methods for the record's type are compiled once and kept
    in the disk cache: ``numba.typed.List.append`` from Python compiles them afresh in every
    process (not cached by Numba; docs/benchmarks/loop_stages.md)."""
    lst = List()
    lst.append(borrowed(r))
    return lst


@kernel
def record_list_append(lst, r):
    """Append a borrowed copy of record ``r`` (of the list's item type; the caller keeps
    ``r`` alive) to a list made by :func:`record_list`."""
    lst.append(borrowed(r))


@kernel
def lists_handle(cl):
    """A one-item ``numba.typed.List`` holding ``cl`` (a :class:`ContextLists`): what Python
    passes to :func:`advance_one` and :func:`advance`. One typed List is unboxed per call
    (about 0.4 us each: eight lists passed as a tuple cost about 3 us more per call of
    ``Simulator.advance``); its item, a tuple of eight list pointers, is small to compile."""
    lst = List()
    lst.append(cl)
    return lst
