"""``smo``: sliding-mode observer with equivalent output injection (Alwi & Edwards lineage).

Inputs used: the measured 12-state (``meas.x``: p, q, r, U, V, W, phi, theta), the commands
that acted over the last step (``u_cmd`` = ``meas.u_last``) and, where finite, the rotor-speed
telemetry (only for the gyroscopic term and the isolation of ``motor`` faults). Nothing from the
true plant.

Observer (Edwards & Spurgeon 1998 ch. 6; Alwi, Edwards & Tan 2011 "Fault Detection and
Fault-Tolerant Control Using Sliding Modes", sec. 4.2 and eq. (4.24)): on the measured momenta
z = (m W, Ixx p, Iyy q, Izz r) [N s, N m s], with the known rigid-body terms f0 (the rows of
:mod:`octoftc.estimation.residual`) and the current fault estimate w_est,

    z_hat' = f0(x) + B diag(u_cmd) w_est + nu,     nu_j = rho_j e_j / (|e_j| + phi_j),   e = z - z_hat

Once sliding (e ~ 0), the equivalent output injection nu_eq (nu through a low-pass of time
constant ``tau_eq_s``) equals the unknown part of the rotor wrench:

    nu_eq ~= B diag(u) (w - w_est) + d            (d: wind and gust forces, D1)

which is the fault reconstruction of Alwi-Edwards (there f_hat = (left inverse) nu_eq). With
n = 8 rotors and 4 outputs the left inverse is not unique; as in the ``kalman`` detector, the
reconstruction is sparse: the one rotor whose column explains nu_eq (constrained single-rotor
likelihood ratio on nu_eq, normalised by its running variance; a slow test on a further
low-pass for partial faults) is isolated, and an adaptive law drives its estimate

    w_est,i' = delta_i / tau_adapt        (delta_i: the single-rotor fit of nu_eq)

while the test holds, so that nu_eq -> 0. The discrete observer (dt = 1 ms) uses a boundary
layer phi_j = rho_j dt / kappa (linear gain kappa / dt inside it) so that the injection does not
chatter at the sample rate; rho_j bounds the fault the observer can hold in sliding.

Isolability is the same as for ``kalman`` (see its docstring): one fault at a time from motion;
pairs of opposite same-spin rotors are indistinguishable; telemetry isolates ``motor`` faults.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from pydantic import ConfigDict, Field

from .._numba import inline_kernel
from ..plant.dynamics import plant_params
from .decision import (DecisionConfig, DecisionParams, DecisionState, build_decision, decide, init_decision)
from .residual import (TotalLossParams, TotalLossState, TotalLossTestConfig, build_total_loss, init_total_loss,
                       isolation_fits, total_loss_test, total_loss_variance)

KIND = "smo"


def _f(lo, hi, default, desc, lo_open=True):
    return Field(default, gt=lo, le=hi, allow_inf_nan=False, description=desc) if lo_open else \
        Field(default, ge=lo, le=hi, allow_inf_nan=False, description=desc)


class Config(TotalLossTestConfig):
    """``[fdi]`` table of ``kind = "smo"`` (with the fast total-loss test's fields,
    :class:`~octoftc.estimation.residual.TotalLossTestConfig`)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: str = Field("smo", pattern="^smo$")
    rho_F_N: float = _f(0.0, 1e3, 4.0, "injection gain of the m W row [N]")
    rho_LM_Nm: float = _f(0.0, 1e2, 0.8, "injection gain of the L, M rows [N m]")
    rho_N_Nm: float = _f(0.0, 1e2, 0.1, "injection gain of the N row [N m]")
    kappa: float = _f(0.0, 1.0, 0.5, "boundary layer phi = rho dt / kappa (discrete gain kappa/dt)")
    tau_eq_s: float = _f(0.0, 0.2, 0.008, "low-pass giving the equivalent injection [s]")
    sigma_F_N: float = _f(0.0, 100.0, 0.15, "noise floor of the F_z row [N]")
    sigma_LM_Nm: float = _f(0.0, 10.0, 0.004, "noise floor of the L and M rows [N m]")
    sigma_N_Nm: float = _f(0.0, 10.0, 0.003, "noise floor of the N row [N m]")
    glr_threshold: float = _f(0.0, 1e9, 60.0, "chi-square of nu_eq a single rotor must explain")
    fit_min: float = _f(0.0, 1.0, 0.6, "share of the chi-square that rotor must explain")
    tau_slow_s: float = _f(0.0, 5.0, 0.4, "low-pass of nu_eq for the slow test (partial faults) [s]")
    glr_slow_threshold: float = _f(0.0, 1e9, 1.6, "chi-square of the slow nu_eq to isolate a rotor")
    isolation_dwell_s: float = _f(0.0, 1.0, 0.004, "persistence of the isolation test [s]", lo_open=False)
    tau_adapt_s: float = _f(0.0, 10.0, 0.004, "time constant of the adaptive law of the isolated rotor [s]")
    lock_s: float = _f(0.0, 10.0, 0.1, "after a rotor is isolated, no other one is for this long (one fault at a time) "
                                       "[s]",
                       lo_open=False)
    tau_track_s: float = _f(0.0, 100.0, 0.1, "time constant of the adaptive law once a rotor is isolated [s]")
    tau_bias_s: float = _f(0.0, 100.0, 1.0, "time constant of the bias (wind) estimate of nu_eq [s]")
    tau_var_s: float = _f(0.0, 100.0, 2.0, "time constant of the running variance of nu_eq [s]")
    telemetry_ratio_on: float = _f(0.0, 1.0, 0.9, "telemetry (rpm/command)^2 below this isolates a motor fault")
    decision: DecisionConfig = DecisionConfig()


class Params(NamedTuple):
    B: np.ndarray
    mass: float
    Ixx: float
    Iyy: float
    Izz: float
    g: float
    Jr: float
    Dr: np.ndarray
    Dtz: float
    spin: np.ndarray
    rpm_to_radps: float
    rho: np.ndarray  # (4,)
    phi: np.ndarray  # (4,)
    a_eq: float
    a_slow: float
    a_bias: float
    a_var: float
    k_adapt: float  # dt / tau_adapt (<= 1)
    k_track: float
    n_lock: int
    r2: np.ndarray  # (4,)
    glr: float
    glr_slow: float
    fit_min: float
    n_iso: int
    tel_on: float
    dec: DecisionParams
    tl: TotalLossParams  # the fast total-loss test


class State(NamedTuple):
    z_hat: np.ndarray  # (4,) observer state
    nu: np.ndarray  # (4,) injection of the last step
    nu_eq: np.ndarray  # (4,)
    nu_slow: np.ndarray  # (4,)
    bias: np.ndarray  # (4,)
    var: np.ndarray  # (4,)
    r_inv2: np.ndarray  # (4,)
    f0: np.ndarray  # (4,) known terms of the last step
    e: np.ndarray  # (4,) scratch (bias-free injection)
    w: np.ndarray  # (n,) fault estimate w_est
    delta: np.ndarray
    J: np.ndarray
    d_slow: np.ndarray
    J_slow: np.ndarray
    iso_count: np.ndarray  # (n,) int64
    active: np.ndarray  # (n,) int64: 1 once isolated (the adaptive law keeps tracking it)
    tel_count: np.ndarray  # (n,) int64
    started: np.ndarray  # (1,) int64
    lock: np.ndarray  # (2,) int64: [steps left, locked rotor]
    stat: np.ndarray  # (2,) [J_slow max, J max]
    dec: DecisionState
    z_prev: np.ndarray  # (4,) measured momenta of the last step (fast total-loss test)
    tl: TotalLossState  # the fast total-loss test


def build(config: Config, vehicle, dt: float, B) -> Params:
    P = plant_params(vehicle)
    rho = np.array([config.rho_F_N, config.rho_LM_Nm, config.rho_LM_Nm, config.rho_N_Nm])
    r2 = np.array([config.sigma_F_N, config.sigma_LM_Nm, config.sigma_LM_Nm, config.sigma_N_Nm]) ** 2
    return Params(B=np.ascontiguousarray(B, dtype=float), mass=float(P.mass), Ixx=float(P.Ixx), Iyy=float(P.Iyy),
                  Izz=float(P.Izz), g=float(P.g), Jr=float(P.Jr), Dr=np.asarray(P.Dr, float).copy(), Dtz=float(P.Dt[2]),
                  spin=np.asarray(P.spin, float).copy(), rpm_to_radps=float(P.rpm_to_radps), rho=rho,
                  phi=rho * dt / config.kappa, a_eq=dt / (config.tau_eq_s + dt), a_slow=dt / (config.tau_slow_s + dt),
                  a_bias=dt / (config.tau_bias_s + dt), a_var=dt / (config.tau_var_s + dt),
                  k_adapt=min(1.0, dt / config.tau_adapt_s), k_track=min(1.0, dt / config.tau_track_s),
                  n_lock=int(round(config.lock_s / dt)), r2=r2, glr=config.glr_threshold,
                  glr_slow=config.glr_slow_threshold, fit_min=config.fit_min,
                  n_iso=max(1, int(math.ceil(config.isolation_dwell_s / dt - 1e-9))), tel_on=config.telemetry_ratio_on,
                  dec=build_decision(config.decision, dt), tl=build_total_loss(config, dt))


def init_state(params: Params) -> State:
    n = params.B.shape[1]
    z4 = lambda: np.zeros(4)  # noqa: E731
    zi = np.zeros(n, np.int64)
    return State(z_hat=z4(), nu=z4(), nu_eq=z4(), nu_slow=z4(), bias=z4(), var=z4(), r_inv2=1.0 / params.r2, f0=z4(),
                 e=z4(), w=np.ones(n), delta=np.zeros(n), J=np.zeros(n), d_slow=np.zeros(n), J_slow=np.zeros(n),
                 iso_count=zi.copy(), active=zi.copy(), tel_count=zi.copy(), started=np.zeros(1, np.int64),
                 lock=np.zeros(2, np.int64), stat=np.zeros(2), dec=init_decision(params.dec, n), z_prev=z4(),
                 tl=init_total_loss(params.tl, n))


@inline_kernel
def _momenta_and_known(params, x, rotor_rpm, u_cmd, z, f0):
    """z = (m W, Ixx p, Iyy q, Izz r) and the known terms f0 of z' (still air, eq. (1), (8))."""
    n = u_cmd.shape[0]
    phi, th = x[0], x[1]
    U, V, W, p, q, r = x[3], x[4], x[5], x[6], x[7], x[8]
    om_r = 0.0
    for i in range(n):
        rpm = rotor_rpm[i]
        if math.isfinite(rpm):
            om_r += params.spin[i] * abs(rpm)
        elif u_cmd[i] > 0.0:
            om_r += params.spin[i] * math.sqrt(u_cmd[i])
    om_r *= params.rpm_to_radps
    z[0] = params.mass * W
    z[1] = params.Ixx * p
    z[2] = params.Iyy * q
    z[3] = params.Izz * r
    f0[0] = params.mass * (U * q - p * V + params.g * math.cos(th) * math.cos(phi)) - params.Dtz * W
    f0[1] = (params.Iyy - params.Izz) * q * r + params.Jr * q * om_r - params.Dr[0] * p
    f0[2] = (params.Izz - params.Ixx) * p * r - params.Jr * p * om_r - params.Dr[1] * q
    f0[3] = (params.Ixx - params.Iyy) * p * q - params.Dr[2] * r


@inline_kernel
def step(params, state, t, dt, meas, u_cmd, report):
    """One FDI step (contract of :mod:`octoftc.sim.contracts`)."""
    B = params.B
    w = state.w
    n = w.shape[0]
    z = state.e  # scratch: measured momenta
    if state.started[0] == 0:
        _momenta_and_known(params, meas.x, meas.rotor_rpm, u_cmd, state.z_hat, state.f0)
        for j in range(4):
            state.z_prev[j] = state.z_hat[j]
        state.started[0] = 1
        decide(params.dec, state.dec, w, t, report)
        return
    # fast total-loss test (residual.total_loss_test): the first-difference wrench of the measured
    # momenta over the last step, minus the model with w_est (known terms f0 of the step's start,
    # the rotors' B diag(u) w) and the wind bias of nu_eq
    zm0 = params.mass * meas.x[5]  # measured momenta now
    zm1 = params.Ixx * meas.x[6]
    zm2 = params.Iyy * meas.x[7]
    zm3 = params.Izz * meas.x[8]
    fast_total = False
    lost = -1
    if params.tl.glr > 0.0:
        e_raw = state.tl.e_raw
        zp = state.z_prev
        e_raw[0] = (zm0 - zp[0]) / dt
        e_raw[1] = (zm1 - zp[1]) / dt
        e_raw[2] = (zm2 - zp[2]) / dt
        e_raw[3] = (zm3 - zp[3]) / dt
        zp[0] = zm0
        zp[1] = zm1
        zp[2] = zm2
        zp[3] = zm3
        for j in range(4):
            s = state.f0[j] + state.bias[j]
            for i in range(n):
                s += B[j, i] * u_cmd[i] * w[i]
            e_raw[j] -= s
        fast_total, lost = total_loss_test(params.tl, state.tl, B, u_cmd, w, report.w, params.dec.w_total)
    # propagate z_hat over the last step with the injection and known terms of its start
    for j in range(4):
        s = state.f0[j] + state.nu[j]
        for i in range(n):
            s += B[j, i] * u_cmd[i] * w[i]
        state.z_hat[j] += dt * s
    # known terms for the next step
    _momenta_and_known(params, meas.x, meas.rotor_rpm, u_cmd, z, state.f0)
    z[0] = zm0 - state.z_hat[0]
    z[1] = zm1 - state.z_hat[1]
    z[2] = zm2 - state.z_hat[2]
    z[3] = zm3 - state.z_hat[3]
    for j in range(4):
        ej = z[j]
        nu = params.rho[j] * ej / (abs(ej) + params.phi[j])
        state.nu[j] = nu
        state.nu_eq[j] += params.a_eq * (nu - state.nu_eq[j])
    # bias-free equivalent injection, its slow average, the sparse reconstruction
    e = state.e
    for j in range(4):
        e[j] = state.nu_eq[j] - state.bias[j]
        state.nu_slow[j] += params.a_slow * (e[j] - state.nu_slow[j])
    E, Es, imax, smax = isolation_fits(B, u_cmd, e, state.nu_slow, state.r_inv2, w, state.delta, state.J,
                                       state.d_slow, state.J_slow)
    state.stat[0] = state.J_slow[smax]
    state.stat[1] = state.J[imax]
    isolating = False
    for i in range(n):
        fast = i == imax and state.J[i] > params.glr and state.J[i] >= params.fit_min * E
        slow = i == smax and state.J_slow[i] > params.glr_slow and state.J_slow[i] >= params.fit_min * Es
        rpm = meas.rotor_rpm[i]
        if math.isfinite(rpm) and u_cmd[i] > 0.0 and rpm * rpm < params.tel_on * u_cmd[i]:
            state.tel_count[i] += 1
        else:
            state.tel_count[i] = 0
        if state.lock[0] > 0 and i != state.lock[1]:
            fast = False
            slow = False
        if fast or slow:
            state.iso_count[i] += 1
        else:
            state.iso_count[i] = 0
        if state.iso_count[i] >= params.n_iso or (state.tel_count[i] >= params.n_iso and state.delta[i] < 0.0):
            isolating = True
            if state.iso_count[i] == params.n_iso and fast:
                for j in range(4):  # the averaged injection still holds this fault: restart it
                    state.nu_slow[j] = 0.0
            state.active[i] = 1
            state.lock[0] = params.n_lock
            state.lock[1] = i
            d = state.delta[i] if fast or not slow else state.d_slow[i]
            w[i] = min(1.0, max(0.0, w[i] + params.k_adapt * d))
        elif state.active[i] == 1:
            # tracking: the single-rotor fit of this rotor alone (not only when it is the argmax)
            w[i] = min(1.0, max(0.0, w[i] + params.k_track * state.delta[i]))
            if w[i] >= 0.999:
                state.active[i] = 0
        if state.iso_count[i] > 0:
            isolating = True
    if lost >= 0:
        # declared lost by the fast test: TOTAL at once (decision layer), the observer's model
        # without that rotor, and no other rotor isolated for lock_s
        state.dec.total_now[lost] = 1
        w[lost] = 0.0
        state.active[lost] = 1
        state.lock[0] = params.n_lock
        state.lock[1] = lost
        for j in range(4):
            state.nu_slow[j] = 0.0
    if state.lock[0] > 0:
        state.lock[0] -= 1
    if fast_total:
        isolating = True
    if not isolating:
        for j in range(4):
            state.bias[j] += params.a_bias * e[j]
            state.var[j] += params.a_var * (e[j] * e[j] - state.var[j])
            state.r_inv2[j] = 1.0 / (params.r2[j] + state.var[j])
        if params.tl.glr > 0.0:
            total_loss_variance(params.tl, state.tl, params.a_var)
    for i in range(n):
        state.dec.score[i] = state.J[i]
    decide(params.dec, state.dec, w, t, report)
