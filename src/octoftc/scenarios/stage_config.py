"""Base of every stage kind's parameter table (``[controller]``, ``[fdi]``, ``[allocation]``)
and of the scenario's tables: strict, finite, no unknown keys.

A kind's table is a pydantic model with a ``kind`` literal; unknown keys, non-finite
floats and wrong types (a boolean or a string where a number is expected) are rejected with
the field named (exit 2 from the CLI).
"""

from __future__ import annotations

import math
import types
import typing
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationInfo, field_validator

#: Strict finite float types for the kinds' tables.
Float = Annotated[float, Strict(), Field(allow_inf_nan=False)]
Pos = Annotated[float, Strict(), Field(gt=0.0, allow_inf_nan=False)]
NonNeg = Annotated[float, Strict(), Field(ge=0.0, allow_inf_nan=False)]
Bool = Annotated[bool, Strict()]

_UNIONS = (Union, types.UnionType)


def _admits(ann, typ) -> bool:
    """Whether the annotation ``ann`` accepts a value of python type ``typ`` (bool or str) as such."""
    if ann is Any or ann is typ:
        return True
    origin = typing.get_origin(ann)
    if origin is Annotated:
        return _admits(typing.get_args(ann)[0], typ)
    if origin is Literal:
        return any(isinstance(a, typ) for a in typing.get_args(ann))
    if origin in _UNIONS:
        return any(_admits(a, typ) for a in typing.get_args(ann))
    return False


def _is_number_type(ann) -> bool:
    origin = typing.get_origin(ann)
    if origin is Annotated:
        return _is_number_type(typing.get_args(ann)[0])
    if origin in _UNIONS:
        return any(_is_number_type(a) for a in typing.get_args(ann) if a is not type(None))
    return ann in (int, float)


def _is_bool_type(ann) -> bool:
    origin = typing.get_origin(ann)
    if origin is Annotated:
        return _is_bool_type(typing.get_args(ann)[0])
    if origin in _UNIONS:
        args = [a for a in typing.get_args(ann) if a is not type(None)]
        return len(args) == 1 and _is_bool_type(args[0])
    return ann is bool


def _non_finite(v) -> bool:
    if isinstance(v, float):
        return not math.isfinite(v)
    if isinstance(v, (list, tuple)):
        return any(_non_finite(e) for e in v)
    return False


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    # Safety net for every field, including those added later with plain ``float``/``int``:
    # no boolean where a number is expected, no string for a number, no NaN or infinity.
    @field_validator("*", mode="before")
    @classmethod
    def _no_bool_or_str_for_number(cls, v, info: ValidationInfo):
        ann = cls.model_fields[info.field_name].annotation
        if _is_bool_type(ann) and not isinstance(v, bool) and not _admits(ann, type(v)):
            raise ValueError("must be true or false")
        if _is_number_type(ann):
            if isinstance(v, bool) and not _admits(ann, bool):
                raise ValueError("must be a number, not a boolean")
            if isinstance(v, str) and not _admits(ann, str):
                raise ValueError("must be a number, not a string")
        return v

    @field_validator("*", mode="after")
    @classmethod
    def _finite(cls, v, info: ValidationInfo):
        if _non_finite(v):
            raise ValueError("must be finite (NaN and infinity are not allowed)")
        return v



class StageConfig(StrictModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    kind: str
