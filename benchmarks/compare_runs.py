"""Bit-identity of `octoftc run` outputs: two folders of run folders (e.g. a branch against its
base), compared exactly: metrics.json (every key but the wall and compile times), scenario.toml
(bytes) and every variable of timeseries.nc (values, exactly).

Usage: .venv/bin/python benchmarks/compare_runs.py OLD_DIR NEW_DIR
Exit 0 when every run folder present in both is identical, 1 otherwise.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

TIMES = {"wall_time_s", "compile_time_s"}


def compare(a: Path, b: Path) -> list[str]:
    out = []
    ma, mb = (json.loads((p / "metrics.json").read_text()) for p in (a, b))
    out += [f"metrics.{k}: {ma.get(k)!r} != {mb.get(k)!r}" for k in sorted(set(ma) | set(mb))
            if k not in TIMES and ma.get(k) != mb.get(k)]
    if (a / "scenario.toml").read_bytes() != (b / "scenario.toml").read_bytes():
        out.append("scenario.toml differs")
    if (a / "timeseries.nc").exists() or (b / "timeseries.nc").exists():
        import xarray as xr

        with xr.open_dataset(a / "timeseries.nc") as da, xr.open_dataset(b / "timeseries.nc") as db:
            names = sorted(set(da.variables) | set(db.variables))
            for n in names:
                if n not in da.variables or n not in db.variables:
                    out.append(f"timeseries.nc: {n} only in one")
                elif not np.array_equal(da[n].values, db[n].values, equal_nan=da[n].dtype.kind == "f"):
                    out.append(f"timeseries.nc: {n} differs")
    return out


def main(old: str, new: str) -> int:
    bad = 0
    for a in sorted(Path(old).iterdir()):
        b = Path(new) / a.name
        if not (a / "metrics.json").exists() or not (b / "metrics.json").exists():
            continue
        diffs = compare(a, b)
        print(f"{a.name}: {'identical' if not diffs else '; '.join(diffs)}")
        bad += bool(diffs)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
