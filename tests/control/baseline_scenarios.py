"""The baselines' closed-loop tests fly the real loop (:class:`octoftc.sim.engine.Simulator`):
storm8 in a hover at the origin, the PX4 cascade with PX4's allocator or INDI with WLS.

The hover is the schema's own: the trajectory of eq. (103) with amplitude 0, no climb
(``z_des_m = 0``, ``climb_s = 0``) and no ramp holds the reference at the origin
(docs/scenarios.md, ``[trajectory]``). Still air (``[wind]`` off), D4 sensor noise on unless
asked otherwise; a wind step is the scenario's ``[disturbance]`` (a deterministic air step in body
axes from ``onset_s``).
"""

from __future__ import annotations

import numpy as np

from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim.engine import Simulator

#: controller kind -> the allocator it is flown with (docs/baselines.md)
PAIRS = {"px4": "seqdesat", "indi": "wls"}


def hover(kind: str, duration_s: float, seed: int = 1, noise: bool = True, wind_step=None, gust_step=None,
          onset_s: float = 1.0, **changes):
    """The hover scenario of controller ``kind`` (``px4`` or ``indi``); ``wind_step`` (3) [m/s] and
    ``gust_step`` (3) [rad/s]: a ``[disturbance]`` air step in body axes from ``onset_s`` [s]."""
    ch = {"controller": {"kind": kind}, "allocation": {"kind": PAIRS[kind]}, "duration_s": float(duration_s),
          "seed": seed, "wind.enabled": False, "noise.enabled": noise, "after_s": 0.0,
          "trajectory.amplitude_m": 0.0, "trajectory.climb_s": 0.0, "trajectory.z_des_m": 0.0,
          "trajectory.ramp_s": 0.0}
    if wind_step is not None or gust_step is not None:
        ch["disturbance"] = {"onset_s": float(onset_s),
                             "wind_mps": [float(v) for v in (wind_step or (0.0, 0.0, 0.0))],
                             "gust_radps": [float(v) for v in (gust_step or (0.0, 0.0, 0.0))]}
    ch.update(changes)
    return builtin_scenario("case1").with_(name=f"{kind}-hover", **ch)


def fly(sc):
    """Fly ``sc`` through the real loop: (the SimResult, the Simulator: its context holds the kinds' state)."""
    sim = Simulator(sc)
    sim.advance(sim.prepared.lp.n_total)
    return sim.result(), sim


def position_error(res):
    """|p - p_d| [m] at every logged sample of ``res``."""
    return np.linalg.norm(np.column_stack([res.channel(c) - res.channel(d) for c, d in
                                           (("x_e", "x_d"), ("y_e", "y_d"), ("z_e", "z_d"))]), axis=1)
