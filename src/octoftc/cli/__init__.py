"""The ``octoftc`` command line (Typer). Sub-commands live one per module in this package.

Exit codes: 0 success; 2 invalid input (the message names the field); 3 a run diverged.
"""

from __future__ import annotations

import sys

import typer

from ..errors import ConfigError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Fault-tolerant sliding-mode flight control of multirotor UAVs (octoftc).")



@app.callback()
def _root() -> None:
    """Fault-tolerant sliding-mode flight control of multirotor UAVs (octoftc)."""


EXIT_INVALID = 2
EXIT_DIVERGED = 3


def fail_invalid(exc: Exception) -> None:
    typer.echo(f"error: {exc}", err=True)
    raise typer.Exit(EXIT_INVALID)


def _register() -> None:
    from . import run, sweep, trim, wind  # noqa: F401  (each module registers its commands on `app`)


def main(argv: list[str] | None = None) -> int:
    _register()
    try:
        app(args=argv, standalone_mode=True)
    except ConfigError as exc:
        typer.echo(f"error: {exc}", err=True)
        return EXIT_INVALID
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
