"""A finished run as its MCAP log holds it: signals, identity, summary, input files.

Reports are built from this record only, so a report made right after a run
and one made later from the log on another machine are the same page.
"""

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np

from wdpr_hil.config.acceptance import AcceptanceConfig
from wdpr_hil.log.mcap_log import read_run_log
from wdpr_hil.runs.hold_points import (HoldPointAccumulator, hold_criteria, holds_from_rows,
                                      loads_from_columns)
from wdpr_hil.runs.summary import AXES, JudgedSignals, judge, run_completed
from wdpr_hil.errors import RunRecordError


# The summary keys a report reads (written by wdpr_hil.runs.summary.summarize).
REQUIRED_SUMMARY_KEYS = ("rig", "rig_sha256", "gains", "trajectory", "target", "duration_s",
                         "simulated_s", "control_period_s", "settle_s", "diverged",
                         "stop_reason", "wall_time_s", "realtime_factor", "rated_torque_N_m",
                         "tension_min_limit_N", "tension_max_limit_N", "acceptance",
                         "criteria")
# The metadata keys a report reads (written by wdpr_hil.cli.app).
REQUIRED_METADATA_KEYS = ("run_kind",)


@dataclasses.dataclass
class RunRecord:
    """One run, read back from its log.

    Attributes
    ----------
    path : str
        The MCAP file.
    groups : dict of str to wdpr_hil.log.mcap_log.SignalGroup
        Topic -> signals (times in s of run time).
    metadata : dict of str to str
        The run metadata (command, date, rig, hashes, software versions, ...).
    summary : dict
        The run's ``summary.json`` as the harness wrote it into the log.
    attachments : dict of str to bytes
        The run's input files (rig, gains, trajectory, acceptance, CAN database).
    """

    path: str
    groups: dict
    metadata: dict
    summary: dict
    attachments: dict

    @property
    def kind(self):
        """``"pitch-test"`` or ``"simulate"``: the command that made the run."""
        return self.metadata["run_kind"]

    @property
    def target(self):
        """``"sim"`` or ``"hil"``."""
        return self.summary["target"]

    @property
    def bus(self):
        """The bus statistics of a HIL run (dict), or None."""
        return self.summary.get("bus")

    def has(self, topic):
        """Whether the log holds ``topic``."""
        return topic in self.groups

    def times(self, topic):
        """Sample times of ``topic``, s of run time."""
        return self._group(topic).times_s

    def series(self, topic, field):
        """One logged field of ``topic``, in the units its name gives."""
        group = self._group(topic)
        if field not in group.field_names:
            raise RunRecordError(f"{self.path}: {topic} has no field {field!r} "
                                 f"(fields: {', '.join(group.field_names)})")
        return group.values[:, group.field_names.index(field)]

    def columns(self, topic):
        """(field names, (n, k) values) of ``topic``."""
        group = self._group(topic)
        return group.field_names, group.values

    def _group(self, topic):
        try:
            return self.groups[topic]
        except KeyError:
            raise RunRecordError(f"{self.path}: the log has no topic {topic}") from None

    def tension_topic(self):
        """The tensions a report shows: the plant's, or (rig) the commanded ones."""
        return "/wire/tension" if self.has("/wire/tension") else "/wire/tension_command"

    def acceptance(self):
        """The acceptance limits the run was judged with."""
        try:
            return AcceptanceConfig(**self.summary["acceptance"])
        except TypeError as err:
            raise RunRecordError(f"{self.path}: the acceptance limits in the run's summary "
                                 f"do not fit this version's AcceptanceConfig ({err})") from None

    def complete(self):
        """Whether the run ran its whole duration without diverging."""
        s = self.summary
        return run_completed(s["diverged"], s["simulated_s"], s["duration_s"])

    def judged_signals(self):
        """The signals the criteria judge, from the logged topics."""
        errors = np.column_stack([self.series("/pose_error", a) for a in AXES])
        measured = self.has("/wire/tension")
        return JudgedSignals(
            times_s=self.times("/pose_error"), pose_error=errors,
            motor1_velocity_error=self.series("/motor/velocity_error", "motor1_rad_s"),
            applied_torque=self.columns("/motor/torque_applied")[1],
            tensions=self.columns(self.tension_topic())[1], tensions_measured=measured)

    def criteria(self):
        """The pass/fail criteria measured from the logged signals (list of dict): the
        run's and, for a test program, its holds' (:meth:`hold_rows`)."""
        acceptance = self.acceptance()
        _, criteria = judge(self.judged_signals(), acceptance,
                            self.summary["rated_torque_N_m"], self.complete())
        return criteria + hold_criteria(self.hold_rows(), acceptance,
                                        self.summary["duration_s"])

    def hold_rows(self):
        """The hold-point table (list of dict, as the summary's ``holds``) measured again
        from the logged poses and loads, for the holds the summary names (none for a
        sine trajectory, or a log older than test programs)."""
        rows = self.summary.get("holds") or []
        if not rows:
            return []
        accumulator = HoldPointAccumulator(holds_from_rows(rows),
                                           self.acceptance().hold_attitude_error_max_deg)
        loads = {kind: (loads_from_columns(*self.columns(f"/aero/{kind}"))
                        if self.has(f"/aero/{kind}") else None)
                 for kind in ("estimated", "applied")}
        accumulator.add(self.times("/pose/actual"), self.columns("/pose/actual")[1],
                        self.columns("/pose/desired")[1], **loads)
        return accumulator.rows()

    def criteria_disagreements(self):
        """Names of the criteria whose value or verdict from the log differs from
        what the run itself concluded (empty when the log and the run agree)."""
        logged = {c.get("id", c["name"]): c for c in self.summary["criteria"]}
        out = []
        for c in self.criteria():
            run = logged.get(c["id"])
            if run is None or run["pass"] != c["pass"] or not _same_value(run["value"],
                                                                          c["value"]):
                out.append(c["name"])
        return out

    def input_files(self):
        """[(role, name, sha256 hex, text)] of the attached input files; ``name`` is the
        file's path relative to the run's working folder (absolute when outside it)."""
        try:
            names = json.loads(self.metadata.get("input_files", "{}"))
        except json.JSONDecodeError:
            names = {}
        roles = {name: role for role, name in names.items()}
        return [(roles.get(name, "file"), name, hashlib.sha256(data).hexdigest(),
                 data.decode("utf-8", "replace"))
                for name, data in self.attachments.items()]

    def rig_file_matches_hash(self):
        """True / False: the attached rig file hashes to the run's ``rig_sha256``;
        None when the rig file is not attached."""
        for role, _, sha, _ in self.input_files():
            if role == "rig":
                return sha == self.summary.get("rig_sha256")
        return None

    def software(self):
        """Software versions the run used (dict)."""
        try:
            return json.loads(self.metadata.get("software", "{}"))
        except json.JSONDecodeError:
            return {}


def _same_value(a, b):
    if isinstance(a, bool) or isinstance(b, bool):
        return a == b
    if a is None or b is None:  # NaN is written as null in summary.json
        return (a is None or not np.isfinite(a)) and (b is None or not np.isfinite(b))
    return bool(np.isclose(a, b, rtol=1e-9, atol=0.0))


def load_run_record(path):
    """Read a run log into a :class:`RunRecord`.

    Parameters
    ----------
    path : str or os.PathLike
        ``run.mcap``, or a run folder holding one.

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    RunRecordError
        If the file is no run log of this harness (no summary in its metadata).
    """
    path = Path(path)
    if path.is_dir():
        path = path / "run.mcap"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such run log")
    log = read_run_log(path)
    try:
        summary = json.loads(log.metadata["summary"])
    except (KeyError, json.JSONDecodeError) as err:
        raise RunRecordError(f"{path}: not a wdpr-hil run log (no run summary in its "
                             f"metadata: {err})") from None
    missing = ([k for k in REQUIRED_SUMMARY_KEYS if k not in summary]
               + [k for k in REQUIRED_METADATA_KEYS if k not in log.metadata])
    if missing:
        raise RunRecordError(f"{path}: the run summary or metadata in the log lacks "
                             f"{', '.join(missing)} "
                             "(a log of an older wdpr-hil?)")
    record = RunRecord(path=str(path), groups=log.groups, metadata=log.metadata,
                       summary=summary, attachments=log.attachments)
    if summary.get("provisional"):
        _judge_cut_log(record)
    return record


def _judge_cut_log(record):
    """Fill in the summary of a log cut before its run ended (the harness was killed
    with its log writer): the run time it reached is its last logged sample, and the
    criteria are judged from what it logged, as an incomplete run."""
    s = record.summary
    if not record.has("/pose_error"):
        raise RunRecordError(f"{record.path}: the log was cut before its first samples "
                             "were written (the run's process and its log writer were "
                             "killed early)")
    reached = max((float(g.times_s[-1]) for g in record.groups.values() if len(g.times_s)),
                  default=0.0)
    s["simulated_s"] = reached
    s["stop_reason"] = (f"cut: the log ends at t = {reached:.3f} s; the harness stopped "
                        "before it could write the run's end")
    s["criteria"] = record.criteria()
    s["pass"] = False
