"""The per-episode rotor faults of the environments: a documented distribution, and
``fault_mode`` to fix any part of it or turn faults off (curriculum learning).

Default distribution (``fault_mode="random"``), drawn at every ``reset`` from the env's
``np_random`` in this order:

1. ``count``: how many rotors fail, uniform on ``counts`` (default {0, 1, 2});
2. ``rotors``: which, a uniform random subset of that size (without replacement);
3. ``effectiveness``: per failing rotor, 0 (a total failure) with probability ``p_total``
   (default 0.5), else uniform on [``w_low``, ``w_high``) (default [0, 0.9));
4. ``onset_s``: one onset time for the episode, uniform on the task's ``onset_range``
   (Hover-v0: [1, 5] s; Track-v0: [10, 30] s, after the climb);
5. ``ramp_s`` (default 0: a step) and ``kind`` (default "propeller") are fixed.

``fault_mode`` is ``"random"``, ``"off"`` (no faults) or a dict that overrides any of the
keys above: ``count`` (int or list of ints), ``rotors`` (list of 1-based rotor numbers; fixes
the count), ``effectiveness`` (one float for every failing rotor, or a list of n values:
the whole vector, Table 4 style, which fixes count and rotors), ``onset_s`` (float or
(low, high)), ``p_total``, ``w_low``, ``w_high``, ``ramp_s``, ``kind``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

_KEYS = ("count", "rotors", "effectiveness", "onset_s", "p_total", "w_low", "w_high", "ramp_s", "kind")


@dataclass(frozen=True)
class FaultDistribution:
    """What :func:`draw_faults` draws from (see the module docstring)."""

    n_rotors: int
    counts: tuple = (0, 1, 2)
    rotors: tuple | None = None  # 0-based, fixed set
    w_vector: tuple | None = None  # fixed (n,) vector
    w_fixed: float | None = None
    p_total: float = 0.5
    w_low: float = 0.0
    w_high: float = 0.9
    onset_range: tuple = (1.0, 5.0)
    ramp_s: float = 0.0
    kind: int = 0  # 0 propeller, 1 motor (octoftc.sim.loop.FAULT_KINDS)
    off: bool = False


def fault_distribution(fault_mode, n_rotors: int, onset_range: tuple) -> FaultDistribution:
    """Validate ``fault_mode`` into a :class:`FaultDistribution` (ConfigError naming the key)."""
    if fault_mode in ("random", None):
        return FaultDistribution(n_rotors, onset_range=tuple(onset_range))
    if fault_mode in ("off", "none", False):
        return FaultDistribution(n_rotors, counts=(0,), onset_range=tuple(onset_range), off=True)
    if not isinstance(fault_mode, dict):
        raise ConfigError(f"fault_mode = {fault_mode!r}: must be 'random', 'off' or a dict with keys "
                          f"{', '.join(_KEYS)}", field="fault_mode", value=fault_mode)
    bad = sorted(set(fault_mode) - set(_KEYS))
    if bad:
        raise ConfigError(f"fault_mode has unknown key(s) {bad}; allowed: {', '.join(_KEYS)}",
                          field=f"fault_mode.{bad[0]}", value=fault_mode[bad[0]])
    kw: dict = {"n_rotors": n_rotors, "onset_range": tuple(onset_range)}
    n = n_rotors

    def err(key, why):
        raise ConfigError(f"fault_mode.{key} = {fault_mode[key]!r}: {why}", field=f"fault_mode.{key}",
                          value=fault_mode[key])

    if "count" in fault_mode:
        c = fault_mode["count"]
        cs = (c,) if isinstance(c, (int, np.integer)) and not isinstance(c, bool) else tuple(c) if isinstance(
            c, (list, tuple)) else None
        if not cs or any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v <= n for v in cs):
            err("count", f"must be an integer or a list of integers in 0..{n}")
        kw["counts"] = tuple(int(v) for v in cs)
    if "rotors" in fault_mode:
        r = fault_mode["rotors"]
        if (not isinstance(r, (list, tuple)) or len(set(r)) != len(r)
                or any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= n for v in r)):
            err("rotors", f"must be a list of distinct rotor numbers in 1..{n}")
        kw["rotors"] = tuple(int(v) - 1 for v in r)
        kw["counts"] = (len(r),)
    if "effectiveness" in fault_mode:
        w = fault_mode["effectiveness"]
        if isinstance(w, (list, tuple)):
            if len(w) != n or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0
                                  for v in w):
                err("effectiveness", f"a list must have {n} values in [0, 1] (one per rotor)")
            kw["w_vector"] = tuple(float(v) for v in w)
        elif isinstance(w, (int, float)) and not isinstance(w, bool) and 0.0 <= w < 1.0:
            kw["w_fixed"] = float(w)
        else:
            err("effectiveness", f"must be a number in [0, 1) or a list of {n} values in [0, 1]")
    if "onset_s" in fault_mode:
        o = fault_mode["onset_s"]
        if isinstance(o, (int, float)) and not isinstance(o, bool) and o >= 0:
            kw["onset_range"] = (float(o), float(o))
        elif isinstance(o, (list, tuple)) and len(o) == 2 and 0 <= o[0] <= o[1]:
            kw["onset_range"] = (float(o[0]), float(o[1]))
        else:
            err("onset_s", "must be a number >= 0 or (low, high) with 0 <= low <= high")
    for key in ("p_total", "w_low", "w_high"):
        if key in fault_mode:
            v = fault_mode[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                err(key, "must be a number in [0, 1]")
            kw[key] = float(v)
    if kw.get("w_low", 0.0) > kw.get("w_high", 0.9):
        err("w_low", "must not exceed w_high")
    if "ramp_s" in fault_mode:
        v = fault_mode["ramp_s"]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v < 0:
            err("ramp_s", "must be a number >= 0 [s]")
        kw["ramp_s"] = float(v)
    if "kind" in fault_mode:
        if fault_mode["kind"] not in ("propeller", "motor"):
            err("kind", "must be 'propeller' or 'motor'")
        kw["kind"] = ("propeller", "motor").index(fault_mode["kind"])
    return FaultDistribution(**kw)


def draw_faults(dist: FaultDistribution, rng: np.random.Generator):
    """One episode's faults: (onset_s, w_final, ramp_s, kind) per rotor, the arrays of
    :class:`octoftc.sim.loop.FaultParams` (onset inf = healthy)."""
    n = dist.n_rotors
    onset = np.full(n, np.inf)
    w_final = np.ones(n)
    ramp = np.zeros(n)
    kind = np.zeros(n, np.int64)
    if dist.off:
        return onset, w_final, ramp, kind
    lo, hi = dist.onset_range
    if dist.w_vector is not None:
        w = np.asarray(dist.w_vector)
        idx = np.flatnonzero(w != 1.0)
        w_idx = w[idx]
    else:
        count = int(dist.counts[rng.integers(len(dist.counts))]) if len(dist.counts) > 1 else int(dist.counts[0])
        if dist.rotors is not None:
            idx = np.asarray(dist.rotors, dtype=np.int64)
        else:
            idx = np.sort(rng.choice(n, size=count, replace=False))
        if dist.w_fixed is not None:
            w_idx = np.full(idx.size, dist.w_fixed)
        else:
            total = rng.random(idx.size) < dist.p_total
            part = rng.uniform(dist.w_low, dist.w_high, idx.size)
            w_idx = np.where(total, 0.0, part)
    if idx.size:
        t0 = float(rng.uniform(lo, hi)) if hi > lo else float(lo)
        onset[idx] = t0
        w_final[idx] = w_idx
        ramp[idx] = dist.ramp_s
        kind[idx] = dist.kind
    return onset, w_final, ramp, kind
