"""``octoftc wind``: sample the Dryden turbulence, write CSV + JSON, plot it (Fig. 3 style)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Optional

import typer

from ..errors import ConfigError, OutputError
from . import app, fail_invalid, fail_output

if TYPE_CHECKING:  # numpy is imported where it is used: `octoftc --help` does not load it
    import numpy as np

CSV_COLUMNS = ("t_s", "u_mps", "v_mps", "w_mps", "p_radps", "q_radps", "r_radps")
#: Largest record the command will hold in memory (samples).
MAX_SAMPLES = 50_000_000
PLOT_SUFFIXES = (".png", ".pdf", ".svg")
OPTION_OF_FIELD = {"preset": "--preset", "altitude_m": "--altitude", "airspeed_mps": "--airspeed",
                   "span_m": "--span", "spec": "--spec", "duration_s": "--duration", "dt_s": "--dt",
                   "seed": "--seed", "out": "--out", "plot": "--plot"}

def check_writable(path: Path, option: str) -> None:
    """ConfigError (exit 2) unless ``path``'s folder exists or can be created and is writable."""
    import os

    try:
        if path.is_dir():
            raise ConfigError(f"wind: option {option} '{path}' is a folder: give a file name", field=option,
                              value=str(path))
        path.parent.mkdir(parents=True, exist_ok=True)
        if not os.access(path.parent, os.W_OK | os.X_OK):
            raise PermissionError(13, "Permission denied", str(path.parent))
        if len(path.name.encode()) > 250:
            raise OSError(36, "File name too long", str(path))
    except OSError as exc:
        raise ConfigError(f"wind: option {option} '{path}' cannot be written: {exc.strerror or exc}", field=option,
                          value=str(path)) from None


def atomic_write(path: Path, write) -> None:
    """``write(tmp)`` then rename ``tmp`` onto ``path``; OutputError (exit 4) naming the path."""
    import os
    import uuid

    tmp = path.with_name(f".{path.name}.tmp-{uuid.uuid4().hex[:8]}{path.suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"wind: cannot write '{path}': {exc.strerror or exc}", path=path) from None
    finally:
        tmp.unlink(missing_ok=True)


def write_csv(path: Path, t: np.ndarray, y: np.ndarray) -> None:
    """Write ``t`` (N,) and ``y`` (N, 6) with the header :data:`CSV_COLUMNS`."""
    import numpy as np

    data = np.column_stack([t, y])
    np.savetxt(path, data, delimiter=",", header=",".join(CSV_COLUMNS), comments="", fmt="%.12g")


def plot_wind(path: Path, t: np.ndarray, y: np.ndarray, title: str) -> None:
    """Six panels like the paper's Fig. 3: u, v, w [m/s] left, p, q, r [deg/s] right."""
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 2, figsize=(10, 6.5), sharex=True)
    labels_lin = ("u (x)", "v (y)", "w (z)")
    labels_ang = ("p (about x)", "q (about y)", "r (about z)")
    for i in range(3):
        ax = axes[i, 0]
        ax.plot(t, y[:, i], lw=0.8, color="C0")
        ax.set_ylabel(f"{labels_lin[i]} [m/s]")
        ax.grid(alpha=0.3)
        ax = axes[i, 1]
        ax.plot(t, np.degrees(y[:, 3 + i]), lw=0.8, color="C3")
        ax.set_ylabel(f"{labels_ang[i]} [deg/s]")
        ax.grid(alpha=0.3)
    axes[2, 0].set_xlabel("t [s]")
    axes[2, 1].set_xlabel("t [s]")
    axes[0, 0].set_title("gust velocity (turbulence frame)")
    axes[0, 1].set_title("gust angular rate")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def summary_lines(spec, y: np.ndarray) -> list[str]:
    import numpy as np

    from ..environment.dryden import dryden_variance

    sig = np.sqrt(dryden_variance(spec))
    lines = [f"Dryden {spec.spec}: sigma_u,v,w = {spec.sigma_u_mps:.4g}, {spec.sigma_v_mps:.4g}, "
             f"{spec.sigma_w_mps:.4g} m/s; L_u,v,w = {spec.length_u_m:.4g}, {spec.length_v_m:.4g}, "
             f"{spec.length_w_m:.4g} m; V = {spec.airspeed_mps:.4g} m/s; b = {spec.span_m:.4g} m",
             f"{'channel':8s} {'sigma (spec)':>13s} {'std (sample)':>13s} {'peak |.|':>10s}  unit"]
    for i, name in enumerate(("u", "v", "w", "p", "q", "r")):
        k = 1.0 if i < 3 else math.degrees(1.0)
        unit = "m/s" if i < 3 else "deg/s"
        lines.append(f"{name:8s} {sig[i] * k:13.4g} {np.std(y[:, i]) * k:13.4g} {np.max(np.abs(y[:, i])) * k:10.4g}  "
                     f"{unit}")
    lines.append(f"peak gust (max over u, v, w) = {np.max(np.abs(y[:, :3])):.3f} m/s; "
                 f"peak rate (max over p, q, r) = {math.degrees(np.max(np.abs(y[:, 3:]))):.2f} deg/s")
    return lines


@app.command("wind")
def wind(
    preset: str = typer.Option("paper-indoor", "--preset",
                               help="paper-indoor | light | moderate | severe | none"),
    altitude: Optional[float] = typer.Option(None, "--altitude", help="altitude above ground [m] (3.048-304.8)"),
    airspeed: Optional[float] = typer.Option(None, "--airspeed",
                                             help="V: speed relative to the mean air [m/s] (default: preset's)"),
    span: Optional[float] = typer.Option(None, "--span", help="b: span of the rate filters [m]"),
    spec: Optional[str] = typer.Option(None, "--spec", help="MIL-F-8785C (default) | MIL-HDBK-1797"),
    duration: float = typer.Option(65.0, "--duration", help="record length [s]"),
    dt: float = typer.Option(0.001, "--dt", help="step [s]"),
    seed: int = typer.Option(0, "--seed", help="seed of numpy.random.default_rng (>= 0)"),
    out: Optional[Path] = typer.Option(None, "--out", help="CSV file (a .json with the resolved spec beside it)"),
    plot: Optional[Path] = typer.Option(None, "--plot", help="figure file (.png, .pdf, .svg)"),
) -> None:
    """Sample Dryden turbulence (u, v, w, p, q, r) and print sigma and peaks."""
    import numpy as np

    from ..environment.dryden import dryden_preset, simulate_dryden

    try:
        if seed < 0:
            raise ConfigError(f"wind: field 'seed' = {seed!r} is invalid: must be an integer >= 0",
                              field="seed", value=seed)
        if out is not None and out.suffix.lower() != ".csv":
            raise ConfigError(f"wind: field 'out' = '{out}' is invalid: must be a .csv file name (the resolved "
                              f"spec goes to the .json beside it)", field="out", value=str(out))
        if plot is not None and plot.suffix.lower() not in PLOT_SUFFIXES:
            raise ConfigError(f"wind: field 'plot' = '{plot}' is invalid: must end in one of "
                              f"{', '.join(PLOT_SUFFIXES)}", field="plot", value=str(plot))
        for name, v in (("dt_s", dt), ("duration_s", duration)):
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"wind: field '{name}' = {v!r} is invalid: must be a finite number > 0 [s]",
                                  field=name, value=v)
        if duration / dt + 1 > MAX_SAMPLES:
            raise ConfigError(f"wind: field 'duration_s' = {duration!r} with dt_s = {dt!r} gives "
                              f"{duration / dt + 1:.3g} samples; at most {MAX_SAMPLES:.3g} are allowed",
                              field="duration_s", value=duration)
        for opt, path in (("--out", out), ("--plot", plot)):
            if path is not None:
                check_writable(path, opt)
        resolved = dryden_preset(preset, altitude_m=altitude, airspeed_mps=airspeed, span_m=span, spec=spec)
        t, y = simulate_dryden(resolved, duration, dt, np.random.default_rng(seed))
    except ConfigError as exc:
        flag = OPTION_OF_FIELD.get(exc.field or "")
        if flag:
            exc = ConfigError(f"{exc} (option {flag})", field=exc.field, value=exc.value)
        fail_invalid(exc)
        return

    for line in summary_lines(resolved, y):
        typer.echo(line)
    try:
        if out is not None:
            atomic_write(out, lambda p: write_csv(p, t, y))
            side = out.with_suffix(".json")
            atomic_write(side, lambda p: p.write_text(json.dumps(resolved.to_dict(), indent=2) + "\n"))
            typer.echo(f"wrote {out} and {side}")
        if plot is not None:
            title = (f"Dryden '{preset}' ({resolved.spec}, V = {resolved.airspeed_mps:.3g} m/s, "
                     f"b = {resolved.span_m:.3g} m), seed {seed}, dt = {dt:g} s")
            atomic_write(plot, lambda p: plot_wind(p, t, y, title))
            typer.echo(f"wrote {plot}")
    except OutputError as exc:
        fail_output(exc)
