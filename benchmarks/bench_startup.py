"""Wall time of the CLI's light commands (issue 23, "Start-up"): `octoftc --help`,
`octoftc cases` and two commands' --help, each run in a fresh interpreter.

Usage:
    python benchmarks/bench_startup.py [--runs 5] [--against REV]

Each command runs ``--runs`` times (after one dropped warm-up round that fills the file
cache) as ``python -m octoftc.cli ...`` and the median is printed. With ``--against REV``
the source tree of git revision REV (``git archive``, into a temporary folder, on
PYTHONPATH) is timed too, interleaved run by run with this tree, so that both see the same
machine load. The same interpreter (this one) runs both.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = (["--help"], ["cases"], ["run", "--help"], ["sweep", "--help"])


def _export(rev: str, into: Path) -> Path:
    tar = into / "src.tar"
    with open(tar, "wb") as fh:
        subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src"], stdout=fh, check=True)
    with tarfile.open(tar) as t:
        t.extractall(into, filter="data")
    return into / "src"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--against", default=None, help="a git revision to time beside this tree")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this tree": ROOT / "src"}
        if args.against:
            trees[args.against] = _export(args.against, Path(tmp))
        times: dict[tuple[str, str], list[float]] = {}
        for round_ in range(args.runs + 1):
            for cmd in COMMANDS:
                for label, src in trees.items():
                    env = dict(os.environ, PYTHONPATH=str(src), COLUMNS="80")
                    t0 = time.perf_counter()
                    r = subprocess.run([sys.executable, "-m", "octoftc.cli", *cmd], env=env, capture_output=True,
                                       cwd=tmp)
                    dt = time.perf_counter() - t0
                    if r.returncode != 0:
                        raise SystemExit(f"{label}: octoftc {' '.join(cmd)} failed:\n{r.stderr.decode()[-2000:]}")
                    if round_:
                        times.setdefault((" ".join(cmd), label), []).append(dt)
    print(f"{'command':22s} {'tree':12s} {'median [s]':>10s}  runs [s]")
    for (cmd, label), v in times.items():
        print(f"octoftc {cmd:14s} {label:12s} {statistics.median(v):10.3f}  {', '.join(f'{x:.3f}' for x in v)}")


if __name__ == "__main__":
    main()
