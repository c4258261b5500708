"""Print the markdown tables of docs/fdi.md from the JSON files of benchmarks/eval_fdi.py.

Usage::  python benchmarks/fdi_table.py out/fdi/kalman.json out/fdi/smo.json ...
"""

import json
import sys


def main():
    for p in sys.argv[1:]:
        d = json.load(open(p))
        print(f"\n`{p}`: detector `{d['detector']}`, telemetry {d['telemetry']}, oracle delay {d['oracle_delay_s']:g} "
              f"s\n")
        print("| wind / final w | runs | missed | isolated correctly | delay median [ms] | delay max [ms] "
              "| <= 100 ms | <= 500 ms | w_hat RMS 1-5 s median / max | false alarms in these runs |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for k, v in d["faults"].items():
            f = lambda x: "-" if x is None else f"{x:.0f}"  # noqa: E731
            print(f"| {k} | {v['runs']} | {v['missed']} | {v['isolated_correctly']} | {f(v['delay_ms_median'])} | "
                  f"{f(v['delay_ms_max'])} | {v['within_100ms']} | {v['within_500ms']} | "
                  f"{v['rms_1to5s_median']:.3f} / {v['rms_1to5s_max']:.3f} | {v['false_alarms_in_fault_runs']} |")
        if "healthy" in d:
            print("\n| healthy 65-s flights | flights | with a false alarm | false alarms | min w_hat |")
            print("|---|---|---|---|---|")
            for k, v in d["healthy"].items():
                print(f"| {k} | {v['flights']} | {v['flights_with_false_alarm']} | {v['false_alarms']} | "
                      f"{v['min_w_hat']:.3f} |")
        print(f"\n(wall {d.get('wall_s', 0):.0f} s)")


if __name__ == "__main__":
    main()
