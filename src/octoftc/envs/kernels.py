"""Compiled parts of the environments: actions in, one ``advance`` of every vehicle,
observations and rewards out -- one call per agent step for one env or for a whole batch.

Layout constants are shared with :mod:`octoftc.envs.core` (which documents the spaces).
"""

from __future__ import annotations

import math

from .._numba import borrowed, inline_kernel, kernel
from ..plant.dynamics import dcm_body_from_earth
from ..sim import loop as L

MODE_ROTORS, MODE_RATES, MODE_SMC = 0, 1, 2

# cfg (float64 array) indices
CFG_U_MAX, CFG_T_MAX, CFG_RATE_P, CFG_RATE_Q, CFG_RATE_R, CFG_DT = 0, 1, 2, 3, 4, 5
CFG_W = 6  # reward weights: alive, position, attitude, rate, yaw_rate, effort
CFG_SIZE = 12

# out (m, 4) float64 columns
OUT_REWARD, OUT_STATUS, OUT_T, OUT_POS_ERR = 0, 1, 2, 3

#: Observation layout: first index of each block.
OBS_STATE, OBS_POS_ERR, OBS_VEL_ERR, OBS_YAW_ERR, OBS_ACC_REF, OBS_ACTION = 0, 12, 15, 18, 19, 22

TWO_PI = 2.0 * math.pi


@kernel
def wrap_angle(a):
    """a wrapped into [-pi, pi)."""
    return a - TWO_PI * math.floor((a + math.pi) / TWO_PI)


@kernel
def apply_actions(actions, mode, cfg, u_ext, setpoint, last_action):
    """Clip the agent's actions into their box (NaN -> the low end / 0) and map them:
    rotors: u = a Omega_max^2 [rpm^2]; rates: T = (a0 + 1)/2 T_max [N], (p, q, r)_d = a_1..3 rate_max."""
    for m in range(actions.shape[0]):
        if mode == MODE_ROTORS:
            for i in range(actions.shape[1]):
                a = actions[m, i]
                if not (a >= 0.0):
                    a = 0.0
                elif a > 1.0:
                    a = 1.0
                last_action[m, i] = a
                u_ext[m, i] = a * cfg[CFG_U_MAX]
        elif mode == MODE_RATES:
            for i in range(4):
                a = actions[m, i]
                if not (a >= -1.0):
                    a = -1.0 if a < -1.0 else 0.0
                elif a > 1.0:
                    a = 1.0
                last_action[m, i] = a
            setpoint[m, 0] = 0.5 * (last_action[m, 0] + 1.0) * cfg[CFG_T_MAX]
            setpoint[m, 1] = last_action[m, 1] * cfg[CFG_RATE_P]
            setpoint[m, 2] = last_action[m, 2] * cfg[CFG_RATE_Q]
            setpoint[m, 3] = last_action[m, 3] * cfg[CFG_RATE_R]


@kernel
def observe(h, only, mode, fdi_obs, cfg, last_action, bounds, scratch, obs, out):
    """Observation, reward and status of context ``only`` of ``h`` (the handle of a
    :class:`~octoftc.sim.loop.ContextLists`; or of all with only = -1); see :func:`observe_one`."""
    cl = h[0]
    for m in range(len(cl.ls)):
        if only >= 0 and m != only:
            continue
        observe_one(borrowed(cl.ls[m]), m, mode, fdi_obs, cfg, last_action, bounds, scratch, obs, out)


@inline_kernel
def observe_one(ls, m, mode, fdi_obs, cfg, last_action, bounds, scratch, obs, out):
    """Observation obs[m], reward and status out[m] of the context whose LoopState is ``ls``.

    obs[m] (float32): measured state (12), p_m - p_d (3), v_m - v_d (3, earth NED), wrap(psi_m -
    psi_d), a_d (3), last action (k), [reported w (n)], each clipped to bounds[0], bounds[1].
    reward from the true state x and the rotor commands u sent::

        w_alive - w_pos |p - p_d|^2 - w_att (phi^2 + theta^2) - w_rate (p^2 + q^2)
                - w_yaw_rate r^2 - w_effort mean((u_i / Omega_max^2)^2)
    """
    u_max = cfg[CFG_U_MAX]
    R = scratch
    xm = ls.meas.x
    x = ls.x
    ref = ls.ref
    u = ls.u
    n = u.shape[0]
    if mode == MODE_SMC:
        for i in range(n):
            last_action[m, i] = min(1.0, max(0.0, u[i] / u_max))
    o = obs[m]
    for j in range(12):
        o[OBS_STATE + j] = xm[j]
    o[OBS_STATE + 2] = wrap_angle(xm[2])
    for j in range(3):
        o[OBS_POS_ERR + j] = xm[9 + j] - ref[j]
    dcm_body_from_earth(xm[0], xm[1], xm[2], R)
    for j in range(3):
        ve = R[0, j] * xm[3] + R[1, j] * xm[4] + R[2, j] * xm[5]
        o[OBS_VEL_ERR + j] = ve - ref[3 + j]
    o[OBS_YAW_ERR] = wrap_angle(xm[2] - ref[9])
    for j in range(3):
        o[OBS_ACC_REF + j] = ref[6 + j]
    k = last_action.shape[1]
    for i in range(k):
        o[OBS_ACTION + i] = last_action[m, i]
    if fdi_obs:
        for i in range(n):
            o[OBS_ACTION + k + i] = ls.report.w[i]
    for j in range(o.shape[0]):
        v = o[j]
        if not math.isfinite(v):
            v = 0.0
        o[j] = min(bounds[1, j], max(bounds[0, j], v))
    ex = x[9] - ref[0]
    ey = x[10] - ref[1]
    ez = x[11] - ref[2]
    e2 = ex * ex + ey * ey + ez * ez
    eff = 0.0
    for i in range(n):
        s = u[i] / u_max
        eff += s * s
    eff /= n
    w = cfg[CFG_W:CFG_W + 6]
    out[m, OUT_REWARD] = (w[0] - w[1] * e2 - w[2] * (x[0] * x[0] + x[1] * x[1]) - w[3] * (x[6] * x[6] + x[7] * x[7])
                          - w[4] * x[8] * x[8] - w[5] * eff)
    out[m, OUT_STATUS] = ls.status[0]
    out[m, OUT_T] = ls.k[0] * cfg[CFG_DT]
    out[m, OUT_POS_ERR] = math.sqrt(e2)


@kernel
def env_step(h, n_steps, actions, mode, fdi_obs, cfg, u_ext, setpoint, last_action, bounds, scratch, obs, out):
    """One agent step of every context: actions -> ``advance(n_steps)`` -> observations and rewards.
    Contexts whose run has ended are not advanced (their status stays)."""
    apply_actions(actions, mode, cfg, u_ext, setpoint, last_action)
    external = mode == MODE_ROTORS
    cl = h[0]
    for m in range(len(cl.ls)):  # as loop.advance, observing each context while it is at hand
        L.advance_one(h, m, n_steps, u_ext[m], external)  # nothing once its run has ended
        observe_one(borrowed(cl.ls[m]), m, mode, fdi_obs, cfg, last_action, bounds, scratch, obs, out)
