"""The numbers of docs/model.md section 7 (issue 22: the realistic vehicle), printed.

Usage::

    .venv/bin/python benchmarks/eval_sensors.py --motor      # motor electrics of storm8-real
    .venv/bin/python benchmarks/eval_sensors.py --allan      # Allan fit of a 20 000-s static iris IMU record
    .venv/bin/python benchmarks/eval_sensors.py --estimator  # complementary estimator on storm8-real, hover
    .venv/bin/python benchmarks/eval_sensors.py --esc        # a propeller loss in flight: rpm vs duty ESC

Each section prints what docs/model.md quotes. ``--esc`` withholds the report (oracle 100 s late) so that the
allocator keeps commanding the
rotor. The estimator flights hover at the start point
(no climb, no rose) for 30 s, seed 1, and report the estimate's error (Measured.x minus the true
state) after 5 s: RMS and maximum per state.
"""

from __future__ import annotations

import argparse
import math

import numpy as np


def motor():
    import octoftc
    from octoftc.plant.motor import current_A, duty_voltage, motor_params, steady_speed_rpm
    from octoftc.plant.vehicle import RPM_TO_RADPS

    for name in ("storm8-real", "quadx-real", "hexa-real"):
        v = octoftc.load_vehicle(name)
        M = motor_params(v)
        om = v.hover_speed_rpm
        V = duty_voltage(M, om)
        nl = steady_speed_rpm(M, V, 0.0)
        d_si = v.torque_coeff_Nm_per_rpm2 / RPM_TO_RADPS ** 2
        tau = v.rotor_inertia_kgm2 / (M.kt * M.kt / M.R + 2 * d_si * om * RPM_TO_RADPS)
        vmax = M.R * (M.d * v.rotor_speed_max_rpm ** 2 / M.kt + M.i0) + M.ke * v.rotor_speed_max_rpm
        print(f"{name}: hover {om:.0f} rpm, k_t {M.kt:.6f} N m/A, current {current_A(M, om, 1.0):.3f} A "
              f"(propeller lost: {current_A(M, om, 0.0):.3f} A, half: {current_A(M, om, 0.5):.3f} A); duty-mode "
              f"voltage {V:.3f} V, unloaded speed {nl:.1f} rpm (+{100 * (nl / om - 1):.1f} %); open-loop "
              f"mechanical time constant {1000 * tau:.1f} ms; voltage at {v.rotor_speed_max_rpm:.0f} rpm "
              f"{vmax:.2f} V (battery {M.v_bat:g} V)")


def allan():
    from octoftc.sensors.imu import ImuConfig, imu_params, imu_state, static_record

    rate, block, T = 100.0, 10, 20000.0
    taus = np.array([0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100, 200, 500, 1000])
    cfg = ImuConfig(preset="px4-iris", rate_hz=rate, gyro_bias_correlation_s=None, accel_bias_correlation_s=None,
                    gyro_turn_on_bias=0.0, accel_turn_on_bias=0.0)
    ip = imu_params(cfg, 1.0 / rate)
    rng = np.random.Generator(np.random.PCG64(2026))
    st = imu_state(ip, rng)
    n = int(T * rate)
    out = np.zeros((n // block, 6))
    static_record(ip, st, rng, n, block, out)

    def adev(m, j):
        c = np.concatenate([[0.0], np.cumsum(out[:, j])])
        a = (c[m:] - c[:-m]) / m
        d = a[m:] - a[:-m]
        return math.sqrt(0.5 * np.mean(d * d))

    for name, cols, N0, K0 in (("gyro", range(3), cfg.gyro_noise_density, cfg.gyro_random_walk),
                               ("accel", range(3, 6), cfg.accel_noise_density, cfg.accel_random_walk)):
        a2 = np.array([np.mean([adev(int(round(t / 0.1)), j) ** 2 for j in cols]) for t in taus])
        A = np.column_stack([1.0 / taus, taus / 3.0]) / a2[:, None]
        a, c = np.linalg.lstsq(A, np.ones(len(taus)), rcond=None)[0]
        slope = np.polyfit(np.log(taus[-3:]), 0.5 * np.log(a2[-3:]), 1)[0]
        print(f"{name}: N = {math.sqrt(a):.4e} (set {N0:.4e}, {100 * (math.sqrt(a) / N0 - 1):+.1f} %), "
              f"K = {math.sqrt(c):.4e} (set {K0:.4e}, {100 * (math.sqrt(c) / K0 - 1):+.1f} %), "
              f"ADEV(1 s) = {math.sqrt(a2[3]):.4e}, slope over 200-1000 s {slope:.3f}")


def _hover(name="storm8-real", **changes):
    from octoftc.scenarios.builtin import builtin_scenario

    sc = builtin_scenario(name).with_(**{"trajectory.amplitude_m": 0.0, "trajectory.climb_s": 0.0,
                                         "trajectory.z_des_m": 0.0, "trajectory.ramp_s": 0.0, "after_s": 0.0})
    return sc.with_(**changes)


def estimator():
    from octoftc.sim.engine import simulate

    groups = (("attitude [deg]", ["phi", "theta", "psi"], 180 / math.pi), ("body velocity [m/s]", ["U", "V", "W"], 1),
              ("rates [rad/s]", ["p", "q", "r"], 1), ("position [m]", ["x_e", "y_e", "z_e"], 1))
    runs = [("storm8-real, paper-indoor", {}),
            ("storm8-real, paper-indoor, mocap fixes without attitude", {"fixes.attitude_sigma_rad": None}),
            ("storm8-real, moderate", {"wind.preset": "moderate"}),
            ("storm8-real, moderate, the estimator's default gains (k_P 1, k_R 1)",
             {"wind.preset": "moderate", "estimator.attitude_kp": 1.0, "estimator.fix_attitude_gain": 1.0}),
            ("storm8-real, moderate, gnss fixes (w_c = 0.5 rad/s)", {"wind.preset": "moderate",
                                                                      "fixes": {"preset": "gnss"},
                                                              "estimator.position_bandwidth_radps": 0.5}),
            ("storm8-real, moderate, px4-iris-vibration IMU", {"wind.preset": "moderate",
                                                                "imu": {"preset": "px4-iris-vibration"}})]
    for label, ch in runs:
        res = simulate(_hover(duration_s=30.0, **ch))
        t = res.channel("t")
        sel = t >= 5.0
        print(f"{label}: completed {res.completed}, position RMS error {res.metrics['position_rms_error_m']:.4f} m "
              f"(true position against the reference)")
        for g, names, k in groups:
            e = np.array([res.channel(f"{n}_meas")[sel] - res.channel(n)[sel] for n in names]) * k
            rms, mx = np.round(np.sqrt(np.mean(e ** 2, axis=1)), 4), np.round(np.abs(e).max(1), 4)
            print(f"    {g:20s} RMS {rms}  max {mx}")
    res = simulate(_hover(duration_s=12.0, **{"estimator.initial_attitude_error_deg": [8.0, -8.0, 30.0],
                                              "wind.enabled": False, "fdi": {"kind": "oracle", "delay_s": 100.0}}))
    t = res.channel("t")
    e = np.degrees(np.abs(np.array([res.channel(f"{n}_meas") - res.channel(n) for n in ("phi", "theta", "psi")])))
    for lim in (1.0, 0.5):
        idx = [np.flatnonzero(e[j] > lim) for j in range(3)]
        last = [t[i[-1]] if len(i) else 0.0 for i in idx]
        print(f"initial attitude error (8, -8, 30) deg, still air: last time above {lim} deg (phi, theta, psi): "
              f"{np.round(last, 3)} s")


def esc():

    for mode in ("rpm", "duty"):
        sc = _hover(duration_s=6.0, **{"faults.events": [{"rotor": 3, "onset_s": 4.0, "effectiveness": 0.0}],
                                       "telemetry.noise_rpm": 0.0, "telemetry.current_noise_A": 0.0,
                                       "wind.enabled": False, "fdi": {"kind": "oracle", "delay_s": 100.0}})
        import octoftc

        v = octoftc.load_vehicle("storm8-real")
        from octoftc.plant.motor import Motor

        sc = sc.with_(vehicle=v.replace(motor=Motor(**{**v.motor.__dict__, "esc": mode})))
        from octoftc.sim.engine import Simulator

        sim = Simulator(sc)
        sim.advance(3990)
        ls = sim.context.ls
        before = (sim.rotor_speeds_rpm[2], math.sqrt(ls.u[2]), ls.meas.current[2])
        sim.advance(300)
        after = (sim.rotor_speeds_rpm[2], math.sqrt(ls.u[2]), ls.meas.current[2])
        print(f"ESC {mode} (rotor 3's propeller lost at 4 s, not reported): before {before[0]:.1f} rpm (command "
              f"{before[1]:.1f}) {before[2]:.3f} A; 0.3 s after {after[0]:.1f} rpm (command {after[1]:.1f}) "
              f"{after[2]:.3f} A")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for s in ("motor", "allan", "estimator", "esc"):
        ap.add_argument(f"--{s}", action="store_true")
    a = ap.parse_args()
    every = ["motor", "allan", "estimator", "esc"]
    chosen = [s for s in every if getattr(a, s)] or every
    for s in chosen:
        print(f"== {s}")
        globals()[s]()
