"""``octoftc cases | run | reproduce | design``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from ..errors import ConfigError
from . import EXIT_DIVERGED, EXIT_INTERRUPTED, app, fail_invalid, resolve


@app.command()
def cases() -> None:
    """List the built-in scenarios (Table 4 cases, paper option, demonstrations)."""
    from ..scenarios.builtin import builtin_names, builtin_summary

    for name in builtin_names():  # from the tables: builds no scenario, imports no stage (issue 23)
        w, description = builtin_summary(name)
        typer.echo(f"{name:15s} W = {w}  {description}")


def check_design(sc) -> None:
    """Build every stage of the scenario now (designs, kinds' parameters, the log budget of
    sim/budget.py; all cached for the flight): anything without a solution is a ConfigError
    naming its field, before anything is flown or written."""
    from ..sim.engine import prepare

    prepare(sc)


check_budget = check_design


def check_fault_onsets(sc) -> None:
    """Every fault must start before the end of the run, as sweep and compare require
    (``--onset`` in [0, duration)): a run that would fly fault-free is refused, naming the
    field (issue 25 item 15)."""
    f = sc.faults
    bad = []
    if f.effectiveness is not None and any(w < 1.0 for w in f.effectiveness) and f.onset_s >= sc.duration_s:
        bad.append(("faults.onset_s", f.onset_s))
    bad += [(f"faults.events[{i}].onset_s", ev.onset_s) for i, ev in enumerate(f.events)
            if ev.effectiveness < 1.0 and ev.onset_s >= sc.duration_s]
    if bad:
        field, v = bad[0]
        raise ConfigError(f"field '{field}' = {v:g}: the fault starts at or after the end of the run (duration_s = "
                          f"{sc.duration_s:g} s), so the run would fly fault-free; give an onset in [0, "
                          f"{sc.duration_s:g}) s or a longer duration", field=field, value=v)


def check_animation(sc) -> None:
    """``run --animate`` needs a time series of at least two rows and the video writer:
    decided before flying (issue 25 item 27), not after the run folder is written."""
    from ..sim.budget import log_rows, n_steps_of

    if sc.log_every == 0:
        raise ConfigError("option --animate: the scenario has log_every = 0 (metrics only), so there is no time "
                          "series to animate; set log_every >= 1 or drop --animate", field="--animate",
                          value=sc.log_every)
    rows = log_rows(n_steps_of(sc), int(sc.log_every))
    if rows < 2:
        raise ConfigError(f"option --animate: the log would have {rows} row(s) (duration_s = {sc.duration_s:g} s, "
                          f"log_every = {sc.log_every}); an animation needs at least two", field="--animate",
                          value=rows)
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise ConfigError("option --animate needs imageio-ffmpeg: pip install 'octoftc[anim]'",
                          field="--animate") from None


#: Steps per advance when flying from the CLI: short enough that a signal is seen within
#: well under a second (10 000 steps take 5-20 ms), long enough to cost nothing.
CHUNK_STEPS = 10_000


def fly_interruptibly(sc, on_start=None):
    """Fly ``sc`` in chunks; SIGINT or SIGTERM stops it between two chunks (within a few
    milliseconds) and returns the partial result (``SimResult.partial`` is True)."""
    import signal

    from ..sim.engine import Simulator

    stop = []

    def handler(signum, frame):
        stop.append(signum)

    old = {s_: signal.signal(s_, handler) for s_ in (signal.SIGINT, signal.SIGTERM)}
    try:
        sim = Simulator(sc)  # compiles the loop, or loads it from the disk cache
        if on_start is not None:
            on_start()
        while not sim.done and not stop:
            sim.advance(CHUNK_STEPS)
        return sim.result()
    finally:
        for s_, h in old.items():
            signal.signal(s_, h)


def _fmt(v, spec: str) -> str:
    return "n/a" if v is None else format(v, spec)


@app.command()
def run(scenario: str = typer.Argument(..., help="built-in name (see `octoftc cases`) or a scenario .toml"),
        out: Path = typer.Option(None, "--out", help="output folder (default out/<scenario>)"),
        seed: Optional[int] = typer.Option(None, "--seed", help="seed of the wind and noise generators"),
        duration: Optional[float] = typer.Option(None, "--duration", help="duration [s]"),
        no_wind: bool = typer.Option(False, "--no-wind", help="still air"),
        no_noise: bool = typer.Option(False, "--no-noise", help="noise-free sensors"),
        no_plots: bool = typer.Option(False, "--no-plots", help="skip figures"),
        overwrite: bool = typer.Option(False, "--overwrite", help="replace an existing --out folder whole"),
        animate: bool = typer.Option(False, "--animate",
                                     help="also write flight.mp4 (octoftc animate) after the run")) -> None:
    """Fly one scenario; write metrics.json, timeseries.nc, scenario.toml and figures/ to --out.

    The folder is written atomically (a temporary folder beside it, renamed when complete);
    an existing non-empty --out is refused unless --overwrite. Exit code 2 on invalid input
    (nothing written), 3 if the run diverged (metrics.json says when and why), 4 if the
    results could not be written (nothing half-written is left)."""
    from ..analysis.io import check_out_dir, write_run
    from ..errors import OutputError

    try:
        sc = resolve(scenario)
        changes = {}
        if seed is not None:
            changes["seed"] = seed
        if duration is not None:
            changes["duration_s"] = duration
        if no_wind:
            changes["wind.enabled"] = False
        if no_noise:
            changes["noise.enabled"] = False
        if changes:
            sc = sc.with_(**changes)
        check_fault_onsets(sc)
        if animate:
            check_animation(sc)
        check_budget(sc)
        check_design(sc)
        out = Path(out) if out is not None else Path("out") / sc.name
        check_out_dir(out, overwrite=overwrite)  # last: it creates the parent folder
    except ConfigError as exc:
        fail_invalid(exc)
    res = fly_interruptibly(sc, on_start=lambda: typer.echo(
        f"flying {sc.name} for {sc.duration_s:g} s at dt = {sc.dt_s:g} s (seed {sc.seed}) ..."))
    try:
        m = write_run(res, out, plots=not no_plots, overwrite=overwrite)
    except ConfigError as exc:  # the folder appeared while flying
        fail_invalid(exc)
    except OutputError as exc:
        from . import fail_output

        fail_output(exc)
    typer.echo(f"  {'completed' if res.completed else ('interrupted' if res.partial else 'DIVERGED')} in "
               f"{res.wall_time_s:.3f} s "
               f"({res.steps / max(res.wall_time_s, 1e-9) * sc.dt_s:.0f}x real time); mode {m['mode']}")
    if res.partial:
        typer.echo(f"  INTERRUPTED at t = {res.steps * sc.dt_s:.3f} s: partial results (metrics.json: partial = true)",
                   err=True)
        typer.echo(f"  wrote {out}/")
        raise typer.Exit(EXIT_INTERRUPTED)
    if res.completed and m["position_rms_error_m"] is None:
        typer.echo(f"  the run ends before the climb does (t < "
                   f"{res.scenario.after_s or res.scenario.trajectory.climb_s:g} s): "
                   "no after-climb metrics")
    elif res.completed:
        from ..sim.registry import diag_names

        (d0, u0), (d1, u1) = diag_names(res.scenario.controller.kind)
        typer.echo(f"  position RMS {_fmt(m['position_rms_error_m'], '.4f')} m, tilt RMS "
                   f"{_fmt(m['tilt_rms_deg'], '.2f')} deg, {d0} max {_fmt(m['inner_s_max'], '.3g')}"
                   f"{' ' + u0 if u0 else ''}, {d1} max {_fmt(m['outer_s_max'], '.3g')}{' ' + u1 if u1 else ''} "
                   "(after the climb; diagnostics from the measured state)")
    else:
        typer.echo(f"  stopped at t = {res.failure['time_s']:.3f} s: {res.failure['reason']}", err=True)
    if m.get("non_finite"):
        typer.echo(f"  non-finite metrics written as null: {', '.join(m['non_finite'])}", err=True)
    typer.echo(f"  wrote {out}/")
    if animate and res.log.shape[0] > 0:
        from rich.progress import Progress

        from ..analysis.animate import animate_run

        from ..errors import OutputError
        from . import fail_output

        try:
            with Progress() as prog:
                task = prog.add_task("animating", total=None)
                path = animate_run(out, out / "flight.mp4",
                                   progress=lambda d, n: prog.update(task, completed=d, total=n))
        except OutputError as exc:
            fail_output(exc)
        except KeyboardInterrupt:
            typer.echo(f"  interrupted: {out}/flight.mp4 not written (the run folder is complete)", err=True)
            raise typer.Exit(EXIT_INTERRUPTED) from None
        typer.echo(f"  wrote {path}")
    if not res.completed:
        raise typer.Exit(EXIT_DIVERGED)


@app.command()
def reproduce(out: Path = typer.Option(Path("out/reproduce"), "--out", help="output folder"),
              seeds: int = typer.Option(5, "--seeds", help="seeds per case for the robustness check")) -> None:
    """Fly the five cases with the defaults and the paper option plus the demonstrations; write report.md."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from ..analysis.report import reproduce as _reproduce

    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                  TimeElapsedColumn()) as prog:
        task = prog.add_task("reproduce", total=1)

        def cb(i, n, name):
            prog.update(task, total=n, completed=i, description=f"flying {name}")

        try:
            metrics = _reproduce(out, progress=cb, seeds=seeds)
        except KeyboardInterrupt:
            prog.stop()
            typer.echo(f"interrupted: the run folders finished in {out} are whole; report.md is not written",
                       err=True)
            raise typer.Exit(EXIT_INTERRUPTED) from None
    ok = sum(1 for k, m in metrics.items() if m["completed"])
    typer.echo(f"{ok}/{len(metrics)} runs completed; report: {out / 'report.md'}")


@app.command()
def design(scenario: str = typer.Argument("case1", help="scenario whose controller to design"),
           as_json: bool = typer.Option(False, "--json", help="print JSON")) -> None:
    """Print the controller's design: for the SMC, M, P2, Phi and the eigenvalues of A11_hat for the
    inner and outer loops (Table 3). Any kind whose module has the hooks design_report (a JSON-able
    dict) and design_text (the same for a reader) prints its own."""
    from ..sim.registry import kind_module

    try:
        sc = resolve(scenario)
        mod = kind_module("controller", sc.controller.kind)
        if not hasattr(mod, "design_report"):
            raise ConfigError(f"scenario '{sc.name}' has controller.kind = {sc.controller.kind!r}, which has no "
                              "design to print (its module declares no design_report)", field="controller.kind",
                              value=sc.controller.kind)
        data = mod.design_report(sc.controller)
    except ConfigError as exc:
        fail_invalid(exc)
    if as_json:
        typer.echo(json.dumps(data, indent=2))
        return
    typer.echo(mod.design_text(sc.controller))
