"""``octoftc design-table``: build ahead the per-set design table a scenario flies with in flight.

See :mod:`octoftc.sim.design_table` and docs/spinning.md, "In-flight reconfiguration".
"""

from __future__ import annotations

import time

import typer

from . import app, fail_invalid, resolve


@app.command("design-table")
def design_table_cmd(
    scenario: str = typer.Argument("case1", help="built-in name or scenario TOML whose design options are used"),
    vehicle: str = typer.Option(None, "--vehicle", help="vehicle preset or file (default: the scenario's)"),
    controller: str = typer.Option("auto", "--controller", help="controller kind (default auto: the in-flight "
                                   "configuration)"),
    allocation: str = typer.Option(None, "--allocation", help="allocation kind (default: the scenario's)"),
    rotor_speed_max: float = typer.Option(None, "--rotor-speed-max", help="rotor limit [rpm] (default: the "
                                          "scenario's or the vehicle's)"),
) -> None:
    """Design every entry (each of the 2^n - 1 healthy sets) and keep it in the disk cache.

    A run looks its reported sets up in this table in flight. Entries missing from it are designed
    when first reported, so building the table ahead only saves that time; the flights are the
    same either way. The table is keyed by the design options (vehicle, rotor limit, geometry, dt,
    controller, allocation, modes, limits), not by any run's faults.
    """
    from ..errors import ConfigError
    from ..sim.engine import prepare

    try:
        sc = resolve(scenario)
        changes = {"controller": {"kind": controller}}
        if vehicle is not None:
            changes["vehicle"] = vehicle
        if allocation is not None:
            changes["allocation"] = {"kind": allocation}
        if rotor_speed_max is not None:
            changes["limits.rotor_speed_max_rpm"] = rotor_speed_max
        sc = sc.with_(**{"faults.events": [], "faults.effectiveness": None, **changes})
        prep = prepare(sc)
    except ConfigError as exc:
        fail_invalid(exc)
    table = prep.table
    if table is None:
        typer.echo(f"controller {sc.controller.kind!r} with allocation {sc.allocation.kind!r} and modes.select "
                   f"{sc.modes.select!r} designs nothing per set: no table to build")
        return
    n_sets = 2 ** table.n - 1
    t0 = time.perf_counter()

    def progress(s: int) -> None:
        if s % 16 == 0 or s == n_sets:
            el = time.perf_counter() - t0
            typer.echo(f"  {s}/{n_sets} sets ({el:.0f} s)", err=True)

    built = table.build_all(progress)
    designed = sum(1 for s in range(1, n_sets + 1) if (table.entry(s).get("controller") is not None))
    typer.echo(f"design table {table.key} ({prep.vehicle.name}, {n_sets} sets): {built} designed now, "
               f"{n_sets - built} already on disk; {designed} sets have a yaw-free design; folder {table.folder}")
