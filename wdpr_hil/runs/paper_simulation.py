"""The paper's own simulation (Section 5, Figures 3-11) beside the shipped rig: the runs of
``wdpr-hil paper-simulation``.

The paper simulates the 6-DOF trajectory of eq. (54) on its own model: rigid wires that
push as well as pull, no drive friction, the exact pose fed back, tau = (J^T)^+ (...).
:data:`PAPER_RUNS` are that (``rigs/paper_assumptions.yaml`` with
``rigs/gains/paper_simulation.yaml``), the shipped rig (elastic, unilateral wires, Coulomb
friction) with its reference gain set on the same trajectory, and the paper's gain set on
the shipped rig.  Each run writes what ``wdpr-hil simulate --no-report`` writes
(``summary.json`` and ``run.mcap``, the log written while the run goes on) into a folder
of its own; :mod:`wdpr_hil.report.paper_simulation_page` makes the page from the logs.

Every run goes on whatever its pre-flight check says (eq. 54 is not wrench-feasible with
positive tensions); the verdict and its explanation are in the run's summary and log.
"""

import dataclasses
import json
import shlex
import sys
from datetime import datetime, timezone
from pathlib import Path

from wdpr_hil import defaults
from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.rig import load_rig
from wdpr_hil.config.desired_motion import load_desired_motion
from wdpr_hil.design.preflight import check_trajectory
from wdpr_hil.runs.live_log import LiveRunLog
from wdpr_hil.runs.outputs import log_metadata, write_summary
from wdpr_hil.runs.simulation import run_simulation


@dataclasses.dataclass(frozen=True)
class PaperRun:
    """One run of the comparison: what it is and where it goes.

    Attributes
    ----------
    key : str
        Its folder under the output folder, and its figures' suffix.
    label : str
        How the page names it.
    rig, gains : str
        Bundled names (or paths) of its rig and gain files; the plant's wire model is
        the rig file's ``wires.model``.
    """

    key: str
    label: str
    rig: str
    gains: str


PAPER_RUNS = (
    PaperRun("paper", "the paper's assumptions", defaults.PAPER_RIG, defaults.PAPER_GAINS),
    PaperRun("rig", "the shipped rig", defaults.DEFAULT_RIG, defaults.DEFAULT_GAINS),
    PaperRun("paper_gains_on_rig", "the paper's gains on the shipped rig",
             defaults.DEFAULT_RIG, defaults.PAPER_GAINS),
)


def simulate_command(rig_path, gains_path, trajectory_path, acceptance_path, duration_s,
                     wire_model):
    """The ``wdpr-hil simulate`` command that runs one of these runs again by itself."""
    words = ["wdpr-hil", "simulate", "--rig", rig_path, "--gains", gains_path,
             "--trajectory", trajectory_path, "--acceptance", acceptance_path,
             "--duration", repr(float(duration_s)), "--wire-model", wire_model,
             "--out", "NEW_DIR"]
    return " ".join(shlex.quote(str(w)) for w in words)


def run_one(run, out_dir, trajectory_path, acceptance_path, duration_s=None, command="",
            software=None, progress=sys.stderr, progress_every_s=1.0):
    """Simulate one :class:`PaperRun` into ``out_dir`` (``summary.json``, ``run.mcap``).

    Parameters
    ----------
    run : PaperRun
    out_dir : str or os.PathLike
        The run's folder (created if need be).
    trajectory_path, acceptance_path : str or os.PathLike
        The trajectory and the acceptance file (bundled names or paths).
    duration_s : float, optional
        Simulated time, s (default: the trajectory's ``duration_s``).
    command : str
        The command line that asked for the run (recorded in the log).
    software : dict, optional
        Software versions to record (name -> version).
    progress : text stream or None
        Where the progress lines go (None: silent).
    progress_every_s : float
        Wall time between two progress lines of the simulation, s.

    Returns
    -------
    dict
        The run's summary, as written to ``summary.json``.
    """
    say = (lambda text: print(text, file=progress)) if progress is not None else (lambda _: None)
    rig = load_rig(defaults.resolve_input("rig", run.rig))
    gains = load_gains(defaults.resolve_input("gains", run.gains))
    trajectory = load_desired_motion(defaults.resolve_input("trajectory", trajectory_path), rig)
    acceptance_file = str(defaults.resolve_input("acceptance", acceptance_path))
    acceptance = load_acceptance(acceptance_file)
    duration = trajectory.duration_s if duration_s is None else float(duration_s)
    wire_model = rig.wire_model
    preflight = check_trajectory(rig, trajectory, gains.tension_reference_N, duration_s=duration)
    say(f"wdpr-hil: {run.key}: pre-flight check of {trajectory.name} on {rig.name}: "
        + ("PASS" if preflight.passed else
           f"FAIL ({', '.join(preflight.failed)}); simulated anyway"))
    metadata = {"command": command,
                "reproduce": simulate_command(rig.path, gains.path, trajectory.path,
                                              acceptance_file, duration, wire_model),
                "run_kind": "simulate", "acceptance": acceptance_file,
                "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "rig": rig.path, "rig_sha256": rig.sha256, "gains": gains.path,
                "trajectory": trajectory.path, "target": "sim", "wire_model": wire_model,
                "control_period_s": repr(rig.period_s),
                "preflight_text": "\n".join(preflight.text()),
                "software": json.dumps(software or {})}
    inputs = {"rig": rig.path, "gains": gains.path, "trajectory": trajectory.path,
              "acceptance": acceptance_file}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    meta, attachments = log_metadata(metadata, inputs)
    live = LiveRunLog(out / "run.mcap", meta, attachments, rig, gains, trajectory, acceptance,
                      duration, wire_model, "sim")
    say(f"wdpr-hil: {run.key}: {trajectory.name} for {duration:g} s, rig {rig.name}, gains "
        f"{gains.name}, {wire_model} wires")
    try:
        result = run_simulation(rig, gains, trajectory, duration, acceptance, wire_model,
                                external_wrench=rig.aero_wrench_W, progress=progress,
                                progress_every_s=progress_every_s, on_block=live.add_block)
        summary = live.summary(result, progress=progress)
    except BaseException:
        live.abandon()   # the writer judges and closes what it has
        raise
    summary["jacobian_table"] = None
    summary["preflight"] = dict(preflight.summary_entry(), forced=False)
    summary["aero_wrench_W"] = [float(v) for v in rig.aero_wrench_W]
    write_summary(out, summary)
    live.close(log_metadata(metadata, inputs, summary)[0])
    say(f"wdpr-hil: {run.key}: {summary['stop_reason']}")
    return summary


def run_paper_simulation(out_dir, duration_s=None, runs=PAPER_RUNS,
                         trajectory=defaults.PAPER_TRAJECTORY,
                         acceptance=defaults.PAPER_ACCEPTANCE, **kwargs):
    """Run every one of ``runs`` into ``out_dir/<run.key>/``, one after the other.

    ``duration_s`` (s; default the trajectory's), ``trajectory`` and ``acceptance``
    (bundled names or paths) are shared by the runs; ``kwargs`` go to :func:`run_one`.
    Returns ``[(run, run folder, summary)]`` in the order of ``runs``.
    """
    out = Path(out_dir)
    done = []
    for k, run in enumerate(runs):
        progress = kwargs.get("progress", sys.stderr)
        if progress is not None:
            print(f"wdpr-hil: paper-simulation: run {k + 1} of {len(runs)}: {run.key} "
                  f"({run.label})", file=progress)
        folder = out / run.key
        done.append((run, folder, run_one(run, folder, trajectory, acceptance, duration_s,
                                          **kwargs)))
    return done
