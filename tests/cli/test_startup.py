"""Start-up (issue 23, item 3): the CLI's light commands do not import the simulation stack.

``octoftc --help``, every ``octoftc <command> --help`` and ``octoftc cases`` run in a fresh
interpreter; after them, neither Numba (nor llvmlite) nor the closed loop, the engine or the
stage registry may have been imported. The package root and the CLI import their heavy parts
on first use (``octoftc.__getattr__``, function-local imports in the commands), and ``cases``
reads the built-ins' tables instead of building each scenario (which imports every kind).
Wall times: docs/benchmarks/startup.md.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from octoftc.scenarios.builtin import builtin_names, builtin_scenario, builtin_summary

#: What a light command must not import.
HEAVY = ("numba", "llvmlite", "octoftc.sim.loop", "octoftc.sim.engine", "octoftc.sim.registry", "octoftc._numba")

_PROBE = """
import contextlib, io, json, sys
from octoftc.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    rc = main(sys.argv[1:])
print(json.dumps({"rc": rc, "out": out.getvalue(), "modules": sorted(sys.modules)}))
"""


def _probe(*args: str) -> dict:
    r = subprocess.run([sys.executable, "-c", _PROBE, *args], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.splitlines()[-1])


def _commands() -> list[str]:
    from octoftc.cli import _register, app
    import typer

    _register()
    group = typer.main.get_command(app)
    return list(group.list_commands(None))


@pytest.mark.parametrize("args", [("--help",), ("cases",)] + [(c, "--help") for c in _commands()],
                         ids=lambda a: " ".join(a))
def test_light_commands_do_not_import_the_simulation_stack(args):
    res = _probe(*args)
    assert res["rc"] == 0
    loaded = [m for m in HEAVY if m in res["modules"]]
    assert not loaded, f"`octoftc {' '.join(args)}` imported {loaded}"


def test_cases_lists_every_builtin_as_built():
    """``octoftc cases`` prints, for each built-in, the effectiveness and description of the
    scenario that ``builtin_scenario`` builds (its light table cannot drift from it)."""
    res = _probe("cases")
    lines = res["out"].splitlines()
    assert len(lines) == len(builtin_names())
    for name, line in zip(builtin_names(), lines):
        sc = builtin_scenario(name)
        assert builtin_summary(name) == (sc.faults.effectiveness, sc.description), name
        assert line == f"{name:15s} W = {sc.faults.effectiveness}  {sc.description}"


def test_the_package_root_is_light_and_its_names_load_on_first_use():
    code = f"""
import json, sys
heavy = lambda: [m for m in {HEAVY!r} if m in sys.modules]
import octoftc
seen = {{"import": heavy()}}
octoftc.load_vehicle("storm8")
seen["load_vehicle"] = heavy()
octoftc.Simulator
seen["Simulator"] = heavy()
print(json.dumps(seen))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    seen = json.loads(r.stdout.splitlines()[-1])
    assert seen["import"] == [] and seen["load_vehicle"] == []  # `import octoftc` and the vehicle records
    assert {"numba", "octoftc.sim.engine"} <= set(seen["Simulator"])  # the engine once a simulator is asked for
