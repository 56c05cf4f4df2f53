"""``wdpr-hil design-gains``: the whole gain set from a rig file and a trajectory
(:mod:`wdpr_hil.design.controller_gains`), written as a gain file with its margins."""

import json
import sys

from wdpr_hil import defaults
from wdpr_hil.cli.arguments import TRAJECTORY_KINDS, input_file, positive_float
from wdpr_hil.config.design_targets import load_design_targets
from wdpr_hil.config.rig import load_rig
from wdpr_hil.config.desired_motion import load_desired_motion
from wdpr_hil.design.controller_gains import design_gains, write_designed_gains
from wdpr_hil.json_values import json_safe


def add_design_gains_arguments(parser):
    """Add the options of ``wdpr-hil design-gains`` to an argparse parser."""
    parser.add_argument("--rig", type=input_file("rig"), default=defaults.DEFAULT_RIG,
                        help="rig file (a bundled name or a path; default %(default)s)")
    parser.add_argument("--trajectory", type=input_file("trajectory"),
                        default=defaults.PITCH_TRAJECTORY,
                        help=f"desired motion along which eta and the observer are designed: "
                             f"{TRAJECTORY_KINDS} (default %(default)s)")
    parser.add_argument("--period", type=positive_float, default=None,
                        help="control period to design for, s (default: the rig's)")
    parser.add_argument("--targets", type=input_file("design"),
                        default=defaults.DEFAULT_DESIGN_TARGETS,
                        help="design-targets file: margins and bandwidth ratios "
                             "(default %(default)s)")
    parser.add_argument("--name", default=None, help="name of the gain set (default "
                        "designed_<rig>_<trajectory>)")
    parser.add_argument("--out", required=True, help="gain YAML to write")
    parser.add_argument("--json", action="store_true",
                        help="print the margins as one JSON object instead of text")
    parser.set_defaults(handler=design_gains_main)
    return parser


def _print_margins(m, out):
    s = m["joint_speed_loop"]
    p = print
    p(f"wrote {out}")
    p(f"control period {m['period_s'] * 1e3:g} ms; lowest rotor-against-wire mode "
      f"{m['drive_mode_rad_s']:.4g} rad/s")
    p(f"joint-speed loop: crossover {s['crossover_rad_s']:.4g} rad/s, phase margin "
      f"{s['phase_margin_deg']:.3g} deg, gain margin {s['gain_margin']:.3g}, delay margin "
      f"{s['delay_margin_s'] * 1e3:.3g} ms (loop delay {s['loop_delay_s'] * 1e3:.3g} ms)")
    if m["joint_speed_gain_N_m_s_per_rad"] < m["joint_speed_gain_rule_N_m_s_per_rad"]:
        p(f"joint-speed gain lowered to {m['joint_speed_gain_N_m_s_per_rad']:.4g} N m s/rad "
          f"(crossover {m['joint_speed_gain_N_m_s_per_rad'] / m['rotor_inertia_kg_m2']:.4g}"
          " rad/s) by the sampled loop's damping")
    if m["vartheta_per_s"] < m["vartheta_rule_per_s"]:
        p(f"vartheta lowered from {m['vartheta_rule_per_s']:.4g} to "
          f"{m['vartheta_per_s']:.4g} 1/s by the sampled loop's damping")
    for mode in m["sampled_loop"]:
        ok = mode["min_damping_ratio"] >= m["sampled_loop_damping_ratio_min"]
        p(f"sampled loop at home, feedback {mode['feedback_age_periods']} period(s) old: "
          f"least damped mode {mode['least_damped_rad_s']:.4g} rad/s, damping ratio "
          f"{mode['min_damping_ratio']:.3g} (target {m['sampled_loop_damping_ratio_min']:g}"
          f"{'' if ok else ', NOT MET'}), spectral radius {mode['spectral_radius']:.5g}")
    p(f"pose error dynamics vartheta {m['vartheta_per_s']:.4g} 1/s "
      f"({m['drive_mode_over_vartheta']:.3g} x below the drive mode); -K_P s1 at "
      f"{m['sliding_bandwidth_rad_s']:.4g} rad/s")
    o, lmi = m["observer"], m["lmi"]
    p(f"observer: bandwidth <= {m['observer_bandwidth_max_rad_s']:.4g} rad/s (reached "
      f"{o['bandwidth_rad_s']:.4g}); eq. (38) with eta {m['eta_design']:.4g}: "
      f"{'satisfied' if lmi['satisfied'] else 'VIOLATED'} (min eig "
      f"{lmi['min_eigenvalue']:.4g}); backward Euler rho "
      f"{o['backward_euler_spectral_radius']:.6g}")
    y = m["Y"]
    p(f"Y of eq. (50): {'positive definite' if y['positive_definite'] else 'NOT positive definite'}"
      f" (min eig {y['min_eigenvalue']:.4g})")
    if m["friction_identification_rate_per_s"] == 0:
        p("friction identification off: the program runs the wind (design targets: "
          "friction_identification_with_wind)")
    else:
        p(f"friction identification at {m['friction_identification_rate_per_s']:.3g} 1/s, "
          f"paused {m['friction_hold_s']:.3g} s after a reversal, then for "
          f"{m['friction_window_s']:.3g} s on the estimate high-passed at "
          f"{m['friction_highpass_rad_s']:.3g} rad/s")


def design_gains_main(args) -> int:
    """Run ``wdpr-hil design-gains``; returns 0 (the file is written) or 1 (no design)."""
    rig = load_rig(args.rig)
    trajectory = load_desired_motion(args.trajectory, rig)
    targets = load_design_targets(args.targets)
    try:
        designed = design_gains(rig, trajectory, targets, args.period, args.name)
    except ValueError as err:
        print(f"wdpr-hil design-gains: {err}; nothing written", file=sys.stderr)
        return 1
    write_designed_gains(designed, args.out, rig, trajectory)
    if args.json:
        print(json.dumps(json_safe({"written": str(args.out), **designed.margins})))
    else:
        _print_margins(designed.margins, args.out)
    return 0
