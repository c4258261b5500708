"""The specification of a fault campaign (``octoftc sweep``) and its runs.

A campaign flies every combination of

* a *fault set*: a healthy-rotor mask (``10001000``: character i is rotor i+1, ``1`` =
  healthy) or one of the Table 4 cases (``case2`` keeps its partial effectiveness);
* an effectiveness *level* L: the true effectiveness of the run is ``L x base``, where
  ``base`` is the mask's 0/1 vector or the case's Table 4 vector (so ``--effectiveness
  1,0.5`` flies every healthy rotor at full and at half effectiveness, failed rotors at 0);
* a fault *onset* time (0 = failed from the start, as in the paper; t > 0 = the rotors
  fail in flight at t, ``faults.onset_s``);
* a wind-and-noise *seed*: seed k of ``--seeds N`` is ``seed + k`` for every fault set, so
  that all sets are compared on the same gusts and the same sensor noise;

and, for a comparison (``octoftc compare``, :mod:`octoftc.campaign.compare`), two outer axes:

* a *controller*: a named set of scenario changes (:data:`~octoftc.campaign.presets.CONTROLLER_PRESETS`,
  e.g. ``px4`` = ``controller.kind px4`` + ``allocation.kind seqdesat``); the changes are
  stored in the spec (:attr:`SweepSpec.controller_changes`), so the workers and ``--resume``
  never depend on the table's current contents;
* a *wind preset* (``wind.preset``: paper-indoor, light, moderate, severe).

Runs are numbered in that nested order (controller, wind, set, level, onset, seed); without
the two comparison axes (empty lists, as ``octoftc sweep``) the order is (set, level, onset,
seed) and run ids are unchanged. Nothing about a run
depends on the executor that flies it: its scenario is a pure function of the spec and its
index.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..errors import ConfigError

N_ROTORS = 8
CASE_ALIASES = ("cases",)


def _bad(option: str, value, why: str) -> ConfigError:
    return ConfigError(f"invalid sweep option {option} = {value!r}: {why}", field=option, value=value)


def _mask_vector(mask: str) -> tuple[float, ...]:
    return tuple(1.0 if c == "1" else 0.0 for c in mask)


def _mask_of(w) -> str:
    return "".join("1" if v > 0 else "0" for v in w)


def all_masks(size: int | None = None, n: int = N_ROTORS) -> list[str]:
    """Every non-empty healthy mask of ``n`` rotors (or those with ``size`` healthy rotors),
    ordered by number of healthy rotors (most first), then from ``11..1`` downwards."""
    out = []
    for k in range(2**n - 1, 0, -1):
        m = "".join("1" if (k >> (n - 1 - i)) & 1 else "0" for i in range(n))
        if size is None or m.count("1") == size:
            out.append(m)
    out.sort(key=lambda m: -m.count("1"))  # stable: keeps the descending order within a size
    return out


def parse_healthy(text: str, n: int = N_ROTORS, command: str = "sweep") -> list[tuple[str, tuple[float, ...]]]:
    """``--healthy`` -> [(label, base effectiveness vector)].

    Items (comma separated, combinable): ``all`` (the 2^n - 1 non-empty sets), ``size:K``
    (all sets of K healthy rotors), ``cases`` (Table 4 cases 1-5), ``caseN`` (one case), or a
    mask of n characters 0/1 (character i = rotor i+1). The Table 4 cases are sets of the
    8-rotor storm8: with another rotor count they are refused. ``command`` names the command
    in the messages (``invalid trim option --healthy ...``).
    """
    from ..scenarios.builtin import TABLE4

    def _bad(option, value, why):
        return ConfigError(f"invalid {command} option {option} = {value!r}: {why}", field=option, value=value)

    opt = "--healthy"
    if not isinstance(text, str) or not text.strip():
        raise _bad(opt, text, "give 'all', 'size:K', 'cases', 'caseN' or masks like 10001000")
    items: list[tuple[str, tuple[float, ...]]] = []
    for raw in text.split(","):
        tok = raw.strip().lower()
        if tok == "all":
            items += [(m, _mask_vector(m)) for m in all_masks(None, n)]
        elif tok.startswith("size:"):
            num = tok[5:]
            if not num.isdigit() or not 1 <= int(num) <= n:
                raise _bad(opt, raw.strip(), f"size must be an integer from 1 to {n} (number of healthy rotors)")
            items += [(m, _mask_vector(m)) for m in all_masks(int(num), n)]
        elif (tok in CASE_ALIASES or tok in TABLE4) and n != N_ROTORS:
            raise _bad(opt, raw.strip(), f"the Table 4 cases are sets of the {N_ROTORS}-rotor storm8, but the "
                       f"vehicle has {n} rotors; give masks of {n} characters 0/1, size:K or all")
        elif tok in CASE_ALIASES:
            items += [(c, tuple(float(v) for v in TABLE4[c][1])) for c in TABLE4]
        elif tok in TABLE4:
            items.append((tok, tuple(float(v) for v in TABLE4[tok][1])))
        elif tok.startswith("case"):
            raise _bad(opt, raw.strip(), f"unknown case; the Table 4 cases are {', '.join(TABLE4)}")
        else:
            if len(tok) != n or set(tok) - {"0", "1"}:
                raise _bad(opt, raw.strip(), f"a mask has {n} characters 0/1 (character i = rotor i+1, 1 = healthy), "
                           "e.g. 10001000; or use all, size:K, cases, caseN")
            if "1" not in tok:
                raise _bad(opt, raw.strip(), "the empty set (no healthy rotor) is not a fault set")
            items.append((tok, _mask_vector(tok)))
    seen = set()
    for label, _ in items:
        if label in seen:
            raise _bad(opt, text, f"fault set {label} is given more than once")
        seen.add(label)
    return items


def _floats(option: str, text, lo: float, hi: float, lo_open: bool = False, hi_open: bool = False) -> list[float]:
    if isinstance(text, (int, float)):
        text = str(text)
    if isinstance(text, (list, tuple)):
        parts = [str(v) for v in text]
    else:
        parts = [p.strip() for p in str(text).split(",")]
    out = []
    for p in parts:
        try:
            v = float(p)
        except ValueError:
            raise _bad(option, text, f"{p!r} is not a number") from None
        if not math.isfinite(v):
            raise _bad(option, text, f"{p!r} is not finite")
        if v < lo or v > hi or (lo_open and v == lo) or (hi_open and v == hi):
            lb = "(" if lo_open else "["
            rb = ")" if hi_open else "]"
            raise _bad(option, text, f"{p} is outside {lb}{lo:g}, {hi:g}{rb}")
        if v in out:
            raise _bad(option, text, f"{p} is given more than once")
        out.append(v)
    if not out:
        raise _bad(option, text, "give at least one value")
    return out


class SweepSpec(BaseModel):
    """Everything that decides the results of a campaign (not how or where it is flown).

    Build it with :func:`build_spec` (validates every option and names the offending one).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    scenario: str = "case1"
    healthy: str = "all"
    effectiveness: list[Annotated[float, Field(gt=0.0, le=1.0)]] = [1.0]
    seeds: Annotated[int, Field(ge=1)] = 1
    seed: Annotated[int, Field(ge=0)] = 1
    onsets: list[Annotated[float, Field(ge=0.0)]] = [0.0]
    duration_s: Annotated[float, Field(gt=0.0)] | None = None
    after_s: Annotated[float, Field(ge=0.0)] | None = None
    fdi_delay_s: Annotated[float, Field(ge=0.0)] = 0.0
    wind: bool = True
    noise: bool = True
    rotor_speed_max_rpm: Annotated[float, Field(gt=0.0)] | None = None
    #: ``--start``: the runs' ``initial.state`` (level | relaxed-hover | auto; resolved to the
    #: scenario's when not given).
    start: Literal["level", "relaxed-hover", "auto"] = "level"
    #: Comparison axis: controller names (empty = the base scenario's controller only).
    controllers: list[str] = []
    #: The scenario changes of each name in :attr:`controllers` (dotted keys; a whole stage
    #: table such as ``{"controller": {"kind": "px4"}}`` replaces that table).
    controller_changes: dict[str, dict] = {}
    #: Comparison axis: wind presets (empty = the base scenario's preset only).
    winds: list[str] = []
    #: Axis: FDI kinds (``--fdi kalman,smo``; empty = the base scenario's ``[fdi]`` table only).
    fdis: list[str] = []
    #: ``--sequence S``: the set's failed rotors fail one by one, S s apart (rotor order),
    #: starting at the run's onset (None: all at the onset).
    sequence_s: Annotated[float, Field(gt=0.0)] | None = None
    #: The base scenario fully resolved (vehicle contents embedded): what the runs fly.
    #: Workers build every run from it (they never re-read a file), and the digest covers
    #: it, so ``--resume`` refuses a scenario or vehicle file edited since the sweep began.
    resolved: dict = Field(default_factory=dict)

    # -- derived ---------------------------------------------------------------------
    @cached_property
    def sets(self) -> list[tuple[str, tuple[float, ...]]]:
        return parse_healthy(self.healthy, self.n_rotors)

    @cached_property
    def base(self):
        """The resolved base scenario with the sweep-wide changes applied."""
        sc = self.base_scenario
        ch = {"log_every": 0, "wind.enabled": self.wind, "noise.enabled": self.noise}
        if "delay_s" in type(sc.fdi).model_fields:  # a detector with a report delay (the oracle)
            ch["fdi.delay_s"] = self.fdi_delay_s
        if self.duration_s is not None:
            ch["duration_s"] = self.duration_s
        if self.after_s is not None:
            ch["after_s"] = self.after_s
        if self.rotor_speed_max_rpm is not None:
            ch["limits.rotor_speed_max_rpm"] = self.rotor_speed_max_rpm
        ch["initial.state"] = self.start
        return sc.with_(**ch)

    @cached_property
    def base_scenario(self):
        """The stored resolved scenario (before the sweep-wide changes); the file named by
        ``scenario`` is read only when :attr:`resolved` is empty."""
        from ..scenarios.builtin import resolve_scenario
        from ..scenarios.schema import parse_scenario

        if self.resolved:
            return parse_scenario(self.resolved, source=f"resolved scenario of sweep ({self.scenario})")
        return resolve_scenario(self.scenario)

    @cached_property
    def n_rotors(self) -> int:
        from ..plant.vehicle import load_vehicle

        return load_vehicle(self.base_scenario.vehicle).n_rotors

    @property
    def n_runs(self) -> int:
        return (max(1, len(self.controllers)) * max(1, len(self.winds)) * max(1, len(self.fdis)) * len(self.sets)
                * len(self.effectiveness) * len(self.onsets) * self.seeds)

    @cached_property
    def runs(self) -> list["RunSpec"]:
        out = []
        i = 0
        for ctrl in self.controllers or [None]:
            for wind in self.winds or [None]:
                for fdi in self.fdis or [None]:
                    for label, base in self.sets:
                        for level in self.effectiveness:
                            w = tuple(level * b for b in base)
                            for onset in self.onsets:
                                for k in range(self.seeds):
                                    out.append(RunSpec(index=i, label=label, mask=_mask_of(w), w=w, level=level,
                                                       onset_s=onset, seed_index=k, seed=self.seed + k, controller=ctrl,
                                                       wind=wind, fdi=fdi))
                                    i += 1
        return out

    @cached_property
    def bases_cache(self) -> dict:
        """(controller, wind) -> base scenario, filled by :meth:`base_for`."""
        return {}

    def base_for(self, controller: str | None = None, wind: str | None = None, fdi: str | None = None):
        """The base scenario of one (controller, wind preset) pair of the comparison axes:
        the stored scenario with the controller's changes and the wind preset applied, then
        the sweep-wide changes (as :attr:`base`). ``None, None`` is :attr:`base`."""
        if controller is None and wind is None and fdi is None:
            return self.base
        key = (controller, wind, fdi)
        cache = self.bases_cache
        if key not in cache:
            sc = self.base_scenario
            ch = dict(self.controller_changes[controller]) if controller is not None else {}
            if wind is not None:
                ch["wind.preset"] = wind
            if fdi is not None:
                ch["fdi"] = {"kind": fdi}
            if ch:
                sc = apply_changes(sc, ch)
            b = self.base
            extra = {"fdi.delay_s": self.fdi_delay_s} if "delay_s" in type(sc.fdi).model_fields else {}
            cache[key] = sc.with_(log_every=b.log_every, duration_s=b.duration_s, after_s=b.after_s,
                                  **{"wind.enabled": b.wind.enabled, "noise.enabled": b.noise.enabled, **extra,
                                     "limits.rotor_speed_max_rpm": b.limits.rotor_speed_max_rpm,
                                     "initial.state": b.initial.state})
        return cache[key]

    def controller_of(self, run: "RunSpec") -> str:
        """The ``controller`` column of a run: its comparison name, else the controller kind."""
        return run.controller if run.controller is not None else self.base.controller.kind

    def wind_of(self, run: "RunSpec") -> str:
        """The ``wind_preset`` column of a run."""
        return run.wind if run.wind is not None else self.base.wind.preset

    def scenario_for(self, run: "RunSpec"):
        """The scenario of one run (a pure function of the spec and the run).

        Equal to ``base_for(controller, wind).with_(name=..., seed=..., **{"faults.effectiveness": w,
        "faults.onset_s": t})``; built by copying the validated base (the changed values were
        validated with the spec), which saves re-validating the whole scenario per run."""
        b = self.base_for(run.controller, run.wind, run.fdi)
        if self.sequence_s is not None:  # one event per failed rotor, in rotor order, sequence_s apart
            from ..scenarios.schema import FaultEvent

            failed = [i for i, v in enumerate(run.w) if v < 1.0]
            ev = [FaultEvent(rotor=i + 1, onset_s=float(run.onset_s + k * self.sequence_s),
                             effectiveness=float(run.w[i]))
                  for k, i in enumerate(failed)]
            faults = b.faults.model_copy(update={"effectiveness": [1.0] * len(run.w), "events": ev})
        else:
            faults = b.faults.model_copy(update={"effectiveness": [float(v) for v in run.w],
                                                 "onset_s": float(run.onset_s)})
        return b.model_copy(update={"name": f"sweep-{run.run_id}", "seed": int(run.seed), "faults": faults})

    def to_json(self) -> str:
        return json.dumps(self.model_dump(), sort_keys=True)

    @property
    def digest(self) -> str:
        return hashlib.sha256(self.to_json().encode()).hexdigest()[:16]


@dataclass(frozen=True)
class RunSpec:
    index: int
    label: str
    mask: str
    w: tuple[float, ...]
    level: float
    onset_s: float
    seed_index: int
    seed: int
    controller: str | None = None  # comparison axis (None: the base scenario's controller)
    wind: str | None = None  # comparison axis (None: the base scenario's wind preset)
    fdi: str | None = None  # axis (None: the base scenario's [fdi] table)

    @property
    def run_id(self) -> str:
        pre = "".join(f"{v}-" for v in (self.controller, self.wind, self.fdi) if v is not None)
        return f"{pre}{self.label}-L{self.level:g}-t{self.onset_s:g}-s{self.seed}"


def apply_changes(sc, changes: dict):
    """``sc`` with scenario changes applied: dotted keys (``allocation.weighting``) set one
    field; a stage key with a table (``controller = {"kind": "px4"}``) replaces that whole
    table (its other fields at the new kind's defaults). Validated (ConfigError)."""
    tables = {k: v for k, v in changes.items() if "." not in k and isinstance(v, dict)}
    if tables:
        data = sc.model_dump()
        data.update({k: dict(v) for k, v in tables.items()})
        from ..scenarios.schema import parse_scenario

        sc = parse_scenario(data, source=f"scenario '{sc.name}'")
    rest = {k: v for k, v in changes.items() if k not in tables}
    return sc.with_(**rest) if rest else sc


#: CLI option of every spec field (for messages).
OPTION_OF = {"scenario": "--scenario", "healthy": "--healthy", "effectiveness": "--effectiveness",
             "seeds": "--seeds", "seed": "--seed", "onsets": "--onset", "duration_s": "--duration",
             "after_s": "--after", "fdi_delay_s": "--fdi-delay", "wind": "--no-wind", "noise": "--no-noise",
             "rotor_speed_max_rpm": "--rotor-speed-max", "controllers": "--controllers",
             "controller_changes": "--controllers", "winds": "--wind", "fdis": "--fdi", "sequence_s": "--sequence",
             "start": "--start"}


def _scenario_key(scenario) -> str:
    """A scenario file path made absolute (so that a sweep resumes from any folder); a
    built-in name unchanged."""
    from pathlib import Path

    if not isinstance(scenario, str) or not scenario:
        raise _bad("--scenario", scenario, "give a built-in name or the path of a scenario .toml file")
    try:
        p = Path(scenario)
        if scenario.endswith(".toml") or p.is_file():
            return str(p.resolve()) if p.is_file() else scenario
    except OSError:
        pass
    return scenario


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def build_spec(*, scenario: str = "case1", healthy: str = "all", effectiveness="1", seeds: int = 1, seed: int = 1,
               onsets="0", duration_s: float | None = None, after_s: float | None = None, fdi_delay_s: float = 0.0,
               wind: bool = True, noise: bool = True, rotor_speed_max_rpm: float | None = None,
               resolved: dict | None = None, controllers=None, winds=None,
               controller_changes: dict | None = None, fdis=None, sequence_s: float | None = None,
               start: str | None = None) -> SweepSpec:
    """A validated :class:`SweepSpec` from CLI-style values (strings for the lists).

    Defaults are resolved here (``duration_s`` None = the scenario's; ``after_s`` None = the
    scenario's, else the end of the climb if the run lasts longer; ``rotor_speed_max_rpm``
    None = the scenario's, else the vehicle's), so that a spec compares equal whether a
    default was given explicitly or not. ``resolved``: the resolved base scenario (from a
    stored spec); None = resolve ``scenario`` (read its file) now.

    Comparison axes (``octoftc compare``): ``controllers`` (names, comma separated or a
    list; each must be in :data:`octoftc.campaign.presets.CONTROLLER_PRESETS`, or in
    ``controller_changes``, the stored changes of a spec being resumed) and ``winds`` (wind
    presets). None or empty: no such axis (``octoftc sweep``). ``start``: the runs'
    ``initial.state`` (None = the scenario's); a non-level start needs the faults at t = 0.

    Raises :class:`~octoftc.errors.ConfigError` naming the option and the value.
    """
    from ..scenarios.builtin import resolve_scenario
    from ..scenarios.schema import parse_scenario, scenario_dict

    scenario = _scenario_key(scenario)
    for opt, v in (("--duration", duration_s), ("--after", after_s), ("--fdi-delay", fdi_delay_s),
                   ("--rotor-speed-max", rotor_speed_max_rpm)):
        if v is not None and not _is_number(v):
            raise _bad(opt, v, "must be a number")
    for opt, v in (("--no-wind", wind), ("--no-noise", noise)):
        if not isinstance(v, bool):
            raise _bad(opt, v, "must be a boolean")
    try:
        if resolved:
            base = parse_scenario(resolved, source=f"resolved scenario of the sweep ({scenario})")
        else:
            base = resolve_scenario(scenario)
            resolved = scenario_dict(base)
    except ConfigError as exc:
        raise _bad("--scenario", scenario, str(exc)) from None
    except OSError as exc:  # e.g. a name longer than the file system allows
        raise _bad("--scenario", scenario, f"not a built-in name and not a readable file ({exc.strerror or exc})"
                   ) from None
    from ..plant.vehicle import load_vehicle

    if duration_s is None:
        duration_s = base.duration_s
    if after_s is None:  # the scenario's window start, or the end of the climb, if the run reaches it
        window = base.after_s if base.after_s is not None else base.trajectory.climb_s
        if window < duration_s:
            after_s = window
    if rotor_speed_max_rpm is None:
        rotor_speed_max_rpm = base.limits.rotor_speed_max_rpm
        if rotor_speed_max_rpm is None:
            rotor_speed_max_rpm = load_vehicle(base.vehicle).rotor_speed_max_rpm
    levels = _floats("--effectiveness", effectiveness, 0.0, 1.0, lo_open=True)
    if not isinstance(seeds, int) or isinstance(seeds, bool) or seeds < 1:
        raise _bad("--seeds", seeds, "the number of wind/noise seeds must be an integer >= 1")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise _bad("--seed", seed, "the base seed must be an integer >= 0")
    from ..scenarios.schema import SEED_MAX

    if seed + seeds - 1 > SEED_MAX:
        raise _bad("--seed", seed, f"the last seed (seed + seeds - 1) must be at most {SEED_MAX} (int64)")
    if seeds > 1_000_000:
        raise _bad("--seeds", seeds, "at most 1000000 seeds per set")
    dur = base.duration_s if duration_s is None else duration_s
    if duration_s is not None and (not math.isfinite(duration_s) or duration_s <= 0):
        raise _bad("--duration", duration_s, "the duration must be a positive number of seconds")
    if duration_s is not None and duration_s < base.dt_s:
        raise _bad("--duration", duration_s, f"shorter than one step (dt = {base.dt_s:g} s)")
    on = _floats("--onset", onsets, 0.0, dur, hi_open=True)
    if after_s is not None and (not math.isfinite(after_s) or not 0 <= after_s < dur):
        raise _bad("--after", after_s, f"the start of the metrics window must be in [0, duration = {dur:g} s)")
    if not math.isfinite(fdi_delay_s) or fdi_delay_s < 0:
        raise _bad("--fdi-delay", fdi_delay_s, "the FDI delay must be >= 0 s")
    from ..plant.vehicle import ROTOR_SPEED_LIMIT_RPM, ROTOR_SPEED_MIN_RPM

    if rotor_speed_max_rpm is not None and (not math.isfinite(rotor_speed_max_rpm) or not
                                            ROTOR_SPEED_MIN_RPM <= rotor_speed_max_rpm <= ROTOR_SPEED_LIMIT_RPM):
        raise _bad("--rotor-speed-max", rotor_speed_max_rpm, f"the rotor speed limit must be in "
                   f"[{ROTOR_SPEED_MIN_RPM:g}, {ROTOR_SPEED_LIMIT_RPM:g}] rpm")
    if start is None:
        start = base.initial.state
    if start not in ("level", "relaxed-hover", "auto"):
        raise _bad("--start", start, "known: level, relaxed-hover, auto")
    if start != "level" and (sequence_s is not None or any(t > 0 for t in on)):
        raise _bad("--start", start, "a start in the relaxed hover needs the faults from t = 0 (no --sequence, "
                                     "--onset 0)")
    ctrl_names, ctrl_changes = _controllers(controllers, controller_changes)
    wind_names = _winds(winds)
    from ..sim.registry import FDI_KINDS

    fdi_names = _names("--fdi", fdis)
    for f in fdi_names:
        if f not in FDI_KINDS:
            raise _bad("--fdi", f, f"unknown FDI kind; known: {', '.join(FDI_KINDS)}")
    if sequence_s is not None and (not _is_number(sequence_s) or not math.isfinite(sequence_s) or sequence_s <= 0):
        raise _bad("--sequence", sequence_s, "the spacing of sequential failures must be a positive number of seconds")
    try:
        spec = SweepSpec(scenario=scenario, healthy=healthy, effectiveness=levels, seeds=seeds, seed=seed, onsets=on,
                         duration_s=duration_s, after_s=after_s, fdi_delay_s=fdi_delay_s, wind=wind, noise=noise,
                         rotor_speed_max_rpm=rotor_speed_max_rpm, resolved=resolved, controllers=ctrl_names,
                         controller_changes=ctrl_changes, winds=wind_names, fdis=fdi_names,
                         sequence_s=None if sequence_s is None else float(sequence_s), start=start)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = str(err["loc"][0]) if err.get("loc") else "?"
        raise _bad(OPTION_OF.get(field, field), err.get("input"), err.get("msg", "")) from None
    spec.sets  # noqa: B018  (parse --healthy now, so that its errors come here)
    n = spec.n_rotors
    for label, base_w in spec.sets:
        if len(base_w) != n:
            vname = getattr(base.vehicle, "name", base.vehicle)
            raise _bad("--healthy", label, f"has {len(base_w)} rotors but the vehicle '{vname}' has {n}")
    if spec.sequence_s is not None:  # every sequential failure starts before the end, as `run` requires (item 15)
        for label, base_w in spec.sets:
            for level in spec.effectiveness:
                n_ev = sum(level * b < 1.0 for b in base_w)  # the events of scenario_for
                t_last = float(max(spec.onsets) + (n_ev - 1) * spec.sequence_s)
                if n_ev and t_last >= dur:
                    raise _bad("--sequence", sequence_s, f"the last of the {n_ev} sequential failures of set {label} "
                               f"(level {level:g}) starts at {t_last:g} s, at or after the end of the run (duration "
                               f"{dur:g} s), where it would never fail (and the run's scenario.toml is refused); "
                               "give a smaller --sequence, an earlier --onset or a longer --duration")
    try:
        from ..sim.budget import check_log_budget

        check_log_budget(spec.base, 1)  # the runs log nothing (log_every = 0): only the step count
    except ConfigError as exc:
        raise _bad("--duration", duration_s, str(exc)) from None
    try:
        spec.base  # noqa: B018
    except ConfigError as exc:
        raise ConfigError(f"invalid sweep: {exc}", field=exc.field, value=exc.value) from None
    for c in spec.controllers or [None]:  # every (controller, wind, fdi) base must validate now
        for wd in spec.winds or [None]:
            try:
                for f in spec.fdis or [None]:
                    spec.base_for(c, wd, f)
            except ConfigError as exc:
                opt = "--controllers" if c is not None else "--wind"
                raise _bad(opt, c if c is not None else wd, f"its scenario does not validate on "
                           f"'{scenario}': {exc}") from None
    if start != "level":  # a start in flight needs the report from t = 0: refuse now, not once flying (issue 25)
        for c in spec.controllers or [None]:
            for wd in spec.winds or [None]:
                for f in spec.fdis or [None]:
                    fdi = spec.base_for(c, wd, f).fdi
                    why = (f"fdi.kind = {fdi.kind!r} (must be 'oracle')" if fdi.kind != "oracle" else
                           f"fdi.delay_s = {fdi.delay_s:g} (must be 0; --fdi-delay)" if fdi.delay_s > 0 else
                           "fdi.reported_effectiveness is set (must be absent)"
                           if getattr(fdi, "reported_effectiveness", None) is not None else None)
                    if why is not None:
                        raise _bad("--fdi" if f is not None else "--start", f if f is not None else start,
                                   f"a start in the relaxed hover (--start {start}) needs the report to be the "
                                   f"flown set from t = 0, but {why}")
    return spec


def _names(option: str, value) -> list[str]:
    if value is None:
        return []
    parts = value.split(",") if isinstance(value, str) else list(value)
    out = []
    for p in parts:
        if not isinstance(p, str):
            raise _bad(option, value, f"{p!r} is not a name")
        p = p.strip()
        if not p:
            continue
        if p in out:
            raise _bad(option, value, f"{p} is given more than once")
        out.append(p)
    if isinstance(value, str) and value.strip() and not out:
        raise _bad(option, value, "give at least one name")
    return out


def _controllers(value, stored: dict | None) -> tuple[list[str], dict[str, dict]]:
    """Controller names and their scenario changes: from the stored spec (resume) if it
    names them, else from the preset table or the controller kinds (:func:`.presets.controller_preset`)."""
    from .presets import controller_names, controller_preset

    names = _names("--controllers", value)
    changes = {}
    for n in names:
        preset = None if stored and n in stored else controller_preset(n)
        if stored and n in stored:
            changes[n] = stored[n]
        elif preset is not None:
            changes[n] = dict(preset.changes)
        else:
            raise _bad("--controllers", n, f"unknown controller; known: {', '.join(controller_names())}")
    return names, changes


def _winds(value) -> list[str]:
    from ..environment.dryden import WIND_PRESETS

    names = _names("--wind", value)
    for n in names:
        if n not in WIND_PRESETS:
            raise _bad("--wind", n, f"unknown wind preset; known: {', '.join(WIND_PRESETS)}")
    return names


def spec_from_json(text: str) -> SweepSpec:
    data = json.loads(text)
    return build_spec(scenario=data["scenario"], healthy=data["healthy"], effectiveness=data["effectiveness"],
                      seeds=data["seeds"], seed=data["seed"], onsets=data["onsets"], duration_s=data["duration_s"],
                      after_s=data.get("after_s"),
                      fdi_delay_s=data["fdi_delay_s"], wind=data["wind"], noise=data["noise"],
                      rotor_speed_max_rpm=data["rotor_speed_max_rpm"], resolved=data.get("resolved") or None,
                      controllers=data.get("controllers") or None, winds=data.get("winds") or None,
                      fdis=data.get("fdis") or None, sequence_s=data.get("sequence_s"),
                      controller_changes=data.get("controller_changes") or None, start=data.get("start"))


def describe_changes(old, new, prefix: str = "") -> list[str]:
    """Dotted paths at which two JSON-like values differ, each as 'path was X, now Y'."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for k in sorted(set(old) | set(new)):
            out += describe_changes(old.get(k), new.get(k), f"{prefix}.{k}" if prefix else str(k))
        return out
    if old != new:
        return [f"{prefix or 'value'} was {_short(old)}, now {_short(new)}"]
    return []


def _short(v) -> str:
    r = repr(v)
    return r if len(r) <= 70 else r[:60] + "...]"
