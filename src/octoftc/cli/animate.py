"""``octoftc animate RUN_DIR``: an MP4 or GIF of a run folder (docs/animation.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import ConfigError, OutputError
from . import EXIT_INTERRUPTED, app, fail_invalid, fail_output


@app.command()
def animate(
    run_dir: Path = typer.Argument(..., help="folder written by `octoftc run` (timeseries.nc, scenario.toml)"),
    out: Optional[Path] = typer.Option(None, "--out", help="flight.mp4 (H.264) or flight.gif (default: "
                                       "RUN_DIR/flight.mp4)"),
    fps: float = typer.Option(30.0, "--fps", help="video frames per second (1..120)"),
    speed: float = typer.Option(1.0, "--speed", help="simulated seconds per video second (2 = twice as fast)"),
    t_from: Optional[float] = typer.Option(None, "--from", help="start time, s (default: the start of the log)"),
    t_to: Optional[float] = typer.Option(None, "--to", help="end time, s (default: the end of the log)"),
    follow: bool = typer.Option(False, "--follow", help="the view follows the vehicle (a cube of 4 arm lengths) "
                                "instead of a fixed box around the window's path"),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar"),
) -> None:
    """Animate a run folder as an MP4 or GIF (vehicle in 3-D, paths, mode and FDI report).

    Draws the arms, the rotor discs shaded by speed, the failed rotors stopped and marked, the
    thrust arrows, the desired and the flown path, and the time, mode and FDI report.
    Renders headless (matplotlib Agg); needs the `anim` extra (imageio-ffmpeg, Pillow).
    Exit codes: 0 written; 2 a bad option or run folder (the message names it; nothing
    written); 4 --out cannot be written (named); 130 interrupted (nothing written: the video is
    rendered into a temporary file beside --out and renamed onto it when complete)."""
    import time

    from ..analysis.animate import animate_run

    out = out if out is not None else run_dir / "flight.mp4"
    prog = None
    cb = None
    if not quiet:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, \
            TimeRemainingColumn

        prog = Progress(TextColumn("rendering"), BarColumn(), MofNCompleteColumn(), TextColumn("frames"),
                        TextColumn("{task.fields[rate]}"), TimeElapsedColumn(), TextColumn("ETA"),
                        TimeRemainingColumn(), console=Console(stderr=True))
        task = None
        t_start = [0.0]

        def cb(done, total):
            nonlocal task
            if task is None:
                prog.start()
                task = prog.add_task("render", total=total, rate="")
                t_start[0] = time.perf_counter()
            dt = time.perf_counter() - t_start[0]
            prog.update(task, completed=done, rate=f"{done / dt:.1f} frames/s" if dt > 0 else "")

    import signal

    def _raise_interrupt(signum, frame):  # SIGTERM -> the same clean stop as Ctrl-C
        raise KeyboardInterrupt

    t0 = time.perf_counter()
    old = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        path = animate_run(run_dir, out, fps=fps, speed=speed, t_from=t_from, t_to=t_to, follow=follow,
                           progress=cb)
    except (ConfigError, OutputError, KeyboardInterrupt) as exc:
        if prog is not None:
            prog.stop()
        if isinstance(exc, KeyboardInterrupt):  # the temporary file is removed; a previous --out stays whole
            typer.echo(f"interrupted: {out} was not written (a previous file there is unchanged)", err=True)
            raise typer.Exit(EXIT_INTERRUPTED) from None
        (fail_output if isinstance(exc, OutputError) else fail_invalid)(exc)
    finally:
        signal.signal(signal.SIGTERM, old)
    if prog is not None:
        prog.stop()
    size = path.stat().st_size
    typer.echo(f"wrote {path} ({size / 1e6:.2f} MB) in {time.perf_counter() - t0:.1f} s")
