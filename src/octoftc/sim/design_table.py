"""Designs per reported fault set: what the loop's reconfiguration stage installs in flight.

No stage may be designed before the flight for the set the vehicle will have (docs/architecture.md,
"No anticipation"). What differs by fault set is therefore a *table* over every set the FDI could
report, indexed by the healthy-set index :func:`set_index` (bit i set when rotor i + 1 is reported
with w > 0; 2^n - 1 total-loss sets and the empty one). An entry holds, for one set:

- ``mode``: the trim-aware mode (``modes.select = "trim"``, :func:`trim_aware_mode`), or -1 when the
  loop decides the mode from the rank of the reported w (D8);
- ``controller``, ``allocation``: the per-set data of the controller and allocator kinds that
  follow the report (hooks ``follows_report(params)``, ``set_design(config, ctx, w)`` and
  ``install_set(params, s, data)`` of the kind's module), e.g. the primary-axis design (gains,
  operating point, spin schedule, position scale) or the trim subset.

An entry is a function of the set and of the design options alone (the vehicle with the run's
rotor limit, the geometry, dt, the controller, allocation, modes and limits tables), never of the
run's faults, so it is the same whether it is built ahead (``octoftc design-table``,
:meth:`DesignTable.build_all`) or on first use in flight (:meth:`DesignTable.entry`, called by the
engine when the loop pauses on a set it has not installed). Entries are kept in memory and on disk
(one ``.npz`` per set under ``<cache>/designs/<key>/``, written atomically; the cache folder is named
after a digest of every source file, :func:`octoftc._numba.cache_dir`, so an edit of the design code
starts afresh); a file that cannot be read is reported (a warning naming it) and built again.

Partial effectiveness (0 < w < 1): the entry is the one for the reported healthy set (the rotors
with w > 0), a quantisation of the report; the allocator still uses the reported w itself
(docs/spinning.md, "In-flight reconfiguration").
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from typing import Callable, NamedTuple

import numpy as np

from .._numba import cache_dir, kernel
from ..allocation.modes import MODE_FULL, MODE_NO_YAW, control_mode
from ..plant.geometry import hover_trim, moment_margins

#: The largest rotor count with a per-set table (2^n slots per table).
MAX_TABLE_ROTORS = 12


def set_index(w) -> int:
    """The healthy-set index of effectiveness ``w`` (n,): bit i set where w_i > 0."""
    s = 0
    for i, v in enumerate(np.asarray(w, dtype=float)):
        if v > 0.0:
            s |= 1 << i
    return s


@kernel
def set_index_kernel(w):
    """:func:`set_index`, compiled (the loop's reconfiguration stage)."""
    s = 0
    for i in range(w.shape[0]):
        if w[i] > 0.0:
            s |= 1 << i
    return s


def set_weights(s: int, n: int) -> np.ndarray:
    """The total-loss effectiveness (n,) of healthy-set index ``s``: 1 where bit i is set, else 0."""
    return np.array([float((s >> i) & 1) for i in range(n)])


def trim_aware_mode(B: np.ndarray, w, weight_N: float, u_max: float) -> int:
    """D8 refined (``modes.select = "trim"``): a full-rank set whose level hover cannot also
    zero the yaw moment with 0 <= Omega^2 <= Omega_max^2 flies in no-yaw mode (it would
    otherwise sit on its bounds trying to hold yaw). That covers the sets with a level hover
    only while spinning (``level-spinning``) and those with no level hover at all, whose only
    hovers give up yaw too (``relaxed``: docs/spinning.md). A yaw-holding level trim without
    roll/pitch margin (``moment_margins``; a hexarotor with two adjacent rotors lost) cannot be held
    either: its hovers are relaxed ones, so it flies in no-yaw mode too. Other sets: the rank rule."""
    from ..plant.equilibria import LEVEL_MARGIN_MIN_NM

    m = control_mode(B, w)
    if m != MODE_FULL:
        return m
    full, _, _ = hover_trim(B, weight_N, w, rows=(0, 1, 2, 3), u_max=u_max)
    if full and moment_margins(B, w, weight_N, u_max)[0] <= LEVEL_MARGIN_MIN_NM:
        full = False
    return MODE_FULL if full else MODE_NO_YAW


class DesignContext(NamedTuple):
    """What a kind's ``set_design`` hook may use: the design vehicle (with the run's rotor limit),
    its effectiveness B (4, n), dt [s], and ``position_scale(pa_config, w) -> float`` (the coupled
    loop's choice, :func:`octoftc.sim.coupled.choose_position_scale`)."""

    vehicle: object
    B: np.ndarray
    dt: float
    position_scale: Callable


class DesignTable:
    """The entries of one scenario's design options (module docstring).

    Parameters
    ----------
    key : str
        A digest of the design options (:func:`options_key`); entries of equal keys are equal.
    n : int
        Rotor count.
    mode_select : str
        ``"trim"`` (the entry's mode is :func:`trim_aware_mode`) or ``"rank"`` (-1).
    ctx : DesignContext
    controller, allocation : (module, config) or None
        The kinds whose Params follow the report.
    """

    def __init__(self, key: str, n: int, mode_select: str, ctx: DesignContext, controller=None, allocation=None):
        if n > MAX_TABLE_ROTORS:
            raise ValueError(f"a design table needs at most {MAX_TABLE_ROTORS} rotors (got {n})")
        self.key, self.n, self.mode_select, self.ctx = key, n, mode_select, ctx
        self.parts = {"controller": controller, "allocation": allocation}
        self.built = 0  # entries designed by this object (not read from memory or disk)

    @property
    def folder(self):
        return cache_dir() / "designs" / self.key

    def entry(self, s: int) -> dict:
        """The entry of healthy-set index ``s``: from memory, else from disk, else designed now."""
        e = _SHARED.get((self.key, s))
        if e is None:
            e = self._load(s)
            if e is None:
                e = self._design(s)
                self._store(s, e)
            _SHARED[(self.key, s)] = e
        return e

    def build_all(self, progress=None) -> int:
        """Every entry (sets 1 .. 2^n - 1); returns how many were designed now (not on disk yet)."""
        before = self.built
        for s in range(1, 2 ** self.n):
            self.entry(s)
            if progress is not None:
                progress(s)
        return self.built - before

    # -- design, disk ---------------------------------------------------------------------
    def _design(self, s: int) -> dict:
        ctx = self.ctx
        w = set_weights(s, self.n)
        mode = -1
        if self.mode_select == "trim":
            mode = trim_aware_mode(ctx.B, w, ctx.vehicle.weight_N, ctx.vehicle.rotor_speed_sq_max)
        e = {"mode": int(mode)}
        for part, spec in self.parts.items():
            if spec is not None:
                mod, config = spec
                e[part] = mod.set_design(config, ctx, w)
        self.built += 1
        return e

    def _path(self, s: int):
        return self.folder / f"{s}.npz"

    def _load(self, s: int) -> dict | None:
        path = self._path(s)
        if not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                e = {"mode": int(z["mode"])}
                for part, spec in self.parts.items():
                    if spec is None:
                        continue
                    if not bool(z[f"{part}.present"]):
                        e[part] = None
                        continue
                    fields = json.loads(str(z[f"{part}.fields"]))
                    e[part] = {f: _scalar(z[f"{part}.{f}"]) for f in fields}
            return e
        except Exception as exc:  # noqa: BLE001 - a torn, foreign or corrupt file: rebuilt, with a word
            warnings.warn(f"design table entry '{path}' could not be read ({type(exc).__name__}: {exc}); "
                          "it is designed again", RuntimeWarning, stacklevel=3)
            return None

    def _store(self, s: int, e: dict) -> None:
        arrays = {"mode": np.array(e["mode"])}
        for part, spec in self.parts.items():
            if spec is None:
                continue
            d = e.get(part)
            arrays[f"{part}.present"] = np.array(d is not None)
            if d is not None:
                arrays[f"{part}.fields"] = np.array(json.dumps(list(d)))
                for f, v in d.items():
                    arrays[f"{part}.{f}"] = np.asarray(v)
        path = self._path(s)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f".{s}.{os.getpid()}.tmp.npz")
            np.savez(tmp, **arrays)
            os.replace(tmp, path)  # atomic: concurrent sweep workers never read half a file
        except OSError:  # a read-only cache: the entry is still used, just not kept
            pass


#: Entries shared by every table of this process (sweeps fly many runs of the same options).
_SHARED: dict[tuple[str, int], dict] = {}


def _scalar(a: np.ndarray):
    return a.item() if a.ndim == 0 else a.copy()


def options_key(parts: dict) -> str:
    """A digest of the design options ``parts`` (JSON-able)."""
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=repr).encode()).hexdigest()[:32]
