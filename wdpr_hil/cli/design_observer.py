"""``wdpr-hil design-observer``: the observer gain P by the LMI of eq. (38) with a
sampling constraint (:mod:`wdpr_hil.design.observer_lmi`), written into a gain file."""

import json

import numpy as np

from wdpr_hil.cli.arguments import TRAJECTORY_KINDS, input_file, positive_float
from wdpr_hil.design.observer_lmi import design_observer_report, write_P_into_gains
from wdpr_hil.json_values import json_safe


def add_design_observer_arguments(parser):
    """Add the options of ``wdpr-hil design-observer`` to an argparse parser."""
    parser.add_argument("--rig", type=input_file("rig"), required=True,
                        help="rig file (a bundled name, e.g. wind_tunnel_8w, or a path)")
    parser.add_argument("--gains", type=input_file("gains"), required=True,
                        help="gain YAML whose Pi is used and whose P, eta are checked")
    parser.add_argument("--trajectory", type=input_file("trajectory"), required=True,
                        help=f"desired motion along which A(X_d) is sampled: {TRAJECTORY_KINDS}")
    parser.add_argument("--bandwidth-max", dest="bandwidth_max", type=positive_float, required=True,
                        help="largest allowed observer bandwidth, the spectral radius of "
                             "K = P A^-1 along the trajectory, rad/s; keep it well below "
                             "the ~210 rad/s drive/wire mode (e.g. 30)")
    parser.add_argument("--out", default=None,
                        help="gain YAML to write with the designed P and eta "
                             "(default: overwrite --gains)")
    parser.add_argument("--eta-factor", dest="eta_factor", type=positive_float, default=1.1,
                        help="design with eta = factor * measured eta (margin for "
                             "deviations from the desired trajectory; default 1.1)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object instead of the text report")
    return parser


def _print_report(r, out_path, written):
    e = r["eta_measured"]
    f = r["file"]
    d = r["design"]
    h = r["period_s"]
    p = print
    p(f"trajectory {r['trajectory']}  (rig {r['rig']}, control period {h * 1e3:g} ms)")
    p(f"eta measured along the trajectory: max ||sym(A_dot)|| = {e['eta']:.4g} N m s "
      f"at t = {e['t_at_max']:.3g} s (full norm {e['eta_full_norm']:.4g}); "
      f"min eig sym(A) = {e['A_min_eig_sym']:.4g}, max ||A^-1|| = {e['A_inv_norm_max']:.4g}")
    if e["A_min_eig_sym"] <= 0:
        p("  WARNING: sym(A) is indefinite on this trajectory: the paper's Lyapunov "
          "functions (eq. 30, 46) are not positive definite there")
    p(f"gain file {r['gains']}: eq. (38) with the file's eta = {f['eta']:g}: "
      f"{'satisfied' if f['lmi_with_file_eta']['satisfied'] else 'VIOLATED'} "
      f"(min eig {f['lmi_with_file_eta']['min_eigenvalue']:.4g}); with the measured eta: "
      f"{'satisfied' if f['lmi_with_measured_eta']['satisfied'] else 'VIOLATED'} "
      f"(min eig {f['lmi_with_measured_eta']['min_eigenvalue']:.4g})")
    p(f"  file's P: bandwidth max rho(P A^-1) = {f['bandwidth_rad_s']:.4g} rad/s; "
      f"forward Euler rho(I - hK) = {f['forward_euler_spectral_radius']:.4g}"
      f"{' (DIVERGES)' if f['forward_euler_spectral_radius'] > 1 else ''}; "
      f"backward Euler rho((I + hK)^-1) = {f['backward_euler_spectral_radius']:.4g}")
    p(f"design (eta = {r['eta_factor']:g} x measured = {r['eta_design']:.4g}, "
      f"bandwidth <= {r['bandwidth_max_rad_s']:g} rad/s, constraint '{d['constraint']}'): "
      f"status {d['status']}")
    if d["P"] is not None:
        P = np.asarray(d["P"])
        p("  P =")
        for row in P:
            p("    [" + ", ".join(f"{x: .5g}" for x in row) + "]")
        p(f"  lambda_min(P) = {d['lambda_min_P']:.4g}; eq. (38) min eig = "
          f"{d['min_eigenvalue_of_lmi']:.4g}; bandwidth = {d['bandwidth_rad_s']:.4g} rad/s; "
          f"forward Euler rho = {d['forward_euler_spectral_radius']:.6g}; "
          f"backward Euler rho = {d['backward_euler_spectral_radius']:.6g}; "
          f"fixed-norm contraction certificate: {d['contraction_certificate']}")
    else:
        p("  no P: the design is infeasible with this eta and bandwidth bound "
          "(nothing written)")
        if "bandwidth_needed_rad_s_at_least" in d:
            p(f"  (eq. 38 needs lambda_min(P) >= eta/2, so this constraint needs "
              f"--bandwidth-max >= {d['bandwidth_needed_rad_s_at_least']:.4g} rad/s at least)")
    y = r["Y"]
    p(f"Y of eq. (50) for the gain set: "
      f"{'positive definite' if y['positive_definite'] else 'NOT positive definite'} "
      f"(min eig of sym(Y) {y['min_eigenvalue']:.4g} at t = {y['t_at_min']:.3g} s)")
    if written:
        p(f"wrote P and eta = {r['eta_design']:.4g} into {out_path}")


def design_observer_main(args) -> int:
    """Run ``wdpr-hil design-observer`` for an argparse Namespace.

    Uses ``args.rig``, ``args.gains``, ``args.trajectory``, ``args.bandwidth_max``
    (rad/s), ``args.out`` (default ``args.gains``), ``args.eta_factor`` (default
    1.1) and ``args.json``.  Returns the exit code: 0 when P was designed and
    written, 1 when the design was infeasible (nothing written).
    """
    out_path = args.out or args.gains
    r = design_observer_report(args.rig, args.gains, args.trajectory, args.bandwidth_max,
                               getattr(args, "eta_factor", 1.1))
    d = r["design"]
    written = d["P"] is not None
    if written:
        write_P_into_gains(args.gains, d["P"], r["eta_design"], out_path)
    r["written"] = str(out_path) if written else None
    if getattr(args, "json", False):
        print(json.dumps(json_safe(r)))
    else:
        _print_report(r, out_path, written)
    return 0 if written else 1
