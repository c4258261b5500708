"""The hexa preset with one or two rotors lost (6 + 15 sets): classification, symmetry, and flight.

    python benchmarks/hexa_sets.py                 # the table of docs/spinning.md, "Other airframes"
    python benchmarks/hexa_sets.py --seeds 6       # seeds 1..6 per set (completed k/6, worst RMS)
    python benchmarks/hexa_sets.py --harness       # also the sets that do not fly, in the primary-axis harness

For every set:

* **class, spin, tilt**: :func:`octoftc.campaign.classify.classify_mask` (the sweep's classification:
  ``level`` / ``level-spinning`` / ``relaxed`` / ``none`` with the hover's spin rate and tilt).
* **least-tilt tilted hover**: the least-tilt relaxed hover with a tilt > 0.1 deg from
  :func:`octoftc.plant.equilibria.analyse_hover` (``relaxed="always"``), for information.
* **margins** at the level hover: the largest roll / pitch moment (both signs, the least of the
  four; yaw free) and yaw moment (the least of both signs; roll and pitch at 0) that the healthy
  rotors can add while still holding F_z = -m g within [0, Omega_max^2] (a linear programme per
  direction, :func:`octoftc.plant.geometry.moment_margins`). 0 means the hover sits on the boundary of the
  attainable set in that direction: the controller cannot push that way at all.
* **orbits**: the permutations of the rotors that map the vehicle onto itself
  (:func:`symmetry_orbits`). ``trim`` allows any rotation or mirror of (L, M) and a sign of N: the level
  trims of the sets in one orbit are the same rotor speeds, permuted. ``dyn`` also keeps the inertia and
  the handedness of the spins (the full dynamics): the relaxed hovers agree there too.
* **flight**: the class's controller (``smc`` for ``level``; ``primary-axis`` with ``modes.select =
  "trim"`` for ``level-spinning`` / ``relaxed``), the fault at t = 0, the paper's 65-s manoeuvre, wind
  ``paper-indoor`` and noise on; metrics after the climb (t >= 10 s).
"""

from __future__ import annotations

import argparse
import itertools
import math
import time

import numpy as np

from octoftc.campaign.classify import classify_mask
from octoftc.plant.equilibria import analyse_hover
from octoftc.plant.geometry import effectiveness_matrix, moment_margins
from octoftc.plant.vehicle import load_vehicle
from octoftc.scenarios.schema import parse_scenario
from octoftc.sim.engine import simulate


def symmetry_orbits(vehicle, B: np.ndarray, tol: float = 1e-9):
    """(trim group, dynamic group): lists of rotor permutations (tuples p, rotor i -> p[i]).

    trim: B[:, p[i]] = T B[:, i] for all i, with T = diag(1, R, s), R orthogonal 2x2, s = +-1.
    dyn:  additionally s = det R (moments are pseudo-vectors: a mirror reverses the spins) and
          R diag(Ixx, Iyy) R^T = diag(Ixx, Iyy)."""
    n = B.shape[1]
    I2 = np.diag(np.asarray(vehicle.inertia_kgm2, dtype=float)[:2])
    trim, dyn = [], []
    X = B[1:3]
    for p in itertools.permutations(range(n)):
        Y = B[1:3, list(p)]
        if not np.allclose(B[0, list(p)], B[0], atol=tol * abs(B[0]).max()):
            continue
        R, *_ = np.linalg.lstsq(X.T, Y.T, rcond=None)
        R = R.T
        if not (np.allclose(R @ X, Y, atol=1e-9 * abs(X).max()) and np.allclose(R @ R.T, np.eye(2), atol=1e-9)):
            continue
        for s in (1.0, -1.0):
            if np.allclose(B[3, list(p)], s * B[3], atol=1e-9 * abs(B[3]).max()):
                trim.append(p)
                if s == round(np.linalg.det(R)) and np.allclose(R @ I2 @ R.T, I2, atol=1e-12):
                    dyn.append(p)
    return trim, dyn


def orbit_label(lost: tuple[int, ...], group) -> tuple[int, ...]:
    """The orbit's representative: the least image (rotor numbers from 1) of the lost set."""
    return min(tuple(sorted(p[i - 1] + 1 for i in lost)) for p in group)


def fly(vehicle: str, w, hover_class: str, seed: int):
    d = {"name": "hexa-set", "vehicle": vehicle, "faults": {"effectiveness": [float(v) for v in w], "onset_s": 0.0},
         "seed": seed, "log_every": 0}
    if hover_class in ("level-spinning", "relaxed"):
        d.update(controller={"kind": "primary-axis"}, modes={"select": "trim"})
    if hover_class == "relaxed":  # a relaxed set cannot spin up from a level start: start in its hover
        d.update(initial={"state": "relaxed-hover"})
    return simulate(parse_scenario(d, source="hexa_sets")).metrics


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default="hexa")
    ap.add_argument("--lost", type=int, nargs="*", default=[1, 2], help="how many rotors lost (default 1 2)")
    ap.add_argument("--seeds", type=int, default=1, help="seeds 1..N per set (default 1)")
    ap.add_argument("--harness", action="store_true", help="the sets that do not fly: primary-axis harness from "
                    "their relaxed equilibrium and from rest (15 s hover hold)")
    a = ap.parse_args(argv)
    veh = load_vehicle(a.vehicle)
    B = effectiveness_matrix(veh)
    n = veh.n_rotors
    trim_g, dyn_g = symmetry_orbits(veh, B)
    print(f"vehicle {veh.name}: {len(trim_g)} permutations keep the level trim, {len(dyn_g)} the dynamics; "
          f"seeds 1..{a.seeds}")
    print("| lost | healthy | orbit (trim / dyn) | class | spin [deg/s] | tilt [deg] | level trim [rpm] | "
          "margin L/M, N [N m] | least-tilt tilted hover | controller | completed | pos RMS [m] | tilt RMS [deg] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    failed = []
    t0 = time.perf_counter()
    for k in a.lost:
        for lost in itertools.combinations(range(1, n + 1), k):
            w = np.array([0.0 if i + 1 in lost else 1.0 for i in range(n)])
            mask = "".join("0" if i + 1 in lost else "1" for i in range(n))
            c = classify_mask(mask, vehicle=a.vehicle)
            an = analyse_hover(veh, w, relaxed="always", n_starts=16)
            spinning = [h for h in an.relaxed if math.degrees(h.tilt_rad) > 0.1]
            rh = (f"{math.degrees(spinning[0].tilt_rad):.2f} deg, {math.degrees(spinning[0].spin_radps):+.0f} deg/s"
                  if spinning else "none")
            trim = ("none" if an.level is None else
                    " ".join(f"{v:.0f}" for v in sorted(an.level.rotor_speed_rpm)[::-1]))
            m_lm, m_n = moment_margins(B, w, veh.weight_N, veh.rotor_speed_sq_max)
            ctrl = "smc" if c.hover_class == "level" else "primary-axis" if c.hover_class != "none" else "-"
            ms = [fly(a.vehicle, w, c.hover_class, s) for s in range(1, a.seeds + 1)] if ctrl != "-" else []
            done = sum(m["completed"] for m in ms)
            fails = [m["failure"] for m in ms if not m["completed"]]
            f = lambda key, ms=ms, done=done: (max(m[key] for m in ms if m["completed"]) if done else math.nan)
            first = f" (first: {fails[0]['reason']} at {fails[0]['time_s']:.2f} s)" if fails else ""
            comp = f"{done}/{len(ms)}" + first
            if fails:
                failed.append((lost, w))
            print(f"| {','.join(map(str, lost))} | {mask} | {orbit_label(lost, trim_g)} / {orbit_label(lost, dyn_g)} | "
                  f"{c.hover_class} | {c.relaxed_spin_dps:+.1f} | {c.relaxed_tilt_deg:.2f} | {trim} | "
                  f"{round(m_lm, 3) + 0.0:.3f}, {round(m_n, 3) + 0.0:.3f} | {rh} | {ctrl} | {comp} | "
                  f"{f('position_rms_error_m'):.3f} | {f('tilt_rms_deg'):.2f} |", flush=True)
    print(f"\n{time.perf_counter() - t0:.0f} s; pos/tilt RMS: the worst completed seed")
    if a.harness and failed:
        from octoftc.control.primary_axis import Config
        from octoftc.control.primary_axis.harness import simulate as harness

        print("\n| lost | design hover (tilt, spin) | from its equilibrium: failed at [s], pos RMS [m], tilt RMS [deg] "
              "| from rest |")
        print("|---|---|---|---|")
        for lost, w in failed:
            cells = []
            for start in ("equilibrium", "rest"):
                r = harness(veh, w, Config(), duration_s=15.0, start=start, seed=1, wind="paper-indoor", decimate=50,
                            hold=(0.0, 0.0, -10.0) if start == "equilibrium" else (0.0, 0.0, 0.0))
                p, t = r.rms(5.0)
                cells.append(f"{'-' if math.isnan(r.failed_at_s) else f'{r.failed_at_s:.2f}'}, {p:.3f}, {t:.2f}")
            from octoftc.control.primary_axis.design import select_hover
            h = select_hover(veh, w, speed_min_fraction=Config().speed_min_fraction)
            print(f"| {','.join(map(str, lost))} | {math.degrees(h.tilt_rad):.2f} deg, "
                  f"{math.degrees(h.spin_radps):+.0f} deg/s | {cells[0]} | {cells[1]} |", flush=True)


if __name__ == "__main__":
    main()
