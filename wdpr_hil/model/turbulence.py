"""Tunnel turbulence as a seeded first-order Gauss-Markov sequence.

The longitudinal velocity fluctuation at the model is ``u' = I V n(t)`` with I the
turbulence intensity (RMS of u' over the mean speed V) and n a unit-variance
first-order Gauss-Markov process of bandwidth f_t (Hz, the corner frequency of its
spectrum), ``dn = -w_t n dt + sqrt(2 w_t) dW`` with ``w_t = 2 pi f_t``, whose
autocorrelation is ``exp(-w_t |tau|)``.  Sampled at the control period h it is, exactly
(no discretisation error),

    n_0 = e_0,   n_{k+1} = a n_k + sqrt(1 - a^2) e_{k+1},   a = exp(-w_t h)

with e_k unit normal, so every sample has unit variance and lag-k autocorrelation a^k.
The e_k are a pure function of (seed, k) (a SplitMix64 hash of both, then Box-Muller):
the Drake system keeps only n_k in its Context and the time gives k, so a run is
reproducible from its seed whatever else the process did, and a batch
(:func:`gauss_markov_sequence`) gives the same numbers as the system step by step.

The dynamic pressure the model sees is then ``q_eff = q (1 + I n)^2`` (longitudinal
turbulence only: the lateral and vertical components, which would turn alpha and beta,
are left out); its mean is ``q (1 + I^2)`` and, for small I, its RMS fluctuation about q
is about 2 I q (``drake_systems.aero_loads.AeroLoads``).
"""

import math

import numpy as np
from numba import njit

from wdpr_hil.model.kinematics import CACHE

# SplitMix64's constants (Steele, Lea, Flood 2014; the seeding generator of xoshiro).
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
# 2^-53: a 53-bit integer to a double in [0, 1).
_TO_UNIT = 1.0 / 9007199254740992.0


@njit(cache=CACHE)
def _splitmix64(x):
    z = x + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@njit(cache=CACHE)
def unit_normal(seed, k):
    """e_k: a standard normal number that is a pure function of (``seed``, ``k``), 1.

    Two SplitMix64 hashes of the seed's hash and of 2k, 2k + 1 give two uniforms in
    (0, 1), Box-Muller their normal (the cosine branch)."""
    key = _splitmix64(np.uint64(seed))
    h1 = _splitmix64(key ^ np.uint64(2 * k))
    h2 = _splitmix64(key ^ np.uint64(2 * k + 1))
    u1 = (float(h1 >> np.uint64(11)) + 0.5) * _TO_UNIT
    u2 = float(h2 >> np.uint64(11)) * _TO_UNIT
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


def gauss_markov_pole(period_s, bandwidth_Hz):
    """(a, sqrt(1 - a^2)): the pole a = exp(-2 pi f_t h) of the sampled sequence and the
    gain of its innovation, for sample period ``period_s`` (s) and bandwidth
    ``bandwidth_Hz`` (Hz, > 0)."""
    if not (period_s > 0 and bandwidth_Hz > 0):
        raise ValueError(f"period ({period_s} s) and bandwidth ({bandwidth_Hz} Hz) must be > 0")
    a = math.exp(-2.0 * math.pi * bandwidth_Hz * period_s)
    return a, math.sqrt(1.0 - a * a)


@njit(cache=CACHE)
def gauss_markov_next(n_k, k, a, gain, seed):
    """n_{k+1} = a n_k + gain e_{k+1}(seed), 1."""
    return a * n_k + gain * unit_normal(seed, k + 1)


@njit(cache=CACHE)
def _sequence_into(a, gain, seed, out):
    n = unit_normal(seed, 0)
    for k in range(out.shape[0]):
        out[k] = n
        n = gauss_markov_next(n, k, a, gain, seed)


def gauss_markov_sequence(count, period_s, bandwidth_Hz, seed):
    """``count`` samples n_0 .. n_{count-1} of the unit-variance Gauss-Markov sequence.

    Parameters
    ----------
    count : int
        Number of samples.
    period_s : float
        Sample period h, s.
    bandwidth_Hz : float
        Corner frequency f_t, Hz (> 0).
    seed : int
        Seed (>= 0): the same seed gives the same sequence.

    Returns
    -------
    numpy.ndarray
        (count,) samples, 1 (unit variance, lag-k correlation exp(-2 pi f_t h k)).
    """
    a, gain = gauss_markov_pole(period_s, bandwidth_Hz)
    out = np.empty(int(count))
    _sequence_into(a, gain, int(seed), out)
    return out
