"""``python3 -m wdpr_hil.cli.uml_vcan [--timeout S] -- CMD ...``: run a command in
user-mode-linux with vcan up (:mod:`wdpr_hil.testing.uml_vcan`)."""

import argparse
import os
import sys

from wdpr_hil.cli.arguments import positive_float
from wdpr_hil.testing.uml_vcan import UmlTimeoutError, run_in_uml, uml_available


def main(argv: list[str] | None = None) -> int:
    """``python3 -m wdpr_hil.cli.uml_vcan [--timeout S] [--no-fd] -- CMD ARGS...``.

    Runs CMD in UML with vcan0 up, streams its output, exits with CMD's exit code
    (124 on timeout, 125 if UML cannot run).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--" in argv:
        split = argv.index("--")
        opts, command = argv[:split], argv[split + 1:]
    else:
        opts, command = argv, []
    parser = argparse.ArgumentParser(prog="python3 -m wdpr_hil.cli.uml_vcan",
                                     description="Run a command in user-mode-linux with vcan up.")
    parser.add_argument("--timeout", type=positive_float, default=900.0, help="seconds (default 900)")
    parser.add_argument("--no-fd", action="store_true", help="keep the classic CAN mtu (16)")
    parser.add_argument("--channel", action="append", help="vcan interface (repeatable; default vcan0)")
    parser.add_argument("--mem", default="2G", help="guest memory (default 2G)")
    parser.add_argument("--cwd", default=os.getcwd(), help="folder to run in (default: here)")
    parser.add_argument("--check", action="store_true", help="only say whether UML is usable")
    parser.add_argument("command", nargs="*", help="the command (after --)")
    args = parser.parse_args(opts)
    command = command or args.command
    if args.check:
        ok, why = uml_available()
        print("user-mode-linux: usable" if ok else f"user-mode-linux: NOT usable: {why}")
        return 0 if ok else 125
    if not command:
        parser.error("no command given (put it after --)")
    try:
        result = run_in_uml(command, cwd=args.cwd, timeout_s=args.timeout,
                            channels=tuple(args.channel or ("vcan0",)), fd_mtu=not args.no_fd,
                            mem=args.mem, stream=sys.stdout)
    except UmlTimeoutError as exc:
        print(f"uml_vcan: {exc}", file=sys.stderr)
        return 124
    except (RuntimeError, ValueError) as exc:
        print(f"uml_vcan: {exc}", file=sys.stderr)
        return 125
    print(f"uml_vcan: exit {result.returncode}, boot {result.boot_s:.1f} s, "
          f"wall {result.wall_s:.1f} s", file=sys.stderr)
    return result.returncode


if __name__ == "__main__":
    sys.exit(main())
