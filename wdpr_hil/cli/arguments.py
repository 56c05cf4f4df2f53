"""argparse ``type=`` callables and the input-file options shared by the commands.

A bad value is refused by argparse itself (exit 2, usage and the option named), before
any command runs.  Input files take a bundled name or a path
(:func:`wdpr_hil.defaults.resolve_input`); argparse passes string defaults through
``type`` too, so the defaults are bundled names resolved the same way.
"""

import argparse
import math
from pathlib import Path

from wdpr_hil import defaults

# What --trajectory takes, in every command's help.
TRAJECTORY_KINDS = "a sine trajectory of rigs/trajectories or a test program of rigs/programs"


def input_file(kind):
    """``type=`` callable for an input file of ``kind`` (``"rig"``, ``"gains"``, ...).

    Returns
    -------
    callable
        str -> str, the path of the file (an existing path, or the bundled file of that
        name); raises ``argparse.ArgumentTypeError`` naming the bundled alternatives.
    """
    def resolve(text):
        try:
            return str(defaults.resolve_input(kind, text))
        except FileNotFoundError as err:
            raise argparse.ArgumentTypeError(str(err)) from None
    resolve.__name__ = f"{kind} file"  # argparse names the type in its message
    return resolve


def existing_path(text):
    """``type=`` callable: a path that exists (file or folder)."""
    if not Path(text).exists():
        raise argparse.ArgumentTypeError(f"{text}: no such file or folder")
    return text


def _number(text, convert, accept, what):
    try:
        value = convert(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if not (math.isfinite(value) and accept(value)):
        raise argparse.ArgumentTypeError(f"must be {what}, got {text}")
    return value


def positive_float(text):
    """``type=`` callable: a finite number > 0 (durations in s, periods in s, ...)."""
    return _number(text, float, lambda v: v > 0, "a number > 0")


def nonnegative_float(text):
    """``type=`` callable: a finite number >= 0."""
    return _number(text, float, lambda v: v >= 0, "a number >= 0")


def finite_float(text):
    """``type=`` callable: any finite number."""
    return _number(text, float, lambda v: True, "a finite number")


def positive_int(text):
    """``type=`` callable: an integer >= 1."""
    return _number(text, int, lambda v: v >= 1, "an integer >= 1")


def nonnegative_int(text):
    """``type=`` callable: an integer >= 0."""
    return _number(text, int, lambda v: v >= 0, "an integer >= 0")


def fraction(text):
    """``type=`` callable: a number in [0, 1]."""
    return _number(text, float, lambda v: 0 <= v <= 1, "a number in [0, 1]")


def add_input_arguments(parser, *, trajectory_default=None, gains_help="gain file",
                        acceptance=True, repeat_gains=False):
    """``--rig``, ``--gains``, ``--trajectory`` (and ``--acceptance``): bundled names or paths.

    ``trajectory_default`` None makes ``--trajectory`` required.  With
    ``repeat_gains``, ``--gains`` may be given several times: ``args.gains`` is then
    the list of the files given, or None when none was (the caller takes
    :data:`wdpr_hil.defaults.DEFAULT_GAINS`, see :func:`gain_files`).
    """
    bundled = "a bundled name or a path"
    parser.add_argument("--rig", type=input_file("rig"), default=defaults.DEFAULT_RIG,
                        help=f"rig file ({bundled}; default {defaults.DEFAULT_RIG})")
    if repeat_gains:
        parser.add_argument("--gains", type=input_file("gains"), action="append",
                            default=None,
                            help=f"{gains_help} ({bundled}; repeat it to run several over "
                                 f"the same draws; default {defaults.DEFAULT_GAINS})")
    else:
        parser.add_argument("--gains", type=input_file("gains"),
                            default=defaults.DEFAULT_GAINS,
                            help=f"{gains_help} ({bundled}; default {defaults.DEFAULT_GAINS})")
    parser.add_argument("--trajectory", type=input_file("trajectory"),
                        default=trajectory_default, required=trajectory_default is None,
                        help=f"desired motion: {TRAJECTORY_KINDS} ({bundled}"
                             + (f"; default {trajectory_default})" if trajectory_default
                                else ", e.g. pitch_sine or alpha_sweep_pitch_pause)"))
    if acceptance:
        parser.add_argument("--acceptance", type=input_file("acceptance"),
                            default=defaults.DEFAULT_ACCEPTANCE,
                            help=f"pass/fail criteria file ({bundled}; default "
                                 f"{defaults.DEFAULT_ACCEPTANCE})")


def gain_files(args):
    """The gain files of a command whose ``--gains`` repeats (``repeat_gains``): the
    ones given, in order, or the default gain set's alone."""
    return args.gains or [input_file("gains")(defaults.DEFAULT_GAINS)]
