"""The whole gain set from a rig file and a trajectory: ``wdpr-hil design-gains``.

The procedure (docs/controller_design.md, "design-gains") goes from the rig's physics
to the gains, with the ratios and margins of a design-targets file
(:mod:`wdpr_hil.config.design_targets`):

1. Loop delay of a drive, s: tau_d = 2 h + tau_i (the torque computed from the
   sample at t_k acts from t_k + h on, held for h: one period and a half on average;
   the drive's speed is a count difference over the last period, half a period old;
   plus the drive's torque-loop lag tau_i).
2. Joint-speed gain, N m s/rad: above the rotor-against-wire mode a drive is the rotor
   inertia M0 alone, so the speed loop is K_v / (M0 s) e^(-s tau_d), whose crossover
   w_c = K_v / M0 has the phase margin pi/2 - w_c tau_d:  K_v = M0 (pi/2 - PM) / tau_d.
   That holds only while w_c clears the rotor-against-wire mode (by 2x, checked and
   reported): at 1 ms, 242 rad/s against the shipped rig's 195 rad/s is not 2x above
   it, which design-gains reports; the simulations of tests/test_design_gains.py show
   the loop stable there with the 70-deg margin of the targets (40 and 60 deg rang with the
   encoder-measured pose, whose rate comes from the same drive speeds).  At 2 ms the
   1-ms rule rang in simulation at 500 rad/s, a mode of the rotors and the platform on
   the wires; with targets that ask for it (``feedback_age_periods``,
   ``sampled_loop_damping_ratio_min``: ``rigs/design/sampled_loop_paced.yaml``) the
   linearised sampled loop (:mod:`wdpr_hil.design.sampled_loop`) then lowers vartheta and
   K_v until its least damped mode keeps the damping ratio at every feedback age up to
   the targets' (:func:`sampled_loop_limits`).
3. Lowest rotor-against-wire mode, rad/s: w_d = sqrt(k_min mu^2 / M0), k_min the
   stiffest-free (smallest) wire stiffness EA / (L + l_drum) at home.  The pose error
   dynamics vartheta = kappa + Gamma are a fraction of it; -K_P s1 acts at a multiple
   of vartheta on A's diagonal at home; the observer's bandwidth is bounded by a
   multiple of vartheta, and P comes from the LMI of eq. (38) with that bound
   (:func:`wdpr_hil.design.observer_lmi.design_observer_P`), eta measured along the
   trajectory.
4. Friction: the compensation starts from the rig file's Coulomb level; the observer
   identifies the Coulomb level and a viscous correction on line at a fraction of its
   bandwidth, from its high-passed estimate (corner a small fraction of its bandwidth),
   paused a few of its time constants after a reversal and running for a window of
   some thirty after it; the compensation fades below a few encoder counts per period.
5. Pretension: the tension distribution's reference is a multiple of the rig's T_min.
"""

import dataclasses
import json
import math

import numpy as np

from wdpr_hil.config.aero import wind_on
from wdpr_hil.design.sampled_loop import home_linearisation, loop_modes
from wdpr_hil.config.gains import load_gains
from wdpr_hil.design.observer_lmi import (check_lmi, check_Y, design_observer_P,
                                          measure_eta, sampled_observer_radii,
                                          trajectory_model_samples)
from wdpr_hil.files import atomic_write_text
from wdpr_hil.model.kinematics import wire_geometry
from wdpr_hil.model.nominal_model import model_matrices


@dataclasses.dataclass(frozen=True)
class DesignedGains:
    """A designed gain set: its fields in file order with a comment each, and margins.

    ``fields`` is a list of (name, value, comment); ``margins`` a JSON-ready dict of
    what the design reached (bandwidths rad/s, margins deg and 1, LMI eigenvalues).
    """

    fields: list
    margins: dict

    def value(self, name):
        """The designed value of field ``name``."""
        return next(v for n, v, _ in self.fields if n == name)


def loop_delay_s(rig, period_s, feedback_age_periods=0):
    """Mean delay from the rotor's speed to the torque that answers it, s:
    (2 + N) h + tau_i (count-difference speed h / 2, computation and hold 1.5 h, the
    feedback's age N periods, torque loop tau_i)."""
    return (2.0 + feedback_age_periods) * period_s + rig.torque_tau_s


def torque_delay_s(rig, period_s):
    """Mean delay from a torque command to the torque on the rotor, s: 1.5 h + tau_i (the
    command computed at t_k acts over [t_k + h, t_k + 2h], through the torque loop)."""
    return 1.5 * period_s + rig.torque_tau_s


def lowest_drive_mode_rad_s(rig):
    """Lowest rotor-against-wire mode at home, rad/s: sqrt(k_min mu^2 / M0) with
    k_min = EA / (L_max + l_drum) N/m, the longest (softest) wire at the home pose."""
    L, _, _ = wire_geometry(rig.p_PA, rig.p_WB, rig.home_pose)
    k_min = rig.wire_EA_N / (np.max(L) + rig.wire_extra_length_m)
    return float(np.sqrt(k_min * rig.mu ** 2 / rig.M0))


def joint_speed_loop(rig, period_s, phase_margin_deg, feedback_age_periods=0):
    """K_v (N m s/rad) of the phase margin and the loop's figures (rad/s, deg, 1, s)."""
    tau_d = loop_delay_s(rig, period_s, feedback_age_periods)
    pm = math.radians(phase_margin_deg)
    w_c = (0.5 * math.pi - pm) / tau_d
    w_180 = 0.5 * math.pi / tau_d
    return rig.M0 * w_c, {
        "loop_delay_s": tau_d, "crossover_rad_s": w_c, "phase_margin_deg": phase_margin_deg,
        "gain_margin": w_180 / w_c, "delay_margin_s": pm / w_c,
        "phase_crossover_rad_s": w_180}


@dataclasses.dataclass
class _LoopGains:
    """The fields of a gain set that the linearised sampled loop reads
    (:func:`wdpr_hil.design.sampled_loop.closed_loop_matrix`)."""

    vartheta: np.ndarray
    K_P: np.ndarray
    P: np.ndarray
    joint_speed_gain_N_m_s_per_rad: float
    drive_damping_N_m_s_per_rad: float = 0.0
    sliding_feedback_in_law: bool = True
    observer_enabled: bool = True
    observer_discretisation: str = "backward_euler"


def _loop_gains(vartheta, t, A_home, K_v, P=None):
    """The loop's gains at error bandwidth ``vartheta`` (1/s): K_P and the observer by the
    targets' ratios; without the LMI's ``P``, the observer of that bandwidth on A at home,
    P = w_obs A (K = P A^-1 = w_obs I: the bound the LMI's P meets)."""
    w_obs = t.observer_bandwidth_over_error_bandwidth * vartheta
    return _LoopGains(
        vartheta=np.full(6, vartheta),
        K_P=t.sliding_bandwidth_over_error_bandwidth * vartheta * np.diag(A_home),
        P=w_obs * A_home if P is None else np.asarray(P, float),
        joint_speed_gain_N_m_s_per_rad=K_v)


def sampled_loop_damping(rig, gains, period_s, feedback_age_periods, lin):
    """The least damped mode of the linearised sampled loop over feedback ages 0..N: the
    :func:`wdpr_hil.design.sampled_loop.loop_modes` dict of the worst age."""
    modes = [loop_modes(rig, gains, period_s, age, lin)
             for age in range(int(feedback_age_periods) + 1)]
    return min(modes, key=lambda m: m["min_damping_ratio"])


def _largest_passing(passes, upper, steps):
    """The largest x in [0, upper] with passes(x), by bisection over ``steps`` halvings
    (passes is assumed monotone: True below some x*, False above); 0 when even 0 fails,
    ``upper`` when it passes."""
    if passes(upper):
        return upper
    low, high = 0.0, upper
    for _ in range(steps):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if passes(mid) else (low, mid)
    return low


def sampled_loop_limits(rig, t, period_s, vartheta_max, K_v_max, A_home):
    """The error bandwidth vartheta (1/s) and joint-speed gain K_v (N m s/rad) that keep
    the linearised sampled loop's least damped mode at or above
    ``t.sampled_loop_damping_ratio_min`` for every feedback age up to
    ``t.feedback_age_periods``, and the loop's figures.

    The velocity feedback of both loops reaches the drives' torque through the loop
    delay (2 + N) h + tau_i: at the rotor-against-wire and platform-on-wire modes (about
    200-750 rad/s on the shipped rig) that delay turns it from damping into excitation
    once the mode times the delay passes pi / 2, and only the wires' and the rotors' own
    damping is left to hold the mode.  So first vartheta (with K_P and the observer by
    their ratios, and no joint-speed feedback) comes down from ``vartheta_max`` until
    the loop keeps the damping, then K_v from ``K_v_max`` (the phase-margin rule) at
    that vartheta.  With the target 0 nothing is lowered.
    """
    zeta_min = t.sampled_loop_damping_ratio_min
    age = int(t.feedback_age_periods)
    lin = home_linearisation(rig)

    def damping(vt, K_v):
        return sampled_loop_damping(rig, _loop_gains(vt, t, A_home, K_v), period_s, age,
                                    lin)["min_damping_ratio"]

    if zeta_min <= 0:
        return vartheta_max, K_v_max
    # halvings of the search: 2^-12 of the upper bound, far below what the runs resolve
    steps = 12
    vartheta = _largest_passing(lambda x: x > 0 and damping(x, 0.0) >= zeta_min,
                                vartheta_max, steps)
    if vartheta <= 0:
        raise ValueError(
            f"no error bandwidth keeps the sampled loop's damping ratio at "
            f"{zeta_min:g} at a {period_s * 1e3:g} ms period with feedback up to {age} "
            "periods old (targets: sampled_loop_damping_ratio_min, feedback_age_periods)")
    K_v = _largest_passing(lambda x: damping(vartheta, x) >= zeta_min, K_v_max, steps)
    return vartheta, K_v


def home_inertia_diagonal(rig):
    """diag A(X_home) of the consistent-sign model, N m s^2 per pose unit."""
    A, _, _, _ = model_matrices(rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2,
                                rig.M0, rig.C0, rig.mu, np.ascontiguousarray(rig.home_pose),
                                np.zeros(6))
    return np.diag(A).copy()


def design_gains(rig, trajectory, targets, period_s=None, name=None):
    """Derive the gain set of ``rig`` for ``trajectory`` with ``targets``.

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
    trajectory : wdpr_hil.config.trajectory.Trajectory
    targets : wdpr_hil.config.design_targets.DesignTargetsConfig
    period_s : float, optional
        Control period, s (default the rig's).
    name : str, optional
        Name of the gain set (default ``designed_<rig>_<trajectory>``).

    Returns
    -------
    DesignedGains

    Raises
    ------
    ValueError
        The observer LMI has no solution with these targets (the message says which
        bandwidth it would need).
    """
    t = targets
    h = float(rig.period_s if period_s is None else period_s)
    age = int(t.feedback_age_periods)
    K_v_rule, speed_loop = joint_speed_loop(rig, h, t.joint_speed_phase_margin_deg, age)
    w_d = lowest_drive_mode_rad_s(rig)
    vartheta_rule = t.error_bandwidth_fraction_of_drive_mode * w_d
    A_home = model_matrices(rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2, rig.M0,
                            rig.C0, rig.mu, np.ascontiguousarray(rig.home_pose),
                            np.zeros(6))[0]
    vartheta, K_v = sampled_loop_limits(rig, t, h, vartheta_rule, K_v_rule, A_home)
    kappa = t.kappa_share * vartheta
    Gamma = vartheta - kappa
    w_s = t.sliding_bandwidth_over_error_bandwidth * vartheta
    K_P = w_s * home_inertia_diagonal(rig)
    w_obs = t.observer_bandwidth_over_error_bandwidth * vartheta
    eta = measure_eta(rig, trajectory)
    eta_design = t.eta_factor * eta["eta"]
    Pi = np.asarray(t.Pi, float)
    obs = design_observer_P(rig, trajectory, Pi, eta_design, h, w_obs)
    w_obs_ratio = w_obs
    need = obs.get("bandwidth_needed_rad_s_at_least")
    if obs["P"] is None and need and vartheta < vartheta_rule:
        # the sampled loop lowered vartheta below what eq. (38) lets the observer follow: a
        # lower crossover with more observer, at the LMI's least bandwidth and a margin
        w_obs = t.observer_bandwidth_floor_margin * need
        obs = design_observer_P(rig, trajectory, Pi, eta_design, h, w_obs)
    if obs["P"] is None:
        need = obs.get("bandwidth_needed_rad_s_at_least")
        raise ValueError(
            f"the observer LMI (eq. 38) has no solution with bandwidth <= {w_obs:.4g} rad/s "
            f"and eta = {eta_design:.4g} N m s (status {obs['status']})"
            + (f"; it needs at least {need:.4g} rad/s" if need else ""))
    P = np.asarray(obs["P"])
    rate = t.friction_identification_rate_over_observer_bandwidth * w_obs
    # a program that runs the wind: its load moves with every move, as the regressor does
    identification_off = wind_on(trajectory) and not t.friction_identification_with_wind
    if identification_off:
        rate = 0.0
    hold = t.friction_hold_observer_time_constants / w_obs
    highpass = t.friction_highpass_over_observer_bandwidth * w_obs
    window = t.friction_window_observer_time_constants / w_obs
    count_speed = 2.0 * np.pi / (rig.encoder_counts_per_rev * h)
    slip = t.slip_speed_counts_per_period * count_speed
    creep_speed = (t.breakaway_creep_counts * 2.0 * np.pi
                   / (rig.encoder_counts_per_rev * t.breakaway_creep_time_constant_s))
    T_ref = t.tension_reference_over_minimum * rig.tension_min_N
    fields = [
        ("name", name or f"designed_{rig.name}_{trajectory.name}",
         f"Gain set written by wdpr-hil design-gains (targets '{t.name}') for rig "
         f"'{rig.name}' and trajectory '{trajectory.name}' at a {h * 1e3:g} ms period; "
         "the rules: docs/controller_design.md"),
        ("Gamma", _six(Gamma), f"Gamma, 1/s: (1 - kappa_share) vartheta, vartheta = "
         + (f"{t.error_bandwidth_fraction_of_drive_mode:g} x the {w_d:.4g} rad/s drive mode"
            if vartheta == vartheta_rule else
            f"{vartheta:.4g} 1/s, lowered from {vartheta_rule:.4g} ("
            f"{t.error_bandwidth_fraction_of_drive_mode:g} x the {w_d:.4g} rad/s drive mode) "
            f"so that the sampled loop keeps a damping ratio of "
            f"{t.sampled_loop_damping_ratio_min:g} with feedback up to {age} periods old")),
        ("kappa", _six(kappa), f"kappa, 1/s: kappa_share = {t.kappa_share:g} of vartheta"),
        ("chi", _six(0.0), "chi, N m: no switching (it excites the drive mode)"),
        ("eta", float(eta_design), f"eta, N m s: {t.eta_factor:g} x max ||sym(A_dot)|| "
         f"= {eta['eta']:.4g} measured along the trajectory"),
        ("P", P.tolist(), f"P, observer matrix: LMI of eq. (38) with rho(P A^-1) <= "
         + (f"{w_obs:.4g} rad/s ({t.observer_bandwidth_over_error_bandwidth:g} x vartheta)"
            if w_obs == w_obs_ratio else
            f"{w_obs:.4g} rad/s ({t.observer_bandwidth_floor_margin:g} x the least bandwidth "
            f"eq. (38) admits, above {t.observer_bandwidth_over_error_bandwidth:g} x vartheta "
            f"= {w_obs_ratio:.4g})")),
        ("Pi", Pi.tolist(), "Pi, observer convergence matrix diagonal (design targets)"),
        ("K_P", K_P.tolist(), f"K_P, N m s per pose unit: {w_s:.4g} rad/s "
         f"({t.sliding_bandwidth_over_error_bandwidth:g} x vartheta) x diag A at home"),
        ("sliding_feedback_in_law", True, "Use -K_P s1 in the law (eq. 49-50 need it)"),
        ("switching", "boundary_layer", "Boundary-layer switching (unused: chi = 0)"),
        ("boundary_layer_width", _six(1.0), "Boundary-layer width, pose units/s (unused)"),
        ("torque_map", "tension_distribution", "Null-space tension distribution"),
        ("tension_reference_N", float(T_ref), f"Reference tension, N: "
         f"{t.tension_reference_over_minimum:g} x the rig's tension_min_N"),
        ("friction_compensation_N_m", float(rig.coulomb_N_m),
         "Initial Coulomb level of the compensation, N m: the rig file's"),
        ("friction_adaptation_rate_per_s", float(rate),
         "Friction identification rate, 1/s: off, the program runs the wind (its load "
         "changes along every move as the regressor does; targets: "
         "friction_identification_with_wind)" if identification_off else
         f"Friction identification rate, 1/s: "
         f"{t.friction_identification_rate_over_observer_bandwidth:g} x the observer "
         "bandwidth"),
        ("friction_adaptation_hold_s", float(hold), f"Pause after a reversal, s: "
         f"{t.friction_hold_observer_time_constants:g} observer time constants"),
        ("friction_compensation_max_N_m", float(t.friction_max_over_rig * rig.coulomb_N_m),
         f"Bound of the Coulomb level, N m: {t.friction_max_over_rig:g} x the rig file's"),
        ("friction_highpass_rad_s", float(highpass), f"High-pass of the identification's "
         f"regression, rad/s: {t.friction_highpass_over_observer_bandwidth:g} x the observer "
         "bandwidth"),
        ("friction_identification_window_s", float(window), f"Identification window after "
         f"each reversal's pause, s: {t.friction_window_observer_time_constants:g} observer "
         "time constants"),
        ("identify_viscous_friction", True, "Identify a viscous correction too"),
        ("viscous_correction_max_N_m_s_per_rad",
         float(t.viscous_correction_max_over_rig * rig.C0),
         f"Bound of the viscous correction, N m s/rad: {t.viscous_correction_max_over_rig:g}"
         " x the rig's C0"),
        ("friction_slip_speed_rad_s", float(slip), f"Compensation fades below, rad/s: "
         f"{t.slip_speed_counts_per_period:g} encoder counts per period"),
        ("friction_lead_s", float(torque_delay_s(rig, h)), "Lead of the compensation's "
         "direction, s: the delay from a command to its torque, 1.5 h + tau_i (it acts over "
         "the next period, through the torque loop)"),
        ("friction_identification_speed_rad_s",
         float(t.friction_identification_speed_over_slip * slip),
         f"Identification runs while every drive's planned speed exceeds, rad/s: "
         f"{t.friction_identification_speed_over_slip:g} slip speeds"),
        ("drive_damping_N_m_s_per_rad", 0.0,
         "Drive-mode damping, N m s/rad: none (the joint-speed loop damps the mode)"),
        ("joint_speed_gain_N_m_s_per_rad", float(K_v), f"Joint-speed gain, N m s/rad: "
         f"M0 (pi/2 - {t.joint_speed_phase_margin_deg:g} deg) / ((2 + {age}) h + tau_i)"
         + ("" if K_v == K_v_rule else
            f" = {K_v_rule:.4g}, lowered so that the sampled loop keeps a damping ratio of "
            f"{t.sampled_loop_damping_ratio_min:g} with feedback up to {age} periods old")),
        ("breakaway_offset_time_constant_s", float(t.breakaway_offset_time_constant_s),
         "Decay of the breakaway offset at a start from rest, s (targets)"),
        ("breakaway_creep_time_constant_s", float(t.breakaway_creep_time_constant_s),
         "Low-pass of the speed at rest that tells a creep, s (targets)"),
        ("breakaway_creep_speed_rad_s", float(creep_speed), f"A creep is faster than, "
         f"rad/s: {t.breakaway_creep_counts:g} encoder counts per low-pass time"),
        ("observer_enabled", True, "Observer on"),
        ("observer_discretisation", "backward_euler", "Unconditionally stable discretisation"),
    ]
    samples = trajectory_model_samples(rig, trajectory)
    loop = dataclasses.replace(_loop_gains(vartheta, t, A_home, float(K_v)), P=P)
    lin = home_linearisation(rig)
    margins = {
        # the linearised sampled loop with the designed set, at each feedback age
        "sampled_loop": [loop_modes(rig, loop, h, a, lin) for a in range(age + 1)],
        "sampled_loop_damping_ratio_min": t.sampled_loop_damping_ratio_min,
        "vartheta_rule_per_s": vartheta_rule, "joint_speed_gain_rule_N_m_s_per_rad": K_v_rule,
        "joint_speed_gain_N_m_s_per_rad": float(K_v), "rotor_inertia_kg_m2": rig.M0,
        "period_s": h, "drive_mode_rad_s": w_d, "vartheta_per_s": vartheta,
        "sliding_bandwidth_rad_s": w_s, "observer_bandwidth_max_rad_s": w_obs,
        "joint_speed_loop": speed_loop,
        # the rule assumes the rotor alone above the mode: reported whether the crossover clears it
        "joint_speed_crossover_above_drive_mode": speed_loop["crossover_rad_s"] >= 2.0 * w_d,
        "drive_mode_over_vartheta": w_d / vartheta,
        "eta_measured": eta["eta"], "eta_design": eta_design,
        "lmi": check_lmi(P, Pi, eta_design),
        "observer": sampled_observer_radii(samples["A"], P, h),
        "friction_identification_rate_per_s": rate, "friction_hold_s": hold,
        "friction_highpass_rad_s": highpass, "friction_window_s": window,
    }
    return DesignedGains(fields=fields, margins=margins)


def _six(x):
    """A diagonal of six equal entries, as a list."""
    return [float(x)] * 6


def _yaml_value(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, float):
        return repr(value)
    return json.dumps(value)  # a flow list: JSON is YAML


def gains_yaml_text(designed):
    """The gain file's text: a comment line before each field (P as block rows)."""
    lines = []
    for name, value, comment in designed.fields:
        lines.append(f"# {comment}.")
        if name == "P":
            lines.append("P:")
            lines.extend(f"  - {json.dumps(row)}" for row in value)
        else:
            lines.append(f"{name}: {_yaml_value(value)}")
    return "\n".join(lines) + "\n"


def write_designed_gains(designed, out_path, rig, trajectory):
    """Write the gain file atomically, reload it and add the checks that need the
    loaded set (Y of eq. 50) to ``designed.margins``; returns the loaded Gains."""
    atomic_write_text(out_path, gains_yaml_text(designed))
    gains = load_gains(out_path)
    designed.margins["Y"] = check_Y(rig, gains, trajectory)
    return gains
