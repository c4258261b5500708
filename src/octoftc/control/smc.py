"""Controller kind ``smc`` (the default): the paper's sliding-mode inner and outer loops and
yaw PID as one controller stage (contract: :mod:`octoftc.sim.contracts`).

Outer loop (73)-(95) -> thrust and attitude demand (flatness map, E8); inner loop (17)-(48)
-> virtual control v_hat; yaw PID (101)-(102) in full mode only (Table 1). The stage's
output is the wrench (F_z, Ixx (v1 - zeta1), Iyy (v2 - zeta2), N) with zeta = (c1 q r, c2 p r)
(eq. 10, feedback linearisation E5), so that any allocator can map it; the paper's "blocks"
allocator reads zeta separately. Gains: Table 3, designed by :mod:`octoftc.control.design`.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field, model_validator

from .._numba import inline_kernel
from ..allocation.modes import MODE_FULL, MODE_ROLL_ONLY
from ..plant.dynamics import dcm_body_from_earth
from ..scenarios.stage_config import StageConfig
from .design import TABLE3, LoopDesign, design_loop
from .inner import INNER_FORMS, inner_integrator_rate, inner_law
from .outer import OUTER_FORMS, flatness_map, outer_law, outer_switching_function
from .yaw import yaw_error, yaw_law
from pydantic import ConfigDict, Strict
from typing import Annotated

from ..scenarios.stage_config import Float, NonNeg, Pos, StrictModel

#: out.diag[0:2] and [2:5] (their maxima: the metrics inner_s_max, outer_s_max): (name, unit).
DIAG_NAMES = (("inner s", "rad/s"), ("outer s", "m/s"))

#: Range of the LQR weights: the design (Riccati equation) has no finite solution far beyond it.
Q_MIN, Q_MAX = 1e-12, 1e12
QWeight = Annotated[float, Strict(), Field(ge=Q_MIN, le=Q_MAX, allow_inf_nan=False)]


class LoopGains(StrictModel):
    """Q (diagonal), Phi = value * I (negative), rho, delta of one loop (Table 3)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    Q: list[QWeight]
    Phi: Float = Field(..., lt=0.0, description="Phi = value * I (must be negative: stable)")
    rho: NonNeg
    delta: Pos


class YawGains(StrictModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    Kp: NonNeg = 4.0
    Kd: NonNeg = 4.0
    Ki: NonNeg = 0.1


def _table3(loop: str) -> dict:
    t = TABLE3[loop]
    return {"Q": list(t["Q_diag"]), "Phi": t["Phi"], "rho": t["rho"], "delta": t["delta"]}


class Config(StageConfig):
    """``[controller] kind = "smc"``: the forms of E7 and the gains of Table 3 (docs/controller.md)."""

    kind: Literal["smc"] = "smc"
    inner_form: Literal["tracking", "literal"] = "tracking"
    outer_form: Literal["full-reference", "position", "literal"] = "full-reference"
    inner: LoopGains = LoopGains(**_table3("inner"))
    outer: LoopGains = LoopGains(**_table3("outer"))
    yaw: YawGains = YawGains()

    @model_validator(mode="before")
    @classmethod
    def _fill_gains(cls, data):
        # a partial [controller.inner] / [controller.outer] table keeps Table 3 for the rest
        if isinstance(data, dict):
            data = dict(data)
            for key in ("inner", "outer"):
                if isinstance(data.get(key), dict):
                    data[key] = {**_table3(key), **data[key]}
        return data

    @model_validator(mode="after")
    def _q_lengths(self):
        if len(self.inner.Q) != 6:
            raise ValueError(f"controller.inner.Q must have 6 entries, got {len(self.inner.Q)}")
        if len(self.outer.Q) != 9:
            raise ValueError(f"controller.outer.Q must have 9 entries, got {len(self.outer.Q)}")
        return self


class Designs(NamedTuple):
    inner: LoopDesign
    outer: LoopDesign


def designs(config: Config) -> Designs:
    """The two loop designs of an ``smc`` table (Table 3 by default); cached per set of gains."""
    ci, co = config.inner, config.outer
    return _designs(tuple(ci.Q), ci.Phi, ci.rho, ci.delta, tuple(co.Q), co.Phi, co.rho, co.delta)


def design_report(config: Config) -> dict:
    """Hook (``octoftc design --json``, details.json): the two loop designs as JSON-able dicts."""
    d = designs(config)
    data = {"inner": d.inner.to_dict(), "outer": d.outer.to_dict()}
    data["inner"]["name"] = "inner (M, P2, Phi)"
    data["outer"]["name"] = "outer (M_a, Phi_a; no P, E9)"
    return data


def design_text(config: Config) -> str:
    """Hook (``octoftc design``): M, P2, Phi and the eigenvalues of A11_hat of both loops, for a reader."""
    d = designs(config)
    lines = []
    with np.printoptions(precision=4, suppress=True, linewidth=120, sign=" "):
        for key, lp in (("inner", d.inner), ("outer", d.outer)):
            lines.append(f"== {key} loop: Q = diag({', '.join(f'{q:g}' for q in np.diag(lp.Q))})")
            lines.append(f"M{'_a' if key == 'outer' else ''} =\n{lp.M + 0.0}")
            lines.append(f"Phi{'_a' if key == 'outer' else ''} =\n{lp.Phi + 0.0}")
            if key == "inner":
                lines.append(f"P2 (P2 Phi + Phi^T P2 = -I) =\n{lp.P2}")
            lines.append(f"eig(A11_hat) = {np.sort(lp.poles.real)} rad/s")
            lines.append(f"rho = {lp.rho:g}, delta = {lp.delta:g}")
    return "\n".join(lines)


@lru_cache(maxsize=64)
def _designs(qi, phii, rhoi, deltai, qo, phio, rhoo, deltao) -> Designs:
    from ..errors import ConfigError

    try:
        d = Designs(inner=design_loop("inner", qi, phii * np.eye(2), rhoi, deltai, 2),
                    outer=design_loop("outer", qo, phio * np.eye(3), rhoo, deltao, 3))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ConfigError(f"field 'controller.inner'/'controller.outer': the sliding-surface design has no solution "
                          f"for these gains ({exc}); use moderate positive Q entries", field="controller") from None
    for lp in d:
        if not (np.all(np.isfinite(lp.M)) and np.all(np.isfinite(lp.P2))):
            raise ConfigError(f"field 'controller.{lp.name}': the design gave non-finite gains (Q = "
                              f"{list(np.diag(lp.Q))}); "
                              "use moderate positive Q entries", field=f"controller.{lp.name}.Q")
        for a in (lp.M, lp.Phi, lp.P2, lp.S, lp.P, lp.A11_hat, lp.S_r):
            a.setflags(write=False)
    return d


class Params(NamedTuple):
    M_in: np.ndarray  # (2, 4)
    Phi_in: np.ndarray  # (2, 2)
    P2_in: np.ndarray  # (2, 2)
    rho_in: float
    delta_in: float
    inner_form: int
    M_out: np.ndarray  # (3, 6)
    Phi_out: np.ndarray  # (3, 3)
    rho_out: float
    delta_out: float
    outer_form: int
    Kp: float
    Kd: float
    Ki: float
    c1: float  # (Iyy - Izz)/Ixx
    c2: float  # (Izz - Ixx)/Iyy
    mass: float  # kg
    g: float  # m/s^2
    Ixx: float  # kg m^2
    Iyy: float
    Izz: float


class State(NamedTuple):
    x_c: np.ndarray  # (3,) outer integral states [m s]
    x_r: np.ndarray  # (2,) inner integral states [rad s]
    yaw_int: np.ndarray  # (1,) integral of the yaw error [rad s]
    Rm: np.ndarray  # (3, 3) scratch: DCM of the measured attitude
    pos: np.ndarray  # (3,) scratch
    vel: np.ndarray  # (3,)
    s_out: np.ndarray  # (3,)
    u_o: np.ndarray  # (3,)
    fm: np.ndarray  # (3,)
    att: np.ndarray  # (2,)
    rates: np.ndarray  # (2,)
    att_d: np.ndarray  # (2,)
    s_in: np.ndarray  # (2,)
    vhat: np.ndarray  # (2,)
    dxr: np.ndarray  # (2,)


def build(config: Config, vehicle, dt: float, B) -> Params:
    d = designs(config)
    Ixx, Iyy, Izz = (float(v) for v in vehicle.inertia_kgm2)
    return Params(M_in=np.ascontiguousarray(d.inner.M), Phi_in=d.inner.Phi, P2_in=d.inner.P2, rho_in=d.inner.rho,
                  delta_in=d.inner.delta, inner_form=INNER_FORMS.index(config.inner_form),
                  M_out=np.ascontiguousarray(d.outer.M), Phi_out=d.outer.Phi, rho_out=d.outer.rho,
                  delta_out=d.outer.delta, outer_form=OUTER_FORMS.index(config.outer_form), Kp=config.yaw.Kp,
                  Kd=config.yaw.Kd, Ki=config.yaw.Ki, c1=(Iyy - Izz) / Ixx, c2=(Izz - Ixx) / Iyy,
                  mass=float(vehicle.mass_kg), g=float(vehicle.gravity_mps2), Ixx=Ixx, Iyy=Iyy, Izz=Izz)


def init_state(params: Params) -> State:
    z = np.zeros
    return State(x_c=z(3), x_r=z(2), yaw_int=z(1), Rm=z((3, 3)), pos=z(3), vel=z(3), s_out=z(3), u_o=z(3), fm=z(3),
                 att=z(2), rates=z(2), att_d=z(2), s_in=z(2), vhat=z(2), dxr=z(2))


@inline_kernel
def step(params, state, t, dt, meas, ref, report, out):
    """One control step: outer loop, flatness map, inner loop, yaw, then the integrators
    (forward Euler at the control rate). Reads the measured state only."""
    C = params
    S = state
    # the state's arrays taken out of the record once per step: passed to the sub-kernels below,
    # each field read at its use would cost a reference-count pair per use
    # (benchmarks/bench_refcounts.py: 53 sites per call read at each use, 32 bound)
    x_c = S.x_c
    x_r = S.x_r
    yaw_int = S.yaw_int
    pos = S.pos
    vel = S.vel
    s_out = S.s_out
    u_o = S.u_o
    fm = S.fm
    att = S.att
    rates = S.rates
    att_d = S.att_d
    s_in = S.s_in
    vhat = S.vhat
    dxr = S.dxr
    Rm = S.Rm
    wrench = out.wrench
    zeta = out.zeta
    oatt = out.att_d
    odiag = out.diag
    xm = meas.x
    mode = report.mode[0]
    axis = report.axis
    single = mode == MODE_ROLL_ONLY
    # --- outer loop (73)-(95)
    dcm_body_from_earth(xm[0], xm[1], xm[2], Rm)
    for i in range(3):
        pos[i] = xm[9 + i]
        vel[i] = Rm[0, i] * xm[3] + Rm[1, i] * xm[4] + Rm[2, i] * xm[5]
    outer_switching_function(C.M_out, x_c, pos, vel, ref[0:3], ref[3:6], C.outer_form, s_out)
    outer_law(C.M_out, C.Phi_out, C.rho_out, C.delta_out, x_c, pos, vel, ref[0:3], ref[3:6], ref[6:9],
              C.outer_form, s_out, u_o)
    flatness_map(u_o, xm[2], C.mass, C.g, fm)
    Fzd = fm[0]
    att_d[0] = fm[1]
    att_d[1] = fm[2]
    # --- inner loop (17)-(48)
    att[0] = xm[0]
    att[1] = xm[1]
    rates[0] = xm[6]
    rates[1] = xm[7]
    inner_law(C.M_in, C.Phi_in, C.P2_in, C.rho_in, C.delta_in, x_r, att, rates, att_d, C.inner_form,
              axis, single, s_in, vhat)
    # --- yaw (101)-(102), only in full mode (Table 1)
    psi_d = ref[9]
    eps = yaw_error(psi_d, xm[2])
    Nd = 0.0
    if mode == MODE_FULL:
        Nd = yaw_law(C.Kp, C.Kd, C.Ki, C.Izz, eps, xm[8], yaw_int[0])
    # --- the wrench: (v - zeta) scaled by the inertia (eq. 10, 16)
    z1 = C.c1 * xm[7] * xm[8]
    z2 = C.c2 * xm[6] * xm[8]
    wrench[0] = Fzd
    wrench[1] = C.Ixx * (vhat[0] - z1)
    wrench[2] = C.Iyy * (vhat[1] - z2)
    wrench[3] = Nd
    zeta[0] = z1
    zeta[1] = z2
    oatt[0] = att_d[0]
    oatt[1] = att_d[1]
    oatt[2] = psi_d
    odiag[0] = s_in[0]
    odiag[1] = s_in[1]
    for i in range(3):
        odiag[2 + i] = s_out[i]
    # --- integrators (forward Euler at the control rate)
    for i in range(3):
        x_c[i] += dt * (ref[i] - pos[i])
    inner_integrator_rate(att, att_d, axis, single, dxr)
    x_r[0] += dt * dxr[0]
    x_r[1] += dt * dxr[1]
    if mode == MODE_FULL:
        yaw_int[0] += dt * eps
