"""A small closed-loop harness for the baseline stages (until the lead's stage loop exists).

sensors (optional seeded noise) -> controller -> allocator -> plant (RK4, storm8 by
default), constant hover reference, an optional step disturbance through the air input
(body wind velocity and gust rates, which the plant turns into drag force and damping
moment). One compiled kernel per baseline (no first-class functions, see _numba).
"""

from __future__ import annotations

import math

import numpy as np

from octoftc._numba import kernel
from octoftc.allocation import seqdesat, wls
from octoftc.control import indi, px4
from octoftc.plant.dynamics import plant_params, rk4_step, rk4_work
from octoftc.plant.geometry import effectiveness_matrix, hover_trim
from octoftc.plant.vehicle import load_vehicle
from octoftc.sim.contracts import REF_SIZE, new_controller_output, new_measured, new_report


@kernel
def _sense(x, sigma, rng, xm):
    for j in range(12):
        xm[j] = x[j] + sigma * rng.standard_normal() if sigma > 0.0 else x[j]


@kernel
def fly_px4(x, n_steps, dt, P, cp, cs, ap, ast, meas, ref, rep, cout, u_max, w_true, sigma, rng,
            k_dist, wind_dist, traj, n_clip_total):
    """Fly n_steps; traj[k] = (x (12), wrench demand (4), allocated (4)). Returns the step at
    which the state went non-finite, or n_steps."""
    n = P.B.shape[1]
    work = (np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(5))
    xn = np.zeros(12)
    wind = np.zeros(6)
    u = np.zeros(n)
    clip = np.zeros(n, np.int64)
    for k in range(n_steps):
        t = k * dt
        _sense(x, sigma, rng, meas.x)
        px4.step(cp, cs, t, dt, meas, ref, rep, cout)
        n_clip_total[0] += seqdesat.step(ap, ast, rep, cout, u_max, u, clip)
        for i in range(n):
            meas.u_last[i] = u[i]
        for j in range(6):
            wind[j] = wind_dist[j] if k >= k_dist else 0.0
        rk4_step(x, u, w_true, wind, P, dt, work, xn)
        for j in range(12):
            if not math.isfinite(xn[j]):
                return k
            x[j] = xn[j]
            traj[k, j] = x[j]
        for r in range(4):
            traj[k, 12 + r] = cout.wrench[r]
            traj[k, 16 + r] = ast.allocated[r]
    return n_steps


@kernel
def fly_indi(x, n_steps, dt, P, cp, cs, ap, ast, meas, ref, rep, cout, u_max, w_true, sigma, rng,
             k_dist, wind_dist, traj, n_clip_total):
    """As :func:`fly_px4` with the INDI controller and the WLS allocator."""
    n = P.B.shape[1]
    work = (np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(5))
    xn = np.zeros(12)
    wind = np.zeros(6)
    u = np.zeros(n)
    clip = np.zeros(n, np.int64)
    for k in range(n_steps):
        t = k * dt
        _sense(x, sigma, rng, meas.x)
        indi.step(cp, cs, t, dt, meas, ref, rep, cout)
        n_clip_total[0] += wls.step(ap, ast, rep, cout, u_max, u, clip)
        for i in range(n):
            meas.u_last[i] = u[i]
        for j in range(6):
            wind[j] = wind_dist[j] if k >= k_dist else 0.0
        rk4_step(x, u, w_true, wind, P, dt, work, xn)
        for j in range(12):
            if not math.isfinite(xn[j]):
                return k
            x[j] = xn[j]
            traj[k, j] = x[j]
        for r in range(4):
            traj[k, 12 + r] = cout.wrench[r]
            traj[k, 16 + r] = ast.allocated[r]
    return n_steps


def setup(kind: str, vehicle="storm8", dt=1e-3, ctrl_config=None, alloc_config=None, w=None):
    """Everything one run needs: (kernel, args-dict). The vehicle starts level in hover at
    the origin with its rotors at the hover trim (u_last = trim)."""
    v = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    B = effectiveness_matrix(v)
    n = v.n_rotors
    if kind == "px4":
        ctrl, alloc, fly = px4, seqdesat, fly_px4
    else:
        ctrl, alloc, fly = indi, wls, fly_indi
    cp = ctrl.build(ctrl_config or ctrl.Config(), v, dt, B)
    cs = ctrl.init_state(cp)
    ap = alloc.build(alloc_config or alloc.Config(), v, dt, B)
    ast = alloc.init_state(ap)
    meas = new_measured(n)
    rep = new_report(n)
    if w is not None:
        rep.w[:] = w
        rep.w_hat[:] = w
    ok, trim, _ = hover_trim(B, v.weight_N, rep.w, rows=(0, 1, 2, 3) if w is None else (0, 1, 2))
    meas.u_last[:] = trim
    return dict(fly=fly, P=plant_params(v), cp=cp, cs=cs, ap=ap, ast=ast, meas=meas, rep=rep,
                cout=new_controller_output(), ref=np.zeros(REF_SIZE), vehicle=v, B=B, trim=trim)


def run(kind: str, T=3.0, dt=1e-3, wind_step=None, t_step=1.0, sigma=0.0, seed=0, x0=None, ref=None, **kw):
    """Fly T seconds; returns (traj (N, 20), steps flown, setup dict)."""
    s = setup(kind, dt=dt, **kw)
    n_steps = int(round(T / dt))
    x = np.zeros(12) if x0 is None else np.asarray(x0, float).copy()
    if ref is not None:
        s["ref"][:] = ref
    traj = np.full((n_steps, 20), np.nan)
    wd = np.zeros(6) if wind_step is None else np.asarray(wind_step, float)
    w_true = s["rep"].w.copy()
    nclip = np.zeros(1, np.int64)
    k = s["fly"](x, n_steps, dt, s["P"], s["cp"], s["cs"], s["ap"], s["ast"], s["meas"], s["ref"], s["rep"],
                 s["cout"], s["vehicle"].rotor_speed_sq_max, w_true, sigma, np.random.default_rng(seed),
                 int(round(t_step / dt)), wd, traj, nclip)
    s["nclip"] = int(nclip[0])
    return traj, k, s
