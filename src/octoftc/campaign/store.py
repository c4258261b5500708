"""Campaign results that survive interruption: a Parquet dataset of part files.

Layout of an output folder ``DIR``::

    DIR/sweep.json                 the specification (resume checks it)
    DIR/results.parquet/           the dataset: one row per finished run
        part-0000000-0000015.parquet   runs 0..15 (each part written to a temporary
        ...                            file and renamed: a part is whole or absent)
    DIR/summary.json               counts and timing of the last (completed) invocation

A finished sweep is *compacted*: the parts are merged into one file sorted by run index
(``part-all.parquet``), so ``pandas.read_parquet("DIR/results.parquet")`` returns the rows
in run order. Interrupted at any moment, the folder holds whole parts only; ``--resume``
reads the run indices present and flies the others. :func:`load_results` is the reader
that also drops a duplicate row (possible only if a compaction was itself interrupted).
"""

from __future__ import annotations

import json
import os
import uuid
import warnings
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import ConfigError
from ..sim.records import METRICS

f64, i64, s, b = pa.float64(), pa.int64(), pa.string(), pa.bool_()

_ARROW = {"f64": f64, "i64": i64, "list_f64": pa.list_(f64)}

#: The schema of a result row: the run's parameters and classification, then the metrics
#: as declared in :data:`octoftc.sim.records.METRICS`, then timing.
SCHEMA = pa.schema([
    ("run_index", i64), ("run_id", s), ("set", s), ("mask", s), ("n_healthy", i64), ("effectiveness_level", f64),
    ("effectiveness", pa.list_(f64)), ("onset_s", f64), ("seed_index", i64), ("seed", i64), ("scenario", s),
    ("duration_s", f64), ("dt_s", f64), ("fdi_delay_s", f64), ("controller", s), ("fdi", s), ("allocation", s),
    ("wind", b), ("noise", b),
    ("mode_predicted", s), ("hover_feasible", b), ("hover_full", b), ("hover_level", b), ("predicted", s),
    ("classification_reason", s), ("trim_max_rpm", f64), ("trim_residual", f64),
    ("completed", b), ("outcome", s), ("failure_time_s", f64), ("failure_reason", s), ("failure_value", f64),
    ("failure_unit", s), ("failure_state", s), ("mode", s), ("healthy_rotors", pa.list_(i64)),
    *[(m.key, _ARROW[m.arrow]) for m in METRICS],
    ("tilt_largest_deg", f64), ("wall_time_s", f64), ("worker", i64),
])

DATASET = "results.parquet"
MANIFEST = "sweep.json"
COMPACT = "part-all.parquet"


class ResultStore:
    """The result dataset of one output folder."""

    def __init__(self, out_dir: str | Path):
        self.out = Path(out_dir)
        self.dir = self.out / DATASET

    # -- manifest ----------------------------------------------------------------------
    def read_manifest(self) -> dict | None:
        p = self.out / MANIFEST
        if not p.is_file():
            return None
        return json.loads(p.read_text())

    def write_manifest(self, spec) -> None:
        from .. import __version__

        self.out.mkdir(parents=True, exist_ok=True)
        data = {"octoftc_version": __version__, "source_digest": _sources(), "spec": json.loads(spec.to_json()),
                "digest": spec.digest, "n_runs": spec.n_runs}
        _atomic_write_bytes(self.out / MANIFEST, (json.dumps(data, indent=2) + "\n").encode())

    # -- parts -------------------------------------------------------------------------
    def parts(self) -> list[Path]:
        if not self.dir.is_dir():
            return []
        return sorted(p for p in self.dir.glob("part-*.parquet") if p.is_file())

    def clean_temporaries(self) -> None:
        if self.dir.is_dir():
            for p in self.dir.glob(".tmp-*"):
                p.unlink(missing_ok=True)

    def done_indices(self) -> set[int]:
        done: set[int] = set()
        for p in self.parts():
            done.update(pq.read_table(p, columns=["run_index"]).column(0).to_pylist())
        return done

    def write_part(self, rows: list[dict]) -> Path:
        """Write ``rows`` as one part, atomically (a temporary file renamed into place)."""
        self.dir.mkdir(parents=True, exist_ok=True)
        rows = sorted(rows, key=lambda r: r["run_index"])
        first, last = rows[0]["run_index"], rows[-1]["run_index"]
        table = pa.Table.from_pylist(rows, schema=SCHEMA)
        path = self.dir / f"part-{first:07d}-{last:07d}.parquet"
        tmp = self.dir / f".tmp-{uuid.uuid4().hex}"
        pq.write_table(table, tmp)
        _fsync(tmp)
        os.replace(tmp, path)
        return path

    def read_table(self) -> pa.Table:
        parts = self.parts()
        if not parts:
            return SCHEMA.empty_table()
        return pa.concat_tables([pq.read_table(p, schema=SCHEMA) for p in parts])

    def compact(self) -> None:
        """Merge all parts into one file sorted by run index (atomically, then drop the parts)."""
        parts = self.parts()
        if not parts or parts == [self.dir / COMPACT]:
            return
        df = _dedupe(self.read_table().to_pandas())
        table = pa.Table.from_pandas(df, schema=SCHEMA, preserve_index=False)
        tmp = self.dir / f".tmp-{uuid.uuid4().hex}"
        pq.write_table(table, tmp)
        _fsync(tmp)
        os.replace(tmp, self.dir / COMPACT)
        for p in parts:
            if p.name != COMPACT:
                p.unlink(missing_ok=True)

    def prepare(self, spec, resume: bool) -> set[int]:
        """Check the folder against ``spec``; return the run indices already done."""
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
            self.write_manifest(spec)
            return set()
        self.clean_temporaries()
        if man.get("digest") != spec.digest:
            old = man.get("spec", {})
            new = json.loads(spec.to_json())
            diff = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
            from .spec import OPTION_OF

            detail = "; ".join(f"{OPTION_OF.get(k, k)} was {old.get(k)!r}, now {new.get(k)!r}" for k in diff)
            raise ConfigError(f"invalid sweep option --resume: the options differ from the sweep in '{self.out}' "
                              f"({detail})", field="--resume", value=str(self.out))
        if man.get("source_digest") not in (None, _sources()):
            warnings.warn(f"octoftc's sources changed since the sweep in '{self.out}' started: the runs flown now "
                          "may differ from those already stored", stacklevel=2)
        done = self.done_indices()
        bad = [i for i in done if i >= spec.n_runs]
        if bad:
            raise ConfigError(f"invalid sweep option --resume: '{self.out}' holds run indices beyond the sweep",
                              field="--resume", value=str(self.out))
        return done


def _sources() -> str:
    from .._numba import _source_digest

    return _source_digest()


def _dedupe(df):
    return df.drop_duplicates(subset="run_index", keep="first").sort_values("run_index", kind="stable").reset_index(
        drop=True)


def load_results(out_dir: str | Path):
    """The results of a sweep folder (or of its ``results.parquet``) as a pandas DataFrame,
    one row per run, sorted by run index."""
    p = Path(out_dir)
    if p.name != DATASET and (p / DATASET).exists():
        p = p / DATASET
    store = ResultStore(p.parent)
    if not store.parts():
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
    tmp.write_bytes(data)
    os.replace(tmp, path)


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
