"""Analytical reference solutions.

Sphere cooling with a convective (Robin) surface, the verification case of the paper's
Appendix 3 (Table 6, Fig. 16), after Crank, *The Mathematics of Diffusion* (1975), Sect. 6.3.2,
Eq. 6.40: a sphere of radius R at uniform T0 from t = 0, surface exchange with a fluid at T_f
through a heat transfer coefficient alpha,

    theta(r, t) / theta0 = sum_n C_n exp(-zeta_n^2 Fo) sin(zeta_n r/R) / (zeta_n r/R),
    C_n = 4 (sin zeta_n - zeta_n cos zeta_n) / (2 zeta_n - sin 2 zeta_n),
    1 - zeta_n cot zeta_n = Bi_R,

with theta = T - T_f, Fo = a t / R^2 and Bi_R = alpha R / lambda_p. Throughout the project the
Biot number is the paper's Eq. 21, ``biot = alpha d_p / lambda_p = 2 Bi_R``.

The series is evaluated with enough terms for a truncation error below 1e-14 at Fo >= 1e-6; at
Fo = 0 it returns the initial condition exactly.
"""
from __future__ import annotations

import functools

import numpy as np
from scipy.optimize import brentq

from pyutils.validation import positive


@functools.lru_cache(maxsize=64)
def _eigenvalues(biot_radius: float, count: int) -> np.ndarray:
    def residual(zeta: float) -> float:
        return 1.0 - zeta / np.tan(zeta) - biot_radius

    roots = np.empty(count)
    for index in range(count):
        # 1 - zeta cot zeta rises from 0 (or -inf) to +inf on (k pi, (k+1) pi)
        low, high = index * np.pi, (index + 1) * np.pi
        roots[index] = brentq(residual, low + 1e-12 * max(1, index), high - 1e-12 * max(1, index),
                              xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
    roots.setflags(write=False)
    return roots


def sphere_robin_eigenvalues(biot: float, count: int = 400) -> np.ndarray:
    """The first ``count`` roots zeta_n of ``1 - zeta cot zeta = biot/2`` (Crank Eq. 6.41).

    ``biot`` is alpha d_p / lambda_p (paper Eq. 21), > 0.

    >>> round(float(sphere_robin_eigenvalues(1.0, 1)[0]), 6)  # Bi_R = 0.5
    1.165561
    """
    positive("biot", biot)
    return _eigenvalues(float(biot) / 2.0, int(count))


def _coefficients(zeta: np.ndarray) -> np.ndarray:
    return 4.0 * (np.sin(zeta) - zeta * np.cos(zeta)) / (2.0 * zeta - np.sin(2.0 * zeta))


def _terms_needed(fourier: np.ndarray) -> int:
    smallest = float(np.min(fourier[fourier > 0], initial=1.0))
    # exp(-(n pi)^2 Fo) < 1e-16  ->  n > sqrt(37 / Fo) / pi
    return int(min(20000, max(50, np.sqrt(37.0 / max(smallest, 1e-9)) / np.pi + 5)))


def sphere_cooling_theta(radius_fraction, fourier, biot: float) -> np.ndarray:
    """Dimensionless temperature theta/theta0 = (T - T_f)/(T0 - T_f) inside a cooling sphere.

    Parameters
    ----------
    radius_fraction : array [-], r/R in [0, 1]
    fourier : array [-], a t / R^2 >= 0 (broadcast against ``radius_fraction``)
    biot : float [-], alpha d_p / lambda_p (paper Eq. 21)

    >>> round(float(sphere_cooling_theta(1.0, 0.5, 1.0)), 6)
    0.457352
    """
    radius_fraction, fourier = np.broadcast_arrays(np.asarray(radius_fraction, float),
                                                   np.asarray(fourier, float))
    zeta = sphere_robin_eigenvalues(biot, _terms_needed(fourier))
    argument = zeta * radius_fraction[..., None]
    shape = np.where(argument > 0, np.sin(argument) / np.where(argument > 0, argument, 1.0), 1.0)
    series = np.sum(_coefficients(zeta) * np.exp(-zeta**2 * fourier[..., None]) * shape, axis=-1)
    return np.where(fourier > 0, series, 1.0)


def sphere_cooling_mean_theta(fourier, biot: float) -> np.ndarray:
    """Volume-averaged theta/theta0 of a cooling sphere (Crank Eq. 6.42 for heat).

    >>> round(float(sphere_cooling_mean_theta(0.5, 1.0)), 6)
    0.504976
    """
    fourier = np.asarray(fourier, float)
    zeta = sphere_robin_eigenvalues(biot, _terms_needed(fourier))
    weight = 3.0 * (np.sin(zeta) - zeta * np.cos(zeta)) / zeta**3
    series = np.sum(_coefficients(zeta) * weight * np.exp(-zeta**2 * fourier[..., None]), axis=-1)
    return np.where(fourier > 0, series, 1.0)


def lumped_cooling_theta(fourier, biot: float) -> np.ndarray:
    """Uniform-temperature (lumped) sphere: theta/theta0 = exp(-3 Bi_R Fo) = exp(-1.5 biot Fo).

    From m c_p dT/dt = -alpha A (T - T_f) with A/V = 3/R.
    """
    return np.exp(-1.5 * float(biot) * np.asarray(fourier, float))
