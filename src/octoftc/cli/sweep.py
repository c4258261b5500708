"""``octoftc sweep`` (fault campaigns) and ``octoftc sweep-plot`` (their figures)."""

from __future__ import annotations

import signal
import time
from pathlib import Path
from typing import Optional

import typer

from ..errors import ConfigError, OutputError
from . import EXIT_INTERRUPTED, app, fail_invalid, fail_output

_SPEC_DEFAULTS = {"scenario": "case1", "healthy": "all", "effectiveness": "1", "seeds": 1, "seed": 1, "onsets": "0",
                  "duration_s": None, "after_s": None, "fdi_delay_s": 0.0, "wind": True, "noise": True,
                  "rotor_speed_max_rpm": None, "fdis": None, "sequence_s": None,
                  "start": None}


def _raise_interrupt(signum, frame):  # SIGTERM -> the same clean stop as Ctrl-C
    raise KeyboardInterrupt


@app.command()
def sweep(
    healthy: Optional[str] = typer.Option(
        None, "--healthy", help="fault sets: all | size:K | cases | caseN | MASK (8 chars 0/1, char i = rotor i+1), "
        "comma separated [default: all]"),
    cases: bool = typer.Option(False, "--cases", help="the paper's five cases (same as --healthy cases)"),
    effectiveness: Optional[str] = typer.Option(
        None, "--effectiveness", help="levels L in (0, 1], comma separated: a run's effectiveness is L x the set's "
        "vector (healthy rotors L, failed 0) [default: 1]"),
    seeds: Optional[int] = typer.Option(None, "--seeds",
                                        help="wind/noise seeds per set: seed, seed+1, ... [default: 1]"),
    seed: Optional[int] = typer.Option(None, "--seed", help="first seed (same for every set) [default: 1]"),
    onset: Optional[str] = typer.Option(
        None, "--onset", help="fault onset times [s], comma separated; 0 = failed from the start [default: 0]"),
    duration: Optional[float] = typer.Option(None, "--duration", help="duration of each run [s] [default: the "
                                             "scenario's, 65 s]"),
    after: Optional[float] = typer.Option(None, "--after", help="metrics window starts here [s] [default: the end of "
                                          "the climb, 10 s]"),
    fdi_delay: Optional[float] = typer.Option(None, "--fdi-delay", help="FDI reports the fault this long after onset "
                                              "[s] [default: 0, ideal]"),
    fdi: Optional[str] = typer.Option(None, "--fdi", help="FDI kinds, comma separated (oracle, kalman, smo, "
                                      "thrust-balance): an axis of the sweep [default: the scenario's]"),
    sequence: Optional[float] = typer.Option(None, "--sequence", help="the set's failed rotors fail one by one, this "
                                             "many seconds apart (rotor order), from the onset [default: all at once]"),
    start: Optional[str] = typer.Option(None, "--start", help="initial.state of every run: level, relaxed-hover or "
                                        "auto (relaxed-hover for the sets classed relaxed; needs --onset 0) "
                                        "[default: the scenario's, level]"),
    no_wind: Optional[bool] = typer.Option(None, "--no-wind", help="still air", show_default=False),
    no_noise: Optional[bool] = typer.Option(None, "--no-noise", help="noise-free sensors", show_default=False),
    rotor_speed_max: Optional[float] = typer.Option(None, "--rotor-speed-max",
                                                    help="rotor speed limit [rpm] [default: the vehicle's, none]"),
    scenario: Optional[str] = typer.Option(None, "--scenario", help="base scenario: built-in name or .toml (its "
                                           "controller, wind preset, trajectory) [default: case1]"),
    workers: Optional[int] = typer.Option(None, "--workers", help="worker processes [default: every core; more than "
                                          "the cores only with --oversubscribe]"),
    oversubscribe: bool = typer.Option(False, "--oversubscribe", help="allow --workers above the core count"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask: 'local' (LocalCluster) or a scheduler "
                                            "address tcp://host:8786 [default: local processes, no Dask]"),
    out: Path = typer.Option(Path("out/sweep"), "--out", help="output folder (results.parquet/, sweep.json, "
                             "summary.json)"),
    resume: bool = typer.Option(False, "--resume", help="continue the interrupted sweep in --out (finished runs are "
                                "kept; options default to the stored ones)"),
    chunk_size: Optional[int] = typer.Option(None, "--chunk-size", help="runs per task [default: about 6 tasks per "
                                             "worker, at most 32 runs]"),
    plots: bool = typer.Option(False, "--plots", help="also write the figures (as `octoftc sweep-plot`)"),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress and no summary (errors only)"),
) -> None:
    """Fly a fault campaign: every healthy-rotor set x effectiveness level x onset x seed.

    Each run is classified before flight (controllable mode from the rank of the healthy
    columns; whether non-negative rotor speeds within the limit can hold a level hover), then
    flown and measured like `octoftc run`. One row per run goes to DIR/results.parquet as
    soon as its chunk finishes; --resume continues an interrupted sweep. Results are the
    same bit for bit on any executor and any number of workers. See docs/campaigns.md.
    """
    from ..campaign.driver import run_sweep
    from ..campaign.executors import make_executor
    from ..campaign.spec import build_spec
    from ..campaign.store import ResultStore

    if cases:
        if healthy is not None and healthy != "cases":
            fail_invalid(ConfigError(f"invalid sweep option --cases: cannot be combined with --healthy = {healthy!r}",
                                     field="--cases", value=True))
        healthy = "cases"
    given = {"scenario": scenario, "healthy": healthy, "effectiveness": effectiveness, "seeds": seeds, "seed": seed,
             "onsets": onset, "duration_s": duration, "after_s": after, "fdi_delay_s": fdi_delay,
             "wind": None if no_wind is None else not no_wind, "noise": None if no_noise is None else not no_noise,
             "rotor_speed_max_rpm": rotor_speed_max, "fdis": fdi, "sequence_s": sequence,
             "start": start}
    try:
        values = dict(_SPEC_DEFAULTS)
        if resume:
            store = ResultStore(out)
            store.check_folder(create=False)
            man = store.read_manifest()
            if man is None:
                raise ConfigError(f"invalid sweep option --resume: '{out}' holds no sweep (no sweep.json); run "
                                  "without --resume to start one there", field="--resume", value=str(out))
            # the stored options (their defaults resolved), except the resolved scenario: it is
            # resolved again from the named scenario, and a change is refused below
            values.update({k: v for k, v in man["spec"].items() if k in _SPEC_DEFAULTS})
        values.update({k: v for k, v in given.items() if v is not None})
        spec = build_spec(**values)
        executor = make_executor(scheduler, workers, oversubscribe)  # validates; starts nothing
        if getattr(executor, "warning", None):
            typer.echo(f"warning: {executor.warning}", err=True)
        if chunk_size is not None and chunk_size < 1:
            raise ConfigError(f"invalid sweep option --chunk-size = {chunk_size}: must be an integer >= 1",
                              field="--chunk-size", value=chunk_size)
    except ConfigError as exc:
        fail_invalid(exc)

    old = signal.signal(signal.SIGTERM, _raise_interrupt)
    prog = None
    try:
        cb = None
        if not quiet:
            from rich.console import Console
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                       TimeRemainingColumn)

            console = Console(stderr=True)
            sc = spec.base
            console.print(f"sweep: {len(spec.sets)} set(s) x {len(spec.effectiveness)} level(s) x "
                          f"{len(spec.onsets)} onset(s) x {spec.seeds} seed(s) = {spec.n_runs} runs of "
                          f"{sc.duration_s:g} s at dt = {sc.dt_s:g} s (wind {'on' if sc.wind.enabled else 'off'}, "
                          f"noise {'on' if sc.noise.enabled else 'off'}) -> {out}/results.parquet")
            prog = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("runs"), TextColumn("{task.fields[rate]}"), TimeElapsedColumn(),
                            TextColumn("ETA"), TimeRemainingColumn(), console=console, transient=False)
            prog.start()
            task = prog.add_task("starting workers", total=spec.n_runs, rate="")
            calls = [0, 0.0, 0]  # number of calls, time and runs done when flying started

            def _progress(n_done, n_total, steps):
                now = time.perf_counter()
                calls[0] += 1
                if steps == 0:  # before start-up, and when the workers are up
                    calls[1], calls[2] = now, n_done
                dt = now - calls[1]
                rate = ""
                if dt > 0 and n_done > calls[2]:
                    rate = f"{(n_done - calls[2]) / dt:.1f} runs/s, {steps / dt / 1e6:.2f} M steps/s"
                prog.update(task, completed=n_done, rate=rate,
                            description="flying" if calls[0] > 1 else "starting workers")

            cb = _progress

        rep = run_sweep(spec, out, resume=resume, progress=cb, chunk_size=chunk_size, executor=executor)
    except ConfigError as exc:
        if prog is not None:
            prog.stop()
        fail_invalid(exc)
    except OutputError as exc:
        if prog is not None:
            prog.stop()
        fail_output(exc)
    except KeyboardInterrupt:
        if prog is not None:
            prog.stop()
        from ..campaign.store import ResultStore as _RS

        n = len(_RS(out).done_indices())
        typer.echo(f"interrupted: {n} of {spec.n_runs} runs are stored in {out}/results.parquet; "
                   f"continue with: octoftc sweep --out {out} --resume", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    finally:
        signal.signal(signal.SIGTERM, old)
    if prog is not None:
        prog.stop()
    if plots:
        from ..campaign.plots import make_figures
        from ..campaign.store import load_results

        paths = make_figures(load_results(out), out / "figures", spec.base.vehicle)
        if not quiet:
            for p in paths:
                typer.echo(f"  wrote {p}")
    if not quiet:
        _print_summary(rep)


def _print_summary(rep) -> None:
    c = rep.counts
    typer.echo(f"{rep.n_flown} run(s) flown in {rep.wall_time_s:.2f} s on {rep.executor} x {rep.workers} "
               f"(start-up {rep.startup_s:.2f} s; {rep.steps_per_s / 1e6:.2f} M run-steps/s); "
               f"{rep.n_skipped} already done")
    typer.echo("outcome by number of healthy rotors (all runs):")
    for size in sorted(c["by_size"], key=int, reverse=True):
        row = c["by_size"][size]
        typer.echo(f"  {size} healthy: " + ", ".join(f"{k} {v}" for k, v in sorted(row.items())))
    typer.echo("classified before flight (rank rule and level trim, D8) vs outcome:")
    for pred, row in c["predicted_vs_outcome"].items():
        typer.echo(f"  {pred:9s}: " + ", ".join(f"{k} {v}" for k, v in sorted(row.items())))
    if c.get("hover_class_vs_outcome"):
        typer.echo("hover class (equilibrium analysis, `octoftc trim`; relaxed hovers included) vs outcome:")
        for cls, row in c["hover_class_vs_outcome"].items():
            typer.echo(f"  {cls:14s}: " + ", ".join(f"{k} {v}" for k, v in sorted(row.items())))
    typer.echo(f"results: {rep.out}/results.parquet (pandas.read_parquet); summary: {rep.out}/summary.json")


@app.command("sweep-plot")
def sweep_plot(
    directory: Path = typer.Argument(..., help="a sweep's output folder (--out of `octoftc sweep`)"),
    out: Optional[Path] = typer.Option(None, "--out", help="figure folder [default: DIR/figures]"),
    suffix: str = typer.Option("", "--suffix", help="appended to the figure names: campaign_<kind><suffix>.png"),
) -> None:
    """Figures of a sweep: survivability map of the healthy sets (ring diagrams by number of
    healthy rotors, coloured by outcome), tracking error by size, and the distribution over
    seeds per set (for sweeps of few sets, e.g. `octoftc sweep --cases --seeds 20`)."""
    from ..campaign.plots import make_figures
    from ..campaign.store import ResultStore, load_results

    try:
        df = load_results(directory)
        man = ResultStore(directory).read_manifest() or {}
    except ConfigError as exc:
        fail_invalid(exc)
    vehicle = "storm8"
    try:
        from ..scenarios.builtin import resolve_scenario
        from ..scenarios.schema import parse_scenario

        spec = man.get("spec", {})
        if spec.get("resolved"):
            vehicle = parse_scenario(spec["resolved"]).vehicle
        else:
            vehicle = resolve_scenario(spec.get("scenario", "case1")).vehicle
    except (ConfigError, OSError):
        pass
    if suffix and not all(c.isalnum() or c in "-_." for c in suffix):
        fail_invalid(ConfigError(f"invalid option --suffix = {suffix!r}: letters, digits, '-', '_' and '.' only",
                                 field="--suffix", value=suffix))
    paths = make_figures(df, out if out is not None else Path(directory) / "figures", vehicle, suffix)
    for p in paths:
        typer.echo(f"wrote {p}")
    if not paths:
        typer.echo("nothing to plot", err=True)

