"""Pre-flight check of a desired trajectory on a rig, before anything moves.

:func:`check_trajectory` samples the trajectory every
``rig.preflight.sample_period_s`` from 0 to the duration (end included) and
judges, at every sample:

* wrench feasibility: the max-margin LP of :mod:`wdpr_hil.design.wrench_feasibility`
  (can tensions in [T_min, T_max] supply the wrench of gravity, inertia and
  the aerodynamic load?), and the controller's own closed-form tension
  distribution (which can fail where the LP succeeds);
* the drives: torque peak and RMS of the torques the controller's tensions
  and the motion need, and the motor speed, against the rig's limits;
* the wire lengths against the drums' travel;
* interference: wire-wire and wire-body (capsule) distances against a
  clearance, the first ``attachment_exclusion_m`` of each wire at the
  platform left out;
* the condition number (2-norm) of J.

At the worst instants of the LP margin it also solves the *static* LP (same
pose, platform at rest) to tell why the instant is infeasible: the pose
itself is outside the static wrench-feasible workspace, or the motion's
inertial wrench takes it out.  ``docs/preflight.md`` has the equations, the
sign conventions and the measured results.  Wires and capsules are numbered
from 1 in the outputs, in the order of the rig file.
"""

import copy
import dataclasses
import math

import numpy as np

from wdpr_hil.config.aero import wind_on
from wdpr_hil.design.segment_distance import segment_distance, signed_line_distance
from wdpr_hil.design.wind_envelope import gust_factor
from wdpr_hil.json_values import json_safe
from wdpr_hil.design.wrench_feasibility import (controller_tensions, drive_torques, margin_feasible,
                                         max_margin_tensions, motor_rates, required_wrench,
                                         sample_kinematics, static_wrench, wires_at_bounds)

AXES = ("x", "y", "z", "roll", "pitch", "yaw")
# Worst instants of the LP margin reported (distinct dips, lowest first).
WORST_INSTANTS = 5
# Two local minima of the margin belong to the same dip unless the margin rises
# by this fraction of the tension range (T_max - T_min) between them.
DIP_SEPARATION_FRACTION = 0.02
# An axis is "near its extreme" when its excursion is at least this fraction of
# its amplitude (pose_centre_and_amplitude of the desired motion).
NEAR_EXTREME_FRACTION = 0.9


# ------------------------------------------------------------ small helpers

def sample_times(duration_s, period_s):
    """Times 0 .. duration_s (s), end included, evenly spaced at most ``period_s`` apart."""
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration must be finite and > 0 s, got {duration_s}")
    n = int(math.ceil(duration_s / period_s - 1e-9)) + 1
    return np.linspace(0.0, duration_s, n)


def runs(mask):
    """Contiguous runs of True in a 1-D bool array, as (first, last) index pairs."""
    mask = np.asarray(mask, dtype=bool)
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


def intervals(times, mask):
    """Time intervals (list of dicts ``t_start_s``, ``t_end_s``, ``samples``) where mask."""
    return [{"t_start_s": float(times[a]), "t_end_s": float(times[b]), "samples": int(b - a + 1)}
            for a, b in runs(mask)]


def dip_minima(values, separation, count):
    """Indices of the lowest local minima of ``values`` in distinct dips, lowest first.

    A local minimum (end points included) joins the dip of a lower one already
    taken unless ``values`` rises above it by more than ``separation`` somewhere
    between the two.  NaN counts as -inf (a solver failure is a worst instant).
    """
    v = np.nan_to_num(np.asarray(values, dtype=float), nan=-np.inf)
    padded = np.concatenate([[np.inf], v, [np.inf]])
    local = np.flatnonzero((padded[1:-1] <= padded[:-2]) & (padded[1:-1] <= padded[2:]))
    chosen = []
    for k in local[np.argsort(v[local], kind="stable")]:
        same_dip = any(np.max(v[min(k, j):max(k, j) + 1]) <= v[k] + separation for j in chosen)
        if not same_dip:
            chosen.append(int(k))
        if len(chosen) == count:
            break
    return chosen


def _argmin2(a):
    """(row, column) of the smallest entry of a 2-D array (NaN counts as smallest)."""
    flat = np.nan_to_num(a, nan=-np.inf).argmin()
    return np.unravel_index(flat, a.shape)


def _criterion(ident, name, limit, value, passed, unit, detail):
    """One criterion in the project's style (see ``wdpr_hil.runs.summary``), with
    the ``unit`` of limit and value and a ``detail`` sentence (where, when)."""
    return {"id": ident, "name": name, "limit": limit, "value": value, "pass": bool(passed),
            "paper_limit": None, "unit": unit, "detail": detail}


def _fmt(x, digits=4):
    """A number (or a list / array of numbers) for the text output; None / NaN as 'n/a'."""
    if isinstance(x, np.ndarray):
        x = x.tolist()
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_fmt(v, digits) for v in x) + "]"
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{x:.{digits}g}"


def _wires(numbers):
    """Wire numbers (1-based) as text ('none' when empty)."""
    return ", ".join(str(i) for i in numbers) or "none"


# ------------------------------------------------------------ wrench feasibility

def _pose_words(X, centre, amplitude):
    """The pose X (6,) in words, and the axes at >= NEAR_EXTREME_FRACTION of their amplitude.

    ``centre`` and ``amplitude`` (6,) are the desired motion's
    ``pose_centre_and_amplitude()`` (for a sine: its offset and amplitude; for a test
    program: the middle and half of the range its segments span); the excursion of an
    axis is its distance from the centre.

    Returns
    -------
    text : str, e.g. "x +0.200 m, ..., roll +30.0 deg"
    near : list of axis names near their extreme (with + or - for the side)
    fraction : (6,) excursion / amplitude (NaN for axes that do not move)
    """
    excursion = X - centre
    amplitude = np.abs(amplitude)
    fraction = np.full(6, np.nan)
    moving = amplitude > 0
    fraction[moving] = excursion[moving] / amplitude[moving]
    parts = [f"{AXES[a]} {X[a]:+.3f} m" for a in range(3)]
    parts += [f"{AXES[a]} {np.degrees(X[a]):+.1f} deg" for a in range(3, 6)]
    near = [("+" if fraction[a] > 0 else "-") + AXES[a] for a in range(6)
            if moving[a] and abs(fraction[a]) >= NEAR_EXTREME_FRACTION]
    return ", ".join(parts), near, fraction


def _cause(solved, margin_N, static_margin_N):
    """Why an instant is (in)feasible: 'feasible', 'inertial_wrench' (feasible at rest in
    the same pose), 'static_workspace' (infeasible even at rest) or 'solver_failure'."""
    if not solved or not math.isfinite(static_margin_N):
        return "solver_failure"
    if margin_feasible(margin_N):
        return "feasible"
    return "inertial_wrench" if margin_feasible(static_margin_N) else "static_workspace"


def _instant(k, sampled, lp, static_margin_N, rig, centre_amplitude):
    """Details (dict) of the worst instant k: pose, wrench, LP solution, static margin, cause
    (``centre_amplitude``: the desired motion's ``pose_centre_and_amplitude()``)."""
    times, X, w, inertial = sampled
    s = float(lp.margin_N[k])
    lower, upper = (wires_at_bounds(lp.tensions_N[k], s, rig.tension_min_N, rig.tension_max_N)
                    if lp.solved[k] else ([], []))
    pose_text, near, fraction = _pose_words(X[k], *centre_amplitude)
    return {"index": int(k), "t_s": float(times[k]), "margin_N": s,
            "cause": _cause(lp.solved[k], s, static_margin_N),
            "pose": X[k], "pose_text": pose_text, "axes_near_extreme": near,
            "excursion_fraction_of_amplitude": fraction,
            "required_wrench": w[k], "inertial_wrench": inertial[k],
            "inertial_force_N": float(np.linalg.norm(inertial[k, :3])),
            "inertial_moment_N_m": float(np.linalg.norm(inertial[k, 3:])),
            "weight_N": float(np.linalg.norm(rig.weight_wrench[:3])),
            "static_margin_N": static_margin_N, "lp_tensions_N": lp.tensions_N[k],
            "wires_at_lower_bound": [i + 1 for i in lower],
            "wires_at_upper_bound": [i + 1 for i in upper],
            "solver_message": lp.messages[k]}


def _static_margins(rig, kin, indices, aero):
    """{sample index: s*} of the max-margin LP with the platform at rest at those poses
    (NaN where the solver failed)."""
    aero = np.asarray(aero, dtype=float)
    w0 = (static_wrench(rig, aero[indices]) if aero.ndim == 2
          else np.tile(static_wrench(rig, aero), (len(indices), 1)))
    static = max_margin_tensions(kin.J[indices], w0, rig.tension_min_N, rig.tension_max_N)
    return dict(zip((int(i) for i in indices), (float(s) for s in static.margin_N)))


def _interval_causes(spans, lp, static, times):
    """Add to each infeasible interval its smallest margin and the number of its samples
    that are infeasible at rest too (``static_infeasible_samples``)."""
    infeasible = ~lp.feasible
    margin = np.nan_to_num(lp.margin_N, nan=-np.inf)
    for span, (a, b) in zip(spans, runs(infeasible)):
        span["static_infeasible_samples"] = int(sum(not margin_feasible(static[i])
                                                      for i in range(a, b + 1)))
        k = a + int(margin[a:b + 1].argmin())
        span["margin_min_N"] = float(margin[k])
        span["t_margin_min_s"] = float(times[k])
    return spans


def wrench_part(rig, centre_amplitude, sampled, kin, aero):
    """Details (dict) of the wrench feasibility along the samples, and the MarginSolution.

    ``sampled`` is (times s, X, w, inertial): the sample times, poses (n, 6) and the
    required wrench and its inertial part (n, 6), N and N m; ``centre_amplitude`` the
    desired motion's ``pose_centre_and_amplitude()``.
    """
    times, X, w, _ = sampled
    T_min, T_max = rig.tension_min_N, rig.tension_max_N
    lp = max_margin_tensions(kin.J, w, T_min, T_max)
    infeasible = ~lp.feasible
    worst = dip_minima(lp.margin_N, DIP_SEPARATION_FRACTION * (T_max - T_min), WORST_INSTANTS)
    static = _static_margins(rig, kin, np.union1d(np.flatnonzero(infeasible), worst), aero)
    margin = np.nan_to_num(lp.margin_N, nan=-np.inf)
    return {"infeasible_fraction": float(infeasible.mean()),
            "infeasible_samples": int(infeasible.sum()), "samples": int(times.size),
            "intervals": _interval_causes(intervals(times, infeasible), lp, static, times),
            "margin_min_N": float(margin.min()),
            "t_margin_min_s": float(times[int(margin.argmin())]),
            "margin_max_N": float(margin.max()),
            "solver_failures": int((~lp.solved).sum()),
            "pose_step_max": np.abs(np.diff(X, axis=0)).max(axis=0, initial=0.0),
            "worst_instants": [_instant(k, sampled, lp, static[k], rig, centre_amplitude)
                               for k in worst]}, lp


# ------------------------------------------------------------ drives and wires

def drive_part(rig, times, kin, w, X_dot, X_ddot, tension_reference_N):
    """Details (dict) of the controller's tension distribution and the drive torques and speeds."""
    T, ok = controller_tensions(kin.J, w, tension_reference_N, rig.tension_min_N,
                                rig.tension_max_N)
    theta_dot, theta_ddot = motor_rates(kin, X_dot, X_ddot, rig.mu)
    tau = drive_torques(rig, T, theta_dot, theta_ddot)
    k_tau, i_tau = _argmin2(-np.abs(tau))
    rms = np.sqrt(np.mean(tau**2, axis=0))
    k_speed, i_speed = _argmin2(-np.abs(theta_dot))
    return {"distribution_infeasible_fraction": float((~ok).mean()),
            "distribution_infeasible_samples": int((~ok).sum()),
            "distribution_intervals": intervals(times, ~ok),
            "commanded_tension_min_N": float(T.min()), "commanded_tension_max_N": float(T.max()),
            "torque_peak_N_m": float(np.abs(tau[k_tau, i_tau])),
            "torque_peak_drive": int(i_tau) + 1,
            "torque_peak_t_s": float(times[k_tau]),
            "torque_rms_N_m": rms, "torque_rms_max_N_m": float(rms.max()),
            "torque_rms_drive": int(np.argmax(rms)) + 1,
            "speed_max_rad_s": float(np.abs(theta_dot[k_speed, i_speed])),
            "speed_max_drive": int(i_speed) + 1,
            "speed_max_t_s": float(times[k_speed])}, tau, theta_dot, ok


def length_part(times, kin):
    """Details (dict) of the wire lengths along the samples: shortest and longest, m."""
    k_lo, i_lo = _argmin2(kin.L)
    k_hi, i_hi = _argmin2(-kin.L)
    return {"min_m": float(kin.L[k_lo, i_lo]), "min_wire": int(i_lo) + 1,
            "min_t_s": float(times[k_lo]),
            "max_m": float(kin.L[k_hi, i_hi]), "max_wire": int(i_hi) + 1,
            "max_t_s": float(times[k_hi])}


def wire_segments(rig, X, kin):
    """Wire segments in W with the first ``attachment_exclusion_m`` at the platform left out.

    Returns
    -------
    start : (n, 8, 3) A_i + min(exclusion, L_i) u_i, m in W
    end : (n, 8, 3) B_i, m in W
    """
    A = X[:, None, :3] + kin.r
    trim = np.minimum(rig.preflight.attachment_exclusion_m, kin.L)
    start = A + trim[..., None] * kin.u
    return start, np.broadcast_to(rig.p_WB, start.shape)


def body_capsules_W(rig, X, kin):
    """Capsule axes of the body in W at each pose: start, end (n, k, 3) in m; radius (k,) m."""
    caps = rig.body_capsules_P
    p = X[:, None, :3]
    start = p + np.einsum("nij,kj->nki", kin.R, caps[:, :3])
    end = p + np.einsum("nij,kj->nki", kin.R, caps[:, 3:6])
    return start, end, caps[:, 6]


def wire_crossings(start, end, pairs, s, t, clearance):
    """Sample steps (k, k+1) in which two wires pass through each other.

    A candidate is a sign change of the signed distance of the wires' lines between
    two samples while the closest points are inside both segments (``0 < s, t < 1``)
    at both samples.  The sign also flips when two wires pass through *parallel*
    (their common normal reverses) without ever meeting, so a candidate counts only
    if the wires, moved linearly to the instant where the signed distance is zero,
    are closer than ``clearance`` there.

    Parameters
    ----------
    start, end : (n, 8, 3) wire segments, m in W (see :func:`wire_segments`)
    pairs : (i, j) arrays of the wire indices of each pair
    s, t : (n, pairs) closest-point parameters of the pairs
    clearance : float
        Distance below which two wires touch, m.

    Returns
    -------
    (n - 1, pairs) bool array, True where the pair crosses between samples k and k + 1
    """
    i, j = pairs
    sd = signed_line_distance(start[:, i], end[:, i], start[:, j], end[:, j])
    inside = (s > 0) & (s < 1) & (t > 0) & (t < 1)
    candidate = (np.sign(sd[:-1]) * np.sign(sd[1:]) < 0) & inside[:-1] & inside[1:]
    crossing = np.zeros_like(candidate)
    for k, q in zip(*np.nonzero(candidate)):
        alpha = sd[k, q] / (sd[k, q] - sd[k + 1, q])

        def at_zero(ends, w):
            return ends[k, w] + alpha * (ends[k + 1, w] - ends[k, w])

        d, _, _ = segment_distance(at_zero(start, i[q]), at_zero(end, i[q]),
                                   at_zero(start, j[q]), at_zero(end, j[q]))
        crossing[k, q] = d < clearance
    return crossing


def _wire_wire(times, start, end, clearance):
    """Details (dict) of the wire-wire distances; a crossing between samples counts as 0 m."""
    pairs = np.triu_indices(start.shape[1], 1)
    i, j = pairs
    d, s, t = segment_distance(start[:, i], end[:, i], start[:, j], end[:, j])
    k, p = _argmin2(d)
    crossing = wire_crossings(start, end, pairs, s, t, clearance)
    crossings = [{"wires": [int(i[q]) + 1, int(j[q]) + 1], "t_before_s": float(times[c]),
                  "t_after_s": float(times[c + 1])} for c, q in zip(*np.nonzero(crossing))]
    return {"min_m": 0.0 if crossings else float(d[k, p]),
            "sampled_min_m": float(d[k, p]), "wires": [int(i[p]) + 1, int(j[p]) + 1],
            "t_s": float(times[k]), "crossings": crossings,
            "violations": intervals(times, d.min(axis=1) < clearance)}


def _wire_body(rig, times, X, kin, start, end):
    """Details (dict) of the wire-capsule surface distances (m; negative: through the body)."""
    c0, c1, radius = body_capsules_W(rig, X, kin)
    d, _, _ = segment_distance(start[:, :, None], end[:, :, None], c0[:, None], c1[:, None])
    flat = (d - radius).reshape(d.shape[0], -1)
    k, p = _argmin2(flat)
    wire, capsule = np.unravel_index(p, d.shape[1:])
    return {"min_m": float(flat[k, p]), "wire": int(wire) + 1, "capsule": int(capsule) + 1,
            "t_s": float(times[k]),
            "violations": intervals(times, flat.min(axis=1) < rig.preflight.clearance_m)}


def interference_part(rig, times, X, kin):
    """Details (dict) of the wire-wire and wire-body distances (m) along the samples."""
    start, end = wire_segments(rig, X, kin)
    return {"wire_wire": _wire_wire(times, start, end, rig.preflight.clearance_m),
            "wire_body": _wire_body(rig, times, X, kin, start, end)}


def conditioning_part(times, kin):
    """Details (dict) of cond(J) (2-norm) along the samples."""
    cond = np.linalg.cond(kin.J)
    k = int(np.nan_to_num(cond, nan=np.inf).argmax())
    return {"max": float(cond[k]), "t_s": float(times[k]), "min": float(np.nanmin(cond))}, cond


# ------------------------------------------------------------ criteria

def wind_part(rig, trajectory, times, lp, q_peak_Pa):
    """Details (dict) of the tension margin while the tunnel runs, or None with the wind
    off: the smallest LP margin over the samples with q > 0, when, in which segment of the
    program and with which wires at their bounds (the margin the rig's tunnel section
    asks: ``tunnel.tension_margin_N``)."""
    windy = q_peak_Pa > 0
    if rig.tunnel is None or not windy.any():
        return None
    margin = np.where(windy, np.nan_to_num(lp.margin_N, nan=-np.inf), np.inf)
    k = int(np.argmin(margin))
    lower, upper = (wires_at_bounds(lp.tensions_N[k], float(margin[k]), rig.tension_min_N,
                                    rig.tension_max_N) if lp.solved[k] else ([], []))
    segment = next((sg for sg in getattr(trajectory, "segments", ())
                    if sg.start_s - 1e-9 <= times[k] <= sg.end_s + 1e-9), None)
    return {"margin_min_N": float(margin[k]), "t_s": float(times[k]),
            "q_peak_Pa": float(q_peak_Pa[k]), "q_peak_max_Pa": float(q_peak_Pa.max()),
            "segment": None if segment is None else
            f"segments[{segment.number}] ({segment.kind}: {segment.description})",
            "wires_at_lower_bound": [i + 1 for i in lower],
            "wires_at_upper_bound": [i + 1 for i in upper],
            "margin_asked_N": float(rig.tunnel.tension_margin_N)}


def _wind_criterion(rig, wind):
    """The wind-on tension margin criterion of a program that runs the tunnel."""
    where = f"at t = {wind['t_s']:.2f} s" + (f", {wind['segment']}" if wind["segment"] else "")
    wires = []
    if wind["wires_at_lower_bound"]:
        wires.append(f"wires {_wires(wind['wires_at_lower_bound'])} at their lowest")
    if wind["wires_at_upper_bound"]:
        wires.append(f"wires {_wires(wind['wires_at_upper_bound'])} at their highest")
    return _criterion("wind_tension_margin",
                      "tension margin min with the wind on (N), tunnel.tension_margin_N",
                      wind["margin_asked_N"], wind["margin_min_N"],
                      wind["margin_min_N"] >= wind["margin_asked_N"], "N",
                      f"{where}, q {_fmt(wind['q_peak_Pa'])} Pa at its peak (turbulence "
                      f"included); " + ("; ".join(wires) or "no wire at a bound"))


def _criteria(rig, parts):
    """The criteria (list of dicts) of the check, in the order they are printed."""
    wr, dr, ln, it, cj = (parts[k] for k in ("wrench", "drives", "wire_lengths",
                                              "interference", "jacobian"))
    pf = rig.preflight
    ww, wb = it["wire_wire"], it["wire_body"]
    L_limits = [rig.wire_length_min_m, rig.wire_length_max_m]
    return [
        _criterion("wrench_feasible", "wrench-infeasible fraction of the samples (LP)", 0.0,
                   wr["infeasible_fraction"], wr["infeasible_samples"] == 0, "",
                   f"{wr['infeasible_samples']} of {wr['samples']} samples; smallest tension "
                   f"margin {_fmt(wr['margin_min_N'])} N at t = {wr['t_margin_min_s']:.2f} s"),
        _criterion("tension_distribution",
                   "fraction of the samples where the controller's tension distribution fails",
                   0.0, dr["distribution_infeasible_fraction"],
                   dr["distribution_infeasible_samples"] == 0, "",
                   f"{dr['distribution_infeasible_samples']} of {wr['samples']} samples; "
                   f"commanded tensions {_fmt(dr['commanded_tension_min_N'])} .. "
                   f"{_fmt(dr['commanded_tension_max_N'])} N"),
        _criterion("drive_torque_peak", "drive |torque| max (N m), peak", rig.peak_torque_N_m,
                   dr["torque_peak_N_m"], dr["torque_peak_N_m"] <= rig.peak_torque_N_m, "N m",
                   f"drive {dr['torque_peak_drive']} at t = "
                   f"{dr['torque_peak_t_s']:.2f} s"),
        _criterion("drive_torque_rms", "drive torque RMS max (N m), rated", rig.rated_torque_N_m,
                   dr["torque_rms_max_N_m"], dr["torque_rms_max_N_m"] <= rig.rated_torque_N_m,
                   "N m", f"drive {dr['torque_rms_drive']}"),
        _criterion("drive_speed", "motor |speed| max (rad/s)", rig.max_speed_rad_s,
                   dr["speed_max_rad_s"], dr["speed_max_rad_s"] <= rig.max_speed_rad_s, "rad/s",
                   f"drive {dr['speed_max_drive']} at t = {dr['speed_max_t_s']:.2f} s"),
        _criterion("wire_length", "wire length range (m) within the drum travel", L_limits,
                   [ln["min_m"], ln["max_m"]],
                   L_limits[0] <= ln["min_m"] and ln["max_m"] <= L_limits[1], "m",
                   f"shortest: wire {ln['min_wire']} at t = {ln['min_t_s']:.2f} s, "
                   f"longest: wire {ln['max_wire']} at t = {ln['max_t_s']:.2f} s"),
        _criterion("wire_wire_clearance", "wire-wire distance min (m)", pf.clearance_m,
                   ww["min_m"], ww["min_m"] >= pf.clearance_m, "m",
                   f"wires {ww['wires'][0]} and {ww['wires'][1]} at t = {ww['t_s']:.2f} s"),
        _criterion("wire_body_clearance", "wire-body distance min (m), to the capsule surface",
                   pf.clearance_m, wb["min_m"], wb["min_m"] >= pf.clearance_m, "m",
                   f"wire {wb['wire']} and capsule {wb['capsule']} at t = {wb['t_s']:.2f} s"),
        _criterion("jacobian_condition", "cond(J) max (2-norm)",
                   pf.max_jacobian_condition_number, cj["max"],
                   cj["max"] <= pf.max_jacobian_condition_number, "",
                   f"at t = {cj['t_s']:.2f} s (min {_fmt(cj['min'])})"),
    ]


# ------------------------------------------------------------ explanation

def _span_list(spans):
    """'a-b s, c-d s' of a list of intervals (at most the first few, then '...')."""
    text = ", ".join(f"{s['t_start_s']:.2f}-{s['t_end_s']:.2f} s" for s in spans[:WORST_INSTANTS])
    return text + (f" and {len(spans) - WORST_INSTANTS} more" if len(spans) > WORST_INSTANTS
                   else "")


def _why_instant(d, rig, aero):
    """Lines explaining one worst instant (dict of :func:`_instant`); ``aero`` is the
    aerodynamic wrench (6,), N and N m."""
    T_min, T_max = rig.tension_min_N, rig.tension_max_N
    load = "the weight and the aerodynamic load" if np.any(aero != 0) else "the weight"
    near = ", ".join(d["axes_near_extreme"]) or "none"
    lines = [f"- t = {d['t_s']:.2f} s, margin {_fmt(d['margin_N'])} N: pose {d['pose_text']} "
             f"(near their extremes: {near})."]
    share = (f" = {100 * d['inertial_force_N'] / d['weight_N']:.0f} % of the weight "
             f"{d['weight_N']:.3g} N" if d["weight_N"] > 0 else "")
    inertia = (f"the motion's inertial wrench M X_ddot + N (|f| {d['inertial_force_N']:.3g} N"
               f"{share}, |m| {d['inertial_moment_N_m']:.3g} N m)")
    if d["cause"] == "solver_failure":
        lines.append(f"  Why: {d['solver_message']}")
        return lines
    if d["cause"] == "static_workspace":
        lines.append(f"  Why: at rest in this pose the margin is {_fmt(d['static_margin_N'])} N: "
                     "the pose itself is outside the static wrench-feasible workspace (no "
                     f"tensions in [{_fmt(T_min)}, {_fmt(T_max)}] N hold {load} there); {inertia} "
                     f"changes it by {d['margin_N'] - d['static_margin_N']:+.3g} N.")
    else:
        lines.append(f"  Why: at rest in this pose the margin is +{_fmt(d['static_margin_N'])} N; "
                     f"{inertia} takes {_fmt(d['static_margin_N'] - d['margin_N'], 3)} N of it "
                     "and makes the instant infeasible.")
    low_T = T_min + d["margin_N"]
    push = ("negative: they would have to push" if low_T < 0 else
            "positive, but under the tension floor")
    upper = (f"wires {_wires(d['wires_at_upper_bound'])} at T_max - s* = "
             f"{_fmt(T_max - d['margin_N'])} N" if d["wires_at_upper_bound"]
             else "no wire at its upper bound")
    lines.append(f"  The best distribution has wires {_wires(d['wires_at_lower_bound'])} at "
                 f"T_min + s* = {_fmt(low_T)} N (below T_min = {_fmt(T_min)} N; {push}) and "
                 f"{upper}.")
    w = d["required_wrench"]
    lines.append(f"  Required wrench f = {_fmt(list(w[:3]), 3)} N, m = {_fmt(list(w[3:]), 3)} N m "
                 "(in W, about P; z down).")
    return lines


def _explain_wrench(parts, rig):
    """Lines explaining a failed wrench feasibility: which part of the motion, and why."""
    wr = parts["wrench"]
    lines = [f"Wrench feasibility: {100 * wr['infeasible_fraction']:.1f} % of the samples "
             f"({wr['infeasible_samples']} of {wr['samples']}) need a wrench that no tensions in "
             f"[{_fmt(rig.tension_min_N)}, {_fmt(rig.tension_max_N)}] N can supply (wires pull "
             f"only), during {_span_list(wr['intervals'])}."]
    for s in wr["intervals"]:
        n_static = s["static_infeasible_samples"]
        lines.append(f"  {s['t_start_s']:.2f}-{s['t_end_s']:.2f} s: margin down to "
                     f"{_fmt(s['margin_min_N'])} N at {s['t_margin_min_s']:.2f} s; infeasible at "
                     f"rest in the same pose at {n_static} of its {s['samples']} samples ("
                     + ("the poses are outside the static wrench-feasible workspace"
                        if n_static == s["samples"] else
                        "the motion's inertial wrench makes the poses infeasible" if n_static == 0
                        else "partly the poses, partly the motion's inertial wrench") + ").")
    lines.append("  Worst instants (distinct dips of the margin, lowest first):")
    shown = []
    for d in (d for d in wr["worst_instants"] if d["cause"] != "feasible"):
        twin = next((e for e in shown if _same_state(d, e, wr["pose_step_max"])), None)
        if twin is None:
            lines += ["  " + line for line in _why_instant(d, rig, parts["aero_wrench_W"])]
            shown.append(d)
        else:
            lines.append(f"  - t = {d['t_s']:.2f} s, margin {_fmt(d['margin_N'])} N: the same pose "
                         f"(to one sample step), cause and wires at their bounds as at t = "
                         f"{twin['t_s']:.2f} s.")
    return lines


def _same_state(a, b, pose_step):
    """Whether two worst instants (dicts of :func:`_instant`) are the same situation:
    poses within one sample step ``pose_step`` (6,) of each other (e.g. one period of
    the trajectory apart), same cause and same wires at their bounds."""
    return (bool(np.all(np.abs(a["pose"] - b["pose"]) <= pose_step))
            and a["cause"] == b["cause"]
            and a["wires_at_lower_bound"] == b["wires_at_lower_bound"]
            and a["wires_at_upper_bound"] == b["wires_at_upper_bound"])


def _explain_wire_wire(ww, clearance_m):
    """The sentence of a failed wire-wire clearance (closest pair, crossings, when)."""
    mm = 1e3
    line = (f"Wires {ww['wires'][0]} and {ww['wires'][1]} come within "
            f"{ww['sampled_min_m'] * mm:.2f} mm of each other at t = {ww['t_s']:.2f} s "
            f"(clearance {clearance_m * mm:.2f} mm)")
    if ww["violations"]:
        line += f"; closer than the clearance during {_span_list(ww['violations'])}"
    if ww["crossings"]:
        line += ("; wires pass through each other between samples (they would cross and rub): "
                 + ", ".join(
            f"wires {c['wires'][0]} and {c['wires'][1]} between {c['t_before_s']:.2f} and "
            f"{c['t_after_s']:.2f} s" for c in ww["crossings"][:WORST_INSTANTS]))
        if len(ww["crossings"]) > WORST_INSTANTS:
            line += f" and {len(ww['crossings']) - WORST_INSTANTS} more times"
    return line + "."


def _explain_others(failed, parts, rig):
    """One line per failed criterion other than wrench feasibility."""
    dr, ln, it, cj = (parts[k] for k in ("drives", "wire_lengths", "interference", "jacobian"))
    pf = rig.preflight
    mm = 1e3
    text = {
        "tension_distribution":
            f"The controller's tension distribution (reference {_fmt(parts['tension_reference_N'])}"
            f" N) leaves [{_fmt(rig.tension_min_N)}, {_fmt(rig.tension_max_N)}] N at "
            f"{dr['distribution_infeasible_samples']} samples, during "
            f"{_span_list(dr['distribution_intervals'])}; it clips the tensions "
            "there, so the wrench it commands is not the required one.",
        "drive_torque_peak":
            f"Drive {dr['torque_peak_drive']} needs |tau| = {_fmt(dr['torque_peak_N_m'])} N m at "
            f"t = {dr['torque_peak_t_s']:.2f} s, over the peak torque "
            f"{_fmt(rig.peak_torque_N_m)} N m.",
        "drive_torque_rms":
            f"Drive {dr['torque_rms_drive']} needs an RMS torque of "
            f"{_fmt(dr['torque_rms_max_N_m'])} N m, over the rated "
            f"{_fmt(rig.rated_torque_N_m)} N m.",
        "drive_speed":
            f"Drive {dr['speed_max_drive']} must turn at {_fmt(dr['speed_max_rad_s'])} rad/s at "
            f"t = {dr['speed_max_t_s']:.2f} s, over {_fmt(rig.max_speed_rad_s)} rad/s.",
        "wire_length":
            f"The wires span {_fmt(ln['min_m'])} m (wire {ln['min_wire']}, t = "
            f"{ln['min_t_s']:.2f} s) to {_fmt(ln['max_m'])} m (wire {ln['max_wire']}, "
            f"t = {ln['max_t_s']:.2f} s), outside the drum travel "
            f"[{_fmt(rig.wire_length_min_m)}, {_fmt(rig.wire_length_max_m)}] m.",
        "wire_wire_clearance": _explain_wire_wire(it["wire_wire"], pf.clearance_m),
        "wire_body_clearance":
            f"Wire {it['wire_body']['wire']} comes within {it['wire_body']['min_m'] * mm:.2f} mm "
            f"of the surface of body capsule {it['wire_body']['capsule']} at t = "
            f"{it['wire_body']['t_s']:.2f} s (clearance {pf.clearance_m * mm:.2f} mm; negative: "
            f"through the body); closer than the clearance during "
            f"{_span_list(it['wire_body']['violations'])}.",
        "jacobian_condition":
            f"cond(J) reaches {_fmt(cj['max'])} at t = {cj['t_s']:.2f} s (limit "
            f"{_fmt(pf.max_jacobian_condition_number)}): the wires are near a singular "
            "configuration there, small tension errors give large wrench errors.",
    }
    return [text[i] for i in failed if i in text]


# ------------------------------------------------------------ result

@dataclasses.dataclass(frozen=True)
class PreflightResult:
    """Outcome of :func:`check_trajectory`.

    Attributes
    ----------
    inputs : dict, what was checked (rig path and sha256, trajectory, duration s,
        sample period s, samples, aero wrench N and N m, tension reference N)
    criteria : list of criterion dicts (``id``, ``name``, ``limit``, ``value``,
        ``pass``, ``paper_limit``, ``unit``, ``detail``)
    details : dict, the details of each part (wrench, drives, wire_lengths,
        interference, jacobian), JSON-ready through :meth:`to_dict`
    explanation : list of str, why the failed criteria failed
    series : dict of per-sample arrays (times_s, lp_margin_N, ...)
    """

    inputs: dict
    criteria: list
    details: dict
    explanation: list
    series: dict

    @property
    def passed(self):
        """True when every criterion passes."""
        return all(c["pass"] for c in self.criteria)

    @property
    def failed(self):
        """Ids of the failed criteria, in order."""
        return [c["id"] for c in self.criteria if not c["pass"]]

    def to_dict(self, include_series=False):
        """The JSON document (``json.dumps(..., allow_nan=False)`` works): non-finite
        numbers as None; the per-sample series only when ``include_series``."""
        out = {"pass": self.passed, "failed": self.failed, "inputs": self.inputs,
               "criteria": self.criteria, "details": self.details,
               "explanation": self.explanation}
        if include_series:
            out["series"] = self.series
        return json_safe(out)

    def summary_entry(self):
        """A small dict for a run's summary.json."""
        wr = self.details["wrench"]
        return json_safe({"pass": self.passed, "failed": self.failed,
                          "wrench_infeasible_fraction": wr["infeasible_fraction"],
                          "tension_margin_min_N": wr["margin_min_N"]})

    def text(self):
        """Human-readable lines: one PASS/FAIL line per criterion, then the explanation."""
        i = self.inputs
        lines = [f"pre-flight check of {i['trajectory']} on {i['rig']}: 0 .. "
                 f"{i['duration_s']:g} s, {i['samples']} samples (every <= "
                 f"{i['sample_period_s']:g} s); "
                 + (f"aero wrench {_fmt(i['aero_wrench_W'], 3)} N, N m"
                    if i["aero_model"] is None else
                    f"aero loads of {i['aero_model']} along the program, q up to "
                    f"{_fmt(i['q_peak_max_Pa'])} Pa at its peak")
                 + f"; tension reference {_fmt(i['tension_reference_N'])} N"]
        for c in self.criteria:
            unit = f" {c['unit']}" if c["unit"] else ""
            lines.append(f"  {'PASS' if c['pass'] else 'FAIL'}  {c['id']}: {c['name']}: "
                         f"{_fmt(c['value'])}{unit} (limit {_fmt(c['limit'])}{unit}); "
                         f"{c['detail']}")
        lines.append("  " + ("PASS" if self.passed else "FAIL (" + ", ".join(self.failed) + ")"))
        return lines + self.explanation


# ------------------------------------------------------------ the check

def _aero(rig, aero_wrench_W):
    """The aerodynamic wrench (6,) N and N m: the argument, or the rig's."""
    if aero_wrench_W is None:
        return np.asarray(rig.aero_wrench_W, dtype=float)
    aero = np.asarray(aero_wrench_W, dtype=float)
    if aero.shape != (6,) or not np.all(np.isfinite(aero)):
        raise ValueError(f"aero wrench must be 6 finite numbers (N, N m), got {aero_wrench_W}")
    return aero


def aero_loads_along(rig, trajectory, times, X, G, X_dot, coefficient_scale=1.0,
                     dynamic_pressure_scale=1.0):
    """The aerodynamic loads of the rig's aero model along a desired motion, at the peak
    dynamic pressure of the tunnel's turbulence.

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig (its ``tunnel`` section)
    trajectory : MotionProgram or Trajectory (``dynamic_pressure_Pa``, Pa)
    times : (n,) s; X, X_dot : (n, 6) poses (m, rad) and pose rates; G : (n, 6, 6) the
        pose-rate matrices (twist = G X_dot)
    coefficient_scale, dynamic_pressure_scale : float, optional
        Factors on every coefficient of the aero model and on the program's q, 1 (a
        campaign's drawn plant; as :func:`wdpr_hil.model.aero_loads.aero_period_into`
        applies them in a run: the load at the scaled q, times the coefficient scale)

    Returns
    -------
    q_peak : (n,) the peak q, Pa: the program's mean q times the gust factor
        (:func:`wdpr_hil.design.wind_envelope.gust_factor` of the tunnel's intensity),
        as the wind envelope takes it; zeros with the wind off
    wrench : (n, 6) [f; m about P] in W, N and N m, or None with the wind off (no tunnel
        section, or a motion that never runs the tunnel: the rig's constant
        ``preflight.aero_wrench_W`` applies)
    """
    q_peak = np.zeros(len(times))
    if rig.tunnel is None or not wind_on(trajectory):
        return q_peak, None
    q_mean = np.asarray(trajectory.dynamic_pressure_Pa.vector_values(times)).reshape(-1)
    q_peak = (np.maximum(q_mean, 0.0) * gust_factor(rig.tunnel.turbulence_intensity)
              * float(dynamic_pressure_scale))
    twist = np.einsum("nij,nj->ni", G, X_dot)
    wrench = rig.tunnel.aero_model.aero_states(X, twist, q_peak, rig.tunnel)[:, :6]
    return q_peak, wrench if coefficient_scale == 1.0 else wrench * float(coefficient_scale)


# The fields of a rig that :class:`TrajectorySamples` depend on (the geometry and the
# check's own settings): a drawn plant (other masses, friction, load) shares them.
SAMPLED_RIG_FIELDS = ("p_PA", "p_WB", "body_capsules_P", "preflight")


@dataclasses.dataclass(frozen=True)
class TrajectorySamples:
    """What the pre-flight check computes of a desired motion on a rig's geometry alone,
    whatever the plant's masses, friction and load (:func:`sample_trajectory`): a
    campaign's worker computes it once for every drawn plant it checks.

    Attributes
    ----------
    trajectory : object
        The desired motion sampled.
    duration_s : float
        Checked span 0 .. duration_s, s.
    rig_fields : tuple
        The values of :data:`SAMPLED_RIG_FIELDS` of the rig sampled on.
    times : numpy.ndarray
        (n,) sample times, s.
    X, X_dot, X_ddot : numpy.ndarray
        (n, 6) desired pose (m, rad), rate and acceleration.
    kin : wdpr_hil.design.wrench_feasibility.SampledKinematics
    lengths, interference, jacobian : dict
        The wire-length, interference and conditioning parts of the check's details.
    cond : numpy.ndarray
        (n,) cond(J).
    centre_amplitude : tuple
        The motion's ``pose_centre_and_amplitude()``, two (6,) arrays (m, rad).
    """

    trajectory: object
    duration_s: float
    rig_fields: tuple
    times: np.ndarray
    X: np.ndarray
    X_dot: np.ndarray
    X_ddot: np.ndarray
    kin: object
    lengths: dict
    interference: dict
    jacobian: dict
    cond: np.ndarray
    centre_amplitude: tuple

    def fits(self, rig, trajectory, duration_s):
        """Whether these are the samples of ``trajectory`` over ``duration_s`` s on the
        geometry and check settings of ``rig``."""
        if trajectory is not self.trajectory or float(duration_s) != self.duration_s:
            return False
        return all(a is b or (np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b)
                   for a, b in zip(self.rig_fields,
                                   (getattr(rig, f) for f in SAMPLED_RIG_FIELDS)))


def sample_trajectory(rig, trajectory, duration_s=None):
    """The :class:`TrajectorySamples` of ``trajectory`` on ``rig`` over 0 .. ``duration_s``
    s (default: the trajectory's ``duration_s``), every ``rig.preflight.sample_period_s``."""
    duration = float(trajectory.duration_s if duration_s is None else duration_s)
    times = sample_times(duration, rig.preflight.sample_period_s)
    X, X_dot, X_ddot = trajectory.sample(times)
    kin = sample_kinematics(rig, X, X_dot)
    jacobian, cond = conditioning_part(times, kin)
    return TrajectorySamples(
        trajectory=trajectory, duration_s=duration,
        rig_fields=tuple(getattr(rig, f) for f in SAMPLED_RIG_FIELDS), times=times, X=X,
        X_dot=X_dot, X_ddot=X_ddot, kin=kin, lengths=length_part(times, kin),
        interference=interference_part(rig, times, X, kin), jacobian=jacobian, cond=cond,
        centre_amplitude=trajectory.pose_centre_and_amplitude())


def check_trajectory(rig, trajectory, tension_reference_N, duration_s=None, aero_wrench_W=None,
                     aero_coefficient_scale=1.0, dynamic_pressure_scale=1.0, samples=None):
    """Pre-flight check of ``trajectory`` on ``rig`` (see the module docstring).

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
    trajectory : wdpr_hil.config.trajectory.Trajectory or
        wdpr_hil.config.motion_program.MotionProgram (anything with ``sample(times)`` and
        ``pose_centre_and_amplitude()``)
    tension_reference_N : reference tension of the controller's distribution, N
    duration_s : checked span 0 .. duration_s, s (default: the trajectory's duration_s)
    aero_wrench_W : (6,) aerodynamic wrench [f; m about P] in W, N and N m
        (default: the rig's ``preflight.aero_wrench_W``)
    aero_coefficient_scale, dynamic_pressure_scale : float, optional
        With the wind on: factors on the aero model's coefficients and on the program's
        q, 1 (a campaign's drawn plant, :func:`aero_loads_along`; default 1, the rig's)
    samples : TrajectorySamples, optional
        :func:`sample_trajectory` of this trajectory, duration and rig geometry, computed
        before (a campaign's drawn plants share them); computed here when None.  The
        result is the same either way.

    Returns
    -------
    PreflightResult

    Raises
    ------
    ValueError
        ``samples`` of another trajectory, duration or geometry.
    """
    duration = float(trajectory.duration_s if duration_s is None else duration_s)
    constant_aero = _aero(rig, aero_wrench_W)
    if not math.isfinite(tension_reference_N):
        raise ValueError(f"tension reference must be finite (N), got {tension_reference_N}")
    if samples is None:
        samples = sample_trajectory(rig, trajectory, duration)
    elif not samples.fits(rig, trajectory, duration):
        raise ValueError("the pre-flight samples given are of another trajectory, duration "
                         "or rig geometry")
    times, X, X_dot, X_ddot, kin = (samples.times, samples.X, samples.X_dot, samples.X_ddot,
                                    samples.kin)
    q_peak, wind_aero = aero_loads_along(rig, trajectory, times, X, kin.G, X_dot,
                                         aero_coefficient_scale, dynamic_pressure_scale)
    aero = constant_aero if wind_aero is None else wind_aero
    w, inertial = required_wrench(rig, X, X_dot, X_ddot, aero)
    wrench, lp = wrench_part(rig, samples.centre_amplitude, (times, X, w, inertial), kin, aero)
    drives, tau, theta_dot, distributed = drive_part(rig, times, kin, w, X_dot, X_ddot,
                                         tension_reference_N)
    cond = samples.cond
    # the sampled parts are shared (a campaign's drawn plants): each result gets a copy
    parts = {"times_s": times, "tension_reference_N": float(tension_reference_N),
             "aero_wrench_W": aero,
             "wrench": wrench, "drives": drives,
             "wire_lengths": copy.deepcopy(samples.lengths),
             "interference": copy.deepcopy(samples.interference),
             "jacobian": copy.deepcopy(samples.jacobian)}
    criteria = _criteria(rig, parts)
    wind = wind_part(rig, trajectory, times, lp, q_peak)
    if wind is not None:
        parts["wind"] = wind
        criteria.append(_wind_criterion(rig, wind))
    failed = [c["id"] for c in criteria if not c["pass"]]
    explanation = (_explain_wrench(parts, rig) if "wrench_feasible" in failed else [])
    explanation += _explain_others(failed, parts, rig)
    inputs = {"rig": rig.path, "rig_sha256": rig.sha256, "trajectory": trajectory.path,
              "trajectory_name": trajectory.name, "duration_s": duration,
              "sample_period_s": float(rig.preflight.sample_period_s), "samples": int(times.size),
              "aero_wrench_W": constant_aero if wind_aero is None else None,
              "aero_model": None if wind_aero is None else rig.tunnel.aero_model.path,
              "q_peak_max_Pa": float(q_peak.max()),
              "tension_reference_N": float(tension_reference_N),
              "tension_min_N": rig.tension_min_N, "tension_max_N": rig.tension_max_N}
    details = {k: parts[k] for k in ("wrench", "drives", "wire_lengths", "interference",
                                     "jacobian", "wind") if k in parts}
    series = {"times_s": times.copy(), "lp_margin_N": lp.margin_N, "lp_feasible": lp.feasible,
              "q_peak_Pa": q_peak,
              "distribution_feasible": distributed, "cond_J": cond.copy(),
              "torque_abs_max_N_m": np.abs(tau).max(axis=1),
              "speed_abs_max_rad_s": np.abs(theta_dot).max(axis=1)}
    return PreflightResult(inputs=inputs, criteria=criteria, details=details,
                           explanation=explanation, series=series)
