"""Every command's --help reads cleanly at 80 columns (issue 24, item 7).

The docstrings are hard-wrapped at about 95 columns. Rich's help (Typer's default) kept
those line breaks inside a paragraph and wrapped each line again at the terminal width, so
``octoftc sweep --help`` broke lines mid-sentence ("... from the rank of the / healthy /
columns; ..."), and its markup parser ate bracketed text such as ``[s]`` and
``[default: 1]``. The CLI now uses Click's plain help (``rich_markup_mode=None``), which
refills each paragraph. Tested here, for every command, on the rendered help:

* no line is wider than 80 columns;
* it is wrapped greedily: no line is followed by a continuation line whose first word would
  have fitted on it (what double wrapping produces: a short fragment, then more of the
  same sentence);
* every paragraph of the docstring and every option's help text appears in it word for
  word (nothing eaten as markup, nothing cut).
"""

from __future__ import annotations

import inspect
import re

import click
import pytest
import typer
from typer.testing import CliRunner

from octoftc.cli import _register, app

WIDTH = 80


def _commands() -> dict[str, click.Command]:
    _register()
    group = typer.main.get_command(app)
    return {name: group.get_command(None, name) for name in group.list_commands(None)}


COMMANDS = _commands()


def _help(args: list[str]) -> str:
    r = CliRunner().invoke(app, args, prog_name="octoftc", env={"COLUMNS": str(WIDTH)})
    assert r.exit_code == 0, r.output
    return r.output


def _words(text: str) -> str:
    """Whitespace collapsed, and a line broken after a hyphen ("half-" / "written") joined."""
    return re.sub(r"-\s+", "-", " ".join(text.split()))


def _continuation_column(prev: str, line: str) -> int | None:
    """The column where ``line`` continues ``prev``'s text, or None if it starts something new:
    a paragraph line under a paragraph line of the same indentation, or a help-column line
    under an option row whose help text starts at that column."""
    indent = len(line) - len(line.lstrip(" "))
    if not prev.strip() or not line.strip() or line.lstrip().startswith("-"):
        return None
    prev_indent = len(prev) - len(prev.lstrip(" "))
    if prev_indent == indent:
        return indent
    if len(prev) > indent and prev[indent] != " " and prev[indent - 2:indent] == "  ":
        return indent
    return None


def wrapping_faults(text: str, width: int = WIDTH) -> list[str]:
    """Lines of ``text`` wider than ``width``, and lines after which the next line's first word
    would have fitted (greedy wrapping says it would have been put there)."""
    faults = []
    lines = text.splitlines()
    table = False  # under "Options:", "Arguments:" or "Commands:", a line at indent 2 is a new row
    for i, line in enumerate(lines):
        if len(line) > width:
            faults.append(f"line {i + 1} is {len(line)} > {width} columns: {line!r}")
        if line and not line[0].isspace():
            table = line.rstrip().endswith(":") and not line.startswith("Usage:")
            continue
        if table and len(line) - len(line.lstrip(" ")) == 2:
            continue
        if i and _continuation_column(lines[i - 1], line) is not None:
            prev = lines[i - 1].rstrip()
            first = line.split()[0]
            if len(prev) + 1 + len(first) <= width - 2:  # Click wraps at width - 2
                faults.append(f"line {i}: {prev!r} is followed by {line.strip()!r}, whose first word fits on it "
                              "(double wrapping)")
    return faults


def test_the_property_catches_double_wrapping():
    """The help that Rich rendered for `octoftc sweep` before this fix (issue 24's example)."""
    before = """ Each run is classified before flight (controllable mode from the rank of the
 healthy
 columns; whether non-negative rotor speeds within the limit can hold a level
 hover), then
 flown and measured like `octoftc run`."""
    faults = wrapping_faults(before)
    assert len(faults) == 2 and "'healthy'" not in faults[0] and "columns;" in faults[0]
    refilled = """ Each run is classified before flight (controllable mode from the rank of the
 healthy columns; whether non-negative rotor speeds within the limit can hold
 a level hover), then flown and measured like `octoftc run`."""
    assert wrapping_faults(refilled) == []


def test_the_root_help_lists_every_command():
    text = _help(["--help"])
    assert wrapping_faults(text) == []
    for name in COMMANDS:
        assert re.search(rf"^  {re.escape(name)}\s", text, re.M), name


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_command_help_reads_cleanly_at_80_columns(name):
    text = _help([name, "--help"])
    assert text.startswith(f"Usage: octoftc {name} ")
    faults = wrapping_faults(text)
    assert not faults, f"`octoftc {name} --help` at {WIDTH} columns:\n" + "\n".join(faults) + "\n\n" + text
    flat = _words(text)
    doc = inspect.cleandoc(COMMANDS[name].help or "").partition("\f")[0]
    for para in doc.split("\n\n"):
        assert _words(para) in flat, f"paragraph of the docstring missing or altered in the help: {para!r}"
    for param in COMMANDS[name].params:
        if getattr(param, "help", None):
            assert _words(param.help) in flat, f"help of {param.name} missing or altered: {param.help!r}"
