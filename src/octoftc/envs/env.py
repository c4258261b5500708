"""Gymnasium environments over the compiled loop: :class:`OctoEnv` and :class:`OctoVectorEnv`.

Spaces, reward, faults and seeding are documented in docs/gym.md (and in
:mod:`octoftc.envs.core`, :mod:`octoftc.envs.kernels`, :mod:`octoftc.envs.faults`).
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..errors import ConfigError
from . import kernels as K
from .core import Core


def _check_reset(seed, options, allowed: tuple, field: str = "seed") -> None:
    """reset's ``seed`` (None or an integer in [0, 2^63 - 1]) and ``options`` (None or a dict
    with the ``allowed`` keys): a ConfigError naming the argument, not a raw numpy or dict error."""
    from ..scenarios.schema import SEED_MAX

    if seed is not None and (isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer))
                             or not 0 <= seed <= SEED_MAX):
        raise ConfigError(f"{field} = {seed!r}: must be None or an integer in [0, 2^63 - 1]", field=field, value=seed)
    if options is not None and not isinstance(options, dict):
        raise ConfigError(f"options = {options!r}: must be None or a dict (keys: {', '.join(allowed) or 'none'})",
                          field="options", value=options)
    bad = sorted(map(str, set(options or {}) - set(allowed)))
    if bad:
        raise ConfigError(f"reset options {bad} unknown; allowed: {', '.join(allowed) or 'none'}", field="options",
                          value=options)


class OctoEnv(gym.Env):
    """One octorotor (any octoftc vehicle) under rotor faults.

    Parameters
    ----------
    task : "hover" (Hover-v0) or "track" (Track-v0, the paper's rose)
    action_mode : "rotors" (Box[0, 1]^n -> Omega_i^2 = a_i Omega_max^2) or "rates"
        (Box[-1, 1]^4 -> collective thrust and body rates through the ``rates`` controller stage)
    controller : "agent" (default) or "smc": the sliding-mode controller flies, the action
        is ignored (the baseline policy with the same interface)
    fault_mode : "random", "off" or a dict (:mod:`octoftc.envs.faults`)
    reward_weights : dict overriding :data:`octoftc.envs.core.REWARD_WEIGHTS`
    fdi_obs : bool, append the FDI report's effectiveness (n) to the observation
    render_mode : None or "rgb_array"
    vehicle, wind, noise, duration_s, max_episode_steps, agent_dt_s (0.01), physics_dt_s (0.001),
    omega_max_rpm, rate_max_radps, thrust_max_weights, k_rate : see docs/gym.md
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, task: str = "hover", render_mode: str | None = None, **kwargs):
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode = {render_mode!r}: must be None or 'rgb_array'", field="render_mode",
                              value=render_mode)
        self.core = Core(1, task=task, **kwargs)
        self.observation_space, self.action_space = self.core.spaces()
        self.render_mode = render_mode
        self._path: list = []
        self._renderer = None
        self._ended = False

    # -- gymnasium API -----------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """New episode: faults and the simulator seed from ``self.np_random``. ``options``:
        ``{"sim_seed": s}`` flies wind and noise of scenario seed ``s`` instead of a drawn one
        (to reproduce ``octoftc run`` results; the faults still come from np_random)."""
        _check_reset(seed, options, ("sim_seed",))
        super().reset(seed=seed)
        opts = dict(options or {})
        sim_seed = opts.pop("sim_seed", None)
        if opts:
            raise ConfigError(f"reset options {sorted(opts)} unknown; allowed: sim_seed", field="options",
                              value=options)
        self.core.reset_one(0, self.np_random, sim_seed)
        self._path = []
        self._ended = False
        return self.core.obs[0].copy(), self._info()

    def step(self, action):
        c = self.core
        a = c.check_actions(action, (c.k_action,))
        if self._ended:  # the episode is over: nothing flies, no second terminal reward
            warnings.warn("OctoEnv.step() called after the episode ended (terminated or truncated); call reset(). "
                          "Returning reward 0 and the final observation.", RuntimeWarning, stacklevel=2)
            status = int(c.out[0, K.OUT_STATUS])
            return c.obs[0].copy(), 0.0, status > 0, status == 0, self._info()
        c.step(a[None, :])
        out = c.out[0]
        status = int(out[K.OUT_STATUS])
        self._ended = status >= 0
        return (c.obs[0].copy(), float(out[K.OUT_REWARD]), status > 0, status == 0,
                {"t": float(out[K.OUT_T]), "position_error_m": float(out[K.OUT_POS_ERR])})

    def _info(self):
        out = self.core.out[0]
        return {"t": float(out[K.OUT_T]), "position_error_m": float(out[K.OUT_POS_ERR])}

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from ..analysis.animate import FlightRenderer

        c = self.core
        sim = c.sims[0]
        ls = c.contexts[0].ls
        if self._renderer is None:
            self._renderer = FlightRenderer(c.vehicle, size=(640, 480), follow=True,
                                            speed_max_rpm=c.omega_max_rpm)
        x = ls.x.copy()
        self._path.append(x[9:12].copy())
        if len(self._path) > 2000:
            self._path = self._path[-2000:]
        rep = sim.report
        return self._renderer.render(x, ls.speed_act.copy(), ls.w_true.copy(), path=np.array(self._path),
                                     desired=ls.ref[None, 0:3].copy(), t=sim.t, mode=rep["mode"],
                                     fdi=np.asarray(rep["w"]))

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- octoftc extras ----------------------------------------------------------------
    @property
    def simulator(self):
        """The :class:`octoftc.sim.engine.Simulator` of this env (true_state, report, t, ...)."""
        return self.core.sims[0]

    def episode_scenario(self):
        """The Scenario of the current episode (see :meth:`octoftc.envs.core.Core.episode_scenario`)."""
        return self.core.episode_scenario(0)

    def episode_metrics(self) -> dict:
        """octoftc's run metrics (position_rms_error_m, ...) of the episode so far."""
        return self.core.metrics(0)


class OctoVectorEnv(VectorEnv):
    """``num_envs`` independent :class:`OctoEnv` advanced in ONE compiled call per step.

    Sub-environment i is bit for bit an :class:`OctoEnv` reset with seed ``seed + i``
    (NEXT_STEP autoreset: the step after an episode ends resets that sub-environment, its
    action is ignored, its reward is 0 and terminated = truncated = False).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, task: str = "hover", **kwargs):
        render_mode = kwargs.pop("render_mode", None)
        if render_mode is not None:
            raise ConfigError(f"render_mode = {render_mode!r}: the vector environment does not render (render_modes "
                              "= []); render one OctoEnv (gymnasium.make(..., render_mode='rgb_array'))",
                              field="render_mode", value=render_mode)
        self.core = Core(num_envs, task=task, **kwargs)
        self.num_envs = self.core.m
        self.single_observation_space, self.single_action_space = self.core.spaces()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs = [None] * self.num_envs
        self._autoreset = np.zeros(self.num_envs, bool)

    def reset(self, *, seed=None, options=None):
        _check_reset(None, options, ())
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
            _check_reset(seed, None, ())
            _check_reset(int(seed) + self.num_envs - 1, None, ())
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            if isinstance(seed, (str, bytes, bool, float)) or not hasattr(seed, "__len__"):
                raise ConfigError(f"seed = {seed!r}: give None, an integer >= 0 or one per sub-environment",
                                  field="seed", value=seed)
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ConfigError(f"seed has {len(seeds)} entries; expected num_envs = {self.num_envs}",
                                  field="seed", value=seed)
            for i, s in enumerate(seeds):
                if s is not None:
                    _check_reset(s, None, (), f"seed[{i}]")
        for i, s in enumerate(seeds):
            if s is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(s)
            self.core.reset_one(i, self._rngs[i])
        self._autoreset[:] = False
        return self.core.obs.copy(), {}

    def step(self, actions):
        c = self.core
        c.step(c.check_actions(actions, (self.num_envs, c.k_action), "actions"))
        out = c.out
        rew = out[:, K.OUT_REWARD].copy()
        status = out[:, K.OUT_STATUS]
        term = status > 0
        trunc = status == 0
        if self._autoreset.any():
            for i in np.flatnonzero(self._autoreset):
                c.reset_one(int(i), self._rngs[i])
                rew[i] = 0.0
                term[i] = trunc[i] = False
        self._autoreset = term | trunc
        return c.obs.copy(), rew, term, trunc, {}
