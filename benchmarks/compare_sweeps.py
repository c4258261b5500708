"""Compare two sweep folders row by row, bit for bit (issue 24: "the 255-set sweep is
bit-identical before and after").

Usage: python benchmarks/compare_sweeps.py OUT_A OUT_B

Each folder is the ``--out`` of ``octoftc sweep`` (for example ``octoftc sweep --healthy all
--out OUT_A`` on one tree and the same on another). Rows are matched by ``run_id``; every
column both tables have is compared exactly (floats by their shortest round-trip text), except
the timing and scheduling columns ``wall_time_s`` and ``worker``. Exits 1 and names the columns
and runs that differ.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pyarrow.parquet as pq

SKIP = ("wall_time_s", "worker")


def load(folder: str):
    df = pq.read_table(Path(folder) / "results.parquet").to_pandas()
    return df.sort_values("run_id").reset_index(drop=True)


def main() -> int:
    a, b = load(sys.argv[1]), load(sys.argv[2])
    if list(a["run_id"]) != list(b["run_id"]):
        print(f"different runs: {len(a)} vs {len(b)} rows")
        return 1
    cols = [c for c in a.columns if c in b.columns and c not in SKIP]
    only = sorted(set(a.columns) ^ set(b.columns))
    bad = []
    for c in cols:
        sa, sb = a[c].map(repr), b[c].map(repr)
        if not sa.equals(sb):
            runs = list(a["run_id"][sa != sb][:5])
            bad.append(c)
            print(f"column {c!r} differs, e.g. in {runs}")
    print(f"{len(a)} rows, {len(cols)} columns compared ({', '.join(SKIP)} left out"
          + (f"; in one table only: {only}" if only else "") + f"): {'identical' if not bad else 'DIFFERENT'}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
