"""Built-in scenarios: the five cases of Table 4 (with erratum E4), each with the defaults
(``caseN``) and with the paper option (``caseN-paper``), plus the two demonstrations
``case1-literal`` (E7 read literally), ``case3-printed`` (the printed B of eq. 7, E3) and
``case4-clip`` (Case 4 with plain clipping instead of redistribution at the zero-speed bound),
``case5-paper-jr0`` and ``case5-jr0`` (Case 5 on a vehicle with J_r = 0, where the printed
two-rotor law wobbles, D9), and the yaw-free flights of the primary-axis controller
(:data:`SPIN`: ``case4-spin``, ``case5-spin``, their J_r variants, ``quadx-1lost``, ``quadx-2opp``;
from a relaxed hover, :data:`RELAXED`: ``quadx-3lost``, ``storm8-1rotor``, ``hexa-2adj``), and
the hexarotor with one or two rotors lost (:data:`HEXA`: ``hexa-1lost``, ``hexa-2opp``, ``hexa-2meta``;
docs/spinning.md, "Other airframes").
"""

from __future__ import annotations

from .schema import Scenario, parse_scenario

#: Table 4 with E4 (Case 1 has eight ones; Case 3 is [1 0 1 0 0 1 0 1]).
TABLE4 = {
    "case1": ("Fault-free", [1, 1, 1, 1, 1, 1, 1, 1]),
    "case2": ("Faults/failures (over-actuated)", [1, 0, 0.7, 0.5, 1, 0.3, 0, 1]),
    "case3": ("Four motors (X configuration)", [1, 0, 1, 0, 0, 1, 0, 1]),
    "case4": ("Three motors (under-actuated)", [0, 0, 0, 1, 0, 0, 1, 1]),
    "case5": ("Two motors (under-actuated)", [1, 0, 0, 0, 1, 0, 0, 0]),
}

#: The paper option: the structure as printed with only the errata needed to fly.
PAPER_OPTION = {"controller.outer_form": "position", "allocation.kind": "blocks",
                "allocation.weighting": "printed", "modes.two_rotor_axis": "roll"}


def _case(name: str) -> dict:
    title, w = TABLE4[name]
    return {"name": name, "description": f"Table 4 {name[:-1].title()} {name[-1]}: {title}",
            "faults": {"effectiveness": [float(v) for v in w], "onset_s": 0.0}}


#: Yaw-free flight with the primary-axis controller (docs/spinning.md): name -> (vehicle,
#: effectiveness, description). Wind (paper-indoor) and noise on, the paper's 65-s manoeuvre.
SPIN = {
    "case4-spin": ("storm8", TABLE4["case4"][1], "Case 4 set {4,7,8}, primary-axis controller (yaw given up)"),
    "case5-spin": ("storm8", TABLE4["case5"][1], "Case 5 set {1,5}, primary-axis controller (yaw given up)"),
    "case4-jr1e-4-spin": ("storm8-jr1e-4", TABLE4["case4"][1], "Case 4 set, J_r = 1e-4 kg m^2, primary-axis"),
    "case4-jr2e-4-spin": ("storm8-jr2e-4", TABLE4["case4"][1], "Case 4 set, J_r = 2e-4 kg m^2, primary-axis"),
    "case5-jr1e-4-spin": ("storm8-jr1e-4", TABLE4["case5"][1], "Case 5 set, J_r = 1e-4 kg m^2, primary-axis"),
    "case5-jr2e-4-spin": ("storm8-jr2e-4", TABLE4["case5"][1], "Case 5 set, J_r = 2e-4 kg m^2, primary-axis"),
    "quadx-1lost": ("quad-x", [1, 1, 1, 0], "quad-x with rotor 4 lost, primary-axis controller (yaw given up)"),
    "quadx-2opp": ("quad-x", [1, 0, 1, 0], "quad-x with the opposite rotors 2 and 4 lost, primary-axis controller"),
}


#: The primary-axis controller and the allocator over the rotors of the least-|N| level yaw-free
#: trim (controller.rotors = "trim", allocation.kind = "trim-subset"); a base for sweeps. Its tilt
#: guard is 80 deg (SPIN_TRIM_TILT_MAX_DEG): storm8's pairs {1,8} and {4,5} hover at 60.4 deg, beyond
#: the default 60 deg, which is a divergence guard for level flight (docs/spinning.md, section 5b).
SPIN_TRIM = {"case4-spin-trim": ("storm8", TABLE4["case4"][1], "Case 4 set, primary-axis over the rotors of the "
                                 "least-|N| level yaw-free trim (rotors = trim, allocation trim-subset), tilt "
                                 "guard 80 deg")}
SPIN_TRIM_TILT_MAX_DEG = 80.0

#: Sets classed ``relaxed`` (no level hover can be held, even with yaw free), flown by the primary-axis
#: controller from their relaxed hover (``initial.state = "relaxed-hover"``: a relaxed set cannot spin
#: up from a level start, docs/spinning.md, section 5b): name -> (vehicle, effectiveness, description).
#: One healthy rotor takes the single-rotor design (the thrust is the only input; section 3):
#: ``quadx-3lost`` is Mueller & D'Andrea's quadrotor with three propellers lost. ``hexa-2adj``'s level
#: trim has no roll/pitch margin, so the yaw-holding SMC cannot fly it (tests/control/test_hexa.py).
RELAXED = {
    "quadx-3lost": ("quad-x", [1, 0, 0, 0], "quad-x with rotors 2, 3 and 4 lost: one rotor left, primary-axis "
                    "single-rotor design from its relaxed hover (45 deg tilt)"),
    "storm8-1rotor": ("storm8", [0, 1, 0, 0, 0, 0, 0, 0], "storm8 with rotor 2 alone, primary-axis single-rotor "
                      "design from its relaxed hover (17 deg tilt)"),
    "hexa-2adj": ("hexa", [0, 0, 1, 1, 1, 1], "hexa with the adjacent rotors 1 and 2 lost (no roll/pitch margin at "
                  "its level trim), primary-axis from its relaxed hover"),
}


#: The in-flight switch (controller kind auto): rotors 1, 2, 5, 6, 3 fail at 20, 25, 30, 35, 40 s and
#: leave Case 4's set; the SMC flies the level intermediate sets, the primary-axis controller the last.
AUTO = {"case4-auto-seq": ("storm8-jr1e-4", ((1, 20.0), (2, 25.0), (5, 30.0), (6, 35.0), (3, 40.0)),
                           "Case 4's set reached by sequential failures at J_r = 1e-4, controller auto (smc -> "
                           "primary-axis in flight)")}


#: The hexa preset with one or two rotors lost, one representative per class of the level trim's
#: symmetry (the ring's 60-degree rotations and mirrors; docs/spinning.md, "Other airframes"):
#: name -> (vehicle, effectiveness, description). All are flown by the yaw-holding controller (kind
#: ``smc``, the default): the analysis classes every one-lost and non-adjacent two-lost set ``level``.
#: Two adjacent rotors lost is ``relaxed`` (its level trim has no roll/pitch margin): ``hexa-2adj`` in
#: :data:`RELAXED`. ``benchmarks/hexa_sets.py`` flies all 6 + 15 sets with their class's controller.
HEXA = {
    "hexa-1lost": ("hexa", [0, 1, 1, 1, 1, 1], "hexa with rotor 1 lost (level hover, yaw held; smc)"),
    "hexa-2opp": ("hexa", [0, 1, 1, 0, 1, 1], "hexa with the opposite rotors 1 and 4 lost (smc)"),
    "hexa-2meta": ("hexa", [0, 1, 0, 1, 1, 1], "hexa with rotors 1 and 3 lost (one healthy rotor between; smc)"),
}


def _real_presets() -> dict:
    from importlib import resources

    root = resources.files("octoftc") / "presets" / "scenarios"
    return {p.name[:-5]: p.name for p in sorted(root.iterdir(), key=lambda p: p.name) if p.name.endswith(".toml")}


#: Realistic vehicles (issue 22): name -> its scenario preset file, every ``presets/scenarios/*.toml``
#: (storm8-real, quadx-real, hexa-real; docs/model.md, section 7).
REAL = _real_presets()


def _real(name: str) -> Scenario:
    import tomllib
    from importlib import resources

    text = (resources.files("octoftc") / "presets" / "scenarios" / REAL[name]).read_text(encoding="utf-8")
    return parse_scenario(tomllib.loads(text), source=f"built-in {name}")


def builtin_names() -> list[str]:
    names = []
    for c in TABLE4:
        names += [c, f"{c}-paper"]
    return names + ["case1-literal", "case3-printed", "case4-clip", "case5-paper-jr0", "case5-jr0", *SPIN, *SPIN_TRIM,
                    *RELAXED, *AUTO, *HEXA, *REAL]


def _spin(name: str, table: dict = SPIN) -> Scenario:
    vehicle, w, desc = table[name]
    return parse_scenario({"name": name, "description": desc, "vehicle": vehicle,
                           "faults": {"effectiveness": [float(v) for v in w], "onset_s": 0.0},
                           "controller": {"kind": "primary-axis"},
                           # a full-rank set without a yaw-holding hover (a sweep's level-spinning sets) is
                           # flown in no-yaw mode: the allocator then maps (F_z, L, M) only
                           "modes": {"select": "trim"}}, source=f"built-in {name}")


def builtin_scenario(name: str) -> Scenario:
    from ..errors import ConfigError

    base = name.split("-")[0]
    if name not in builtin_names():
        raise ConfigError(f"unknown scenario {name!r}; built-ins: {', '.join(builtin_names())} (or a .toml file)",
                          field="scenario", value=name)
    if name in REAL:
        return _real(name)
    if name in SPIN:
        return _spin(name)
    if name in RELAXED:
        return _spin(name, RELAXED).with_(**{"initial.state": "relaxed-hover"})
    if name in AUTO:
        vehicle, events, desc = AUTO[name]
        return parse_scenario({"name": name, "description": desc, "vehicle": vehicle, "controller": {"kind": "auto"},
                               "faults": {"events": [{"rotor": r, "onset_s": t, "effectiveness": 0.0}
                                                     for r, t in events]}}, source=f"built-in {name}")
    if name in HEXA:
        vehicle, w, desc = HEXA[name]
        return parse_scenario({"name": name, "description": desc, "vehicle": vehicle,
                               "faults": {"effectiveness": [float(v) for v in w], "onset_s": 0.0}},
                              source=f"built-in {name}")
    if name in SPIN_TRIM:
        sc = _spin(name, SPIN_TRIM)
        return sc.with_(**{"controller.rotors": "trim", "allocation": {"kind": "trim-subset"},
                           "limits.tilt_max_deg": SPIN_TRIM_TILT_MAX_DEG})
    sc = parse_scenario(_case(base), source=f"built-in {name}")
    if name.endswith("-jr0"):
        sc = sc.with_(vehicle="storm8-jr0")
    if "-paper" in name:
        sc = sc.with_(**PAPER_OPTION)
    elif name == "case1-literal":
        sc = sc.with_(**{"controller.inner_form": "literal", "controller.outer_form": "literal"})
    elif name == "case3-printed":
        sc = sc.with_(geometry="printed")
    elif name == "case4-clip":
        sc = sc.with_(**{"allocation.redistribute": False})
    return sc.with_(name=name, description=sc.description + _SUFFIX.get(name[len(base):], ""))


#: The description's tail of a Table 4 variant, by the name's suffix.
_SUFFIX = {"-paper": " -- paper option (printed structure)", "-literal": " -- E7 read literally (no reference in s)",
           "-printed": " -- printed B_Omega of eq. (7) (E3)",
           "-clip": " -- plain clipping at zero speed, no redistribution (E3, D5)",
           "-paper-jr0": " -- paper option on storm8 with J_r = 0 (the D9 wobble)",
           "-jr0": " -- defaults on storm8 with J_r = 0"}


def builtin_summary(name: str) -> tuple[list[float], str]:
    """``(faults.effectiveness, description)`` of a built-in, read from the tables above without
    building the scenario: ``octoftc cases`` lists them without importing the stages' kinds (and
    so Numba). ``tests/cli/test_startup.py`` checks it against :func:`builtin_scenario`."""
    from ..errors import ConfigError

    if name not in builtin_names():
        raise ConfigError(f"unknown scenario {name!r}; built-ins: {', '.join(builtin_names())} (or a .toml file)",
                          field="scenario", value=name)
    for table in (SPIN, SPIN_TRIM, RELAXED, HEXA):
        if name in table:
            _, w, desc = table[name]
            return [float(v) for v in w], desc
    if name in REAL:  # read from its preset file, not parsed (no stage kind imported)
        import tomllib
        from importlib import resources

        from ..plant.vehicle import load_vehicle

        d = tomllib.loads((resources.files("octoftc") / "presets" / "scenarios" / REAL[name]).read_text("utf-8"))
        w = (d.get("faults") or {}).get("effectiveness")
        n = load_vehicle(d.get("vehicle", "storm8")).n_rotors
        return [float(v) for v in w] if w is not None else [1.0] * n, d.get("description", "")
    if name in AUTO:
        from ..plant.vehicle import load_vehicle

        vehicle, _, desc = AUTO[name]
        return [1.0] * load_vehicle(vehicle).n_rotors, desc  # the events fail rotors in flight
    base = name.split("-")[0]
    case = _case(base)
    return case["faults"]["effectiveness"], case["description"] + _SUFFIX.get(name[len(base):], "")


def resolve_scenario(name_or_path: str) -> Scenario:
    """A built-in name or a path to a scenario TOML file."""
    from pathlib import Path

    from .schema import load_scenario

    if name_or_path.endswith(".toml") or Path(name_or_path).is_file():
        return load_scenario(name_or_path)
    return builtin_scenario(name_or_path)
