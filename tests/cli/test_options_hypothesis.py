"""Issue 25, property-based: any options of `octoftc trim`, `compare`, `animate` and
`sweep-report` -- valid or not -- end in an exit code that docs/cli.md documents for that
command, never a traceback or exit 1; exit 2 names the option, the argument or the field
that is wrong; and nothing is left half-written: after exit 2 (and exit 4) the working
folder is exactly as before, after exit 0 the output is complete (a whole video, a whole
HTML page, a comparison folder with every file and every run), and no temporary file is
left anywhere.

Each example gives every option a cheap valid value, except for a few (none, one or
several) that get a hostile one: NaN, infinities, negative, zero, huge and tiny numbers,
numbers that do not parse (`x`, `1e400`, `0x10`), out-of-range integers, unknown names,
duplicates, paths through a file, a folder named like the file, `/proc`, a run folder
where a sweep is expected; `sweep-report` and `animate` also read corrupt copies of their
folders (truncated or garbled Parquet parts and NetCDF logs, mutated or truncated
`sweep.json`, missing files, a log that ends non-finite). So the properties are sharp:
all valid -> exit 0 with a complete output; one hostile value -> exit 2 (or 4 for an
unwritable path) naming that option (or the path); never anything else.

Flights are tiny (0.03-0.05 s runs, 0.1 s logs), the valid speeds of `animate` are at
least 2 (at most 7 frames) and `compare` flies at most 16 runs, so the 305 examples (trim
140, compare 50, animate 55, sweep-report 60) take about 40 s of CPU with a warm Numba
cache. `compare` flies inline (the real executor is built, then replaced by an in-process
one: the pools' start-up would dominate)."""

from __future__ import annotations

import collections
import contextlib
import hashlib
import io
import json
import math
import re
import shutil
import tempfile
from pathlib import Path
from unittest import mock

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from octoftc.cli import main
from octoftc.campaign.executors import InlineExecutor

pytest.importorskip("plotly")

SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])
#: Exit codes per command (docs/cli.md, "Every command: its exit codes and what it leaves
#: on disk"; 130 needs a signal, 3 is `run`'s only).
DOCUMENTED = {"trim": {0, 2}, "compare": {0, 2, 4}, "animate": {0, 2, 4}, "sweep-report": {0, 2, 4}}
#: What an exit-2 message may name: the command's options and arguments, or a field of a file.
NAMES = {
    "trim": ["--healthy", "--vehicle", "--effectiveness", "--rotor-speed-max", "--geometry", "--json", "vehicle"],
    "compare": ["--controllers", "--cases", "--healthy", "--wind", "--seeds", "--seed", "--onset", "--duration",
                "--after", "--scenario", "--workers", "--oversubscribe", "--out", "--resume", "--chunk-size"],
    "animate": ["RUN_DIR", "--out", "--fps", "--speed", "--from", "--to", "--follow"],
    "sweep-report": ["DIR", "--out", "--cdn", "sweep.json"],
}
#: Click's own usage errors name the option or the extra argument.
FIELD = re.compile(r"field '[^']+'|No such option: -{1,2}[\w-]+|Invalid value for '[^']+'|Missing (option|argument)|"
                   r"Option '-{1,2}[\w-]+' requires an argument|unexpected extra argument")
OUTCOMES: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)




def _inline_executor():
    """make_executor patched: the real one validates --workers (and builds nothing), then the
    chunks fly inline."""
    from octoftc.campaign import executors

    real = executors.make_executor

    def make(*a, **k):
        ex = real(*a, **k)
        inline = InlineExecutor()
        inline.warning = getattr(ex, "warning", None)
        return inline

    return mock.patch.object(executors, "make_executor", make)


def cli(args: list[str]) -> tuple[int, str, str]:
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out), _inline_executor():
        rc = main(args)
    return rc, out.getvalue(), err.getvalue()


def tree(root: Path) -> dict[str, str]:
    """Every file and folder under ``root`` with a digest of its bytes."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        out[rel] = "/" if p.is_dir() else hashlib.sha1(p.read_bytes()).hexdigest()
    return out


def hidden(root: Path, before: dict) -> list[str]:
    """Hidden files (temporaries, probes) that were not there before."""
    return [k for k in tree(root) if k not in before and any(part.startswith(".") for part in k.split("/"))]



class Options:
    """The options of one example: valid values, except for up to ``budget`` drawn hostile;
    ``bad`` lists (option, value) of the hostile ones, ``unsure`` marks a value whose
    validity depends on the others (then only the documented codes are checked)."""

    def __init__(self, draw):
        self.draw = draw
        self.budget = draw(st.sampled_from([0, 1, 1, 1, 3]))
        self.bad: list[tuple[str, str]] = []
        self.unsure = False

    def value(self, name: str, good, bad=None, unsure=None):
        if bad is not None and self.budget and self.draw(st.integers(0, 3)) == 0:
            self.budget -= 1
            v = self.draw(bad)
            self.bad.append((name, v))
            return v
        if unsure is not None and self.draw(st.integers(0, 5)) == 0:
            self.unsure = True
            return self.draw(unsure)
        return self.draw(good)

    def option(self, args: list, name: str, good, bad=None, unsure=None, p_given: float = 0.5) -> None:
        """``name value`` appended to ``args``: a valid value in about ``p_given`` of the
        examples (else absent), or a hostile one."""
        v = self.value(name, st.one_of(st.none(), good) if p_given < 1 else good, bad, unsure)
        if v is not None and v is not _ABSENT:
            args += [name, v]

    def extra(self, args: list, junk_args) -> None:
        """Sometimes an unknown option, a missing value or an extra argument."""
        v = self.value("usage", st.none(), junk_args)
        if v is not None:
            args.append(v)


_ABSENT = object()


def check(cmd: str, o: Options, rc: int, out: str, err: str, args: list[str]) -> None:
    """The properties every command shares."""
    OUTCOMES[cmd][rc] += 1
    assert rc in DOCUMENTED[cmd], (rc, args, err[-2000:])
    assert "Traceback" not in err and "Traceback" not in out, (args, err[-2000:])
    if not o.bad and not o.unsure:
        assert rc == 0, ("valid options refused", args, err)
    if o.bad:
        assert rc in (2, 4), ("a hostile value accepted", o.bad, args, err)
    if rc in (2, 4):
        assert err.strip(), args
    if rc == 2:  # names an option, an argument, a field, or the value (a path) it was given
        assert (any(n in err for n in NAMES[cmd]) or FIELD.search(err)
                or any(len(a) > 1 and f"'{a}" in err for a in args[1:])), (args, err)
    if len(o.bad) == 1 and rc in (2, 4):
        name, value = o.bad[0]
        if name == "usage":
            assert FIELD.search(err), (args, err)
        else:  # the message names the option, or the path it was given
            named = name.lstrip("-") in err or (isinstance(value, str) and len(value) > 1 and value in err)
            assert named, (o.bad, args, err)


# -- values -------------------------------------------------------------------------------------
BAD_NUMBERS = ["nan", "-nan", "inf", "-inf", "-1", "1e300", "-1e300", "1e400", "x", "", "1,2", "0x10", "None",
               "True", " "]
BAD_INTS = ["0", "-1", "1.5", "x", "", "1e3", "True", "nan", str(-(2**63))]
JUNK = st.one_of(st.sampled_from(["", " ", ",", ",,", "x", "../../x", "/abs/x", "a" * 300, "nan", "\u00f1", "\x00"]),
                 st.text(max_size=10))
USAGE = st.sampled_from(["--unknown", "-z", "extra"])


def floats(lo: float, hi: float) -> st.SearchStrategy[str]:
    return st.floats(lo, hi).map(repr)


def comma(items: st.SearchStrategy[str], max_size: int = 3, unique: bool = True) -> st.SearchStrategy[str]:
    return st.lists(items, min_size=1, max_size=max_size, unique=unique).map(",".join)


def masks(n: int) -> st.SearchStrategy[str]:
    """Masks of ``n`` rotors with at least two healthy (a single healthy rotor costs `trim`'s
    relaxed-hover search seconds; none healthy is not a set)."""
    return st.text(alphabet="01", min_size=n, max_size=n).filter(lambda m: m.count("1") >= 2)


#: Valid fault sets of the storm8: one or two (size:K only where it means few sets, 8 choose
#: 7 = 8; never `all`, 255 sets).
HEALTHY = comma(st.one_of(masks(8), masks(8), st.sampled_from(["case1", "case2", "case3", "case4", "case5", "cases",
                                                               "Case4", "size:7", "size:8", "11111111"])), 2)


def bad_healthy(n: int = 8) -> st.SearchStrategy[str]:
    return st.one_of(st.sampled_from(["case0", "case6", "size:0", f"size:{n + 1}", "size:-1", "size:x", "size:",
                                      "0" * n, "all_", "al", "1" * (n - 1), "1" * n + "1", "1" * (n - 1) + "x", ","]),
                     masks(n + 2), JUNK.filter(lambda s: s.strip().lower() not in ("all", "cases")))


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """The folders the commands read: a run, a sweep and a comparison (each tiny), the
    corrupt copies and hostile files the options point at."""
    import xarray as xr

    d = tmp_path_factory.mktemp("options")
    with contextlib.chdir(d):
        rc, _, err = cli(["run", "case1", "--out", "run", "--duration", "0.1", "--no-plots"])
        assert rc == 0, err
        rc, _, err = cli(["run", "case1", "--out", "run1", "--duration", "0.001", "--no-plots"])
        assert rc == 0, err  # a one-row log
        rc, _, err = cli(["sweep", "--out", "sweep", "--healthy", "11111110,10001000,case2", "--effectiveness",
                          "1,0.6", "--duration", "0.1", "--quiet"])
        assert rc == 0, err
        rc, _, err = cli(["compare", "--out", "cmp", "--healthy", "case4", "--controllers", "smc,px4",
                          "--duration", "0.05", "--quiet"])
        assert rc == 0, err
    (d / "file").write_text("x")
    (d / "garbage.toml").write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff")
    (d / "nan.toml").write_text('name = "n"\nduration_s = nan\n')
    (d / "veh_bad.toml").write_text('name = "v"\nmass_kg = -1\n')
    for name in ("run_trunc", "run_garbled", "run_nonfinite", "run_allnan", "run_no_ts", "run_no_toml",
                 "run_bad_toml"):
        shutil.copytree(d / "run", d / name)
        ts = d / name / "timeseries.nc"
        if name == "run_trunc":
            ts.write_bytes(ts.read_bytes()[: ts.stat().st_size // 2])
        elif name == "run_garbled":
            raw = bytearray(ts.read_bytes())
            raw[: 4096] = bytes(range(256)) * 16
            ts.write_bytes(bytes(raw))
        elif name in ("run_nonfinite", "run_allnan"):
            with xr.open_dataset(ts) as ds:
                ds = ds.load()
            n0 = 0 if name == "run_allnan" else ds.sizes["time"] // 2
            for v in ds.data_vars:
                if ds[v].dtype.kind == "f":
                    ds[v][n0:] = math.nan
            ts.unlink()
            ds.to_netcdf(ts, engine="h5netcdf")
        elif name == "run_no_ts":
            ts.unlink()
        elif name == "run_no_toml":
            (d / name / "scenario.toml").unlink()
        elif name == "run_bad_toml":
            (d / name / "scenario.toml").write_text("name = [\n")
    return d


def _fresh(work: Path, names: list[str]) -> Path:
    """A temporary working folder with copies of ``names`` from ``work`` and a few fixtures:
    a file, an empty folder, folders named like the outputs, previous outputs."""
    t = Path(tempfile.mkdtemp(dir=work, prefix="ex-"))
    for n in names:
        src = work / n
        if src.is_dir():
            shutil.copytree(src, t / n)
        elif src.exists():
            shutil.copy2(src, t / n)
    (t / "file").write_text("x")
    (t / "empty").mkdir()
    for n in ("dir.mp4", "dir.html"):
        (t / n).mkdir()
    (t / "prev.gif").write_bytes(b"GIF89a previous")
    (t / "prev.html").write_text("<html>previous</html>")
    return t


def _changed(t: Path, before: dict) -> set[str]:
    after = tree(t)
    return {k for k in set(after) | set(before) if before.get(k) != after.get(k)}


def _within(paths: set[str], out: str) -> bool:
    """Every path is ``out``, under it, or a folder created on the way to it."""
    parents = {str(p) for p in Path(out).parents if str(p) != "."}
    return all(k == out or k.startswith(out.rstrip("/") + "/") or k in parents for k in paths)


# -- trim ---------------------------------------------------------------------------------------
LEVELS = comma(st.one_of(floats(0.001, 1.0), st.sampled_from(["1", "0.5", "0.001", "1.0"])), 3)
BAD_LEVELS = st.one_of(st.sampled_from(["0.000999", "1.0000001", "2", "0", "1e-300", "0.5,0.5", "1,1.0", "0.5,",
                                        "0.5,x"]), st.sampled_from(BAD_NUMBERS))


@st.composite
def trim_args(draw):
    o = Options(draw)
    vehicle = draw(st.sampled_from(["storm8", "storm8", "quad-x", "hexa"]))
    n = {"storm8": 8, "quad-x": 4, "hexa": 6}[vehicle]
    args = ["trim"]
    # hexa, quad: one set with at most two rotors failed (their relaxed-hover search costs seconds)
    healthy = HEALTHY if n == 8 else st.one_of(masks(n).filter(lambda m: m.count("0") <= 2),
                                               st.sampled_from([f"size:{n}", f"size:{n - 1}"]))
    o.option(args, "--healthy", healthy, st.one_of(st.just(_ABSENT), bad_healthy(n)), p_given=1)
    o.option(args, "--vehicle", st.just(vehicle) if vehicle != "storm8" else st.sampled_from([None, "storm8"]),
             st.sampled_from(["octo", "", "file", "nope.toml", "garbage.toml", "veh_bad.toml", "a" * 300,
                              "/proc/x.toml", "../../storm8"]), p_given=1)
    o.option(args, "--effectiveness", LEVELS, BAD_LEVELS)
    o.option(args, "--rotor-speed-max", st.one_of(floats(100.0, 1e6), st.just("1e6")),
             st.sampled_from(BAD_NUMBERS + ["0", "1000000.1", "1e154", "1e7", "1e-300", "-0.0"]))
    o.option(args, "--geometry", st.sampled_from(["ring", "printed"] if n == 8 else ["ring"]),
             st.sampled_from(["Ring", "x", "", "ring,"] + ([] if n == 8 else ["printed"])))
    if draw(st.booleans()):
        args.append("--json")
    o.extra(args, st.sampled_from(["--unknown", "extra", "--healthy"]))
    return o, args


@settings(max_examples=140, **SETTINGS)
@given(trim_args())
def test_trim_options(work, drawn):
    o, args = drawn
    t = _fresh(work, ["garbage.toml", "veh_bad.toml"])
    try:
        before = tree(t)
        with contextlib.chdir(t):
            rc, out, err = cli(args)
        check("trim", o, rc, out, err, args)
        assert tree(t) == before  # trim prints only
        if rc == 2:
            assert out == ""  # nothing half-printed before the error
            assert "invalid trim option" in err or FIELD.search(err) or "vehicle" in err, (args, err)
        elif "--json" in args:  # strict JSON (no NaN, no Infinity), every set analysed
            doc = json.loads(out, parse_constant=lambda c: pytest.fail(f"{c} in the JSON of {args}"))
            assert doc["sets"] and all("hover_class" in s for s in doc["sets"])
            if len(doc["sets"]) > 1:
                assert sum(doc["counts"].values()) == len(doc["sets"])
        else:
            lines = out.splitlines()
            assert lines[0].startswith("vehicle ") and out.endswith("\n"), out
            assert lines[-1].startswith("counts: ") or any(": class " in ln for ln in lines), out
    finally:
        shutil.rmtree(t)


# -- compare -----------------------------------------------------------------------------------
CONTROLLERS = st.sampled_from(["smc", "smc-paper", "px4", "indi"])
WINDS = st.sampled_from(["paper-indoor", "light", "moderate", "severe"])
#: --out: a run folder, a file, a path through a file, /proc, the current folder, a sweep (not
#: a comparison), a finished comparison without --resume
BAD_COMPARE_OUT = ["run", "file", "file/x", "/proc/octoftc/x", ".", "sweep", "cmp"]


@st.composite
def compare_args(draw):
    o = Options(draw)
    resume = draw(st.integers(0, 5)) == 0
    out = "cmp" if resume else o.value("--out", st.sampled_from(["new", "new/sub", "empty"]),
                                       st.sampled_from(BAD_COMPARE_OUT))
    args = ["compare", "--out", out] + (["--resume"] if resume else [])

    def opt(name, good, bad, **kw):  # a resumed comparison takes its stored options: only hostile ones here
        o.option(args, name, st.nothing() if resume else good, bad, **kw)

    # at most 2 controllers x 2 winds x 2 sets x 2 seeds (the default is 4 controllers x 5 sets)
    controllers = o.value("--controllers", st.none() if resume else comma(CONTROLLERS, 2), st.one_of(
        st.sampled_from(["lqr", "SMC", "", " ", ",", "smc,smc", "smc, smc"]),
        JUNK.filter(lambda s: not set(s.replace(",", " ").split()) <= {"smc", "px4", "indi", "smc-paper"})))
    if controllers is not None:
        args += ["--controllers", controllers]
    if not resume and draw(st.integers(0, 5)) == 0:
        args.append("--cases")  # 5 sets: one controller
        if ("--controllers", controllers) not in o.bad and "," in (controllers or ","):
            args += ["--controllers", "smc"]
    else:
        opt("--healthy", st.sampled_from(["case4", "11111110", "11111100,case2", "Case2"]), bad_healthy())
    opt("--wind", comma(WINDS, 2), st.sampled_from(["Light", "storm", "light,light", "light,Light", "x,light"]),
        unsure=st.sampled_from(["none", "light,,severe", ""]))
    opt("--seeds", st.sampled_from(["1", "2"]), st.sampled_from(BAD_INTS + ["1000001", str(10**30)]))
    opt("--seed", st.integers(0, 1000).map(str), st.sampled_from(BAD_INTS[1:] + [str(2**63), str(10**30)]))
    opt("--onset", st.one_of(floats(0.0, 0.029), st.sampled_from(["0", "0,0.01", "0.02"])),
        st.sampled_from(BAD_NUMBERS + ["0.05", "1", "0,0", "0.03", "0,nan"]))
    # the duration is always short: 0.03 or 0.05 s (absent = 65 s)
    if not resume:
        args += ["--duration", o.value("--duration", st.sampled_from(["0.05", "0.03"]),
                                       st.sampled_from(BAD_NUMBERS + ["0", "-0.0", "1e-300", "1e-9", "1e9", "0.0005"]))]
    else:
        o.option(args, "--duration", st.nothing(), st.sampled_from(BAD_NUMBERS + ["0", "1e-9"]))
    opt("--after", floats(0.0, 0.029), st.sampled_from(BAD_NUMBERS + ["0.05", "0.03", "100"]))
    opt("--scenario", st.sampled_from(["case1", "case4"]),
        st.sampled_from(["nosuch", "", "garbage.toml", "nan.toml", "file", "run", "a" * 300, "/proc/x.toml"]))
    opt("--workers", st.just("1"), st.sampled_from(["0", "-1", "1.5", "x", "", str(10**30)]))
    if draw(st.integers(0, 5)) == 0:
        args.append("--oversubscribe")
    opt("--chunk-size", st.integers(1, 4).map(str), st.sampled_from(["0", "-1", "1.5", "x", "", "nan"]))
    if draw(st.integers(0, 3)):
        args.append("--quiet")
    o.extra(args, st.sampled_from(["--unknown", "--effectiveness", "extra", "--out"]))
    return o, args, out


def _complete_comparison(folder: Path) -> None:
    from octoftc.campaign.spec import spec_from_json
    from octoftc.campaign.store import load_results

    names = {p.name for p in folder.iterdir()}
    assert {"results.parquet", "sweep.json", "summary.json", "report.md", "figures"} <= names, names
    assert names <= {"results.parquet", "sweep.json", "summary.json", "report.md", "figures", "sweep.lock"}, names
    assert [p.name for p in (folder / "results.parquet").iterdir()] == ["part-all.parquet"]
    man = json.loads((folder / "sweep.json").read_text())
    spec = spec_from_json(json.dumps(man["spec"]))
    df = load_results(folder)
    assert sorted(df["run_index"]) == list(range(spec.n_runs))  # every run, once
    assert set(df["controller"]) == set(spec.controllers)
    figs = list((folder / "figures").iterdir())
    assert figs and all(p.suffix == ".png" and p.stat().st_size > 0 for p in figs)
    assert (folder / "report.md").read_text().strip()


@settings(max_examples=50, **SETTINGS)
@given(compare_args())
def test_compare_options(work, drawn):
    o, args, out = drawn
    t = _fresh(work, ["cmp", "run", "sweep", "garbage.toml", "nan.toml"])
    try:
        before = tree(t)
        with contextlib.chdir(t):
            rc, sout, err = cli(args)
        check("compare", o, rc, sout, err, args)
        assert not hidden(t, before), (args, hidden(t, before))
        if rc in (2, 4):
            assert tree(t) == before, (args, err, _changed(t, before))  # nothing new, a folder untouched
        else:
            _complete_comparison(t / out)
            assert _within(_changed(t, before), out), (args, _changed(t, before))
    finally:
        shutil.rmtree(t)


# -- animate -----------------------------------------------------------------------------------
#: Bad run folders: a one-row log, a truncated or garbled NetCDF, an all-NaN log, missing or
#: corrupt files, a sweep folder, a file, nothing.
BAD_RUNS = ["run1", "run_trunc", "run_garbled", "run_allnan", "run_no_ts", "run_no_toml", "run_bad_toml", "sweep",
            "missing", "file", "empty"]
#: valid speeds >= 2 (at most 0.1 s x 120 fps / 2 + 1 = 7 frames); hostile ones include
#: speeds so small that the video would be far too long (refused before rendering)
BAD_SPEEDS = BAD_NUMBERS + ["0", "-0.0", "1000.0001", "1e-7", "1e-200", "1e-300"]


@st.composite
def animate_args(draw):
    o = Options(draw)
    run_dir = o.value("RUN_DIR", st.just("run"), st.sampled_from(BAD_RUNS), unsure=st.just("run_nonfinite"))
    args = ["animate", run_dir]
    out = o.value("--out", st.sampled_from([None, "v.gif", "v.mp4", "v.GIF", "prev.gif", "new/sub/v.gif"]),
                  st.sampled_from(["v.txt", "v", "dir.mp4", "file/v.mp4", "/proc/octoftc/v.mp4"]))
    if out is not None:
        args += ["--out", out]
    o.option(args, "--fps", floats(1.0, 120.0), st.sampled_from(BAD_NUMBERS + ["0", "0.999", "120.001", "121"]))
    o.option(args, "--speed", floats(2.0, 1000.0), st.sampled_from(BAD_SPEEDS))
    o.option(args, "--from", floats(0.0, 0.05), st.sampled_from(BAD_NUMBERS + ["0.099", "0.1", "-0.001"]))
    o.option(args, "--to", floats(0.06, 0.099), st.sampled_from(BAD_NUMBERS + ["0", "0.1001", "1"]))
    if draw(st.booleans()):
        args.append("--follow")
    if draw(st.integers(0, 4)):
        args.append("--quiet")
    o.extra(args, USAGE)
    return o, args, run_dir, (out if out is not None else f"{run_dir}/flight.mp4")


def _complete_video(path: Path) -> None:
    raw = path.read_bytes()
    if path.suffix.lower() == ".gif":
        assert raw[:6] in (b"GIF87a", b"GIF89a") and raw.endswith(b";"), path
        from PIL import Image

        with Image.open(path) as im:
            assert im.n_frames >= 2
    else:
        assert raw[4:8] == b"ftyp" and b"moov" in raw, path  # a finished MP4 has its index


@settings(max_examples=55, **SETTINGS)
@given(animate_args())
def test_animate_options(work, drawn):
    o, args, run_dir, out = drawn
    t = _fresh(work, [run_dir])
    try:
        before = tree(t)
        with contextlib.chdir(t):
            rc, sout, err = cli(args)
        check("animate", o, rc, sout, err, args)
        assert not hidden(t, before), (args, hidden(t, before))
        if rc in (2, 4):
            assert tree(t) == before, (args, err, _changed(t, before))  # nothing written, a previous file whole
            if rc == 4:
                assert out.rstrip("/") in err, (args, err)  # names the path
        else:
            _complete_video(t / out)
            assert _within(_changed(t, before), out), (args, _changed(t, before))
    finally:
        shutil.rmtree(t)


# -- sweep-report ------------------------------------------------------------------------------
def _mutate_json(draw, doc):
    """Random fields of sweep.json (its top level or its spec) set to hostile values."""
    doc = json.loads(json.dumps(doc))
    spec = doc.get("spec", {})
    for _ in range(draw(st.integers(1, 3))):
        target = spec if draw(st.integers(0, 3)) else doc
        if not target:
            continue
        key = draw(st.sampled_from(sorted(target)))
        target[key] = draw(st.one_of(st.sampled_from([None, True, -1, 0, 1e300, "x", "", [], {}, [1, "a"],
                                                      {"a": 1}, 2**70]),
                                     st.floats(allow_nan=False), st.text(max_size=8)))
    return doc


@st.composite
def report_args(draw):
    o = Options(draw)
    src = o.value("DIR", st.sampled_from(["sweep", "sweep", "cmp", "sweep/results.parquet"]),
                  st.sampled_from(["run", "missing", "file", "empty"]))
    folder = src.split("/")[0]
    # a corrupt copy: a part truncated, a stray unreadable part, no parts, sweep.json truncated
    corrupt = o.value("DIR", st.none(), st.sampled_from(["part-trunc", "part-extra", "part-empty-dir", "no-parts",
                                                         "manifest-trunc"]),
                      unsure=st.sampled_from(["part-garble", "no-manifest", "manifest-mutate", "manifest-type"]))
    if o.bad and o.bad[-1] == ("DIR", corrupt):  # the message names the file
        o.bad[-1] = ("DIR", "sweep.json" if corrupt.startswith("manifest") else "results.parquet")
    mutation = None
    if corrupt == "part-trunc":
        mutation = draw(st.floats(0, 0.99))
    elif corrupt == "part-garble":
        mutation = (draw(st.floats(0, 0.99)), draw(st.binary(min_size=1, max_size=64)))
    elif corrupt == "manifest-mutate":
        mutation = draw(st.data())
    elif corrupt == "manifest-type":
        mutation = draw(st.sampled_from(["[]", "5", "null", '{"spec": 5}', '{"spec": []}', '{"spec": {}}', '""']))
    out = o.value("--out", st.sampled_from([None, "r.html", "r.htm", "R.HTML", "prev.html", "new/sub/r.html"]),
                  st.sampled_from(["r.txt", "r", "dir.html", "file/r.html", "/proc/octoftc/r.html"]))
    args = ["sweep-report", src] + (["--out", out] if out is not None else [])
    if draw(st.booleans()):
        args.append("--cdn")
    o.extra(args, USAGE)
    return o, args, src, folder, corrupt, mutation, out


def _corrupt(folder: Path, corrupt: str | None, mutation) -> None:
    if corrupt is None or not folder.is_dir():
        return
    ds = folder / "results.parquet"
    parts = sorted(ds.glob("*.parquet")) if ds.is_dir() else []
    man = folder / "sweep.json"
    if corrupt == "part-trunc" and parts:
        raw = parts[0].read_bytes()
        parts[0].write_bytes(raw[: int(len(raw) * mutation)])
    elif corrupt == "part-garble" and parts:
        raw = bytearray(parts[0].read_bytes())
        at, junk_bytes = mutation
        k = int(len(raw) * at)
        raw[k: k + len(junk_bytes)] = junk_bytes
        parts[0].write_bytes(bytes(raw))
    elif corrupt == "part-extra" and ds.is_dir():
        (ds / "part-9999999-9999999.parquet").write_bytes(b"PAR1 not really")
    elif corrupt == "part-empty-dir" and ds.is_dir():
        shutil.rmtree(ds)
        ds.mkdir()
    elif corrupt == "no-parts" and ds.is_dir():
        shutil.rmtree(ds)
    elif corrupt == "no-manifest" and man.exists():
        man.unlink()
    elif corrupt == "manifest-trunc" and man.exists():
        man.write_text(man.read_text()[:200])
    elif corrupt == "manifest-mutate" and man.exists():
        man.write_text(json.dumps(_mutate_json(mutation.draw, json.loads(man.read_text()))))
    elif corrupt == "manifest-type" and man.exists():
        man.write_text(mutation)


def _complete_page(path: Path) -> None:
    text = path.read_text(encoding="utf-8").strip()
    assert text.lower().startswith(("<!doctype html", "<html")), text[:80]
    assert text.endswith("</html>") and "Plotly.newPlot" in text, path


@settings(max_examples=60, **SETTINGS)
@given(report_args())
def test_sweep_report_options(work, drawn):
    o, args, src, folder, corrupt, mutation, out = drawn
    t = _fresh(work, [folder])
    try:
        _corrupt(t / folder, corrupt, mutation)
        before = tree(t)
        with contextlib.chdir(t):
            rc, sout, err = cli(args)
        check("sweep-report", o, rc, sout, err, args)
        assert not hidden(t, before), (args, hidden(t, before))
        if rc in (2, 4):
            assert tree(t) == before, (args, err, _changed(t, before))  # nothing written, a previous file whole
            if rc == 4:
                assert out.rstrip("/") in err, (args, err)
        else:
            page = out if out is not None else f"{src}/report.html"
            _complete_page(t / page)
            assert _within(_changed(t, before), page), (args, _changed(t, before))
    finally:
        shutil.rmtree(t)


def test_the_fuzz_reached_both_ends():
    """The examples above both succeed and fail for every command: a fuzz that only ever
    exits 2 checks nothing about complete outputs (meaningful after the whole file)."""
    if set(OUTCOMES) != set(DOCUMENTED):
        pytest.skip("run with the whole file")
    for cmd, counts in OUTCOMES.items():
        assert counts[0] >= 5 and counts[2] >= 5, (cmd, dict(counts))
    assert sum(sum(c.values()) for c in OUTCOMES.values()) >= 300
