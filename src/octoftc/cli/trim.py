"""``octoftc trim``: hover equilibria of a fault set (level, level-spinning, relaxed, none).

See :mod:`octoftc.plant.equilibria` and docs/spinning.md.
"""

from __future__ import annotations

import collections
import json
import math
import time
from typing import Optional

import typer

from ..errors import ConfigError, ShapeError
from . import app, fail_invalid


#: The smallest effectiveness level ``trim`` analyses: below it a rotor is as good as failed
#: (its hover speed is over 30 times the healthy one) and the trim problems lose their
#: numerical meaning (overflow warnings, a class "none" where a hover exists).
LEVEL_MIN = 1e-3

#: The most hover analyses (sets x levels) of one ``trim`` call: 255 sets x 16 levels of the
#: storm8; ``--healthy all`` of a 16-rotor vehicle (65 535 sets) would run for hours.
ANALYSES_MAX = 4096


def _effectiveness_levels(text: str | None) -> list[float]:
    if text is None:
        return [1.0]
    out = []
    for raw in text.split(","):
        try:
            v = float(raw)
        except ValueError:
            raise ConfigError(f"invalid trim option --effectiveness = {raw.strip()!r}: not a number; give levels in "
                              f"[{LEVEL_MIN:g}, 1], comma separated", field="--effectiveness",
                              value=raw.strip()) from None
        if not (LEVEL_MIN <= v <= 1.0):
            raise ConfigError(f"invalid trim option --effectiveness = {v!r}: outside [{LEVEL_MIN:g}, 1] (below "
                              f"{LEVEL_MIN:g} a rotor is as good as failed: mark it 0 in the mask)",
                              field="--effectiveness", value=v)
        if v in out:
            raise ConfigError(f"invalid trim option --effectiveness = {text!r}: {v:g} is given more than once",
                              field="--effectiveness", value=text)
        out.append(v)
    return out


def _finite(v: float):
    return v if math.isfinite(v) else None


def _fmt_rpm(speeds) -> str:
    return " ".join(f"{s:.0f}" for s in speeds)


#: The tilt at which the spin-up estimate is quoted [deg]: the scenarios' default tilt bound.
SPIN_UP_TILT_DEG = 60.0


def _spin_up_line(b) -> str:
    if b.ratio <= 0:
        return "  spin-up from a level start: no tilt forced (a command with no lateral moment exists)"
    return (f"  spin-up from a level start: tilt >= {b.ratio:.2f} x the yaw angle, so {SPIN_UP_TILT_DEG:g} deg of "
            f"tilt after {b.yaw_at_tilt_deg(SPIN_UP_TILT_DEG):.1f} deg of yaw (estimate; neglected gyroscopic "
            f"term {100 * b.neglected_at_tilt(SPIN_UP_TILT_DEG):.0f}% there): it needs a spinning launch "
            "(initial.state = relaxed-hover)")


def _lines(label: str, a, b=None) -> list[str]:
    out = [f"{label}: class {a.hover_class}"]
    if a.level is not None:
        out.append(f"  (a) level hover, no yaw: rotor speeds [rpm] {_fmt_rpm(a.level.rotor_speed_rpm)}")
    else:
        if a.level_without_margin is not None:
            out.append(f"  (a) level hover, no yaw: not holdable (roll/pitch margin "
                       f"{max(a.level_margin_Nm, 0.0) + 0.0:.3g} N m: the "
                       f"trim {_fmt_rpm(a.level_without_margin.rotor_speed_rpm)} rpm lies on the boundary of the "
                       "attainable moments)")
        else:
            out.append("  (a) level hover, no yaw: none")
    if a.spinning is not None:
        s = a.spinning
        out.append(f"  (b) level hover, spinning: r = {math.degrees(s.yaw_rate_radps):+.1f} deg/s, N = "
                   f"{s.wrench[3]:+.4f} N m, rotor speeds [rpm] {_fmt_rpm(s.rotor_speed_rpm)}")
    else:
        out.append("  (b) level hover, spinning: none" + (" (the level hover needs no spin)" if a.level else ""))
    if a.relaxed:
        out.append(f"  (c) relaxed hovers ({len(a.relaxed)}, least tilt first):")
        for h in a.relaxed:
            nx, ny, nz = h.axis
            out.append(f"      tilt {h.tilt_deg:6.2f} deg  spin {h.spin_dps:+8.1f} deg/s  n = ({nx:+.3f}, {ny:+.3f}, "
                       f"{nz:+.3f})  orbit {1000 * h.orbit_radius_m:.1f} mm  rotor speeds [rpm] "
                       f"{_fmt_rpm(h.rotor_speed_rpm)}")
    else:
        out.append("  (c) relaxed hovers: none")
    if b is not None:
        out.append(_spin_up_line(b) if a.hover_class != "none" else
                   "  spin-up from a level start: no hover within the limits to spin up to")
    return out


@app.command("trim")
def trim(
    healthy: str = typer.Option(..., "--healthy", help="MASK (n chars 0/1, char i = rotor i+1), caseN, size:K or "
                                "all; comma separated. More than one set prints the class counts."),
    vehicle: str = typer.Option("storm8", "--vehicle", help="preset (storm8, quad-x, hexa) or a .toml file"),
    effectiveness: Optional[str] = typer.Option(None, "--effectiveness", help="levels L in (0, 1]: healthy rotors "
                                                "get L, failed 0; comma separated [default: 1]"),
    rotor_speed_max: Optional[float] = typer.Option(None, "--rotor-speed-max",
                                                    help="rotor speed limit [rpm] [default: the vehicle's]"),
    geometry: str = typer.Option("ring", "--geometry", help="ring | printed"),
    as_json: bool = typer.Option(False, "--json", help="print JSON instead of text"),
) -> None:
    """Level hover, level hover while spinning, and relaxed hovers (Mueller & D'Andrea) of a fault set."""
    from ..campaign.spec import parse_healthy
    from ..plant.equilibria import HOVER_CLASSES, analyse_hover, spin_up_tilt
    from ..plant.vehicle import load_vehicle

    try:
        veh = load_vehicle(vehicle)
        if rotor_speed_max is not None:
            from ..plant.vehicle import ROTOR_SPEED_LIMIT_RPM, ROTOR_SPEED_MIN_RPM

            if not (math.isfinite(rotor_speed_max) and ROTOR_SPEED_MIN_RPM <= rotor_speed_max <= ROTOR_SPEED_LIMIT_RPM):
                raise ConfigError(f"invalid trim option --rotor-speed-max = {rotor_speed_max!r}: must be a number of "
                                  f"rpm in [{ROTOR_SPEED_MIN_RPM:g}, {ROTOR_SPEED_LIMIT_RPM:g}]",
                                  field="--rotor-speed-max", value=rotor_speed_max)
            veh = veh.replace(rotor_speed_max_rpm=float(rotor_speed_max))
        levels = _effectiveness_levels(effectiveness)
        from ..plant.geometry import GEOMETRY_VARIANTS

        if geometry not in GEOMETRY_VARIANTS:  # was "geometry variant 'Ring' is not known", naming no option
            raise ConfigError(f"invalid trim option --geometry = {geometry!r}: known: {', '.join(GEOMETRY_VARIANTS)}",
                              field="--geometry", value=geometry)
        if geometry == "printed" and veh.n_rotors != 8:
            raise ConfigError(f"invalid trim option --geometry = 'printed': the printed B_Omega of eq. (7) exists only "
                              f"for 8 rotors, the vehicle '{veh.name}' has {veh.n_rotors}; give --geometry ring",
                              field="--geometry", value=geometry)
        sets = parse_healthy(healthy, veh.n_rotors, command="trim")
        n_todo = len(sets) * len(levels)
        if n_todo > ANALYSES_MAX:
            raise ConfigError(f"invalid trim option --healthy = {healthy!r}: {len(sets)} set(s) x {len(levels)} "
                              f"level(s) = {n_todo} hover analyses, more than {ANALYSES_MAX} (about "
                              f"{n_todo * 0.02 * (veh.n_rotors / 8) ** 2 / 60:.0f} min or more); give size:K, masks "
                              "or fewer levels", field="--healthy", value=healthy)
        results = []
        many = n_todo > 1
        t_last = time.perf_counter()
        for label, base in sets:
            for lev in levels:
                w = [lev * v for v in base]
                a = analyse_hover(veh, w, geometry=geometry, relaxed="if-needed" if many else "always")
                results.append((label if len(levels) == 1 else f"{label}@{lev:g}", a,
                                spin_up_tilt(veh, w, geometry)))
                if time.perf_counter() - t_last > 2.0:  # progress on stderr for long calls
                    t_last = time.perf_counter()
                    typer.echo(f"  analysed {len(results)} of {n_todo} ...", err=True)
    except (ConfigError, ShapeError) as exc:
        fail_invalid(exc)
        return
    lim = "none" if veh.rotor_speed_max_rpm is None else f"{veh.rotor_speed_max_rpm:g} rpm"
    if as_json:
        doc = {"vehicle": veh.name, "rotor_speed_max_rpm": veh.rotor_speed_max_rpm,
               "sets": [dict(label=lab, **a.to_dict(),
                             spin_up={"ratio": _finite(b.ratio), "direction": b.direction.tolist(),
                                      "yaw_at_tilt_deg": _finite(b.yaw_at_tilt_deg(SPIN_UP_TILT_DEG)),
                                      "tilt_deg": SPIN_UP_TILT_DEG})
                        for lab, a, b in results]}
        if many:
            doc["counts"] = dict(collections.Counter(a.hover_class for _, a, _ in results))
        typer.echo(json.dumps(doc, indent=1))
        return
    typer.echo(f"vehicle {veh.name}, rotor speed limit {lim}, m g = {veh.weight_N:.4f} N")
    if not many:
        for line in _lines(*results[0]):
            typer.echo(line)
        return
    cnt = collections.Counter(a.hover_class for _, a, _ in results)
    for lab, a, b in results:
        h = a.best_relaxed
        extra = ""
        if a.hover_class == "relaxed":
            extra = (f"  tilt {h.tilt_deg:.1f} deg, spin {h.spin_dps:+.0f} deg/s; from level: {SPIN_UP_TILT_DEG:g} deg "
                     f"tilt after {b.yaw_at_tilt_deg(SPIN_UP_TILT_DEG):.1f} deg of yaw")
        elif a.hover_class == "level-spinning":
            extra = f"  r = {math.degrees(a.spinning.yaw_rate_radps):+.0f} deg/s"
        typer.echo(f"{lab}  {a.hover_class}{extra}")
    typer.echo("counts: " + ", ".join(f"{c} {cnt.get(c, 0)}" for c in HOVER_CLASSES) + f" (of {len(results)})")
