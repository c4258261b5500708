"""Base of every stage kind's parameter table (``[controller]``, ``[fdi]``, ``[allocation]``).

A kind's table is a pydantic model with a ``kind`` literal; unknown keys, non-finite
floats and wrong types are rejected with the field named (exit 2 from the CLI).
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class StageConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=False)
    kind: str
