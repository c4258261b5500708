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
  that all sets are compared on the same gusts and the same sensor noise.

Runs are numbered in that nested order (set, level, onset, seed). Nothing about a run
depends on the executor that flies it: its scenario is a pure function of the spec and its
index.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Annotated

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


def parse_healthy(text: str, n: int = N_ROTORS) -> list[tuple[str, tuple[float, ...]]]:
    """``--healthy`` -> [(label, base effectiveness vector)].

    Items (comma separated, combinable): ``all`` (the 2^n - 1 non-empty sets), ``size:K``
    (all sets of K healthy rotors), ``cases`` (Table 4 cases 1-5), ``caseN`` (one case), or a
    mask of n characters 0/1 (character i = rotor i+1).
    """
    from ..scenarios.builtin import TABLE4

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
        ch = {"log_every": 0, "wind.enabled": self.wind, "noise.enabled": self.noise, "fdi.delay_s": self.fdi_delay_s}
        if self.duration_s is not None:
            ch["duration_s"] = self.duration_s
        if self.after_s is not None:
            ch["after_s"] = self.after_s
        if self.rotor_speed_max_rpm is not None:
            ch["limits.rotor_speed_max_rpm"] = self.rotor_speed_max_rpm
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
        return len(self.sets) * len(self.effectiveness) * len(self.onsets) * self.seeds

    @cached_property
    def runs(self) -> list["RunSpec"]:
        out = []
        i = 0
        for label, base in self.sets:
            for level in self.effectiveness:
                w = tuple(level * b for b in base)
                for onset in self.onsets:
                    for k in range(self.seeds):
                        out.append(RunSpec(index=i, label=label, mask=_mask_of(w), w=w, level=level, onset_s=onset,
                                           seed_index=k, seed=self.seed + k))
                        i += 1
        return out

    def scenario_for(self, run: "RunSpec"):
        """The scenario of one run (a pure function of the spec and the run).

        Equal to ``base.with_(name=..., seed=..., **{"faults.effectiveness": w,
        "faults.onset_s": t})``; built by copying the validated base (the changed values were
        validated with the spec), which saves re-validating the whole scenario per run."""
        b = self.base
        faults = b.faults.model_copy(update={"effectiveness": [float(v) for v in run.w], "onset_s": float(run.onset_s)})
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

    @property
    def run_id(self) -> str:
        return f"{self.label}-L{self.level:g}-t{self.onset_s:g}-s{self.seed}"


#: CLI option of every spec field (for messages).
OPTION_OF = {"scenario": "--scenario", "healthy": "--healthy", "effectiveness": "--effectiveness",
             "seeds": "--seeds", "seed": "--seed", "onsets": "--onset", "duration_s": "--duration",
             "after_s": "--after", "fdi_delay_s": "--fdi-delay", "wind": "--no-wind", "noise": "--no-noise",
             "rotor_speed_max_rpm": "--rotor-speed-max"}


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
               resolved: dict | None = None) -> SweepSpec:
    """A validated :class:`SweepSpec` from CLI-style values (strings for the lists).

    Defaults are resolved here (``duration_s`` None = the scenario's; ``after_s`` None = the
    scenario's, else the end of the climb if the run lasts longer; ``rotor_speed_max_rpm``
    None = the scenario's, else the vehicle's), so that a spec compares equal whether a
    default was given explicitly or not. ``resolved``: the resolved base scenario (from a
    stored spec); None = resolve ``scenario`` (read its file) now.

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
        start = base.after_s if base.after_s is not None else base.trajectory.climb_s
        if start < duration_s:
            after_s = start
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
    if rotor_speed_max_rpm is not None and (not math.isfinite(rotor_speed_max_rpm) or rotor_speed_max_rpm <= 0):
        raise _bad("--rotor-speed-max", rotor_speed_max_rpm, "the rotor speed limit must be a positive rpm")
    try:
        spec = SweepSpec(scenario=scenario, healthy=healthy, effectiveness=levels, seeds=seeds, seed=seed, onsets=on,
                         duration_s=duration_s, after_s=after_s, fdi_delay_s=fdi_delay_s, wind=wind, noise=noise,
                         rotor_speed_max_rpm=rotor_speed_max_rpm, resolved=resolved)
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
    try:
        from ..sim.budget import check_log_budget

        check_log_budget(spec.base, 1)  # the runs log nothing (log_every = 0): only the step count
    except ConfigError as exc:
        raise _bad("--duration", duration_s, str(exc)) from None
    try:
        spec.base  # noqa: B018
    except ConfigError as exc:
        raise ConfigError(f"invalid sweep: {exc}", field=exc.field, value=exc.value) from None
    return spec


def spec_from_json(text: str) -> SweepSpec:
    data = json.loads(text)
    return build_spec(scenario=data["scenario"], healthy=data["healthy"], effectiveness=data["effectiveness"],
                      seeds=data["seeds"], seed=data["seed"], onsets=data["onsets"], duration_s=data["duration_s"],
                      after_s=data.get("after_s"),
                      fdi_delay_s=data["fdi_delay_s"], wind=data["wind"], noise=data["noise"],
                      rotor_speed_max_rpm=data["rotor_speed_max_rpm"], resolved=data.get("resolved") or None)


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
