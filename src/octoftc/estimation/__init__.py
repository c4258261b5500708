"""Fault detection and isolation (issue 8): the ``fdi`` stage kinds (``oracle``, the detectors)
and the detectors' common decision layer.

Each detector module (:mod:`.kalman`, :mod:`.smo`, :mod:`.thrust_balance`) follows the FDI
contract of :mod:`octoftc.sim.contracts` (``Config``, ``Params``, ``State``, ``build``,
``init_state``, ``step``) and ends in :func:`octoftc.estimation.decision.decide`.
:mod:`.replay` runs a detector over a recorded flight. See docs/fdi.md.
"""

from __future__ import annotations


#: ``[fdi] kind`` -> module name
DETECTORS = {"kalman": "kalman", "smo": "smo", "thrust-balance": "thrust_balance"}


def detector_module(kind: str):
    """The module of detector ``kind`` (one of :data:`DETECTORS`)."""
    from ..errors import ConfigError

    if kind not in DETECTORS:
        raise ConfigError(f"unknown fdi.kind {kind!r}; allowed: {', '.join(DETECTORS)}", field="fdi.kind", value=kind)
    from ..sim.registry import kind_module

    return kind_module("fdi", kind)  # the registry's module (its Params type registered for the dispatch)


def detector_config(kind: str, data: dict | None = None):
    """Validated ``Config`` of detector ``kind`` from a dict (ConfigError naming the field)."""
    from pydantic import ValidationError

    from ..errors import config_error_from_pydantic

    mod = detector_module(kind)
    d = dict(data or {})
    d.setdefault("kind", kind)
    try:
        return mod.Config.model_validate(d)
    except ValidationError as exc:
        err = config_error_from_pydantic(f"[fdi] table (kind = {kind!r})", exc)
        err.field = f"fdi.{err.field}" if err.field else "fdi"
        raise err from None
