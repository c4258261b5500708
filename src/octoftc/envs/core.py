"""The shared engine of :class:`~octoftc.envs.env.OctoEnv` and
:class:`~octoftc.envs.env.OctoVectorEnv`: m Simulators of one episode type, reset in place.

Construction builds one :class:`octoftc.sim.engine.Simulator` per vehicle (about 4 ms each
plus the one-off compile or cache load) and one :class:`~octoftc.sim.loop.ContextLists` of their contexts. A
reset never rebuilds them: it writes the episode's faults into the existing FaultParams and
oracle Params arrays, copies a fresh initial state (``engine._new_state`` of the episode
seed) into the live state arrays, and reseeds the generators in place, so the compiled code
sees the new episode through the same pointers. The result is bit-for-bit the Simulator of
:meth:`Core.episode_scenario` (tested).
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import bound_entry
from ..errors import ConfigError
from ..plant.vehicle import load_vehicle
from ..scenarios.schema import SEED_MAX, parse_scenario
from ..scenarios.trajectory import reference
from ..sim import engine as E
from ..sim import loop as L
from ..sim import records as R
from . import kernels as K
from .faults import draw_faults, fault_distribution

#: Omega_max of a vehicle without a speed limit (storm8): this factor times the hover speed.
#: 2.5 x hover speed = 6.25 x hover thrust per rotor: the two rotors of Case 5 need 2.15 x.
OMEGA_MAX_HOVER_FACTOR = 2.5

#: Observation bounds (the observation is clipped to them): measured state
#: (phi, theta, psi [rad], U, V, W [m/s], p, q, r [rad/s], x, y, z [m]), then the
#: reference errors and feed-forward.
STATE_BOUND = (math.pi, math.pi, math.pi, 30.0, 30.0, 30.0, 60.0, 60.0, 60.0, 100.0, 100.0, 100.0)
POS_ERR_BOUND = 20.0  # m
VEL_ERR_BOUND = 30.0  # m/s
ACC_REF_BOUND = 20.0  # m/s^2

#: Default reward weights (see :func:`octoftc.envs.kernels.observe`).
REWARD_WEIGHTS = {"alive": 1.0, "position": 1.0, "attitude": 0.5, "rate": 0.05, "yaw_rate": 0.0, "effort": 0.1}

#: The two tasks.
TASKS = {
    "hover": {"trajectory": {"amplitude_m": 0.0, "climb_s": 0.0, "ramp_s": 0.0, "z_des_m": -10.0},
              "duration_s": 10.0, "after_s": 0.0, "onset_range": (1.0, 5.0), "start_in_air": True},
    "track": {"trajectory": {}, "duration_s": 65.0, "after_s": None, "onset_range": (10.0, 30.0),
              "start_in_air": False},
}
ACTION_MODES = ("rotors", "rates")
CONTROLLERS = ("agent", "smc")


def _copy_into(src, dst, path="state"):
    """Copy a fresh record into a live one of the same layout (arrays in place, generators'
    states, nested NamedTuples); constants must agree (RuntimeError naming the field)."""
    ndarray, Generator = np.ndarray, np.random.Generator
    stack = [(src, dst, None)]
    while stack:
        a, b, name = stack.pop()
        if isinstance(b, ndarray):
            np.copyto(b, a)
        elif isinstance(b, tuple):
            stack.extend(zip(a, b, getattr(b, "_fields", range(len(b)))))
        elif isinstance(b, Generator):
            b.bit_generator.state = a.bit_generator.state
        elif not (b == a or (isinstance(b, float) and math.isnan(b) and math.isnan(a))):
            raise RuntimeError(f"{path}: constant {name} = {b!r} would change to {a!r} on reset")


class Core:
    """m vehicles of one episode type (task, action mode, controller, faults, weights)."""

    def __init__(self, num_envs: int, task: str = "hover", action_mode: str = "rotors", controller: str = "agent",
                 fault_mode="random", reward_weights: dict | None = None, fdi_obs: bool = False,
                 vehicle: str = "storm8", wind: bool = True, noise: bool = True, duration_s: float | None = None,
                 max_episode_steps: int | None = None, agent_dt_s: float = 0.01, physics_dt_s: float = 0.001,
                 omega_max_rpm: float | None = None, rate_max_radps=(4.0, 4.0, 2.0), thrust_max_weights: float = 2.0,
                 k_rate=(25.0, 25.0, 10.0)):
        def bad(field, value, why):
            raise ConfigError(f"{field} = {value!r}: {why}", field=field, value=value)

        def positive(field, v, hi=math.inf, lo=None):
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not (
                    math.isfinite(v) and (0 < v if lo is None else lo <= v) and v <= hi):
                bad(field, v, f"must be a finite number in {'(0' if lo is None else f'[{lo:g}'}, {hi:g}]")
            return float(v)

        def triple(field, v):
            try:
                ok = len(v) == 3
            except TypeError:
                ok = False
            if not ok:
                bad(field, v, "must be 3 finite numbers > 0 (roll, pitch, yaw)")
            return tuple(positive(f"{field}[{i}]", x) for i, x in enumerate(v))

        thrust_max_weights = positive("thrust_max_weights", thrust_max_weights, 100.0)
        rate_max_radps, k_rate = triple("rate_max_radps", rate_max_radps), triple("k_rate", k_rate)
        if omega_max_rpm is not None:
            from ..plant.vehicle import ROTOR_SPEED_LIMIT_RPM, ROTOR_SPEED_MIN_RPM

            omega_max_rpm = positive("omega_max_rpm", omega_max_rpm, ROTOR_SPEED_LIMIT_RPM, ROTOR_SPEED_MIN_RPM)
        if duration_s is not None:
            duration_s = positive("duration_s", duration_s, 1e6)
        if max_episode_steps is not None and (isinstance(max_episode_steps, bool) or not isinstance(
                max_episode_steps, (int, np.integer)) or not 1 <= max_episode_steps <= 10**8):
            bad("max_episode_steps", max_episode_steps, "must be an integer in [1, 1e8]")
        physics_dt_s = positive("physics_dt_s", physics_dt_s, 1.0)
        agent_dt_s = positive("agent_dt_s", agent_dt_s, 10.0)
        if task not in TASKS:
            bad("task", task, f"known tasks: {', '.join(TASKS)}")
        if action_mode not in ACTION_MODES:
            bad("action_mode", action_mode, f"must be one of {', '.join(ACTION_MODES)}")
        if controller not in CONTROLLERS:
            bad("controller", controller, f"must be one of {', '.join(CONTROLLERS)}")
        if controller == "smc" and action_mode != "rotors":
            bad("action_mode", action_mode, "controller='smc' ignores the actions; use action_mode='rotors'")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            bad("num_envs", num_envs, "must be an integer >= 1")
        steps = physics_dt_s and agent_dt_s / physics_dt_s
        if not (physics_dt_s > 0 and agent_dt_s > 0 and abs(steps - round(steps)) < 1e-9 and round(steps) >= 1):
            bad("agent_dt_s", agent_dt_s, f"must be a whole multiple (>= 1) of physics_dt_s = {physics_dt_s}")
        weights = dict(REWARD_WEIGHTS)
        for k, v in (reward_weights or {}).items():
            if k not in weights:
                bad(f"reward_weights.{k}", v, f"unknown term; terms: {', '.join(REWARD_WEIGHTS)}")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                bad(f"reward_weights.{k}", v, "must be a finite number")
            weights[k] = float(v)
        spec = TASKS[task]
        self.task, self.action_mode, self.controller = task, action_mode, controller
        self.mode = K.MODE_SMC if controller == "smc" else (K.MODE_RATES if action_mode == "rates" else K.MODE_ROTORS)
        self.n_sub = int(round(steps))
        self.agent_dt_s = float(agent_dt_s)
        if max_episode_steps is not None:
            duration_s = max_episode_steps * agent_dt_s
        self.duration_s = float(duration_s if duration_s is not None else spec["duration_s"])
        self.max_episode_steps = int(round(self.duration_s / agent_dt_s))
        veh = load_vehicle(vehicle)
        self.vehicle = veh
        n = veh.n_rotors
        self.n_rotors = n
        hover = veh.hover_speed_rpm
        if omega_max_rpm is None:
            omega_max_rpm = veh.rotor_speed_max_rpm or OMEGA_MAX_HOVER_FACTOR * hover
        self.omega_max_rpm = float(omega_max_rpm)
        self.u_max = self.omega_max_rpm ** 2
        self.hover_u = hover ** 2
        data = {"name": f"gym-{task}", "vehicle": vehicle, "duration_s": self.duration_s, "dt_s": float(physics_dt_s),
                "log_every": 0, "wind": {"enabled": bool(wind)}, "noise": {"enabled": bool(noise)},
                "trajectory": dict(spec["trajectory"]), "limits": {"rotor_speed_max_rpm": self.omega_max_rpm}}
        if spec["after_s"] is not None:
            data["after_s"] = spec["after_s"]
        if action_mode == "rates":
            data["controller"] = {"kind": "rates", "k_rate": [float(v) for v in k_rate]}
        self.base_scenario = parse_scenario(data, source=f"octoftc env '{task}'")
        self.dist = fault_distribution(fault_mode, n, spec["onset_range"])
        self.start_in_air = spec["start_in_air"]
        self.fdi_obs = bool(fdi_obs)

        # the vehicles and their one typed list
        self.m = int(num_envs)
        self.sims = [E.Simulator(self.base_scenario) for _ in range(self.m)]
        if self.sims[0].prepared.table is not None:  # the vector step does not serve the loop's pauses
            raise ConfigError("the Gymnasium environments fly without in-flight reconfiguration: a controller or "
                              "allocator that follows the report, or modes.select = 'trim', is not supported here "
                              "(fly it with octoftc.sim.engine.Simulator)", field="modes.select",
                              value=self.base_scenario.modes.select)
        for i, s in enumerate(self.sims):  # a result describes the episode flown (its faults, its seed)
            s.result_scenario = (lambda i=i: self.episode_scenario(i) if self.episode[i] is not None
                                 else self.base_scenario)
        self.k_action = 4 if action_mode == "rates" else n
        self.setpoint = np.zeros((self.m, 4))
        ctxs = []
        for i, s in enumerate(self.sims):
            c = s.context
            if action_mode == "rates":
                c = c._replace(cs=type(c.cs)(self.setpoint[i]))
                _copy_into(s.prepared.modules[0].init_state(c.cp), c.cs)
            ctxs.append(c)
        self.contexts = ctxs
        self.list = E.context_lists(ctxs)
        self._env_step = None  # bound on the first step
        self.u_ext = np.zeros((self.m, n))
        self.actions = np.zeros((self.m, self.k_action))
        self.last_action = np.zeros((self.m, self.k_action))
        cfg = np.zeros(K.CFG_SIZE)
        cfg[K.CFG_U_MAX] = self.u_max
        cfg[K.CFG_T_MAX] = thrust_max_weights * veh.weight_N
        cfg[K.CFG_RATE_P:K.CFG_RATE_R + 1] = rate_max_radps
        cfg[K.CFG_DT] = physics_dt_s
        cfg[K.CFG_W:K.CFG_W + 6] = [weights[k] for k in REWARD_WEIGHTS]
        self.cfg = cfg
        self.reward_weights = weights
        self.rate_max_radps = tuple(float(v) for v in rate_max_radps)
        self.thrust_max_N = float(cfg[K.CFG_T_MAX])
        lo, hi = self._bounds()
        self.bounds = np.vstack([lo, hi]).astype(np.float32)
        self.obs = np.zeros((self.m, lo.size), np.float32)
        self.out = np.zeros((self.m, 4))
        self.scratch = np.zeros((3, 3))
        self.episode = [None] * self.m  # (faults, seed) per vehicle

    # -- spaces ------------------------------------------------------------------------
    def _bounds(self):
        if self.action_mode == "rates":
            alo, ahi = -np.ones(4), np.ones(4)
        else:
            alo, ahi = np.zeros(self.n_rotors), np.ones(self.n_rotors)
        hi = np.concatenate([STATE_BOUND, [POS_ERR_BOUND] * 3, [VEL_ERR_BOUND] * 3, [math.pi], [ACC_REF_BOUND] * 3])
        lo = np.concatenate([-hi, alo])
        hi = np.concatenate([hi, ahi])
        if self.fdi_obs:
            lo = np.concatenate([lo, np.zeros(self.n_rotors)])
            hi = np.concatenate([hi, np.ones(self.n_rotors)])
        return lo, hi

    def spaces(self):
        from gymnasium import spaces

        obs = spaces.Box(self.bounds[0], self.bounds[1], dtype=np.float32)
        if self.action_mode == "rates":
            act = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        else:
            act = spaces.Box(0.0, 1.0, shape=(self.n_rotors,), dtype=np.float32)
        return obs, act

    def initial_action(self) -> np.ndarray:
        """The action that holds a level hover of the healthy vehicle (shown as 'last action' at reset)."""
        if self.action_mode == "rates":
            T = self.vehicle.weight_N
            return np.array([2.0 * T / self.thrust_max_N - 1.0, 0.0, 0.0, 0.0])
        return np.full(self.n_rotors, self.hover_u / self.u_max)

    # -- episodes ----------------------------------------------------------------------
    def reset_one(self, m: int, rng: np.random.Generator, sim_seed: int | None = None) -> None:
        """New episode for vehicle m: faults, then the simulator seed (wind, noise), both drawn
        from ``rng``; ``sim_seed`` replaces the drawn seed (to fly a scenario's own seed)."""
        faults = draw_faults(self.dist, rng)
        seed = int(rng.integers(0, SEED_MAX))
        if sim_seed is not None:
            if (isinstance(sim_seed, bool) or not isinstance(sim_seed, (int, np.integer))
                    or not 0 <= sim_seed <= SEED_MAX):
                raise ConfigError(f"options['sim_seed'] = {sim_seed!r}: must be an integer in [0, 2^63 - 1]",
                                  field="sim_seed", value=sim_seed)
            seed = int(sim_seed)
        self.episode[m] = (faults, seed)
        sim = self.sims[m]
        sim.seed = seed
        c = self.contexts[m]
        prep = sim.prepared
        onset, w_final, ramp, kind = faults  # draw_faults' order
        _copy_into(L.FaultParams(onset_s=onset, w_final=w_final, ramp_s=ramp, kind=kind), c.lp.F, "lp.F")
        sc = self.base_scenario
        cm, fm, am = prep.modules
        fp = E.build_fdi(fm, sc.fdi, prep.vehicle, sc.dt_s, np.asarray(c.lp.P.B), c.lp.F)
        _copy_into(fp, c.fp, "fp")
        _copy_into(E._new_state(prep, seed), c.ls, "ls")
        _copy_into(cm.init_state(c.cp), c.cs, "cs")
        _copy_into(fm.init_state(c.fp), c.fs, "fs")
        _copy_into(am.init_state(c.ap), c.as_, "as_")
        ls = c.ls
        if self.start_in_air:
            ls.x[11] = sc.trajectory.z_des_m
            ls.speed_rpm[:] = self.vehicle.hover_speed_rpm
            ls.speed_act[:] = self.vehicle.hover_speed_rpm
        ls.meas.x[:] = ls.x  # the first observation (the sensors stage overwrites it before use)
        reference(0.0, c.lp.T, ls.ref)
        self.last_action[m] = self.initial_action()
        K.observe(self.list, m, self.mode, self.fdi_obs, self.cfg, self.last_action, self.bounds, self.scratch,
                  self.obs, self.out)
        self.out[m, K.OUT_REWARD] = 0.0

    def check_actions(self, actions, shape: tuple, field: str = "action") -> np.ndarray:
        """``actions`` as a float array of exactly ``shape`` with every entry finite, else a
        ConfigError naming ``field`` (a NaN action is not a silent 'motor off')."""
        try:
            a = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError):
            raise ConfigError(f"{field} = {actions!r}: must be numbers of shape {shape}", field=field,
                              value=actions) from None
        if a.shape != shape:
            raise ConfigError(f"{field} has shape {a.shape}; expected {shape} ({self.action_mode} action of "
                              f"{self.k_action} values)", field=field, value=actions)
        if not np.isfinite(a).all():
            i = tuple(np.argwhere(~np.isfinite(a))[0].tolist())
            raise ConfigError(f"{field}{list(i)} = {a[i]!r}: every action must be finite (within the action "
                              "space; out-of-range values are clipped, NaN and infinities are refused)",
                              field=field, value=actions)
        return a

    def step(self, actions) -> None:
        """One agent step of every vehicle (one compiled call)."""
        self.actions[...] = actions
        args = (self.list, self.n_sub, self.actions, self.mode, self.fdi_obs, self.cfg, self.u_ext, self.setpoint,
                self.last_action, self.bounds, self.scratch, self.obs, self.out)
        if self._env_step is None:  # the compiled entry for these argument types (skips per-call typing)
            self._env_step = bound_entry(K.env_step, *args)
        self._env_step(*args)

    def episode_scenario(self, m: int = 0):
        """The Scenario of vehicle m's current episode (faults as ``[[faults.events]]``, seed):
        ``Simulator(episode_scenario())`` flies it again bit for bit (Track-v0; Hover-v0
        starts in the air, which a scenario cannot express)."""
        (onset, w, ramp, kind), seed = self.episode[m]
        events = [{"rotor": int(i) + 1, "onset_s": float(onset[i]), "effectiveness": float(w[i]),
                   "ramp_s": float(ramp[i]), "kind": L.FAULT_KINDS[int(kind[i])]}
                  for i in np.flatnonzero(np.isfinite(onset))]
        return self.base_scenario.with_(seed=seed, **{"faults.events": events})

    def metrics(self, m: int = 0) -> dict:
        """The run metrics (octoftc.sim.records) of vehicle m's episode so far."""
        return R.metrics_from_accumulators(self.contexts[m].ls.acc.copy(), self.n_rotors, self.base_scenario.dt_s)
