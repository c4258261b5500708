"""The slowest decay of each primary-axis design against the position loop's (docs/spinning.md, hexa {1,2}).

    python benchmarks/design_decay.py --vehicle hexa [--lowest 12]
    python benchmarks/design_decay.py --vehicle hexa --fly 110000 --scales 1 0.5 0.25 [--hold] [--still]

For every set with a design (``primary_axis.design``; the single-rotor designs are left out, their
position loop is the LQR's own), sigma_in = min |Re lambda| over the closed-loop poles of A - B K
whose eigenvector is mostly not the yaw rate r (the slowest reduced-attitude mode), beside the
position loop's fastest decay sigma_out = max |Re| of s^3 + K_d s^2 + K_p s + K_i (the defaults
K_p = 4, K_d = 3.6, K_i = 0.5 give 1.73 1/s). ``--fly MASK`` flies that set from its relaxed hover
(primary-axis, ``modes.select = "trim"``, wind ``paper-indoor`` and noise unless ``--still``; the
paper's manoeuvre, or a hover hold with ``--hold``, 65 s, seed 1) at each ``controller.position_scale``
of ``--scales`` (the position gains frequency-scaled: K_p s^2, K_d s, K_i s^3, every outer pole
times s), and prints the coupled loop's Floquet growth rate there (:mod:`octoftc.sim.coupled`).
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from octoftc.control.primary_axis import Config, design
from octoftc.errors import DesignError
from octoftc.plant.vehicle import load_vehicle


def outer_decay(kp: float, kd: float, ki: float) -> float:
    """max |Re| of the position loop's poles (double integrator with PID): s^3 + kd s^2 + kp s + ki."""
    return float(max(-np.roots([1.0, kd, kp, ki]).real))


def slowest_decay(d) -> float:
    """min |Re lambda| of A - B K over the modes whose eigenvector is mostly not the yaw rate."""
    ev, V = np.linalg.eig(d.A - d.B @ d.K)
    keep = []
    for j in range(len(ev)):
        v = np.abs(V[:, j])
        if v.size <= 4 or v[4] / v.sum() < 0.5:
            keep.append(-ev[j].real)
    return float(min(keep))


def table(vehicle: str, lowest: int) -> None:
    veh = load_vehicle(vehicle)
    cfg = Config()
    n = veh.n_rotors
    rows = []
    for k in range(2, n + 1):
        for s in itertools.combinations(range(n), k):
            w = np.zeros(n)
            w[list(s)] = 1.0
            try:
                d = design(cfg, veh, w)
            except DesignError:
                continue
            rows.append((slowest_decay(d), "{" + ",".join(str(i + 1) for i in s) + "}",
                         float(np.degrees(d.hover.tilt_rad)), float(np.degrees(d.hover.spin_radps))))
    rows.sort()
    print(f"{vehicle}: {len(rows)} multi-rotor designs; position loop sigma_out = "
          f"{outer_decay(cfg.pos_kp, cfg.pos_kd, cfg.pos_ki):.2f} 1/s")
    print("| set (healthy) | sigma_in [1/s] | tilt [deg] | spin [deg/s] |\n|---|---|---|---|")
    for sig, name, tilt, spin in rows[:lowest]:
        print(f"| {name} | {sig:.2f} | {tilt:.1f} | {spin:.0f} |")


def fly(vehicle: str, mask: str, scales, hold: bool, still: bool) -> None:
    from octoftc.scenarios.schema import parse_scenario
    from octoftc.sim.coupled import analysis_scenario, coupled_stability
    from octoftc.sim.engine import Simulator, simulate

    cfg = Config()
    for sf in scales:
        d = {"name": f"{vehicle}-{mask}", "vehicle": vehicle, "seed": 1, "log_every": 0,
             "faults": {"effectiveness": [float(c) for c in mask], "onset_s": 0.0},
             "controller": {"kind": "primary-axis", "position_scale": sf},
             "modes": {"select": "trim"}, "initial": {"state": "relaxed-hover"},
             "wind": {"enabled": not still}, "noise": {"enabled": not still}}
        if hold:
            d["trajectory"] = {"amplitude_m": 0.0, "climb_s": 0.0, "z_des_m": 0.0, "ramp_s": 0.0}
        sc = parse_scenario(d, source="design_decay.py")
        r = simulate(sc)
        so = outer_decay(cfg.pos_kp * sf ** 2, cfg.pos_kd * sf, cfg.pos_ki * sf ** 3)
        end = "completed" if r.completed else f"{r.failure['reason']} at {r.failure['time_s']:.2f} s"
        st = coupled_stability(analysis_scenario(sc, [float(c) for c in mask], sf), simulator=Simulator)
        print(f"scale {sf:.3g} (sigma_out {so:.2f} 1/s; coupled loop's Floquet growth rate {st.growth_rate:+.3f} 1/s): "
              f"{end}, position RMS {r.metrics['position_rms_error_m']}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--vehicle", default="hexa")
    ap.add_argument("--lowest", type=int, default=12)
    ap.add_argument("--fly", metavar="MASK")
    ap.add_argument("--scales", type=float, nargs="+", default=[1.0, 0.5, 0.25])
    ap.add_argument("--hold", action="store_true")
    ap.add_argument("--still", action="store_true")
    a = ap.parse_args()
    if a.fly:
        fly(a.vehicle, a.fly, a.scales, a.hold, a.still)
    else:
        table(a.vehicle, a.lowest)


if __name__ == "__main__":
    main()
