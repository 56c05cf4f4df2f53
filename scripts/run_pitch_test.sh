#!/usr/bin/env bash
# Set up, then run the Section 6 pitch test in simulation on the default rig; outputs in reports/pitch_test/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install.sh
wdpr-hil pitch-test --target sim --out reports/pitch_test "$@"
