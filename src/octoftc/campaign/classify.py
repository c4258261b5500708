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

``hover_class`` is the physical ceiling from :func:`octoftc.plant.equilibria.analyse_hover`
(issue 9), independent of the mode and of any controller:

* ``level``           a level hover that holds yaw exists (omega = 0);
* ``level-spinning``  a level hover exists only while spinning about body z (yaw free);
* ``relaxed``         only a relaxed hover (Mueller & D'Andrea): spin about a tilted, body-fixed
  primary axis, tilt ``relaxed_tilt_deg`` (least tilt found) at ``relaxed_spin_dps``;
* ``none``            no hover within the rotor limit.

``relaxed_tilt_deg`` is 0 for the level classes and ``relaxed_spin_dps`` the spin rate
(0 for ``level``, the yaw rate for ``level-spinning``); both are NaN for ``none``. The relaxed
search needs the vehicle (``classify(..., vehicle=...)``; the cached helpers pass it); without it
the class is taken from the level trims alone and a set with neither is ``none``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np
from threadpoolctl import threadpool_limits

from .._numba import cache_dir
from ..allocation.modes import MODE_FULL, MODE_NONE, MODES, control_mode
from ..errors import ConfigError
from ..plant.equilibria import HOVER_CLASSES, analyse_hover
from ..plant.geometry import effectiveness_matrix, hover_trim
from ..plant.vehicle import Vehicle, load_vehicle

PREDICTIONS = ("hover", "spin-only", "no-hover")
#: Multi-starts of the relaxed search in the classification (16 give the same least tilt as 64 on
#: all 64 storm8 sets that need a relaxed hover; docs/spinning.md).
CLASSIFY_STARTS = 16
#: Decimals of relaxed_tilt_deg [deg] and relaxed_spin_dps [deg/s] in the classification.
RELAXED_DECIMALS = (6, 3)
__all__ = ["Classification", "classify", "classify_cached", "classify_scenario", "classify_mask",
           "PREDICTIONS", "HOVER_CLASSES"]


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
    hover_class: str = "none"  # level | level-spinning | relaxed | none (physical ceiling, issue 9)
    relaxed_tilt_deg: float = math.nan  # tilt of the primary axis of the least-tilt hover [deg]
    relaxed_spin_dps: float = math.nan  # its spin rate omega_s [deg/s] (signed; omega = omega_s n)

    def to_dict(self) -> dict:
        return asdict(self)


def _hover_class(vehicle: Vehicle | None, geometry: str, w, u_max: float, f4: bool, f3: bool):
    """(hover_class, tilt_deg, spin_dps) of the physical ceiling."""
    if vehicle is None:
        if f4:
            return "level", 0.0, 0.0
        return ("level-spinning", 0.0, math.nan) if f3 else ("none", math.nan, math.nan)
    # single-threaded BLAS: the SLSQP search's last digits depend on the BLAS thread count (sweep
    # workers run single-threaded, a caller may not: 4e-12 deg, 1e-3 deg/s after rounding seen), and
    # the result is kept on disk for every later process (classify_cached)
    with threadpool_limits(limits=1, user_api="blas"):
        a = analyse_hover(vehicle, w, u_max, geometry, relaxed="if-needed", n_starts=CLASSIFY_STARTS)
    if a.level is not None:
        return "level", 0.0, 0.0
    if a.spinning is not None:
        return "level-spinning", 0.0, math.degrees(a.spinning.yaw_rate_radps)
    h = a.best_relaxed
    if h is not None:
        # rounded: the search's tolerance, not its last digits, is what the columns report
        return "relaxed", round(h.tilt_deg, RELAXED_DECIMALS[0]), round(h.spin_dps, RELAXED_DECIMALS[1])
    return "none", math.nan, math.nan


def classify(B, w, weight_N: float, u_max: float = math.inf, vehicle: Vehicle | None = None,
             geometry: str = "ring") -> Classification:
    """Classify effectiveness ``w`` (n,) on effectiveness matrix ``B`` (4 x n).

    ``u_max`` is the largest rotor command Omega^2 [rpm^2] (inf = no limit). ``vehicle`` (whose
    B it must be, with ``geometry``) enables the relaxed-hover search of ``hover_class``."""
    B = np.asarray(B, dtype=float)
    w = np.asarray(w, dtype=float)
    m = control_mode(B, w)
    if vehicle is not None and not np.allclose(effectiveness_matrix(vehicle, geometry), B, rtol=1e-12, atol=0.0):
        raise ConfigError(f"B is not the effectiveness matrix of vehicle {vehicle.name!r} ({geometry})",
                          field="vehicle", value=vehicle.name)
    if not np.any(w > 0):
        return Classification(MODES[m], False, False, False, "no-hover", "no healthy rotor", None, math.nan)
    if m == MODE_NONE:
        hc = _hover_class(vehicle, geometry, w, u_max, False, False)
        return Classification(MODES[m], False, False, False, "no-hover",
                              "rank of the healthy columns too low: thrust and a moment axis are not both controllable",
                              None, math.nan, *hc)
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
    hc = _hover_class(vehicle, geometry, w, u_max, f4, f3)
    return Classification(MODES[m], bool(feas), bool(f4), bool(f3), pred, why, trim, float(r), *hc)


@lru_cache(maxsize=64)
def _vehicle(vehicle: str, geometry: str):
    veh = load_vehicle(vehicle)
    return effectiveness_matrix(veh, geometry), veh.weight_N, veh.rotor_speed_sq_max, veh


def _disk_path(veh: Vehicle, geometry: str, w: tuple[float, ...], u_max: float):
    """Where the classification of these inputs is kept on disk: under the package's cache folder
    (:func:`octoftc._numba.cache_dir`, named after a digest of every source file, so an edit of
    the analysis starts afresh), keyed by the vehicle's every field, the geometry, w and u_max."""
    key = repr((repr(veh), geometry, tuple(float(v) for v in w), float(u_max), CLASSIFY_STARTS))
    return cache_dir() / "classify" / f"{hashlib.sha256(key.encode()).hexdigest()[:32]}.json"


def _disk_load(path) -> Classification | None:
    try:
        return Classification(**json.loads(path.read_text()))
    except (OSError, ValueError, TypeError):  # absent, or a torn/foreign file: computed again
        return None


def _disk_store(path, c: Classification) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(c.to_dict()))
        os.replace(tmp, path)  # atomic: concurrent workers never read half a file
    except OSError:  # a read-only cache folder: the result is still returned, just not kept
        pass


@lru_cache(maxsize=4096)
def classify_cached(vehicle: str, geometry: str, w: tuple[float, ...], u_max: float | None) -> Classification:
    """:func:`classify` of effectiveness ``w`` on a named vehicle (``u_max`` None = its limit).

    Kept in memory and on disk: the relaxed-hover search of a set without a level hover costs
    about 0.2 s (SLSQP multistart), which every sweep worker would otherwise pay again for the
    same sets (docs/campaigns.md, Speed). The disk copy is the JSON of the result (floats
    round-trip exactly); ``OCTOFTC_CLASSIFY_CACHE=0`` turns it off."""
    B, weight, u_lim, veh = _vehicle(vehicle, geometry)
    lim = u_lim if u_max is None else u_max
    use_disk = os.environ.get("OCTOFTC_CLASSIFY_CACHE", "1") != "0"
    path = _disk_path(veh, geometry, w, lim) if use_disk else None
    if path is not None:
        hit = _disk_load(path)
        if hit is not None:
            return hit
    c = classify(B, np.asarray(w), weight, lim, vehicle=veh, geometry=geometry)
    if path is not None:
        _disk_store(path, c)
    return c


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
