"""Rigid-body residual front end shared by the model-based detectors (``kalman``, ``smo``).

From the measured 12-state and the rotor commands it forms, every step, the *filtered
measured wrench* y (4,) = (F_z, L, M, N) [N, N m] that the rotors must have produced, and the
filtered regressor u_f (n,) [rpm^2] such that, for effectiveness w,

    y ~= B diag(u_f) w            (eq. (1) rows 6-9 solved for the rotor wrench, eq. (7), (28))

with (rows of eq. (1), E2, air terms D1-D2 with still air, gyroscopic term of eq. (8))

    L = Ixx p' - (Iyy - Izz) q r - J_r q Omega_r + D_r,x p
    M = Iyy q' - (Izz - Ixx) p r + J_r p Omega_r + D_r,y q
    N = Izz r' - (Ixx - Iyy) p q + D_r,z r
    F_z = m (W' - U q + p V - g cos(theta) cos(phi)) + D_t,z W

The derivatives are first differences of the measured rates and body velocity over one step,
paired with the commands that acted over that step (``u_cmd`` = ``meas.u_last``) and the known
terms at the step's midpoint. y and u_f pass through the *same* first-order low-pass filter
(time constant ``tau``), so the regression holds for the filtered signals ("filtered
regressor"): differentiation noise of the measured rates (sigma / dt) becomes about
sigma / tau. Unknown to it (and so part of the residual): wind and gusts (D1), sensor noise.

Omega_r uses the rotor-speed telemetry where it is finite, else the commanded speeds.

With a motor lag (the vehicle's ``motor_time_constant_s`` tau_m > 0, D5) the rotors do not
produce the commands at once: :func:`lag_input` runs the plant's own first-order lag model
(``plant.dynamics.motor_lag_step``, exact over dt) on the commands and gives the speeds squared
that acted over the last step, which the kalman detector uses in place of the commands (the
*lag-aware regressor*, issue 22; docs/model.md section 7). With tau_m = 0 it returns the commands
themselves, so the paper's vehicle is detected exactly as before.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from pydantic import Field

from .._numba import inline_kernel, kernel
from ..scenarios.stage_config import StageConfig



class TotalLossTestConfig(StageConfig):
    """The fields of the fast total-loss test (:func:`total_loss_test`) in the ``[fdi]`` table of
    the detectors that run it (``kalman``, ``smo``; the reasoning is in the kalman docstring)."""

    total_glr: float = Field(200.0, ge=0.0, le=1e12, allow_inf_nan=False, description=(
        "fast total-loss test: chi-square of the unfiltered residual a single rotor's loss must explain "
        "(0 disables the test)"))
    total_fit_min: float = Field(0.8, gt=0.0, le=1.0, allow_inf_nan=False, description=(
        "fast total-loss test: share of the unfiltered chi-square that rotor must explain"))
    total_dwell_s: float = Field(0.002, ge=0.0, le=0.1, allow_inf_nan=False, description=(
        "fast total-loss test: persistence [s] (1 step = the first data the fault touches)"))
    sigma_raw_F_N: float = Field(0.94, gt=0.0, le=100.0, allow_inf_nan=False, description=(
        "noise std of the unfiltered F_z row [N] (m sqrt(2) sigma_W / dt, D4)"))
    sigma_raw_LM_Nm: float = Field(0.011, gt=0.0, le=10.0, allow_inf_nan=False, description=(
        "noise std of the unfiltered L and M rows [N m] (I sqrt(2) sigma_pq / dt)"))
    sigma_raw_N_Nm: float = Field(0.014, gt=0.0, le=10.0, allow_inf_nan=False, description=(
        "noise std of the unfiltered N row [N m] (Izz sqrt(2) sigma_r / dt)"))


class TotalLossParams(NamedTuple):
    """The fast total-loss test's constants (:func:`build_total_loss`)."""

    r2_raw: np.ndarray  # (4,) floor of the unfiltered residual's variance per row (F_z, L, M, N)
    glr: float  # total_glr (0 = the test is off)
    fit_min: float  # total_fit_min
    n_total: int  # total_dwell_s in steps (at least 1)


class TotalLossState(NamedTuple):
    """The fast total-loss test's state: the detector writes ``e_raw`` each step."""

    e_raw: np.ndarray  # (4,) unfiltered residual of the step
    var_raw: np.ndarray  # (4,) its running variance
    r_inv2_raw: np.ndarray  # (4,) 1 / (r2_raw + var_raw)
    d_raw: np.ndarray  # (n,) single-rotor fits of e_raw
    J_raw: np.ndarray  # (n,)
    count: np.ndarray  # (n,) int64 dwell counters


def build_total_loss(config: TotalLossTestConfig, dt: float) -> TotalLossParams:
    """The test's constants for step ``dt`` [s]: the noise floors squared per row and the
    persistence in steps."""
    r2_raw = np.array([config.sigma_raw_F_N, config.sigma_raw_LM_Nm, config.sigma_raw_LM_Nm,
                       config.sigma_raw_N_Nm]) ** 2
    return TotalLossParams(r2_raw=r2_raw, glr=config.total_glr, fit_min=config.total_fit_min,
                           n_total=max(1, int(math.ceil(config.total_dwell_s / dt - 1e-9))))


def init_total_loss(tp: TotalLossParams, n: int) -> TotalLossState:
    return TotalLossState(e_raw=np.zeros(4), var_raw=np.zeros(4), r_inv2_raw=1.0 / tp.r2_raw, d_raw=np.zeros(n),
                          J_raw=np.zeros(n), count=np.zeros(n, np.int64))


@inline_kernel
def total_loss_variance(tp, ts, a_var):
    """Update the running variance of ``e_raw`` (while no rotor is being isolated)."""
    for j in range(4):
        er = ts.e_raw[j]
        ts.var_raw[j] += a_var * (er * er - ts.var_raw[j])
        ts.r_inv2_raw[j] = 1.0 / (tp.r2_raw[j] + ts.var_raw[j])


class FrontParams(NamedTuple):
    B: np.ndarray  # (4, n) N / rpm^2, N m / rpm^2
    mass: float
    Ixx: float
    Iyy: float
    Izz: float
    g: float
    Jr: float
    Dr: np.ndarray  # (3,)
    Dtz: float
    spin: np.ndarray  # (n,)
    rpm_to_radps: float
    alpha: float  # LPF coefficient dt / (tau + dt)
    dt: float
    lag: float  # exp(-dt / tau_m) of the motor lag model (lag_input); 0 = no lag (the commands act at once)


class FrontState(NamedTuple):
    x_prev: np.ndarray  # (12,)
    y: np.ndarray  # (4,) filtered wrench
    u_f: np.ndarray  # (n,) filtered regressor
    y_raw: np.ndarray  # (4,) the unfiltered wrench of the last step (first differences)
    started: np.ndarray  # (1,) int64: number of steps seen
    om_hat: np.ndarray  # (n,) the lag model's rotor speeds [rpm] (lag_input)
    u_m: np.ndarray  # (n,) the lag model's speeds squared that acted over the last step [rpm^2]


def build_front(plant, dt: float, tau: float) -> FrontParams:
    """Front-end parameters from a :class:`octoftc.plant.dynamics.PlantParams`."""
    return FrontParams(B=np.ascontiguousarray(plant.B, dtype=float), mass=float(plant.mass), Ixx=float(plant.Ixx),
                       Iyy=float(plant.Iyy), Izz=float(plant.Izz), g=float(plant.g), Jr=float(plant.Jr),
                       Dr=np.asarray(plant.Dr, dtype=float).copy(), Dtz=float(plant.Dt[2]),
                       spin=np.asarray(plant.spin, dtype=float).copy(), rpm_to_radps=float(plant.rpm_to_radps),
                       alpha=float(dt / (tau + dt)), dt=float(dt),
                       lag=math.exp(-dt / plant.motor_tau) if plant.motor_tau > 0.0 else 0.0)


def init_front(fp: FrontParams) -> FrontState:
    n = fp.B.shape[1]
    return FrontState(x_prev=np.zeros(12), y=np.zeros(4), u_f=np.zeros(n), y_raw=np.zeros(4),
                      started=np.zeros(1, np.int64), om_hat=np.zeros(n), u_m=np.zeros(n))


@inline_kernel
def lag_input(fp, fs, u_cmd):
    """The rotor input [rpm^2] that acted over the last step: with a motor lag, the lag model's
    speeds squared (the plant's convention: the speed at the step's start, then the step of
    tau_m dOmega/dt = Omega_cmd - Omega with the command ``u_cmd``); without, ``u_cmd`` itself.
    Call once per step, before :func:`front_step`. The model starts at the first command."""
    if fp.lag <= 0.0:
        return u_cmd
    n = u_cmd.shape[0]
    om = fs.om_hat
    um = fs.u_m
    if fs.started[0] == 0:
        for i in range(n):
            om[i] = math.sqrt(u_cmd[i]) if u_cmd[i] > 0.0 else 0.0
    a = fp.lag
    for i in range(n):
        um[i] = om[i] * om[i]
        c = math.sqrt(u_cmd[i]) if u_cmd[i] > 0.0 else 0.0
        om[i] = c + (om[i] - c) * a
    return um


@inline_kernel
def front_step(fp, fs, x, rotor_rpm, u_cmd):
    """Advance the filters by one step (module docstring). Returns False on the first call
    (no difference yet: y and u_f are initialised to the hover balance of the commands)."""
    n = u_cmd.shape[0]
    B = fp.B
    if fs.started[0] == 0:
        for j in range(12):
            fs.x_prev[j] = x[j]
        for i in range(n):
            fs.u_f[i] = u_cmd[i]
        for j in range(4):
            s = 0.0
            for i in range(n):
                s += B[j, i] * u_cmd[i]
            fs.y[j] = s
            fs.y_raw[j] = s
        fs.started[0] = 1
        return False
    xp = fs.x_prev
    y = fs.y
    u_f = fs.u_f
    spin = fp.spin
    Dr = fp.Dr
    Ixx, Iyy, Izz, Jr = fp.Ixx, fp.Iyy, fp.Izz, fp.Jr
    idt = 1.0 / fp.dt
    phi = 0.5 * (x[0] + xp[0])
    th = 0.5 * (x[1] + xp[1])
    U = 0.5 * (x[3] + xp[3])
    V = 0.5 * (x[4] + xp[4])
    W = 0.5 * (x[5] + xp[5])
    p = 0.5 * (x[6] + xp[6])
    q = 0.5 * (x[7] + xp[7])
    r = 0.5 * (x[8] + xp[8])
    om_r = 0.0
    for i in range(n):
        rpm = rotor_rpm[i]
        if math.isfinite(rpm):
            om_r += spin[i] * abs(rpm)
        elif u_cmd[i] > 0.0:
            om_r += spin[i] * math.sqrt(u_cmd[i])
    om_r *= fp.rpm_to_radps
    Lr = Ixx * (x[6] - xp[6]) * idt - (Iyy - Izz) * q * r - Jr * q * om_r + Dr[0] * p
    Mr = Iyy * (x[7] - xp[7]) * idt - (Izz - Ixx) * p * r + Jr * p * om_r + Dr[1] * q
    Nr = Izz * (x[8] - xp[8]) * idt - (Ixx - Iyy) * p * q + Dr[2] * r
    Fr = fp.mass * ((x[5] - xp[5]) * idt - U * q + p * V - fp.g * math.cos(th) * math.cos(phi)) + fp.Dtz * W
    yr = fs.y_raw
    yr[0] = Fr
    yr[1] = Lr
    yr[2] = Mr
    yr[3] = Nr
    a = fp.alpha
    y[0] += a * (Fr - y[0])
    y[1] += a * (Lr - y[1])
    y[2] += a * (Mr - y[2])
    y[3] += a * (Nr - y[3])
    for i in range(n):
        u_f[i] += a * (u_cmd[i] - u_f[i])
    for j in range(12):
        xp[j] = x[j]
    return True


@inline_kernel
def single_rotor_fit(B, u_f, e, r_inv2, delta, J):
    """Single-rotor explanation of a wrench residual e (4,): for each rotor i, the least
    squares change delta_i of its effectiveness with e ~= h_i delta_i (h_i = B[:, i] u_f[i]),
    weighted by r_inv2 (4,) = 1 / sigma_row^2, and the chi-square it explains
    J_i = (h_i' R^-1 e)^2 / (h_i' R^-1 h_i) (the generalised likelihood ratio of a fault of
    rotor i, Willsky & Jones 1976). Returns E = e' R^-1 e (the total chi-square)."""
    n = u_f.shape[0]
    E = 0.0
    for j in range(4):
        E += e[j] * e[j] * r_inv2[j]
    for i in range(n):
        a = 0.0
        c = 0.0
        for j in range(4):
            h = B[j, i] * u_f[i]
            a += h * e[j] * r_inv2[j]
            c += h * h * r_inv2[j]
        if c > 0.0:
            delta[i] = a / c
            J[i] = a * a / c
        else:
            delta[i] = 0.0
            J[i] = 0.0
    return E


@inline_kernel
def total_loss_test(tp, ts, B, u_cmd, w, rep_w, w_total):
    """The fast total-loss test on the *unfiltered* wrench residual of one step, shared by the
    model-based detectors (``kalman``, ``smo``; the reasoning and the thresholds are in the
    ``kalman`` module docstring).

    ``ts.e_raw`` (4,), written by the detector = the first-difference rotor wrench minus the
    model with its estimate w (n,) and its wind bias; ``ts.r_inv2_raw`` = 1 / (its noise floor +
    running variance). Rotor i counts a step when it is the argmax of the single-rotor chi-square
    J_raw (:func:`single_rotor_fit` with the commands ``u_cmd``), is not reported lost yet
    (``rep_w[i] > 0``), its one-step estimate w_i + delta_i is below the decision layer's
    ``w_total``, J_raw,i > ``tp.glr`` and J_raw,i >= ``tp.fit_min`` x the step's chi-square.

    Returns (counting, declared): whether any rotor counted this step, and the rotor whose count
    reached ``tp.n_total`` steps in a row this step (-1 if none): the detector then asserts TOTAL
    (``DecisionState.total_now``) and adapts its own estimate.
    """
    d_raw = ts.d_raw
    J_raw = ts.J_raw
    tot_count = ts.count
    total_glr = tp.glr
    total_fit_min = tp.fit_min
    n_total = tp.n_total
    n = w.shape[0]
    Er = single_rotor_fit(B, u_cmd, ts.e_raw, ts.r_inv2_raw, d_raw, J_raw)
    rmax = 0
    for i in range(n):
        if J_raw[i] > J_raw[rmax]:
            rmax = i
    counting = False
    declared = -1
    for i in range(n):
        if (i == rmax and rep_w[i] > 0.0 and w[i] + d_raw[i] < w_total
                and J_raw[i] > total_glr and J_raw[i] >= total_fit_min * Er):
            tot_count[i] += 1
            counting = True
        else:
            tot_count[i] = 0
        if tot_count[i] == n_total:
            declared = i
    return counting, declared


@kernel
def clip_fit(delta, J, i, wi):
    """Constrain the single-rotor fit to w_i + delta_i <= 1 (+0.01): chi-square reduction of the
    clipped change, 2 d a - d^2 c = J (2 d / delta - (d / delta)^2)."""
    d = delta[i]
    lim = 1.01 - wi
    if d > lim:
        if d <= 0.0 or lim <= 0.0:
            J[i] = 0.0
            delta[i] = 0.0
        else:
            ratio = lim / d
            J[i] = J[i] * (2.0 * ratio - ratio * ratio)
            delta[i] = lim


@inline_kernel
def isolation_fits(B, u_f, e, e_slow, r_inv2, w, delta, J, d_slow, J_slow):
    """Both single-rotor fits of one step in one pass (the residual e and its average e_slow),
    each constrained to -0.01 <= w_i + delta_i <= 1.01 (the chi-square explained by the clipped
    change, as in :func:`clip_fit`), and their maximisers.

    One call per step on purpose: in the compiled loop every call that passes arrays costs a
    pair of reference-count updates per array, which dominated the cost of a helper per rotor.

    Returns
    -------
    (E, Es, imax, smax) : total chi-square of e and of e_slow, argmax_i J_i, argmax_i J_slow,i
    """
    n = u_f.shape[0]
    E = 0.0
    Es = 0.0
    for j in range(4):
        E += e[j] * e[j] * r_inv2[j]
        Es += e_slow[j] * e_slow[j] * r_inv2[j]
    imax = 0
    smax = 0
    for i in range(n):
        a = 0.0
        a_s = 0.0
        c = 0.0
        ui = u_f[i]
        for j in range(4):
            h = B[j, i] * ui
            hr = h * r_inv2[j]
            a += hr * e[j]
            a_s += hr * e_slow[j]
            c += h * hr
        lim = 1.01 - w[i]
        lo = min(-0.01 - w[i], -1e-6)
        d = 0.0
        Ji = 0.0
        ds = 0.0
        Jsi = 0.0
        if c > 0.0:
            d = a / c
            Ji = a * d
            ds = a_s / c
            Jsi = a_s * ds
            if d > lim:
                if d <= 0.0 or lim <= 0.0:
                    d = 0.0
                    Ji = 0.0
                else:
                    ratio = lim / d
                    Ji *= 2.0 * ratio - ratio * ratio
                    d = lim
            elif d < lo:
                ratio = lo / d
                Ji *= 2.0 * ratio - ratio * ratio
                d = lo
            if ds > lim:
                if ds <= 0.0 or lim <= 0.0:
                    ds = 0.0
                    Jsi = 0.0
                else:
                    ratio = lim / ds
                    Jsi *= 2.0 * ratio - ratio * ratio
                    ds = lim
            elif ds < lo:
                ratio = lo / ds
                Jsi *= 2.0 * ratio - ratio * ratio
                ds = lo
        delta[i] = d
        J[i] = Ji
        d_slow[i] = ds
        J_slow[i] = Jsi
        if Ji > J[imax]:
            imax = i
        if Jsi > J_slow[smax]:
            smax = i
    return E, Es, imax, smax


@kernel
def joint_total_loss_fit(B, u_cmd, w, rep_w, e_raw, r_inv2_raw, cand, gate):
    """The best explanation of the unfiltered residual by the *simultaneous total loss* of a set
    of rotors (the multi-rotor hypothesis of the fast total-loss test).

    Under the hypothesis "the rotors of S are lost" the step's residual is
    e_raw + sum_{i in S} h_i with h_i = B[:, i] u_cmd[i] w[i]: a total loss removes the rotor's
    whole modelled contribution, so each hypothesis has no free parameter and they are compared by
    their chi-square C_S = ||e_raw + H_S 1||^2_R alone (a multiple-hypothesis GLR over the 2^m - 1
    sets of the m candidates). The candidates are the rotors whose column is not zero
    (``u_cmd[i] w[i] > 0``: a rotor that is not spun explains nothing), *including* the rotors
    already reported lost: while the estimate w of a just-reported rotor still carries its old
    contribution, the residual is explained by that rotor, not by a set of its healthy neighbours
    (``rep_w`` is kept in the signature for the callers; the caller decides what a set that holds
    reported rotors means). Enumerated in Gray-code order: one column added or removed per set, 4 rows
    each, at most 255 sets for 8 rotors.

    ``cand`` (n,) int64 is scratch. The sets are enumerated only when E > ``gate`` (the test's
    threshold: no set can then reduce the chi-square by more than it), so that a healthy step
    costs the four products of E. Returns (E, C_best, mask, C_second, mask_second): the total
    chi-square of e_raw, the best set's chi-square and its rotor bit mask (bit i = rotor i; 0
    when there is no candidate, E <= gate, or no set lowers the chi-square), and the same for the
    runner-up set (the two are told apart by C_second - C_best).
    """
    n = u_cmd.shape[0]
    E = 0.0
    for j in range(4):
        E += e_raw[j] * e_raw[j] * r_inv2_raw[j]
    best = E
    best_mask = 0
    second = E
    second_mask = 0
    if E <= gate:
        return E, best, best_mask, second, second_mask
    m = 0
    for i in range(n):
        if u_cmd[i] * w[i] > 0.0:
            cand[m] = i
            m += 1
    r0 = e_raw[0]
    r1 = e_raw[1]
    r2 = e_raw[2]
    r3 = e_raw[3]
    gray = 0
    for k in range(1, 1 << m):
        # the bit that changes between Gray codes k - 1 and k: the lowest set bit of k
        b = 0
        while ((k >> b) & 1) == 0:
            b += 1
        i = cand[b]
        hi = u_cmd[i] * w[i]
        sgn = 1.0
        if (gray >> b) & 1:
            sgn = -1.0
        gray ^= 1 << b
        f = sgn * hi
        r0 += f * B[0, i]
        r1 += f * B[1, i]
        r2 += f * B[2, i]
        r3 += f * B[3, i]
        C = r0 * r0 * r_inv2_raw[0] + r1 * r1 * r_inv2_raw[1] + r2 * r2 * r_inv2_raw[2] + r3 * r3 * r_inv2_raw[3]
        if C < second:
            mm = 0
            for bb in range(m):
                if (gray >> bb) & 1:
                    mm |= 1 << cand[bb]
            if C < best:
                second = best
                second_mask = best_mask
                best = C
                best_mask = mm
            else:
                second = C
                second_mask = mm
    return E, best, best_mask, second, second_mask


@kernel
def joint_set_fit(B, u, w, rep_w, e, r_inv2, cand, gate):
    """The best explanation of a (filtered) residual by a *common loss of a set of rotors*.

    Hypothesis "the rotors of S lose the same share alpha > 0 of their modelled contribution":
    e ~= -alpha h_S, h_S = sum_{i in S} B[:, i] u[i] w[i]. Each hypothesis has one free parameter,
    as the single-rotor fit (:func:`single_rotor_fit`, the sets of one rotor), so they are compared
    by the chi-square they explain, J_S = (h_S' R^-1 e)^2 / (h_S' R^-1 h_S) when h_S' R^-1 e < 0
    (a loss; else 0). On the low-passed residual a total loss at t0 appears as
    -(1 - exp(-(t - t0) / tau)) h_S: a common share, which this fit follows through the filter's
    transient. The candidates, the Gray-code enumeration and the gate are those of
    :func:`joint_total_loss_fit`.

    Returns (E, J_best, mask, J_second, mask_second): the total chi-square of e, the best set's
    explained chi-square and its bit mask (0 when E <= gate or there is no candidate), and the
    same for the runner-up set.
    """
    n = u.shape[0]
    E = 0.0
    for j in range(4):
        E += e[j] * e[j] * r_inv2[j]
    best = 0.0
    best_mask = 0
    second = 0.0
    second_mask = 0
    if E <= gate:
        return E, best, best_mask, second, second_mask
    m = 0
    for i in range(n):
        if u[i] * w[i] > 0.0:
            cand[m] = i
            m += 1
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    gray = 0
    for k in range(1, 1 << m):
        b = 0
        while ((k >> b) & 1) == 0:
            b += 1
        i = cand[b]
        hi = u[i] * w[i]
        if (gray >> b) & 1:
            hi = -hi
        gray ^= 1 << b
        s0 += hi * B[0, i]
        s1 += hi * B[1, i]
        s2 += hi * B[2, i]
        s3 += hi * B[3, i]
        a = (s0 * e[0] * r_inv2[0] + s1 * e[1] * r_inv2[1] + s2 * e[2] * r_inv2[2] + s3 * e[3] * r_inv2[3])
        c = s0 * s0 * r_inv2[0] + s1 * s1 * r_inv2[1] + s2 * s2 * r_inv2[2] + s3 * s3 * r_inv2[3]
        if a < 0.0 and c > 0.0:
            J = a * a / c
            alpha = -a / c
            if alpha > 1.01:  # no more than the whole contribution (the chi-square of the clipped share)
                ratio = 1.01 / alpha
                J *= 2.0 * ratio - ratio * ratio
            if J > second:
                mm = 0
                for bb in range(m):
                    if (gray >> bb) & 1:
                        mm |= 1 << cand[bb]
                if J > best:
                    second = best
                    second_mask = best_mask
                    best = J
                    best_mask = mm
                else:
                    second = J
                    second_mask = mm
    return E, best, best_mask, second, second_mask
