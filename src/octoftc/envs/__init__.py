"""Gymnasium environments for fault-tolerant control learning (optional extra ``gym``).

Importing this package registers (``gymnasium.register``)::

    octoftc/Hover-v0   hold a hover point at z_des = -10 m while rotors fail (10 s)
    octoftc/Track-v0   the paper's climb and rose (65 s) while rotors fail

each with a ``vector_entry_point`` (:class:`OctoVectorEnv`: every sub-environment advanced in
one compiled call), and the controller kind ``rates`` (the low-level stage of
``action_mode="rates"``). Options, spaces, reward, faults and seeding: docs/gym.md.

>>> import gymnasium as gym, octoftc.envs
>>> env = gym.make("octoftc/Hover-v0", fault_mode={"count": 1})
>>> venv = gym.make_vec("octoftc/Hover-v0", num_envs=64)     # vector entry point
>>> base = gym.make("octoftc/Track-v0", controller="smc")    # the sliding-mode baseline
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover
    raise ImportError("octoftc.envs needs gymnasium: pip install 'octoftc[gym]'") from exc


# the low-level stage of action_mode="rates" is the controller kind "rates" (octoftc.control.rates)

from .core import OMEGA_MAX_HOVER_FACTOR, REWARD_WEIGHTS, Core  # noqa: E402
from .env import OctoEnv, OctoVectorEnv  # noqa: E402
from .faults import FaultDistribution, draw_faults, fault_distribution  # noqa: E402

#: Agent steps per episode of each registered env (10 ms agent steps).
EPISODE_STEPS = {"Hover-v0": 1000, "Track-v0": 6500}


def _register():
    for name, task in (("Hover-v0", "hover"), ("Track-v0", "track")):
        env_id = f"octoftc/{name}"
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(id=env_id, entry_point="octoftc.envs.env:OctoEnv",
                           vector_entry_point="octoftc.envs.env:OctoVectorEnv",
                           max_episode_steps=EPISODE_STEPS[name], kwargs={"task": task})


_register()

__all__ = ["OctoEnv", "OctoVectorEnv", "Core", "REWARD_WEIGHTS", "OMEGA_MAX_HOVER_FACTOR", "FaultDistribution",
           "draw_faults", "fault_distribution", "EPISODE_STEPS"]
