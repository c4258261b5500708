"""Controller kind ``auto``: the SMC while the fault report's mode is ``full``, the primary-axis
(yaw-free) controller otherwise -- the switch is made in flight, on the report alone
(docs/spinning.md, "In-flight reconfiguration").

Nothing is designed before the flight for the set the vehicle will have. The SMC is built as kind
``smc`` builds it (its gains do not depend on the set: the allocator follows the report). The
primary-axis designs form a table with one slot per healthy-set index; when the report changes,
the loop's reconfiguration stage looks the reported set up in the design table
(:mod:`octoftc.sim.design_table`: designed on first use from that set alone, cached on disk, or
built ahead by ``octoftc design-table``) and installs it before the controller runs. The kernel
only chooses which of the two steps to call::

    report.mode == MODE_FULL            -> _smc.step           (yaw held, Table 1)
    otherwise, and the set has a design -> primary_axis.step  (yaw free; spin-up from the state at
                                           the switch: the schedule starts at sigma = r / r_bar)

A set flown in full mode, or with no relaxed hover (:class:`octoftc.errors.DesignError`), has no
primary-axis design, and the SMC flies it in every mode. The mode comes from the trim-aware rule
(``modes.select = "trim"``, which this kind asks for: :data:`MODE_SELECT`), so a full-rank set that
hovers level only while spinning is flown yaw-free. The allocator follows the report's mode
(``joint``): in no-yaw and roll-only mode it maps (F_z, L, M) only, which is what the primary-axis
controller demands.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field

from .._numba import inline_kernel
from ..allocation.modes import MODE_FULL, control_mode
from ..scenarios.stage_config import StageConfig
from . import primary_axis as _pa
from . import smc as _smc

#: The conformance suite hovers this kind on a healthy vehicle (the SMC flies it).
CONFORMANCE_SET = None

#: out.diag is the SMC's while it flies, the primary-axis controller's after the switch.
DIAG_NAMES = tuple((f"{a[0]} / {b[0]}", f"{a[1]} / {b[1] or '-'}") for a, b in zip(_smc.DIAG_NAMES, _pa.DIAG_NAMES))


class Config(StageConfig):
    """``[controller] kind = "auto"``: ``[controller.smc]`` and ``[controller.primary_axis]`` tables."""

    kind: Literal["auto"] = "auto"
    smc: _smc.Config = Field(default_factory=_smc.Config, description="the full-mode controller (kind smc)")
    primary_axis: _pa.Config = Field(default_factory=lambda: _pa.Config(rotors="trim"),
                                    description="the yaw-free controller (kind primary-axis), designed in flight "
                                    "for each reported set (or for primary_axis.effectiveness, if named)")


class Params(NamedTuple):
    smc: _smc.Params
    pa: _pa.Params  # a table of designs per healthy-set index (primary_axis.in_flight_table), or one named


class State(NamedTuple):
    smc: _smc.State
    pa: _pa.State


#: Hook: the allocator this kind pairs with when a scenario names none: ``joint`` over the rotors
#: of the reported set's least-|N| level yaw-free trim (what ``primary_axis.rotors = "trim"``, this
#: kind's default, designs for), the ``joint`` allocator itself for sets that hold yaw level.
DEFAULT_ALLOCATION = "trim-subset"

#: Hook: the mode rule this kind flies with (the loop's ``modes.select``): the trim-aware rule, so
#: that a full-rank set without a yaw-holding level hover reaches the yaw-free controller.
MODE_SELECT = "trim"


def build(config: Config, vehicle, dt: float, B) -> Params:
    """The SMC, and the primary-axis designs: a table filled in flight from the reported sets, or
    one design named by ``primary_axis.effectiveness`` (a study of a known set)."""
    return Params(smc=_smc.build(config.smc, vehicle, dt, B), pa=_pa.build(config.primary_axis, vehicle, dt, B))


def follows_report(params: Params) -> bool:
    """Hook: whether the design table fills this kind's designs in flight."""
    return _pa.follows_report(params.pa)


def set_design(config: Config, ctx, w) -> dict | None:
    """Hook of the design table: the primary-axis design for reported set ``w`` (n,), or None where
    the set is flown in full mode (a level hover holding yaw exists) or has no relaxed hover."""
    w = np.asarray(w, dtype=float)
    if control_mode(np.asarray(ctx.B, dtype=float), w) == MODE_FULL and _level_full(ctx.vehicle, ctx.B, w):
        return None
    return _pa.set_design(config.primary_axis, ctx, w)


def install_set(params: Params, s: int, data: dict | None) -> None:
    _pa.install_set(params.pa, s, data)


#: Hook: a set without a primary-axis design is flown by the SMC (the run goes on).
NEEDS_DESIGN = False


def resolve(config: Config, position_scale) -> Config:
    """Hook, before the flight: the primary-axis part resolved as kind primary-axis resolves it."""
    return config.model_copy(update={"primary_axis": _pa.resolve(config.primary_axis, position_scale)})


def hover_config(config: Config):
    """Hook: the Config whose operating point a relaxed-hover start uses (the primary-axis part)."""
    return config.primary_axis


def named_sets(config: Config) -> list:
    """Hook: the fields of ``config`` that name a fault set before the flight."""
    return ["controller.primary_axis.effectiveness"] if config.primary_axis.effectiveness is not None else []


def _level_full(vehicle, B, w) -> bool:
    """Whether a level hover holding yaw exists (then the set is flown in full mode)."""
    from ..plant.geometry import hover_trim

    return bool(hover_trim(np.asarray(B, dtype=float), vehicle.weight_N, w, (0, 1, 2, 3),
                           vehicle.rotor_speed_sq_max)[0])


def init_state(params: Params) -> State:
    return State(smc=_smc.init_state(params.smc), pa=_pa.init_state(params.pa))


@inline_kernel
def step(params, state, t, dt, meas, ref, report, out):
    """The SMC in full mode, the primary-axis controller in the other modes (if the set has a design)."""
    pa = params.pa
    j = pa.fixed if pa.fixed >= 0 else report.design[0]
    if report.mode[0] == MODE_FULL or j < 0 or pa.ready[j] != 1:
        _smc.step(params.smc, state.smc, t, dt, meas, ref, report, out)
    else:
        _pa.step(pa, state.pa, t, dt, meas, ref, report, out)
