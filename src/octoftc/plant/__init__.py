"""The plant: vehicle parameters, rotor geometry -> effectiveness, rigid-body dynamics.

The names below are imported on first use (module ``__getattr__``), so that importing
:mod:`octoftc.plant.vehicle` (the vehicle records, which the scenario files and the CLI's
light commands need) does not compile or load the Numba kernels of :mod:`.dynamics`.
"""

from __future__ import annotations

_LAZY = {
    "STATE_NAMES": "dynamics", "STATE_UNITS": "dynamics", "plant_params": "dynamics", "rk4_step": "dynamics",
    "state_derivative": "dynamics",
    "effectiveness_matrix": "geometry", "hover_trim": "geometry",
    "Vehicle": "vehicle", "load_vehicle": "vehicle", "vehicle_presets": "vehicle",
}

__all__ = ["Vehicle", "load_vehicle", "vehicle_presets", "effectiveness_matrix", "hover_trim",
           "state_derivative", "plant_params", "rk4_step", "STATE_NAMES", "STATE_UNITS"]


def __getattr__(name: str):
    where = _LAZY.get(name)
    if where == "dynamics":
        from . import dynamics as module
    elif where == "geometry":
        from . import geometry as module
    elif where == "vehicle":
        from . import vehicle as module
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(module, name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
