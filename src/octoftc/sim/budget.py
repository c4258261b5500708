"""Resource budget of a run, checked before flying (issue 12, item 7).

The time-series log of a run is preallocated: ``ceil(n_steps / log_every)`` rows of
``n_channels`` float64 values. :func:`check_log_budget` refuses a scenario whose log would
exceed :data:`LOG_BUDGET_BYTES`, or whose number of steps exceeds :data:`MAX_STEPS`, with a
:class:`~octoftc.errors.ConfigError` that states the memory the log would need and the
smallest ``log_every`` (the finest logging) that fits -- instead of a MemoryError after the
allocation or an overflow inside the compiled loop.
"""

from __future__ import annotations

import math
import os

from ..errors import ConfigError

#: Largest log a run may preallocate [bytes] (default 2 GiB). Override with the environment
#: variable ``OCTOFTC_LOG_BUDGET_BYTES`` (an integer number of bytes).
LOG_BUDGET_BYTES = 2 * 1024**3

#: Largest number of integration steps of one run (the loop counts steps in int64; 2^31 - 1
#: steps are 24.9 days of flight at dt = 1 ms).
MAX_STEPS = 2**31 - 1

BYTES_PER_VALUE = 8  # float64


def log_budget_bytes() -> int:
    """The budget in force: ``OCTOFTC_LOG_BUDGET_BYTES`` if set, else :data:`LOG_BUDGET_BYTES`."""
    raw = os.environ.get("OCTOFTC_LOG_BUDGET_BYTES")
    if raw is None or raw.strip() == "":
        return LOG_BUDGET_BYTES
    try:
        val = int(raw)
    except ValueError:
        raise ConfigError(f"environment variable OCTOFTC_LOG_BUDGET_BYTES = {raw!r}: must be an integer number of "
                          "bytes", field="OCTOFTC_LOG_BUDGET_BYTES", value=raw) from None
    if val < 1:
        raise ConfigError(f"environment variable OCTOFTC_LOG_BUDGET_BYTES = {raw!r}: must be >= 1",
                          field="OCTOFTC_LOG_BUDGET_BYTES", value=raw)
    return val


def n_steps_of(scenario) -> int:
    """Number of integration steps of ``scenario`` (as the engine counts them)."""
    return int(round(scenario.duration_s / scenario.dt_s))


def log_rows(n_steps: int, log_every: int) -> int:
    """Rows of the log of ``n_steps`` steps logged every ``log_every`` steps (0 = no log)."""
    return (n_steps + log_every - 1) // log_every if log_every > 0 else 0


def log_bytes(scenario, n_channels: int) -> int:
    """Bytes the preallocated log of ``scenario`` takes with ``n_channels`` channels."""
    return log_rows(n_steps_of(scenario), int(scenario.log_every)) * int(n_channels) * BYTES_PER_VALUE


def _human(nbytes: float) -> str:
    for unit, k in (("TiB", 1024**4), ("GiB", 1024**3), ("MiB", 1024**2), ("KiB", 1024)):
        if nbytes >= k:
            return f"{nbytes / k:.3g} {unit}"
    return f"{nbytes:.0f} B"


def check_log_budget(scenario, n_channels: int) -> None:
    """Refuse, before any allocation, a run whose log would not fit in the budget.

    Parameters
    ----------
    scenario : Scenario
        Uses ``duration_s``, ``dt_s`` and ``log_every``.
    n_channels : int
        Number of logged channels (columns of the log), e.g. ``len(log_channels(n_rotors))``.

    Raises
    ------
    ConfigError
        ``field="duration_s"`` if the run has more than :data:`MAX_STEPS` steps;
        ``field="log_every"`` if the log needs more than :func:`log_budget_bytes` bytes. The
        message states the memory needed, the budget, and the smallest ``log_every`` that
        fits (or ``log_every = 0``: no time series, metrics only).
    """
    if not isinstance(n_channels, int) or isinstance(n_channels, bool) or n_channels < 1:
        raise ConfigError(f"n_channels = {n_channels!r}: must be an integer >= 1", field="n_channels",
                          value=n_channels)
    n_steps = n_steps_of(scenario)
    if n_steps > MAX_STEPS:
        raise ConfigError(
            f"field 'duration_s' = {scenario.duration_s:g}: {n_steps:.3g} steps of dt_s = {scenario.dt_s:g} s; "
            f"at most {MAX_STEPS} steps ({MAX_STEPS * scenario.dt_s:.4g} s at this dt) are allowed",
            field="duration_s", value=scenario.duration_s)
    budget = log_budget_bytes()
    need = log_bytes(scenario, n_channels)
    if need <= budget:
        return
    max_rows = budget // (n_channels * BYTES_PER_VALUE)
    fits = math.ceil(n_steps / max_rows) if max_rows > 0 else None
    hint = (f"log_every >= {fits} fits (a row every {fits * scenario.dt_s:g} s)" if fits is not None
            else "no log_every fits")
    raise ConfigError(
        f"field 'log_every' = {scenario.log_every}: the time-series log of {n_steps} steps x {n_channels} channels "
        f"would need {_human(need)} ({need} bytes), more than the budget of {_human(budget)} "
        f"(OCTOFTC_LOG_BUDGET_BYTES); {hint}, or log_every = 0 (metrics only), or a shorter duration_s",
        field="log_every", value=scenario.log_every)
