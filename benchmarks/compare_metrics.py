"""Compare the metrics of two `octoftc reproduce` folders or two sweep folders (issue 7:
"same numbers" to 6 significant digits), and list every metric that differs.

Usage: .venv/bin/python benchmarks/compare_metrics.py OLD_DIR NEW_DIR [--digits 6]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

SKIP = {"wall_time_s", "compile_time_s", "worker", "partial", "mode_full_s", "mode_no_yaw_s", "mode_roll_only_s",
        "mode_none_s", "controller", "fdi", "allocation"}


def same(a, b, digits: int) -> bool:
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y, digits) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) and math.isnan(b):
            return True
        return a == b or abs(a - b) <= 0.5 * 10 ** (1 - digits) * max(abs(a), abs(b))
    if isinstance(a, dict) and isinstance(b, dict):
        return all(same(a.get(k), b.get(k), digits) for k in set(a) | set(b) if k not in SKIP)
    return a == b


def runs(d: Path) -> dict[str, dict]:
    if (d / "results.parquet").exists():
        import pandas as pd

        df = pd.read_parquet(d / "results.parquet")
        return {r["run_id"]: {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in r.items()}
                for r in df.to_dict("records")}
    return {p.parent.name: json.loads(p.read_text()) for p in sorted(d.glob("*/metrics.json"))}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--digits", type=int, default=6)
    a = ap.parse_args()
    old, new = runs(Path(a.old)), runs(Path(a.new))
    common = sorted(set(old) & set(new))
    diffs = 0
    for name in common:
        o, n = old[name], new[name]
        bad = [k for k in sorted(set(o) & set(n)) if k not in SKIP and not same(o[k], n[k], a.digits)]
        if bad:
            diffs += 1
            print(f"{name}: " + "; ".join(f"{k}: {o[k]!r} -> {n[k]!r}" for k in bad[:4]))
    print(f"{len(common)} runs compared ({len(set(old) ^ set(new))} in one only); {diffs} differ beyond "
          f"{a.digits} significant digits")


if __name__ == "__main__":
    main()
