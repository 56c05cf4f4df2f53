"""What the harness's control loop allocates, measured with ``tracemalloc``
(``benchmarks/hil_loop_allocation.py``; a test runs it short).

The loop is the HIL run's own Diagram (:func:`wdpr_hil.runs.hil.build_hil_diagram`) on a
:class:`wdpr_hil.runs.hil.RestingLink` (the rig at rest at home): every system of the
loop, the controller, the CAN bridge and its pose estimate, the signal logger drained
every ``drain_every`` periods as a run drains it, but not the bus (python-can's frames
and the protocol's encoding, which the paced run's ``timing.hygiene`` covers by its
allocated-blocks count).  It is warmed up and its heap frozen as a run's, then run
``periods`` periods untraced (the first-time paths) and ``periods`` traced.
"""

from pydrake.systems.analysis import Simulator

from wdpr_hil.runs.hil import RestingLink, build_hil_diagram, warm_up
from wdpr_hil.runs.rt_hygiene import traced_allocations
from wdpr_hil.runs.simulation import freeze_heap
from drake_systems.simulation_diagram import home_tensions

# Periods between two drains of the signal logger (a run drains every 0.1 s: 100 periods
# at 1 ms).
DRAIN_EVERY_PERIODS = 100


def measure_loop_allocation(rig, gains, trajectory, periods, jacobian_table=None, top=10,
                            drain_every=DRAIN_EVERY_PERIODS):
    """What ``periods`` periods of the loop keep (net), by :func:`traced_allocations`.

    Returns
    -------
    dict
        :func:`wdpr_hil.runs.rt_hygiene.traced_allocations`'s figures.
    """
    link = RestingLink(rig.mu * home_tensions(rig, gains))
    diagram, _, logger = build_hil_diagram(rig, gains, trajectory, link, link.feedback,
                                           jacobian_table)
    warm_up(diagram, link, rig.period_s)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    simulator.Initialize()
    freeze_heap()

    def run_periods(n):
        done = 0
        while done < n:
            step = min(drain_every, n - done)
            simulator.AdvanceTo(context.get_time() + step * rig.period_s)
            logger.take_raw(context)
            done += step

    run_periods(periods)   # untraced: first-time paths, the logger's buffers grown
    return traced_allocations(run_periods, periods, top=top)
