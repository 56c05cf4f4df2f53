"""Robustness campaigns on Dask: N simulations with drawn plant parameters.

Every run is one Dask task, :func:`run_member`, that draws its parameters
from (campaign seed, run index) (:mod:`wdpr_hil.config.campaign`), runs the
pre-flight check on the drawn plant, simulates the closed loop with the
nominal controller against the drawn plant and returns a JSON-ready record.
The driver, :func:`run_campaign`, writes each record to
``DIR/runs/run_NNNNN.json`` (atomically) as soon as it arrives, so an
interrupted campaign keeps every finished run and ``--resume`` runs only the
missing ones.  The table (``runs.csv``) and the summary page
(``index.html``) are made from the records on disk at the end, and also when
the campaign is interrupted.

Several gain sets
-----------------
A campaign may run several gain sets (or controllers) over the same draws: run k
of every gain set flies the plant drawn for (seed, k), so the sets are compared
plant by plant.  With one gain set the folder is as above; with several, the
records of gain set NAME go to ``DIR/NAME/runs/run_NNNNN.json`` (see
:func:`gain_set_folder`), and every record names its gain set (``gains``).

Scheduling is Dask's: a ``distributed.LocalCluster`` of one single-threaded
worker process per core, started and stopped by the driver, or an existing
cluster named by its scheduler address.

Set-up once per worker
----------------------
What does not depend on the draw is made once per worker process and kept in its
:class:`WorkerCache` (:data:`WORKER_CACHE`): the simulation Diagram of a (rig, gains,
trajectory, wire model) and the plant's structure (sensor, jitter on or off, wind on or
off), built and warmed up once; the pre-flight check's samples of the trajectory on the
rig's geometry; the theoretical motor speeds of the program's desired states.  Each
run puts its drawn plant into a new Context of that Diagram (the plant's masses,
stiffness, friction, jitter, load and sensor noise are parameters of its systems'
Contexts: ``SimulationDiagram.set_plant``), so a run's records are those of a Diagram
built for its draw alone (tested), and nothing of a draw outlives its run.
"""

import collections
import contextlib
import dataclasses
import json
import os
import signal
import sys
import time
import traceback
import uuid
from datetime import datetime, timezone
from pathlib import Path

from drake_systems.pose_sensor import sensor_is_ideal
from drake_systems.simulation_diagram import build_simulation_diagram
from wdpr_hil.config.aero import aero_loading_for
from wdpr_hil.config.campaign import draw_parameters, plant_for
from wdpr_hil.design.preflight import check_trajectory, sample_trajectory
from wdpr_hil.json_values import json_safe
from wdpr_hil.runs.summary import MotorSpeedMemo, run_completed, summarize
from wdpr_hil.runs.simulation import simulate_on, warm_up_diagram
from wdpr_hil.errors import CampaignError
from wdpr_hil.files import atomic_write_text

RUNS_FOLDER = "runs"
CAMPAIGN_FILE = "campaign.json"
# The keys of campaign.json that must match for --resume to continue a campaign.
IDENTITY_KEYS = ("campaign_sha256", "seed", "rig_sha256", "gains_sha256", "trajectory_sha256",
                 "acceptance_sha256", "duration_s", "wire_model")


@dataclasses.dataclass(frozen=True)
class CampaignInputs:
    """Everything a worker needs for any run of a campaign (picklable, no paths read
    on the worker, so remote workers need the package but not the files).

    Attributes
    ----------
    rig, gains, trajectory, acceptance :
        The loaded nominal rig, gain set, trajectory and acceptance limits.
    seed : int
        The campaign seed used (the file's or ``--seed``).
    duration_s : float
        Simulated time of each run, s.
    wire_model : str
        Plant wire model.
    reproduce_prefix : str
        The ``wdpr-hil simulate ...`` command reproducing a run, without
        ``--campaign-run K --out NEW_DIR``.
    gain_set : str
        The gain set's name, which its records carry (``gains``) and, in a campaign
        of several gain sets, names its folder (see :func:`gain_set_name`).
    """

    rig: object
    gains: object
    trajectory: object
    acceptance: object
    seed: int
    duration_s: float
    wire_model: str
    reproduce_prefix: str
    gain_set: str


# Folder names a gain set cannot have in a campaign of several (they are the campaign's own).
RESERVED_GAIN_SET_NAMES = (RUNS_FOLDER, "figures")
_NAME_CHARACTERS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.")


def gain_set_name(gains):
    """The name of a loaded gain set in a campaign: its ``name`` field, or its file's
    stem when the field is empty."""
    return gains.name or Path(gains.path).stem


def check_gain_set_names(names):
    """Refuse gain set names that cannot share one campaign folder (a campaign of one
    gain set names no folder after it: any name will do).

    Raises
    ------
    CampaignError
        With several names: one used twice, one that is not a plain folder name
        (letters, digits, ``_ - .``, not starting with a dot) or one of
        :data:`RESERVED_GAIN_SET_NAMES`.
    """
    if len(names) < 2:
        return
    for name in names:
        if (not name or name.startswith(".") or not set(name) <= _NAME_CHARACTERS
                or name in RESERVED_GAIN_SET_NAMES):
            raise CampaignError(f"gain set name {name!r} cannot name a campaign folder: use "
                                "letters, digits, '_', '-' and '.', not "
                                f"{' or '.join(RESERVED_GAIN_SET_NAMES)}")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise CampaignError(f"gain set {', '.join(twice)} given twice: each --gains of a "
                            "campaign must name another gain set (its file's name field)")


def gain_set_folder(out_dir, gain_set, several):
    """The folder of a gain set's records (``runs/``): the campaign's own folder when it
    runs one gain set (as campaigns always did), ``out_dir/<gain_set>`` with several."""
    return Path(out_dir) / gain_set if several else Path(out_dir)


def _worker_name():
    """Address of the Dask worker running this task ("local" outside a worker)."""
    try:
        from distributed import get_worker
        return get_worker().address
    except (ImportError, ValueError):
        return "local"


def _status(result, duration_s):
    """completed / diverged / stopped / crashed of a simulation result."""
    if result.stop_reason.startswith("error:"):
        return "crashed"
    if run_completed(result.diverged, result.simulated_s, duration_s):
        return "completed"
    return "diverged" if result.diverged else "stopped"


def crashed_record(inputs, index, parameters, worker):
    """The record of run ``index`` before it ran: crashed, with no criteria; a run that
    gets further fills it in."""
    return {"index": int(index), "gains": inputs.gain_set, "seed": inputs.seed,
            "status": "crashed", "pass": False,
            "stop_reason": "", "parameters": parameters, "criteria": [], "figures": {},
            "plant_preflight": None, "simulated_s": 0.0, "wall_time_s": 0.0,
            "loop_wall_time_s": 0.0, "worker": worker,
            "reproduce": f"{inputs.reproduce_prefix} --campaign-run {int(index)} "
                         "--out NEW_DIR",
            "error": None}


# How many entries of each kind (Diagrams, pre-flight samples, motor speeds) a worker
# keeps, the least recently used dropped first: a campaign of up to this many gain sets
# reuses all of its Diagrams (its tasks go index by index, each with every gain set).
WORKER_CACHE_ENTRIES = 8


class WorkerCache:
    """What a worker process keeps from one campaign run to the next: only what does not
    depend on the draw, made for the first run that needs it.

    - ``simulation``: the built and warmed-up Diagram of the inputs' rig, gains,
      trajectory and wire model, for a plant of the draw's structure (sensor mode and
      noise or not, jitter on or off, the wind on or off); its default Context is never
      run (each run makes a Context of its own plant);
    - ``preflight_samples``: the pre-flight check's samples of the trajectory on the
      rig's geometry (:func:`wdpr_hil.design.preflight.sample_trajectory`);
    - ``motor_speeds``: a :class:`wdpr_hil.runs.summary.MotorSpeedMemo` of the program.

    Entries are keyed by the identity of the inputs' objects (the campaign's scattered
    inputs are one object per worker) and hold them, so a key is never reused for other
    inputs; at most :data:`WORKER_CACHE_ENTRIES` of each kind are kept.

    Attributes
    ----------
    builds : int
        How many Diagrams this cache built.
    """

    def __init__(self, entries=WORKER_CACHE_ENTRIES):
        self._entries = entries
        self._kinds = {"simulation": collections.OrderedDict(),
                       "preflight": collections.OrderedDict(),
                       "motor_speeds": collections.OrderedDict()}
        self.builds = 0

    def _get(self, kind, key, holds, make):
        """The entry ``key`` of ``kind``, made by ``make()`` when missing; ``holds`` are the
        objects whose identities ``key`` uses (kept with the entry)."""
        table = self._kinds[kind]
        entry = table.get(key)
        if entry is not None and all(a is b for a, b in zip(entry[0], holds)):
            table.move_to_end(key)
            return entry[1]
        value = make()
        table[key] = (tuple(holds), value)
        table.move_to_end(key)
        while len(table) > self._entries:
            table.popitem(last=False)
        return value

    def simulation(self, inputs, variation, aero):
        """The :class:`drake_systems.simulation_diagram.SimulationDiagram` for the plant
        ``variation`` (a :class:`wdpr_hil.config.campaign.PlantVariation`) with the load
        ``aero`` (an AeroLoading, or None: the constant wrench) under ``inputs``: built
        and warmed up for the first plant of its structure, then the same object."""
        sensor = variation.plant_rig.sensor
        holds = (inputs.rig, inputs.gains, inputs.trajectory,
                 None if aero is None else aero.motion)
        key = (*(id(h) for h in holds), inputs.wire_model, sensor.mode,
               sensor_is_ideal(sensor), variation.period_jitter.active, aero is None)

        def build():
            sd = build_simulation_diagram(
                inputs.rig, inputs.gains, inputs.trajectory, inputs.wire_model,
                external_wrench=variation.external_wrench if aero is None else None,
                plant_rig=variation.plant_rig, period_jitter=variation.period_jitter,
                aero=aero)
            warm_up_diagram(sd.diagram, inputs.rig.period_s)
            self.builds += 1
            return sd
        return self._get("simulation", key, holds, build)

    def preflight_samples(self, inputs):
        """The :class:`wdpr_hil.design.preflight.TrajectorySamples` of the inputs'
        trajectory over their duration on their rig's geometry."""
        holds = (inputs.rig, inputs.trajectory)
        return self._get("preflight", (*(id(h) for h in holds), inputs.duration_s), holds,
                         lambda: sample_trajectory(inputs.rig, inputs.trajectory,
                                                   inputs.duration_s))

    def motor_speeds(self, inputs):
        """The :class:`wdpr_hil.runs.summary.MotorSpeedMemo` of the inputs' rig and
        trajectory."""
        holds = (inputs.rig, inputs.trajectory)
        return self._get("motor_speeds", tuple(id(h) for h in holds), holds, MotorSpeedMemo)


# The cache of this process's campaign runs (a Dask worker's: one per worker process).
WORKER_CACHE = WorkerCache()


def plant_preflight(variation, trajectory, tension_reference_N, duration_s, samples=None):
    """The pre-flight check of a drawn plant: can the trajectory be followed with every
    tension in bounds and the drives within their limits, with the plant's drawn mass,
    inertia, friction and aerodynamic load (with the wind on: the aero model's loads along
    the program with the drawn coefficient and q scales)?  (The campaign's own check is of
    the nominal rig, which is what the controller assumes.)  A check that cannot be
    computed is an entry with ``pass`` None and the ``error``; the run is simulated anyway.

    Parameters
    ----------
    variation : wdpr_hil.config.campaign.PlantVariation
    trajectory : wdpr_hil.config.trajectory.Trajectory
    tension_reference_N : the controller's reference tension, N
    duration_s : checked span, s
    samples : TrajectorySamples or callable, optional
        The check's samples of the trajectory on the rig's geometry
        (:func:`wdpr_hil.design.preflight.sample_trajectory`), or a callable giving them
        (called inside the protection), shared by a campaign's drawn plants; the entry is
        the same without (they are computed here then).

    Returns
    -------
    dict
        The check's summary entry: ``pass``, ``failed`` (criterion ids),
        ``wrench_infeasible_fraction``, ``tension_margin_min_N`` (N).
    """
    try:
        return check_trajectory(
            variation.plant_rig, trajectory, tension_reference_N, duration_s=duration_s,
            aero_wrench_W=variation.external_wrench,
            aero_coefficient_scale=variation.aero_coefficient_scale,
            dynamic_pressure_scale=variation.dynamic_pressure_scale,
            samples=samples() if callable(samples) else samples).summary_entry()
    except Exception as err:  # noqa: BLE001 - the check failing must not cost the run
        return {"pass": None, "failed": [], "wrench_infeasible_fraction": None,
                "tension_margin_min_N": None, "error": f"{type(err).__name__}: {err}"}


def run_member(inputs, index, parameters, cache=None):
    """Run ``index`` of the campaign with its drawn ``parameters`` (see
    :func:`wdpr_hil.config.campaign.draw_parameters`): check the drawn plant before
    flight, simulate, judge.  Never raises for a failing run: a crash is a record with
    ``status`` "crashed" and the traceback.

    ``cache`` (default: the process's :data:`WORKER_CACHE`) is the :class:`WorkerCache`
    whose Diagram, pre-flight samples and motor speeds the run reuses; the record is the
    same with a new one (a Diagram built for this draw), but for the wall times.

    Returns
    -------
    dict
        The run record (see ``docs/campaigns.md``): index, gains, seed, status, pass,
        stop_reason, parameters, criteria, figures, plant_preflight, simulated_s,
        wall_time_s, loop_wall_time_s, worker, reproduce, error.
    """
    start = time.perf_counter()
    cache = WORKER_CACHE if cache is None else cache
    record = crashed_record(inputs, index, parameters, _worker_name())
    try:
        variation = plant_for(inputs.rig, parameters)
        record["plant_preflight"] = plant_preflight(
            variation, inputs.trajectory, inputs.gains.tension_reference_N,
            inputs.duration_s, samples=lambda: cache.preflight_samples(inputs))
        # a program with wind: the drawn aerodynamic load instead of the constant wrench
        aero = variation.aero_loading(aero_loading_for(inputs.rig, inputs.trajectory))
        wrench = variation.external_wrench if aero is None else None
        sd = cache.simulation(inputs, variation, aero)
        # the run's own Context (the Simulator takes it: it goes with the run)
        result = simulate_on(sd, sd.create_context(variation.plant_rig, wrench,
                                                   variation.period_jitter, aero),
                             inputs.trajectory, inputs.duration_s, inputs.acceptance,
                             progress=None)
        summary = summarize(result, inputs.rig, inputs.gains, inputs.trajectory,
                            inputs.acceptance, inputs.duration_s, inputs.wire_model,
                            motor_speeds=cache.motor_speeds(inputs))
        record.update(
            status=_status(result, inputs.duration_s), stop_reason=result.stop_reason,
            criteria=summary["criteria"], simulated_s=result.simulated_s,
            loop_wall_time_s=result.wall_time_s,
            figures={k: summary[k] for k in ("pose_error_max", "motor1_velocity_error_max_rad_s",
                                             "torque_abs_max_Nm", "tension_min_N",
                                             "tension_max_N")})
        record["pass"] = record["status"] == "completed" and summary["pass"]
        if record["status"] == "crashed":
            record["error"] = result.stop_reason
    except Exception as err:  # noqa: BLE001 - a crashing run is a result, not the end
        record.update(status="crashed", stop_reason=f"crashed: {type(err).__name__}: {err}",
                      error=traceback.format_exc())
    record["wall_time_s"] = time.perf_counter() - start
    return json_safe(record)


def lost_run_record(inputs, index, parameters, err):
    """The record of a run whose task Dask gave up on (its worker died, say); the run is
    retried on ``--resume``."""
    record = crashed_record(inputs, index, parameters, worker=None)
    record.update(stop_reason=f"crashed: the task failed in Dask ({type(err).__name__}: {err})",
                  error="".join(traceback.format_exception(err)), retry_on_resume=True)
    return json_safe(record)


# ------------------------------------------------------------------ records on disk

def run_path(out_dir, index):
    """Where run ``index``'s record lives."""
    return Path(out_dir) / RUNS_FOLDER / f"run_{int(index):05d}.json"


def write_json_atomically(path, value):
    """Write ``value`` as JSON to ``path`` with :func:`wdpr_hil.files.atomic_write_text`,
    so a reader (or an interrupted campaign) never sees half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(value, indent=2, allow_nan=False) + "\n")


def read_records(out_dir):
    """{index: record} of the run records in ``out_dir`` (unreadable files are reported
    on stderr and left for the campaign to run again)."""
    records = {}
    for path in sorted((Path(out_dir) / RUNS_FOLDER).glob("run_*.json")):
        try:
            record = json.loads(path.read_text())
            records[int(record["index"])] = record
        except (ValueError, KeyError, OSError) as err:
            print(f"wdpr-hil: campaign: ignoring {path} ({err}); that run is run again",
                  file=sys.stderr)
    return records


def prepare_folder(out_dir, identity, resume, gain_sets=None):
    """Check ``out_dir`` against the campaign's ``identity`` (campaign.json) and return
    the finished records to keep: ({gain set: {index: record}}, previous campaign.json
    or None).  ``gain_sets`` (default: one, named ``""``) are the names of the
    campaign's gain sets, whose records are in :func:`gain_set_folder`.

    Raises
    ------
    CampaignError
        When ``out_dir`` holds another campaign, or holds this one without ``--resume``.
    """
    out = Path(out_dir)
    gain_sets = list(gain_sets or [""])
    known = out / CAMPAIGN_FILE
    if not known.exists():
        if resume:
            raise CampaignError(f"--resume: {known} does not exist; nothing to continue")
        return {name: {} for name in gain_sets}, None
    try:
        previous = json.loads(known.read_text())
    except ValueError as err:
        raise CampaignError(f"{known} is not readable JSON ({err}); it names the campaign of "
                            f"{out}: repair it or choose another --out") from None
    if not resume:
        raise CampaignError(f"{out} already holds a campaign ({known}): continue it with "
                            "--resume, or choose another --out")
    for key in IDENTITY_KEYS:
        if previous.get(key) != identity.get(key):
            raise CampaignError(
                f"--resume: {known} was made with {key} = {previous.get(key)!r}, this command "
                f"has {identity.get(key)!r}; a campaign continues only with the same inputs")
    several = len(gain_sets) > 1
    kept = {name: {k: r for k, r in read_records(gain_set_folder(out, name, several)).items()
                   if not r.get("retry_on_resume")} for name in gain_sets}
    return kept, previous


# ------------------------------------------------------------------ the driver

def _usable_cores():
    """Cores this process may run on (CPU affinity and cgroup cpusets respected)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:      # not on Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored while worker processes start: they inherit it, so a Ctrl-C in the
    terminal (sent to the whole process group) reaches the driver only, which then
    closes the cluster in order."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


# Dask settings of the local cluster's processes (their Nannies hand them to the workers).
# A campaign's task is one long pure-Python simulation, and every wake-up of a worker's
# other threads takes the GIL from it: the statistical profiler (every 10 ms it walks the
# running task's stack) is off, and nobody reads its profile (the cluster has no
# dashboard); the event loop's responsiveness tick (every 20 ms), the memory monitor
# (100 ms) and the system monitor (500 ms, the dashboard's figures) run every 1 s, 1 s
# and 5 s.  Measured here: an idle worker took 2.3 % of a core, 0.3 % with these, and the
# driver's scheduler and nannies 2.3 % and 0.6 %.
LOCAL_WORKER_DASK_CONFIG = {"distributed.worker.profile.enabled": False,
                            "distributed.admin.tick.interval": "1000ms",
                            "distributed.worker.memory.monitor-interval": "1s",
                            "distributed.admin.system-monitor.interval": "5s"}


def _cluster_client(scheduler, workers, connect_timeout_s):
    """(client, description, cluster or None): a client of the cluster at ``scheduler``,
    or of a new LocalCluster of ``workers`` single-threaded worker processes."""
    import logging

    from distributed import Client, LocalCluster
    if scheduler:
        try:
            client = Client(scheduler, timeout=connect_timeout_s)
            client.wait_for_workers(1, timeout=connect_timeout_s)
        except (OSError, TimeoutError) as err:
            raise CampaignError(f"no Dask cluster with workers answered at {scheduler} within "
                                f"{connect_timeout_s:g} s ({type(err).__name__}: {err})") from None
        n = len(client.scheduler_info()["workers"])
        return client, f"Dask cluster at {scheduler} ({n} workers)", None
    import dask

    n = workers or _usable_cores()
    with _sigint_ignored(), dask.config.set(LOCAL_WORKER_DASK_CONFIG):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR,
                               env=_worker_environment())
    return Client(cluster), f"local Dask cluster, {n} worker processes", cluster


def _worker_environment():
    """Environment of the local cluster's worker processes: ``PYTHONPATH`` with the folder
    of the driver's own ``wdpr_hil`` first.  A spawned worker does not inherit the driver's
    ``sys.path``: from a checkout other than the installed one (an editable install
    elsewhere, ``python -m wdpr_hil.cli.app`` in a git worktree) it would import the
    installed package and run other code than the driver's."""
    import wdpr_hil
    root = str(Path(wdpr_hil.__file__).resolve().parents[1])
    inherited = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    return {"PYTHONPATH": os.pathsep.join([root] + [p for p in inherited if p != root])}


def _progress(done, total, record, started, stream, several=False):
    """One line per finished run: its outcome (and gain set, with ``several``), the count
    and the time left."""
    if stream is None:
        return
    elapsed = time.perf_counter() - started
    rate = elapsed / done if done else float("nan")
    verdict = "PASS" if record["pass"] else "FAIL"
    which = f" {record['gains']}" if several else ""
    stream.write(f"  run {record['index']:5d}{which}: {record['status']:9s} {verdict}  "
                 f"({done}/{total}, {elapsed:6.0f} s, about {rate * (total - done):5.0f} s "
                 "left)\n")
    stream.flush()


def run_campaign(inputs, campaign, samples, out_dir, identity, scheduler=None, workers=None,
                 resume=False, progress=sys.stderr, connect_timeout_s=30.0):
    """Run the campaign's missing runs on Dask, writing each record as it arrives.

    The parameters are drawn here, on the driver, once per run index, and sent with each
    task: every gain set flies the same plants.  The tasks go in index order, each index
    with every gain set, so an interrupted campaign holds the same plants for each.

    Parameters
    ----------
    inputs : CampaignInputs, or a sequence of them
        One per gain set (same rig, trajectory, acceptance, seed, duration and wire
        model; distinct ``gain_set`` names, see :func:`check_gain_set_names`).
    campaign : wdpr_hil.config.campaign.Campaign
        The distributions (drawn with the seed ``inputs.seed``).
    samples : int
        Number of runs, indices 0 .. samples - 1.
    out_dir : str or pathlib.Path
    identity : dict
        The campaign.json contents (see :data:`IDENTITY_KEYS`); ``scheduler`` and
        ``started_utc`` are filled in here (a resumed campaign keeps its first
        ``command`` and ``started_utc`` and lists the resumptions).
    scheduler : str, optional
        Address of an existing Dask scheduler (default: start a LocalCluster).
    workers : int, optional
        Worker processes of the LocalCluster (default: all usable cores).
    resume : bool
        Continue the campaign in ``out_dir``.
    progress : text stream or None
    connect_timeout_s : float
        How long to wait for an existing cluster and its first worker, s.

    Returns
    -------
    (records, interrupted) : ({gain set: {index: record}}, bool)
        Every finished record on disk, and whether Ctrl-C stopped the campaign.
    """
    sets = [inputs] if isinstance(inputs, CampaignInputs) else list(inputs)
    names = [i.gain_set for i in sets]
    check_gain_set_names(names)
    several = len(sets) > 1
    records, previous = prepare_folder(out_dir, identity, resume, names)
    todo = [(i, k) for k in range(samples) for i in sets if k not in records[i.gain_set]]
    first = sets[0]
    drawn = {k: draw_parameters(campaign, first.rig, k, first.seed)
             for k in sorted({k for _, k in todo})}
    now = datetime.now(timezone.utc).isoformat(timespec="seconds")
    identity = dict(identity, started_utc=now)
    if previous is not None:
        identity.update(samples=max(samples, previous.get("samples", 0)),
                        scheduler=previous.get("scheduler"),
                        command=previous.get("command"), started_utc=previous.get("started_utc"),
                        resumed=[*previous.get("resumed", []), {"utc": now,
                                                                "command": identity["command"]}])
    identity.setdefault("scheduler", scheduler or "local Dask cluster (starting)")
    write_json_atomically(Path(out_dir) / CAMPAIGN_FILE, identity)  # before anything can fail
    interrupted = False
    client = cluster = None
    futures = {}
    session = []            # the records this command's runs returned
    clock = {"start": time.perf_counter()}
    try:
        if todo:
            client, described, cluster = _cluster_client(scheduler, workers, connect_timeout_s)
            identity["scheduler"] = described
        else:
            described = "nothing to run"
        clock["cluster_up"] = time.perf_counter()
        write_json_atomically(Path(out_dir) / CAMPAIGN_FILE, identity)
        if progress is not None:
            asked = samples * len(sets)
            finished = sum(len(r) for r in records.values())
            what = f" ({len(sets)} gain sets x {samples} plants)" if several else ""
            progress.write(f"wdpr-hil: campaign {campaign.name}: {len(todo)} of {asked} "
                           f"runs to do{what} ({finished} finished before), {described}\n")
        if todo:
            from distributed import as_completed
            shared = {i.gain_set: client.scatter(i, broadcast=True) for i in sets}
            tag = uuid.uuid4().hex     # keys unique to this driver, on any shared scheduler
            futures = {client.submit(run_member, shared[i.gain_set], k, drawn[k],
                                     key=_task_key(i.gain_set, k, tag, several),
                                     pure=False): (i, k) for i, k in todo}
            started = time.perf_counter()
            for done, future in enumerate(as_completed(futures), start=1):
                i, k = futures[future]
                try:
                    record = future.result()
                except Exception as err:  # noqa: BLE001 - a lost task is recorded, not fatal
                    record = lost_run_record(i, k, drawn[k], err)
                write_json_atomically(
                    run_path(gain_set_folder(out_dir, i.gain_set, several), k), record)
                session.append(record)
                clock["last_record"] = time.perf_counter()
                _progress(done, len(todo), record, started, progress, several)
    except KeyboardInterrupt:
        interrupted = True
        if client is not None and futures:
            client.cancel(list(futures))
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    if session:
        identity["timing"] = session_timing(session, clock)
        write_json_atomically(Path(out_dir) / CAMPAIGN_FILE, identity)
    # a record written before records named their gain set belongs to its folder's
    return {name: {k: dict(r, gains=r.get("gains") or name)
                   for k, r in read_records(gain_set_folder(out_dir, name, several)).items()}
            for name in names}, interrupted


def session_timing(records, clock):
    """campaign.json's ``timing`` of this command's runs (a resumed campaign: of the last
    command): how much it simulated and how fast.

    Parameters
    ----------
    records : list of dict
        The records the command's runs returned.
    clock : dict
        ``time.perf_counter()`` readings, s: ``start`` (before the cluster), ``cluster_up``
        (its workers ready, or the existing cluster's client connected) and
        ``last_record`` (the last record written).

    Returns
    -------
    dict
        ``runs``; ``simulated_s`` (their simulated time, s); ``cluster_start_s``;
        ``runs_wall_s`` (from the cluster up to the last record: the tasks, their first
        imports on each worker included); ``simulated_s_per_wall_s`` (throughput, the
        cluster's start-up excluded) and ``simulated_s_per_wall_s_with_start`` (included);
        ``run_wall_time_s_sum`` (the runs' own ``wall_time_s``, s).
    """
    simulated = float(sum(r["simulated_s"] for r in records))
    runs_wall = clock["last_record"] - clock["cluster_up"]
    with_start = clock["last_record"] - clock["start"]
    return {"runs": len(records), "simulated_s": simulated,
            "cluster_start_s": clock["cluster_up"] - clock["start"],
            "runs_wall_s": runs_wall,
            "simulated_s_per_wall_s": simulated / runs_wall if runs_wall > 0 else None,
            "simulated_s_per_wall_s_with_start": simulated / with_start if with_start > 0
            else None,
            "run_wall_time_s_sum": float(sum(r["wall_time_s"] for r in records))}


def _task_key(gain_set, index, tag, several):
    """The Dask key of a run's task (as before with one gain set)."""
    return f"wdpr-run-{gain_set}-{index}-{tag}" if several else f"wdpr-run-{index}-{tag}"
