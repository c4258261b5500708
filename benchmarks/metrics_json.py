"""Fly built-in scenarios and write their metrics as JSON (sorted keys), for byte-for-byte
comparisons of two trees (issue 7: "same numbers").

Usage: PYTHONPATH=SRC python benchmarks/metrics_json.py OUT.json case1,case2,case3,case4,case5,quadx-1lost
Then compare two trees' outputs with `cmp A.json B.json` (timings are left out).
An item may name a stage kind: ``case2@fdi=kalman``, ``case1@controller=px4``, ``case3@allocation=wls``
(that stage's table at the kind's defaults; ``+`` joins several: ``case2@fdi=smo+controller=indi``).
"""

import json
import sys

from octoftc.campaign.spec import apply_changes
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim.engine import simulate


def main() -> None:
    out = {}
    for item in sys.argv[2].split(","):
        name, _, kinds = item.partition("@")
        sc = builtin_scenario(name)
        if kinds:
            sc = apply_changes(sc, {k: {"kind": v} for k, v in (p.split("=") for p in kinds.split("+"))})
        m = simulate(sc).metrics
        out[item] = {k: v for k, v in m.items() if k not in ("wall_time_s", "compile_time_s")}
    with open(sys.argv[1], "w") as f:
        json.dump(out, f, default=str, sort_keys=True)


if __name__ == "__main__":
    main()
