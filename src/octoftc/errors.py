"""Exceptions raised by octoftc.

Every exception subclasses a builtin (``ValueError`` or ``RuntimeError``) so that
callers who do not know octoftc can still catch them, as in python-control.
"""

from __future__ import annotations

from typing import Any


class OctoftcError(Exception):
    """Base class of all octoftc errors."""


class ConfigError(OctoftcError, ValueError):
    """A configuration value (vehicle, scenario, sweep, wind) is invalid.

    The message names the field, the value given and what is allowed.
    """

    def __init__(self, message: str, *, field: str | None = None, value: Any = None):
        super().__init__(message)
        self.field = field
        self.value = value


class DesignError(ConfigError):
    """No controller design exists for this fault set (no equilibrium to fly about, or no
    stabilising gain): a property of the set, not a typo. A sweep records such a run with
    outcome ``no-design`` instead of stopping."""


class OutputError(OctoftcError, OSError):
    """An output (results folder, file) could not be written; the message names the path.

    The CLI turns it into exit code 4. Nothing half-written is left at the destination."""

    def __init__(self, message: str, *, path=None):
        super().__init__(message)
        self.path = None if path is None else str(path)


class ShapeError(OctoftcError, ValueError):
    """An array argument has the wrong shape."""


class DivergenceError(OctoftcError, RuntimeError):
    """A simulation left its admissible envelope (see ``SimResult.failure``)."""


def format_pydantic_error(source: str, exc: Exception) -> str:
    """Turn a pydantic ``ValidationError`` into one readable message.

    Each line names the dotted field path, the value given and the constraint.
    """
    lines = [f"invalid {source}:"]
    errors = getattr(exc, "errors", None)
    if errors is None:
        return f"invalid {source}: {exc}"
    for err in exc.errors():  # type: ignore[attr-defined]
        loc = ".".join(str(p) for p in err.get("loc", ()) if p != "__root__")
        given = err.get("input", None)
        msg = err.get("msg", "")
        if err.get("type") in ("extra_forbidden", "unexpected_keyword_argument"):
            msg = "unknown key (not allowed; check the spelling against the reference)"
        if isinstance(given, dict):
            given = "{...}"
        elif isinstance(given, (str, bytes)) and len(given) > 80:
            given = given[:60] + "..." + f" ({len(given)} characters)"
        if not loc:  # a check across fields: the message names them
            lines.append(f"  {msg}")
            continue
        lines.append(f"  field '{loc}' = {given!r}: {msg}")
    return "\n".join(lines)


def config_error_from_pydantic(source: str, exc: Exception) -> ConfigError:
    errs = getattr(exc, "errors", lambda: [])()
    field = ".".join(str(p) for p in errs[0]["loc"]) if errs else None
    value = errs[0].get("input") if errs else None
    return ConfigError(format_pydantic_error(source, exc), field=field, value=value)


#: Largest configuration file read (bytes): scenario and vehicle files are a few kB.
MAX_CONFIG_BYTES = 1_000_000


def read_text_file(path, what: str, field: str | None = None) -> str:
    """The text of a UTF-8 configuration file, or :class:`ConfigError` saying why not
    (missing, a folder, unreadable, too large, binary or not UTF-8)."""
    from pathlib import Path

    p = Path(path)
    try:
        if not p.is_file():
            raise ConfigError(f"{what} '{p}' does not exist (or is not a file)", field=field, value=str(p))
        if p.stat().st_size > MAX_CONFIG_BYTES:
            raise ConfigError(f"{what} '{p}' is larger than {MAX_CONFIG_BYTES} bytes: not a configuration file",
                              field=field, value=str(p))
        raw = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{what} '{p}' cannot be read: {exc.strerror or exc}", field=field, value=str(p)) from None
    return decode_text(raw, f"{what} '{p}'", field=field, value=str(p))


def decode_text(raw: bytes, source: str, field: str | None = None, value=None) -> str:
    """``raw`` decoded as UTF-8 text, or :class:`ConfigError` (binary or not UTF-8)."""
    if b"\0" in raw:
        raise ConfigError(f"{source} is a binary file, not TOML text", field=field, value=value)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{source} is not UTF-8 text (byte {exc.start}: {raw[exc.start:exc.start + 1]!r}); "
                          "save it as UTF-8", field=field, value=value) from None
