"""A small closed-loop harness for the primary-axis controller (until the stage-based loop of
issue 7 takes it): plant RK4 (:func:`octoftc.plant.dynamics.rk4_step`), the controller's
``step``, and an allocation of (F_z, L, M) by the pseudo-inverse of the healthy columns
W B^T (B W^2 B^T)^+ (rows F_z, L, M; yaw free) clipped to [0, Omega_max^2]. As in the project's
joint allocator (``redistribute = true``), when a healthy rotor's command falls below zero it
is set to zero and the demand is re-allocated over the others (one step of the cascaded
generalised inverse; rows scaled to thrust and angular acceleration, F_z, L/Ixx, M/Iyy).

Not the project's loop: Dryden gusts (earth axes, sampled beforehand by
:func:`octoftc.environment.dryden.simulate_dryden` and rotated into body axes each step, as the
loop does), Gaussian state noise, both from seeded ``numpy.random.Generator`` s; no FDI (the
design's fault set is the truth), no motor lag.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..._numba import kernel
from ...allocation.matrices import weighted_pinv
from ...plant.dynamics import N_STATES, plant_params, rk4_step, rk4_work
from ...plant.geometry import effectiveness_matrix
from ...plant.vehicle import Vehicle
from ...scenarios.trajectory import TrajParams, reference
from ...sim.contracts import REF_SIZE, Measured, new_controller_output, new_report
from . import Config, build_for, init_state, step


class HarnessResult(NamedTuple):
    t: np.ndarray  # (N,) s, logged samples
    x: np.ndarray  # (N, 12) true state
    ref: np.ndarray  # (N, 3) p_d NED [m]
    u: np.ndarray  # (N, n) rotor commands [rpm^2]
    tilt_deg: np.ndarray  # (N,) body tilt acos(cos phi cos theta)
    pos_err_m: np.ndarray  # (N,) |p - p_d|
    failed_at_s: float  # NaN if the run completed
    clip_fraction: float  # fraction of rotor-steps at a bound (healthy rotors)

    def rms(self, after_s: float = 0.0) -> tuple[float, float]:
        """(position RMS [m], tilt RMS [deg]) over t >= after_s."""
        k = self.t >= after_s
        return float(np.sqrt(np.mean(self.pos_err_m[k] ** 2))), float(np.sqrt(np.mean(self.tilt_deg[k] ** 2)))


@kernel
def _run(params, state, meas, report, out, A_alloc, A_minus, w, healthy, u_max, P, dt, n_steps, traj, track, hold,
         noise, gust, wind, x, work, x_next, u, ref, ref9, decim, log_t, log_x, log_ref, log_u, tilt_stop):
    n = u.shape[0]
    n_clip = 0
    j = 0
    for k in range(n_steps):
        t = k * dt
        if track:
            reference(t, traj, ref9)
            for i in range(9):
                ref[i] = ref9[i]
        else:
            for i in range(3):
                ref[i] = hold[i]
                ref[3 + i] = 0.0
                ref[6 + i] = 0.0
        for i in range(N_STATES):
            meas.x[i] = x[i] + noise[k % noise.shape[0], i]
        # air: gusts (earth axes) into body axes, wind_b = R g
        kg = k % gust.shape[0]
        cph, sph = math.cos(x[0]), math.sin(x[0])
        cth, sth = math.cos(x[1]), math.sin(x[1])
        cps, sps = math.cos(x[2]), math.sin(x[2])
        for blk in range(2):
            g0 = gust[kg, 3 * blk]
            g1 = gust[kg, 3 * blk + 1]
            g2 = gust[kg, 3 * blk + 2]
            wind[3 * blk] = cth * cps * g0 + cth * sps * g1 - sth * g2
            wind[3 * blk + 1] = ((sph * sth * cps - cph * sps) * g0 + (sph * sth * sps + cph * cps) * g1
                                 + sph * cth * g2)
            wind[3 * blk + 2] = ((cph * sth * cps + sph * sps) * g0 + (cph * sth * sps - sph * cps) * g1
                                 + cph * cth * g2)
        step(params, state, t, dt, meas, ref, report, out)
        worst = -1
        vmin = 0.0
        for i in range(n):
            v = 0.0
            for c in range(3):
                v += A_alloc[i, c] * out.wrench[c]
            u[i] = v
            if healthy[i] and v < vmin:
                vmin = v
                worst = i
        if worst >= 0:
            n_clip += 1
        for i in range(n):
            v = u[i]
            if worst >= 0:
                v = 0.0
                for c in range(3):
                    v += A_minus[worst, i, c] * out.wrench[c]
            if not healthy[i]:
                v = 0.0
            elif v < 0.0:
                v = 0.0
                n_clip += 1
            elif v > u_max:
                v = u_max
                n_clip += 1
            u[i] = v
            meas.u_last[i] = v
        if k % decim == 0:
            log_t[j] = t
            for i in range(N_STATES):
                log_x[j, i] = x[i]
            for i in range(3):
                log_ref[j, i] = ref[i]
            for i in range(n):
                log_u[j, i] = u[i]
            j += 1
        rk4_step(x, u, w, wind, P, dt, work, x_next)
        bad = False
        for i in range(N_STATES):
            if not math.isfinite(x_next[i]):
                bad = True
            x[i] = x_next[i]
        c = math.cos(x[0]) * math.cos(x[1])
        if bad or c < math.cos(tilt_stop):
            return k + 1, j, n_clip
    return n_steps, j, n_clip


def simulate(vehicle: Vehicle, effectiveness, config: Config | None = None, duration_s: float = 20.0,
             dt: float = 1e-3, track: bool = False, start: str = "equilibrium", hold=(0.0, 0.0, -10.0),
             noise_var: float = 3e-7, seed: int = 1, wind: str | None = "paper-indoor", u_max: float | None = None,
             decimate: int = 10, tilt_stop_deg: float = 80.0, params=None) -> HarnessResult:
    """Fly the primary-axis controller on ``vehicle`` with rotors ``effectiveness`` (n,).

    start : "equilibrium" (spinning at the designed relaxed hover at ``hold`` / the trajectory's
        start) or "rest" (level, no rotation: the spin-up is flown too)
    track : fly the paper's manoeuvre (climb to 10 m in 10 s and the rose of eq. 103) instead of a
        hover hold at ``hold`` (NED [m])
    noise_var : variance of the Gaussian noise on every measured state (D4: 3e-7)
    wind : Dryden preset name (``octoftc wind --preset``) or None for still air
    seed : noise and wind generators are ``SeedSequence(seed).spawn(2)``
    """
    cfg = Config() if config is None else config
    w = np.ascontiguousarray(effectiveness, dtype=float)
    B = effectiveness_matrix(vehicle)
    if params is None:
        params = build_for(cfg, vehicle, dt, B, w)
    state = init_state(params)
    n = vehicle.n_rotors
    meas = Measured(x=np.zeros(12), rotor_rpm=np.full(n, np.nan), u_last=np.zeros(n))
    report = new_report(n)
    report.w[:] = w
    out = new_controller_output()
    wa = np.ascontiguousarray(params.w_alloc[0])  # the controller's allocation set (rotors = "trim": a subset)
    A_alloc = np.ascontiguousarray(weighted_pinv(B[:3], wa))
    D = np.diag([1.0, 1.0 / vehicle.inertia_kgm2[0], 1.0 / vehicle.inertia_kgm2[1]])
    A_minus = np.zeros((n, n, 3))
    for i in range(n):
        wi = wa.copy()
        wi[i] = 0.0
        A_minus[i] = weighted_pinv(D @ B[:3], wi) @ D
    P = plant_params(vehicle)
    umax = vehicle.rotor_speed_sq_max if u_max is None else float(u_max)
    n_steps = int(round(duration_s / dt))
    ss_noise, ss_wind = np.random.SeedSequence(seed).spawn(2)
    rng = np.random.default_rng(ss_noise)
    if wind is None or wind == "none":
        gust = np.zeros((1, 6))
    else:
        from ...environment.dryden import dryden_preset, simulate_dryden

        gust = simulate_dryden(dryden_preset(wind), duration_s, dt, np.random.default_rng(ss_wind))[1]
    noise = rng.normal(0.0, math.sqrt(noise_var), size=(min(n_steps, 200_000), N_STATES)) if noise_var > 0 \
        else np.zeros((1, N_STATES))
    traj = TrajParams(omega_d=0.1, z_des=-10.0, climb_s=10.0, ramp_s=2.0, amplitude_m=1.0)
    x = np.zeros(N_STATES)
    if start == "equilibrium":
        from ...plant.equilibria import equilibrium_state

        h = _hover_of(params, vehicle, wa, cfg)
        x = equilibrium_state(h.axis, h.body_rate, h.body_velocity)
        if not track:
            x[9:12] = hold
    elif start != "rest":
        raise ValueError(f"start must be 'equilibrium' or 'rest', got {start!r}")
    nlog = n_steps // decimate + 1
    log_t = np.zeros(nlog)
    log_x = np.zeros((nlog, N_STATES))
    log_ref = np.zeros((nlog, 3))
    log_u = np.zeros((nlog, n))
    ref = np.zeros(REF_SIZE)
    steps, j, n_clip = _run(params, state, meas, report, out, A_alloc, A_minus, w, wa > 0, umax, P, dt, n_steps, traj,
                            track,
                            np.asarray(hold, dtype=float), noise, np.ascontiguousarray(gust), np.zeros(6), x,
                            rk4_work(), np.zeros(N_STATES), np.zeros(n), ref, np.zeros(9), decimate, log_t, log_x,
                            log_ref, log_u, math.radians(tilt_stop_deg))
    log_t, log_x, log_ref, log_u = log_t[:j], log_x[:j], log_ref[:j], log_u[:j]
    tilt = np.degrees(np.arccos(np.clip(np.cos(log_x[:, 0]) * np.cos(log_x[:, 1]), -1, 1)))
    perr = np.linalg.norm(log_x[:, 9:12] - log_ref, axis=1)
    failed = math.nan if steps == n_steps else steps * dt
    return HarnessResult(t=log_t, x=log_x, ref=log_ref, u=log_u, tilt_deg=tilt, pos_err_m=perr, failed_at_s=failed,
                         clip_fraction=n_clip / max(1, steps * int(np.sum(w > 0))))


_HOVERS: dict = {}


def _hover_of(params, vehicle, w, cfg):
    """The relaxed hover the params were designed about (recomputed; cached per design)."""
    key = (vehicle, tuple(w), params.s_bar[0, -1].tobytes())
    if key not in _HOVERS:
        from .design import select_hover

        _HOVERS[key] = select_hover(vehicle, w, speed_min_fraction=cfg.speed_min_fraction)
    return _HOVERS[key]


# ----------------------------------------------------------------------------------------
# the measured table of docs/spinning.md:  python -m octoftc.control.primary_axis.harness
# ----------------------------------------------------------------------------------------
CASES = (("storm8", "case4 {4,7,8}", (0, 0, 0, 1, 0, 0, 1, 1)), ("storm8", "case5 {1,5}", (1, 0, 0, 0, 1, 0, 0, 0)),
         ("quad-x", "quad-x, rotor 4 lost", (1, 1, 1, 0)), ("quad-x", "quad-x, rotors 2+4 lost", (1, 0, 1, 0)))


def main(argv=None) -> None:
    import argparse

    from ...plant.vehicle import load_vehicle
    from . import design

    ap = argparse.ArgumentParser(description="primary-axis controller in the small harness: the paper's manoeuvre "
                                 "from rest (65 s, wind paper-indoor, noise 3e-7)")
    ap.add_argument("--duration", type=float, default=65.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jr", default="5.3e-5,1e-4,2e-4", help="rotor inertias [kg m^2], comma separated")
    ap.add_argument("--wind", default="paper-indoor")
    ap.add_argument("--survey", action="store_true", help="instead: every set of --vehicle without a level hover "
                    "(hover hold, 15 s, from its equilibrium and from rest)")
    ap.add_argument("--vehicle", default="storm8", help="vehicle of --survey")
    ap.add_argument("--min-healthy", type=int, default=1, help="--survey: only sets with at least this many rotors")
    ap.add_argument("--rotors", default="all", choices=("all", "trim"), help="--survey: Config.rotors")
    a = ap.parse_args(argv)
    if a.survey:
        survey(a.seed, a.wind, vehicle=a.vehicle, min_healthy=a.min_healthy, config=Config(rotors=a.rotors))
        return
    print("| airframe / set | J_r [kg m^2] | hover tilt [deg] | spin [deg/s] | completed | pos RMS [m] "
          "| tilt RMS [deg] | max tilt [deg] | redistributed steps |")
    print("|---|---|---|---|---|---|---|---|---|")
    for vname, label, w in CASES:
        for jr in (float(v) for v in a.jr.split(",")):
            veh = load_vehicle(vname).replace(rotor_inertia_kgm2=jr)
            d = design(Config(), veh, np.asarray(w, dtype=float))
            r = simulate(veh, w, duration_s=a.duration, track=True, start="rest", seed=a.seed, wind=a.wind)
            ok = math.isnan(r.failed_at_s)
            pos, tilt = r.rms(10.0) if ok else (math.nan, math.nan)
            print(f"| {label} | {jr:g} | {d.hover.tilt_deg:.2f} | {d.hover.spin_dps:+.0f} | "
                  f"{'yes' if ok else f'no ({r.failed_at_s:.1f} s)'} | {pos:.3f} | {tilt:.2f} | "
                  f"{float(np.max(r.tilt_deg[r.t >= 10.0])) if ok else math.nan:.2f} | {r.clip_fraction:.3f} |")


def survey(seed: int = 1, wind: str | None = "paper-indoor", duration_s: float = 15.0, vehicle: str = "storm8",
           min_healthy: int = 1, config: Config | None = None) -> dict:
    """Hover hold of every set of ``vehicle`` whose class is level-spinning or relaxed, started at
    its equilibrium (10 m up) and from rest; prints one line per set and the counts."""
    import collections

    from ...campaign.spec import all_masks
    from ...plant.equilibria import analyse_hover
    from ...plant.vehicle import load_vehicle
    from . import design, rotor_subset

    veh = load_vehicle(vehicle)
    cfg = Config() if config is None else config
    cnt: collections.Counter = collections.Counter()
    for m in all_masks(None, veh.n_rotors):
        if m.count("1") < min_healthy:
            continue
        w = np.array([float(c) for c in m])
        cls = analyse_hover(veh, w, relaxed="if-needed", n_starts=16).hover_class
        if cls == "level":
            continue
        try:
            d = design(cfg, veh, rotor_subset(cfg, veh, w))
        except Exception as exc:  # noqa: BLE001  (reported per set)
            print(f"{m} {cls}: no design ({str(exc)[:70]})")
            cnt[(cls, "no design")] += 1
            continue
        res = []
        for start in ("equilibrium", "rest"):
            r = simulate(veh, w, cfg, duration_s=duration_s, start=start, seed=seed, wind=wind, decimate=50,
                         hold=(0.0, 0.0, -10.0) if start == "equilibrium" else (0.0, 0.0, 0.0))
            ok = math.isnan(r.failed_at_s) and r.rms(5.0)[0] < 0.5
            res.append(ok)
            cnt[(cls, start, ok)] += 1
        print(f"{m} {cls} tilt {d.hover.tilt_deg:.1f} from-equilibrium {res[0]} from-rest {res[1]}", flush=True)
    print(dict(cnt))
    return dict(cnt)


if __name__ == "__main__":
    main()
