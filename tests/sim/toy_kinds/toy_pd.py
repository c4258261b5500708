"""Controller kind ``toy-pd``: a throwaway PD hover controller, registered only by tests/sim/test_throwaway_kind.py.

Position PD with the reference's acceleration fed forward (NED), small-angle attitude demand from
the horizontal acceleration, collective thrust for the vertical one, attitude PD on the body rates
with the body's gyroscopic terms cancelled, and a yaw PD::

    a = a_d + k_p (p_d - p) + k_d (v_d - v)                   (per axis: xy gains, z gains)
    theta_d = -(cos psi a_x + sin psi a_y) / g,  phi_d = (-sin psi a_x + cos psi a_y) / g  (each within tilt_max)
    F_z = -m (g - a_z) / (cos phi cos theta)
    L = Ixx (k_att (phi_d - phi) - d_att p) - (Iyy - Izz) q r    (M likewise; N: k_yaw, d_yaw on psi_d, psi-dot_d)

Nothing of it is per fault set: it flies whatever the allocator makes of its wrench.
"""

from __future__ import annotations

import math
from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field

from octoftc._numba import inline_kernel
from octoftc.scenarios.stage_config import Pos, StageConfig

#: Hook: out.diag[0:2] = attitude errors (phi_d - phi, theta_d - theta), out.diag[2:5] = p_d - p.
DIAG_NAMES = (("attitude error", "rad"), ("per-axis position error", "m"))


class Config(StageConfig):
    """``[controller] kind = "toy-pd"``: PD position and attitude loops (a test's throwaway kind)."""

    kind: Literal["toy-pd"] = "toy-pd"
    kp_xy: Pos = Field(2.0, description="horizontal position gain [1/s^2]")
    kd_xy: Pos = Field(2.6, description="horizontal velocity gain [1/s]")
    kp_z: Pos = Field(4.0, description="vertical position gain [1/s^2]")
    kd_z: Pos = Field(4.0, description="vertical velocity gain [1/s]")
    k_att: Pos = Field(100.0, description="roll/pitch angle gain [1/s^2]")
    d_att: Pos = Field(20.0, description="roll/pitch rate gain [1/s]")
    k_yaw: Pos = Field(16.0, description="yaw angle gain [1/s^2]")
    d_yaw: Pos = Field(8.0, description="yaw rate gain [1/s]")
    tilt_max_deg: Pos = Field(30.0, lt=90.0, description="largest roll or pitch demand [deg]")


class Params(NamedTuple):
    gains: np.ndarray  # (8,) kp_xy, kd_xy, kp_z, kd_z, k_att, d_att, k_yaw, d_yaw
    mass: float  # kg
    g: float  # m/s^2
    Ixx: float  # kg m^2
    Iyy: float
    Izz: float
    tilt_max: float  # rad


class State(NamedTuple):
    v: np.ndarray  # (3,) scratch: NED velocity [m/s]


def build(config: Config, vehicle, dt, B) -> Params:
    from octoftc.errors import ConfigError

    if config.d_att * dt > 1.0:
        raise ConfigError(f"field 'controller.d_att' = {config.d_att!r}: must be <= 1/dt = {1.0 / dt:g} 1/s",
                          field="controller.d_att", value=config.d_att)
    c = config
    gains = np.array([c.kp_xy, c.kd_xy, c.kp_z, c.kd_z, c.k_att, c.d_att, c.k_yaw, c.d_yaw], dtype=float)
    Ixx, Iyy, Izz = (float(v) for v in vehicle.inertia_kgm2)
    return Params(gains, float(vehicle.mass_kg), float(vehicle.gravity_mps2), Ixx, Iyy, Izz,
                  math.radians(c.tilt_max_deg))


def init_state(params: Params) -> State:
    return State(np.zeros(3))


@inline_kernel
def step(params, state, t, dt, meas, ref, report, out):
    """Wrench from the PD loops (module docstring); diag = attitude and position errors."""
    x = meas.x
    k = params.gains
    g = params.g
    phi = x[0]
    th = x[1]
    psi = x[2]
    cf = math.cos(phi)  # one name per line: the loop's pitfall with tuple assignments (docs/architecture.md)
    sf = math.sin(phi)
    ct = math.cos(th)
    st = math.sin(th)
    cp = math.cos(psi)
    sp = math.sin(psi)
    u = x[3]
    v = x[4]
    w = x[5]
    vel = state.v  # NED velocity = R(phi, theta, psi) (U, V, W)
    vel[0] = ct * cp * u + (sf * st * cp - cf * sp) * v + (cf * st * cp + sf * sp) * w
    vel[1] = ct * sp * u + (sf * st * sp + cf * cp) * v + (cf * st * sp - sf * cp) * w
    vel[2] = -st * u + sf * ct * v + cf * ct * w
    ex = ref[0] - x[9]
    ey = ref[1] - x[10]
    ez = ref[2] - x[11]
    ax = ref[6] + k[0] * ex + k[1] * (ref[3] - vel[0])
    ay = ref[7] + k[0] * ey + k[1] * (ref[4] - vel[1])
    az = ref[8] + k[2] * ez + k[3] * (ref[5] - vel[2])
    tm = params.tilt_max
    th_d = min(tm, max(-tm, -(cp * ax + sp * ay) / g))
    phi_d = min(tm, max(-tm, (-sp * ax + cp * ay) / g))
    thrust = params.mass * (g - az) / max(0.1, cf * ct)
    p = x[6]
    q = x[7]
    r = x[8]
    e_psi = (ref[9] - psi + math.pi) % (2.0 * math.pi) - math.pi
    wr = out.wrench
    wr[0] = -max(0.0, thrust)
    wr[1] = params.Ixx * (k[4] * (phi_d - phi) - k[5] * p) - (params.Iyy - params.Izz) * q * r
    wr[2] = params.Iyy * (k[4] * (th_d - th) - k[5] * q) - (params.Izz - params.Ixx) * p * r
    wr[3] = params.Izz * (k[6] * e_psi + k[7] * (ref[10] - r)) - (params.Ixx - params.Iyy) * p * q
    for i in range(4):
        out.priority[i] = 1.0
    out.zeta[0] = 0.0
    out.zeta[1] = 0.0
    out.att_d[0] = phi_d
    out.att_d[1] = th_d
    out.att_d[2] = ref[9]
    out.diag[0] = phi_d - phi
    out.diag[1] = th_d - th
    out.diag[2] = ex
    out.diag[3] = ey
    out.diag[4] = ez


def _loop(kp: float, kd: float) -> dict:
    """A loop s^2 + kd s + kp: its gains, natural frequency, damping ratio and poles."""
    poles = np.roots([1.0, kd, kp])
    return {"kp": kp, "kd": kd, "natural_frequency_radps": math.sqrt(kp), "damping_ratio": kd / (2.0 * math.sqrt(kp)),
            "poles": [[float(z.real), float(z.imag)] for z in sorted(poles, key=lambda z: z.imag)]}


def design_report(config: Config) -> dict:
    """Hook of ``octoftc design``: each PD loop's gains and closed-loop poles (small angles)."""
    c = config
    return {"kind": c.kind, "loops": {"xy": _loop(c.kp_xy, c.kd_xy), "z": _loop(c.kp_z, c.kd_z),
                                      "attitude": _loop(c.k_att, c.d_att), "yaw": _loop(c.k_yaw, c.d_yaw)},
            "tilt_max_deg": c.tilt_max_deg}


def design_text(config: Config) -> str:
    rep = design_report(config)
    lines = [f"toy-pd design (tilt at most {rep['tilt_max_deg']:g} deg):"]
    for name, lp in rep["loops"].items():
        poles = ", ".join(f"{re:.3g}{im:+.3g}j" for re, im in lp["poles"])
        lines.append(f"  {name:8s} kp = {lp['kp']:g}, kd = {lp['kd']:g}: wn = {lp['natural_frequency_radps']:.3g} "
                     f"rad/s, zeta = {lp['damping_ratio']:.3g}, poles {poles}")
    return "\n".join(lines)
