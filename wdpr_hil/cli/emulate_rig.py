"""``wdpr-hil emulate-rig``: the rig's drives and mechanism, emulated on CAN as the bus
file's profile speaks: the IMAC-style motion controller on one channel
(:mod:`wdpr_hil.runs.rig_emulator`), or eight CiA 402 drives, each on the channel the bus
file gives it (:mod:`wdpr_hil.runs.cia402_emulator`)."""

import argparse

from wdpr_hil import defaults
from wdpr_hil.can.host_link import MODES, PACED
from wdpr_hil.cli.arguments import input_file, nonnegative_int, positive_float
from wdpr_hil.cli.bus_options import add_bus_argument, can_channels, rig_with_bus_option
from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.rig import load_rig, with_period

# python-can-remote's own default port (can_remote.DEFAULT_PORT), for --serve-remote HOST
REMOTE_DEFAULT_PORT = 54701


def remote_address(text):
    """``type=`` callable of ``--serve-remote``: ``HOST[:PORT]`` on a loopback address
    (PORT defaults to python-can-remote's 54701; 0 picks a free one); (host, port)."""
    from wdpr_hil.can.remote_server import loopback_address
    if text.count(":") == 0 or (text.startswith("[") and text.endswith("]")):
        text = f"{text}:{REMOTE_DEFAULT_PORT}"
    try:
        return loopback_address(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def add_emulate_rig_arguments(parser):
    """Arguments of ``wdpr-hil emulate-rig``."""
    parser.add_argument("--rig", type=input_file("rig"), default=defaults.DEFAULT_RIG,
                        help=f"rig file (a bundled name or a path; default {defaults.DEFAULT_RIG})")
    parser.add_argument("--gains", type=input_file("gains"), default=defaults.DEFAULT_GAINS,
                        help="gain file whose reference tension sets the homing preload "
                             f"(default {defaults.DEFAULT_GAINS})")
    parser.add_argument("--can-interface", required=True,
                        help="python-can interface (socketcan, virtual, ...)")
    parser.add_argument("--can-channel", required=True,
                        help="channel(s), one per channel of the bus file, comma-separated in "
                             "its order, e.g. vcan0")
    add_bus_argument(parser, "the emulated drives")
    parser.add_argument("--mode", choices=MODES, default=PACED,
                        help="paced (wall clock, default) or lockstep (one period per command)")
    parser.add_argument("--period", type=positive_float, default=None,
                        help="control period override, s (default: the rig's)")
    parser.add_argument("--wire-model", default=None,
                        choices=["elastic", "bilateral_rigid"],
                        help="mechanism wire model (default: the rig file's wires.model)")
    parser.add_argument("--trajectory", type=input_file("trajectory"), default=None,
                        help="the test program (or sine trajectory) the harness flies: the "
                             "emulated mechanism carries the aerodynamic load of its q(t) "
                             "and the rig file's tunnel section from its first period on "
                             "(the harness is not told it; default: none, the rig file's "
                             "constant preflight.aero_wrench_W)")
    parser.add_argument("--log", default="rig_emulator.mcap", help="MCAP log of the emulator")
    parser.add_argument("--once", action="store_true",
                        help="exit when the host's session ends (disable, or a fault and "
                             "silence)")
    parser.add_argument("--idle-exit", type=positive_float, default=None,
                        help="exit after this many s without any frame")
    parser.add_argument("--realtime-priority", type=nonnegative_int, default=0, metavar="N",
                        help="run the loop under SCHED_FIFO at priority N (1-99; needs root or "
                             "CAP_SYS_NICE; default 0: normal scheduling)")
    parser.add_argument("--serve-remote", type=remote_address, default=None,
                        metavar="HOST[:PORT]",
                        help="also host a python-can-remote server for this bus, on a "
                             "loopback address only (e.g. 127.0.0.1:54701, with "
                             "--can-interface virtual --can-channel NAME); the harness "
                             "connects with --can-interface remote --can-channel "
                             "ws://HOST:PORT/ (imac bus)")
    parser.add_argument("--inject-fault", action="append", default=[], metavar="KIND",
                        help="cia402 bus: a fault of the drives themselves (repeatable): "
                             "drive-fault=NODE (in Fault from power-up), over-speed=NODE@T "
                             "(its over-speed trips in the run period that starts at run time T s)")
    parser.set_defaults(handler=emulate_rig_main)


def emulate_rig_main(args):
    """Handler of ``wdpr-hil emulate-rig``."""
    rig = rig_with_bus_option(with_period(load_rig(args.rig), args.period), args)
    channels = can_channels(rig.bus, args.can_channel)  # one per channel of the bus file
    if args.mode == PACED:  # a watchdog not longer than a period would trip at once
        rig.bus.check_watchdogs(rig.period_s)
    aero = _aero_of_emulated_rig(args, rig)
    if rig.bus.profile == "cia402":
        return _emulate_cia402_drives(args, rig, channels, aero)
    if args.inject_fault:
        raise ValueError("--inject-fault: the emulator's own faults are of a cia402 bus; an "
                         "imac bus's faults are injected by the harness (pitch-test "
                         "--inject-fault)")
    (channel,) = channels   # the imac profile: one channel
    from wdpr_hil.runs.rig_emulator import run_emulator
    run_emulator(rig, load_gains(args.gains), args.can_interface, channel,
                 args.mode, args.log, args.wire_model or rig.wire_model, once=args.once,
                 idle_exit_s=args.idle_exit, realtime_priority=args.realtime_priority,
                 serve_remote=args.serve_remote, aero=aero)
    return 0


def _aero_of_emulated_rig(args, rig):
    """The aerodynamic load of ``--trajectory`` on the emulated rig (None: no
    ``--trajectory``, a rig file without a tunnel section or a motion without wind)."""
    if args.trajectory is None:
        return None
    from wdpr_hil.config.aero import aero_loading_for
    from wdpr_hil.config.desired_motion import load_desired_motion
    return aero_loading_for(rig, load_desired_motion(args.trajectory, rig))


def _emulate_cia402_drives(args, rig, channels, aero):
    """The eight CiA 402 drives on the mechanism, on ``channels`` (one per bus channel)."""
    from wdpr_hil.runs.cia402_emulator import DriveFaults, run_cia402_emulator
    if args.serve_remote is not None:
        raise ValueError("--serve-remote: one python-can-remote server serves one channel; "
                         f"the cia402 bus {rig.bus.name!r} has {len(rig.bus.channels)} (use "
                         "--can-interface socketcan or virtual)")
    faults = DriveFaults.parse(args.inject_fault, rig.bus)
    run_cia402_emulator(rig, load_gains(args.gains), args.can_interface, channels, args.mode,
                        args.log, args.wire_model or rig.wire_model, once=args.once,
                        idle_exit_s=args.idle_exit, realtime_priority=args.realtime_priority,
                        faults=faults, aero=aero)
    return 0
