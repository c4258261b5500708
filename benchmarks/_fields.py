"""Fields of an ``[fdi]`` table given on a benchmark's command line.

``FIELD=VALUE`` items (``--set update_every=4``, or ``KIND:FIELD=VALUE`` in a kind list): each
value is read as a TOML value (``4``, ``1E-3``, ``true``, ``inf``), a dotted field is a nested
table (``decision.w_on=0.9``). The scenario's schema then validates them, naming a bad field.
"""

from __future__ import annotations

import tomllib


def parse_fields(items) -> dict:
    """``["update_every=4", "decision.w_on=0.9"]`` -> ``{"update_every": 4, "decision": {"w_on": 0.9}}``."""
    out: dict = {}
    for item in items:
        key, sep, val = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"a field must be FIELD=VALUE, got {item!r}")
        try:
            value = tomllib.loads(f"v = {val}")["v"]
        except tomllib.TOMLDecodeError:
            value = val  # a bare string
        *parents, leaf = key.split(".")
        table = out
        for p in parents:
            table = table.setdefault(p, {})
        table[leaf] = value
    return out


def kind_and_fields(spec: str) -> tuple[str, dict]:
    """``"kalman:update_every=4"`` -> ``("kalman", {"update_every": 4})``."""
    name, *fields = spec.split(":")
    return name, parse_fields(fields)
