"""Scenario files: every field of a run, validated (pydantic, unknown keys rejected).

A scenario is read from TOML (:func:`load_scenario`) or taken from the built-ins
(:mod:`octoftc.scenarios.builtin`). :func:`scenario_to_toml` writes the fully resolved
scenario beside the results so that ``octoftc run that/scenario.toml`` repeats the run
bit for bit. The reference of every field is ``docs/scenarios.md``.
"""

from __future__ import annotations

import math
import re
import tomllib
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import tomli_w
from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, Strict, ValidationError, ValidationInfo,
                      field_validator, model_validator)

from ..errors import ConfigError, config_error_from_pydantic, read_text_file
from ..plant.vehicle import Vehicle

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


_UNIONS = (Union, types.UnionType)


def _admits(ann, typ) -> bool:
    """Whether the annotation ``ann`` accepts a value of python type ``typ`` (bool or str) as such."""
    if ann is Any or ann is typ:
        return True
    origin = typing.get_origin(ann)
    if origin is Annotated:
        return _admits(typing.get_args(ann)[0], typ)
    if origin is Literal:
        return any(isinstance(a, typ) for a in typing.get_args(ann))
    if origin in _UNIONS:
        return any(_admits(a, typ) for a in typing.get_args(ann))
    return False


def _is_number_type(ann) -> bool:
    origin = typing.get_origin(ann)
    if origin is Annotated:
        return _is_number_type(typing.get_args(ann)[0])
    if origin in _UNIONS:
        return any(_is_number_type(a) for a in typing.get_args(ann) if a is not type(None))
    return ann in (int, float)


def _non_finite(v) -> bool:
    if isinstance(v, float):
        return not math.isfinite(v)
    if isinstance(v, (list, tuple)):
        return any(_non_finite(e) for e in v)
    return False


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    # Safety net for every field, including those added later with plain ``float``/``int``:
    # no boolean where a number is expected, no string for a number, no NaN or infinity.
    @field_validator("*", mode="before")
    @classmethod
    def _no_bool_or_str_for_number(cls, v, info: ValidationInfo):
        ann = cls.model_fields[info.field_name].annotation
        if _is_number_type(ann):
            if isinstance(v, bool) and not _admits(ann, bool):
                raise ValueError("must be a number, not a boolean")
            if isinstance(v, str) and not _admits(ann, str):
                raise ValueError("must be a number, not a string")
        return v

    @field_validator("*", mode="after")
    @classmethod
    def _finite(cls, v, info: ValidationInfo):
        if _non_finite(v):
            raise ValueError("must be finite (NaN and infinity are not allowed)")
        return v


class Faults(_Model):
    """True rotor effectiveness (D7): all ones before ``onset_s``, ``effectiveness`` after."""

    effectiveness: list[Unit] | None = Field(None, description="w_i in [0, 1], one per rotor; None = all healthy")
    onset_s: NonNeg = Field(0.0, description="time the fault starts [s]; 0 = from the start (the paper)")


class FDI(_Model):
    """What the fault detection reports to the allocator (D7). Ideal by default."""

    delay_s: NonNeg = Field(0.0, description="the report follows the true fault after this delay [s]")
    reported_effectiveness: list[Unit] | None = Field(
        None, description="effectiveness FDI reports after detection; None = the true value")


class Wind(_Model):
    enabled: Bool = True
    preset: str = "paper-indoor"
    altitude_m: Pos | None = None
    airspeed_mps: Pos | None = None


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
    omega_radps: Pos = 0.1
    z_des_m: Float = -10.0
    climb_s: NonNeg = 10.0
    ramp_s: NonNeg = 2.0
    amplitude_m: NonNeg = 1.0


#: Range of the LQR weights: the design (Riccati equation) has no finite solution far beyond it.
Q_MIN, Q_MAX = 1e-12, 1e12
QWeight = Annotated[float, Strict(), Field(ge=Q_MIN, le=Q_MAX, allow_inf_nan=False)]


class LoopGains(_Model):
    Q: list[QWeight]
    Phi: Float = Field(..., lt=0.0, description="Phi = value * I (must be negative: stable)")
    rho: NonNeg
    delta: Pos


class YawGains(_Model):
    Kp: NonNeg = 4.0
    Kd: NonNeg = 4.0
    Ki: NonNeg = 0.1
    psi_d_deg: Float = 0.0


_TABLE3_INNER = {"Q": [0.6, 0.6, 40, 40, 1, 1], "Phi": -20.0, "rho": 100.0, "delta": 0.01}
_TABLE3_OUTER = {"Q": [1e-4, 1e-4, 1e-4, 1, 1, 1, 1, 1, 1], "Phi": -2.0, "rho": 0.1, "delta": 0.1}


class Controller(_Model):
    """Switches between the defaults and the paper option (docs/controller.md)."""

    @model_validator(mode="before")
    @classmethod
    def _fill_gains(cls, data):
        # a partial [controller.inner] / [controller.outer] table keeps Table 3 for the rest
        if isinstance(data, dict):
            data = dict(data)
            for key, base in (("inner", _TABLE3_INNER), ("outer", _TABLE3_OUTER)):
                if isinstance(data.get(key), dict):
                    data[key] = {**base, **data[key]}
        return data

    inner_form: Literal["tracking", "literal"] = "tracking"
    outer_form: Literal["full-reference", "position", "literal"] = "full-reference"
    allocation: Literal["joint", "blocks"] = "joint"
    weighting: Literal["exact", "printed"] = "exact"
    two_rotor_axis: Literal["pair", "roll"] = "pair"
    mode_select: Literal["rank", "trim"] = Field(
        "rank", description="D8: mode from the rank of the healthy columns; 'trim' also gives up yaw when "
                            "a level hover exists only with yaw free")
    redistribute: Bool = Field(True, description="re-allocate when a rotor command falls below zero (E3, Case 4)")
    inner: LoopGains = LoopGains(**_TABLE3_INNER)
    outer: LoopGains = LoopGains(**_TABLE3_OUTER)
    yaw: YawGains = YawGains()

    @model_validator(mode="after")
    def _q_lengths(self):
        if len(self.inner.Q) != 6:
            raise ValueError(f"controller.inner.Q must have 6 entries, got {len(self.inner.Q)}")
        if len(self.outer.Q) != 9:
            raise ValueError(f"controller.outer.Q must have 9 entries, got {len(self.outer.Q)}")
        return self


class Limits(_Model):
    tilt_max_deg: Annotated[float, Strict(), Field(gt=0.0, lt=90.0, allow_inf_nan=False)] = 60.0
    position_error_max_m: Pos = 10.0
    rotor_speed_max_rpm: Pos | None = Field(None, description="None = the vehicle's limit")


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
    fdi: FDI = FDI()
    wind: Wind = Wind()
    noise: Noise = Noise()
    trajectory: Trajectory = Trajectory()
    controller: Controller = Controller()
    limits: Limits = Limits()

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
                     ("fdi.reported_effectiveness", sc.fdi.reported_effectiveness)):
        if w is not None and len(w) != n:
            raise ConfigError(
                f"invalid {source}:\n  field '{field}' = {w!r}: must have {n} entries "
                f"(one per rotor of '{veh.name}'), got {len(w)}", field=field, value=w)
    from ..environment.dryden import dryden_preset

    dryden_preset(sc.wind.preset, altitude_m=sc.wind.altitude_m, airspeed_mps=sc.wind.airspeed_mps)  # validates
    return sc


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
