"""Scenario files: every field of a run, validated (pydantic, unknown keys rejected).

A scenario is read from TOML (:func:`load_scenario`) or taken from the built-ins
(:mod:`octoftc.scenarios.builtin`). :func:`scenario_to_toml` writes the fully resolved
scenario beside the results so that ``octoftc run that/scenario.toml`` repeats the run
bit for bit. The reference of every field is ``docs/scenarios.md``.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Annotated, Literal

import tomli_w
from pydantic import (ConfigDict, Field, SerializeAsAny, Strict, ValidationError,
                      field_validator, model_validator)

from ..errors import ConfigError, config_error_from_pydantic, read_text_file
from ..plant.vehicle import RotorSpeedLimit, Vehicle
from .stage_config import StageConfig, StrictModel
from ..sensors.config import FixesConfig, ImuConfig

#: Types of the scenario fields. Strict: a boolean is not a number, a string is not a
#: number, a float is not an integer; and every float is finite.
Float = Annotated[float, Strict(), Field(allow_inf_nan=False)]
Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Pos = Annotated[float, Strict(), Field(gt=0.0, allow_inf_nan=False)]
NonNeg = Annotated[float, Strict(), Field(ge=0.0, allow_inf_nan=False)]
Unit = Annotated[float, Strict(), Field(ge=0.0, le=1.0, allow_inf_nan=False)]

#: Largest seed (it is stored as a signed 64-bit integer in the NetCDF and Parquet outputs).
SEED_MAX = 2**63 - 1
#: A scenario name becomes a folder name (``out/<name>``): letters, digits, '-', '_', '.',
#: starting with a letter or digit, at most 100 characters.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")


def safe_name(v: str) -> str:
    """``v`` if it is a safe file name (:data:`NAME_PATTERN`), else ValueError saying why."""
    if not isinstance(v, str) or not NAME_PATTERN.fullmatch(v):
        raise ValueError("must be a safe file name: 1 to 100 letters, digits, '-', '_' or '.', starting with a "
                         "letter or digit (no '/', no '..', no spaces)")
    return v


class _Model(StrictModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class FaultEvent(_Model):
    """One true rotor fault (the actuator stage): from ``onset_s`` the rotor's effectiveness
    ramps linearly from 1 to ``effectiveness`` over ``ramp_s`` (0 = at once)."""

    rotor: Annotated[int, Field(ge=1, strict=True, description="rotor number, 1-based")]
    onset_s: NonNeg = 0.0
    effectiveness: Unit = 0.0
    ramp_s: NonNeg = 0.0
    kind: Literal["propeller", "motor"] = Field(
        "propeller", description="propeller: thrust lost, the motor keeps its speed; motor: the rotor turns at "
                                 "sqrt(w) times its speed (0 = stopped)")


class Faults(_Model):
    """True rotor effectiveness (D7). Shorthand: all ones before ``onset_s``, ``effectiveness``
    after; or a list of ``[[faults.events]]`` (one per rotor, each with its own onset)."""

    effectiveness: list[Unit] | None = Field(None, description="w_i in [0, 1], one per rotor; None = all healthy")
    onset_s: NonNeg = Field(0.0, description="time the shorthand faults start [s]; 0 = from the start (the paper)")
    kind: Literal["propeller", "motor"] = Field("propeller", description="kind of the shorthand faults")
    events: list[FaultEvent] = Field(default_factory=list, description="per-rotor faults")


class Modes(_Model):
    """How the report's mode is decided (D8, D9)."""

    select: Literal["rank", "trim"] = Field(
        "rank", description="D8: mode from the rank of the healthy columns; 'trim' also gives up yaw when "
                            "a level hover exists only with yaw free")
    two_rotor_axis: Literal["pair", "roll"] = Field(
        "pair", description="D9: roll-only mode controls the pair's own moment axis, or roll as printed (100)")


class Telemetry(_Model):
    """ESC rotor-speed telemetry given to the FDI stage and controllers (off by default)."""

    enabled: bool = False
    noise_rpm: NonNeg = Field(10.0, description="standard deviation of each sample [rpm]")
    rate_hz: Pos = Field(1000.0, description="sample rate [Hz] (held between samples; at most 1/dt)")
    delay_s: NonNeg = Field(0.0, description="transport delay [s] (rounded to whole samples)")
    current_noise_A: NonNeg | None = Field(None, description="standard deviation of each current sample [A] "
                                           "(current telemetry needs a vehicle [motor] table); None = 0")


class Wind(_Model):
    enabled: Bool = True
    preset: str = "paper-indoor"
    altitude_m: Pos | None = None
    airspeed_mps: Pos | None = None


class Disturbance(_Model):
    """A deterministic air step in body axes (the plant's air input, as the Dryden gusts rotated
    into body axes): from ``onset_s`` on, ``wind_mps`` (3) and ``gust_radps`` (3) are added to the
    gusts (``[wind]`` enabled) or are the whole air input (``[wind]`` disabled). The table absent
    (None) = no step; every existing flight is unchanged."""

    onset_s: NonNeg = Field(0.0, description="time the step starts [s] (>= 0); it then stays on")
    wind_mps: list[Float] = Field(default_factory=lambda: [0.0, 0.0, 0.0],
                                  description="air velocity in body axes (x, y, z) [m/s]: drag on the vehicle")
    gust_radps: list[Float] = Field(default_factory=lambda: [0.0, 0.0, 0.0],
                                    description="gust angular rates in body axes (p, q, r) [rad/s]: damping moment")

    @field_validator("wind_mps", "gust_radps")
    @classmethod
    def _three(cls, v):
        if len(v) != 3:
            raise ValueError(f"must have 3 entries (body axes x, y, z), got {len(v)}")
        return v


class Noise(_Model):
    enabled: Bool = True
    variance: NonNeg | list[NonNeg] = Field(3e-7, description="per-state variance (one number or 12)")

    @field_validator("variance")
    @classmethod
    def _twelve(cls, v):
        if isinstance(v, list) and len(v) != 12:
            raise ValueError(f"must be one number or 12 (one per state), got {len(v)}")
        return v


class Trajectory(_Model):
    """The guidance stage: climb and rose of eq. (103) (amplitude 0 = a hover at z_des)."""

    omega_radps: Pos = 0.1
    z_des_m: Float = -10.0
    psi_d_deg: Float = 0.0
    climb_s: NonNeg = 10.0
    ramp_s: NonNeg = 2.0
    amplitude_m: NonNeg = 1.0


_MOVED = {"allocation": "allocation.kind", "weighting": "allocation.weighting",
          "redistribute": "allocation.redistribute", "mode_select": "modes.select",
          "two_rotor_axis": "modes.two_rotor_axis"}


def _check_moved(v) -> None:
    """Keys of earlier versions that moved out of ``[controller]``: a ConfigError names the new place."""
    if not isinstance(v, dict):
        return
    moved = [(f"controller.{old}", new) for old, new in _MOVED.items() if old in v]
    if isinstance(v.get("yaw"), dict) and "psi_d_deg" in v["yaw"]:
        moved.append(("controller.yaw.psi_d_deg", "trajectory.psi_d_deg"))
    if moved:
        old, new = moved[0]
        raise ConfigError(f"field '{old}' has moved to '{new}' (see docs/scenarios.md)", field=old, value=None)


def _stage_table(stage: str):
    def check(cls, v):
        from ..sim.registry import parse_stage

        if stage == "controller":
            _check_moved(v)
        return parse_stage(stage, v)
    return check


class Initial(_Model):
    """Where the flight starts (docs/scenarios.md, docs/spinning.md).

    ``level``: at rest in a level hover at the trajectory's start, every rotor at the healthy hover
    speed (the paper). ``relaxed-hover``: already in the relaxed hover the controller is designed
    about (:func:`octoftc.sim.engine.initial_hover`: tilted, spinning about its primary axis, at
    the origin); a spinning launch, for the sets that cannot spin up from a level start. ``auto``:
    ``relaxed-hover`` where the fault set has no level hover even with yaw free (class
    ``relaxed``) and a relaxed hover exists, ``level`` otherwise. Both non-level starts need every
    fault present from t = 0."""

    state: Literal["level", "relaxed-hover", "auto"] = Field(
        "level", description="'level' (the paper), 'relaxed-hover' (spinning launch at the controller's relaxed "
                             "hover), or 'auto' (relaxed-hover for the sets without a level hover)")


class Limits(_Model):
    tilt_max_deg: Annotated[float, Strict(), Field(gt=0.0, lt=90.0, allow_inf_nan=False)] = 60.0
    position_error_max_m: Pos = 10.0
    rotor_speed_max_rpm: RotorSpeedLimit | None = Field(None, description="None = the vehicle's limit")


def _default(stage: str):
    from ..sim.registry import parse_stage

    return parse_stage(stage, {})


class Scenario(_Model):
    name: str = "custom"
    description: str = ""
    vehicle: str | Vehicle = Field("storm8", description="preset name, path of a vehicle TOML file, or the vehicle "
                                   "itself (an inline table, as in a written scenario.toml)")
    geometry: Literal["ring", "printed"] = "ring"
    duration_s: Pos = 65.0
    dt_s: Annotated[float, Strict(), Field(gt=0.0, le=0.05, allow_inf_nan=False)] = 0.001
    seed: Annotated[int, Strict(), Field(ge=0, le=SEED_MAX)] = 1
    log_every: Annotated[int, Strict(), Field(ge=0)] = 1
    after_s: NonNeg | None = Field(None, description="metrics 'after the climb' start here; None = trajectory.climb_s")
    faults: Faults = Faults()
    fdi: SerializeAsAny[StageConfig] = Field(default_factory=lambda: _default("fdi"))
    modes: Modes = Modes()
    wind: Wind = Wind()
    noise: Noise = Noise()
    telemetry: Telemetry = Telemetry()
    disturbance: Disturbance | None = Field(None, description="a deterministic air step in body axes; None = none "
                                            "(written files omit it)")
    trajectory: Trajectory = Trajectory()
    controller: SerializeAsAny[StageConfig] = Field(default_factory=lambda: _default("controller"))
    allocation: SerializeAsAny[StageConfig] = Field(default_factory=lambda: _default("allocation"))
    limits: Limits = Limits()
    initial: Initial = Initial()
    # issue 22, the realistic sensors (octoftc.sensors): None = the paper's truth + [noise] (written files omit them)
    imu: "ImuConfig | None" = Field(None, description="the IMU (octoftc.sensors.imu); None = no IMU")
    fixes: "FixesConfig | None" = Field(None, description="position/velocity/heading fixes (octoftc.sensors.stage)")
    estimator: SerializeAsAny[StageConfig] | None = Field(None, description="the estimator kind; None = 'ideal'")

    _check_controller = field_validator("controller", mode="before")(classmethod(_stage_table("controller")))
    _check_fdi = field_validator("fdi", mode="before")(classmethod(_stage_table("fdi")))
    _check_allocation = field_validator("allocation", mode="before")(classmethod(_stage_table("allocation")))

    @field_validator("estimator", mode="before")
    @classmethod
    def _check_estimator(cls, v):
        if v is None:
            return v
        from ..sim.registry import parse_stage

        return parse_stage("estimator", v)

    @field_validator("name")
    @classmethod
    def _safe_name(cls, v):
        return safe_name(v)

    @field_validator("vehicle", mode="before")
    @classmethod
    def _vehicle_table(cls, v):
        if isinstance(v, dict):  # an inline vehicle (ring shorthand allowed)
            from ..plant.vehicle import _expand, make_vehicle

            return make_vehicle(_expand(v), source="inline vehicle")
        if isinstance(v, str) and (not v or len(v) > 4096 or "\0" in v):
            raise ValueError("must be a preset name or the path of a vehicle .toml file")
        return v

    @model_validator(mode="after")
    def _steps(self):
        if self.duration_s < self.dt_s:
            raise ValueError(f"duration_s = {self.duration_s} is shorter than one step dt_s = {self.dt_s}")
        return self

    def with_(self, **changes) -> "Scenario":
        """A validated copy with top-level fields or dotted sub-fields changed, e.g.
        ``sc.with_(seed=3, **{"wind.enabled": False})``. A new controller table whose kind pairs
        with another allocator (hook ``DEFAULT_ALLOCATION``) takes it when no allocation is named
        in ``changes``, the controller kind changes, and this scenario's allocator is the plain default
        (``joint``)."""
        data = self.model_dump()
        ctl = changes.get("controller")
        if ctl is not None and not any(k == "allocation" or k.startswith("allocation.") for k in changes):
            kind = ctl.get("kind", "smc") if isinstance(ctl, dict) else getattr(ctl, "kind", "smc")
            from ..sim.registry import default_allocation

            if (kind != self.controller.kind and default_allocation(kind) is not None
                    and data["allocation"] == _default("allocation").model_dump()):
                data.pop("allocation")  # parse_scenario takes the kind's pairing
        for key, val in changes.items():
            parts = key.split(".")
            d = data
            for p in parts[:-1]:
                d = d[p]
            d[parts[-1]] = val
        return parse_scenario(data, source=f"scenario '{self.name}'")


def parse_scenario(data: dict, source: str = "scenario") -> Scenario:
    if isinstance(data, dict):
        from ..sim.registry import parse_stage

        data = dict(data)
        if "allocation" not in data:  # a controller kind may pair with its own allocator (hook DEFAULT_ALLOCATION)
            from ..sim.registry import default_allocation

            ctl = data.get("controller") or {}
            kind = ctl.get("kind", "smc") if isinstance(ctl, dict) else getattr(ctl, "kind", "smc")
            alloc = default_allocation(kind) if isinstance(kind, str) else None
            if alloc is not None:
                data["allocation"] = {"kind": alloc}
        for stage in ("controller", "fdi", "allocation", "estimator"):  # the kind's table names the exact field
            if stage in data and not (stage == "estimator" and data[stage] is None):
                if stage == "controller":
                    _check_moved(data[stage])
                data[stage] = parse_stage(stage, data[stage])
    try:
        sc = Scenario.model_validate(data)
    except ValidationError as exc:
        raise config_error_from_pydantic(source, exc) from None
    from ..plant.vehicle import load_vehicle

    veh = load_vehicle(sc.vehicle)
    n = veh.n_rotors
    if sc.faults.effectiveness is None:  # resolve the default for this vehicle
        sc = sc.model_copy(update={"faults": sc.faults.model_copy(update={"effectiveness": [1.0] * n})})
    for field, w in (("faults.effectiveness", sc.faults.effectiveness),
                     ("fdi.reported_effectiveness", getattr(sc.fdi, "reported_effectiveness", None))):
        if w is not None and len(w) != n:
            raise ConfigError(
                f"invalid {source}:\n  field '{field}' = {w!r}: must have {n} entries "
                f"(one per rotor of '{veh.name}'), got {len(w)}", field=field, value=w)
    seen = set()
    for j, ev in enumerate(sc.faults.events):
        if ev.rotor > n:
            raise ConfigError(f"invalid {source}:\n  field 'faults.events[{j}].rotor' = {ev.rotor}: '{veh.name}' has "
                              f"rotors 1..{n}", field=f"faults.events[{j}].rotor", value=ev.rotor)
        if ev.rotor in seen or sc.faults.effectiveness[ev.rotor - 1] != 1.0:
            raise ConfigError(f"invalid {source}:\n  field 'faults.events[{j}].rotor' = {ev.rotor}: that rotor already "
                              "has a fault (one event per rotor, events and the shorthand may not overlap)",
                              field=f"faults.events[{j}].rotor", value=ev.rotor)
        seen.add(ev.rotor)
    from ..sim.registry import kind_module

    for stage in ("controller", "fdi", "allocation"):  # what a kind refuses of the rest (hook check_scenario)
        check = getattr(kind_module(stage, getattr(sc, stage).kind), "check_scenario", None)
        if check is not None:
            check(sc, source)
    from ..environment.dryden import dryden_preset

    dryden_preset(sc.wind.preset, altitude_m=sc.wind.altitude_m, airspeed_mps=sc.wind.airspeed_mps)  # validates
    _check_telemetry(sc, source)
    return sc


#: The lowest ESC telemetry rate the kalman detector works with (issue 25 item 10; its
#: telemetry-ratio test holds each sample 1/rate_hz: at 150 Hz it raised 8 false alarms in a
#: fault-free case1 flight, at 200 Hz none, also with up to 8 ms of delay) [Hz].
KALMAN_TELEMETRY_RATE_MIN_HZ = 200.0

#: The most telemetry samples in flight (delay_s x rate_hz): 10 000 s at 1 kHz, 640 MB for 8 rotors.
TELEMETRY_DELAY_SAMPLES_MAX = 1e7


def _check_telemetry(sc: "Scenario", source: str) -> None:
    """``[telemetry]`` sizes bounded by the run, enabled or not (issue 25 item 9): at most one
    sample per step (rate_hz <= 1/dt_s), at least one per run (rate_hz >= 1/duration_s; 1e-300
    overflowed the sample period), and a delay within the run (delay_s <= duration_s; 1e7 s
    asked for 596 GiB of delay buffer)."""
    tm = sc.telemetry
    hi, lo = 1.0 / sc.dt_s, 1.0 / sc.duration_s
    bad = None
    if tm.rate_hz > hi * (1 + 1e-9):
        bad = ("telemetry.rate_hz", tm.rate_hz, f"at most one sample per step: rate_hz <= 1/dt_s = {hi:g} Hz")
    elif tm.rate_hz < lo * (1 - 1e-9):
        bad = ("telemetry.rate_hz", tm.rate_hz, f"at least one sample per run: rate_hz >= 1/duration_s = {lo:g} Hz")
    elif tm.delay_s > sc.duration_s:
        bad = ("telemetry.delay_s", tm.delay_s, f"the delay must lie within the run: delay_s <= duration_s = "
               f"{sc.duration_s:g} s")
    elif tm.delay_s * min(tm.rate_hz, hi) > TELEMETRY_DELAY_SAMPLES_MAX:
        top = TELEMETRY_DELAY_SAMPLES_MAX / min(tm.rate_hz, hi)
        bad = ("telemetry.delay_s", tm.delay_s, f"at most {TELEMETRY_DELAY_SAMPLES_MAX:g} samples in flight "
               f"(delay_s x rate_hz; the delay buffer holds them): delay_s <= {top:g} s")
    elif tm.enabled and sc.fdi.kind == "kalman" and tm.rate_hz < KALMAN_TELEMETRY_RATE_MIN_HZ:
        bad = ("telemetry.rate_hz", tm.rate_hz, f"fdi.kind = 'kalman' needs ESC telemetry of at least "
               f"{KALMAN_TELEMETRY_RATE_MIN_HZ:g} Hz: its telemetry-ratio test compares held samples with the live "
               "command, and samples further apart isolate healthy rotors in manoeuvres (measured in fault-free "
               "65-s flights of case1: 100 Hz 9 false alarms and a divergence, 150 Hz 8, 200 Hz none); raise "
               "rate_hz, or set telemetry.enabled = false (kalman works without telemetry)")
    if bad is not None:
        raise ConfigError(f"invalid {source}:\n  field '{bad[0]}' = {bad[1]!r}: {bad[2]}", field=bad[0], value=bad[1])


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    A relative vehicle path in the file is taken relative to the file's folder (then to the
    current folder, as before), so a scenario and its vehicle can be moved together.
    """
    p = Path(path)
    text = read_text_file(p, "scenario file", field="scenario")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"scenario file '{p}': not valid TOML: {exc}", field="scenario", value=str(p)) from None
    veh = data.get("vehicle")
    if isinstance(veh, str) and (veh.endswith(".toml") or "/" in veh) and not Path(veh).is_absolute():
        beside = p.parent / veh
        try:
            if beside.is_file() or not Path(veh).is_file():
                data["vehicle"] = str(beside.resolve())
        except OSError:
            pass
    return parse_scenario(data, source=f"scenario file '{p}'")


def vehicle_of(sc: Scenario) -> Vehicle:
    """The :class:`~octoftc.plant.vehicle.Vehicle` a scenario flies (loaded if named)."""
    from ..plant.vehicle import load_vehicle

    return load_vehicle(sc.vehicle)


def resolved_scenario(sc: Scenario) -> Scenario:
    """``sc`` with its vehicle embedded (its full contents instead of a name or path), so
    that it no longer depends on any file: what ``scenario.toml`` and ``sweep.json`` store."""
    if isinstance(sc.vehicle, Vehicle):
        return sc
    return sc.model_copy(update={"vehicle": vehicle_of(sc)})


def scenario_dict(sc: Scenario) -> dict:
    """The resolved scenario as plain data (TOML/JSON types; vehicle embedded, None omitted)."""
    import json

    return json.loads(resolved_scenario(sc).model_dump_json(exclude_none=True))


def scenario_digest(sc: Scenario) -> str:
    """SHA-256 (hex, 16 digits) of the resolved scenario, vehicle contents included."""
    import hashlib
    import json

    return hashlib.sha256(json.dumps(scenario_dict(sc), sort_keys=True).encode()).hexdigest()[:16]


def scenario_to_toml(sc: Scenario) -> str:
    """The fully resolved scenario as TOML, with the vehicle's contents as a ``[vehicle]``
    table: the file depends on nothing else, so it repeats the run from any folder."""
    return tomli_w.dumps(scenario_dict(sc))
