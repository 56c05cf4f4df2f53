"""Write a run's outputs: ``summary.json`` and ``run.mcap`` (every signal of the loop)."""

import json
from pathlib import Path

import numpy as np

from wdpr_hil.json_values import json_safe
from wdpr_hil.can.host_link import LINK_STATUS_FIELDS
from wdpr_hil.log.channels import (AERO_DESCRIPTION, AERO_FIELDS, AERO_TOPIC, D_FIELDS,
                                   ERROR_FIELDS, POSE_ACCEL_FIELDS, POSE_FIELDS,
                                   POSE_RATE_FIELDS, TWIST_FIELDS, per_motor, per_wire)
from wdpr_hil.log.mcap_log import SignalGroup, write_run_mcap
from wdpr_hil.runs.balance_reading import ESTIMATED_AERO_DESCRIPTION, ESTIMATED_AERO_FIELDS
from wdpr_hil.runs.summary import (lumped_disturbance, pose_error_in_report_units,
                                  theoretical_motor_velocity)

def signal_groups(result, rig):
    """The MCAP signal groups of a run (topic, fields with units, values).

    A HIL run has no true plant signals: its ``pose`` is the encoder
    estimate, and the groups only a simulation knows are left out.
    """
    s, t = result.signals, result.times
    hil = "link_status" in s
    desired = s["desired_state"]
    theory = theoretical_motor_velocity(rig, desired)
    D_true = lumped_disturbance(rig, t, s["pose"], s["pose_rate"], s["model_torque"])
    pose_kind = "estimated from the encoders by forward kinematics (HIL)" if hil else "(true)"
    rows = [
        ("/pose/desired", POSE_FIELDS, "desired pose X_d, W frame (z down), ZYX angles",
         desired[:, :6]),
        ("/pose_rate/desired", POSE_RATE_FIELDS, "desired pose rate", desired[:, 6:12]),
        ("/pose_accel/desired", POSE_ACCEL_FIELDS, "desired pose acceleration",
         desired[:, 12:]),
        ("/pose/actual", POSE_FIELDS, f"platform pose X {pose_kind}", s["pose"]),
        ("/pose_rate/actual", POSE_RATE_FIELDS, f"platform pose rate {pose_kind}",
         s["pose_rate"]),
        ("/pose/measured", POSE_FIELDS, "pose as the controller gets it",
         s["measured_state"][:, :6]),
        ("/pose_rate/measured", POSE_RATE_FIELDS, "pose rate as the controller gets it",
         s["measured_state"][:, 6:]),
        ("/twist/actual", TWIST_FIELDS, "twist [v_WP; w_WP] in W", s.get("twist")),
        ("/pose_error", ERROR_FIELDS, "X - X_d, angles in deg",
         pose_error_in_report_units(s["pose"], desired[:, :6])),
        ("/pose_rate_error", POSE_RATE_FIELDS, "X_dot - X_d_dot", s["pose_rate"] - desired[:, 6:12]),
        ("/motor/torque_command", per_motor("N_m"), "controller torque command",
         s["torque_command"]),
        ("/motor/torque_model", per_motor("N_m"),
         "part of the command the rigid model explains (fed to the observer)",
         s["model_torque"]),
        ("/motor/torque_applied", per_motor("N_m"), "torque the drives apply (lag, saturation)",
         s["applied_torque"]),
        ("/motor/angle", per_motor("rad"), "encoder angles (positive reels in)",
         s["motor_angle"]),
        ("/motor/velocity", per_motor("rad_s"), "encoder velocities", s["motor_velocity"]),
        ("/motor/velocity_theoretical", per_motor("rad_s"),
         "-(1/mu) J(X_d) G(X_d) X_d_dot", theory),
        ("/motor/velocity_error", per_motor("rad_s"), "encoder velocity - theoretical",
         s["motor_velocity"] - theory),
        ("/motor/angle_true", per_motor("rad"), "true rotor angles", s.get("motor_angle_true")),
        ("/motor/velocity_true", per_motor("rad_s"), "true rotor speeds",
         s.get("motor_velocity_true")),
        ("/wire/length", per_wire("m"), "geometric wire lengths A_i B_i", s.get("wire_lengths")),
        ("/wire/tension", per_wire("N"), "wire tensions (plant)", s.get("tensions")),
        ("/wire/tension_command", per_wire("N"), "tensions the controller asks for",
         s["commanded_tension"]),
        ("/disturbance/estimate", D_FIELDS, "observer estimate D_hat (eq. 25)",
         s["disturbance_estimate"]),
        ("/disturbance/actual", D_FIELDS,
         "disturbance of eq. (17) as the observer defines it (with the model torque: "
         "what the friction compensation leaves), from the platform pose "
         + ("estimated from the encoders (HIL)" if hil else "of the plant")
         + ", X_ddot by differences", D_true),
        ("/disturbance/estimation_error", D_FIELDS, "D - D_hat",
         D_true - s["disturbance_estimate"]),
        ("/controller/sliding_surface", [f"s1_{i + 1}" for i in range(6)],
         "s1 = e_dot + (kappa + Gamma) e (backstepping_smc); e_dot + K_d^-1 K_p e "
         "(computed_torque)", s["sliding_surface"]),
        ("/controller/tension_feasible", ["feasible"],
         "1 when the tension distribution stayed in [T_min, T_max]", s["tension_feasible"]),
        ("/controller/friction_estimate", per_motor("N_m"),
         "Coulomb friction estimates of the compensation", s["friction_estimate"]),
        (AERO_TOPIC, AERO_FIELDS, AERO_DESCRIPTION, s.get("aero_applied")),
        ("/aero/estimated", ESTIMATED_AERO_FIELDS, ESTIMATED_AERO_DESCRIPTION,
         s.get("aero_estimated")),
        ("/bus/link_status", LINK_STATUS_FIELDS,
         "CAN link per period: fresh feedback, counters, rig state/fault (codes of "
         "wdpr_hil.can.protocol), error counts of both ends, host period and round trip (s), "
         "forward-kinematics residual (m) and iterations", s.get("link_status")),
    ]
    return [SignalGroup(topic=topic, field_names=list(fields), description=desc,
                        times_s=t, values=np.asarray(values, dtype=float))
            for topic, fields, desc, values in rows if values is not None]


def attachment_name(path):
    """An input file's name in the log: relative to the working folder when inside it."""
    path = Path(path).resolve()
    try:
        return path.relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return path.as_posix()


def log_metadata(metadata, input_files, summary=None):
    """The run log's metadata (str -> str) and attachments (name -> bytes).

    ``metadata`` is the run's own; ``input_files`` maps a role (``"rig"``, ``"gains"``,
    ...) to a path: each file is attached under :func:`attachment_name`, and the
    metadata ``input_files`` maps each role to its attachment's name, so the log alone
    says what ran.  ``summary`` (optional) goes in as JSON under ``"summary"``.
    """
    meta = {k: str(v) for k, v in metadata.items()}
    names = {role: attachment_name(f) for role, f in (input_files or {}).items()}
    meta["input_files"] = json.dumps(names)
    if summary is not None:
        meta["summary"] = json.dumps(json_safe(summary))
    attachments = {names[role]: Path(f).read_bytes() for role, f in (input_files or {}).items()}
    return meta, attachments


def write_summary(out_dir, summary):
    """Write ``summary.json`` into ``out_dir`` (created if need be); returns its path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(json_safe(summary), indent=2) + "\n")
    return out / "summary.json"


def write_run_outputs(out_dir, result, rig, summary, metadata, input_files=None):
    """Write ``summary.json`` and ``run.mcap`` into ``out_dir`` from a run held in
    memory (``result.signals``).

    The summary is written first, so a failure while writing the log never loses the
    figures; the log itself is written atomically.  The ``input_files`` are attached
    (see :func:`log_metadata`).  Runs of the CLI write their log while they run
    instead (:mod:`wdpr_hil.runs.live_log`).
    """
    summary_path = write_summary(out_dir, summary)
    meta, attachments = log_metadata(metadata, input_files, summary)
    write_run_mcap(Path(out_dir) / "run.mcap", signal_groups(result, rig), meta,
                   attachments=attachments)
    return summary_path, Path(out_dir) / "run.mcap"
