"""Controller kind ``rates``: the low-level stage behind the environments' ``action_mode="rates"``.

An agent commands the collective thrust T [N] and the body rates (p_d, q_d, r_d) [rad/s];
this stage turns them into the demanded wrench every physics step (1 kHz) and the loop's
allocator (``allocation.kind = "joint"``, the weighted pseudo-inverse of
:mod:`octoftc.allocation.matrices` over the reported healthy rotors) into rotor commands.

The rate loop is a proportional law with the gyroscopic terms of the body equations
(eq. 2 of the paper, :func:`octoftc.plant.dynamics.state_derivative_kernel`) cancelled, so
that each axis follows p-dot = k_p (p_d - p)::

    F_z = -T
    L = Ixx k_p (p_d - p) - (Iyy - Izz) q r
    M = Iyy k_q (q_d - q) - (Izz - Ixx) p r
    N = Izz k_r (r_d - r) - (Ixx - Iyy) p q

(the rotor gyroscopic term J_r Omega_r is left to the feedback). The set point lives in the
State (``setpoint`` (4,) = T [N], p_d, q_d, r_d [rad/s]); the environment writes it before
each ``advance``. Contract: :mod:`octoftc.sim.contracts` (controller step).
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field

from .._numba import inline_kernel
from ..scenarios.stage_config import StageConfig


#: out.diag[0:2] = (p, q) errors, out.diag[2] = r error (their maxima: inner_s_max, outer_s_max).
DIAG_NAMES = (("roll/pitch rate error", "rad/s"), ("yaw-rate error", "rad/s"))

#: For the shared conformance suite: this kind holds set points given from outside (the
#: Gymnasium env writes them into its State), not a position, so "hover holds" does not apply.
CONFORMANCE_HOVER = False


class Config(StageConfig):
    """``[controller] kind = "rates"``: thrust and body-rate set points from outside (the Gym env)."""

    kind: Literal["rates"] = "rates"
    k_rate: list[float] = Field([25.0, 25.0, 10.0], min_length=3, max_length=3,
                                description="rate-loop bandwidths (k_p, k_q, k_r) [1/s], each > 0")


class Params(NamedTuple):
    k: np.ndarray  # (3,) [1/s]
    Ixx: float  # kg m^2
    Iyy: float
    Izz: float
    hover_thrust_N: float


class State(NamedTuple):
    setpoint: np.ndarray  # (4,) T [N], p_d, q_d, r_d [rad/s]


def build(config: Config, vehicle, dt, B) -> Params:
    from ..errors import ConfigError

    k = np.asarray(config.k_rate, dtype=float)
    if np.any(k <= 0) or np.any(k * dt > 1.0):
        raise ConfigError(f"field 'controller.k_rate' = {config.k_rate!r}: each must be > 0 and <= 1/dt = "
                          f"{1.0 / dt:g} 1/s", field="controller.k_rate", value=config.k_rate)
    Ixx, Iyy, Izz = (float(v) for v in vehicle.inertia_kgm2)
    return Params(k=k, Ixx=Ixx, Iyy=Iyy, Izz=Izz, hover_thrust_N=float(vehicle.weight_N))


def init_state(params: Params) -> State:
    return State(np.array([params.hover_thrust_N, 0.0, 0.0, 0.0]))


@inline_kernel
def step(params, state, t, dt, meas, ref, report, out):
    """Wrench from the thrust and rate set point (module docstring); diag = rate errors."""
    x = meas.x
    p = x[6]
    q = x[7]
    r = x[8]
    sp = state.setpoint
    k = params.k
    ep = sp[1] - p
    eq = sp[2] - q
    er = sp[3] - r
    w = out.wrench
    w[0] = -sp[0]
    w[1] = params.Ixx * k[0] * ep - (params.Iyy - params.Izz) * q * r
    w[2] = params.Iyy * k[1] * eq - (params.Izz - params.Ixx) * p * r
    w[3] = params.Izz * k[2] * er - (params.Ixx - params.Iyy) * p * q
    for i in range(4):
        out.priority[i] = 1.0
    out.zeta[0] = 0.0
    out.zeta[1] = 0.0
    out.att_d[0] = x[0]
    out.att_d[1] = x[1]
    out.att_d[2] = x[2]
    out.diag[0] = ep
    out.diag[1] = eq
    out.diag[2] = er
    out.diag[3] = 0.0
    out.diag[4] = 0.0
