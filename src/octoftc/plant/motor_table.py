"""The ``[motor]`` table of a vehicle file (:mod:`octoftc.plant.motor` holds its equations): kept
apart so that reading a vehicle (``octoftc cases``) imports no Numba."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import ConfigDict, Field, Strict
from pydantic.dataclasses import dataclass

_Pos = Annotated[float, Strict(), Field(gt=0.0, allow_inf_nan=False)]
_NonNeg = Annotated[float, Strict(), Field(ge=0.0, allow_inf_nan=False)]

ESC_MODES = ("rpm", "duty")


@dataclass(config=ConfigDict(extra="forbid"), frozen=True)
class Motor:
    """The ``[motor]`` table of a vehicle file (None on the paper's vehicles: no electrical model).

    kv_rpm_per_V : K_v, the speed constant [rpm/V] (k_e = 1/K_v V/rpm, k_t = 60/(2 pi K_v) N m/A)
    resistance_ohm : winding plus ESC resistance R [ohm]
    no_load_current_A : i_0 [A]
    battery_V : supply voltage V_bat [V] (duty = V / V_bat, clipped to [0, 1])
    esc : "rpm" (closed-loop speed) or "duty" (open-loop voltage)
    """

    kv_rpm_per_V: _Pos
    resistance_ohm: _NonNeg
    no_load_current_A: _NonNeg
    battery_V: _Pos
    esc: Literal["rpm", "duty"] = "rpm"
