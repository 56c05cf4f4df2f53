"""Run ``cyclictest`` (Debian package ``rt-tests``) and read its latency histogram.

cyclictest is how the real-time Linux community measures a host (the OSADL QA farm
publishes its plots): one thread sleeps to absolute times ``interval`` apart and records
how late each wake-up is.  The harness does not measure this itself: a latency tester
of its own would measure its own interpreter as much as the host.

:func:`run_cyclictest` runs it with the period, CPU and scheduling a paced run uses
(:func:`measurement_plan`), its histogram in a file (``--histfile``), and
:func:`parse_histogram` reads that file.
"""

import dataclasses
import math
import os
import resource
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

CYCLICTEST = "cyclictest"
# Where cyclictest comes from, for the message when it is missing.
PACKAGE = "rt-tests"
INSTALL_HINT = f"sudo apt-get install {PACKAGE} (Debian, Ubuntu), or scripts/install.sh"
# Wall time allowed beyond the measurement for cyclictest to start and write its
# histogram, s (it allocates and writes one line per 1-us bin).
_STARTUP_ALLOWANCE_S = 30.0


class CyclictestError(RuntimeError):
    """cyclictest is missing, failed, or wrote a histogram this module cannot read."""


@dataclasses.dataclass(frozen=True)
class LatencyHistogram:
    """cyclictest's histogram of one thread: wake-up latencies in 1-us bins.

    ``counts[k]`` wake-ups were k us late (k < ``len(counts)``, cyclictest's ``-h``);
    ``overflows`` were later than the histogram reaches, all at most ``max_us``.
    """

    counts: np.ndarray      # (range,) wake-ups per 1-us bin
    overflows: int          # wake-ups beyond the last bin
    min_us: int             # us
    avg_us: float           # us (cyclictest rounds it to whole us in the file)
    max_us: int             # us, of every wake-up (overflows included)

    @property
    def total(self):
        """Every wake-up measured (binned and overflows)."""
        return int(self.counts.sum()) + int(self.overflows)


@dataclasses.dataclass(frozen=True)
class MeasurementPlan:
    """How cyclictest is run: what a paced run would have (see :func:`measurement_plan`)."""

    interval_us: int             # wake-up period, us
    duration_s: int              # s (cyclictest takes whole seconds)
    cpu: object                  # the CPU it is pinned to, or None (not pinned)
    priority: int                # SCHED_FIFO priority, 0: normal scheduling
    fifo_refused: str            # why SCHED_FIFO was asked for and not permitted, or ""
    mlockall: bool               # cyclictest -m (its memory locked)
    mlock_refused: str           # why mlockall is not used, or ""
    histogram_range_us: int      # -h: latencies binned up to this, us

    def arguments(self, histfile):
        """cyclictest's command line, writing the histogram to ``histfile``."""
        args = [CYCLICTEST, "-q", "-t", "1", "-i", str(self.interval_us),
                "-D", str(self.duration_s), "-h", str(self.histogram_range_us),
                f"--histfile={histfile}",
                # the paced run does not tune power management (cpu_dma_latency); nor
                # does the measurement of the host it runs on
                "--default-system"]
        if self.cpu is not None:
            args += ["-a", str(self.cpu)]
        if self.priority > 0:
            args += ["-p", str(self.priority), "--policy=fifo"]
        else:
            args += ["--policy=other"]
        if self.mlockall:
            args += ["-m"]
        return args


def cyclictest_path():
    """The cyclictest program on PATH.

    Raises
    ------
    CyclictestError
        It is not installed: names the package ``rt-tests`` and how to install it.
    """
    path = shutil.which(CYCLICTEST)
    if path is None:
        raise CyclictestError(
            f"{CYCLICTEST} is not installed (it measures the host's wake-up latency): "
            f"install the package {PACKAGE}: {INSTALL_HINT}")
    return path


def paced_harness_cpu():
    """The CPU a paced run's harness is pinned to: the first this process may use when it
    may use 2 or more (scripts/paced_hil_native.sh's rule), else None (not pinned)."""
    cpus = sorted(os.sched_getaffinity(0))
    return cpus[0] if len(cpus) >= 2 else None


def fifo_refusal(priority):
    """Why SCHED_FIFO at ``priority`` is not permitted to this process ("" when it is).

    Tried on the calling thread and given back at once (as
    :func:`wdpr_hil.runs.hil.realtime_scheduling` does for the loop).
    """
    try:
        former = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as err:
        return fifo_permission_hint(priority, err)
    os.sched_setscheduler(0, *former)
    return ""


def fifo_permission_hint(priority, err):
    """The line saying that SCHED_FIFO at ``priority`` was refused (``err``) and how to
    permit it."""
    limit = resource.getrlimit(resource.RLIMIT_RTPRIO)[0]
    return (f"SCHED_FIFO priority {priority} is not permitted ({err}; real-time priority "
            f"limit {limit}): run as root, give the user CAP_SYS_NICE, or raise the limit "
            f"(`ulimit -r {priority}`, RLIMIT_RTPRIO in /etc/security/limits.conf)")


def mlock_refusal():
    """Why cyclictest may not lock its memory (mlockall) here ("" when it may)."""
    if os.geteuid() == 0:
        return ""
    limit = resource.getrlimit(resource.RLIMIT_MEMLOCK)[0]
    if limit == resource.RLIM_INFINITY:
        return ""
    return (f"mlockall not used: locked-memory limit {limit} bytes (`ulimit -l unlimited` "
            "or CAP_IPC_LOCK permits it)")


def measurement_plan(period_s, duration_s, cpu, priority, histogram_range_us):
    """What cyclictest is run with: the paced run's period, CPU and scheduling.

    Parameters
    ----------
    period_s : float
        Control period, s (rounded to whole us, cyclictest's resolution).
    duration_s : float
        Measurement time, s (rounded up to whole seconds).
    cpu : int or None
        CPU to pin it to (None: not pinned).
    priority : int
        SCHED_FIFO priority; 0, or where it is not permitted, normal scheduling.
    histogram_range_us : int
        Latencies binned up to this, us.

    Returns
    -------
    MeasurementPlan

    Raises
    ------
    ValueError
        A period below 1 us, a duration not > 0, or a CPU this process may not use.
    """
    interval_us = int(round(period_s * 1e6))
    if interval_us < 1:
        raise ValueError(f"--period {period_s}: cyclictest needs at least 1 us")
    if not duration_s > 0:
        raise ValueError(f"--duration {duration_s}: must be > 0")
    if cpu is not None and cpu not in os.sched_getaffinity(0):
        raise ValueError(f"--cpu {cpu}: not one of the CPUs this process may use "
                         f"({sorted(os.sched_getaffinity(0))})")
    refused = fifo_refusal(priority) if priority > 0 else ""
    mlock = mlock_refusal()
    return MeasurementPlan(interval_us=interval_us, duration_s=int(math.ceil(duration_s)),
                           cpu=cpu, priority=0 if refused else int(priority),
                           fifo_refused=refused, mlockall=not mlock, mlock_refused=mlock,
                           histogram_range_us=int(histogram_range_us))


def run_cyclictest(plan, histfile=None):
    """Run cyclictest as ``plan`` says and read its histogram.

    Parameters
    ----------
    plan : MeasurementPlan
    histfile : str or os.PathLike, optional
        Where cyclictest writes its histogram (kept; default: a temporary file).

    Returns
    -------
    (LatencyHistogram, str)
        The histogram, and cyclictest's command line.

    Raises
    ------
    CyclictestError
        It is not installed (naming rt-tests), exits with an error (its output), or
        writes no histogram.
    """
    running = start_cyclictest(plan, histfile)
    return running.wait(), running.command


class RunningCyclictest:
    """A cyclictest started by :func:`start_cyclictest`, measuring beside the caller.

    :meth:`wait` lets it run its ``duration_s``; :meth:`stop` ends it early (SIGINT:
    cyclictest then writes the histogram of what it measured, as at its end).  Either
    returns the :class:`LatencyHistogram`.  ``started``/``ended``: wall times
    (``time.monotonic``, s) for the measurement's length.
    """

    def __init__(self, plan, histfile):
        self.plan = plan
        self._tmp = None
        if histfile is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="wdpr-cyclictest-")
            histfile = Path(self._tmp.name) / "histogram.txt"
        self.histfile = Path(histfile)
        self.histfile.unlink(missing_ok=True)   # an earlier run's is not this one's
        args = plan.arguments(self.histfile)
        self.command = " ".join(map(str, args))
        self.started = time.monotonic()
        self.ended = None
        self._proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True)

    @property
    def measured_s(self):
        """Wall time it measured, s (so far, while it runs)."""
        return (time.monotonic() if self.ended is None else self.ended) - self.started

    def stop(self):
        """End it now (SIGINT) and read what it measured."""
        if self._proc.poll() is None:
            self._proc.send_signal(signal.SIGINT)
        return self.wait()

    def wait(self):
        """Wait for its end (its ``duration_s``) and read its histogram."""
        try:
            out, err = self._proc.communicate(
                timeout=self.plan.duration_s + _STARTUP_ALLOWANCE_S)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.communicate()
            self._cleanup()
            raise CyclictestError(f"{self.command} did not end within "
                                  f"{self.plan.duration_s + _STARTUP_ALLOWANCE_S:g} s")
        self.ended = time.monotonic()
        try:
            if self._proc.returncode != 0:
                raise CyclictestError(f"{self.command} failed (exit {self._proc.returncode}): "
                                      f"{(err or out).strip()[-2000:]}")
            if not self.histfile.is_file():
                raise CyclictestError(f"{self.command} wrote no histogram to {self.histfile}")
            return parse_histogram(self.histfile.read_text(), source=self.histfile)
        finally:
            self._cleanup()

    def _cleanup(self):
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None


def start_cyclictest(plan, histfile=None):
    """Start cyclictest as ``plan`` says, in the background (:class:`RunningCyclictest`).

    Raises
    ------
    CyclictestError
        It is not installed (naming rt-tests).
    """
    cyclictest_path()
    return RunningCyclictest(plan, histfile)


def parse_histogram(text, source="cyclictest's histogram"):
    """Read the histogram cyclictest writes with ``-h N --histfile F`` (or to stdout), one
    thread (``-t 1``).

    Lines ``BIN COUNT`` (1-us bins from 0) and ``# Total:``, ``# Min Latencies:``,
    ``# Avg Latencies:``, ``# Max Latencies:``, ``# Histogram Overflows:``.

    Raises
    ------
    CyclictestError
        Naming ``source``: no bins, a malformed line, more than one thread, a missing
        summary line, or a total that is not the sum of the bins.
    """
    counts = {}
    summary = {}
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line:
            continue
        if line.startswith("#"):
            key, sep, value = line[1:].partition(":")
            if sep and value.split():
                summary[key.strip()] = value.split()
            continue
        fields = line.split()
        try:
            values = [int(f) for f in fields]
        except ValueError:
            values = []
        if len(values) != 2:
            raise CyclictestError(f"{source}, line {number}: expected 'BIN COUNT' of one "
                                  f"thread (cyclictest -t 1), got {line!r}")
        counts[values[0]] = values[1]
    needed = ("Total", "Min Latencies", "Avg Latencies", "Max Latencies",
              "Histogram Overflows")
    missing = [k for k in needed if k not in summary]
    if not counts or missing:
        raise CyclictestError(f"{source}: not a cyclictest histogram (no bins, or no "
                              f"'# {missing[0] if missing else 'Total'}:' line)")
    if any(len(summary[k]) != 1 for k in needed):
        raise CyclictestError(f"{source}: more than one thread; run cyclictest with -t 1")
    size = max(counts) + 1
    array = np.zeros(size, dtype=np.int64)
    for k, n in counts.items():
        array[k] = n
    total = int(summary["Total"][0])
    if total != int(array.sum()):
        raise CyclictestError(f"{source}: '# Total: {total}' is not the sum of the bins "
                              f"({int(array.sum())})")
    return LatencyHistogram(counts=array, overflows=int(summary["Histogram Overflows"][0]),
                            min_us=int(summary["Min Latencies"][0]),
                            avg_us=float(summary["Avg Latencies"][0]),
                            max_us=int(summary["Max Latencies"][0]))
