"""Robustness campaigns: schema of ``rigs/campaigns/*.yaml`` and the per-run draws.

A campaign file declares, for each uncertain parameter of the rig, the
distribution it is drawn from, with Drake's ``schema`` distributions
(``!Gaussian {mean, stddev}``, ``!Uniform {min, max}``,
``!UniformDiscrete {values}``, ``!Deterministic {value}`` or a plain number),
loaded with ``yaml_load_typed`` as the rest of the configuration.  Run k of a
campaign of seed S draws each parameter from a Drake ``RandomGenerator`` of
its own, seeded from (S, k, the parameter's place in the file) alone, so any run can be drawn again, on any worker and in
any order (``wdpr-hil simulate --campaign FILE --campaign-seed S --campaign-run K``).

Only the plant is perturbed: the controller keeps the nominal rig it was
designed for, as on the real rig whose true parameters nobody knows.  The drawn
plant measures its pose as the file's ``sensor_mode`` says (``encoders`` by
default, what the HIL bridge measures); the vision noise distributions apply in
``vision`` mode only.
"""

import dataclasses
import typing
from pathlib import Path

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.common.schema import Deterministic, Gaussian, Sample, Uniform, UniformDiscrete

from wdpr_hil.config.loading import ConfigError, load_typed
from wdpr_hil.model.period_jitter import PeriodJitter
from wdpr_hil.config.rig import SENSOR_MODES, file_sha256

# A scalar drawn from a distribution, as Drake's schema::DistributionVariant.
DistributionVariant = typing.Union[float, Deterministic, Gaussian, Uniform, UniformDiscrete]


@dataclasses.dataclass
class CampaignConfig:
    # Name of the campaign.
    name: str = ""
    # What measures the drawn plant's pose: ideal, vision or encoders (the rig's sensor modes).
    sensor_mode: str = "encoders"
    # Seed of the draws: run k draws from a generator seeded from (seed, k) (--seed overrides).
    seed: int = 0
    # Factor on the model's mass, 1 (1: the rig file's mass).
    mass_scale: DistributionVariant = 1.0
    # Factor on the model's three principal moments of inertia (one draw for all three), 1.
    inertia_scale: DistributionVariant = 1.0
    # Factor on the wires' axial stiffness E A, 1.
    wire_stiffness_scale: DistributionVariant = 1.0
    # Factor on the drives' Coulomb friction (one draw for the 8 drives), 1.
    coulomb_friction_scale: DistributionVariant = 1.0
    # Factor on the drives' viscous friction C0 (one draw for the 8 drives), 1.
    viscous_friction_scale: DistributionVariant = 1.0
    # Aerodynamic wrench on the model, [f; m about P] in W, per component, N and N m.
    aero_wrench_W: list[DistributionVariant] = dataclasses.field(
        default_factory=lambda: [0.0] * 6)
    # Standard deviation of the position noise of the vision measurement, m (vision mode).
    position_noise_m: DistributionVariant = 0.0
    # Standard deviation of the attitude noise of the vision measurement, rad (vision mode).
    attitude_noise_rad: DistributionVariant = 0.0
    # Scale (RMS before clipping) of the host's command delay, s (half-normal, <= period / 2).
    period_jitter_s: DistributionVariant = 0.0
    # Factor on every coefficient and damping derivative of the aero model, 1 (runs with an
    # aerodynamic load: a rig tunnel section and a q schedule).
    aero_coefficient_scale: DistributionVariant = 1.0
    # Factor on the q schedule of the tunnel, 1 (runs with an aerodynamic load).
    dynamic_pressure_scale: DistributionVariant = 1.0

    # Campaign files written before the aerodynamic loads leave them at 1 (the model's
    # coefficients and the schedule's q as they are).
    OPTIONAL_FIELDS: typing.ClassVar = ("aero_coefficient_scale", "dynamic_pressure_scale")


# The scalar fields drawn, in draw order, and the bound each drawn value must respect.
_SCALE_FIELDS = ("mass_scale", "inertia_scale", "wire_stiffness_scale",
                 "coulomb_friction_scale", "viscous_friction_scale")
_NOISE_FIELDS = ("position_noise_m", "attitude_noise_rad", "period_jitter_s")
# The aerodynamic scales, drawn after every other stream (so older files draw as before).
_AERO_FIELDS = ("aero_coefficient_scale", "dynamic_pressure_scale")
# The noise fields that only a vision sensor has.
_VISION_FIELDS = ("position_noise_m", "attitude_noise_rad")


@dataclasses.dataclass(frozen=True)
class Campaign:
    """A validated campaign file."""

    path: str
    sha256: str
    name: str
    seed: int
    config: CampaignConfig

    def distributions(self):
        """{parameter: text of its declared distribution}, for reports."""
        out = {"sensor_mode": self.config.sensor_mode}
        for f in dataclasses.fields(CampaignConfig):
            if f.name in ("name", "seed", "sensor_mode"):
                continue
            if f.name in _VISION_FIELDS and self.config.sensor_mode != "vision":
                continue   # drawn for the streams' sake, not applied
            value = getattr(self.config, f.name)
            out[f.name] = (f"[{', '.join(describe(v) for v in value)}]"
                           if isinstance(value, list) else describe(value))
        return out


def describe(distribution):
    """``Gaussian(mean=1, stddev=0.05)``-style text of a distribution variant."""
    if isinstance(distribution, (int, float)):
        return f"{distribution:g}"
    fields = ", ".join(f"{f.name}={getattr(distribution, f.name)!r}"
                       for f in type(distribution).__fields__)
    return f"{type(distribution).__name__}({fields})"


def _support(distribution):
    """(lowest, highest) value a distribution variant can draw (+-inf for a Gaussian)."""
    if isinstance(distribution, (int, float)):
        return float(distribution), float(distribution)
    if isinstance(distribution, Deterministic):
        return distribution.value, distribution.value
    if isinstance(distribution, Uniform):
        return distribution.min, distribution.max
    if isinstance(distribution, UniformDiscrete):
        return min(distribution.values), max(distribution.values)
    return -np.inf, np.inf


def _check_distribution(path, field, distribution, lowest, strict):
    """Refuse an ill-formed distribution (NaN, Uniform min > max, Gaussian stddev < 0,
    no values) or one that cannot respect the bound (> or >= ``lowest``): every value a
    bounded distribution can draw must respect it, and a Gaussian's mean must (its
    tails may cross the bound: such a draw makes that run fail, recorded as crashed)."""
    if isinstance(distribution, Uniform) and not distribution.min <= distribution.max:
        raise ConfigError(path, field, f"!Uniform needs min <= max, got {describe(distribution)}")
    if isinstance(distribution, Gaussian) and not distribution.stddev >= 0:
        raise ConfigError(path, field, f"!Gaussian needs stddev >= 0, got {describe(distribution)}")
    if isinstance(distribution, UniformDiscrete) and not distribution.values:
        raise ConfigError(path, field, "!UniformDiscrete needs at least one value")
    lo, hi = _support(distribution)
    if isinstance(distribution, Gaussian):
        lo = hi = distribution.mean
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise ConfigError(path, field, f"must be finite, got {describe(distribution)}")
    if lo < lowest or (strict and lo == lowest):
        what = "has its mean at" if isinstance(distribution, Gaussian) else "can draw"
        raise ConfigError(path, field, f"{what} {lo:g}; it must be "
                          f"{'>' if strict else '>='} {lowest:g}")


def load_campaign(path) -> Campaign:
    """Load and validate a campaign file; errors name file and field."""
    path = Path(path)
    c = load_typed(path, CampaignConfig)
    if c.sensor_mode not in SENSOR_MODES:
        raise ConfigError(path, "sensor_mode",
                          f"must be one of {SENSOR_MODES}, got {c.sensor_mode!r}")
    for field in _SCALE_FIELDS + _AERO_FIELDS:
        _check_distribution(path, field, getattr(c, field), 0.0, strict=True)
    for field in _NOISE_FIELDS:
        _check_distribution(path, field, getattr(c, field), 0.0, strict=False)
    if len(c.aero_wrench_W) != 6:
        raise ConfigError(path, "aero_wrench_W", f"expected 6 components, got {len(c.aero_wrench_W)}")
    for k, d in enumerate(c.aero_wrench_W):
        _check_distribution(path, f"aero_wrench_W[{k}]", d, -np.inf, strict=False)
    if c.seed < 0:
        raise ConfigError(path, "seed", f"must be >= 0, got {c.seed}")
    return Campaign(path=str(path), sha256=file_sha256(path), name=c.name, seed=int(c.seed),
                    config=c)


def run_seed(campaign_seed, index, stream=0):
    """The 32-bit seed of random stream ``stream`` of run ``index`` of a campaign of seed
    ``campaign_seed`` (numpy's SeedSequence mixes the three, so neighbouring runs and
    streams draw unrelated numbers)."""
    return int(np.random.SeedSequence([int(campaign_seed), int(index), int(stream)])
               .generate_state(1)[0])


class InvalidDraw(ValueError):
    """A drawn parameter set that is no physical plant (e.g. a negative mass)."""


def draw_parameters(campaign, rig, index, seed=None):
    """The plant parameters of run ``index`` (dict of numbers and lists, SI units).

    Parameters
    ----------
    campaign : Campaign
    rig : wdpr_hil.config.rig.Rig
        The nominal rig the scale factors apply to.
    index : int
        Run number, 0-based.
    seed : int, optional
        Campaign seed (default: the campaign file's).

    Returns
    -------
    dict
        ``mass_kg``, ``inertia_diag_kg_m2`` (3), ``wire_axial_stiffness_N``,
        ``coulomb_friction_N_m``, ``viscous_friction_N_m_s_per_rad``,
        ``aero_wrench_W`` (6, N and N m), ``sensor_mode``, in ``vision`` mode only
        ``position_noise_m`` and ``attitude_noise_rad`` (other modes draw them too, so
        that every stream stays where it is, but the plant has no vision noise and the
        record none), ``period_jitter_s``, the seeds of the sensor noise and of the
        jitter (``noise_seed``, ``jitter_seed``: separate streams, so the two are
        independent), and for runs with an aerodynamic load ``aero_coefficient_scale``,
        ``dynamic_pressure_scale`` (1) and ``turbulence_seed`` (drawn after the others:
        a campaign file without them draws every other parameter as before).  Values are
        drawn even when unphysical; :func:`plant_for` refuses those.
    """
    c = campaign.config
    seed = campaign.seed if seed is None else seed
    streams = iter(range(1, 1000))

    def draw(distribution):
        # every drawn quantity has its own stream: changing one distribution of the
        # file (or a plain number into a distribution) leaves the other draws alone
        return float(Sample(distribution, RandomGenerator(run_seed(seed, index,
                                                                   next(streams)))))

    scale = {f: draw(getattr(c, f)) for f in _SCALE_FIELDS}
    aero = [draw(d) for d in c.aero_wrench_W]
    noise = {f: draw(getattr(c, f)) for f in _NOISE_FIELDS}
    if c.sensor_mode != "vision":
        noise = {f: v for f, v in noise.items() if f not in _VISION_FIELDS}
    return {
        "mass_kg": rig.mass_kg * scale["mass_scale"],
        "inertia_diag_kg_m2": [float(v) for v in
                               np.diag(rig.inertia_P_kg_m2) * scale["inertia_scale"]],
        "wire_axial_stiffness_N": rig.wire_EA_N * scale["wire_stiffness_scale"],
        "coulomb_friction_N_m": rig.coulomb_N_m * scale["coulomb_friction_scale"],
        "viscous_friction_N_m_s_per_rad": rig.C0 * scale["viscous_friction_scale"],
        "aero_wrench_W": aero,
        "sensor_mode": c.sensor_mode,
        **noise,
        "noise_seed": run_seed(seed, index, next(streams)),
        "jitter_seed": run_seed(seed, index, next(streams)),
        **{f: draw(getattr(c, f)) for f in _AERO_FIELDS},
        "turbulence_seed": run_seed(seed, index, next(streams)),
    }


@dataclasses.dataclass(frozen=True)
class PlantVariation:
    """What differs between the plant of a campaign run and the nominal rig.

    Attributes
    ----------
    plant_rig : wdpr_hil.config.rig.Rig
        The rig with the drawn masses, stiffness, friction, sensor mode and (vision
        mode) sensor noise.
    external_wrench : numpy.ndarray
        (6,) aerodynamic wrench on the platform, N and N m, about P in W.
    period_jitter : PeriodJitter
        Arrival delays of the host's commands at the drives.
    aero_coefficient_scale, dynamic_pressure_scale : float
        Factors on the aero model's coefficients and on the q schedule of a run with an
        aerodynamic load, 1.
    turbulence_seed : int or None
        Seed of that run's turbulence (None: the aero model file's).
    """

    plant_rig: object
    external_wrench: np.ndarray
    period_jitter: PeriodJitter
    aero_coefficient_scale: float = 1.0
    dynamic_pressure_scale: float = 1.0
    turbulence_seed: int = None

    def aero_loading(self, nominal):
        """The aerodynamic load of this plant: ``nominal`` (a
        :class:`wdpr_hil.config.aero.AeroLoading`, or None: no load) with the drawn
        scales and turbulence seed."""
        if nominal is None:
            return None
        return nominal.varied(self.aero_coefficient_scale, self.dynamic_pressure_scale,
                              self.turbulence_seed)


def plant_for(rig, parameters):
    """The :class:`PlantVariation` of drawn ``parameters`` on the nominal ``rig``.

    Raises
    ------
    InvalidDraw
        Naming the parameter, when a drawn value is no physical plant.
    """
    p = parameters
    for name in ("mass_kg", "wire_axial_stiffness_N"):
        if not p[name] > 0:
            raise InvalidDraw(f"drawn {name} = {p[name]:g} is not > 0")
    if not min(p["inertia_diag_kg_m2"]) > 0:
        raise InvalidDraw(f"drawn inertia_diag_kg_m2 = {p['inertia_diag_kg_m2']} is not > 0")
    for name in ("coulomb_friction_N_m", "viscous_friction_N_m_s_per_rad", *_NOISE_FIELDS):
        if name in p and not p[name] >= 0:
            raise InvalidDraw(f"drawn {name} = {p[name]:g} is not >= 0")
    for name in _AERO_FIELDS:
        if not p.get(name, 1.0) > 0:
            raise InvalidDraw(f"drawn {name} = {p[name]:g} is not > 0")
    # a plant without a vision sensor has no vision noise (the rig file's is not drawn)
    sensor = dataclasses.replace(rig.sensor, mode=p["sensor_mode"],
                                 position_noise_m=p.get("position_noise_m", 0.0),
                                 attitude_noise_rad=p.get("attitude_noise_rad", 0.0),
                                 seed=p["noise_seed"])
    plant_rig = dataclasses.replace(
        rig, mass_kg=p["mass_kg"], inertia_P_kg_m2=np.diag(p["inertia_diag_kg_m2"]),
        wire_EA_N=p["wire_axial_stiffness_N"], coulomb_N_m=p["coulomb_friction_N_m"],
        C0=p["viscous_friction_N_m_s_per_rad"], sensor=sensor)
    return PlantVariation(plant_rig=plant_rig,
                          external_wrench=np.asarray(p["aero_wrench_W"], dtype=float),
                          period_jitter=PeriodJitter(std_s=p["period_jitter_s"],
                                                     seed=p["jitter_seed"]),
                          aero_coefficient_scale=p.get("aero_coefficient_scale", 1.0),
                          dynamic_pressure_scale=p.get("dynamic_pressure_scale", 1.0),
                          turbulence_seed=p.get("turbulence_seed"))
