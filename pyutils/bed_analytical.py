"""Analytical mean-temperature profile of a cooled (sheared) particle bed: the fin solution.

Forgber et al. (2017), Sect. 3.3, Eqs. 25-38. With theta = T - T_f and y* = y/d_p the bed is a
convectively cooled fin (Eq. 30): d2(theta)/dy*2 = Bi g* theta, theta(0) = theta_0 = T_bot - T_f
(Eq. 32), theta(H*) = theta_H = T_top - T_f (Eq. 33); g*(Pe, phi, gamma_dot) lumps the bed
morphology and the particle-motion transport.

Exponent convention. Eqs. 31-37 as printed use exp(+-(Bi g*) y*); the exact solution of Eq. 30
has exp(+-sqrt(Bi g*) y*). Both are available (``exponent="paper"`` or ``"exact"``): the paper's
g* values (1500 in Fig. 5, 0.5 in Fig. 6) were fitted with its own formula, so compare with them
in the "paper" convention; the two conventions coincide when Bi g* = 1 (Fig. 6).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from pyutils.validation import choice, positive


def decay_rate(biot: float, morphology: float, exponent: str = "paper") -> float:
    """m in theta ~ exp(+-m y*): Bi g* (Eq. 31 as printed) or sqrt(Bi g*) (exact, Eq. 30)."""
    positive("biot", biot, allow_zero=True)
    positive("morphology", morphology, allow_zero=True)
    if choice("exponent", exponent, ("paper", "exact")) == "paper":
        return biot * morphology
    return math.sqrt(biot * morphology)


def fin_profile(y_star, biot: float, morphology: float, height_star: float, theta_bottom: float,
                theta_top: float, exponent: str = "paper") -> np.ndarray:
    """theta(y*) of Eq. 36 (= Eq. 31 with the constants of Eqs. 34-35).

    Written as theta = [theta_0 sinh(m (H* - y*)) + theta_H sinh(m y*)] / sinh(m H*), which is
    Eq. 36 rearranged, evaluated without overflow for large m H* and with the linear limit
    theta_0 + (theta_H - theta_0) y*/H* as m -> 0.
    """
    positive("height_star", height_star)
    y = np.asarray(y_star, dtype=float)
    m = decay_rate(biot, morphology, exponent)
    a = m * height_star
    if a < 1e-8:
        return theta_bottom + (theta_top - theta_bottom) * y / height_star
    if a < 30.0:
        return (theta_bottom * np.sinh(m * (height_star - y)) + theta_top * np.sinh(m * y)) \
            / math.sinh(a)
    # large m H*: sinh(m u)/sinh(m H*) = (e^{-m(H*-u)} - e^{-m(H*+u)}) / (1 - e^{-2 m H*})
    scale = 1.0 - math.exp(-2.0 * a)
    lower = np.exp(-m * y) - np.exp(-m * (2.0 * height_star - y))
    upper = np.exp(-m * (height_star - y)) - np.exp(-m * (height_star + y))
    return (theta_bottom * lower + theta_top * upper) / scale


def fin_gradient(y_star, biot: float, morphology: float, height_star: float,
                 theta_bottom: float, theta_top: float, exponent: str = "paper") -> np.ndarray:
    """d(theta)/dy* (Eq. 37), same conventions as :func:`fin_profile`."""
    y = np.asarray(y_star, dtype=float)
    m = decay_rate(biot, morphology, exponent)
    a = m * height_star
    if a < 1e-8:
        return np.full(y.shape, (theta_top - theta_bottom) / height_star)
    if a < 30.0:
        return m * (-theta_bottom * np.cosh(m * (height_star - y)) + theta_top
                    * np.cosh(m * y)) / math.sinh(a)
    scale = 1.0 - math.exp(-2.0 * a)
    lower = -np.exp(-m * y) - np.exp(-m * (2.0 * height_star - y))
    upper = np.exp(-m * (height_star - y)) + np.exp(-m * (height_star + y))
    return m * (theta_bottom * lower + theta_top * upper) / scale


def fin_constants(biot: float, morphology: float, height_star: float, theta_bottom: float,
                  theta_top: float, exponent: str = "paper") -> tuple[float, float]:
    """(c_1, c_2) of Eqs. 34-35, for m H* small enough that e^{m H*} is finite."""
    m = decay_rate(biot, morphology, exponent)
    e_plus, e_minus = math.exp(m * height_star), math.exp(-m * height_star)
    c2 = (theta_bottom * e_plus - theta_top) / (e_plus - e_minus)
    return theta_bottom - c2, c2


@dataclasses.dataclass
class MorphologyFit:
    """Least-squares g* for a measured mean profile."""

    morphology: float  # g*
    low: float  # g* where the residual sum of squares grows by its 1-sigma amount (or 0)
    high: float  # likewise above (inf when the profile cannot bound g* from above)
    rms_residual: float  # [K]
    rms_residual_linear: float  # of the straight line through the end values [K]
    exponent: str
    at_bound: bool  # the optimum sits on the search bound: g* is not determined by the data
    theta_bottom: float = math.nan  # end values used (fitted when free_ends) [K]
    theta_top: float = math.nan


def fit_morphology(y_star, theta, biot: float, height_star: float, theta_bottom: float,
                   theta_top: float, *, sigma=None, exponent: str = "paper",
                   bounds: tuple[float, float] = (1e-4, 1e6),
                   free_ends: bool = False) -> MorphologyFit:
    """Least-squares fit of g* (Eq. 36) to a measured mean profile theta(y*) = T - T_f.

    The end values theta_0, theta_H are imposed (the region A/C temperatures); only g* is
    fitted, on a log scale inside ``bounds``. ``sigma`` (per point) weights the residuals and
    sets the confidence interval (chi^2 + 1); without it the interval uses the residual
    variance. A Bi of 0 leaves g* undetermined (the profile is linear for every g*).

    ``free_ends=True`` also fits theta_0 and theta_H (linear least squares for each g*): this
    separates the curvature of the profile from temperature jumps at the edges of region B
    (contact resistance next to the held layers), which a fixed-end fit turns into curvature.
    """
    from scipy import optimize  # here, so that fin_profile works without scipy

    y = np.asarray(y_star, float)
    theta = np.asarray(theta, float)
    if y.shape != theta.shape or y.size < 3:
        raise ValueError("y_star and theta must be arrays of the same length >= 3")
    weights = np.ones_like(theta) if sigma is None else 1.0 / np.asarray(sigma, float)

    def ends(log_g: float) -> tuple[float, float]:
        if not free_ends:
            return theta_bottom, theta_top
        g = math.exp(log_g)
        basis = np.column_stack([fin_profile(y, biot, g, height_star, 1.0, 0.0, exponent),
                                 fin_profile(y, biot, g, height_star, 0.0, 1.0, exponent)])
        fixed = np.array([theta_bottom, theta_top])
        # an end whose influence has decayed before the first point cannot be fitted: hold it
        free = np.max(np.abs(basis), axis=0) > 1e-6
        rest = theta - basis[:, ~free] @ fixed[~free]
        values = fixed.copy()
        if free.any():
            values[free] = np.linalg.lstsq(basis[:, free] * weights[:, None], rest * weights,
                                           rcond=None)[0]
        return float(values[0]), float(values[1])

    def model_of(log_g: float) -> np.ndarray:
        bottom, top = ends(log_g)
        return fin_profile(y, biot, math.exp(log_g), height_star, bottom, top, exponent)

    def chi2(log_g: float) -> float:
        value = float(np.sum(((theta - model_of(log_g)) * weights) ** 2))
        return value if math.isfinite(value) else 1e300

    lo, hi = math.log(bounds[0]), math.log(bounds[1])
    grid = np.linspace(lo, hi, 121)
    values = np.array([chi2(g) for g in grid])
    best = int(np.argmin(values))
    left, right = grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]
    result = optimize.minimize_scalar(chi2, bounds=(left, right), method="bounded",
                                      options={"xatol": 1e-6})
    log_best, chi2_best = float(result.x), float(result.fun)
    dof = max(y.size - (3 if free_ends else 1), 1)
    increment = 1.0 if sigma is not None else max(chi2_best / dof, 1e-300)
    target = chi2_best + increment

    def crossing(direction: int) -> float:
        edge = hi if direction > 0 else lo
        if chi2(edge) < target:
            return math.inf if direction > 0 else 0.0
        root = optimize.brentq(lambda g: chi2(g) - target, *sorted((log_best, edge)))
        return math.exp(root)

    bottom, top = ends(log_best)
    linear = bottom + (top - bottom) * y / height_star
    at_bound = best in (0, len(grid) - 1)
    rms = float(np.sqrt(np.mean((theta - model_of(log_best)) ** 2)))
    return MorphologyFit(math.exp(log_best), crossing(-1), crossing(+1), rms,
                         float(np.sqrt(np.mean((theta - linear) ** 2))), exponent, at_bound,
                         bottom, top)
