"""Time per control period of the CAN codec, each side, each protocol variant.

Usage::

    python benchmarks/can_codec_speed.py [--periods 200] [--batches 50]
        [--reference OLD_PROTOCOL.py]

For each variant (fd, classic) and side the figure is the median over
``--batches`` batches of the batch time divided by ``--periods``, in
microseconds, of one period's work (the best batch is printed too: on a
shared machine it is the better estimate of the codec's own cost):

* host side: ``command_frames`` (encode the command) plus feeding every
  feedback frame of the period to a ``FeedbackAssembler`` (decode, checksum
  check, assembly into a RigFeedback);
* rig side: ``feedback_frames`` plus feeding the command frames to a
  ``CommandAssembler``.

Encode and decode are also printed separately.  For comparison ("before"):

* ``cantools`` lines: the same period's messages encoded and decoded by
  cantools directly (``Message.encode(raw, scaling=False, strict=False)``,
  ``Message.decode(data, decode_choices=False, scaling=False)``; raw values,
  no checksum, no record assembly): what the frame layer alone cost when
  protocol.py went through cantools (it did this and more, e.g. one extra
  encode per frame for the checksum);
* ``--reference FILE``: the whole benchmark also run on another version of
  ``wdpr_hil/can/protocol.py``, e.g. the one before the compiled codec::

      git show <rev>:wdpr_hil/can/protocol.py > /tmp/protocol_before.py
      python benchmarks/can_codec_speed.py --reference /tmp/protocol_before.py
  The frames are built once per
batch outside the timing where they are inputs (the decode timings feed
frames encoded beforehand).  Timings on a shared machine are noisy; compare
figures from the same run.
"""

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import wdpr_hil.can.protocol as current_protocol  # noqa: E402


def load_reference(path):
    """The protocol module in the file ``path`` (another version of protocol.py)."""
    spec = importlib.util.spec_from_file_location("protocol_reference", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module        # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def sample_records(rng, P=current_protocol):
    """A torque command and a feedback record with realistic values (record
    classes of the protocol module ``P``)."""
    TorqueCommand, RigFeedback, Control = P.TorqueCommand, P.RigFeedback, P.Control
    RigState, FaultReason = P.RigState, P.FaultReason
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


def benchmark_variant(variant, periods, batches, rng, P=current_protocol):
    """Figures of one variant with the protocol module ``P``: dict name ->
    (median, best) us per period, and the frame counts."""
    TorqueCommand = P.TorqueCommand
    protocol = P.ImacProtocol(P.default_dbc_path(), variant)
    cmd, fb = sample_records(rng, P)
    commands = [protocol.command_frames(TorqueCommand(k % 256, cmd.torque_N_m, cmd.control))
                for k in range(periods)]
    feedback = []
    for k in range(periods):
        fb.counter = k % 256
        feedback.append(protocol.feedback_frames(fb))
    host_rx, rig_rx = P.FeedbackAssembler(protocol), P.CommandAssembler(protocol)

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


def benchmark_cantools(variant, periods, batches, rng):
    """cantools alone on the period's messages (raw values, no checksum, no
    records): dict name -> (median, best) us per period."""
    protocol = current_protocol.ImacProtocol(current_protocol.default_dbc_path(), variant)
    cmd, fb = sample_records(rng)
    by_id = {m.frame_id: m for m in protocol.database.messages}

    def raw_of(frames):
        return [(by_id[f.arbitration_id], bytes(f.data),
                 by_id[f.arbitration_id].decode(bytes(f.data), decode_choices=False,
                                                scaling=False)) for f in frames]

    command = raw_of(protocol.command_frames(cmd))
    feedback = raw_of(protocol.feedback_frames(fb))

    def encode(items):
        for message, _, raw in items:
            message.encode(raw, scaling=False, strict=False)

    def decode(items):
        for message, data, _ in items:
            message.decode(data, decode_choices=False, scaling=False)

    return {
        "cantools: host period": us_per_period(
            lambda k: (encode(command), decode(feedback)), periods, batches),
        "cantools: rig period": us_per_period(
            lambda k: (encode(feedback), decode(command)), periods, batches),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=int, default=200, help="periods per batch")
    parser.add_argument("--batches", type=int, default=50, help="timed batches")
    parser.add_argument("--reference", type=Path, default=None,
                        help="another protocol.py to time as well (e.g. the version before)")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    modules = [("", current_protocol)]
    if args.reference is not None:
        modules.append(("reference: ", load_reference(args.reference)))
    print(f"CAN codec, us per control period ({args.batches} batches of "
          f"{args.periods} periods): median, best batch")
    for variant in ("fd", "classic"):
        for label, module in modules:
            figures, frames = benchmark_variant(variant, args.periods, args.batches, rng, module)
            print(f"\n{label}{variant}: {frames['command frames']} command frame(s), "
                  f"{frames['feedback frames']} feedback frame(s) per period")
            for name, (median, best) in figures.items():
                print(f"  {name:<32} {median:8.1f} us  {best:8.1f} us")
        for name, (median, best) in benchmark_cantools(
                variant, args.periods, args.batches, rng).items():
            print(f"  {name:<32} {median:8.1f} us  {best:8.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
