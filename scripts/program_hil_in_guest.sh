#!/usr/bin/env bash
# A test program (or a sine trajectory) in lock-step HIL over SocketCAN vcan inside
# user-mode-linux, the suite's guest: the emulated rig is given the program and applies its
# aerodynamic load to its mechanism; the harness is not told the load.
#
#   bash scripts/program_hil_in_guest.sh PROGRAM OUT_DIR [--bus B] [--lockstep-wait S]
#                                        [--timeout S]
#
# PROGRAM: a bundled name or a path (e.g. alpha_sweep_pitch_pause). --bus: the bus file
# (default: the rig file's, imac_fd); one vcan channel per bus channel. --lockstep-wait:
# the bus copy's lockstep_timeout_s (default 2.0 s, as the suite's guest tests use: the
# guest's one CPU can leave a process unscheduled for tenths of a second, and the shipped
# 0.2 s then stops a long run, measured: at 25 s of alpha_sweep_pitch_pause). --timeout:
# the guest's, s (default 1800; a lock-step period takes 3-12 ms in the guest).
#
# Writes OUT_DIR/bus_lockstep.yaml (the bus copy), OUT_DIR/run/ (the harness's summary.json,
# run.mcap, index.html), OUT_DIR/rig_emulator.mcap (the emulator's log, with /aero/applied)
# and OUT_DIR/harness.log, OUT_DIR/emulator.log.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"

usage() {
    sed -n '2,18p' "$0" >&2
    exit 2
}
[ $# -ge 2 ] || usage
PROGRAM=$1
OUT_DIR=$2
shift 2
BUS=""
WAIT_S=2.0
TIMEOUT_S=1800
while [ $# -gt 0 ]; do
    case "$1" in
        --bus) [ $# -ge 2 ] || usage; BUS=$2; shift 2 ;;
        --lockstep-wait) [ $# -ge 2 ] || usage; WAIT_S=$2; shift 2 ;;
        --timeout) [ $# -ge 2 ] || usage; TIMEOUT_S=$2; shift 2 ;;
        *) usage ;;
    esac
done
# a relative program path is the caller's: made absolute, as the guest runs in ROOT
if [ -e "$PROGRAM" ]; then PROGRAM="$(cd "$(dirname "$PROGRAM")" && pwd)/$(basename "$PROGRAM")"; fi
mkdir -p "$OUT_DIR"
OUT_DIR="$(cd "$OUT_DIR" && pwd)"

# The bus copy with the lock-step wait, its DBC/EDS path absolute; prints its channels
# (PyYAML, not the round trip: a generated copy, its comments are the original's).
CHANNELS=$(cd "$ROOT" && python3 - "$BUS" "$WAIT_S" "$OUT_DIR/bus_lockstep.yaml" <<'EOF'
import sys
from pathlib import Path

import yaml

from wdpr_hil import defaults
from wdpr_hil.config.bus import load_bus
from wdpr_hil.config.rig import load_rig

given, wait_s, out = sys.argv[1], float(sys.argv[2]), Path(sys.argv[3])
source = (Path(load_rig(defaults.resolve_input("rig", defaults.DEFAULT_RIG)).bus.path)
          if not given else Path(defaults.resolve_input("bus", given)))
data = yaml.safe_load(source.read_text())
for key in ("dbc", "eds"):
    if data.get(key):
        data[key] = str((source.parent / data[key]).resolve())
data["lockstep_timeout_s"] = wait_s
out.write_text(yaml.safe_dump(data, sort_keys=False))
print(",".join(f"vcan{i}" for i in range(len(load_bus(out).channels))))
EOF
)
UML_CHANNELS=()
for channel in ${CHANNELS//,/ }; do UML_CHANNELS+=(--channel "$channel"); done

cat > "$OUT_DIR/guest.sh" <<EOF
#!/usr/bin/env bash
# Run inside the guest by scripts/program_hil_in_guest.sh.
cd "$ROOT"
python3 -m wdpr_hil.cli.app emulate-rig --can-interface socketcan --can-channel $CHANNELS \\
    --mode lockstep --bus "$OUT_DIR/bus_lockstep.yaml" --trajectory "$PROGRAM" \\
    --log "$OUT_DIR/rig_emulator.mcap" --once --idle-exit 900 > "$OUT_DIR/emulator.log" 2>&1 &
EMULATOR=\$!
python3 -m wdpr_hil.cli.app pitch-test --target hil --mode lockstep \\
    --bus "$OUT_DIR/bus_lockstep.yaml" --trajectory "$PROGRAM" --can-interface socketcan \\
    --can-channel $CHANNELS --connect-timeout 300 --out "$OUT_DIR/run" --progress-every 30 \\
    > "$OUT_DIR/harness.log" 2>&1
CODE=\$?
wait \$EMULATOR
exit \$CODE
EOF
cd "$ROOT"
python3 -m wdpr_hil.cli.uml_vcan --timeout "$TIMEOUT_S" "${UML_CHANNELS[@]}" -- \
    bash "$OUT_DIR/guest.sh"
grep -E "PASS|FAIL|stopped|completed" "$OUT_DIR/harness.log" || true
