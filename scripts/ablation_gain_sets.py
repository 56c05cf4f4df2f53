"""Write the ablation's gain sets from rigs/gains/designed_sampled.yaml.

    python3 scripts/ablation_gain_sets.py           # (re)write the four files
    python3 scripts/ablation_gain_sets.py --check   # exit 1 if a file is not up to date

* ``paper_ndo_bsmc.yaml``: designed_sampled's fields (its sampled design of P, Gamma,
  kappa, K_P, the boundary layer and the tension distribution) with every drive-side
  addition off: the paper's observer (eq. 25) and law (eq. 40-48).
* ``paper_bsmc_no_observer.yaml``: the same with ``observer_enabled: false``.
* ``computed_torque_pd.yaml``: the computed-torque PD baseline; its K_p and K_d are
  this script's (docs/controller_design.md, "Computed-torque baseline"), the fields it
  does not use are designed_sampled's.
* ``designed_sampled_no_observer.yaml``: designed_sampled itself with
  ``observer_enabled: false`` (what the observer adds to the reference controller).

Every field keeps its line and comment from designed_sampled unless replaced below, so
a regenerated set differs from it in the fields named here only
(tests/test_computed_torque.py checks that the shipped files are up to date).
"""

import re
import sys
from pathlib import Path

GAINS = Path(__file__).resolve().parents[1] / "rigs" / "gains"
SOURCE = GAINS / "designed_sampled.yaml"

# (value, comment) of the drive-side additions, switched off in every ablation set.
DRIVE_SIDE_OFF = {
    "friction_compensation_N_m": ("0.0", "No friction compensation, N m (a drive-side addition "
                                         "of designed_sampled; the paper's law has none)."),
    "friction_adaptation_rate_per_s": ("0.0", "No friction identification, 1/s (a drive-side "
                                              "addition)."),
    "friction_compensation_max_N_m": ("0.0", "Bound of the friction estimates, N m (0: no "
                                             "compensation)."),
    "identify_viscous_friction": ("false", "No viscous friction identification (a drive-side "
                                           "addition)."),
    "viscous_correction_max_N_m_s_per_rad": ("0.0", "Bound of the viscous correction, "
                                                    "N m s/rad (0: none)."),
    "drive_damping_N_m_s_per_rad": ("0.0", "No drive-mode damping, N m s/rad (a drive-side "
                                           "addition)."),
    "joint_speed_gain_N_m_s_per_rad": ("0.0", "No joint-speed feedback, N m s/rad (a "
                                              "drive-side addition)."),
    "breakaway_offset_time_constant_s": ("0.0", "No breakaway offset, s (a drive-side "
                                                "addition)."),
}
# Fields an ablation set keeps but does not use (designed_sampled's value, comment says so).
UNUSED_WITHOUT_COMPENSATION = ("friction_adaptation_hold_s", "friction_slip_speed_rad_s",
                               "friction_identification_speed_rad_s",
                               "friction_lead_s", "breakaway_creep_time_constant_s",
                               "breakaway_creep_speed_rad_s")
# Fields the computed-torque law does not read.
BACKSTEPPING_ONLY = ("Gamma", "kappa", "chi", "K_P", "sliding_feedback_in_law", "switching",
                     "boundary_layer_width")
OBSERVER_ONLY = ("eta", "P", "Pi", "observer_discretisation")
# The computed-torque gains: per axis the poles -20 and -60 1/s (designed_sampled's
# vartheta and K_P / A_ii at home, rounded), K_p = their product, K_d = their sum.
CTC_POLES = (20.0, 60.0)

PAPER_HEADER = """\
# The paper's structure, for the ablation campaign (docs/controller_design.md, "Ablation"):
# the nonlinear disturbance observer of eq. (25) and the backstepping sliding-mode law of
# eq. (40)-(48), with the sampled design of designed_sampled.yaml (P, Gamma, kappa, K_P, the
# boundary layer, the tension distribution) and WITHOUT its drive-side additions: no friction
# compensation or identification, no drive-mode damping, no joint-speed feedback.
# Written by scripts/ablation_gain_sets.py from designed_sampled.yaml: run it again when that
# set changes.
"""
NO_OBSERVER_HEADER = """\
# The ablation of the observer: paper_ndo_bsmc.yaml with observer_enabled false, everything
# else equal (docs/controller_design.md, "Ablation").  The observer block still exists in the
# Diagram but never updates: its estimate stays zero, so eq. (48) has no D_hat.  What the
# observer adds is the difference between the two sets' campaigns on the same drawn plants.
# Written by scripts/ablation_gain_sets.py from designed_sampled.yaml.
"""
DESIGNED_NO_OBSERVER_HEADER = """\
# The ablation of the observer on the reference controller: designed_sampled.yaml with
# observer_enabled false, everything else equal (docs/controller_design.md, "Ablation").  The
# observer's estimate stays zero and so does its friction identification: the compensation
# keeps its initial Coulomb level.  Written by scripts/ablation_gain_sets.py from
# designed_sampled.yaml.
"""
CTC_HEADER = """\
# The computed-torque PD baseline (CTC, the law CASPR calls ComputedTorqueController), for the
# ablation campaign (docs/controller_design.md, "Computed-torque baseline"): commanded pose
# acceleration a = X_d_ddot + K_d (X_d_dot - X_dot) + K_p (X_d - X), wrench
# w = M(X) a + N(X, X_dot) - w_g from the wires by the same tension distribution as the
# backstepping sets (same T_ref, same bounds) and the same drive-side torque map
# tau = mu T + M0 th_ddot + C0 th_dot; no observer, no friction compensation, no drive-mode
# damping, no joint-speed feedback.  Gains: per axis the poles -20 and -60 1/s, the two real
# poles of designed_sampled's nominal error dynamics (vartheta and K_P / A_ii at home,
# rounded), so both laws have the same bandwidth per axis.  The backstepping and observer
# fields keep designed_sampled's values (unused here).  Written by
# scripts/ablation_gain_sets.py.
"""


def fields(text):
    """[(key, comment lines, value lines)] of a gain file, in order (a value may span
    several lines, as P's rows); the header comments before the first field are dropped."""
    out, comments, current = [], [], None
    for line in text.splitlines():
        if line.startswith("#"):
            comments.append(line)
        elif re.match(r"^[A-Za-z_]\w*:", line):
            current = [line.split(":", 1)[0], comments, [line]]
            out.append(current)
            comments = []
        elif line.strip():
            current[2].append(line)
    return out


def field(key, comment, value):
    return (key, [f"# {comment}"], [f"{key}: {value}"])


def ablation_set(source, header, name, observer_enabled, ctc=False, drive_side=False):
    """The text of one ablation set from designed_sampled's ``source`` text (with
    ``drive_side``, its drive-side additions kept)."""
    out = []
    for key, comments, lines in fields(source):
        if drive_side and key in (*DRIVE_SIDE_OFF, *UNUSED_WITHOUT_COMPENSATION):
            out.append((key, comments, lines))
            continue
        if key == "name":
            out.append(field("name", "Name of the gain set.", f'"{name}"'))
            out.append(field("controller", "Control law: the computed-torque PD baseline."
                             if ctc else "Control law: the backstepping law of eq. (40)-(48).",
                             "computed_torque" if ctc else "backstepping_smc"))
            if ctc:
                p1, p2 = CTC_POLES
                out.append(field("ctc_K_p", f"Position gain diagonal K_p, 1/s^2: the poles' "
                                 f"product {p1:g} x {p2:g}.", str([p1 * p2] * 6)))
                out.append(field("ctc_K_d", f"Velocity gain diagonal K_d, 1/s: their sum "
                                 f"{p1:g} + {p2:g} (damping ratio "
                                 f"{(p1 + p2) / (2 * (p1 * p2) ** 0.5):.2f}).",
                                 str([p1 + p2] * 6)))
        elif key in DRIVE_SIDE_OFF:
            value, comment = DRIVE_SIDE_OFF[key]
            out.append(field(key, comment, value))
        elif key == "observer_enabled":
            out.append(field(key, "Observer on: D_hat enters eq. (48)." if observer_enabled
                             else ("Observer off: the computed-torque law ignores its estimate "
                                   "either way." if ctc else
                                   "Observer off: its estimate stays zero (the ablation)."
                                   + (" The friction identification, which learns from "
                                      "it, stops too." if drive_side else "")),
                             "true" if observer_enabled else "false"))
        elif key in UNUSED_WITHOUT_COMPENSATION:
            out.append((key, [f"{comments[-1]} Unused here (no compensation)."], lines))
        elif ctc and key in BACKSTEPPING_ONLY + OBSERVER_ONLY:
            use = "the backstepping law's" if key in BACKSTEPPING_ONLY else "the observer's"
            out.append((key, [f"{comments[-1]} Unused here ({use}; designed_sampled's "
                              "value)."], lines))
        else:
            out.append((key, comments, lines))
    return header + "".join("\n".join(c + v) + "\n" for _, c, v in out)


def outputs():
    """{path: text} of the four ablation sets."""
    source = SOURCE.read_text()
    return {GAINS / "paper_ndo_bsmc.yaml": ablation_set(source, PAPER_HEADER,
                                                        "paper_ndo_bsmc", True),
            GAINS / "paper_bsmc_no_observer.yaml": ablation_set(
                source, NO_OBSERVER_HEADER, "paper_bsmc_no_observer", False),
            GAINS / "computed_torque_pd.yaml": ablation_set(source, CTC_HEADER,
                                                            "computed_torque_pd", False,
                                                            ctc=True),
            GAINS / "designed_sampled_no_observer.yaml": ablation_set(
                source, DESIGNED_NO_OBSERVER_HEADER, "designed_sampled_no_observer", False,
                drive_side=True)}


def main(argv):
    check = argv == ["--check"]
    if argv and not check:
        print(__doc__, file=sys.stderr)
        return 2
    stale = []
    for path, text in outputs().items():
        if check:
            if not path.is_file() or path.read_text() != text:
                stale.append(path.name)
        else:
            path.write_text(text)
    if stale:
        print(f"not up to date with {SOURCE.name}: {', '.join(stale)}; run "
              "python3 scripts/ablation_gain_sets.py", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
