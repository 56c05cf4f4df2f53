#!/usr/bin/env bash
# Install everything the harness needs into the current Python (run as root in CI, or in a venv).
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install --quiet --upgrade pip
python3 -m pip install --quiet -e '.[test]'
