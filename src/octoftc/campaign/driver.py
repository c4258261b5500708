"""Run a campaign: plan the runs not yet done, fly them on an executor, store each chunk."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from .executors import make_chunks, make_executor
from .spec import SweepSpec
from .store import ResultStore, _atomic_write_bytes, _failpoint


@dataclass
class SweepReport:
    out: Path
    n_runs: int
    n_skipped: int  # already done (resume)
    n_flown: int
    steps: int
    wall_time_s: float
    executor: str
    workers: int
    counts: dict = field(default_factory=dict)
    startup_s: float = 0.0  # starting the workers (part of wall_time_s)
    flying_s: float = 0.0  # from the first submitted chunk to the last stored one

    @property
    def steps_per_s(self) -> float:
        """Run-steps per second of flying (worker start-up excluded)."""
        t = self.flying_s if self.flying_s > 0 else self.wall_time_s
        return self.steps / t if t > 0 else 0.0

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in ("n_runs", "n_skipped", "n_flown", "steps", "wall_time_s", "executor",
                                           "workers", "counts", "startup_s", "flying_s")}
        d["out"] = str(self.out)
        d["run_steps_per_s"] = self.steps_per_s
        return d


#: (runs done, runs total, steps flown this invocation); called once before the workers
#: start, once when they are up (steps 0), then after every chunk.
ProgressFn = Callable[[int, int, int], None]


def outcome_counts(df) -> dict:
    """Counts of runs by outcome, by predicted class (the rank rule's hover / spin-only / no-hover),
    by number of healthy rotors, and by hover class (the equilibrium analysis: level,
    level-spinning, relaxed, none; where the rows have it)."""
    out = {"by_outcome": {k: int(v) for k, v in df["outcome"].value_counts().sort_index().items()},
           "by_predicted": {k: int(v) for k, v in df["predicted"].value_counts().sort_index().items()}}
    tab = df.groupby(["n_healthy", "outcome"]).size().unstack(fill_value=0)
    out["by_size"] = {str(int(n)): {k: int(v) for k, v in row.items()} for n, row in tab.iterrows()}
    tab2 = df.groupby(["predicted", "outcome"]).size().unstack(fill_value=0)
    out["predicted_vs_outcome"] = {p: {k: int(v) for k, v in row.items()} for p, row in tab2.iterrows()}
    if "hover_class" in df and df["hover_class"].notna().any():
        tab3 = df.groupby(["hover_class", "outcome"]).size().unstack(fill_value=0)
        out["hover_class_vs_outcome"] = {h: {k: int(v) for k, v in row.items()} for h, row in tab3.iterrows()}
    return out


def run_sweep(spec: SweepSpec, out: str | Path, *, scheduler: str | None = None, workers: int | None = None,
              resume: bool = False, progress: ProgressFn | None = None, chunk_size: int | None = None,
              executor=None) -> SweepReport:
    """Fly every run of ``spec`` not yet in ``out`` and store one row per run.

    Parameters
    ----------
    spec : SweepSpec (see :func:`octoftc.campaign.spec.build_spec`)
    out : output folder (``out/results.parquet``, ``out/sweep.json``, ``out/summary.json``)
    scheduler : None (local processes), ``"local"`` (Dask LocalCluster) or a Dask address
    workers : processes (default: every core)
    resume : continue the sweep already in ``out`` (it must have the same spec)
    progress : called after each chunk with (runs done, runs total, steps flown so far)
    """
    out = Path(out)
    store = ResultStore(out)
    if not resume:
        store.check_not_foreign()  # before the lock file: a run folder is left as it was
    store.lock()  # a second sweep into `out` fails here (exit 2), naming this process
    try:
        return _run_locked(spec, out, store, resume, progress, chunk_size, executor, scheduler, workers)
    finally:
        store.unlock()


def _run_locked(spec, out, store, resume, progress, chunk_size, executor, scheduler, workers) -> SweepReport:
    done = store.prepare(spec, resume)
    todo = [r.index for r in spec.runs if r.index not in done]
    ex = executor if executor is not None else make_executor(scheduler, workers)
    t0 = time.perf_counter()
    steps = 0
    t_up = t_fly = 0.0
    n_done = len(done)
    if progress:
        progress(n_done, spec.n_runs, 0)
    if todo:
        spec_json = spec.to_json()
        with ex:
            t1 = time.perf_counter()
            t_up = t1 - t0
            if progress:  # the workers are up: flying starts now
                progress(n_done, spec.n_runs, 0)
            chunks = make_chunks(todo, ex.workers, chunk_size)
            for k, (_, rows) in enumerate(ex.map_chunks(spec_json, chunks)):
                store.write_part(rows)
                _failpoint(f"chunk-{k + 1}")  # fault injection (tests): after the (k+1)-th stored chunk
                n_done += len(rows)
                steps += sum(int(r["steps"]) for r in rows)
                if progress:
                    progress(n_done, spec.n_runs, steps)
            t_fly = time.perf_counter() - t1
    wall = time.perf_counter() - t0
    try:
        store.compact()
    except OSError as exc:
        from ..errors import OutputError

        if isinstance(exc, OutputError):
            raise
        raise OutputError(f"cannot merge the results in '{store.dir}': {exc.strerror or exc}",
                          path=store.dir) from None
    from .store import load_results

    df = load_results(out)
    rep = SweepReport(out=out, n_runs=spec.n_runs, n_skipped=len(done), n_flown=len(todo), steps=steps,
                      wall_time_s=wall, executor=getattr(ex, "name", type(ex).__name__),
                      workers=int(getattr(ex, "workers", 0)), counts=outcome_counts(df), startup_s=t_up,
                      flying_s=t_fly)
    _atomic_write_bytes(out / "summary.json", (json.dumps(rep.to_dict(), indent=2) + "\n").encode())
    return rep
