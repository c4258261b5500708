"""``octoftc sweep-report DIR``: the interactive HTML report of a sweep (docs/campaigns.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import ConfigError, OutputError
from . import app, fail_invalid, fail_output


@app.command("sweep-report")
def sweep_report(
    directory: Path = typer.Argument(..., help="a sweep's output folder (--out of `octoftc sweep`)"),
    out: Optional[Path] = typer.Option(None, "--out", help="the HTML file (default: DIR/report.html)"),
    cdn: bool = typer.Option(False, "--cdn", help="link plotly.js from its CDN (smaller file, needs the network) "
                             "instead of embedding it"),
) -> None:
    """Write a sweep's interactive report: one self-contained HTML file (plotly).

    The survivability map with a tooltip per set, the error distributions by set size with
    filters, and the command that reflies each set.

    Needs the `report` extra (plotly). Works offline unless --cdn."""
    from ..campaign.report_html import write_sweep_report

    try:
        path = write_sweep_report(directory, out, cdn=cdn)
    except ConfigError as exc:
        fail_invalid(exc)
    except OutputError as exc:
        fail_output(exc)
    typer.echo(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB{', plotly.js from the CDN' if cdn else ''})")
