"""Allocator kind ``trim-subset``: the ``joint`` allocator over the rotors that run in the
least-|N| level yaw-free trim of the reported fault set (the primary-axis controller's
``rotors = "trim"``, docs/spinning.md).

For a set with a level hover only while spinning (class ``level-spinning``), e.g. {4,5,6,7,8}
or {1,2,3,5}, the least-|N| level trim (:func:`octoftc.plant.equilibria.level_spinning_hover`)
runs an opposite pair; allocating over every healthy rotor instead puts the spin-up's operating
points outside the pseudo-inverse's range. This kind allocates over that subset only:

* per reported set (the design table's hook :func:`set_design`, computed from that set alone when
  it is first reported; nothing before the flight) it finds the subset (1 = used); for a set with
  a yaw-holding level hover, or without any level yaw-free trim, the mask is all ones;
* in flight, whenever the report's version changes, it reads the reported set's mask
  (``report.design[0]``, the healthy-set index the loop's reconfiguration stage installed),
  re-decides the mode and the kept axis (D8, D9, the rank rule) for the masked effectiveness and
  hands the ``joint`` step a report of the subset.

Use it with ``controller.kind = "primary-axis"`` and ``controller.rotors = "trim"`` (the design
for the same subset).
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field

from .._numba import inline_kernel
from ..scenarios.stage_config import StageConfig
from ..sim.contracts import Report, new_report
from . import pinv
from .modes import decide_mode


class Config(StageConfig):
    """``[allocation] kind = "trim-subset"``: ``joint`` over the rotors of the least-|N| level yaw-free trim."""

    kind: Literal["trim-subset"] = "trim-subset"
    redistribute: bool = Field(True, description="re-allocate when a rotor command falls below zero (as joint)")


class Params(NamedTuple):
    joint: pinv.Params
    mask: np.ndarray  # (2^n, n) per healthy-set index: 1.0 = the rotor is allocated (filled in flight)
    pair_axis: bool


class State(NamedTuple):
    joint: pinv.State
    rep: Report  # the report handed to the joint step
    seen: np.ndarray  # (1,) int64: the outer report version last copied


def check_scenario(sc, source: str) -> None:
    """Hook (scenario validation): this kind re-decides the mode and axis for its subset and always
    keeps a pair's own axis, so ``modes.two_rotor_axis = "roll"`` is refused, not ignored."""
    from ..errors import ConfigError

    if sc.modes.two_rotor_axis == "roll":
        raise ConfigError(f"invalid {source}:\n  field 'modes.two_rotor_axis' = 'roll': allocation.kind = "
                          "'trim-subset' re-decides the mode and axis for its subset and always keeps a pair's own "
                          "axis; use two_rotor_axis = 'pair' or another allocation.kind",
                          field="modes.two_rotor_axis", value="roll")


def subset_mask(vehicle, w) -> np.ndarray:
    """(n,) 1.0 for the rotors of the least-|N| level yaw-free trim of ``w`` (> 1 rpm); all ones
    if ``w`` has a level hover that holds yaw, no level yaw-free trim, or fewer than two rotors
    would remain."""
    from ..plant.equilibria import level_spinning_hover
    from ..plant.geometry import effectiveness_matrix, hover_trim

    w = np.asarray(w, dtype=float)
    ones = np.ones(w.shape[0])
    B = effectiveness_matrix(vehicle)
    if hover_trim(B, vehicle.weight_N, w, (0, 1, 2, 3), vehicle.rotor_speed_sq_max)[0]:
        return ones
    s = level_spinning_hover(vehicle, w)
    if s is None:
        return ones
    used = (s.rotor_speed_rpm > 1.0) & (w > 0)
    return used.astype(float) if int(used.sum()) >= 2 else ones


def build(config: Config, vehicle, dt: float, B) -> Params:
    """The joint allocator and an empty per-set table (every mask filled in flight, :func:`install_set`)."""
    jc = pinv.JointConfig(redistribute=config.redistribute)
    n = np.asarray(B).shape[1]
    return Params(joint=pinv.build(jc, vehicle, dt, B), mask=np.ones((2 ** n, n)), pair_axis=True)


def follows_report(params: Params) -> bool:
    """Hook: the design table fills this kind's masks in flight."""
    return True


def set_design(config: Config, ctx, w) -> dict:
    """Hook of the design table: the subset mask of reported set ``w`` (:func:`subset_mask`)."""
    return {"mask": subset_mask(ctx.vehicle, w)}


def install_set(params: Params, s: int, data: dict) -> None:
    params.mask[s] = np.asarray(data["mask"], dtype=float)


#: Hook: the allocator always has a mask (all ones at worst).
NEEDS_DESIGN = False


def init_state(params: Params) -> State:
    n = params.mask.shape[1]
    return State(joint=pinv.init_state(params.joint), rep=new_report(n), seen=np.full(1, -1, np.int64))


@inline_kernel
def step(params, state, report, cout, u_max, u_out, clip_count):
    rep = state.rep
    if report.version[0] != state.seen[0]:
        n = params.mask.shape[1]
        s = report.design[0]
        sub = s >= 0  # the reported set's mask is installed
        for i in range(n):
            rep.w[i] = report.w[i] * params.mask[s, i] if sub else report.w[i]
            rep.w_hat[i] = report.w_hat[i]
        if sub:
            jp = params.joint
            rep.mode[0] = decide_mode(jp.B, rep.w, jp.Ixx, jp.Iyy, params.pair_axis, -1, rep.axis)
        else:
            rep.mode[0] = report.mode[0]
            rep.axis[0] = report.axis[0]
            rep.axis[1] = report.axis[1]
        rep.design[0] = s
        rep.version[0] = report.version[0]
        state.seen[0] = report.version[0]
    return pinv.step(params.joint, state.joint, rep, cout, u_max, u_out, clip_count)
