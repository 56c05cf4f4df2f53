"""The host probe of a paced HIL run: cyclictest beside the loop, and before it for the
pre-flight.

Where it runs (:func:`probe_placement`):

- **beside the loop**, at the same time, on a CPU other than the loop's
  (``--host-probe-cpu``, else the last CPU this process may use other than the loop's),
  at one priority above the loop's (on a CPU of its own, the loop's in effect).  Measured
  at the same time, so on a shared machine both figures see the same load.
- **before and after the loop**, on the loop's CPU at its priority, where the process
  may use one CPU only, or where the other CPUs are taken (``--host-probe around``:
  ``scripts/paced_hil_native.sh`` on 2 CPUs, the second the emulator's; a probe beside
  the emulator on its CPU stopped every run tried at 1 ms, docs/hil.md).

Either way a probe of ``run_probe_before_s`` (the rules file; ``--host-probe-before``)
runs on the loop's CPU at the loop's priority before the bus is opened, as
``wdpr-hil check-host`` measures: its p99.99 is checked against the bus file's
watchdogs (:func:`preflight_warnings`).  Nothing waits for it: the rig is not connected
yet.

Where cyclictest is missing (rt-tests) or fails, the run goes on, and ``timing.host``
and stderr say that the host was not measured and why.
"""

import os
import sys

from wdpr_hil.runs.cyclictest import CyclictestError, measurement_plan, start_cyclictest
from wdpr_hil.runs.host_check import bus_watchdogs, check_host
from wdpr_hil.runs.loop_timing import host_figures, not_measured

OFF = "off"
AUTO = "auto"
AROUND_ONLY = "around"   # before and after the loop, whatever CPUs are free
MODES = (AUTO, AROUND_ONLY, OFF)
BESIDE = "beside the loop"
AROUND = "before and after the loop"
# Highest SCHED_FIFO priority (the probe beside the loop runs one above the loop's).
MAX_PRIORITY = 99
# Wall time the probe beside the loop is started for beyond the run's duration, s (it is
# stopped when the loop ends; cyclictest takes whole seconds).
_BESIDE_ALLOWANCE_S = 60.0


def loop_cpu(cpus):
    """The CPU the loop is pinned to: the first of ``cpus`` (the CPUs the process may use;
    `wdpr-hil check-host` measures on the same one), None where it may use none."""
    return min(cpus) if cpus else None


def probe_placement(cpus, loop, asked_cpu=None, around=False):
    """(where, CPU) of the probe while the loop runs.

    Parameters
    ----------
    cpus : set of int
        CPUs the process may use.
    loop : int or None
        The loop's CPU.
    asked_cpu : int, optional
        ``--host-probe-cpu``: beside the loop on it (ValueError when it is the loop's).
    around : bool
        Before and after the loop whatever CPUs are free (``--host-probe around``: the
        other CPUs are the emulator's).

    Returns
    -------
    (str, int or None)
        (:data:`BESIDE`, that CPU), or (:data:`AROUND`, the loop's CPU).
    """
    if around:
        return AROUND, loop
    if asked_cpu is not None:
        if asked_cpu == loop:
            raise ValueError(f"--host-probe-cpu {asked_cpu}: the loop's own CPU; the probe "
                             "beside the loop needs another one")
        return BESIDE, asked_cpu
    others = sorted(set(cpus) - {loop})
    return (BESIDE, others[-1]) if others else (AROUND, loop)


def _combined(first, second):
    """Two cyclictest histograms as one (before + after the loop)."""
    import dataclasses

    import numpy as np
    size = max(first.counts.size, second.counts.size)
    counts = np.zeros(size, dtype=np.int64)
    counts[:first.counts.size] += first.counts
    counts[:second.counts.size] += second.counts
    total = first.total + second.total
    return dataclasses.replace(
        first, counts=counts, overflows=first.overflows + second.overflows,
        min_us=min(first.min_us, second.min_us), max_us=max(first.max_us, second.max_us),
        avg_us=(first.avg_us * first.total + second.avg_us * second.total) / max(1, total))


def preflight_warnings(check, bus_checks=None):
    """The pre-flight's warnings: each watchdog of the bus file that the host's p99.99
    wake-up latency outlasts (a wake-up ``L`` late outlasts a watchdog ``W`` when
    ``L > W - P``, :mod:`wdpr_hil.runs.host_check`; so a watchdog shorter than the
    p99.99 is always warned of).

    Parameters
    ----------
    check : wdpr_hil.runs.host_check.HostCheck
        Of the probe before the loop, with the bus file's watchdogs.

    Returns
    -------
    list of str
    """
    p9999 = check.quantiles_us["p99.99"]
    out = []
    for w in check.watchdogs if bus_checks is None else bus_checks:
        if p9999 > w.threshold_us:
            out.append(
                f"the bus file's {w.name} ({w.field}) of {w.seconds * 1e3:g} ms is shorter "
                f"than this host's p99.99 wake-up latency ({p9999:g} us, measured just before "
                f"the loop over {check.measured_s:g} s) plus a period: it will fire; "
                f"`wdpr-hil check-host --period {check.period_s:g} --write-bus B OUT` "
                f"writes a bus file with a watchdog this host holds "
                f"({check.recommended_s * 1e3:g} ms by this measurement)")
    return out


class HostProbe:
    """The host probe of one paced run (module docstring).

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
        Its period and bus file (the watchdogs the pre-flight checks).
    rules : wdpr_hil.config.host_check.HostCheckConfig
    priority : int
        The loop's SCHED_FIFO priority (0: normal scheduling).
    before_s : float, optional
        Length of the probe before the loop (and after it, with no CPU beside), s
        (default: the rules' ``run_probe_before_s``).
    probe_cpu : int, optional
        The CPU beside the loop (default: :func:`probe_placement`'s).
    cpus : set of int, optional
        CPUs the process may use (default: its affinity now).
    stream : text stream
        Where the lines saying what was measured, and the warnings, go.
    """

    def __init__(self, rig, rules, priority, before_s=None, probe_cpu=None, cpus=None,
                 stream=sys.stderr, around=False):
        self.rig = rig
        self.rules = rules
        self.priority = int(priority)
        self.before_s = rules.run_probe_before_s if before_s is None else float(before_s)
        self.cpus = set(os.sched_getaffinity(0) if cpus is None else cpus)
        self.loop_cpu = loop_cpu(self.cpus)
        self.placement, self.cpu = probe_placement(self.cpus, self.loop_cpu, probe_cpu,
                                                   around)
        self.stream = stream
        self.unavailable = ""      # why the host is not measured ("" while it is)
        self.notes = []
        self.before = None         # (histogram, measured_s) of the probe before the loop
        self.preflight = {"measured": False}
        self._beside = None
        self._beside_plan = None
        self._beside_result = None   # (histogram, measured_s, priority) once stopped

    def _say(self, text):
        print(f"wdpr-hil: {text}", file=self.stream)

    def _fail(self, err):
        self.unavailable = f"host not measured: {err}"
        self._say(self.unavailable)

    def _plan(self, duration_s, cpu, priority):
        plan = measurement_plan(self.rig.period_s, duration_s, cpu, priority,
                                self.rules.histogram_range_us)
        for note in (plan.fifo_refused, plan.mlock_refused):
            if note and note not in self.notes:
                self.notes.append(note)
                self._say(f"host probe: {note}")
        return plan

    def _measure(self, duration_s, cpu, priority):
        """(histogram, measured_s, priority it ran at) of cyclictest for ``duration_s`` on
        ``cpu``."""
        plan = self._plan(duration_s, cpu, priority)
        running = start_cyclictest(plan)
        histogram = running.wait()
        return histogram, running.measured_s, plan.priority

    def run_before(self):
        """The probe before the loop, and the pre-flight's warnings of the bus file's
        watchdogs (stderr and :attr:`preflight`).  Call before the bus is opened."""
        if self.before_s <= 0:
            self.preflight = {"measured": False, "reason": "no probe before the loop "
                              "(--host-probe-before 0)"}
            return
        self._say(f"host probe: cyclictest {self.before_s:g} s on CPU {self.loop_cpu} at the "
                  f"loop's priority before the loop (the pre-flight of the watchdogs)")
        try:
            self.before = self._measure(self.before_s, self.loop_cpu, self.priority)
        except CyclictestError as err:
            self._fail(err)
            self.preflight = {"measured": False, "reason": self.unavailable}
            return
        histogram, measured_s, _ = self.before
        period_s = self.rig.period_s
        check = check_host(histogram, period_s, bus_watchdogs(self.rig.bus, period_s),
                           self.rules, measured_s=max(measured_s, histogram.total * period_s))
        warnings = preflight_warnings(check)
        for warning in warnings:
            self._say(f"WARNING: {warning}")
        self.preflight = {"measured": True, "cpu": self.loop_cpu, "measured_s": measured_s,
                          "wakeups": histogram.total,
                          "p99.99_us": check.quantiles_us["p99.99"],
                          "max_us": check.max_us,
                          "watchdogs": [w.as_dict() for w in check.watchdogs],
                          "recommended_watchdog_s": check.recommended_s,
                          "warnings": warnings}

    def start_beside(self, duration_s):
        """Start the probe beside the loop (where it runs beside it), for at most
        ``duration_s`` s plus an allowance; :meth:`finish` stops it."""
        if self.placement != BESIDE or self.unavailable:
            return
        priority = min(MAX_PRIORITY, self.priority + 1) if self.priority > 0 else 0
        try:
            self._beside_plan = self._plan(duration_s + _BESIDE_ALLOWANCE_S, self.cpu,
                                           priority)
            self._beside = start_cyclictest(self._beside_plan)
        except (CyclictestError, ValueError, OSError) as err:
            self._fail(err)

    def stop_beside(self):
        """Stop the probe beside the loop (call when the loop ends; nothing else runs
        then)."""
        if self._beside is None:
            return
        running, self._beside = self._beside, None
        try:
            self._beside_result = (running.stop(), running.measured_s,
                                   self._beside_plan.priority)
        except CyclictestError as err:
            self._fail(err)

    def finish(self):
        """``timing.host``: the probe beside the loop (stopped if it still runs), or the
        one before and the one after the loop (run now: call it once the bus is closed)."""
        self.stop_beside()
        try:
            if self._beside_result is not None:
                histogram, measured_s, priority = self._beside_result
                cpu = self.cpu
            elif self.unavailable:
                return {**not_measured(self.unavailable), "placement": self.placement}
            elif self.before is None or self.placement == BESIDE:
                return {**not_measured("no probe before the loop (--host-probe-before 0) "
                                       "and no CPU to probe on beside it"),
                        "placement": self.placement}
            else:
                self._say(f"host probe: cyclictest {self.before_s:g} s on CPU "
                          f"{self.loop_cpu} after the loop (no other CPU to probe on beside "
                          "it)")
                after = self._measure(self.before_s, self.loop_cpu, self.priority)
                histogram = _combined(self.before[0], after[0])
                measured_s = self.before[1] + after[1]
                cpu, priority = self.loop_cpu, after[2]
        except CyclictestError as err:
            self._fail(err)
            return {**not_measured(self.unavailable), "placement": self.placement}
        figures = host_figures(histogram, self.rig.period_s, measured_s)
        scheduling = f"SCHED_FIFO {priority}" if priority else "SCHED_OTHER"
        return {**figures, "placement": self.placement, "cpu": cpu, "loop_cpu": self.loop_cpu,
                "scheduling": scheduling, "notes": list(self.notes)}
