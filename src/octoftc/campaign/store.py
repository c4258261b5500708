"""Campaign results that survive interruption: a Parquet dataset of part files.

Layout of an output folder ``DIR``::

    DIR/sweep.json                 the specification, with the fully resolved scenario and
                                   vehicle contents and their digest (resume checks it)
    DIR/sweep.lock                 held (fcntl.flock) by the sweep running in DIR, with its pid
    DIR/results.parquet/           the dataset: one row per finished run
        part-0000000-0000015.parquet   runs 0..15 (each part written to a temporary
        ...                            file and renamed: a part is whole or absent)
    DIR/summary.json               counts and timing of the last (completed) invocation

A finished sweep is *compacted*: the parts are merged into one file sorted by run index
(``part-all.parquet``), so ``pandas.read_parquet("DIR/results.parquet")`` returns the rows
in run order. The merge is atomic: the merged file is written into a new folder beside the
dataset, which is then swapped with ``results.parquet`` in one step (Linux
``renameat2(RENAME_EXCHANGE)``; elsewhere two renames, between which the dataset is briefly
absent): a reader sees the parts or the merged file, never both, so never a duplicate row.
Interrupted at any moment, the folder holds whole parts only; ``--resume`` repairs an
interrupted merge, reads the run indices present and flies the others.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import uuid
import warnings
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import ConfigError, OutputError
from ..sim.records import METRICS

f64, i64, s, b = pa.float64(), pa.int64(), pa.string(), pa.bool_()

_ARROW = {"f64": f64, "i64": i64, "list_f64": pa.list_(f64)}

#: The schema of a result row: the run's parameters and classification, then the metrics
#: as declared in :data:`octoftc.sim.records.METRICS`, then timing.
SCHEMA = pa.schema([
    ("run_index", i64), ("run_id", s), ("set", s), ("mask", s), ("n_healthy", i64), ("effectiveness_level", f64),
    ("effectiveness", pa.list_(f64)), ("onset_s", f64), ("seed_index", i64), ("seed", i64), ("scenario", s),
    ("duration_s", f64), ("dt_s", f64), ("fdi_delay_s", f64), ("controller", s), ("controller_kind", s), ("fdi", s),
    ("allocation", s),
    ("wind", b), ("wind_preset", s), ("noise", b), ("start", s), ("foreknowledge", s),
    ("mode_predicted", s), ("hover_feasible", b), ("hover_full", b), ("hover_level", b), ("predicted", s),
    ("classification_reason", s), ("trim_max_rpm", f64), ("trim_residual", f64),
    ("hover_class", s), ("relaxed_tilt_deg", f64), ("relaxed_spin_dps", f64),
    ("completed", b), ("outcome", s), ("failure_time_s", f64), ("failure_reason", s), ("failure_value", f64),
    ("failure_unit", s), ("failure_state", s), ("mode", s), ("healthy_rotors", pa.list_(i64)),
    *[(m.key, _ARROW[m.arrow]) for m in METRICS],
    ("tilt_largest_deg", f64), ("wall_time_s", f64), ("worker", i64),
])

DATASET = "results.parquet"
MANIFEST = "sweep.json"
COMPACT = "part-all.parquet"
LOCK = "sweep.lock"
_MERGE_PREFIX = f".{DATASET}.merge-"
_OLD_PREFIX = f".{DATASET}.old-"


def _failpoint(name: str) -> None:
    """Fault injection for the tests: ``OCTOFTC_FAILPOINT=<name>[,<name>...]`` kills this
    process (SIGKILL, no clean-up) when it reaches the point ``name``."""
    if name in os.environ.get("OCTOFTC_FAILPOINT", "").split(","):
        import signal

        os.kill(os.getpid(), signal.SIGKILL)


class ResultStore:
    """The result dataset of one output folder."""

    def __init__(self, out_dir: str | Path):
        self.out = Path(out_dir)
        self.dir = self.out / DATASET
        self._lock_fd: int | None = None

    def check_folder(self, create: bool = True) -> None:
        """ConfigError unless ``out`` is (or, with ``create``, can become) a folder we can write."""
        try:
            if self.out.exists() and not self.out.is_dir():
                raise ConfigError(f"invalid sweep option --out = '{self.out}': it is a file; give a folder (it is "
                                  "created if missing)", field="--out", value=str(self.out))
            if not create and not self.out.exists():
                return
            self.out.mkdir(parents=True, exist_ok=True)
            if not os.access(self.out, os.W_OK | os.X_OK):
                raise PermissionError(errno.EACCES, "Permission denied", str(self.out))
        except OSError as exc:
            raise ConfigError(f"invalid sweep option --out = '{self.out}': cannot be written: "
                              f"{exc.strerror or exc}", field="--out", value=str(self.out)) from None

    def check_not_foreign(self) -> None:
        """ConfigError if ``out`` holds files but no sweep (a run folder, ...): a new sweep
        would mix its files with them (``run`` refuses a non-empty folder the same way).
        Hidden temporaries and a stale lock do not count."""
        try:
            if not self.out.is_dir():
                return
            names = sorted(p.name for p in self.out.iterdir() if not p.name.startswith(".") and p.name != LOCK)
        except OSError:
            return  # check_folder names the problem
        if names and MANIFEST not in names and DATASET not in names:
            shown = ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")
            raise ConfigError(f"invalid sweep option --out = '{self.out}': the folder is not empty ({shown}) and "
                              f"holds no sweep (no {MANIFEST}); choose a new or empty folder", field="--out",
                              value=str(self.out))

    # -- lock --------------------------------------------------------------------------
    def lock(self) -> None:
        """Take the folder's lock (``sweep.lock``) for this process, or ConfigError naming the
        process that holds it. Released by :meth:`unlock` or when this process ends."""
        import fcntl

        self.check_folder()
        path = self.out / LOCK
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise ConfigError(f"invalid sweep option --out = '{self.out}': cannot create {LOCK}: "
                              f"{exc.strerror or exc}", field="--out", value=str(self.out)) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            try:
                holder = os.read(fd, 200).decode(errors="replace").strip() or "unknown"
            finally:
                os.close(fd)
            raise ConfigError(f"invalid sweep option --out = '{self.out}': another sweep is running in it "
                              f"(pid {holder}, holding {path}); wait for it or choose another folder",
                              field="--out", value=str(self.out)) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._lock_fd = fd

    def unlock(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing the descriptor releases the flock
            self._lock_fd = None

    # -- manifest ----------------------------------------------------------------------
    def read_manifest(self) -> dict | None:
        """The stored ``sweep.json`` (None if absent); ConfigError if it is not a manifest."""
        p = self.out / MANIFEST
        try:
            if not p.is_file():
                return None
            data = json.loads(p.read_bytes().decode("utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise ConfigError(f"invalid sweep folder '{self.out}': {MANIFEST} is unreadable or corrupt ({exc}); "
                              f"move it away to start a new sweep there", field="--out", value=str(self.out)) from None
        if not isinstance(data, dict) or not isinstance(data.get("spec"), dict):
            raise ConfigError(f"invalid sweep folder '{self.out}': {MANIFEST} does not hold a sweep specification",
                              field="--out", value=str(self.out))
        return data

    def write_manifest(self, spec) -> None:
        from .._version import __version__
        from ..scenarios.schema import scenario_digest

        self.out.mkdir(parents=True, exist_ok=True)
        data = {"octoftc_version": __version__, "source_digest": _sources(), "spec": json.loads(spec.to_json()),
                "digest": spec.digest, "scenario_digest": scenario_digest(spec.base_scenario), "n_runs": spec.n_runs}
        _atomic_write_bytes(self.out / MANIFEST, (json.dumps(data, indent=2, allow_nan=False) + "\n").encode())

    # -- parts -------------------------------------------------------------------------
    def parts(self) -> list[Path]:
        if not self.dir.is_dir():
            return []
        return sorted(p for p in self.dir.glob("part-*.parquet") if p.is_file())

    def clean_temporaries(self) -> None:
        """Remove temporary files and repair an interrupted merge (see the module docstring)."""
        old = sorted(self.out.glob(_OLD_PREFIX + "*"))
        if not self.dir.exists() and old:  # killed between the two renames: the old parts are whole
            os.rename(old[0], self.dir)
            old = old[1:]
        for p in old + sorted(self.out.glob(_MERGE_PREFIX + "*")):
            shutil.rmtree(p, ignore_errors=True)
        if self.dir.is_dir():
            for p in self.dir.glob(".tmp-*"):
                p.unlink(missing_ok=True)

    def unreadable_parts(self) -> list[Path]:
        """The part files that cannot be read (truncated, corrupt, another schema)."""
        bad = []
        for p in self.parts():
            try:
                _read_part(p)
            except ConfigError:
                bad.append(p)
        return bad

    def set_aside_unreadable(self) -> list[Path]:
        """Move every unreadable part out of the dataset (to ``DIR/.<name>.unreadable``, kept
        for inspection): its runs count as missing and are flown again. Returns the new paths."""
        moved = []
        for p in self.unreadable_parts():
            dest = self.out / f".{p.name}.unreadable-{uuid.uuid4().hex[:8]}"
            try:
                os.replace(p, dest)
            except OSError as exc:
                raise OutputError(f"cannot move the unreadable results part '{p}' aside: {exc.strerror or exc}",
                                  path=p) from None
            warnings.warn(f"the results part '{p}' is unreadable: moved to '{dest}'; its runs are flown again",
                          stacklevel=2)
            moved.append(dest)
        return moved

    def done_indices(self) -> set[int]:
        """The run indices stored in the readable parts (an unreadable part holds none)."""
        done: set[int] = set()
        for p in self.parts():
            try:
                done.update(_read_part(p, ["run_index"]).column(0).to_pylist())
            except ConfigError:
                continue
        return done

    def write_part(self, rows: list[dict]) -> Path:
        """Write ``rows`` as one part, atomically (a temporary file renamed into place)."""
        self.dir.mkdir(parents=True, exist_ok=True)
        rows = sorted(rows, key=lambda r: r["run_index"])
        first, last = rows[0]["run_index"], rows[-1]["run_index"]
        table = pa.Table.from_pylist(rows, schema=SCHEMA)
        path = self.dir / f"part-{first:07d}-{last:07d}.parquet"
        tmp = self.dir / f".tmp-{uuid.uuid4().hex}"
        try:
            pq.write_table(table, tmp)
            _fsync(tmp)
            os.replace(tmp, path)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise OutputError(f"cannot write the results part '{path}': {exc.strerror or exc}", path=path) from None
        return path

    def read_table(self) -> pa.Table:
        parts = self.parts()
        if not parts:
            return SCHEMA.empty_table()
        return pa.concat_tables([_read_part(p) for p in parts])

    def compact(self) -> None:
        """Merge all parts into one file sorted by run index, atomically: the merged file is
        written into a new folder, which then takes the place of the dataset in one step."""
        parts = self.parts()
        if not parts or parts == [self.dir / COMPACT]:
            return
        df = _dedupe(self.read_table().to_pandas())
        table = pa.Table.from_pandas(df, schema=SCHEMA, preserve_index=False)
        new = self.out / f"{_MERGE_PREFIX}{os.getpid()}-{uuid.uuid4().hex[:8]}"
        new.mkdir()
        pq.write_table(table, new / COMPACT)
        _fsync(new / COMPACT)
        _failpoint("merge-written")
        from ..analysis.io import _exchange

        if _exchange(new, self.dir):  # `new` now holds the old parts
            _failpoint("merge-swapped")
            shutil.rmtree(new, ignore_errors=True)
            return
        old = self.out / f"{_OLD_PREFIX}{os.getpid()}-{uuid.uuid4().hex[:8]}"
        os.rename(self.dir, old)
        _failpoint("merge-between-renames")
        os.rename(new, self.dir)
        shutil.rmtree(old, ignore_errors=True)

    def prepare(self, spec, resume: bool) -> set[int]:
        """Check the folder against ``spec``; return the run indices already done."""
        self.check_folder()
        if resume:
            self.clean_temporaries()
        man = self.read_manifest()
        has_rows = bool(self.parts())
        if not resume:
            if man is not None or has_rows:
                raise ConfigError(f"invalid sweep option --out = '{self.out}': it already holds a sweep "
                                  f"({MANIFEST} / {DATASET}); use --resume to continue it or choose another folder",
                                  field="--out", value=str(self.out))
            self.write_manifest(spec)
            return set()
        if man is None:
            if has_rows:
                raise ConfigError(f"invalid sweep option --resume: '{self.out}' has results but no {MANIFEST}",
                                  field="--resume", value=str(self.out))
            raise ConfigError(f"invalid sweep option --resume: '{self.out}' holds no sweep (no {MANIFEST}); run "
                              "without --resume to start one there", field="--resume", value=str(self.out))
        if man.get("digest") != spec.digest:
            raise ConfigError(f"invalid sweep option --resume: the sweep differs from the one in '{self.out}' "
                              f"({describe_spec_change(man.get('spec', {}), json.loads(spec.to_json()))})",
                              field="--resume", value=str(self.out))
        self.set_aside_unreadable()  # a corrupt part is missing: its runs are flown again
        if man.get("source_digest") not in (None, _sources()):
            warnings.warn(f"octoftc's sources changed since the sweep in '{self.out}' started: the runs flown now "
                          "may differ from those already stored", stacklevel=2)
        done = self.done_indices()
        bad = [i for i in done if i >= spec.n_runs]
        if bad:
            raise ConfigError(f"invalid sweep option --resume: '{self.out}' holds run indices beyond the sweep",
                              field="--resume", value=str(self.out))
        return done


def describe_spec_change(old: dict, new: dict) -> str:
    """What differs between two stored specs: options by their flag, scenario and vehicle
    contents by their dotted field (``scenario: wind.preset was 'a', now 'b'``)."""
    from .spec import OPTION_OF, describe_changes

    out = []
    for k in sorted(set(old) | set(new)):
        if k == "resolved":
            if not old.get(k):
                out.append(f"{MANIFEST} has no resolved scenario (written by an older octoftc)")
                continue
            ch = describe_changes(old.get(k), new.get(k))
            vch = [c for c in ch if c.startswith("vehicle")]
            sch = [c for c in ch if not c.startswith("vehicle")]
            if sch:
                out.append("scenario contents changed: " + ", ".join(sch[:6]) + (" ..." if len(sch) > 6 else ""))
            if vch:
                out.append("vehicle contents changed: " + ", ".join(vch[:6]) + (" ..." if len(vch) > 6 else ""))
        elif old.get(k) != new.get(k):
            out.append(f"{OPTION_OF.get(k, k)} was {old.get(k)!r}, now {new.get(k)!r}")
    return "; ".join(out)


def _sources() -> str:
    from .._numba import _source_digest

    return _source_digest()


def _read_part(p: Path, columns: list[str] | None = None) -> pa.Table:
    """One part file as a table of :data:`SCHEMA`; ConfigError naming the part if it cannot
    be read (truncated or corrupt Parquet, another schema, an I/O error)."""
    try:
        if columns is not None:
            return pq.read_table(p, columns=columns)
        return pq.read_table(p, schema=SCHEMA)
    except (pa.ArrowException, OSError, ValueError, KeyError) as exc:
        raise ConfigError(f"the results part '{p}' is unreadable ({type(exc).__name__}: {str(exc)[:200]}); "
                          "`octoftc sweep --resume` sets it aside and flies its runs again", field="DIR",
                          value=str(p)) from None


def _dedupe(df):
    return df.drop_duplicates(subset="run_index", keep="first").sort_values("run_index", kind="stable").reset_index(
        drop=True)


def load_results(out_dir: str | Path):
    """The results of a sweep folder (or of its ``results.parquet``) as a pandas DataFrame,
    one row per run, sorted by run index."""
    p = Path(out_dir)
    try:
        if p.name != DATASET and (p / DATASET).exists():
            p = p / DATASET
        store = ResultStore(p.parent)
        parts = store.parts()
    except OSError as exc:
        raise ConfigError(f"no sweep results in '{str(out_dir)[:80]}': {exc.strerror or exc}", field="DIR",
                          value=str(out_dir)) from None
    if not parts:
        raise ConfigError(f"no sweep results in '{out_dir}' (expected {DATASET}/ with part files)",
                          field="DIR", value=str(out_dir))
    return _dedupe(store.read_table().to_pandas())


def _fsync(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:
        pass


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".tmp-{uuid.uuid4().hex}-{path.name}")
    try:
        tmp.write_bytes(data)
        _fsync(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write '{path}': {exc.strerror or exc}", path=path) from None


def bitwise_differences(a, b, exclude=("wall_time_s", "worker")) -> list[str]:
    """Columns in which two result frames differ, compared bit for bit (floats by their
    IEEE-754 bit patterns, lists element by element); ``exclude`` the timing columns.

    An empty list means the two sweeps are identical. Rows must be in run order (as
    :func:`load_results` returns them)."""
    import numpy as np

    cols = [c for c in a.columns if c not in exclude]
    diff = [c for c in sorted(set(a.columns) ^ set(b.columns)) if c not in exclude]
    if len(a) != len(b):
        return ["<row count>"] + diff
    for c in cols:
        if c not in b.columns:
            continue
        x, y = a[c].tolist(), b[c].tolist()

        def key(v):
            if v is None:
                return ("none",)
            if isinstance(v, (list, tuple, np.ndarray)):
                return tuple(key(e) for e in v)
            if isinstance(v, float):
                return ("f", np.float64(v).view(np.int64).item()) if v == v else ("nan",)
            return ("v", v)

        if [key(v) for v in x] != [key(v) for v in y]:
            diff.append(c)
    return diff
