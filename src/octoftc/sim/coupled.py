"""Stability of the whole closed loop about a spinning hover: Floquet multipliers at the loop's
relative equilibrium, and the position-loop scale of the primary-axis controller chosen from them
(``controller.position_scale = "auto"``; docs/spinning.md, "The coupled loop").

The primary-axis LQR is designed on the reduced attitude alone (:mod:`octoftc.control.primary_axis.design`);
the position loop that gives it its axis is closed around it with fixed gains. Whether the two
together are stable is a property of the coupled loop, which in a spinning hover is periodic, not
constant: the body turns about the world vertical at the spin rate. Without wind and noise the
loop (plant, controller, allocator, all as flown) is invariant under a rotation of the world about
the vertical through the hold point, so the hover is a *relative equilibrium*: after N steps the
state is the start state turned by the yaw angle flown. The map

    G(z) = Rot(-alpha) x_N(z),   z = the 12-state without psi, plus the position integrals,

has the equilibrium as a fixed point (found by Newton's method on G(z) - z), and the eigenvalues
mu of its Jacobian there (central differences, each column two flights of N steps) are the loop's
Floquet multipliers over N dt: stable iff every |mu| < 1; the growth rate is ln(max |mu|)/(N dt).
psi is left out: turning the whole vehicle about the vertical is the symmetry (multiplier 1).

Measured (``python benchmarks/design_decay.py --vehicle V --fly MASK --scales ... --hold``): hexa
with rotors 1 and 2 left grows at +2.8 1/s with the default position gains and flies in no run;
storm8 {1, 4} grows at +0.11 1/s, a limit cycle of 8 cm in still air.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from typing import NamedTuple

import numpy as np

#: Position-loop scales tried, fastest first (every outer pole times the scale: K_p s^2, K_d s, K_i s^3).
POSITION_SCALES = (1.0, 2 ** -0.5, 0.5, 2 ** -1.5, 0.25)
#: Steps of one map G (0.2 s at 1 kHz) and Newton iterations for the equilibrium.
FLOQUET_STEPS = 200
NEWTON_ITERATIONS = 4
#: The 12-state without psi (index 2).
_Z_STATE = (0, 1, 3, 4, 5, 6, 7, 8, 9, 10, 11)


class CoupledStability(NamedTuple):
    """Floquet analysis of one closed loop about its spinning hover.

    multipliers : (14,) complex eigenvalues of the N-step map's Jacobian at the relative equilibrium
    growth_rate : ln(max |mu|) / (N dt) [1/s] (< 0: stable)
    residual : max |G(z) - z| at the equilibrium found (state units)
    diverged : the loop left its envelope within N steps (growth_rate = inf)
    """

    multipliers: np.ndarray
    growth_rate: float
    residual: float
    diverged: bool


def analysis_scenario(sc, w, position_scale: float):
    """The scenario the analysis flies: ``sc``'s vehicle, limits, controller and allocator, with the
    set ``w`` (n,) failed from t = 0, started in its hover (``initial.state = "relaxed-hover"``),
    held there (no manoeuvre), in still air, without noise, the oracle's report from the first
    step, and the position loop at ``position_scale``."""
    return sc.with_(**{
        "faults.effectiveness": [float(v) for v in w], "faults.onset_s": 0.0,
        **({"controller.effectiveness": [float(v) for v in w]}
           if "effectiveness" in type(sc.controller).model_fields else {}),
        "faults.events": [], "fdi": {"kind": "oracle"}, "initial.state": "relaxed-hover",
        "wind.enabled": False, "noise.enabled": False, "log_every": 0, "seed": 1,
        "trajectory.amplitude_m": 0.0, "trajectory.climb_s": 0.0, "trajectory.z_des_m": 0.0,
        "trajectory.ramp_s": 0.0, "duration_s": 3600.0, "controller.position_scale": float(position_scale)})


def coupled_stability(sc, *, simulator, n_steps: int = FLOQUET_STEPS, newton: int = NEWTON_ITERATIONS,
                      eps: float = 1e-6) -> CoupledStability:
    """Floquet multipliers of scenario ``sc``'s closed loop at its relative equilibrium (module
    docstring). ``sc`` must start in a hover, hold a point, and fly without wind and noise
    (:func:`analysis_scenario` makes one). ``simulator``: the class that flies it
    (:class:`octoftc.sim.engine.Simulator`; passed in, so that this module does not import the engine,
    which uses it)."""
    Simulator = simulator

    def G(z):
        """The turned-back N-step map from z (None if the loop leaves its envelope)."""
        sim = Simulator(sc)
        c = sim.context
        x = c.ls.x
        x[list(_Z_STATE)] = z[:11]
        c.cs.xi[:] = z[11:]
        psi0 = x[2]
        sim.advance(n_steps)
        return None if sim.done else _turned_back(x, c.cs.xi, x[2] - psi0, c.ls.ref[0:2])

    start = Simulator(sc).context  # the hover start (x0) and zero integrals
    z = np.r_[start.ls.x[list(_Z_STATE)], start.cs.xi]
    diverged = CoupledStability(multipliers=np.full(len(z), np.inf + 0j), growth_rate=math.inf, residual=math.inf,
                                diverged=True)
    J = None
    res = math.inf
    for it in range(newton + 1):
        g = G(z)
        if g is None:
            return diverged
        res = float(np.max(np.abs(g - z)))
        cols = []
        for j in range(len(z)):
            e = np.zeros(len(z))
            e[j] = eps
            gp, gm = G(z + e), G(z - e)
            if gp is None or gm is None:
                return diverged._replace(residual=res)
            cols.append((gp - gm) / (2 * eps))
        J = np.array(cols).T
        if it == newton or res < 1e-10:
            break
        try:
            z = z - np.linalg.solve(J - np.eye(len(z)), g - z)
        except np.linalg.LinAlgError:
            break
    mu = np.linalg.eigvals(J)
    rate = math.log(float(np.max(np.abs(mu)))) / (n_steps * sc.dt_s)
    return CoupledStability(multipliers=mu, growth_rate=rate, residual=res, diverged=False)


def _turned_back(x, xi, alpha, p0):
    """z of state ``x`` (12,) and position integrals ``xi`` (3,) turned by -alpha about the vertical
    through the hold point p0 (2,): psi drops out, the earth-frame position and integrals turn, the
    body-frame velocities and rates do not."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    dx, dy = x[9] - p0[0], x[10] - p0[1]
    z = x[list(_Z_STATE)].copy()
    z[8] = p0[0] + ca * dx + sa * dy
    z[9] = p0[1] - sa * dx + ca * dy
    return np.r_[z, ca * xi[0] + sa * xi[1], -sa * xi[0] + ca * xi[1], xi[2]]


def choose_position_scale(sc, w, *, simulator) -> tuple[float, float]:
    """(scale, growth rate [1/s]): the first of :data:`POSITION_SCALES` whose coupled loop about the
    hover of set ``w`` (n,) is stable (growth rate < 0), else the one that grows slowest. Kept on
    disk (the package's cache folder, named after a digest of every source file), so each set is
    analysed once per source tree, not once per run."""
    d = sc.model_dump()
    for k in ("name", "description", "seed", "wind", "noise", "trajectory", "duration_s", "faults", "fdi",
              "initial", "log_every", "after_s"):
        d.pop(k, None)
    key = repr((d, [float(v) for v in w], POSITION_SCALES, FLOQUET_STEPS, NEWTON_ITERATIONS))
    path = _cache_path(key)
    try:
        got = json.loads(path.read_text())
        rate = got["growth_rate"]
        return float(got["scale"]), math.inf if rate is None else float(rate)
    except (OSError, ValueError, KeyError, TypeError):
        pass
    best = None
    for s in POSITION_SCALES:
        st = coupled_stability(analysis_scenario(sc, w, s), simulator=simulator)
        if best is None or st.growth_rate < best[1]:
            best = (s, st.growth_rate)
        if st.growth_rate < 0.0:  # the first stable scale (it also grows slowest so far)
            break
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"scale": best[0], "growth_rate": best[1] if math.isfinite(best[1]) else None}))
        os.replace(tmp, path)
    except OSError:
        pass
    return best


def _cache_path(key: str):
    from .._numba import cache_dir

    return cache_dir() / "coupled" / f"{hashlib.sha256(key.encode()).hexdigest()[:32]}.json"
