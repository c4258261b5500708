"""Issue 12, property-based: any scenario or vehicle file, valid or not, ends `octoftc run`
in exit 0, 2 or 3 -- never a traceback or exit 1; exit 2 names what is wrong; and no results
folder is left half-written (it is complete, or absent).

Files are generated from the built-in scenario and the storm8 vehicle by mutating random
fields to NaN, infinities, huge, tiny and negative numbers, wrong types (booleans, strings,
lists, tables) and unknown keys, and by corrupting the bytes (non-UTF-8, binary)."""

from __future__ import annotations

import contextlib
import io
import math
import re
import tempfile
import tomllib
from importlib import resources
from pathlib import Path

import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from octoftc.cli import main
from octoftc.scenarios.builtin import builtin_scenario

BASE = tomllib.loads(tomli_w.dumps(builtin_scenario("case2").model_dump(exclude_none=True)))
VEHICLE = tomllib.loads((resources.files("octoftc") / "presets" / "vehicles" / "storm8.toml").read_text())


def _paths(d: dict, prefix=()) -> list[tuple]:
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += _paths(v, prefix + (k,))
        else:
            out.append(prefix + (k,))
    return out


# dt_s only gets invalid values: a valid tiny step would make 0.05 s a long flight
SCENARIO_PATHS = [p for p in _paths(BASE) if p != ("dt_s",)]
VEHICLE_PATHS = _paths(VEHICLE)

numbers = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e300, -1e300, 1e-300, 2**63, -(2**63), 10**30]),
    st.floats(allow_nan=False, allow_infinity=False, width=64),
    st.floats(min_value=-1e3, max_value=1e3),
    st.integers(min_value=-(10**20), max_value=10**20),
)
wrong_types = st.one_of(st.booleans(), st.text(max_size=12), st.just([]), st.lists(numbers, max_size=10),
                        st.just({"x": 1}), st.sampled_from(["../../x", "/abs/x", "a" * 300, "storm8", "nan"]))
values = st.one_of(numbers, numbers, wrong_types)


def _get(d: dict, path: tuple):
    for k in path:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def _scaled(v, f):
    if isinstance(v, bool) or not isinstance(v, (int, float, list)):
        return v
    if isinstance(v, list):
        return [_scaled(e, f) for e in v]
    return type(v)(v * f) if isinstance(v, float) or float(v * f).is_integer() else v * f


FACTORS = [0, -1, 1e-6, 1e-3, 0.5, 0.9, 1.1, 2, 10, 1e3, 1e6, 1e12]


def _set(d: dict, path: tuple, v) -> None:
    for k in path[:-1]:
        d = d.setdefault(k, {}) if isinstance(d.get(k, {}), dict) else {}
    d[path[-1]] = v


@st.composite
def mutated(draw, base: dict, paths: list[tuple]) -> dict:
    data = tomllib.loads(tomli_w.dumps(base))
    for _ in range(draw(st.integers(0, 3))):
        path = draw(st.sampled_from(paths))
        old = _get(data, path)
        if draw(st.booleans()) and isinstance(old, (int, float, list)) and not isinstance(old, bool):
            _set(data, path, _scaled(old, draw(st.sampled_from(FACTORS))))  # plausible, often extreme
        else:
            _set(data, path, draw(values))
    if draw(st.integers(0, 9)) == 0:
        data[draw(st.sampled_from(["unknwon", "duration", "wind_preset"]))] = 1
    return data


def _bytes(draw, data: dict) -> bytes:
    try:
        raw = tomli_w.dumps(data).encode()
    except (TypeError, ValueError):
        raw = b'name = "x"\n'
    kind = draw(st.integers(0, 19))
    if kind == 0:
        raw = raw.replace(b"=", b"= \xff\xfe", 1)  # not UTF-8
    elif kind == 1:
        raw = b"\x89PNG\r\n\x1a\n\x00\x00" + raw  # binary
    elif kind == 2:
        raw = raw[: draw(st.integers(0, len(raw)))]  # truncated
    return raw


@st.composite
def case(draw):
    sc = draw(mutated(BASE, SCENARIO_PATHS))
    sc["name"] = sc.get("name", "x") if draw(st.integers(0, 4)) == 0 else "prop"
    veh = None
    if draw(st.booleans()):
        veh = _bytes(draw, draw(mutated(VEHICLE, VEHICLE_PATHS)))
        sc["vehicle"] = "veh.toml"
    return _bytes(draw, sc), veh


FIELD = re.compile(r"field '[^']+'|option -{1,2}[\w-]+|--out|scenario file '|vehicle file '|vehicle = |"
                   r"unknown (vehicle|scenario)")
EXPECTED_FILES = {"metrics.json", "scenario.toml", "details.json", "timeseries.nc"}


@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(case())
def test_any_scenario_or_vehicle_file_ends_in_0_2_or_3(files):
    scenario, vehicle = files
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        (d / "s.toml").write_bytes(scenario)
        if vehicle is not None:
            (d / "veh.toml").write_bytes(vehicle)
        out = d / "out"
        err, sout = io.StringIO(), io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(sout):
            rc = main(["run", str(d / "s.toml"), "--out", str(out), "--duration", "0.05", "--no-plots"])
        err = err.getvalue()
        assert rc in (0, 2, 3), (rc, err)
        assert "Traceback" not in err
        if rc == 2:
            assert FIELD.search(err), err
            assert not out.exists()
        else:
            assert {p.name for p in out.iterdir()} == EXPECTED_FILES
        assert [p.name for p in d.iterdir() if p.name.startswith(".")] == []  # no temporary folder left
