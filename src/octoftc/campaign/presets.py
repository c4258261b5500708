"""The named controllers of a comparison (``octoftc compare``, ``build_spec(controllers=...)``).

A controller *name* is a documented set of scenario changes applied to the base scenario
(``case1`` by default). The table lives here, below both :mod:`.spec` (which applies it) and
:mod:`.compare` (which reports on it), so that neither imports the other for it. Every registered controller
kind is a name too (:func:`controller_preset`): the kind with its defaults, and its own allocator
when its module declares one (hook ``DEFAULT_ALLOCATION``); a row of
:data:`CONTROLLER_PRESETS` is for another pairing or other options (``px4`` with PX4's
allocator, ``smc-paper``).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class ControllerPreset:
    """A controller of the comparison: the scenario changes that select it.

    ``changes``: dotted keys set one field (``allocation.weighting``); a stage key with a
    table (``{"controller": {"kind": "px4"}}``) replaces that whole stage table, its other
    fields at the kind's defaults (see :func:`octoftc.campaign.spec.apply_changes`)."""

    changes: dict = field(default_factory=dict)
    description: str = ""


def _paper_option() -> dict:
    from ..scenarios.builtin import PAPER_OPTION

    return dict(PAPER_OPTION)


#: name -> the scenario changes of that controller (applied to the base scenario, ``case1``).
#: Pairings as docs/baselines.md: PX4's cascade with its sequential-desaturation allocator,
#: INDI with weighted least squares.
CONTROLLER_PRESETS: dict[str, ControllerPreset] = {
    "smc": ControllerPreset({}, "the sliding-mode controller with the defaults (joint allocation)"),
    "smc-paper": ControllerPreset(_paper_option(), "the sliding-mode controller with the paper option "
                                  "(printed structure: position outer form, block allocation, printed weighting, "
                                  "two-rotor axis roll)"),
    "px4": ControllerPreset({"controller": {"kind": "px4"}, "allocation": {"kind": "seqdesat"}},
                            "the PX4 cascade with PX4's sequential-desaturation allocator"),
    "indi": ControllerPreset({"controller": {"kind": "indi"}, "allocation": {"kind": "wls"}},
                             "INDI (Smeur et al. 2016) with weighted-least-squares allocation"),
}


def controller_preset(name: str) -> ControllerPreset | None:
    """The comparison controller ``name``: its row of :data:`CONTROLLER_PRESETS`, else, for a
    registered controller kind (:data:`octoftc.sim.registry.CONTROLLERS`), that kind with its
    defaults, its allocator from the hook ``DEFAULT_ALLOCATION`` (none: the base scenario's),
    described by the first paragraph of its module's docstring. None for any other name."""
    if name in CONTROLLER_PRESETS:
        return CONTROLLER_PRESETS[name]
    from ..sim.registry import CONTROLLERS, default_allocation, kind_module

    if name not in CONTROLLERS:
        return None
    changes: dict = {"controller": {"kind": name}}
    alloc = default_allocation(name)
    if alloc is not None:
        changes["allocation"] = {"kind": alloc}
    doc = (kind_module("controller", name).__doc__ or "").strip().split("\n\n")[0]
    return ControllerPreset(changes, " ".join(doc.split()) or f"controller kind {name!r} with its defaults")


def controller_names() -> list[str]:
    """Every name a comparison takes: the presets, then the registered controller kinds not among them."""
    from ..sim.registry import CONTROLLERS

    return list(CONTROLLER_PRESETS) + [k for k in CONTROLLERS if k not in CONTROLLER_PRESETS]
