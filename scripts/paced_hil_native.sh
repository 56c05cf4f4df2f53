#!/usr/bin/env bash
# Paced HIL pitch test natively, across two processes, without kernel CAN.
#
#   bash scripts/paced_hil_native.sh DURATION_S OUT_DIR [--period S] [--rig R] [--gains G]
#                                    [--bus B] [--realtime-priority N] [--host-probe-before S]
#                                    [--host-probe auto|around|off]
#
# Builds the run's Jacobian table first when it is missing (`wdpr-hil tables build
# --if-missing`: a first run for a rig and trajectory), then starts
# `wdpr-hil emulate-rig --mode paced` on a python-can `virtual` channel with a
# python-can-remote server in the same process (bound to 127.0.0.1, on a free port), waits
# for the server to listen, then runs `wdpr-hil pitch-test --target hil --mode paced` as a
# second process over `--can-interface remote --can-channel ws://127.0.0.1:PORT/`, at the
# rig's period unless --period says otherwise (--period, --rig, --gains and --bus go to
# both; --bus B is a bus file, a bundled name or a path, as the CLI's: for instance one
# that `wdpr-hil check-host --write-bus imac_fd B` wrote with watchdogs this host holds).
# With 2 or more CPUs the harness's loop runs on the first CPU (the one `wdpr-hil
# check-host` measures; the harness pins its loop's thread itself, for the loop only) and
# the emulator on the second (taskset). The harness's loop runs under SCHED_FIFO at
# priority N (default 10; 0: normal scheduling), for the loop only (`pitch-test
# --realtime-priority N`: its Diagram build and warm-up run under normal scheduling, so
# nothing else on that CPU starves meanwhile). The emulator runs under SCHED_FIFO N as a
# whole when `chrt -f` is permitted: every thread (its python-can-remote server threads,
# started before its loop, too); its log writer process puts itself back to SCHED_IDLE.
# The host is measured beside the loop (`pitch-test --host-probe`, cyclictest from
# rt-tests) on a third CPU where there is one, else before and after the loop on the
# loop's CPU; and before the loop on the loop's CPU either way, for the pre-flight of the
# watchdogs (--host-probe-before S: its length, 0 for none; --host-probe
# off: no probe).
# summary.json's `timing` has the host and the harness side by side and the hygiene steps.
# Writes OUT_DIR/summary.json (with its `bus` section), OUT_DIR/run.mcap,
# OUT_DIR/rig_emulator.mcap, OUT_DIR/emulator.log and OUT_DIR/harness.log; prints the key
# figures.  Ends every process it started, by PID.  Exit 0 only when the run completed.
set -euo pipefail

usage() {
    echo "usage: $0 DURATION_S OUT_DIR [--period S] [--rig R] [--gains G] [--bus B]" \
        "[--realtime-priority N] [--host-probe-before S] [--host-probe auto|around|off]" >&2
    exit 2
}
[ $# -ge 2 ] || usage
DURATION_S=$1
OUT_DIR=$2
shift 2
SHARED=()
TABLE=()
HARNESS_ONLY=()
# (wdpr_hil/defaults.py PACED_REALTIME_PRIORITY: what `wdpr-hil check-host` measures with)
RT_PRIORITY=10
while [ $# -gt 0 ]; do
    case "$1" in
        --period|--rig|--gains|--bus)
            [ $# -ge 2 ] || usage
            # a relative path is the caller's: made absolute, as the processes run in ROOT
            VALUE=$2
            if [ "$1" != --period ] && [ -e "$2" ]; then
                VALUE="$(cd "$(dirname "$2")" && pwd)/$(basename "$2")"
            fi
            SHARED+=("$1" "$VALUE")
            if [ "$1" = --rig ]; then TABLE+=("$1" "$VALUE"); fi
            shift 2 ;;
        --realtime-priority)
            [ $# -ge 2 ] && [[ "$2" =~ ^[0-9]+$ ]] || usage
            RT_PRIORITY=$2
            shift 2 ;;
        --host-probe-before|--host-probe)
            [ $# -ge 2 ] || usage
            HARNESS_ONLY+=("$1" "$2")
            shift 2 ;;
        *) usage ;;
    esac
done

ROOT=$(cd "$(dirname "$0")/.." && pwd)
PY=${PYTHON:-python3}
mkdir -p "$OUT_DIR"
OUT_DIR=$(cd "$OUT_DIR" && pwd)
rm -f "$OUT_DIR/summary.json"
WDPR=("$PY" -m wdpr_hil.cli.app)

PIDS=()
cleanup() {
    local pid
    for pid in "${PIDS[@]}"; do
        if kill -0 "$pid" 2>/dev/null; then
            kill -TERM "$pid" 2>/dev/null || true
        fi
    done
    for pid in "${PIDS[@]}"; do
        for _ in $(seq 50); do
            kill -0 "$pid" 2>/dev/null || break
            sleep 0.1
        done
        if kill -0 "$pid" 2>/dev/null; then
            kill -KILL "$pid" 2>/dev/null || true
        fi
        wait "$pid" 2>/dev/null || true
    done
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# a free TCP port on the loopback address, and a fresh virtual channel name
PORT=$("$PY" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
CHANNEL="wdpr-native-$$"
URL="ws://127.0.0.1:$PORT/"

# CPUs of their own: the harness's loop on the first CPU this script may use (the harness
# pins it), the emulator on the second, the host probe on a third (else around the loop)
# (only with 2 or more and taskset installed)
EMULATOR_PIN=()
PROBE=()
read -r -a CPUS <<<"$("$PY" -c 'import os; print(*sorted(os.sched_getaffinity(0)))')"
if [ "${#CPUS[@]}" -ge 2 ] && command -v taskset >/dev/null 2>&1; then
    EMULATOR_PIN=(taskset -c "${CPUS[1]}")
    if [ "${#CPUS[@]}" -ge 3 ]; then
        PROBE=(--host-probe-cpu "${CPUS[2]}")
        WHERE="beside the loop on CPU ${CPUS[2]}"
    else
        # not beside the emulator: measured, a probe on its CPU stopped 3 runs of 3 at 1 ms
        # (docs/hil.md)
        PROBE=(--host-probe around)
        WHERE="before and after the loop on CPU ${CPUS[0]} (no CPU of its own)"
    fi
    echo "paced_hil_native: harness's loop on CPU ${CPUS[0]}, emulator on CPU ${CPUS[1]}," \
        "host probe $WHERE"
else
    echo "paced_hil_native: ${#CPUS[@]} CPU(s) or no taskset: emulator not pinned; host" \
        "probe before and after the loop"
fi

# SCHED_FIFO: the harness's loop (it asks for it itself, for the loop only), and the
# whole emulator (chrt before exec: every thread), when permitted
RT=()
HARNESS_RT=(--realtime-priority 0)
if [ "$RT_PRIORITY" -gt 0 ]; then
    if command -v chrt >/dev/null 2>&1 && chrt -f "$RT_PRIORITY" true 2>/dev/null; then
        RT=(chrt -f "$RT_PRIORITY")
        HARNESS_RT=(--realtime-priority "$RT_PRIORITY")
        echo "paced_hil_native: the harness's loop and the emulator under SCHED_FIFO" \
            "priority $RT_PRIORITY"
    else
        echo "paced_hil_native: SCHED_FIFO $RT_PRIORITY not permitted (no chrt, or not" \
            "root, no CAP_SYS_NICE and \`ulimit -r\` below $RT_PRIORITY): normal scheduling"
    fi
fi

cd "$ROOT"
# the harness's Jacobian table before the emulator starts: built here on the first run
# for this rig and trajectory (the harness then loads it); nothing waits meanwhile
"${WDPR[@]}" tables build --if-missing "${TABLE[@]}"

# the emulator waits for the harness, however long the harness's first run on a fresh
# machine prepares before it connects (its numba kernels compile for about a minute,
# before it opens the bus); this script ends the emulator when the harness ends
"${RT[@]}" "${EMULATOR_PIN[@]}" "${WDPR[@]}" emulate-rig --mode paced --can-interface virtual \
    --can-channel "$CHANNEL" --serve-remote "127.0.0.1:$PORT" \
    --log "$OUT_DIR/rig_emulator.mcap" --once --idle-exit 600 "${SHARED[@]}" \
    >"$OUT_DIR/emulator.log" 2>&1 &
EMULATOR_PID=$!
PIDS+=("$EMULATOR_PID")
echo "paced_hil_native: emulator pid $EMULATOR_PID, python-can-remote server $URL"

# wait for the server to listen (the emulator starts it once its mechanism is built)
for _ in $(seq 1200); do
    if ! kill -0 "$EMULATOR_PID" 2>/dev/null; then
        echo "paced_hil_native: the emulator ended before its server listened:" >&2
        tail -n 20 "$OUT_DIR/emulator.log" >&2
        exit 1
    fi
    if (exec 3<>"/dev/tcp/127.0.0.1/$PORT") 2>/dev/null; then
        break
    fi
    sleep 0.1
done
if ! (exec 3<>"/dev/tcp/127.0.0.1/$PORT") 2>/dev/null; then
    echo "paced_hil_native: nothing listens on 127.0.0.1:$PORT after 120 s" >&2
    exit 1
fi

"${WDPR[@]}" pitch-test --target hil --mode paced \
    --can-interface remote --can-channel "$URL" --duration "$DURATION_S" \
    --out "$OUT_DIR" --quiet --no-report "${HARNESS_RT[@]}" "${PROBE[@]}" \
    "${HARNESS_ONLY[@]}" "${SHARED[@]}" >"$OUT_DIR/harness.log" 2>&1 &
HARNESS_PID=$!
PIDS+=("$HARNESS_PID")
echo "paced_hil_native: harness pid $HARNESS_PID"
HARNESS_RC=0
wait "$HARNESS_PID" || HARNESS_RC=$?

# the emulator ends by itself when the host's session ends (--once); else the trap ends it
for _ in $(seq 100); do
    kill -0 "$EMULATOR_PID" 2>/dev/null || break
    sleep 0.1
done
cleanup
echo "paced_hil_native: pids $EMULATOR_PID $HARNESS_PID ended"

if [ "$HARNESS_RC" -ne 0 ] || [ ! -f "$OUT_DIR/summary.json" ]; then
    echo "paced_hil_native: the harness failed (exit $HARNESS_RC):" >&2
    tail -n 20 "$OUT_DIR/harness.log" >&2
    exit 1
fi

"$PY" - "$OUT_DIR" <<'EOF'
import json
import sys
from pathlib import Path

import numpy as np

from wdpr_hil.cli.run import timing_text
from wdpr_hil.log.mcap_log import read_run_log

out = Path(sys.argv[1])
s = json.loads((out / "summary.json").read_text())
bus = s["bus"]
errors = read_run_log(out / "run.mcap").groups["/pose_error"]
pitch = np.abs(errors.values[:, errors.field_names.index("pitch_deg")])
median = float(np.median(pitch[errors.times_s >= s["settle_s"]]))
emulator = (out / "emulator.log").read_text()
periods = bus["periods"]


def us(key):
    return "n/a" if bus.get(key) is None else f"{bus[key] * 1e6:.0f} us"


print(f"paced HIL over {bus['interface']} {bus['channel']}, period "
      f"{bus['period_s'] * 1e3:g} ms: {s['stop_reason']}")
print(f"  periods {periods}, deadline misses {bus['deadline_misses']} "
      f"({100.0 * bus['deadline_misses'] / max(1, periods):.3f} %), periods without fresh "
      f"feedback {bus['periods_without_feedback']}, feedback lost {bus['feedback_lost']}, "
      f"late {bus['feedback_late']}")
print(f"  period jitter median {us('period_jitter_median_s')}, p99 "
      f"{us('period_jitter_p99_s')}, max {us('period_jitter_max_s')}; round trip median "
      f"{us('round_trip_median_s')}")
print(f"  pitch error after {s['settle_s']:g} s (deg): max {s['pose_error_max']['pitch_deg']}, "
      f"median {median:.5f}, RMS {s['pose_error_rms']['pitch_deg']}")
print(f"  watchdog stops: {0 if s['stop_reason'] == 'completed' else 1} (harness), "
      f"{emulator.count('FAULT COMMAND_TIMEOUT') + emulator.count('FAULT HOST_HEARTBEAT')}"
      f" (rig); rig: {bus.get('rig_commands_lost')} commands lost; realtime factor "
      f"{s['realtime_factor']:.3f}; pass {s['pass']}")
if s.get("timing"):
    print(timing_text(s["timing"]))
    for warning in (s["timing"].get("preflight") or {}).get("warnings", []):
        print(f"  pre-flight WARNING: {warning}")
sys.exit(0 if s["stop_reason"] == "completed" else 1)
EOF
