"""Aerodynamic models of the aircraft model: schema of ``rigs/aero/*.yaml`` and the
validated :class:`AeroModel`.

An aero model file gives the model's reference geometry (area S, chord c for pitch,
span b for roll and yaw, the moment reference point R in the platform frame P), its
static coefficients as tables over the angle of attack alpha and the sideslip beta
(C_L, C_D, C_Y in wind axes; C_l, C_m, C_n in body axes about R), its damping
derivatives.  Body axes are the P axes (x to
the nose, y to the right wing, z down).  The rig file's ``tunnel:`` section names the
file and gives the flow direction, the air density and the tunnel's turbulence
(:class:`wdpr_hil.config.rig.Tunnel`); the load itself is
:mod:`wdpr_hil.model.aero_loads`.
"""

import dataclasses
import typing
from pathlib import Path

import numpy as np

from wdpr_hil.config.loading import (ConfigError, file_sha256, load_typed, require_positive,
                                     require_shape)
from wdpr_hil.model.aero_loads import (AERO_STATE_SIZE, COEFFICIENT_NAMES, aero_states_many,
                                      read_aero_states_many)


@dataclasses.dataclass
class ReferenceConfig:
    # Reference area S of the forces and moments, m^2.
    area_m2: float = 0.0
    # Reference chord c of the pitching moment and of the pitch rate, m.
    chord_m: float = 0.0
    # Reference span b of the rolling and yawing moments and of their rates, m.
    span_m: float = 0.0
    # Moment reference point R in the platform frame P (x nose, y right wing, z down), m.
    moment_reference_point_P_m: list[float] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class CoefficientTablesConfig:
    # Grid of the angle of attack alpha, deg, strictly increasing (the tables' rows).
    alpha_deg: list[float] = dataclasses.field(default_factory=list)
    # Grid of the sideslip beta, deg, strictly increasing (the tables' columns).
    beta_deg: list[float] = dataclasses.field(default_factory=list)
    # Lift coefficient C_L (along -z of the wind axes), rows alpha, columns beta.
    C_L: list[list[float]] = dataclasses.field(default_factory=list)
    # Drag coefficient C_D (along -x of the wind axes), rows alpha, columns beta.
    C_D: list[list[float]] = dataclasses.field(default_factory=list)
    # Side-force coefficient C_Y (along +y of the wind axes), rows alpha, columns beta.
    C_Y: list[list[float]] = dataclasses.field(default_factory=list)
    # Rolling-moment coefficient C_l (about body x, through R, span b), rows alpha, columns beta.
    C_l: list[list[float]] = dataclasses.field(default_factory=list)
    # Pitching-moment coefficient C_m (about body y, through R, chord c), rows alpha, columns beta.
    C_m: list[list[float]] = dataclasses.field(default_factory=list)
    # Yawing-moment coefficient C_n (about body z, through R, span b), rows alpha, columns beta.
    C_n: list[list[float]] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class DampingConfig:
    # Pitch-damping derivative C_mq, per rad: adds C_mq q_rate c / (2 V) to C_m.
    C_mq_per_rad: float = 0.0
    # Roll-damping derivative C_lp, per rad: adds C_lp p b / (2 V) to C_l.
    C_lp_per_rad: float = 0.0
    # Yaw-damping derivative C_nr, per rad: adds C_nr r b / (2 V) to C_n.
    C_nr_per_rad: float = 0.0

    # A model without roll or yaw damping leaves them out (no damping about those axes).
    OPTIONAL_FIELDS: typing.ClassVar = ("C_lp_per_rad", "C_nr_per_rad")


@dataclasses.dataclass
class AeroModelConfig:
    # Name of the aerodynamic model.
    name: str = ""
    # Reference area, lengths and moment reference point.
    reference: ReferenceConfig = dataclasses.field(default_factory=ReferenceConfig)
    # Static coefficients over (alpha, beta).
    tables: CoefficientTablesConfig = dataclasses.field(default_factory=CoefficientTablesConfig)
    # Damping derivatives (body rates).
    damping: DampingConfig = dataclasses.field(default_factory=DampingConfig)


@dataclasses.dataclass(frozen=True)
class AeroModel:
    """A validated aero model file, its arrays ready for the kernels of
    :mod:`wdpr_hil.model.aero_loads`.

    Attributes
    ----------
    path, name, sha256 : str
        The file, its ``name`` and the SHA-256 of its bytes.
    area_m2 : float
        Reference area S, m^2.
    chord_m, span_m : float
        Reference chord c and span b, m.
    p_PR : numpy.ndarray
        (3,) moment reference point R in P, m.
    alpha_rad, beta_rad : numpy.ndarray
        (na,) and (nb,) grids, rad, strictly increasing.
    coefficients : numpy.ndarray
        (6, na, nb) tables of C_L, C_D, C_Y, C_l, C_m, C_n (``COEFFICIENT_NAMES``), 1.
    damping_per_rad : numpy.ndarray
        (3,) C_lp, C_mq, C_nr, per rad.
    """

    path: str
    name: str
    sha256: str
    area_m2: float
    chord_m: float
    span_m: float
    p_PR: np.ndarray
    alpha_rad: np.ndarray
    beta_rad: np.ndarray
    coefficients: np.ndarray
    damping_per_rad: np.ndarray

    def kernel_args(self, tunnel):
        """The arguments of :func:`wdpr_hil.model.aero_loads.aero_state_into` after the
        pose, twist and dynamic pressure, for ``tunnel`` (an object with
        ``air_density_kg_m3`` and ``flow_direction_W``, e.g.
        :class:`wdpr_hil.config.rig.Tunnel`)."""
        return (float(tunnel.air_density_kg_m3),
                np.ascontiguousarray(tunnel.flow_direction_W, dtype=float),
                self.area_m2, self.chord_m, self.span_m, self.p_PR, self.alpha_rad,
                self.beta_rad, self.coefficients, self.damping_per_rad)

    def aero_states(self, X, twist, q_Pa, tunnel):
        """The aero states (wrench, angles, q, coefficients) of many poses at once, for
        checks along a trajectory (the pre-flight check's) and for tests.

        Parameters
        ----------
        X : array_like, (n, 6) or (6,)
            Poses (x, y, z m; roll, pitch, yaw rad).
        twist : array_like, (n, 6) or (6,)
            Twists [v_WP_W; w_WP_W], m/s and rad/s (**not** X_dot: from a pose rate
            take ``G(X) X_dot``, :func:`wdpr_hil.model.kinematics.pose_rate_matrix`).
        q_Pa : array_like, (n,) or scalar
            Dynamic pressure at each pose, Pa.
        tunnel : wdpr_hil.config.rig.Tunnel
            Flow direction and air density.

        Returns
        -------
        numpy.ndarray
            (n, 15) aero states as :mod:`wdpr_hil.model.aero_loads` lays them out: the
            wrench [f; m about P] in W (N, N m), alpha, beta (rad), q (Pa), C_L, C_D, C_Y,
            C_l, C_m, C_n (damping included).
        """
        X = np.atleast_2d(np.asarray(X, dtype=float))
        twist = np.atleast_2d(np.asarray(twist, dtype=float))
        q = np.broadcast_to(np.asarray(q_Pa, dtype=float), (X.shape[0],))
        if X.shape[1] != 6 or twist.shape != X.shape:
            raise ValueError(f"X and twist must both be (n, 6), got {X.shape} and {twist.shape}")
        out = np.empty((X.shape[0], AERO_STATE_SIZE))
        aero_states_many(np.ascontiguousarray(X), np.ascontiguousarray(twist),
                         np.ascontiguousarray(q), *self.kernel_args(tunnel), out)
        return out


    def read_states(self, X, twist, q_Pa, wrench_W, tunnel):
        """The inverse of :meth:`aero_states`: the aero states (n, 15) that the wrenches
        ``wrench_W`` (n, 6) [f; m about P] in W (N, N m) measured at the poses ``X`` and
        twists ``twist`` (n, 6) imply at the dynamic pressures ``q_Pa`` (n,) Pa
        (:func:`wdpr_hil.model.aero_loads.read_aero_state_into`; NaN angles and
        coefficients where q <= 0)."""
        X, twist, wrench = (np.ascontiguousarray(np.atleast_2d(a), dtype=float)
                            for a in (X, twist, wrench_W))
        q = np.ascontiguousarray(np.broadcast_to(np.asarray(q_Pa, dtype=float),
                                                 (X.shape[0],)))
        out = np.empty((X.shape[0], AERO_STATE_SIZE))
        read_aero_states_many(X, twist, q, wrench, float(tunnel.air_density_kg_m3),
                              np.ascontiguousarray(tunnel.flow_direction_W, dtype=float),
                              self.area_m2, self.chord_m, self.span_m, self.p_PR, out)
        return out


def _grid(path, field, values):
    """A strictly increasing grid of at least two finite angles, deg -> rad."""
    grid = np.asarray(values, dtype=float)
    if grid.ndim != 1 or grid.size < 2:
        raise ConfigError(path, field, "expected a list of at least 2 angles, deg")
    grid = require_shape(path, field, grid, grid.shape)
    if np.any(np.diff(grid) <= 0):
        raise ConfigError(path, field, "must be strictly increasing")
    if np.any(np.abs(grid) > 180.0):
        raise ConfigError(path, field, "angles must lie in [-180, 180] deg")
    return np.radians(grid)


def load_aero_model(path) -> AeroModel:
    """Load and validate an aero model file.

    Raises
    ------
    ConfigError
        Naming the file and the field: a missing or unknown field, a non-positive
        reference length or area, a grid that is not strictly increasing, a table of the
        wrong shape or with NaN.
    """
    path = Path(path)
    cfg = load_typed(path, AeroModelConfig)
    ref, tab, damp = cfg.reference, cfg.tables, cfg.damping
    lengths = {f: require_positive(path, f"reference.{f}", getattr(ref, f))
               for f in ("area_m2", "chord_m", "span_m")}
    p_PR = require_shape(path, "reference.moment_reference_point_P_m",
                         ref.moment_reference_point_P_m, (3,))
    alpha = _grid(path, "tables.alpha_deg", tab.alpha_deg)
    beta = _grid(path, "tables.beta_deg", tab.beta_deg)
    tables = np.stack([require_shape(path, f"tables.{name}", getattr(tab, name),
                                     (alpha.size, beta.size)) for name in COEFFICIENT_NAMES])
    damping = np.array([require_shape(path, f"damping.{f}", getattr(damp, f), ())
                        for f in ("C_lp_per_rad", "C_mq_per_rad", "C_nr_per_rad")], dtype=float)
    return AeroModel(path=str(path), name=cfg.name, sha256=file_sha256(path),
                     area_m2=lengths["area_m2"], chord_m=lengths["chord_m"],
                     span_m=lengths["span_m"], p_PR=p_PR, alpha_rad=alpha, beta_rad=beta,
                     coefficients=np.ascontiguousarray(tables), damping_per_rad=damping)


def wind_on(motion):
    """True when the desired motion ``motion`` (a test program or a sine trajectory) runs
    the tunnel at some time: its ``dynamic_pressure_Pa`` trajectory has a non-zero
    coefficient (a sine trajectory's is 0 everywhere)."""
    q = motion.dynamic_pressure_Pa
    return any(np.any(q.getPolynomial(i, 0, 0).GetCoefficients() != 0)
               for i in range(q.get_number_of_segments()))


@dataclasses.dataclass(frozen=True)
class AeroLoading:
    """The aerodynamic load of a run: the option ``aero=`` of
    :func:`drake_systems.simulation_diagram.add_drives_and_plant` (and of the Diagram
    builders, the simulation runs and the rig emulator's mechanism).

    Attributes
    ----------
    tunnel : wdpr_hil.config.rig.Tunnel
        Flow direction, air density, turbulence and the aero model (unscaled).
    motion : object
        The desired motion whose ``dynamic_pressure_Pa`` (a 1-row Drake
        ``PiecewisePolynomial``, Pa, t in s of run time) is the tunnel's mean q(t): a
        :class:`wdpr_hil.config.motion_program.MotionProgram` (it pickles, so a load goes
        to a campaign's workers) or a sine trajectory (q = 0).
    turbulence_seed : int or None
        Seed of the turbulence (None: the rig file's ``tunnel.turbulence_seed``).
    coefficient_scale : float
        Factor on every coefficient and damping derivative, 1 (a campaign's draw).
    dynamic_pressure_scale : float
        Factor on q, 1 (a campaign's draw).
    """

    tunnel: object
    motion: object
    turbulence_seed: int = None
    coefficient_scale: float = 1.0
    dynamic_pressure_scale: float = 1.0

    @property
    def seed(self):
        """The seed of the turbulence sequence (the run's, else the rig file's)."""
        return self.tunnel.turbulence_seed if self.turbulence_seed is None else self.turbulence_seed

    @property
    def dynamic_pressure_Pa(self):
        """The tunnel's mean q(t) before :attr:`dynamic_pressure_scale`, a 1-row Drake
        ``PiecewisePolynomial``, Pa."""
        return self.motion.dynamic_pressure_Pa

    def varied(self, coefficient_scale=1.0, dynamic_pressure_scale=1.0, turbulence_seed=None):
        """This load with the scales multiplied by these (a campaign run's draws) and, when
        given, another turbulence seed."""
        return dataclasses.replace(
            self, coefficient_scale=self.coefficient_scale * float(coefficient_scale),
            dynamic_pressure_scale=self.dynamic_pressure_scale * float(dynamic_pressure_scale),
            turbulence_seed=self.turbulence_seed if turbulence_seed is None else int(turbulence_seed))


def aero_loading_for(rig, motion, turbulence_seed=None):
    """The aerodynamic load of flying ``motion`` on ``rig``, or None (wind off).

    None when the rig file has no ``tunnel:`` section (it runs with the wind off only) or
    the motion never runs the tunnel (a sine trajectory, a program without wind): such a
    run is built and logged as before the aerodynamic loads existed (the plant's wrench is
    the constant ``preflight.aero_wrench_W``).

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
    motion : MotionProgram or Trajectory
        Gives ``dynamic_pressure_Pa``.
    turbulence_seed : int, optional
        The run's seed (None: the rig file's).
    """
    if rig.tunnel is None or not wind_on(motion):
        return None
    return AeroLoading(tunnel=rig.tunnel, motion=motion, turbulence_seed=turbulence_seed)


def aero_summary(loading):
    """What a run's summary records of its aerodynamic load ``loading`` (an
    :class:`AeroLoading`): the aero model file and its SHA-256, the seed and the scales."""
    model = loading.tunnel.aero_model
    return {"aero_model": model.path, "aero_model_sha256": model.sha256,
            "turbulence_seed": int(loading.seed),
            "turbulence_intensity": float(loading.tunnel.turbulence_intensity),
            "coefficient_scale": float(loading.coefficient_scale),
            "dynamic_pressure_scale": float(loading.dynamic_pressure_scale)}
