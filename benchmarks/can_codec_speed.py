"""Time per control period of the CAN codec, each side, each protocol variant.

Usage::

    python benchmarks/can_codec_speed.py [--periods 200] [--batches 50]

For each variant (fd, classic) and side the figure is the median over
``--batches`` batches of the batch time divided by ``--periods``, in
microseconds, of one period's work (the best batch is printed too: on a
shared machine it is the better estimate of the codec's own cost):

* host side: ``command_frames`` (encode the command) plus feeding every
  feedback frame of the period to a ``FeedbackAssembler`` (decode, checksum
  check, assembly into a RigFeedback);
* rig side: ``feedback_frames`` plus feeding the command frames to a
  ``CommandAssembler``.

Encode and decode are also printed separately.  The frames are built once per
batch outside the timing where they are inputs (the decode timings feed
frames encoded beforehand).  Timings on a shared machine are noisy; compare
figures from the same run.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from wdpr_hil.can.protocol import (  # noqa: E402
    CommandAssembler, Control, FaultReason, FeedbackAssembler, ImacProtocol, RigFeedback,
    RigState, TorqueCommand, default_dbc_path)


def sample_records(rng):
    """A torque command and a feedback record with realistic values."""
    cmd = TorqueCommand(counter=0, torque_N_m=rng.uniform(-3.81, 3.81, 8), control=Control.ENABLE)
    fb = RigFeedback(counter=0, position_counts=rng.integers(-2 ** 24, 2 ** 24, 8),
                     velocity_rad_s=rng.uniform(-300, 300, 8),
                     applied_torque_N_m=rng.uniform(-3.81, 3.81, 8),
                     drive_status=np.ones(8, dtype=np.int64), state=RigState.ENABLED,
                     fault=FaultReason.NONE, fault_axis=0, commands_lost=0, checksum_errors=0,
                     counter_errors=0, bad_frames=0)
    return cmd, fb


def us_per_period(work, periods, batches):
    """(median, best) over batches of the time of ``work(k)`` per period k, us."""
    for k in range(periods):       # warm up
        work(k)
    times = np.empty(batches)
    for b in range(batches):
        t0 = time.perf_counter()
        for k in range(periods):
            work(k)
        times[b] = (time.perf_counter() - t0) / periods
    return float(np.median(times)) * 1e6, float(np.min(times)) * 1e6


def benchmark_variant(variant, periods, batches, rng):
    """Figures of one variant: dict name -> (median, best) us per period."""
    protocol = ImacProtocol(default_dbc_path(), variant)
    cmd, fb = sample_records(rng)
    commands = [protocol.command_frames(TorqueCommand(k % 256, cmd.torque_N_m, cmd.control))
                for k in range(periods)]
    feedback = []
    for k in range(periods):
        fb.counter = k % 256
        feedback.append(protocol.feedback_frames(fb))
    host_rx, rig_rx = FeedbackAssembler(protocol), CommandAssembler(protocol)

    def encode_command(k):
        cmd.counter = k % 256
        return protocol.command_frames(cmd)

    def encode_feedback(k):
        fb.counter = k % 256
        return protocol.feedback_frames(fb)

    def decode_feedback(k):
        for frame in feedback[k]:
            record = host_rx.feed(frame)
        assert record is not None
        return record

    def decode_command(k):
        for frame in commands[k]:
            record = rig_rx.feed(frame)
        assert record is not None
        return record

    figures = {
        "host: encode command": us_per_period(encode_command, periods, batches),
        "host: decode feedback": us_per_period(decode_feedback, periods, batches),
        "rig: encode feedback": us_per_period(encode_feedback, periods, batches),
        "rig: decode command": us_per_period(decode_command, periods, batches),
        "host: period (encode + decode)": us_per_period(
            lambda k: (encode_command(k), decode_feedback(k)), periods, batches),
        "rig: period (encode + decode)": us_per_period(
            lambda k: (encode_feedback(k), decode_command(k)), periods, batches),
    }
    frames = {"command frames": len(commands[0]), "feedback frames": len(feedback[0])}
    return figures, frames


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=int, default=200, help="periods per batch")
    parser.add_argument("--batches", type=int, default=50, help="timed batches")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    print(f"CAN codec, us per control period ({args.batches} batches of "
          f"{args.periods} periods): median, best batch")
    for variant in ("fd", "classic"):
        figures, frames = benchmark_variant(variant, args.periods, args.batches, rng)
        print(f"\n{variant}: {frames['command frames']} command frame(s), "
              f"{frames['feedback frames']} feedback frame(s) per period")
        for name, (median, best) in figures.items():
            print(f"  {name:<32} {median:8.1f} us  {best:8.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
