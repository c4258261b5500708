#!/usr/bin/env bash
# Where a Case 1 step's time goes (docs/benchmarks/loop_stages.md): Linux perf samples of a
# process flying Case 1 (full log) repeatedly, JIT addresses named by gdb's `info symbol`,
# shares grouped by kind. Needs perf and gdb (Debian: linux-perf, gdb), and perf_event access.
#   usage: bash benchmarks/profile_loop.sh [SRC_DIR] [SECONDS]    (SRC_DIR default: src)
set -euo pipefail
SRC=${1:-src}; SECS=${2:-8}
PY=${PYTHON:-.venv/bin/python}
TMP=$(mktemp -d)
PYTHONPATH=$SRC $PY - > "$TMP/out" 2>&1 <<'PYEOF' &
import time
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim.engine import simulate
sc = builtin_scenario("case1")
simulate(sc.with_(duration_s=1.0))
print("ready", flush=True)
t0 = time.time()
while time.time() - t0 < 60:
    simulate(sc)
PYEOF
PID=$!
while ! grep -q ready "$TMP/out"; do sleep 0.5; kill -0 $PID 2>/dev/null || { cat "$TMP/out"; exit 1; }; done
sleep 2
perf record -F 5000 -p $PID -o "$TMP/perf.data" -- sleep "$SECS" >/dev/null 2>&1
perf report -i "$TMP/perf.data" --no-children --sort dso,sym 2>/dev/null | awk '!/^#/ && NF' > "$TMP/top"
awk '/JIT/ && n++ < 400 {print $1, $NF}' "$TMP/top" > "$TMP/jit"
args=(); while read -r _ addr; do args+=(-ex "info symbol $addr"); done < "$TMP/jit"
gdb -p $PID -batch "${args[@]}" 2>/dev/null | grep -E ' in section|No symbol' > "$TMP/syms" || true
kill $PID 2>/dev/null || true
paste -d' ' "$TMP/jit" "$TMP/syms" | awk '{pct=$1; sub("%","",pct); print pct, $3}' > "$TMP/jitnamed"
awk '!/JIT/' "$TMP/top" | awk '{pct=$1; sub("%","",pct); print pct, $2, $NF}' > "$TMP/other"
python3 - "$TMP" <<'PYEOF'
import sys, collections
tmp = sys.argv[1]
g = collections.Counter()
named = 0.0
for line in open(f"{tmp}/jitnamed"):
    pct, name = line.split(None, 1); pct = float(pct); name = name.strip(); named += pct
    if name.startswith("NRT_incref") or name.startswith("NRT_decref"):
        g["NRT_incref + NRT_decref (atomic reference counts)"] += pct
    elif "sim4loop" in name or "sim::loop::_run" in name or "sim::loop::advance" in name:
        g["the loop body (advance / _run with the inlined stages)"] += pct
    elif "dryden" in name:
        g["the Dryden step"] += pct
    else:
        g["called kernels (rotor forces, RK4, motor lag, reference, ...)"] += pct
for line in open(f"{tmp}/other"):
    pct, dso, sym = line.split(None, 2); pct = float(pct); sym = sym.strip()
    if "libm" in dso:
        g["libm (sin/cos of RK4 and the DCMs, acos, atan2, asin)"] += pct
    elif sym in ("clear_page_erms",) or "memmove" in sym or "strided_to_contig" in sym or "page_fault" in sym:
        g["fresh pages of the full log (kernel zeroing) and copying it out"] += pct
    elif "pcg64" in sym:
        g["numpy's PCG64 (noise and gusts)"] += pct
    elif "python" in dso or "Py" in sym:
        g["Python (simulate's set-up and results)"] += pct
    else:
        g["other"] += pct
total_jit = sum(float(l.split()[0].rstrip('%')) for l in open(f"{tmp}/top") if "JIT" in l)
g["JIT code beyond the 400 hottest addresses (unnamed)"] += total_jit - named
print("| where | share of the samples |\n|---|---|")
for k, v in g.most_common():
    print(f"| {k} | {v:.1f} % |")
PYEOF
rm -rf "$TMP"
