"""Throughput of a robustness campaign against the single-run realtime factor
(issue 20 item 7: efficiency = throughput / (workers x single-run realtime factor)).

    python3 benchmarks/campaign_scaling.py [--samples 32] [--duration 10]
        [--trajectory alpha_sweep_pitch_pause] [--workers 1 2] [--repeats 1]
        [--single-runs 2]

Default: 32 runs x 10 s of alpha_sweep_pitch_pause on 1 and 2 workers, as the issue
measured.  Measured side by side, in one invocation:

(a) the single-run realtime factor (RTF) of the loop alone: ``run_simulation`` of a plant
    of the campaign (drawn plant k, k = 0, 1, ...) in this process, simulated s per wall s
    of ``RunResult.wall_time_s``, the simulator's ``AdvanceTo`` (not the Diagram's build,
    its warm-up, the pre-flight or the summary: the loop, as the issue means it).
    --single-runs runs before the first campaign and as many after each; the median of
    all of them;
(b) for each --workers count, ``wdpr-hil campaign`` as a subprocess (a local Dask cluster
    the command starts and stops): the throughput, total simulated s per wall s,
    - "runs": the cluster's start-up excluded: campaign.json's ``timing``, from the
      cluster up to the last record (the first imports on each worker included);
    - "command": everything included: the command's wall time (its imports, the nominal
      pre-flight, the cluster's start-up, the runs, the table and the page, the shut-down);
(c) efficiency = throughput / (workers x single-run RTF), both ways; with --repeats N,
    each campaign runs N times (worker counts in turn) and the throughput is the median.

The development machine's 2 cores are shared with other work: the load average (1 min)
is printed beside each measurement; a figure taken while other processes ran is low.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def load_average():
    """The 1-min load average, or NaN where the system gives none."""
    try:
        return os.getloadavg()[0]
    except OSError:
        return float("nan")


class SingleRuns:
    """The single-run loop RTF of drawn plants of the campaign, in this process."""

    def __init__(self, trajectory, duration_s):
        from wdpr_hil import defaults
        from wdpr_hil.config.acceptance import load_acceptance
        from wdpr_hil.config.campaign import load_campaign
        from wdpr_hil.config.desired_motion import load_desired_motion
        from wdpr_hil.config.gains import load_gains
        from wdpr_hil.config.rig import load_rig

        self.rig = load_rig(defaults.resolve_input("rig", defaults.DEFAULT_RIG))
        self.gains = load_gains(defaults.resolve_input("gains", defaults.DEFAULT_GAINS))
        self.trajectory = load_desired_motion(
            defaults.resolve_input("trajectory", trajectory), self.rig)
        self.acceptance = load_acceptance(
            defaults.resolve_input("acceptance", defaults.DEFAULT_ACCEPTANCE))
        self.campaign = load_campaign(
            defaults.resolve_input("campaign", defaults.DEFAULT_CAMPAIGN))
        self.duration_s = duration_s
        self.rtf, self.full_wall_s = [], []
        self._next = 0

    def measure(self, count):
        """Run ``count`` more plants; returns their loop RTFs."""
        from wdpr_hil.config.aero import aero_loading_for
        from wdpr_hil.config.campaign import draw_parameters, plant_for
        from wdpr_hil.runs.simulation import run_simulation

        out = []
        for _ in range(count):
            k, self._next = self._next, self._next + 1
            variation = plant_for(self.rig, draw_parameters(self.campaign, self.rig, k))
            aero = variation.aero_loading(aero_loading_for(self.rig, self.trajectory))
            start = time.perf_counter()
            result = run_simulation(
                self.rig, self.gains, self.trajectory, self.duration_s, self.acceptance,
                self.rig.wire_model, external_wrench=None if aero is not None
                else variation.external_wrench, aero=aero, progress=None,
                plant_rig=variation.plant_rig, period_jitter=variation.period_jitter)
            self.full_wall_s.append(time.perf_counter() - start)
            out.append(result.simulated_s / result.wall_time_s)
        self.rtf += out
        return out


def time_campaign(workers, samples, duration, trajectory, out):
    """Run the campaign; (command wall s, campaign.json's timing, records)."""
    command = [sys.executable, "-m", "wdpr_hil.cli.app", "campaign", "--trajectory", trajectory,
               "--samples", str(samples), "--duration", str(duration), "--workers",
               str(workers), "--out", str(out), "--quiet"]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    start = time.perf_counter()
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"campaign failed (exit {done.returncode}):\n{done.stderr}")
    runs = [json.loads(p.read_text()) for p in (out / "runs").glob("run_*.json")]
    assert len(runs) == samples, f"{len(runs)} of {samples} runs recorded"
    timing = json.loads((out / "campaign.json").read_text()).get("timing")
    return wall, timing, runs


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=32,
                        help="runs of each campaign (the issue's 32: each worker's first "
                             "run imports and loads its kernels, a few s)")
    parser.add_argument("--duration", type=float, default=10.0, help="simulated s per run")
    parser.add_argument("--trajectory", default="alpha_sweep_pitch_pause",
                        help="bundled name or path (a program or a sine trajectory)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=1,
                        help="campaigns of each worker count; the median throughput counts")
    parser.add_argument("--single-runs", type=int, default=2,
                        help="single runs before the first campaign and after each")
    args = parser.parse_args()
    single = SingleRuns(args.trajectory, args.duration)
    print(f"campaign of {args.samples} runs x {args.duration:g} s of {args.trajectory} "
          f"(rig {single.rig.name}, gains {single.gains.name}, {single.campaign.name}); "
          f"{os.cpu_count()} cores")
    single.measure(1)    # this process's first run: imports and kernels, not counted
    single.rtf.clear()
    single.full_wall_s.clear()
    load = load_average()
    rtf = single.measure(args.single_runs)
    print(f"  single run, loop alone: RTF {' '.join(f'{r:.2f}' for r in rtf)} "
          f"(load {load:.1f})")
    results = {n: [] for n in args.workers}
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(args.repeats):
            for n in args.workers:
                load = load_average()
                wall, timing, runs = time_campaign(n, args.samples, args.duration,
                                                   args.trajectory,
                                                   Path(tmp) / f"w{n}-{repeat}")
                after = load_average()
                rtf = single.measure(args.single_runs)
                simulated = sum(r["simulated_s"] for r in runs)
                results[n].append((simulated, wall, timing))
                member = statistics.median(r["wall_time_s"] for r in runs)
                loops = [r["loop_wall_time_s"] for r in runs if "loop_wall_time_s" in r]
                loop = f", its loop {statistics.median(loops):.2f} s" if loops else ""
                runs_text = (f"runs {timing['runs_wall_s']:6.1f} s (cluster start-up "
                             f"{timing['cluster_start_s']:.1f} s before)" if timing else
                             "runs: no timing in campaign.json")
                print(f"  {n} worker(s): {simulated:g} simulated s; {runs_text}; command "
                      f"{wall:6.1f} s; a run's record {member:.2f} s{loop} (medians); "
                      f"{sum(r['pass'] for r in runs)}/{len(runs)} pass (load {load:.1f} -> "
                      f"{after:.1f}); then single runs RTF "
                      f"{' '.join(f'{r:.2f}' for r in rtf)}", flush=True)
    single_rtf = statistics.median(single.rtf)
    print(f"  single-run RTF of the loop alone: median {single_rtf:.2f} of {len(single.rtf)} "
          f"runs (min {min(single.rtf):.2f}, max {max(single.rtf):.2f}); a whole "
          f"run_simulation (build, warm-up, loop) {statistics.median(single.full_wall_s):.2f} s")
    item7 = {}
    for n, repeats in results.items():
        ideal = n * single_rtf
        parts = []
        if all(timing for _, _, timing in repeats):
            throughput = statistics.median(simulated / timing["runs_wall_s"]
                                           for simulated, _, timing in repeats)
            item7[n] = throughput / ideal
            parts.append(f"start-up excluded {throughput:.2f} sim s/s, efficiency "
                         f"{throughput / ideal:.3f}")
        throughput = statistics.median(simulated / wall for simulated, wall, _ in repeats)
        parts.append(f"start-up included (the whole command) {throughput:.2f} sim s/s, "
                     f"efficiency {throughput / ideal:.3f}")
        what = f" (median of {len(repeats)})" if len(repeats) > 1 else ""
        print(f"  {n} worker(s){what}, ideal {ideal:.2f} sim s/s: " + "; ".join(parts))
    if item7:
        n = max(item7)
        print(f"issue 20 item 7: efficiency = throughput / (workers x single-run RTF) on {n} "
              f"worker(s), the cluster's start-up excluded: {item7[n]:.3f} (target 0.85)")


if __name__ == "__main__":
    main()
