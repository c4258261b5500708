"""``kalman``: rotor effectiveness as slowly varying Kalman states, from the rigid-body residual.

Inputs used: the measured 12-state (``meas.x``: rates p, q, r, body velocities U, V, W,
angles phi, theta), the commands that acted over the last step (``u_cmd`` = ``meas.u_last``)
and, where finite, the rotor-speed telemetry ``meas.rotor_rpm``. Nothing from the true plant.

Model (the bias/fault-parameter filter of the two-stage Kalman filter, Amoozgar, Chamseddine &
Zhang 2013, eq. (5)-(7), with the fault parameters gamma = w, here an augmented-state form):

    w_{k+1} = w_k + q_k,                 q_k ~ N(0, Q dt),  Q = q_w^2 I        (random walk)
    y_k     = B diag(u_f,k) w_k + v_k,   v_k ~ N(0, R),     R = diag(sigma_F^2, sigma_L^2, ...)

y is the filtered measured rotor wrench and u_f the filtered commands of
:mod:`octoftc.estimation.residual`. The four rows are applied as sequential scalar updates
(exact for diagonal R). After each update w_hat is clipped to [0, 1] and P_ii floored at
p_min; P_ii is capped at p_max at each step's predict.

Isolation (4 equations, n = 8 unknowns). At one instant of a hover with equal commands the
regressor B diag(u) has rank 4: the least-squares change of w lies in its row space, and a
total loss of rotor i would appear as w_i ~ 0.5 with its neighbours pulled down too (the
projection of e_i on the row space of B). The detector therefore adds one sparse hypothesis
test: on the innovation e = y - B diag(u_f) w_hat, the single-rotor likelihood ratio J_i
(:func:`octoftc.estimation.residual.single_rotor_fit`) finds the one rotor that explains it.
While J_max exceeds ``glr_threshold`` and that rotor explains at least ``fit_min`` of the total
chi-square for ``isolation_dwell_s``, its variance is inflated to ``p_isolate`` (and its
cross-covariances zeroed), so the filter attributes the residual to that rotor alone and w_hat_i
converges to the true value in a few steps. Excitation over time (the commands change as the
controller reacts) makes more directions observable, which the covariance records.

What motion alone can isolate: one fault at a time (each column of B has its own (L, M)
direction on the ring), and faults one after another once the earlier ones are reported
(the allocator then stops commanding the failed rotors, removing their columns). Two
simultaneous faults of opposite rotors with the same spin sense ({1,5}, {3,7}, {2,6}, {4,8})
produce the same wrench change as the other opposite pair of that spin: not isolable from
motion (columns b_1 + b_5 = b_3 + b_7). With telemetry, a ``motor`` fault (rotor slows, so
rpm^2 / command drops) is isolated directly: the rotor whose telemetry ratio stays below
``telemetry_ratio_on`` for ``isolation_dwell_s`` gets its variance inflated whatever J says.
A ``propeller`` fault (the rotor keeps its speed) is invisible to telemetry.

Fast total-loss test (the first data the fault touches). A total loss of a loaded rotor changes
the measured rates by about 30 rad/s^2 x dt in the very next step, some 40 times the noise of a
first difference (sigma_raw = I sqrt(2) sigma / dt, D4), while the low-pass of the filtered path
needs 10-20 ms to show it. Some sequential failures are lost by any report later than 1-2 ms
(docs/fdi.md: the oracle told 5 ms late loses four of the 255 sets that it flies when told at
once), so the detector also runs the single-rotor fit on the *unfiltered* innovation of the step,
e_raw = y_raw - bias - B diag(u_cmd) w_hat, with R_raw = diag(sigma_raw^2) + its running variance.
Rotor i is declared lost when, for ``total_dwell_s`` (2 steps) in a row, it is the argmax of J_raw,
J_raw,i > ``total_glr`` (200; gust torques in ``moderate`` reach about 40, a hover loss about
1600), it explains at least ``total_fit_min`` (0.8) of the step's chi-square (an adjacent rotor,
45 degrees away on the ring, explains about half), and the one-step estimate w_hat_i + delta_i is
below the decision layer's ``w_total`` (so a loss to 0.5 is left to the filtered path). The
detector then asserts TOTAL to the decision layer (``DecisionState.total_now``: latched at once,
no w_hat dwell) and inflates P_ii as the filtered test does, so that w_hat follows the data. A
rotor commanded at 0 rpm shows nothing to either path.

Rate (``update_every`` = m). The tests, the fast total-loss test, the bias and the decision run
every step. The covariance update and the estimate w_hat (the four sequential updates, about
half of the step's arithmetic) run every m steps, and at once whenever a rotor is being isolated
(an isolation test holds, or the fast total-loss test counts) or a variance was inflated (also
by telemetry); each update uses R divided by the number of steps since the previous one. The
measured wrench is low-passed (tau_s = 8 ms), so successive 1-ms samples are nearly the same data
(correlation exp(-dt / tau_s) = 0.88): one update with R / m every m steps carries the
information of the m updates with R that it replaces (exactly, for a held regressor and
measurement and q_w = 0). The default m = 8 makes m dt = tau_s: the update samples the
low-passed wrench at 125 Hz, six times its -3 dB bandwidth 1 / (2 pi tau_s) = 20 Hz. The forced
updates use an inflated variance in the same step, as with m = 1; without them it waited up to
m - 1 steps, and a sequential failure could be attributed to a neighbour (storm8 set 01011010,
seeds 1 and 3: one false alarm in 255 runs). A forced update after k skipped steps weights the
current sample k times; the rotor's variance is inflated at that moment, so the sample mostly
moves that rotor.

Simultaneous total losses (``total_joint``, ``joint_margin``; issue 21). Both tests above fit one
rotor at a time. When several rotors fail in the same instant the residual is the sum of their
columns: the single-rotor fit then names the rotor closest to the sum (rotors 4, 5, 7 lost: rotor 5
at 2 ms, then healthy rotor 6), or none explains fit_min of it (six rotors lost: the residual is
mostly F_z, and the healthy rotors' variances are pinned by q_w, so w_hat never moves and nothing is
reported until the crash). The detector therefore also tests every *set* of the rotors still
reported working (:func:`~octoftc.estimation.residual.joint_total_loss_fit`,
:func:`~octoftc.estimation.residual.joint_set_fit`; at most 255 sets, enumerated only when the
step's chi-square exceeds the test's threshold, so a healthy step costs four products):

* on the unfiltered residual, the hypothesis "the rotors of S are lost" predicts the residual
  exactly (no free parameter); the best set, when it has two or more rotors, explains more than
  ``total_glr`` and at least ``total_fit_min`` of the chi-square for ``total_dwell_s``, is declared
  lost (all its rotors at once) in place of the single-rotor fast test;
* on the filtered innovation, the hypothesis "the rotors of S lose a common share" (one parameter,
  as the single-rotor fit: the low-pass shows a total loss as a growing share of the set's
  contribution) replaces the single-rotor isolation test when its best set has two or more rotors
  and explains more than the best single rotor, ``glr_threshold`` and ``fit_min``; after
  ``isolation_dwell_s`` the variances of all its rotors are inflated, and the filter splits the
  residual among them.

Sets that explain the data alike cannot be told apart (b_1 + b_5 = b_3 + b_7 at equal commands):
when the runner-up set comes within ``joint_margin`` (chi-square, 2 ln of their likelihood ratio) of
the best, only the rotors common to both are isolated; the rest waits for the commands to separate
the two (each report changes the allocation, and the test runs again). The candidates include
the rotors already reported lost (while a just-reported rotor's estimate still carries its
contribution, the residual is that rotor's, not a set of its neighbours'); a set acts when it has
two or more rotors, at least one of them still reported working.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from pydantic import ConfigDict, Field

from .._numba import inline_kernel
from ..plant.dynamics import plant_params
from .decision import (DecisionConfig, DecisionParams, DecisionState, build_decision, decide, init_decision)
from .residual import (FrontParams, FrontState, TotalLossTestConfig, build_front, front_step, init_front,
                       isolation_fits, joint_set_fit, joint_total_loss_fit, lag_input, TotalLossParams,
                       TotalLossState, build_total_loss, init_total_loss, total_loss_test,
                       total_loss_variance)

KIND = "kalman"


def _f(lo, hi, default, desc, lo_open=True):
    return Field(default, gt=lo, le=hi, allow_inf_nan=False, description=desc) if lo_open else \
        Field(default, ge=lo, le=hi, allow_inf_nan=False, description=desc)


class Config(TotalLossTestConfig):
    """``[fdi]`` table of ``kind = "kalman"`` (with the fast total-loss test's fields,
    :class:`~octoftc.estimation.residual.TotalLossTestConfig`)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: str = Field("kalman", pattern="^kalman$")
    tau_s: float = _f(0.0, 0.2, 0.008, "time constant of the measurement/regressor low-pass [s]")
    sigma_F_N: float = _f(0.0, 100.0, 0.15, "measurement std of the F_z row [N]")
    sigma_LM_Nm: float = _f(0.0, 10.0, 0.004, "measurement std of the L and M rows [N m]")
    sigma_N_Nm: float = _f(0.0, 10.0, 0.003, "measurement std of the N row [N m]")
    q_w: float = _f(0.0, 100.0, 1e-5, "random-walk intensity of each w_i [1/sqrt(s)]", lo_open=False)
    p0: float = _f(0.0, 1.0, 1e-6, "initial variance of each w_i")
    p_min: float = _f(0.0, 1.0, 1e-8, "floor of each variance")
    p_max: float = _f(0.0, 10.0, 0.25, "cap of each variance (unexcited rotors)")
    p_isolate: float = _f(0.0, 10.0, 1.0, "variance given to the isolated rotor")
    glr_threshold: float = _f(0.0, 1e9, 60.0, "chi-square a single rotor must explain to be isolated")
    fit_min: float = _f(0.0, 1.0, 0.6, "share of the residual chi-square that rotor must explain")
    tau_slow_s: float = _f(0.0, 5.0, 0.4, "time constant of the averaged innovation (slow test, partial faults) [s]")
    glr_slow_threshold: float = _f(0.0, 1e9, 1.6, "chi-square of the averaged innovation to isolate a rotor")
    isolation_dwell_s: float = _f(0.0, 1.0, 0.004, "persistence of the isolation test [s]", lo_open=False)
    tau_bias_s: float = _f(0.0, 100.0, 1.0, "time constant of the wrench-bias estimate (wind, gusts) [s]")
    bias_freeze: float = _f(0.0, 1e3, 1e3, "bias and variance also frozen while J_slow > this x glr_slow_threshold")
    tau_var_s: float = _f(0.0, 100.0, 2.0, "time constant of the innovation variance estimate (adaptive R) [s]")
    telemetry_ratio_on: float = _f(0.0, 1.0, 0.85, "telemetry (rpm/command)^2 below this isolates a motor fault")
    tau_telemetry_s: float = _f(0.0, 1.0, 0.02, "low-pass of telemetry rpm^2 and of the command before the ratio [s]")
    telemetry_dwell_s: float = _f(0.0, 1.0, 0.02, "persistence of the telemetry deficit [s]", lo_open=False)
    telemetry_delay_s: float = _f(0.0, 0.5, 0.003, "the command is delayed by this to align it with the telemetry [s]",
                                  lo_open=False)
    update_every: int = Field(8, ge=1, le=20, description=(
        "the covariance and estimate are updated every this many steps, from the low-passed wrench "
        "with its noise variance divided by it (the same information per second); 1 = every step"))
    joint_margin: float = _f(0.0, 1e9, 9.0, (
        "joint tests: chi-square by which the best set must beat the runner-up (2 ln of their likelihood "
        "ratio; 9 = 3 sigma); closer, only the rotors common to both are isolated"), lo_open=False)
    total_joint: bool = Field(True, description=(
        "fast total-loss test over sets of rotors: the simultaneous loss of several rotors is declared "
        "when one set explains the unfiltered residual (else only single-rotor losses are)"))
    decision: DecisionConfig = DecisionConfig()


class Params(NamedTuple):
    front: FrontParams
    dec: DecisionParams
    r2: np.ndarray  # (4,) sigma^2 per row
    r_inv2: np.ndarray
    q_dt: float  # q_w^2 dt
    p0: float
    p_min: float
    p_max: float
    p_isolate: float
    glr: float
    fit_min: float
    n_iso: int
    tel_on: float
    a_bias: float  # dt / tau_bias
    a_slow: float
    glr_slow: float
    a_var: float
    bias_freeze: float
    a_tel: float
    n_tel_delay: int
    n_tel: int
    tl: TotalLossParams  # the fast total-loss test
    m_update: int  # update_every
    joint: bool  # total_joint
    joint_margin: float


class State(NamedTuple):
    front: FrontState
    dec: DecisionState
    w: np.ndarray  # (n,) estimate
    P: np.ndarray  # (n, n) covariance
    e: np.ndarray  # (4,) innovation (before the update)
    delta: np.ndarray  # (n,) single-rotor fits
    J: np.ndarray  # (n,) single-rotor chi-square
    Ph: np.ndarray  # (n,) scratch
    H: np.ndarray  # (4, n) scratch: regressor B diag(u_f) of the last update
    iso_count: np.ndarray  # (n,) int64 isolation dwell counters
    tel_count: np.ndarray  # (n,) int64 telemetry dwell counters
    stat: np.ndarray  # (2,) [total chi-square E, J_max] of the last step (for logs / ROC)
    bias: np.ndarray  # (4,) wrench bias (wind drag, gust torques) [N, N m]
    e_slow: np.ndarray  # (4,) averaged innovation
    J_slow: np.ndarray  # (n,)
    d_slow: np.ndarray  # (n,)
    r_inv2: np.ndarray  # (4,) 1 / R_eff (adaptive)
    var: np.ndarray  # (4,) running innovation variance
    tel_num: np.ndarray  # (n,) low-passed telemetry rpm^2
    tel_den: np.ndarray  # (n,) low-passed command
    ubuf: np.ndarray  # (n_tel_delay + 1, n) ring of past commands (telemetry alignment)
    k: np.ndarray  # (1,) int64 step counter
    tl: TotalLossState  # the fast total-loss test (e_raw: the unfiltered innovation)
    since: np.ndarray  # (1,) int64 steps since the last measurement update
    jt: np.ndarray  # (2,) int64 the joint total-loss test: [best set's bit mask last step, steps in a row]
    jf: np.ndarray  # (2,) int64 the joint isolation test (filtered): [best set's bit mask, steps in a row]
    cand: np.ndarray  # (n,) int64 scratch: the joint tests' candidate rotors


def build(config: Config, vehicle, dt: float, B) -> Params:
    """Parameters for a run of step ``dt`` [s] on ``vehicle`` with effectiveness matrix B (4, n)."""
    plant = plant_params(vehicle)
    fp = build_front(plant, dt, config.tau_s)
    fp = fp._replace(B=np.ascontiguousarray(B, dtype=float))
    r2 = np.array([config.sigma_F_N, config.sigma_LM_Nm, config.sigma_LM_Nm, config.sigma_N_Nm]) ** 2
    return Params(front=fp, dec=build_decision(config.decision, dt), r2=r2, r_inv2=1.0 / r2, q_dt=config.q_w ** 2 * dt,
                  p0=config.p0, p_min=config.p_min, p_max=config.p_max, p_isolate=config.p_isolate,
                  glr=config.glr_threshold, fit_min=config.fit_min,
                  n_iso=max(1, int(math.ceil(config.isolation_dwell_s / dt - 1e-9))), tel_on=config.telemetry_ratio_on,
                  a_bias=dt / (config.tau_bias_s + dt), a_slow=dt / (config.tau_slow_s + dt),
                  glr_slow=config.glr_slow_threshold, a_var=dt / (config.tau_var_s + dt),
                  bias_freeze=config.bias_freeze, a_tel=dt / (config.tau_telemetry_s + dt),
                  n_tel_delay=int(round(config.telemetry_delay_s / dt)),
                  n_tel=max(1, int(math.ceil(config.telemetry_dwell_s / dt - 1e-9))), tl=build_total_loss(config, dt),
                  m_update=config.update_every, joint=bool(config.total_joint), joint_margin=config.joint_margin)


def r2_of(params: Params) -> np.ndarray:
    return np.asarray(params.r2, dtype=float).copy()


def init_state(params: Params) -> State:
    n = params.front.B.shape[1]
    z = np.zeros(n, np.int64)
    return State(front=init_front(params.front), dec=init_decision(params.dec, n), w=np.ones(n),
                 P=params.p0 * np.eye(n), e=np.zeros(4), delta=np.zeros(n), J=np.zeros(n), Ph=np.zeros(n),
                 H=np.zeros((4, n)), iso_count=z.copy(), tel_count=z.copy(), stat=np.zeros(2), bias=np.zeros(4),
                 e_slow=np.zeros(4), J_slow=np.zeros(n), d_slow=np.zeros(n), r_inv2=1.0 / r2_of(params),
                 var=np.zeros(4), tel_num=np.zeros(n), tel_den=np.zeros(n), ubuf=np.zeros((params.n_tel_delay + 1, n)),
                 k=np.zeros(1, np.int64), tl=init_total_loss(params.tl, n), since=np.zeros(1, np.int64),
                 jt=np.zeros(2, np.int64), jf=np.zeros(2, np.int64), cand=np.zeros(n, np.int64))


@inline_kernel
def _inflate(P, i, value):
    n = P.shape[0]
    for j in range(n):
        P[i, j] = 0.0
        P[j, i] = 0.0
    P[i, i] = value


@inline_kernel
def measurement_update(P, Hm, w, Ph, r_inv2, y, bias, r_scale):
    """The measurement update of one step: the four rows of y = H w + v (H = B diag(u_f),
    R = r_scale diag(1 / r_inv2)) as sequential scalar updates, exact for a diagonal R:
    s = h' P h + r, w += P h (y_j - bias_j - h' w) / s, P -= (P h)(P h)' / s.

    P is symmetric and stays exactly so: the rank-one term is formed as (Ph_a Ph_b) / s, whose
    first product commutes exactly, so entries (a, b) and (b, a) receive the same rounded value.
    The whole square is updated in contiguous rows (n^2 per row), which the compiler
    vectorises: about twice as fast as computing the upper triangle and mirroring it, whose
    strided writes to P[b, a] kept the row loop scalar (``benchmarks/bench_fdi_stage.py
    --update``, docs/fdi.md "Speed"). Cost per row: one product P h (n^2), the scalars (2n), the
    update (n^2). Ph (n,) is scratch.
    """
    n = w.shape[0]
    for j in range(4):
        hw = 0.0
        sj = r_scale / r_inv2[j]
        for a in range(n):
            acc = 0.0
            for b in range(n):
                acc += P[a, b] * Hm[j, b]
            Ph[a] = acc
            sj += Hm[j, a] * acc
            hw += Hm[j, a] * w[a]
        inv = 1.0 / sj
        nu = (y[j] - bias[j] - hw) * inv
        for a in range(n):
            w[a] += Ph[a] * nu
        for a in range(n):
            pa = Ph[a]
            for b in range(n):
                P[a, b] -= (pa * Ph[b]) * inv


@inline_kernel
def step(params, state, t, dt, meas, u_cmd, report):
    """One FDI step (contract of :mod:`octoftc.sim.contracts`): writes report.w, report.w_hat,
    bumps report.version[0] when the decision changes.

    Inlined into the loop (and its helpers into it) at the Numba IR level: a call would
    reference-count every array of the Params/State records once per step (about 50 arrays,
    2 atomic operations each), which cost more than the arithmetic
    (``benchmarks/bench_fdi_stage.py``, docs/fdi.md "Speed")."""
    fp = params.front
    fs = state.front
    w = state.w
    P = state.P
    n = w.shape[0]
    B = fp.B
    u_cmd = lag_input(fp, fs, u_cmd)  # with a motor lag: the input the lag model says acted (issue 22)
    if front_step(fp, fs, meas.x, meas.rotor_rpm, u_cmd):
        # arrays bound once (NamedTuple attribute access in a loop costs a refcount pair)
        u_f = fs.u_f
        y = fs.y
        e = state.e
        bias = state.bias
        e_slow = state.e_slow
        r_inv2 = state.r_inv2
        delta = state.delta
        J = state.J
        d_slow = state.d_slow
        J_slow = state.J_slow
        iso_count = state.iso_count
        tel_count = state.tel_count
        Ph = state.Ph
        Hm = state.H
        rpm_tel = meas.rotor_rpm
        q_dt = params.q_dt
        p_max = params.p_max
        n_iso = params.n_iso
        # predict: random walk
        for i in range(n):
            P[i, i] = min(P[i, i] + q_dt, p_max)
        # innovation e = y - bias - B diag(u_f) w (Ph: scratch until the update) and the
        # single-rotor isolation tests (fast, and on the averaged innovation)
        a_slow = params.a_slow
        for i in range(n):
            Ph[i] = u_f[i] * w[i]
        for j in range(4):
            s = 0.0
            for i in range(n):
                s += B[j, i] * Ph[i]
            e[j] = y[j] - bias[j] - s
            e_slow[j] += a_slow * (e[j] - e_slow[j])
        E, Es, imax, smax = isolation_fits(B, u_f, e, e_slow, r_inv2, w, delta, J, d_slow, J_slow)
        # fast total-loss test on the unfiltered residual of this step (module docstring)
        fast_total = False
        inflated = False  # a variance inflated this step (the update then runs at once)
        if params.tl.glr > 0.0:
            y_raw = fs.y_raw
            e_raw = state.tl.e_raw
            for i in range(n):
                Ph[i] = u_cmd[i] * w[i]
            for j in range(4):
                s = 0.0
                for i in range(n):
                    s += B[j, i] * Ph[i]
                e_raw[j] = y_raw[j] - bias[j] - s
            # several rotors lost at once (module docstring, "Simultaneous total losses"): the
            # best set of total losses, when it has two or more rotors, takes the step
            jt = state.jt
            multi = 0
            if params.joint:
                tlp = params.tl
                Er, Cb, mask, C2, mask2 = joint_total_loss_fit(B, u_cmd, w, report.w, e_raw, state.tl.r_inv2_raw,
                                                               state.cand, tlp.glr)
                size = 0
                new = 0
                for i in range(n):
                    size += (mask >> i) & 1
                    if report.w[i] > 0.0:
                        new += (mask >> i) & 1
                if size >= 2 and new >= 1 and Er - Cb > tlp.glr and Cb <= (1.0 - tlp.fit_min) * Er:
                    # two sets that explain the step alike (e.g. {1, 5} and {3, 7} at equal commands):
                    # only the rotors lost under both
                    multi = mask if C2 - Cb >= params.joint_margin else mask & mask2
            if multi != 0:
                if jt[0] == multi:
                    jt[1] += 1
                else:
                    jt[0] = multi
                    jt[1] = 1
                state.tl.count[:] = 0
                fast_total = True
                if jt[1] == params.tl.n_total:
                    for i in range(n):
                        if (multi >> i) & 1:
                            state.dec.total_now[i] = 1
                            _inflate(P, i, params.p_isolate)
                    inflated = True
                    for j in range(4):
                        e_slow[j] = 0.0
            else:
                jt[0] = 0
                jt[1] = 0
                fast_total, lost = total_loss_test(params.tl, state.tl, B, u_cmd, w, report.w, params.dec.w_total)
                if lost >= 0:
                    state.dec.total_now[lost] = 1
                    _inflate(P, lost, params.p_isolate)
                    inflated = True
                    for j in range(4):
                        e_slow[j] = 0.0
        Jm = J[imax]
        state.stat[0] = J_slow[smax]
        state.stat[1] = Jm
        fast_ok = Jm > params.glr and Jm >= params.fit_min * E
        # the same test over sets of rotors sharing one loss (module docstring): when the best set
        # has two or more rotors it replaces the single-rotor fast test, and after the dwell all
        # of its rotors' variances are inflated
        jf = state.jf
        fmulti = 0
        if params.joint:
            Ef, Jf, fmask, Jf2, fmask2 = joint_set_fit(B, u_f, w, report.w, e, r_inv2, state.cand, params.glr)
            fsize = 0
            fnew = 0
            for i in range(n):
                fsize += (fmask >> i) & 1
                if report.w[i] > 0.0:
                    fnew += (fmask >> i) & 1
            if fsize >= 2 and fnew >= 1 and Jf > params.glr and Jf >= params.fit_min * Ef and Jf > Jm:
                fmulti = fmask if Jf - Jf2 >= params.joint_margin else fmask & fmask2
        if fmulti != 0:
            fast_ok = False
            fast_total = True  # the second stage is frozen, the update runs at the full rate
            if jf[0] == fmulti:
                jf[1] += 1
            else:
                jf[0] = fmulti
                jf[1] = 1
            if jf[1] == n_iso:
                for i in range(n):
                    if (fmulti >> i) & 1:
                        _inflate(P, i, params.p_isolate)
                inflated = True
                for j in range(4):
                    e_slow[j] = 0.0
        else:
            jf[0] = 0
            jf[1] = 0
        slow_ok = J_slow[smax] > params.glr_slow and J_slow[smax] >= params.fit_min * Es
        isolating = False
        tel_num = state.tel_num
        tel_den = state.tel_den
        a_tel = params.a_tel
        ubuf = state.ubuf
        kk = state.k[0]
        Hb = ubuf.shape[0]
        slot = kk % Hb
        old = (kk + 1) % Hb if kk + 1 >= Hb else 0
        state.k[0] = kk + 1
        for i in range(n):
            if (fast_ok and i == imax) or (slow_ok and i == smax):
                iso_count[i] += 1
            else:
                iso_count[i] = 0
            # telemetry: motor faults show as a speed deficit
            rpm = rpm_tel[i]
            ubuf[slot, i] = u_cmd[i]
            if math.isfinite(rpm):
                tel_num[i] += a_tel * (rpm * rpm - tel_num[i])
                tel_den[i] += a_tel * (ubuf[old, i] - tel_den[i])
                if tel_den[i] > 0.0 and tel_num[i] < params.tel_on * tel_den[i]:
                    tel_count[i] += 1
                else:
                    tel_count[i] = 0
            else:
                tel_count[i] = 0
            # edge-triggered: inflate once when the test has held for the dwell (then the filter
            # averages the following data); again only after the test has dropped out
            if iso_count[i] == n_iso or tel_count[i] == params.n_tel:
                _inflate(P, i, params.p_isolate)
                inflated = True
                for j in range(4):
                    e_slow[j] = 0.0
            if iso_count[i] > 0:
                isolating = True
        # wrench bias and innovation variance (second stage), frozen while a rotor is isolated
        # or the slow test is above half its threshold (so that it does not absorb a fault
        # that is building up)
        if J_slow[smax] > params.bias_freeze * params.glr_slow or fast_total:
            isolating = True
        if not isolating:
            a_bias = params.a_bias
            a_var = params.a_var
            r2 = params.r2
            for j in range(4):
                bias[j] += a_bias * e[j]
                state.var[j] += a_var * (e[j] * e[j] - state.var[j])
                r_inv2[j] = 1.0 / (r2[j] + state.var[j])
            if params.tl.glr > 0.0:
                total_loss_variance(params.tl, state.tl, a_var)
        # the update: every m_update steps, and at once while a rotor is being isolated or after an
        # inflation, with R divided by the steps it covers (module docstring, "Rate")
        since = state.since[0] + 1
        state.since[0] = since
        if isolating or inflated or since >= params.m_update:
            state.since[0] = 0
            for j in range(4):  # regressor rows h_j = B[j, :] * u_f
                for i in range(n):
                    Hm[j, i] = B[j, i] * u_f[i]
            measurement_update(P, Hm, w, Ph, r_inv2, y, bias, 1.0 / since)
            p_min = params.p_min
            for i in range(n):
                w[i] = min(1.0, max(0.0, w[i]))
                P[i, i] = max(P[i, i], p_min)
        score = state.dec.score
        for i in range(n):
            score[i] = J[i]
    decide(params.dec, state.dec, w, t, report)
