"""Scenario files: every field of a run, validated (pydantic, unknown keys rejected).

A scenario is read from TOML (:func:`load_scenario`) or taken from the built-ins
(:mod:`octoftc.scenarios.builtin`). :func:`scenario_to_toml` writes the fully resolved
scenario beside the results so that ``octoftc run that/scenario.toml`` repeats the run
bit for bit. The reference of every field is ``docs/scenarios.md``.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Literal

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, SerializeAsAny, ValidationError, field_validator, model_validator

from ..errors import ConfigError, config_error_from_pydantic
from .stage_config import StageConfig

Pos = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Unit = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]


class _Model(BaseModel):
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


class Wind(_Model):
    enabled: bool = True
    preset: str = "paper-indoor"
    altitude_m: Pos | None = None
    airspeed_mps: Pos | None = None


class Noise(_Model):
    enabled: bool = True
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
    z_des_m: Annotated[float, Field(allow_inf_nan=False)] = -10.0
    psi_d_deg: Annotated[float, Field(allow_inf_nan=False)] = 0.0
    climb_s: NonNeg = 10.0
    ramp_s: NonNeg = 2.0
    amplitude_m: NonNeg = 1.0


_MOVED = {"allocation": "allocation.kind", "weighting": "allocation.weighting",
          "redistribute": "allocation.redistribute", "mode_select": "modes.select",
          "two_rotor_axis": "modes.two_rotor_axis"}


def _stage_table(stage: str):
    def check(cls, v):
        from ..sim.registry import parse_stage

        if stage == "controller" and isinstance(v, dict):
            for old, new in _MOVED.items():
                if old in v:
                    raise ValueError(f"'controller.{old}' has moved to '{new}' (see docs/scenarios.md)")
            if isinstance(v.get("yaw"), dict) and "psi_d_deg" in v["yaw"]:
                raise ValueError("'controller.yaw.psi_d_deg' has moved to 'trajectory.psi_d_deg'")
        return parse_stage(stage, v)
    return check


class Limits(_Model):
    tilt_max_deg: Annotated[float, Field(gt=0.0, lt=90.0)] = 60.0
    position_error_max_m: Pos = 10.0
    rotor_speed_max_rpm: Pos | None = Field(None, description="None = the vehicle's limit")


def _default(stage: str):
    from ..sim.registry import parse_stage

    return parse_stage(stage, {})


class Scenario(_Model):
    name: str = "custom"
    description: str = ""
    vehicle: str = "storm8"
    geometry: Literal["ring", "printed"] = "ring"
    duration_s: Pos = 65.0
    dt_s: Annotated[float, Field(gt=0.0, le=0.05)] = 0.001
    seed: Annotated[int, Field(ge=0)] = 1
    log_every: Annotated[int, Field(ge=0)] = 1
    after_s: NonNeg | None = Field(None, description="metrics 'after the climb' start here; None = trajectory.climb_s")
    faults: Faults = Faults()
    fdi: SerializeAsAny[StageConfig] = Field(default_factory=lambda: _default("fdi"))
    modes: Modes = Modes()
    wind: Wind = Wind()
    noise: Noise = Noise()
    telemetry: Telemetry = Telemetry()
    trajectory: Trajectory = Trajectory()
    controller: SerializeAsAny[StageConfig] = Field(default_factory=lambda: _default("controller"))
    allocation: SerializeAsAny[StageConfig] = Field(default_factory=lambda: _default("allocation"))
    limits: Limits = Limits()

    _check_controller = field_validator("controller", mode="before")(classmethod(_stage_table("controller")))
    _check_fdi = field_validator("fdi", mode="before")(classmethod(_stage_table("fdi")))
    _check_allocation = field_validator("allocation", mode="before")(classmethod(_stage_table("allocation")))

    @model_validator(mode="after")
    def _steps(self):
        if self.duration_s < self.dt_s:
            raise ValueError(f"duration_s = {self.duration_s} is shorter than one step dt_s = {self.dt_s}")
        return self

    def with_(self, **changes) -> "Scenario":
        """A validated copy with top-level fields or dotted sub-fields changed, e.g.
        ``sc.with_(seed=3, **{"wind.enabled": False})``."""
        data = self.model_dump()
        for key, val in changes.items():
            parts = key.split(".")
            d = data
            for p in parts[:-1]:
                d = d[p]
            d[parts[-1]] = val
        return parse_scenario(data, source=f"scenario '{self.name}'")


def parse_scenario(data: dict, source: str = "scenario") -> Scenario:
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
    if sc.modes.select == "trim" and sc.fdi.kind != "oracle":
        raise ConfigError(f"invalid {source}:\n  field 'modes.select' = 'trim': the trim-aware mode is decided "
                          "before the flight and needs fdi.kind = 'oracle'", field="modes.select", value="trim")
    from ..environment.dryden import dryden_preset

    dryden_preset(sc.wind.preset, altitude_m=sc.wind.altitude_m, airspeed_mps=sc.wind.airspeed_mps)  # validates
    return sc


def load_scenario(path: str | Path) -> Scenario:
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"scenario file '{p}' does not exist", field="scenario", value=str(p))
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"scenario file '{p}': not valid TOML: {exc}") from None
    return parse_scenario(data, source=f"scenario file '{p}'")


def scenario_to_toml(sc: Scenario) -> str:
    data = sc.model_dump(exclude_none=True)
    return tomli_w.dumps(data)
