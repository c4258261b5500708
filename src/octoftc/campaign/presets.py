"""The named controllers of a comparison (``octoftc compare``, ``build_spec(controllers=...)``).

A controller *name* is a documented set of scenario changes applied to the base scenario
(``case1`` by default). The table lives here, below both :mod:`.spec` (which applies it) and
:mod:`.compare` (which reports on it), so that neither imports the other for it. A new kind
is one line in :data:`CONTROLLER_PRESETS`.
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
