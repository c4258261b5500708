"""The public entry points of octoftc, re-exported at the top level (``octoftc.Simulator``, ...).

This module is imported on first use of one of its names from ``octoftc`` (the package's
module ``__getattr__``), so ``import octoftc`` stays light. The classes here are thin
subclasses and wrappers of the engine's (:mod:`octoftc.sim.engine`): the same objects,
the same numbers, with a scenario argument that may be a name, a file or a dict, and
documented as the stable API (docs/api.md).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from .errors import ConfigError
from .scenarios.schema import Scenario
from .sim import engine as _engine
from .sim.engine import SimResult

__all__ = ["Simulator", "BatchSimulator", "simulate", "load_scenario", "Scenario", "SimResult"]

_SCENARIO_DOC = """A validated flight scenario (docs/scenarios.md is the field reference).

    What to fly: vehicle, faults, fault detector, controller, allocator, wind, noise,
    trajectory and limits. A frozen pydantic model: every field is checked when it is built, unknown keys and wrong
    types are refused with a :class:`~octoftc.errors.ConfigError` naming the field. Build one
    with :func:`octoftc.load_scenario` (a built-in name, a TOML file or a dict).

    Attributes
    ----------
    name, description : str
        The run's name (also the default output folder) and a one-line description.
    vehicle : str or Vehicle
        A vehicle preset name, the path of a vehicle TOML file, or the vehicle itself.
    duration_s, dt_s : float
        Flight duration and loop step [s].
    seed : int
        Seed of the wind and sensor-noise generators.
    faults, fdi, modes, wind, noise, telemetry, trajectory, controller, allocation, limits, initial
        The tables of the scenario file; ``controller``, ``fdi`` and ``allocation`` are the
        ``Config`` of the chosen kind (``kind`` field).

    Methods
    -------
    with_(**changes)
        A validated copy with top-level or dotted fields changed:
        ``sc.with_(seed=3, **{"wind.enabled": False})``.

    See Also
    --------
    load_scenario : build a scenario from a name, a file or a dict.
    Simulator : fly it step by step.
    simulate : fly it to the end.

    Examples
    --------
    >>> import octoftc
    >>> sc = octoftc.load_scenario("case3")
    >>> sc.faults.effectiveness
    [1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0]
    >>> sc.with_(seed=2, duration_s=5.0).seed
    2
    """

# The scenario model (scenarios/schema.py) has no docstring of its own; this is the public one.
# TODO(lead): move this text into `class Scenario` in scenarios/schema.py and drop the assignment.
if not Scenario.__doc__:
    Scenario.__doc__ = _SCENARIO_DOC


def _describe(source) -> str:
    text = repr(source)
    return text if len(text) <= 80 else text[:77] + "..."


def load_scenario(source) -> Scenario:
    """Build a validated :class:`Scenario` from a built-in name, a TOML file or a dict.

    Parameters
    ----------
    source : str, os.PathLike, dict or Scenario
        - a built-in name (``"case1"`` ... ``"case5"``, ``"case4-spin"``: ``octoftc cases``
          lists them);
        - the path of a scenario TOML file (a :class:`pathlib.Path`, or a string that ends in
          ``.toml`` or names an existing file); a relative ``vehicle`` path in the file is
          taken relative to the file's folder;
        - a mapping with the fields of a scenario file (``{"faults": {"effectiveness": [...]}}``),
          missing fields at their defaults;
        - a :class:`Scenario`, returned as it is.

    Returns
    -------
    Scenario
        The validated scenario, with the defaults that depend on the vehicle resolved
        (``faults.effectiveness``).

    Raises
    ------
    ConfigError
        If ``source`` is of none of these types, names no built-in and no readable file,
        is not valid TOML, or holds an invalid field. The message names the input (the name,
        the path or the field) and ``ConfigError.field`` says which.

    See Also
    --------
    Scenario.with_ : a copy with fields changed.

    Examples
    --------
    >>> import octoftc
    >>> octoftc.load_scenario("case5").faults.effectiveness
    [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    >>> sc = octoftc.load_scenario({"name": "mine", "faults": {"effectiveness": [1, 1, 1, 1, 1, 1, 1, 0]}})
    >>> sc.name, sc.controller.kind
    ('mine', 'smc')
    """
    from .scenarios.builtin import builtin_names, builtin_scenario
    from .scenarios.schema import load_scenario as _load_file
    from .scenarios.schema import parse_scenario

    if isinstance(source, Scenario):
        return source
    if isinstance(source, Mapping):
        return parse_scenario(dict(source), source="scenario dict")
    if isinstance(source, os.PathLike):
        return _load_file(Path(source))
    if isinstance(source, str):
        if source in builtin_names():
            return builtin_scenario(source)
        try:
            is_file = source.endswith(".toml") or Path(source).is_file()
        except (OSError, ValueError) as exc:  # a name the file system refuses (too long, NUL, ...)
            raise ConfigError(f"scenario {_describe(source)}: not a built-in name and not a readable file "
                              f"({getattr(exc, 'strerror', None) or exc})", field="scenario", value=source) from None
        if is_file:
            return _load_file(source)
        return builtin_scenario(source)  # refuses it, naming it and listing the built-ins
    raise ConfigError(f"scenario {_describe(source)}: expected a built-in name, the path of a scenario .toml file, "
                      f"a dict or a Scenario, got {type(source).__name__}", field="scenario", value=source)


class Simulator(_engine.Simulator):
    """A scenario's closed loop with explicit state, advanced from Python.

    Building one prepares every stage (designs, kinds' parameters) and compiles the closed
    loop for the scenario's combination of kinds, or loads it from the disk cache
    (``~/.cache/octoftc``; the first compile of a combination takes about a minute).

    Parameters
    ----------
    scenario : Scenario, str, os.PathLike or dict
        What to fly: anything :func:`load_scenario` accepts.
    seed : int, optional
        Seed of the wind and noise generators; default the scenario's ``seed``.

    Attributes
    ----------
    scenario : Scenario
        The scenario as resolved for the flight (e.g. ``controller.position_scale = "auto"``
        replaced by the chosen number).
    vehicle : Vehicle
        The vehicle flown.
    n_rotors : int
        Its number of rotors.
    t : float
        Time flown [s].
    steps : int
        Steps flown.
    done : bool
        Whether the run has ended (completed, or stopped by the envelope: see ``result()``).
    true_state, measured_state : numpy.ndarray
        The (12,) state (NED position, velocity, Euler angles, body rates: ``octoftc.STATE_NAMES``)
        of the plant, and as the sensors report it (what a flight controller sees). Copies.
    report : dict
        The fault detector's current report: ``w``, ``w_hat``, ``mode``, ``healthy_rotors``,
        ``version``.
    reference : numpy.ndarray
        The (11,) guidance reference: position, velocity, acceleration (NED), yaw and yaw rate.
    rotor_speeds_rpm : numpy.ndarray
        The (n_rotors,) actual rotor speeds [rpm].
    log : numpy.ndarray
        The logged rows so far (columns: ``channels``).

    Methods
    -------
    advance(n_steps, rotor_commands=None)
        Fly up to ``n_steps`` steps; returns the number flown (fewer once the run ends).
        With ``rotor_commands`` ((n_rotors,) [rpm^2]) the controller and allocator stages
        are bypassed for those steps: your commands are held, clipped to the rotor limits.
    reset(seed=None)
        Back to t = 0 with fresh generators.
    result()
        The run so far as a :class:`SimResult` (metrics, log, failure).

    Raises
    ------
    ConfigError
        If the scenario is invalid, or a stage has no design for it (the message names the
        field).

    See Also
    --------
    simulate : fly a scenario to the end in one call.
    BatchSimulator : many vehicles in one compiled call.

    Examples
    --------
    >>> import numpy as np, octoftc
    >>> sim = octoftc.Simulator("case3")
    >>> sim.advance(1000)                          # 1 s flown by the sliding-mode controller
    1000
    >>> x = sim.measured_state                     # what a flight controller sees, (12,)
    >>> sim.advance(10, rotor_commands=np.full(8, 4368.0**2))   # or your own commands [rpm^2]
    10
    >>> res = sim.result()                         # metrics, log, failure
    """

    def __init__(self, scenario, seed: int | None = None):
        super().__init__(load_scenario(scenario), seed)


class BatchSimulator(_engine.BatchSimulator):
    """Many independent vehicles advanced together in one compiled call.

    Each vehicle's numbers equal a single :class:`Simulator`'s bit for bit; the batch saves
    the per-call overhead (the Gymnasium vector environment uses it).

    Parameters
    ----------
    scenarios : sequence of Scenario, str, os.PathLike or dict
        One entry per vehicle, each anything :func:`load_scenario` accepts. All must give
        the same kinds of controller, detector and allocator and the same number of rotors
        (one compiled loop).

    Attributes
    ----------
    sims : list of Simulator
        The vehicles; read each one's state and ``result()`` there.
    n_rotors : int
        The rotor count shared by all of them.

    Methods
    -------
    advance(n_steps, rotor_commands=None)
        Fly every vehicle up to ``n_steps`` steps (a vehicle whose run ended stays put).
        ``rotor_commands``, if given, is (len(batch), n_rotors) [rpm^2].
    reset(seeds=None)
        Every vehicle back to t = 0 (``seeds``: one per vehicle, default each scenario's).

    Raises
    ------
    ConfigError
        If a scenario is invalid, or the rotor counts differ.

    Examples
    --------
    >>> import octoftc
    >>> sc = octoftc.load_scenario("case1")
    >>> batch = octoftc.BatchSimulator([sc.with_(seed=s) for s in (1, 2, 3)])
    >>> batch.advance(1000)
    >>> [round(s.t, 3) for s in batch.sims]
    [1.0, 1.0, 1.0]
    """

    def __init__(self, scenarios: Sequence):
        if isinstance(scenarios, (str, bytes, Mapping, Scenario)) or not isinstance(scenarios, Sequence):
            raise ConfigError(f"scenarios = {_describe(scenarios)}: expected a list of scenarios (one per vehicle)",
                              field="scenarios", value=scenarios)
        super().__init__([load_scenario(s) for s in scenarios])


def simulate(scenario, chunk_steps: int | None = None) -> SimResult:
    """Fly a scenario to its end and return the result.

    Parameters
    ----------
    scenario : Scenario, str, os.PathLike or dict
        What to fly: anything :func:`load_scenario` accepts.
    chunk_steps : int, optional
        Fly in chunks of this many steps (so that a signal handler can run between two);
        default one call for the whole run. The numbers are the same either way.

    Returns
    -------
    SimResult
        ``completed`` (bool), ``failure`` (None, or when, which state and why the envelope
        stopped the run), ``metrics`` (the dict written to ``metrics.json``), ``log`` and
        ``channels`` (the time series), ``scenario`` (as flown).

    Raises
    ------
    ConfigError
        If the scenario is invalid or a stage has no design for it. A run that diverges
        does not raise: ``completed`` is False and ``failure`` says why.

    See Also
    --------
    Simulator : step the same loop yourself.

    Examples
    --------
    >>> import octoftc
    >>> res = octoftc.simulate(octoftc.load_scenario("case5").with_(duration_s=12.0))
    >>> res.completed, round(res.metrics["position_rms_error_m"], 2)   # doctest: +SKIP
    (True, 0.02)
    """
    return _engine.simulate(load_scenario(scenario), chunk_steps=chunk_steps)
