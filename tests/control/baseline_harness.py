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
from octoftc.plant.dynamics import dcm_body_from_earth, plant_params, rk4_step
from octoftc.scenarios.trajectory import TrajParams, reference
from octoftc.plant.geometry import effectiveness_matrix, hover_trim
from octoftc.plant.vehicle import load_vehicle
from octoftc.sim.contracts import REF_SIZE, new_controller_output, new_measured, new_report


@kernel
def _sense(x, sigma, rng, xm):
    for j in range(12):
        xm[j] = x[j] + sigma * rng.standard_normal() if sigma > 0.0 else x[j]


@kernel
def fly_px4(x, n_steps, dt, P, cp, cs, ap, ast, meas, ref, rep, cout, u_max, w_true, sigma, rng,
            k_dist, wind_dist, traj, n_clip_total, T, use_traj, wind_e):
    """Fly n_steps; traj[k] = (x (12), wrench demand (4), allocated (4), p_d (3)). Returns
    the step at which the state went non-finite, or n_steps. With ``use_traj`` the
    reference is the paper's manoeuvre (D6) of ``T``; ``wind_e`` (N, 6) is an earth-axes
    Dryden record (rows used cyclically), rotated into body axes each step."""
    n = P.B.shape[1]
    work = (np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(5))
    xn = np.zeros(12)
    wind = np.zeros(6)
    u = np.zeros(n)
    clip = np.zeros(n, np.int64)
    r9 = np.zeros(9)
    Rt = np.zeros((3, 3))
    nw = wind_e.shape[0]
    for k in range(n_steps):
        t = k * dt
        if use_traj:
            reference(t, T, r9)
            for j in range(9):
                ref[j] = r9[j]
        _sense(x, sigma, rng, meas.x)
        px4.step(cp, cs, t, dt, meas, ref, rep, cout)
        n_clip_total[0] += seqdesat.step(ap, ast, rep, cout, u_max, u, clip)
        for i in range(n):
            meas.u_last[i] = u[i]
        for j in range(6):
            wind[j] = wind_dist[j] if k >= k_dist else 0.0
        if nw > 0:
            dcm_body_from_earth(x[0], x[1], x[2], Rt)
            we = wind_e[k % nw]
            for i in range(3):
                wind[i] += Rt[i, 0] * we[0] + Rt[i, 1] * we[1] + Rt[i, 2] * we[2]
                wind[3 + i] += Rt[i, 0] * we[3] + Rt[i, 1] * we[4] + Rt[i, 2] * we[5]
        rk4_step(x, u, w_true, wind, P, dt, work, xn)
        for j in range(12):
            if not math.isfinite(xn[j]):
                return k
            x[j] = xn[j]
            traj[k, j] = x[j]
        for r in range(4):
            traj[k, 12 + r] = cout.wrench[r]
            traj[k, 16 + r] = ast.allocated[r]
        for j in range(3):
            traj[k, 20 + j] = ref[j]
    return n_steps


@kernel
def fly_indi(x, n_steps, dt, P, cp, cs, ap, ast, meas, ref, rep, cout, u_max, w_true, sigma, rng,
             k_dist, wind_dist, traj, n_clip_total, T, use_traj, wind_e):
    """As :func:`fly_px4` with the INDI controller and the WLS allocator."""
    n = P.B.shape[1]
    work = (np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(5))
    xn = np.zeros(12)
    wind = np.zeros(6)
    u = np.zeros(n)
    clip = np.zeros(n, np.int64)
    r9 = np.zeros(9)
    Rt = np.zeros((3, 3))
    nw = wind_e.shape[0]
    for k in range(n_steps):
        t = k * dt
        if use_traj:
            reference(t, T, r9)
            for j in range(9):
                ref[j] = r9[j]
        _sense(x, sigma, rng, meas.x)
        indi.step(cp, cs, t, dt, meas, ref, rep, cout)
        n_clip_total[0] += wls.step(ap, ast, rep, cout, u_max, u, clip)
        for i in range(n):
            meas.u_last[i] = u[i]
        for j in range(6):
            wind[j] = wind_dist[j] if k >= k_dist else 0.0
        if nw > 0:
            dcm_body_from_earth(x[0], x[1], x[2], Rt)
            we = wind_e[k % nw]
            for i in range(3):
                wind[i] += Rt[i, 0] * we[0] + Rt[i, 1] * we[1] + Rt[i, 2] * we[2]
                wind[3 + i] += Rt[i, 0] * we[3] + Rt[i, 1] * we[4] + Rt[i, 2] * we[5]
        rk4_step(x, u, w_true, wind, P, dt, work, xn)
        for j in range(12):
            if not math.isfinite(xn[j]):
                return k
            x[j] = xn[j]
            traj[k, j] = x[j]
        for r in range(4):
            traj[k, 12 + r] = cout.wrench[r]
            traj[k, 16 + r] = ast.allocated[r]
        for j in range(3):
            traj[k, 20 + j] = ref[j]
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


def run(kind: str, T=3.0, dt=1e-3, wind_step=None, t_step=1.0, sigma=0.0, seed=0, x0=None, ref=None,
        manoeuvre=None, wind_e=None, **kw):
    """Fly T seconds; returns (traj (N, 23), steps flown, setup dict). ``manoeuvre``: a
    TrajParams (the D6 rose) instead of the constant ``ref``; ``wind_e``: (N, 6) Dryden
    record in earth axes."""
    s = setup(kind, dt=dt, **kw)
    n_steps = int(round(T / dt))
    x = np.zeros(12) if x0 is None else np.asarray(x0, float).copy()
    if ref is not None:
        s["ref"][:] = ref
    traj = np.full((n_steps, 23), np.nan)
    wd = np.zeros(6) if wind_step is None else np.asarray(wind_step, float)
    w_true = s["rep"].w.copy()
    nclip = np.zeros(1, np.int64)
    k = s["fly"](x, n_steps, dt, s["P"], s["cp"], s["cs"], s["ap"], s["ast"], s["meas"], s["ref"], s["rep"],
                 s["cout"], s["vehicle"].rotor_speed_sq_max, w_true, sigma, np.random.default_rng(seed),
                 int(round(t_step / dt)), wd, traj, nclip,
                 manoeuvre if manoeuvre is not None else TrajParams(0.1, 0.0, 0.0, 0.0, 0.0), manoeuvre is not None,
                 np.zeros((0, 6)) if wind_e is None else np.ascontiguousarray(wind_e, dtype=float))
    s["nclip"] = int(nclip[0])
    return traj, k, s


def case1(kind: str, wind: str = "paper-indoor", seed: int = 0, duration_s: float = 65.0, **kw) -> dict:
    """Healthy Case 1 (D6 manoeuvre: climb to 10 m in 10 s, rose with w_d = 0.1 rad/s),
    D4 noise, Dryden ``wind`` preset: position RMS and max after the climb [m]."""
    from octoftc.environment.dryden import dryden_preset, simulate_dryden

    rng = np.random.default_rng(seed)
    we = None
    if wind != "none":
        _, we = simulate_dryden(dryden_preset(wind), duration_s, 1e-3, rng)
    man = TrajParams(0.1, -10.0, 10.0, 2.0, 1.0)
    traj, k, s = run(kind, T=duration_s, sigma=math.sqrt(3e-7), seed=seed + 1, manoeuvre=man, wind_e=we, **kw)
    e = np.linalg.norm(traj[:, 9:12] - traj[:, 20:23], axis=1)
    after = slice(int(10.0 / 1e-3), k)
    return dict(completed=k == traj.shape[0], rms_m=float(np.sqrt(np.mean(e[after] ** 2))),
                max_m=float(np.max(e[after])), steps=k)


if __name__ == "__main__":
    import sys

    for kind in sys.argv[1:] or ("px4", "indi"):
        for seed in range(3):
            print(kind, seed, case1(kind, seed=seed))
