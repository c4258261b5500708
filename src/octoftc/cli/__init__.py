"""The ``octoftc`` command line (Typer). Sub-commands live one per module in this package.

Exit codes (docs/cli.md lists what is left on disk for each): 0 success; 2 invalid input
(the message names the field or option; nothing is written); 3 a run diverged (its results
are written); 4 an output could not be written (the message names the path; nothing
half-written is left); 130 interrupted (a sweep keeps its finished chunks).
"""

from __future__ import annotations

import sys

import typer

from ..errors import ConfigError, OutputError

# rich_markup_mode=None: Click's plain help, which refills each paragraph of a docstring to the
# terminal's width. Rich's (Typer's default) kept the docstrings' hard line breaks and wrapped
# each line again (lines broken mid-sentence at 80 columns), read "[s]" and "[default: 1]" in
# the help texts as markup and dropped them, and cost 0.2 s of imports on every start
# (tests/cli/test_cli_help.py).
app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, rich_markup_mode=None,
                  help="Fault-tolerant sliding-mode flight control of multirotor UAVs (octoftc).")



@app.callback()
def _root() -> None:
    """Fault-tolerant sliding-mode flight control of multirotor UAVs (octoftc)."""


EXIT_INVALID = 2
EXIT_DIVERGED = 3
EXIT_OUTPUT = 4
EXIT_INTERRUPTED = 130


def fail_invalid(exc: Exception) -> None:
    typer.echo(f"error: {exc}", err=True)
    raise typer.Exit(EXIT_INVALID)


def fail_output(exc: Exception) -> None:
    typer.echo(f"error: {exc}", err=True)
    raise typer.Exit(EXIT_OUTPUT)


def resolve(scenario: str):
    """``resolve_scenario`` for the CLI: a name the file system refuses (too long, ...) is a
    ConfigError naming the argument, not an OSError."""
    from ..scenarios.builtin import resolve_scenario

    try:
        return resolve_scenario(scenario)
    except OSError as exc:
        raise ConfigError(f"scenario {scenario[:60]!r}{'...' if len(scenario) > 60 else ''}: not a built-in name and "
                          f"not a readable file ({exc.strerror or exc})", field="scenario", value=scenario) from None


def _register() -> None:
    from . import animate, compare, design_table, run, sweep, sweep_report, trim, wind  # noqa: F401  (each module registers its commands on `app`)


def main(argv: list[str] | None = None) -> int:
    _register()
    try:
        app(args=argv, standalone_mode=True)
    except ConfigError as exc:
        typer.echo(f"error: {exc}", err=True)
        return EXIT_INVALID
    except OutputError as exc:
        typer.echo(f"error: {exc}", err=True)
        return EXIT_OUTPUT
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
