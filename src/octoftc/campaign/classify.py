"""Classify a fault set before it is flown: controllable mode and hover feasibility.

* **mode** (Table 1 / D8) from the rank of the healthy columns of B:
  ``full`` [F_z L M N], ``no-yaw`` [F_z L M], ``roll-only`` [F_z, one moment axis], ``none``.
* **hover**: do non-negative rotor commands ``0 <= Omega^2 <= Omega_max^2`` exist that hold a
  level hover (thrust = weight, zero roll and pitch moment)? Checked twice, with the yaw
  moment held at zero (``hover_full``) and with yaw free (``hover_level``, the vehicle may
  spin). The mode's own question is ``hover_feasible``: ``hover_full`` in full mode,
  ``hover_level`` in no-yaw and roll-only mode, False in mode none.

``predicted`` sums it up:

* ``hover``      the mode's wrench rows can be held: expected to survive;
* ``spin-only``  full rank, but the yaw moment cannot be zero with non-negative speeds (all
  the healthy rotors that could balance the torque of the others are missing): a level hover
  exists only while spinning, which the full-mode controller does not allow for;
* ``no-hover``   no level hover at all (for example two adjacent rotors, or any healthy set in
  a half plane of the ring: no non-negative thrusts give zero roll and pitch moment), or the
  mode is ``none``, or hover needs more than the rotor speed limit.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from ..allocation.modes import MODE_FULL, MODE_NONE, MODES, control_mode
from ..plant.geometry import effectiveness_matrix, hover_trim
from ..plant.vehicle import load_vehicle

PREDICTIONS = ("hover", "spin-only", "no-hover")


@dataclass(frozen=True)
class Classification:
    mode: str
    hover_feasible: bool
    hover_full: bool
    hover_level: bool
    predicted: str
    reason: str
    trim_max_rpm: float | None  # the largest trim rotor speed of the mode's trim (None if infeasible)
    trim_residual: float  # residual of the mode's trim [N or N m]

    def to_dict(self) -> dict:
        return asdict(self)


def classify(B, w, weight_N: float, u_max: float = math.inf) -> Classification:
    """Classify effectiveness ``w`` (n,) on effectiveness matrix ``B`` (4 x n).

    ``u_max`` is the largest rotor command Omega^2 [rpm^2] (inf = no limit)."""
    B = np.asarray(B, dtype=float)
    w = np.asarray(w, dtype=float)
    m = control_mode(B, w)
    if m == MODE_NONE or not np.any(w > 0):
        return Classification(MODES[m], False, False, False, "no-hover",
                              "rank of the healthy columns too low: thrust and a moment axis are not both controllable",
                              None, math.nan)
    f4, u4, r4 = hover_trim(B, weight_N, w, (0, 1, 2, 3), u_max)
    f3, u3, r3 = hover_trim(B, weight_N, w, (0, 1, 2), u_max)
    if m == MODE_FULL:
        feas, u, r = f4, u4, r4
    else:
        feas, u, r = f3, u3, r3
    if feas:
        pred, why = "hover", "non-negative rotor speeds hold a level hover in this mode"
    elif m == MODE_FULL and f3:
        pred, why = ("spin-only", "full rank, but no non-negative rotor speeds give zero yaw moment: "
                     "a level hover exists only while spinning")
    else:
        unlimited = math.isfinite(u_max) and hover_trim(B, weight_N, w, (0, 1, 2), math.inf)[0]
        pred = "no-hover"
        why = ("a level hover needs rotor speeds above the limit" if unlimited else
               "no non-negative rotor speeds give zero roll and pitch moment (healthy rotors on one side)")
    trim = float(math.sqrt(max(float(np.max(u)), 0.0))) if feas else None
    return Classification(MODES[m], bool(feas), bool(f4), bool(f3), pred, why, trim, float(r))


@lru_cache(maxsize=64)
def _vehicle(vehicle: str, geometry: str):
    veh = load_vehicle(vehicle)
    return effectiveness_matrix(veh, geometry), veh.weight_N, veh.rotor_speed_sq_max


@lru_cache(maxsize=4096)
def classify_cached(vehicle: str, geometry: str, w: tuple[float, ...], u_max: float | None) -> Classification:
    """:func:`classify` of effectiveness ``w`` on a named vehicle (``u_max`` None = its limit)."""
    B, weight, u_lim = _vehicle(vehicle, geometry)
    return classify(B, np.asarray(w), weight, u_lim if u_max is None else u_max)


def classify_scenario(sc) -> Classification:
    """Classification of a scenario's fault (its ``faults.effectiveness`` and rotor limit)."""
    lim = sc.limits.rotor_speed_max_rpm
    return classify_cached(sc.vehicle, sc.geometry, tuple(float(v) for v in sc.faults.effectiveness),
                           None if lim is None else float(lim) ** 2)


def classify_mask(mask: str, vehicle: str = "storm8", geometry: str = "ring", level: float = 1.0,
                  rotor_speed_max_rpm: float | None = None) -> Classification:
    """Classification of a healthy mask such as ``"10001000"`` (character i = rotor i+1)."""
    w = tuple(level if c == "1" else 0.0 for c in mask)
    u_max = None if rotor_speed_max_rpm is None else float(rotor_speed_max_rpm) ** 2
    return classify_cached(vehicle, geometry, w, u_max)
