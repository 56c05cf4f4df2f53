"""``wdpr-hil emulate-rig``: the IMAC-style controller, drives and mechanism, emulated on
a CAN bus (:mod:`wdpr_hil.runs.rig_emulator`)."""

from wdpr_hil import defaults
from wdpr_hil.can.host_link import MODES, PACED
from wdpr_hil.cli.arguments import input_file, nonnegative_int, positive_float
from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.rig import load_rig, with_period



def add_emulate_rig_arguments(parser):
    """Arguments of ``wdpr-hil emulate-rig``."""
    parser.add_argument("--rig", type=input_file("rig"), default=defaults.DEFAULT_RIG,
                        help=f"rig file (a bundled name or a path; default {defaults.DEFAULT_RIG})")
    parser.add_argument("--gains", type=input_file("gains"), default=defaults.DEFAULT_GAINS,
                        help="gain file whose reference tension sets the homing preload "
                             f"(default {defaults.DEFAULT_GAINS})")
    parser.add_argument("--can-interface", required=True,
                        help="python-can interface (socketcan, virtual, ...)")
    parser.add_argument("--can-channel", required=True, help="channel, e.g. vcan0")
    parser.add_argument("--mode", choices=MODES, default=PACED,
                        help="paced (wall clock, default) or lockstep (one period per command)")
    parser.add_argument("--period", type=positive_float, default=None,
                        help="control period override, s (default: the rig's)")
    parser.add_argument("--wire-model", default="elastic",
                        choices=["elastic", "bilateral_rigid"])
    parser.add_argument("--log", default="rig_emulator.mcap", help="MCAP log of the emulator")
    parser.add_argument("--once", action="store_true",
                        help="exit when the host's session ends (disable, or a fault and "
                             "silence)")
    parser.add_argument("--idle-exit", type=positive_float, default=None,
                        help="exit after this many s without any frame")
    parser.add_argument("--realtime-priority", type=nonnegative_int, default=0, metavar="N",
                        help="run the loop under SCHED_FIFO at priority N (1-99; needs root or "
                             "CAP_SYS_NICE; default 0: normal scheduling)")
    parser.set_defaults(handler=emulate_rig_main)


def emulate_rig_main(args):
    """Handler of ``wdpr-hil emulate-rig``."""
    from wdpr_hil.runs.rig_emulator import run_emulator
    rig = with_period(load_rig(args.rig), args.period)
    run_emulator(rig, load_gains(args.gains), args.can_interface, args.can_channel,
                 args.mode, args.log, args.wire_model, once=args.once,
                 idle_exit_s=args.idle_exit, realtime_priority=args.realtime_priority)
    return 0
