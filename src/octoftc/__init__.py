"""octoftc: fault-tolerant sliding-mode flight control of multirotor UAVs.

Public API for users who bring their own controller::

    import octoftc
    veh = octoftc.load_vehicle("storm8")
    B = octoftc.effectiveness_matrix(veh)          # 4 x n, eq. (7)
    xdot = octoftc.state_derivative(x, u, veh)      # eq. (6), 12-vector
"""

from ._version import __version__
from .errors import ConfigError, DivergenceError, OctoftcError, ShapeError
from .plant import (STATE_NAMES, STATE_UNITS, Vehicle, effectiveness_matrix, hover_trim, load_vehicle,
                    state_derivative, vehicle_presets)

__all__ = ["load_vehicle", "effectiveness_matrix", "state_derivative", "hover_trim", "Vehicle",
           "vehicle_presets", "STATE_NAMES", "STATE_UNITS", "ConfigError", "ShapeError", "DivergenceError",
           "OctoftcError", "__version__"]
