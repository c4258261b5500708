"""Issue 24, item 1: a throwaway kind added in a test passes the conformance suite, ``octoftc
compare`` and ``octoftc design`` with no other file edited.

The kinds live in tests/sim/toy_kinds, and so do the checks (tests/sim/toy_kinds/checks.py, read
its docstring). This test runs those checks in a child pytest whose Numba cache is a folder of its
own, ``<cache base>/throwaway-<digest of toy_kinds>``: the loop compiled for a kind outside the
package must not enter the cache the rest of the suite and the sweep workers read (a process that
cannot import the kind's module fails on the loop's cache index), and the digest starts a fresh
cache after any edit of the toy kinds (the package's cache is keyed on the package's sources
only). The folder is kept, so a second run loads the compiled loops.
"""

from __future__ import annotations

import hashlib
import os
import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
CHECKS = HERE / "toy_kinds" / "checks.py"


def throwaway_cache_dir() -> Path:
    from octoftc._numba import cache_dir

    h = hashlib.sha256()
    for p in sorted((HERE / "toy_kinds").glob("toy_*.py")):  # the kinds (not their checks)
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return cache_dir().parent / f"throwaway-{h.hexdigest()[:16]}"


def test_throwaway_kinds_pass_conformance_compare_and_design():
    env = dict(os.environ, OCTOFTC_CACHE_DIR=str(throwaway_cache_dir()))
    env.pop("PYTEST_ADDOPTS", None)
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:xdist", "-p", "no:cacheprovider",
                          str(CHECKS)], env=env, cwd=ROOT, capture_output=True, text=True, timeout=1800)
    log = out.stdout[-6000:] + out.stderr[-2000:]
    assert out.returncode == 0, log
    tail = out.stdout.strip().splitlines()[-1]
    m = re.search(r"(\d+) passed", tail)
    assert m and int(m.group(1)) >= 14, log  # every check ran ...
    assert not re.search(r"failed|error|skipped|deselected", tail), log  # ... and none was left out
