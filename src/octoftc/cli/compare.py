"""``octoftc compare``: the controllers of :data:`octoftc.campaign.compare.CONTROLLER_PRESETS`
(and any controller kind, with its defaults) flown on the same fault sets, winds, onsets and
seeds, with a report (issue 10)."""

from __future__ import annotations

import shlex
import signal
import sys
import time
from pathlib import Path
from typing import Optional

import typer

from ..errors import ConfigError, OutputError
from . import EXIT_INTERRUPTED, app, fail_invalid, fail_output

_DEFAULTS = {"controllers": "smc,smc-paper,px4,indi", "healthy": "cases", "winds": "paper-indoor", "seeds": 1,
             "seed": 1, "onsets": "0", "scenario": "case1", "duration_s": None, "after_s": None}


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


@app.command()
def compare(
    controllers: Optional[str] = typer.Option(
        None, "--controllers", help="controller names, comma separated (see docs/baselines.md): "
        "the presets or any controller kind [default: smc,smc-paper,px4,indi]"),
    cases: bool = typer.Option(False, "--cases", help="the five Table 4 cases (the default; = --healthy cases)"),
    healthy: Optional[str] = typer.Option(None, "--healthy", help="fault sets as `octoftc sweep --healthy`: all "
                                          "(the 255 sets) | size:K | cases | caseN | MASK [default: cases]"),
    wind: Optional[str] = typer.Option(None, "--wind", help="wind presets, comma separated: paper-indoor, light, "
                                       "moderate, severe [default: paper-indoor]"),
    seeds: Optional[int] = typer.Option(None, "--seeds", help="wind/noise seeds per combination [default: 1]"),
    seed: Optional[int] = typer.Option(None, "--seed", help="first seed [default: 1]"),
    onset: Optional[str] = typer.Option(None, "--onset", help="fault onset times [s], comma separated; 0 = from "
                                        "the start; e.g. 0,20 for the in-flight comparison [default: 0]"),
    duration: Optional[float] = typer.Option(None, "--duration", help="duration of each run [s] [default: the "
                                             "scenario's, 65 s]"),
    after: Optional[float] = typer.Option(None, "--after", help="metrics window starts here [s] [default: the end "
                                          "of the climb, 10 s]"),
    scenario: Optional[str] = typer.Option(None, "--scenario", help="base scenario the controllers' changes apply "
                                           "to [default: case1]"),
    workers: Optional[int] = typer.Option(None, "--workers", help="worker processes [default: every core]"),
    oversubscribe: bool = typer.Option(False, "--oversubscribe", help="allow --workers above the core count"),
    out: Path = typer.Option(..., "--out", help="output folder (results.parquet/, sweep.json, report.md, figures/)"),
    resume: bool = typer.Option(False, "--resume", help="continue the comparison in --out (options default to the "
                                "stored ones)"),
    chunk_size: Optional[int] = typer.Option(None, "--chunk-size", help="runs per task [default: guided]"),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress and no summary (errors only)"),
) -> None:
    """Compare controllers: every controller x wind preset x fault set x onset x seed, flown
    through the sweep machinery (parallel, resumable, DIR/results.parquet with `controller`
    and `wind_preset` columns), then DIR/report.md with its figures. See docs/baselines.md."""
    from ..campaign.compare import build_compare_spec, write_report
    from ..campaign.driver import run_sweep
    from ..campaign.executors import make_executor
    from ..campaign.store import ResultStore

    if cases:
        if healthy is not None and healthy != "cases":
            fail_invalid(ConfigError(f"invalid compare option --cases: cannot be combined with --healthy = "
                                     f"{healthy!r}", field="--cases", value=True))
        healthy = "cases"
    given = {"controllers": controllers, "healthy": healthy, "winds": wind, "seeds": seeds, "seed": seed,
             "onsets": onset, "scenario": scenario, "duration_s": duration, "after_s": after}
    try:
        values = dict(_DEFAULTS)
        stored_changes = None
        if resume:
            store = ResultStore(out)
            store.check_folder(create=False)
            man = store.read_manifest()
            if man is None or not man["spec"].get("controllers"):
                raise ConfigError(f"invalid compare option --resume: '{out}' holds no comparison (no sweep.json "
                                  "with controllers); run without --resume to start one there",
                                  field="--resume", value=str(out))
            values.update({k: v for k, v in man["spec"].items() if k in _DEFAULTS})
            stored_changes = man["spec"].get("controller_changes")
        values.update({k: v for k, v in given.items() if v is not None})
        spec = build_compare_spec(controller_changes=stored_changes, **values)
        executor = make_executor(None, workers, oversubscribe)
        if getattr(executor, "warning", None):
            typer.echo(f"warning: {executor.warning}", err=True)
        if chunk_size is not None and chunk_size < 1:
            raise ConfigError(f"invalid compare option --chunk-size = {chunk_size}: must be an integer >= 1",
                              field="--chunk-size", value=chunk_size)
    except ConfigError as exc:
        fail_invalid(exc)

    cb = None
    t0 = time.perf_counter()
    if not quiet:
        sc = spec.base
        typer.echo(f"compare: {len(spec.controllers)} controller(s) x {len(spec.winds)} wind(s) x "
                   f"{len(spec.sets)} set(s) x {len(spec.onsets)} onset(s) x {spec.seeds} seed(s) = {spec.n_runs} "
                   f"runs of {sc.duration_s:g} s -> {out}", err=True)
        last = [0.0]

        def cb(n_done, n_total, steps):
            now = time.perf_counter()
            if now - last[0] > 2.0 or n_done == n_total:
                last[0] = now
                typer.echo(f"  {n_done}/{n_total} runs, {now - t0:.1f} s", err=True)

    old = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        rep = run_sweep(spec, out, resume=resume, progress=cb, chunk_size=chunk_size, executor=executor)
        cmd = "octoftc " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:2] == ["compare"] else None
        path = write_report(out, command=cmd)
    except ConfigError as exc:
        fail_invalid(exc)
    except OutputError as exc:
        fail_output(exc)
    except KeyboardInterrupt:
        n = len(ResultStore(out).done_indices())
        typer.echo(f"interrupted: {n} of {spec.n_runs} runs are stored in {out}/results.parquet; "
                   f"continue with: octoftc compare --out {out} --resume", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    finally:
        signal.signal(signal.SIGTERM, old)
    if not quiet:
        typer.echo(f"{rep.n_flown} run(s) flown in {rep.wall_time_s:.1f} s ({rep.n_skipped} already done); "
                   f"total {time.perf_counter() - t0:.1f} s")
        typer.echo(f"report: {path}")
