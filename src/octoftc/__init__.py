"""octoftc: fault-tolerant sliding-mode flight control of multirotor UAVs.

The stable public API (docs/api.md) is what this package exports at the top level::

    import octoftc
    sc = octoftc.load_scenario("case3")            # a built-in name, a .toml file or a dict
    res = octoftc.simulate(sc)                      # fly it to the end: res.metrics, res.log
    sim = octoftc.Simulator(sc)                     # or step it yourself
    sim.advance(1000)

    veh = octoftc.load_vehicle("storm8")            # the plant, for your own controller
    B = octoftc.effectiveness_matrix(veh)           # 4 x n, eq. (7)
    xdot = octoftc.state_derivative(x, u, veh)      # eq. (6), 12-vector

Every name is imported on first use (module ``__getattr__``): ``import octoftc`` loads
neither Numba nor the closed loop, so the command line's light commands start fast.
"""

from ._version import __version__
from .errors import ConfigError, DivergenceError, OctoftcError, ShapeError

#: name -> the module that defines it (imported on first access).
_LAZY = {
    "Simulator": "api", "BatchSimulator": "api", "simulate": "api", "load_scenario": "api", "Scenario": "api",
    "SimResult": "api",
    "load_vehicle": "plant", "effectiveness_matrix": "plant", "state_derivative": "plant", "hover_trim": "plant",
    "Vehicle": "plant", "vehicle_presets": "plant", "STATE_NAMES": "plant", "STATE_UNITS": "plant",
}

__all__ = ["Simulator", "BatchSimulator", "simulate", "load_scenario", "Scenario", "SimResult",
           "load_vehicle", "effectiveness_matrix", "state_derivative", "hover_trim", "Vehicle",
           "vehicle_presets", "STATE_NAMES", "STATE_UNITS", "ConfigError", "ShapeError", "DivergenceError",
           "OctoftcError", "__version__"]


def __getattr__(name: str):
    where = _LAZY.get(name)
    if where == "api":
        from . import api as module
    elif where == "plant":
        from . import plant as module
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(module, name)
    globals()[name] = value  # later accesses are plain attribute reads
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
