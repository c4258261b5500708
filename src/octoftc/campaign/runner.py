"""Fly one chunk of a campaign's runs and turn each into one flat result row.

This is the only code that executes on the workers (local processes or Dask workers);
every executor calls :func:`run_chunk` with the same arguments, so the rows are the same
bit for bit whichever executor flies them.
"""

from __future__ import annotations

import math
import os
from functools import lru_cache

from ..errors import DesignError
from ..sim.records import METRIC_NAMES

#: Columns that depend on the machine's load, not on the run (excluded from equivalence).
TIMING_COLUMNS = ("wall_time_s", "worker")

#: Environment that keeps numerical libraries single-threaded in the workers (one run per
#: core is the parallelism; threaded BLAS on 4 x 8 matrices only adds contention).
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                     "NUMEXPR_NUM_THREADS": "1", "VECLIB_MAXIMUM_THREADS": "1"}


@lru_cache(maxsize=8)
def _spec(spec_json: str):
    from .spec import spec_from_json

    return spec_from_json(spec_json)


def warm_up() -> None:
    """Load (or, in a fresh clone, compile and cache) the compiled loop in this process."""
    from ..scenarios.builtin import builtin_scenario
    from ..sim.engine import simulate

    simulate(builtin_scenario("case1").with_(duration_s=0.002, log_every=0))


def _num(v):
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


def _run_cols(spec, run, sc) -> dict:
    """The run's parameters: where it sits in the campaign and what it flies (the
    comparison labels: ``controller`` = the run's controller name, ``controller_kind`` = the
    kind it flies, ``wind_preset``)."""
    return {
        "run_index": run.index, "run_id": run.run_id, "set": run.label, "mask": run.mask,
        "n_healthy": run.mask.count("1"), "effectiveness_level": run.level, "effectiveness": list(run.w),
        "onset_s": run.onset_s, "seed_index": run.seed_index, "seed": run.seed, "scenario": spec.scenario,
        "duration_s": sc.duration_s, "dt_s": sc.dt_s, "fdi_delay_s": getattr(sc.fdi, "delay_s", 0.0),
        "controller": spec.controller_of(run), "controller_kind": sc.controller.kind, "wind_preset": spec.wind_of(run),
        "fdi": sc.fdi.kind, "allocation": sc.allocation.kind, "wind": sc.wind.enabled,
    }


def result_row(spec, run, res, cls) -> dict:
    """One flat row: the run's parameters, the classification and the metrics."""
    m = res.metrics
    sc = res.scenario
    fail = m["failure"] or {}
    row = {
        **_run_cols(spec, run, sc),
        "noise": sc.noise.enabled, "start": res.start, "foreknowledge": ",".join(m["foreknowledge"]),
        **_class_cols(cls),
        "completed": bool(m["completed"]),
        # a reported set the controller has no design for ends the run in flight (status NO_DESIGN)
        "outcome": "survived" if m["completed"] else ("no-design" if fail.get("healthy_rotors") is not None
                                                      else "diverged"),
        "failure_time_s": fail.get("time_s"), "failure_reason": fail.get("reason"),
        "failure_value": _num(fail.get("value")), "failure_unit": fail.get("unit"),
        "failure_state": fail.get("state"),
        "mode": m["mode"], "healthy_rotors": list(m["healthy_rotors"]),
    }
    for k in METRIC_NAMES:
        row[k] = m[k]
    # the largest tilt seen: after the climb (the metric), or at the failure if it was the tilt
    tilt = m["tilt_max_deg"]
    if fail.get("reason", "").startswith("tilt") and fail.get("value") is not None:
        ft = fail["value"] if fail.get("unit") == "deg" else math.degrees(fail["value"])  # older engines: rad
        tilt = ft if tilt is None else max(tilt, ft)
    row["tilt_largest_deg"] = tilt
    row["wall_time_s"] = m["wall_time_s"]
    row["worker"] = os.getpid()
    return row


def run_chunk(spec_json: str, indices: list[int]) -> list[dict]:
    """Fly the runs ``indices`` of the campaign ``spec_json``; rows in the order given."""
    from ..sim.engine import simulate
    from .classify import classify_scenario

    spec = _spec(spec_json)
    rows = []
    for i in indices:
        run = spec.runs[i]
        sc = spec.scenario_for(run)
        cls = classify_scenario(sc)  # before the flight: from the geometry alone
        try:
            res = simulate(sc)
        except DesignError as exc:  # the controller kind has no design for this set: not flown
            rows.append(no_design_row(spec, run, sc, cls, exc))
            continue
        rows.append(result_row(spec, run, res, cls))
    return rows


def no_design_row(spec, run, sc, cls, exc) -> dict:
    """The row of a run that was not flown because its controller has no design for the set
    (:class:`octoftc.errors.DesignError`, e.g. primary-axis on a set without a relaxed hover):
    outcome ``no-design``, not completed, the reason in ``failure_reason``, no metrics."""
    row = {
        **_run_cols(spec, run, sc),
        "noise": sc.noise.enabled, "start": None, "foreknowledge": None, **_class_cols(cls),
        "completed": False, "outcome": "no-design", "failure_time_s": 0.0, "failure_reason": f"no design: {exc}",
        "failure_value": None, "failure_unit": None, "failure_state": None, "mode": cls.mode,
        "healthy_rotors": [i + 1 for i, c in enumerate(run.mask) if c == "1"],
    }
    for k in METRIC_NAMES:
        row[k] = None
    row["steps"] = 0  # not flown
    row["tilt_largest_deg"] = None
    row["wall_time_s"] = 0.0
    row["worker"] = os.getpid()
    return row


def _class_cols(cls) -> dict:
    return {"mode_predicted": cls.mode, "hover_feasible": cls.hover_feasible, "hover_full": cls.hover_full,
            "hover_level": cls.hover_level, "predicted": cls.predicted, "classification_reason": cls.reason,
            "trim_max_rpm": _num(cls.trim_max_rpm), "trim_residual": _num(cls.trim_residual),
            "hover_class": cls.hover_class, "relaxed_tilt_deg": _num(cls.relaxed_tilt_deg),
            "relaxed_spin_dps": _num(cls.relaxed_spin_dps)}
