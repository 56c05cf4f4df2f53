#!/usr/bin/env bash
# Set up, then run the whole test suite (the command CI runs).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install.sh
# Two workers (CI has 2 cores; one where only one is ours): the user-mode-linux guest's
# tests on one while the rest fill both (tests/conftest.py, XDIST_GROUPS).
workers=$(python3 -c 'import os; print(min(2, len(os.sched_getaffinity(0))))')
# --durations: the slowest tests, named in every run (the suite must stay within 12 min).
python3 -m pytest -q -n "$workers" --dist loadgroup --durations=10 "$@"
