"""Yaw-free flight through the real loop (``octoftc.sim.engine.simulate``): the built-in
primary-axis scenarios, and the paper-fidelity J_r table of Cases 4 and 5.

    python benchmarks/spin_loop.py --targets     # the SPIN built-ins (docs/spinning.md, section 5)
    python benchmarks/spin_loop.py --jr-table    # case4/5-paper (SMC, paper option) over J_r
    python benchmarks/spin_loop.py --auto-fdi oracle kalman --seeds 6   # case4-auto-seq per detector and seed

Metrics after the climb (t >= 10 s): position RMS [m], body tilt RMS and max [deg], mean yaw
rate [deg/s]. Wind paper-indoor and noise on, seed 1, the paper's 65-s manoeuvre.
"""

from __future__ import annotations

import argparse
import time

from octoftc.plant.vehicle import load_vehicle
from octoftc.scenarios.builtin import SPIN, builtin_scenario
from octoftc.sim.engine import simulate

JR = (0.0, 1e-5, 2e-5, 5.3e-5, 1e-4)


def row(label, res, extra=""):
    m = res.metrics
    fail = "" if res.completed else f" ({res.failure['reason']} at {res.failure['time_s']:.2f} s)"
    f = lambda v, fmt=".3f": "n/a" if v is None else format(v, fmt)  # noqa: E731
    return (f"| {label} |{extra} {'yes' if res.completed else 'no' + fail} | {f(m['position_rms_error_m'])} | "
            f"{f(m['tilt_rms_deg'])} | {f(m['tilt_max_deg'])} | {f(m['yaw_rate_mean_dps'], '+.0f')} | {m['mode']} |")


def targets(names):
    print("| scenario | completed | pos RMS [m] | tilt RMS [deg] | tilt max [deg] | mean yaw rate [deg/s] | mode |")
    print("|---|---|---|---|---|---|---|")
    for name in names:
        t0 = time.perf_counter()
        res = simulate(builtin_scenario(name))
        print(row(name, res) + f"  <!-- {time.perf_counter() - t0:.0f} s -->", flush=True)


def jr_table(cases):
    print("| scenario | J_r [kg m^2] | completed | pos RMS [m] | tilt RMS [deg] | tilt max [deg] | "
          "mean yaw rate [deg/s] | mode |")
    print("|---|---|---|---|---|---|---|---|")
    base = load_vehicle("storm8")
    for name in cases:
        for jr in JR:
            veh = base.replace(name=f"storm8-jr{jr:g}", rotor_inertia_kgm2=jr)
            res = simulate(builtin_scenario(name).with_(vehicle=veh))
            print(row(name, res, f" {jr:g} |"), flush=True)


def auto_fdi(kinds, seeds):
    """case4-auto-seq (rotors 1, 2, 5, 6, 3 at 20-40 s, controller auto) with each FDI kind, seeds 1..N."""
    print("| fdi | seed | completed | pos RMS [m] | tilt RMS [deg] | tilt max [deg] | switch at [s] | "
          "rotor 3 (yaw loss) detected after [ms] | all isolated | false alarms | mode at end |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for kind in kinds:
        for s in range(1, seeds + 1):
            res = simulate(builtin_scenario("case4-auto-seq").with_(seed=s, fdi={"kind": kind}, log_every=0))
            m = res.metrics
            fdi = m.get("fdi") or {}
            ev = {e["rotor"]: e for e in fdi.get("events", [])}
            d3 = ev.get(3, {}).get("delay_s")
            fail = "" if res.completed else f" ({res.failure['reason']} at {res.failure['time_s']:.2f} s)"
            f = lambda v, fmt=".3f": "n/a" if v is None else format(v, fmt)  # noqa: E731
            print(f"| {kind} | {s} | {'yes' if res.completed else 'no' + fail} | {f(m['position_rms_error_m'])} | "
                  f"{f(m['tilt_rms_deg'])} | {f(m['tilt_max_deg'])} | {f(m['mode_full_s'], '.3f')} | "
                  f"{'n/a' if d3 is None else format(1e3 * d3, '.0f')} | "
                  f"{all(e['isolated_correctly'] for e in ev.values()) if ev else 'n/a'} | "
                  f"{fdi.get('false_alarms', 'n/a')} | {m['mode']} |", flush=True)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", action="store_true")
    ap.add_argument("--jr-table", action="store_true")
    ap.add_argument("--auto-fdi", nargs="*", default=None, metavar="KIND",
                    help="case4-auto-seq with these FDI kinds (e.g. oracle kalman)")
    ap.add_argument("--seeds", type=int, default=6, help="seeds 1..N for --auto-fdi (default 6)")
    ap.add_argument("--names", nargs="*", default=None, help="scenarios (default: all SPIN / case4-paper case5-paper)")
    a = ap.parse_args()
    if a.targets:
        targets(a.names or list(SPIN))
    if a.jr_table:
        jr_table(a.names or ["case4-paper", "case5-paper"])
    if a.auto_fdi:
        auto_fdi(a.auto_fdi, a.seeds)
