"""Vehicle description: frozen, validated parameter records with units.

A vehicle is loaded from a TOML preset (``presets/vehicles/<name>.toml``) or from a
user file by :func:`load_vehicle`. Every quantity carries its unit in its name
(``mass_kg``, ``arm_m``, ...). Validation is done by pydantic; an invalid value raises
:class:`octoftc.errors.ConfigError` naming the field, the value and the constraint.
"""

from __future__ import annotations

import math
import tomllib
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import ConfigDict, Field, Strict, ValidationError, ValidationInfo, field_validator
from pydantic.dataclasses import dataclass

from ..errors import ConfigError, config_error_from_pydantic, decode_text, read_text_file
from .motor_table import Motor

_CFG = ConfigDict(extra="forbid", strict=False)

# Strict: a boolean or a string is not a number, a float is not an integer; floats finite.
PositiveFloat = Annotated[float, Strict(), Field(gt=0.0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Strict(), Field(ge=0.0, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Strict(), Field(allow_inf_nan=False)]
StrictInt = Annotated[int, Strict()]
#: The largest rotor speed limit accepted anywhere (vehicle files, scenarios, ``--rotor-speed-max``,
#: the Gym ``omega_max_rpm``) [rpm]: far above any real rotor, and its square (the loop works in
#: rpm^2) stays far from overflow (1e154 rpm overflowed ``float ** 2``).
ROTOR_SPEED_LIMIT_RPM = 1e6
#: The smallest rotor speed limit accepted anywhere [rpm]: below it no rotor lifts anything, and
#: the square of a tiny limit underflows to 0 rpm^2 (1e-300 rpm was a "u_max must be > 0" error
#: naming no option).
ROTOR_SPEED_MIN_RPM = 1.0
RotorSpeedLimit = Annotated[float, Strict(), Field(ge=ROTOR_SPEED_MIN_RPM, le=ROTOR_SPEED_LIMIT_RPM,
                                                   allow_inf_nan=False)]

#: 1 rpm in rad/s.
RPM_TO_RADPS = 2.0 * math.pi / 60.0


@dataclass(config=_CFG, frozen=True)
class Vehicle:
    """Rigid-body multirotor with vertical, fixed-pitch rotors on a ring.

    Parameters
    ----------
    name : str
        Identifier.
    mass_kg : float
        Total mass m [kg] (Table 2).
    inertia_kgm2 : (Ixx, Iyy, Izz)
        Principal moments of inertia [kg m^2]; products of inertia are neglected (Sec. 2.1).
    rotor_inertia_kgm2 : float
        Rotor (propeller + motor bell) inertia J_r about its spin axis [kg m^2], used in
        the gyroscopic term of eq. (1)/(6) with the residual speed Omega_r in rad/s.
    thrust_coeff_N_per_rpm2 : float
        b: thrust of one rotor is b * Omega^2 with Omega in rpm [N/rpm^2] (Table 2).
    torque_coeff_Nm_per_rpm2 : float
        d: reaction torque of one rotor is d * Omega^2 [N m/rpm^2] (Table 2).
    arm_m : float
        Distance from the centre of gravity to each rotor axis [m] (Table 2, "l").
    azimuth_deg : tuple of float, length n
        Azimuth of rotor i measured from body x towards body y [deg] (erratum E3).
    spin : tuple of int (+1/-1), length n
        Sign of rotor i in the yaw row of B_Omega and in Omega_r, eq. (7), (8).
    rotor_speed_max_rpm : float or None
        Upper rotor speed limit [rpm]; None = unlimited as in the paper (D5).
    motor_time_constant_s : float
        First-order motor lag on the rotor speed [s]; 0 = instantaneous (the paper, D5).
    drag_translational_Nspm : (Dx, Dy, Dz)
        Translational drag on the air-relative body velocity [N s/m] (D1); 0 restores (6).
    drag_rotational_Nmsprad : (Dp, Dq, Dr)
        Rotational damping on the gust-relative body rates [N m s/rad] (D1, D2).
    gravity_mps2 : float
        Gravitational acceleration g [m/s^2] (Sec. 3.2.3: 9.807).
    motor : Motor or None
        The motor electrical model and ESC mode (``[motor]`` table, :mod:`octoftc.plant.motor`):
        ESC current telemetry and the open-loop ESC's speed rise on a propeller loss. None (the
        paper's vehicles) = no electrical model.
    """

    name: Annotated[str, Strict(), Field(min_length=1, max_length=100)]
    mass_kg: PositiveFloat
    inertia_kgm2: tuple[PositiveFloat, PositiveFloat, PositiveFloat]
    rotor_inertia_kgm2: NonNegFloat
    thrust_coeff_N_per_rpm2: PositiveFloat
    torque_coeff_Nm_per_rpm2: NonNegFloat
    arm_m: PositiveFloat
    azimuth_deg: tuple[FiniteFloat, ...]
    spin: tuple[StrictInt, ...]
    rotor_speed_max_rpm: RotorSpeedLimit | None = None
    motor_time_constant_s: NonNegFloat = 0.0
    drag_translational_Nspm: tuple[NonNegFloat, NonNegFloat, NonNegFloat] = (0.0, 0.0, 0.0)
    drag_rotational_Nmsprad: tuple[NonNegFloat, NonNegFloat, NonNegFloat] = (0.0, 0.0, 0.0)
    gravity_mps2: PositiveFloat = 9.807
    description: Annotated[str, Strict()] = ""
    motor: Motor | None = None

    @field_validator("azimuth_deg")
    @classmethod
    def _azimuths_finite(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if not 1 <= len(v) <= 16:
            raise ValueError(f"must list 1 to 16 rotors, got {len(v)}")
        if not all(math.isfinite(a) for a in v):
            raise ValueError("azimuths must be finite numbers")
        return v

    @field_validator("spin")
    @classmethod
    def _spin_signs(cls, v: tuple[int, ...], info: ValidationInfo) -> tuple[int, ...]:
        bad = [s for s in v if s not in (-1, 1)]
        if bad:
            raise ValueError(f"each spin must be +1 or -1, got {bad[0]!r}")
        az = info.data.get("azimuth_deg")
        if az is not None and len(v) != len(az):
            raise ValueError(f"spin has {len(v)} entries but azimuth_deg lists {len(az)} rotors: "
                             "they must have the same length")
        return v

    # ---- derived quantities (never stored twice) ----------------------------------
    @property
    def n_rotors(self) -> int:
        return len(self.azimuth_deg)

    @property
    def inertia_matrix(self) -> np.ndarray:
        """diag(Ixx, Iyy, Izz) [kg m^2]."""
        return np.diag(np.asarray(self.inertia_kgm2, dtype=float))

    @property
    def weight_N(self) -> float:
        return self.mass_kg * self.gravity_mps2

    @property
    def rotor_speed_sq_max(self) -> float:
        """Omega_max^2 [rpm^2]; +inf when unlimited."""
        if self.rotor_speed_max_rpm is None:
            return math.inf
        return float(self.rotor_speed_max_rpm) ** 2

    @property
    def hover_speed_rpm(self) -> float:
        """Speed at which n identical rotors carry the weight [rpm]."""
        return math.sqrt(self.weight_N / (self.n_rotors * self.thrust_coeff_N_per_rpm2))

    def replace(self, **changes) -> "Vehicle":
        """A validated copy with some fields changed."""
        data = {k: getattr(self, k) for k in self.__dataclass_fields__}
        data.update(changes)
        return make_vehicle(data, source=f"vehicle '{self.name}'")


def make_vehicle(data: dict, source: str = "vehicle") -> Vehicle:
    """Validate a mapping and return a :class:`Vehicle` (ConfigError on bad input)."""
    if not isinstance(data, dict):
        raise ConfigError(f"invalid {source}: expected a table of vehicle fields, got {type(data).__name__} "
                          f"{data!r:.60}", field="vehicle", value=data)
    try:
        return Vehicle(**data)
    except ValidationError as exc:
        raise config_error_from_pydantic(source, exc) from None
    except TypeError as exc:  # unknown keyword
        raise ConfigError(f"invalid {source}: {exc}") from None


def vehicle_presets() -> list[str]:
    """Names of the shipped vehicle presets."""
    root = resources.files("octoftc") / "presets" / "vehicles"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def _expand(data: dict) -> dict:
    """Allow ``[geometry]`` ring shorthand in TOML: first azimuth, step, count, spin pattern."""
    data = dict(data)
    ring = data.pop("ring", None)
    if ring is not None:
        if not isinstance(ring, dict):
            raise ConfigError(f"field 'ring' = {ring!r}: must be a table", field="ring", value=ring)
        unknown = set(ring) - {"count", "first_azimuth_deg", "step_deg", "first_spin"}
        if unknown:
            k = sorted(unknown)[0]
            raise ConfigError(f"field 'ring.{k}': unknown key (allowed: count, first_azimuth_deg, step_deg, "
                              "first_spin)",
                              field=f"ring.{k}")
        def num(key, conv, default=None):
            if key not in ring and default is None:
                raise ConfigError(f"field 'ring.{key}' is missing (required: count, first_azimuth_deg, step_deg)",
                                  field=f"ring.{key}")
            val = ring.get(key, default)
            if conv is int:  # a count or a sign: an integer, not 8.7, not true
                if isinstance(val, bool) or not isinstance(val, int):
                    raise ConfigError(f"field 'ring.{key}' = {val!r}: must be an integer", field=f"ring.{key}",
                                      value=val)
                return val
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
                raise ConfigError(f"field 'ring.{key}' = {val!r}: must be a finite number", field=f"ring.{key}",
                                  value=val)
            return float(val)

        n = num("count", int)
        if not 1 <= n <= 16:
            raise ConfigError(f"field 'ring.count' = {n!r}: must be from 1 to 16 rotors", field="ring.count", value=n)
        a0 = num("first_azimuth_deg", float)
        step = num("step_deg", float)
        s0 = num("first_spin", int, 1)
        data.setdefault("azimuth_deg", tuple(a0 + step * i for i in range(n)))
        data.setdefault("spin", tuple(s0 * (-1) ** i for i in range(n)))
    return data


def load_vehicle(name_or_path: "str | Path | Vehicle | dict") -> Vehicle:
    """Load a vehicle preset by name or a TOML file (cached; a file is re-read when it changes).

    A :class:`Vehicle` is returned as is, a mapping is validated (the contents of a vehicle
    file, as embedded in a written ``scenario.toml``). See :func:`_load_vehicle` for the rules.
    """
    if isinstance(name_or_path, Vehicle):
        return name_or_path
    if isinstance(name_or_path, dict):
        return make_vehicle(_expand(name_or_path), source="vehicle table")
    if not isinstance(name_or_path, (str, Path)):
        raise ConfigError(f"vehicle = {name_or_path!r:.60}: give a preset name ({', '.join(vehicle_presets())}), "
                          "the path of a vehicle .toml file, a mapping of its fields or a Vehicle",
                          field="vehicle", value=name_or_path)
    if not str(name_or_path) or "\0" in str(name_or_path):
        raise ConfigError(f"vehicle = {str(name_or_path)!r}: give a preset name or the path of a .toml file",
                          field="vehicle", value=str(name_or_path))
    p = Path(str(name_or_path))
    try:
        stamp = p.stat().st_mtime_ns if p.is_file() else None
    except OSError:
        stamp = None
    return _load_vehicle_cached(str(name_or_path), stamp)


@lru_cache(maxsize=128)
def _load_vehicle_cached(name_or_path: str, stamp) -> Vehicle:
    return _load_vehicle(name_or_path)


def _load_vehicle(name_or_path: str | Path) -> Vehicle:
    """Load a vehicle preset by name (``"storm8"``, ``"quad-x"``, ``"hexa"``) or a TOML file.

    Raises
    ------
    ConfigError
        Unknown preset, unreadable file or an invalid value (the message names the field).
    """
    p = Path(str(name_or_path))
    try:
        is_file = p.is_file()  # a folder named like a preset (an output folder "hexa-real") is not a vehicle file
    except OSError:  # e.g. a name longer than the file system allows
        is_file = False
    if p.suffix == ".toml" or is_file or "/" in str(name_or_path):
        text = read_text_file(p, "vehicle file", field="vehicle")
        source = f"vehicle file '{p}'"
    else:
        names = vehicle_presets()
        if str(name_or_path) not in names:
            raise ConfigError(
                f"unknown vehicle preset {str(name_or_path)!r}; allowed: {', '.join(names)} "
                "or a path to a .toml file",
                field="vehicle",
                value=str(name_or_path),
            )
        raw = (resources.files("octoftc") / "presets" / "vehicles" / f"{name_or_path}.toml").read_bytes()
        text = decode_text(raw, f"vehicle preset '{name_or_path}'", field="vehicle")
        source = f"vehicle preset '{name_or_path}'"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}", field="vehicle", value=str(name_or_path)) from None
    return make_vehicle(_expand(data), source=source)


def as_vehicle(vehicle, argument: str = "vehicle") -> Vehicle:
    """``vehicle`` as a :class:`Vehicle`: a Vehicle is returned as is; a preset name, a path
    or a mapping is loaded (:func:`load_vehicle`); anything else raises ConfigError.

    For functions of the public API that take a Vehicle, so that ``f("storm8")`` works (or
    fails with a ConfigError naming ``argument``) instead of an AttributeError."""
    if isinstance(vehicle, Vehicle):
        return vehicle
    try:
        return load_vehicle(vehicle)
    except ConfigError as exc:
        raise ConfigError(f"argument '{argument}': {exc}", field=argument, value=vehicle) from None
