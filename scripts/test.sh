#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# one worker per core (pytest-xdist): the suite is bound by Numba compiles and flights, which
# parallelise; about 10 minutes on 2 cores with a cold Numba cache (docs/architecture.md, "Compile time")
exec .venv/bin/python -m pytest -q -n auto "$@"
