"""Median time per call of the numba kernels of the plant and the nominal model.

Usage::

    python benchmarks/kernel_speed.py [--calls 50] [--batches 200] [--no-reference]

Each kernel is called once to compile (or load from the numba cache), then
timed in ``--batches`` batches of ``--calls`` back-to-back calls from Python;
the figure printed is the median over batches of the batch time divided by
``--calls``, in microseconds.  It includes the numba dispatcher's argument
unboxing (a few hundred ns for the long argument lists here), which is what
a Drake callback pays too.

"reference" is the original implementation, frozen in
``tests/test_kernel_equivalence.py`` and compiled here with numba (no cache,
so the first run of this script spends some seconds compiling it); "current"
is the code in ``wdpr_hil``.  The inputs are a pose and rate inside the
workspace and an elastic state built the way ``CablePlant`` builds it
(pretensioned wires, rotor angles and speeds perturbed), with the rig's
sub-step h = period / plant_substeps.  Timings on a shared machine are
noisy; compare figures from the same run.
"""

import argparse
import importlib.util
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from wdpr_hil.model import kinematics as K  # noqa: E402
from wdpr_hil.model import nominal_model as NM  # noqa: E402
from wdpr_hil.model import plant_dynamics as PD  # noqa: E402
from wdpr_hil.config.rig import load_rig  # noqa: E402


def load_reference():
    """The frozen original kernels of the equivalence test, numba-compiled."""
    os.environ["WDPR_REFERENCE_JIT"] = "1"
    path = ROOT / "tests" / "test_kernel_equivalence.py"
    spec = importlib.util.spec_from_file_location("kernel_reference_jit", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def median_us(f, args, calls, batches):
    """Median over batches of the time per call of f(*args), microseconds."""
    f(*args)  # compile / load from cache
    for _ in range(calls):
        f(*args)
    times = np.empty(batches)
    for b in range(batches):
        t0 = time.perf_counter()
        for _ in range(calls):
            f(*args)
        times[b] = (time.perf_counter() - t0) / calls
    return 1e6 * float(np.median(times))


def inputs(rig):
    """Arguments of each benchmarked kernel, as (name, attribute, args)."""
    rng = np.random.default_rng(1)
    X = rig.home_pose + np.concatenate([rng.uniform(-0.05, 0.05, 3),
                                        rng.uniform(-0.2, 0.2, 3)])
    Xd = np.concatenate([rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.5, 0.5, 3)])
    h = rig.period_s / rig.plant_substeps
    n_sub = 10
    # elastic state as CablePlant builds it, then perturbed
    s = np.zeros(PD.E_SIZE)
    s[PD.E_P:PD.E_P + 3] = X[:3]
    s[PD.E_Q:PD.E_Q + 4] = PD.rpy_to_quat(X[3:])
    s[PD.E_V:PD.E_V + 3] = Xd[:3]
    s[PD.E_W:PD.E_W + 3] = K.euler_rate_matrix(X[3:]) @ Xd[3:]
    s[PD.E_THD:PD.E_THD + 8] = rng.uniform(-2.0, 2.0, 8)
    L, _, _ = K.wire_geometry(rig.p_PA, rig.p_WB, X)
    T0 = rng.uniform(5.0, 20.0, 8)
    L_rest0 = L - T0 * (L + rig.wire_extra_length_m) / (rig.wire_EA_N + T0)
    tau = rig.mu * rng.uniform(5.0, 15.0, 8)
    slip = h * max(rig.coulomb_N_m, 1e-12) / rig.M0
    rigid_s = np.concatenate([X, Xd])
    model = (rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2, rig.M0, rig.C0, rig.mu)
    return [
        ("elastic_step (n_sub=10)", "elastic_step",
         (s, tau, n_sub, h, rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2,
          rig.gravity_W, np.zeros(6), rig.M0, rig.C0, rig.mu, rig.coulomb_N_m, L_rest0,
          rig.wire_EA_N, rig.wire_extra_length_m, rig.wire_damping_N_s_m)),
        ("rigid_step (n_sub=10)", "rigid_step",
         (rigid_s, tau, n_sub, h, rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2,
          rig.weight_wrench, np.zeros(6), rig.M0, rig.C0, rig.mu, rig.coulomb_N_m, slip)),
        ("model_matrices", "model_matrices", model + (X, Xd)),
        ("wire_jacobian_kernel", "wire_jacobian_kernel", (rig.p_PA, rig.p_WB, X)),
        ("wire_jacobian_dot_kernel", "wire_jacobian_dot_kernel",
         (rig.p_PA, rig.p_WB, X, Xd)),
    ]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--calls", type=int, default=50, help="calls per batch")
    parser.add_argument("--batches", type=int, default=200, help="timed batches")
    parser.add_argument("--no-reference", action="store_true",
                        help="time only the current kernels")
    opts = parser.parse_args()
    rig = load_rig(ROOT / "rigs" / "wind_tunnel_8w.yaml")
    current = {"elastic_step": PD.elastic_step, "rigid_step": PD.rigid_step,
               "model_matrices": NM.model_matrices,
               "wire_jacobian_kernel": K.wire_jacobian_kernel,
               "wire_jacobian_dot_kernel": K.wire_jacobian_dot_kernel}
    ref = None if opts.no_reference else load_reference()
    print(f"median time per call, us ({opts.batches} batches of {opts.calls} calls)")
    print(f"{'kernel':28s} {'reference':>10s} {'current':>10s} {'speed-up':>9s}")
    for label, name, args in inputs(rig):
        t_new = median_us(current[name], args, opts.calls, opts.batches)
        if ref is None:
            print(f"{label:28s} {'-':>10s} {t_new:10.2f}")
            continue
        t_ref = median_us(getattr(ref, name), args, opts.calls, opts.batches)
        print(f"{label:28s} {t_ref:10.2f} {t_new:10.2f} {t_ref / t_new:8.1f}x")


if __name__ == "__main__":
    main()
