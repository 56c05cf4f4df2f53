"""Design of the disturbance observer's matrix P: eq. (34)-(38) plus sampling.

Units
-----
Pose X: m and rad.  A(X) (``nominal_model``) maps the pose acceleration to
mu times a wrench: N m s^2 per pose unit (pose unit: m or rad).  A_dot, P and
the LMI bound eta: N m s per pose unit.  K = P A^-1: 1/s (rad/s).  Pi:
1 / (N m s per pose unit).  The control period h: s.

The paper's condition (Section 3)
---------------------------------
With V0 = D~^T P^-T A P^-1 D~ (eq. 30) and D~_dot = -P A^-1 D~ (eq. 29, D
assumed constant), V0_dot < 0 needs eq. (34); with Z = P symmetric and
``A_dot <= eta I`` it becomes eq. (38)

    Z^T + Z - Z^T Pi Z - eta I >= 0,

and by a Schur complement (Pi > 0) the LMI

    [[Z + Z^T - eta I, Z^T], [Z, Pi^-1]] >= 0.

Only the symmetric part of A_dot enters a quadratic form, so the bound eta is
measured as max_t ||sym(A_dot)||_2 (:func:`measure_eta`); the full norm is
reported too.  Two remarks on the paper's argument, which assumes A symmetric:

* In the consistent-sign model A = A_tw(X) G(X) with A_tw the symmetric
  twist-space inertia and G = blkdiag(I, H) the (non-symmetric) Euler-rate
  matrix; A is not symmetric, and sym(A) is not even positive definite
  everywhere: along ``six_dof_sine`` (pi/6 on every angle at once) its
  smallest eigenvalue goes negative, so s1^T A s1 (eq. 46) and eq. (30) are
  not Lyapunov functions there.  A's eigenvalues keep positive real parts.
* For a constant symmetric P = Z > 0 the weight Z^-1 gives a simpler
  certificate: V = D~^T Z^-1 D~ has V_dot = -2 D~^T sym(A^-1) D~, negative
  whenever sym(A) > 0, with no bound on A_dot at all; the guaranteed decay
  rate is 2 lambda_min(Z) min_t lambda_min(sym A^-1), which is why maximising
  lambda_min(Z) below is the "fastest uniform convergence" objective.
  Eq. (38) is kept as the paper's design condition.

The sampling constraint (derived here; DESIGN.md "Sampling")
------------------------------------------------------------
The sampled observer (``control_law``) has the error maps, per sample,

    forward Euler   D~_{k+1} = (I - h K_k) D~_k,
    backward Euler  D~_{k+1} = (I + h K_k)^-1 D~_k,      K_k = Z A_k^-1.

Table 2's P = 7.3361 I satisfies eq. (38), but with lambda_min(A) ~ 1e-4 its
K has eigenvalues ~ 7e4 rad/s: h K ~ 70 at 1 kHz, forward Euler diverges, and
backward Euler, although stable, gives an observer far faster than the
lightly damped drive/wire mode near 210 rad/s that its rigid model ignores.
Two requirements follow: (i) the error map must be a contraction, in a norm
that does not change with X (A varies along the trajectory, so a per-sample
spectral radius below 1 is not enough); (ii) the observer bandwidth, the
spectral radius of K, must stay below ``bandwidth_max`` (well below 210 rad/s).

Constraint "inertia" (default when sym(A) > 0 along the trajectory):

    Z <= w sym(A(X_d(t)))     for every sampled t,   w = bandwidth_max.

Why it works.  (a) Bandwidth: if K v = lambda v, put u = A^-1 v; then
Z u = lambda A u, so lambda = u^H Z u / (u^H sym(A) u + i u^H skew(A) u),
Re lambda > 0 and |lambda| <= u^H Z u / u^H sym(A) u <= w.  (b) Contraction in
the fixed norm |e|_Z = sqrt(e^T Z^-1 e): for forward Euler, with u = A^-1 e,
|e|_Z^2 - |(I - hK) e|_Z^2 = h u^T (2 sym(A) - h Z) u, positive for every X
iff Z < (2/h) sym(A), which the constraint implies whenever w h < 2; for
backward Euler |e|_Z^2 - |(I + hK)^-1 e|_Z^2 > 0 whenever sym(A) > 0, for any
h.  So one constant norm certifies both discretisations for every X on the
trajectory.  It is a matrix inequality, not lambda_min(sym A) I: it lets Z be
large along the heavy translational directions and small along the light
rotational ones (A's eigenvalues span ~1e-4 to 5e-2), i.e. the same
bandwidth in every direction instead of the slowest one everywhere.

Constraint "norm" (the fallback when sym(A) is indefinite somewhere):

    ||Z||_2 <= w / max_t ||A^-1(X_d(t))||_2,

which gives ||K||_2 <= ||Z|| ||A^-1|| <= w, hence spectral radius <= w, but no
fixed-norm contraction certificate (the result says so:
``contraction_certificate`` False); the spectral radii of the two error maps
are still reported sample by sample.

Objective: maximise t subject to Z >= t I (smallest eigenvalue of Z).  With
the "inertia" constraint that optimum is set by the lightest (roll) direction
and leaves Z undetermined in the others, so a second stage keeps t within a
relative ``STAGE2_T_TOL`` (1e-3) of its optimum and maximises
``secondary_objective``: "rate_sum" (default), sum_i Z_ii / sym(A)_ii at the
first sample, about the sum of the per-axis observer rates (rad/s), a linear
SDP that Clarabel solves accurately; or "log_det" (log det Z, unit-independent,
but Clarabel often ends it "optimal_inaccurate"); or None (stage 1 only).
Either pushes every direction up to the bandwidth limit.

The constraint is imposed by cutting planes: on 40 samples of the trajectory
first, then on every sample where the solution violates it, until none does.

The gain set's Y matrix of eq. (50) is checked by :func:`check_Y`.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
from ruamel.yaml.comments import CommentedSeq

from wdpr_hil.config.gains import load_gains
from wdpr_hil.model.nominal_model import model_matrices
from wdpr_hil.config.rig import load_rig
from wdpr_hil.config.desired_motion import load_desired_motion
from wdpr_hil.files import atomic_writer
from wdpr_hil.yaml_round_trip import round_trip_yaml

SAMPLING_CONSTRAINTS = ("auto", "inertia", "norm")
# Relative loss of lambda_min(P) the second design stage may trade for its objective.
STAGE2_T_TOL = 1e-3
# Samples that carry the bandwidth constraint at first (and most added per round).
N_INITIAL_SAMPLES = 40


# --------------------------------------------------------------------------
# sampling the model along the trajectory
# --------------------------------------------------------------------------

def _sym(M):
    return 0.5 * (M + np.swapaxes(M, -1, -2))


def trajectory_model_samples(rig, trajectory, duration_s=None, dt=0.01):
    """A, A_dot and B along the desired trajectory.

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
    trajectory : wdpr_hil.config.trajectory.Trajectory
    duration_s : float, optional
        Span [0, duration_s], s; default ``trajectory.duration_s``.
    dt : float
        Sample spacing, s; also the central-difference step of A_dot.

    Returns
    -------
    dict with ``t`` (n,) s, ``X`` and ``X_dot`` (n, 6) m, rad, m/s, rad/s,
    ``A`` (n, 6, 6) N m s^2 per pose unit, ``A_dot`` (n, 6, 6) N m s per
    pose unit (central differences of A(X_d(t)) in time, second-order
    one-sided at the two ends), ``B`` (n, 6, 6) N m s per pose unit,
    evaluated at (X_d, X_d_dot).
    """
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt}")
    T = float(trajectory.duration_s if duration_s is None else duration_s)
    if not T > 0:
        raise ValueError(f"duration_s must be > 0, got {T}")
    n = max(int(round(T / dt)), 2) + 1
    t = np.arange(n) * dt
    X, Xd, _ = trajectory.sample(t)
    A = np.empty((n, 6, 6))
    B = np.empty((n, 6, 6))
    for k in range(n):
        A[k], B[k], _, _ = model_matrices(
            rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2, rig.M0, rig.C0,
            rig.mu, np.ascontiguousarray(X[k]), np.ascontiguousarray(Xd[k]))
    A_dot = np.gradient(A, dt, axis=0, edge_order=2)
    return {"t": t, "X": X, "X_dot": Xd, "A": A, "A_dot": A_dot, "B": B}


def measure_eta(rig, trajectory, duration_s=None, dt=0.01) -> dict:
    """Bound eta of eq. (38) measured along the desired trajectory.

    Parameters
    ----------
    rig, trajectory : the rig and the desired trajectory (X_d, X_d_dot)
    duration_s : float, optional, s (default ``trajectory.duration_s``)
    dt : float, s: sample spacing and central-difference step

    Returns
    -------
    dict
        ``eta``: max_t ||sym(A_dot)||_2, N m s (what eq. 38 needs: only the
        symmetric part enters the quadratic form); ``eta_full_norm``:
        max_t ||A_dot||_2, N m s; ``t_at_max``: time of ``eta``, s;
        ``A_min_eig_sym``: min_t lambda_min(sym A), N m s^2 (negative means A's
        quadratic form is indefinite somewhere); ``A_inv_norm_max``:
        max_t ||A^-1||_2, 1 / (N m s^2).
    """
    s = trajectory_model_samples(rig, trajectory, duration_s, dt)
    return _eta_from_samples(s)


def _eta_from_samples(s):
    Ad, A = s["A_dot"], s["A"]
    sym_norm = np.array([np.linalg.norm(_sym(M), 2) for M in Ad])
    full_norm = np.array([np.linalg.norm(M, 2) for M in Ad])
    lam_min = np.array([np.linalg.eigvalsh(_sym(M))[0] for M in A])
    inv_norm = np.array([1.0 / np.linalg.svd(M, compute_uv=False)[-1] for M in A])
    k = int(np.argmax(sym_norm))
    return {"eta": float(sym_norm[k]), "eta_full_norm": float(full_norm.max()),
            "t_at_max": float(s["t"][k]), "A_min_eig_sym": float(lam_min.min()),
            "A_inv_norm_max": float(inv_norm.max())}


# --------------------------------------------------------------------------
# eq. (38)
# --------------------------------------------------------------------------

def lmi_matrix(P, Pi, eta):
    """Z^T + Z - Z^T Pi Z - eta I with Z = P (6x6, N m s per pose unit)."""
    Z = np.asarray(P, dtype=float)
    Pi_m = np.diag(np.asarray(Pi, dtype=float)) if np.ndim(Pi) == 1 else np.asarray(Pi)
    M = Z.T + Z - Z.T @ Pi_m @ Z - float(eta) * np.eye(Z.shape[0])
    return _sym(M)


def check_lmi(P, Pi, eta) -> dict:
    """Does P satisfy eq. (38)?  Decided by the smallest eigenvalue.

    Parameters
    ----------
    P : (6, 6) observer matrix, N m s per pose unit
    Pi : (6,) diagonal of Pi (or a (6, 6) matrix)
    eta : float, bound on A_dot, N m s

    Returns
    -------
    dict ``satisfied`` (min eigenvalue >= 0) and ``min_eigenvalue`` of
    Z^T + Z - Z^T Pi Z - eta I.
    """
    lam = float(np.linalg.eigvalsh(lmi_matrix(P, Pi, eta))[0])
    return {"satisfied": bool(lam >= 0.0), "min_eigenvalue": lam}


# --------------------------------------------------------------------------
# sampled error maps
# --------------------------------------------------------------------------

def _spectral_radius(M):
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def sampled_observer_radii(A_samples, P, period_s) -> dict:
    """Bandwidth and per-sample spectral radii of the sampled error maps.

    Parameters
    ----------
    A_samples : (n, 6, 6) A along the trajectory, N m s^2 per pose unit
    P : (6, 6) observer matrix, N m s per pose unit
    period_s : float, control period h, s

    Returns
    -------
    dict ``bandwidth_rad_s`` = max rho(P A^-1) (rad/s),
    ``forward_euler_spectral_radius`` = max rho(I - h P A^-1),
    ``backward_euler_spectral_radius`` = max rho((I + h P A^-1)^-1),
    ``min_real_eig_K`` = min Re lambda(P A^-1) (rad/s; negative: unstable
    even in continuous time).
    """
    P = np.asarray(P, dtype=float)
    h = float(period_s)
    I6 = np.eye(6)
    bw = fe = be = 0.0
    min_re = math.inf
    for A in A_samples:
        K = P @ np.linalg.inv(A)
        lam = np.linalg.eigvals(K)
        bw = max(bw, float(np.max(np.abs(lam))))
        min_re = min(min_re, float(np.min(lam.real)))
        # eigenvalues of I - hK are 1 - h lambda, of (I + hK)^-1 are 1/(1 + h lambda)
        fe = max(fe, float(np.max(np.abs(1.0 - h * lam))))
        be = max(be, _spectral_radius(np.linalg.inv(I6 + h * K)))
    return {"bandwidth_rad_s": bw, "forward_euler_spectral_radius": fe,
            "backward_euler_spectral_radius": be, "min_real_eig_K": min_re}


# --------------------------------------------------------------------------
# the design
# --------------------------------------------------------------------------

def _solve(problem):
    """Solve with Clarabel, fall back to SCS (never MOSEK: no licence here)."""
    errors = []
    import cvxpy as cp  # here, not at import: cvxpy takes seconds to import
    for solver in (cp.CLARABEL, cp.SCS):
        try:
            with warnings.catch_warnings():
                # "Solution may be inaccurate": the status says so, and callers
                # report it
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=solver)
        except BaseException as exc:  # noqa: BLE001 - includes a Rust panic of the solver
            if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                raise
            errors.append(f"{solver}: {type(exc).__name__}: {exc}")
            continue
        if problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE, cp.INFEASIBLE,
                              cp.INFEASIBLE_INACCURATE, cp.UNBOUNDED):
            return problem.status, solver
        errors.append(f"{solver}: status {problem.status}")
    return "solver_error: " + "; ".join(errors), None


def design_observer_P(rig, trajectory, Pi, eta, period_s, bandwidth_max_rad_s, *,
                      duration_s=None, dt=0.01, constraint="auto", margin=1e-3,
                      secondary_objective="rate_sum") -> dict:
    """Observer matrix P from eq. (38) plus the sampling constraint.

    Parameters
    ----------
    rig, trajectory : rig and desired trajectory along which A is sampled
    Pi : (6,) diagonal of Pi (eq. 34)
    eta : float, bound on ||sym(A_dot)||, N m s (e.g. :func:`measure_eta`)
    period_s : float, control period h, s (for the reported error maps)
    bandwidth_max_rad_s : float, the largest allowed spectral radius of
        K = P A^-1, rad/s (keep it well below the ~210 rad/s drive/wire mode)
    duration_s, dt : span and spacing of the samples of A, s
    constraint : "auto" | "inertia" | "norm"
        The sampling constraint (module docstring).  "auto" picks "inertia"
        when sym(A) > 0 on every sample, else "norm".
    margin : float
        The constraint is imposed at (1 - margin) bandwidth_max, so that it
        still holds between the samples.
    secondary_objective : "rate_sum", "log_det" or None
        Second stage that fixes the undetermined directions (module docstring).

    Returns
    -------
    dict
        ``P`` (6, 6) ndarray or None when infeasible; ``status`` (cvxpy status,
        "optimal" on success; "infeasible" e.g. when eta is too big for the
        bandwidth bound); ``constraint``; ``contraction_certificate`` (the
        fixed-norm contraction argument applies); ``lambda_min_P``;
        ``min_eigenvalue_of_lmi`` (numpy, as :func:`check_lmi`);
        ``bandwidth_rad_s``, ``forward_euler_spectral_radius``,
        ``backward_euler_spectral_radius``, ``min_real_eig_K`` (see
        :func:`sampled_observer_radii`); ``eta``, ``bandwidth_max_rad_s``,
        ``period_s``, ``solver``, ``constraint_samples`` (samples carrying the
        "inertia" constraint), ``secondary_status``; when infeasible,
        ``bandwidth_needed_rad_s_at_least`` (a necessary bound, from
        lambda_min(P) >= eta / 2).
    """
    if constraint not in SAMPLING_CONSTRAINTS:
        raise ValueError(f"constraint must be one of {SAMPLING_CONSTRAINTS}")
    w = float(bandwidth_max_rad_s)
    if not w > 0:
        raise ValueError(f"bandwidth_max_rad_s must be > 0, got {w}")
    Pi = np.asarray(Pi, dtype=float).reshape(6)
    if np.any(Pi <= 0):
        raise ValueError("Pi must be positive")
    eta = float(eta)
    s = trajectory_model_samples(rig, trajectory, duration_s, dt)
    A = s["A"]
    S = _sym(A)
    lam_min_S = np.array([np.linalg.eigvalsh(M)[0] for M in S])
    inv_norm = np.array([1.0 / np.linalg.svd(M, compute_uv=False)[-1] for M in A])
    if constraint == "auto":
        constraint = "inertia" if lam_min_S.min() > 0 else "norm"
    result = {"P": None, "status": None, "constraint": constraint,
              "contraction_certificate": bool(constraint == "inertia"
                                              and lam_min_S.min() > 0
                                              and w * period_s < 2.0),
              "eta": eta, "bandwidth_max_rad_s": w, "period_s": float(period_s),
              "A_min_eig_sym": float(lam_min_S.min()),
              "A_inv_norm_max": float(inv_norm.max()), "solver": None}
    if constraint == "inertia" and lam_min_S.min() <= 0:
        result["status"] = ("infeasible: sym(A) is not positive definite along the "
                            "trajectory (min eigenvalue %.3g); use constraint='norm'"
                            % lam_min_S.min())
        return result

    # Scale Z = D Zs D with D = diag(sqrt(diag sym A(0))) so the variables are O(1)
    # (A's diagonal spans ~1e-4 .. 5e-2); every constraint is a congruence of the
    # unscaled one, so feasibility and the optimum are unchanged.
    d = np.sqrt(np.diag(S[0]))
    D = np.diag(d)
    import cvxpy as cp  # here, not at import: cvxpy takes seconds to import
    Zs = cp.Variable((6, 6), symmetric=True)
    t = cp.Variable()
    Dinv = np.diag(1.0 / d)
    # eq. (38), Schur form [[2Z - eta I, Z], [Z, Pi^-1]] >= 0 (Z symmetric), in
    # congruence with blkdiag(D^-1, I)
    lmi = cp.bmat([[2 * Zs - eta * Dinv @ Dinv, Zs @ D],
                   [D @ Zs, np.diag(1.0 / Pi)]])
    cons = [0.5 * (lmi + lmi.T) >> 0]
    # Z >= t I  <=>  Zs >= t D^-2
    cons.append(Zs - t * (Dinv @ Dinv) >> 0)
    wm = w * (1.0 - margin)
    Ms_all = np.array([0.5 * (Dinv @ M @ Dinv + (Dinv @ M @ Dinv).T) for M in S])
    t_scale = float(np.min(d) ** 2)  # keep the objective O(1)
    if secondary_objective not in ("rate_sum", "log_det", None):
        raise ValueError("secondary_objective must be 'rate_sum', 'log_det' or None")

    def solve_on(active):
        """Both stages with the bandwidth constraint on the samples ``active``."""
        cons_k = list(cons)
        if constraint == "inertia":
            cons_k += [wm * Ms_all[k] - Zs >> 0 for k in active]
        else:
            c = wm / inv_norm.max()
            cons_k.append(c * (Dinv @ Dinv) - Zs >> 0)
        prob = cp.Problem(cp.Maximize(t / t_scale), cons_k)
        status, solver = _solve(prob)
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            return status, solver, None, None
        t_opt = float(t.value)
        Zs_opt = np.array(Zs.value)
        status2 = None
        if secondary_objective is not None:
            obj2 = cp.log_det(Zs) if secondary_objective == "log_det" else cp.trace(Zs)
            prob2 = cp.Problem(cp.Maximize(obj2),
                               cons_k + [t >= t_opt - STAGE2_T_TOL * abs(t_opt)])
            status2, solver2 = _solve(prob2)
            if status2 in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
                status, solver = status2, solver2
                Zs_opt = np.array(Zs.value)
            # else: keep the stage-1 solution (secondary_status says why)
        return status, solver, Zs_opt, status2

    # Cutting planes: the bandwidth constraint on a few samples first, then on
    # every sample where the solution violates it, until none does.
    n = len(S)
    if constraint == "inertia":
        lam_s = np.array([np.linalg.eigvalsh(M)[0] for M in Ms_all])
        active = set(np.linspace(0, n - 1, min(n, N_INITIAL_SAMPLES)).astype(int).tolist())
        active.add(int(np.argmin(lam_s)))
    else:
        active = set()
    converged = True
    for _ in range(20):
        status, solver, Zs_opt, status2 = solve_on(sorted(active))
        if Zs_opt is None or constraint != "inertia":
            break
        viol = np.array([np.linalg.eigvalsh(wm * M - Zs_opt)[0] for M in Ms_all])
        bad = [k for k in np.argsort(viol) if viol[k] < -1e-7 and k not in active]
        if not bad:
            break
        active.update(int(k) for k in bad[:N_INITIAL_SAMPLES])
    else:
        converged = False
    result["solver"] = solver
    result["constraint_samples"] = len(active) if constraint == "inertia" else 0
    result["cutting_planes_converged"] = converged
    if status2 is not None:
        result["secondary_status"] = status2
    if Zs_opt is None:
        result["status"] = status
        # Necessary condition: eq. (38) implies 2 Z >= eta I + Z Pi Z >= eta I, so
        # lambda_min(Z) >= eta / 2, which the bandwidth bound must leave room for.
        denom = lam_min_S.min() if constraint == "inertia" else 1.0 / inv_norm.max()
        if denom > 0:
            result["bandwidth_needed_rad_s_at_least"] = float(eta / (2.0 * denom))
        return result
    P = D @ Zs_opt @ D
    P = 0.5 * (P + P.T)
    P[np.abs(P) < 1e-12 * np.abs(P).max()] = 0.0  # solver round-off on decoupled axes
    result.update({"P": P, "status": status, "solver": solver,
                   "lambda_min_P": float(np.linalg.eigvalsh(P)[0]),
                   "min_eigenvalue_of_lmi": check_lmi(P, Pi, eta)["min_eigenvalue"]})
    result.update(sampled_observer_radii(A, P, period_s))
    return result


# --------------------------------------------------------------------------
# Y of eq. (50)
# --------------------------------------------------------------------------

def y_matrix(S, Gamma, kappa):
    """Y of eq. (50) as printed, for S = B - A_dot/2 + K_P (6x6).

    Y = [[Gamma + kappa^T S kappa, S kappa - I/2], [S kappa - I/2, S]].
    """
    G, k = np.diag(Gamma), np.diag(kappa)
    I6 = np.eye(6)
    off = S @ k - 0.5 * I6
    return np.block([[G + k.T @ S @ k, off], [off, S]])


def y_matrix_quadratic_form(S, Gamma, kappa):
    """The matrix of the quadratic form eq. (51) actually expands to.

    z1^T Gamma z1 - z1^T z2 + s1^T S s1 with s1 = kappa z1 + z2 gives the
    upper-right block kappa^T S - I/2 (the printed Y has S kappa - I/2); the
    symmetric parts agree when kappa is a multiple of I.
    """
    G, k = np.diag(Gamma), np.diag(kappa)
    I6 = np.eye(6)
    return np.block([[G + k.T @ S @ k, k.T @ S - 0.5 * I6], [S @ k - 0.5 * I6, S]])


def check_Y(rig, gains, trajectory, duration_s=None, dt=0.01) -> dict:
    """Positive definiteness of Y (eq. 50) along the desired trajectory.

    S = B(X_d, X_d_dot) - A_dot / 2 + K_P (N m s per pose unit), A_dot by
    central differences (step dt).  S is not symmetric, so the test is the
    smallest eigenvalue of sym(Y) = (Y + Y^T) / 2.

    Returns
    -------
    dict ``positive_definite`` (min eigenvalue > 0), ``min_eigenvalue``,
    ``t_at_min`` (s), and ``min_eigenvalue_quadratic_form`` (same with
    :func:`y_matrix_quadratic_form`).
    """
    s = trajectory_model_samples(rig, trajectory, duration_s, dt)
    KP = np.diag(gains.K_P)
    lam = np.empty(len(s["t"]))
    lam_q = np.empty(len(s["t"]))
    for k in range(len(s["t"])):
        S = s["B"][k] - 0.5 * s["A_dot"][k] + KP
        lam[k] = np.linalg.eigvalsh(_sym(y_matrix(S, gains.Gamma, gains.kappa)))[0]
        lam_q[k] = np.linalg.eigvalsh(
            _sym(y_matrix_quadratic_form(S, gains.Gamma, gains.kappa)))[0]
    k = int(np.argmin(lam))
    return {"positive_definite": bool(lam[k] > 0), "min_eigenvalue": float(lam[k]),
            "t_at_min": float(s["t"][k]),
            "min_eigenvalue_quadratic_form": float(lam_q.min())}


# --------------------------------------------------------------------------
# writing the gain file
# --------------------------------------------------------------------------

def _put_rows(node, rows):
    """Put the rows (lists of float) into the YAML sequence ``node`` in place.

    Existing rows of the right length keep their objects (so their style and the
    comments ruamel attached to them stay); missing or misshapen rows are made anew in
    flow style (``[a, b, ...]``), extra rows are dropped.
    """
    del node[len(rows):]
    for i, values in enumerate(rows):
        if i < len(node) and isinstance(node[i], list) and len(node[i]) == len(values):
            for j, value in enumerate(values):
                node[i][j] = value
            continue
        row = CommentedSeq(values)
        row.fa.set_flow_style()
        if i < len(node):
            node[i] = row
        else:
            node.append(row)


def write_P_into_gains(gains_path, P, eta, out_path):
    """Write a copy of a gain YAML with a new P and eta, all else untouched.

    The file goes through a comment-preserving YAML round trip (``ruamel.yaml``): the
    entries of ``P`` (block rows ``- [...]`` or an inline ``P: [[...]]``) and the value
    of ``eta`` are replaced in place, so every other line, every comment (one after
    the eta value included; ruamel keeps its column) and the key order stay as they
    were (a boolean written ``True`` comes out ``true``).  Numbers are written as ``repr(float)`` (ruamel's float representer), the
    shortest text that reads back to the same double, so the reloaded P and eta equal
    the given ones exactly; that is checked (with
    :func:`wdpr_hil.config.gains.load_gains`) before the file replaces ``out_path``
    (which may equal ``gains_path``) through :func:`wdpr_hil.files.atomic_writer`.

    Parameters
    ----------
    gains_path : str or os.PathLike
        The gain file to start from.
    P : array_like, shape (6, 6)
        Observer matrix, N m s per pose unit.
    eta : float
        Bound on ||A_dot||, N m s.
    out_path : str or os.PathLike
        Where to write.

    Returns
    -------
    wdpr_hil.config.gains.Gains
        The reloaded gain set.

    Raises
    ------
    ValueError
        ``P`` is not a finite 6x6 matrix, or the file has no top-level ``P`` or ``eta``.
    RuntimeError
        The written file does not read back to ``P`` and ``eta`` (``out_path`` is
        left as it was).
    """
    P = np.asarray(P, dtype=float)
    if P.shape != (6, 6) or not np.all(np.isfinite(P)):
        raise ValueError(f"P must be a finite 6x6 matrix, got shape {P.shape}")
    eta = float(eta)
    text = Path(gains_path).read_text()
    yaml = round_trip_yaml(text)
    data = yaml.load(text)
    missing = [k for k in ("P", "eta") if not isinstance(data, dict) or k not in data]
    if missing:
        raise ValueError(f"{gains_path}: no top-level {missing[0]} field to replace")
    if not isinstance(data["P"], list):
        data["P"] = CommentedSeq()
    _put_rows(data["P"], P.tolist())
    data["eta"] = eta
    out_path = Path(out_path)
    with atomic_writer(out_path, "w") as f:
        yaml.dump(data, f)
        f.flush()
        g = load_gains(f.name)
        if not (np.array_equal(g.P, P) and g.eta == eta):
            raise RuntimeError(f"{out_path}: reloaded P/eta differ from the ones written")
    return load_gains(out_path)


def design_observer_report(rig_path, gains_path, trajectory_path, bandwidth_max,
                           eta_factor=1.1) -> dict:
    """Everything ``design-observer`` prints, as a dict (nothing written)."""
    rig = load_rig(rig_path)
    gains = load_gains(gains_path)
    traj = load_desired_motion(trajectory_path, rig)
    s = trajectory_model_samples(rig, traj)
    eta_m = _eta_from_samples(s)
    eta_design = float(eta_factor) * eta_m["eta"]
    design = design_observer_P(rig, traj, gains.Pi, eta_design, rig.period_s,
                               bandwidth_max)
    file_radii = sampled_observer_radii(s["A"], gains.P, rig.period_s)
    return {
        "rig": str(rig_path), "gains": str(gains_path), "trajectory": str(trajectory_path),
        "period_s": rig.period_s, "bandwidth_max_rad_s": float(bandwidth_max),
        "eta_measured": eta_m, "eta_factor": float(eta_factor), "eta_design": eta_design,
        "file": {"P": gains.P, "eta": gains.eta, "Pi": gains.Pi,
                 "lmi_with_file_eta": check_lmi(gains.P, gains.Pi, gains.eta),
                 "lmi_with_measured_eta": check_lmi(gains.P, gains.Pi, eta_m["eta"]),
                 **file_radii},
        "design": design,
        "Y": check_Y(rig, gains, traj),
    }
