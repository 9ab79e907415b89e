"""Particle-fluid heat transfer correlations: Nusselt numbers for spheres and beds of spheres.

Named and documented the way ``fluids`` and ``ht`` do (``Nu_<geometry>_<Author>``): every
function gives its formula, its arguments with units, the range it was fitted on, a doctest and
the reference. Every function takes scalars or numpy arrays (one value per particle; a scalar in gives a
float out). Arguments outside their physical domain (negative Re, Pr <= 0, voidage outside
(0, 1]) always raise ValueError; arguments outside the fitted range raise too unless
``extrapolate=True`` is passed, so an extrapolation is always a visible decision.

The Nusselt number is Nu = alpha d_p / lambda_f; the paper's Biot number (Eq. 21) follows as
Bi = alpha d_p / lambda_p = Nu lambda_f / lambda_p (:func:`biot_from_nusselt`).

Each correlation is registered once (:func:`register`: name, function, fitted ranges,
reference) in :data:`REGISTRY`; the sphere CHT comparison (:data:`CORRELATIONS`) and the fluid
models (``correlation="gunn"``, ...) look it up there (:func:`correlation`). Adding one is one
decorated function with its docstring example and a hand-computed test.

    >>> correlation("gunn").label, names()
    ('Gunn (1978)', ('gunn', 'ranz_marshall', 'whitaker', 'richter_nikrityuk'))

Neither ``ht`` (1.2) nor ``fluids`` has Gunn's bed correlation or a single-sphere forced
convection correlation (checked), hence this module; ``fluids`` supplies the dimensionless
groups.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable, Mapping

import fluids
import numpy as np

from pyutils.validation import ValidationError, choice, in_range, interval, per_particle, plain

__all__ = ["Nu_packed_bed_Gunn", "Nu_sphere_Ranz_Marshall", "Nu_sphere_Whitaker",
           "Nu_sphere_Richter_Nikrityuk", "biot_from_nusselt", "implied_prandtl", "Correlation", "register", "correlation", "names",
           "REGISTRY", "CORRELATIONS"]


# ---------------------------------------------------------------------------- the registry
@dataclasses.dataclass(frozen=True)
class Correlation:
    """One registered Nusselt correlation: what the sphere CHT comparison and the fluid models
    (:class:`coupling.fluid.FluidColumn`, :class:`coupling.fluid_exchange.CorrelationExchange`)
    look up by ``name``.

    ``ranges`` is the fitted range of each argument (``Re``, ``Pr``, and ``voidage`` for a bed
    correlation): outside it the function raises unless ``extrapolate=True``
    (tests/pyutils/test_correlations.py checks that each function enforces exactly these).
    ``voidage``: the function takes the bed voidage as its third argument; a single-sphere
    correlation ignores the voidage it is given by a bed model.
    """

    name: str
    function: Callable
    author: str
    year: int
    reference: str
    ranges: Mapping[str, tuple[float, float]]
    voidage: bool = False

    @property
    def label(self) -> str:
        """``Author (year)``, e.g. ``Gunn (1978)``."""
        return f"{self.author} ({self.year})"

    @property
    def sphere_label(self) -> str:
        """The label of its single-sphere form (voidage 1 for a bed correlation)."""
        return self.label + (", voidage 1" if self.voidage else "")

    def nusselt(self, reynolds, prandtl, voidage=1.0, *, extrapolate: bool = False):
        """Nu at (Re, Pr, voidage), each a scalar or one value per particle."""
        if self.voidage:
            return self.function(reynolds, prandtl, voidage, extrapolate=extrapolate)
        return self.function(reynolds, prandtl, extrapolate=extrapolate)

    def single_sphere(self, reynolds, prandtl):
        """Nu of one sphere (voidage 1), extrapolating where needed: the sphere CHT comparison."""
        return self.nusselt(reynolds, prandtl, 1.0, extrapolate=True)

    def check_prandtl(self, prandtl: float, extrapolate: bool = False) -> None:
        """ValueError unless Pr lies in the fitted range (or ``extrapolate``): a fluid model
        checks its fixed Pr once, when it is built."""
        low, high = self.ranges["Pr"]
        if not extrapolate and not low <= prandtl <= high:
            field = "Prandtl number c_f mu_f / lambda_f"
            raise ValidationError(field, f"{field} = {prandtl:g} is outside {self.author}'s "
                                         f"range {interval(low, high)} (pass extrapolate=True)")


#: name -> :class:`Correlation`, in the order registered
REGISTRY: dict[str, Correlation] = {}


def register(name: str, *, author: str, year: int, reference: str,
             ranges: Mapping[str, tuple[float, float]], voidage: bool = False):
    """Decorator: register a Nusselt correlation ``f(Re, Pr[, voidage], extrapolate=False)``
    once under ``name``; the function itself is returned unchanged."""
    def add(function: Callable) -> Callable:
        if name in REGISTRY:
            raise ValueError(f"correlation {name!r} is already registered")
        missing = {"Re", "Pr"} | ({"voidage"} if voidage else set())
        if not missing <= set(ranges):
            raise ValueError(f"correlation {name!r} needs fitted ranges for "
                             f"{sorted(missing)}")
        REGISTRY[name] = Correlation(name, function, author, year, reference, dict(ranges),
                                     voidage)
        return function
    return add


def names() -> tuple[str, ...]:
    """The registered correlation names."""
    return tuple(REGISTRY)


def correlation(name: str) -> Correlation:
    """The registered correlation ``name`` (ValidationError naming the registered ones)."""
    return REGISTRY[choice("correlation", name, REGISTRY)]


# ---------------------------------------------------------------------------- checks
def _check(name: str, value, low: float, high: float, extrapolate: bool,
           physical: tuple[float, float, bool] = (0.0, math.inf, True)):
    """Check the physical domain (always) and the fitted range [low, high] (unless extrapolating).

    ``physical`` = (lowest, highest, lowest included). Scalars and arrays (one value per
    particle) alike, with :mod:`pyutils.validation`'s wording; the fitted-range message names
    the first value outside it."""
    lowest, highest, closed = physical
    if np.ndim(value) == 0 and not isinstance(value, np.ndarray):
        number = in_range(name, value, lowest, highest, low_open=not closed)
        values = np.atleast_1d(number)
    else:
        array = value if isinstance(value, np.ndarray) else np.asarray(value)
        values = per_particle(name, array.ravel() if array.ndim else array, array.size,
                              lowest, highest, low_open=not closed)
        number = values.reshape(array.shape) if array.ndim else float(values[0])
    outside = (values < low) | (values > high)
    if not extrapolate and np.any(outside):
        first = float(values[np.argmax(outside)])
        raise ValidationError(name, f"{name} = {plain(first)} is outside the correlation's "
                                    f"range {interval(low, high)} (pass extrapolate=True to use "
                                    f"it anyway)")
    return number


def _result(value):
    """A float for scalar arguments, the array otherwise."""
    return float(value) if np.ndim(value) == 0 else value


@register("gunn", author="Gunn", year=1978, voidage=True,
          ranges={"Re": (0.0, 1e5), "Pr": (0.0, math.inf), "voidage": (0.35, 1.0)},
          reference="Gunn, D. J.: Transfer of heat or mass to particles in fixed and fluidised "
                    "beds. Int. J. Heat Mass Transfer 21 (1978) 467-476.")
def Nu_packed_bed_Gunn(Re, Pr, voidage, extrapolate: bool = False) -> float:
    r"""Particle-fluid Nusselt number in fixed and fluidised beds of spheres (Gunn 1978).

    .. math::
        Nu = (7 - 10\epsilon + 5\epsilon^2)(1 + 0.7 Re^{0.2} Pr^{1/3})
             + (1.33 - 2.4\epsilon + 1.2\epsilon^2) Re^{0.7} Pr^{1/3}

    Parameters
    ----------
    Re : float
        Particle Reynolds number rho_f U d_p / mu_f with the superficial (empty-bed) velocity
        U [-], 0 <= Re <= 1e5 fitted.
    Pr : float
        Fluid Prandtl number Cp_f mu_f / lambda_f [-], > 0 (gases and liquids; Gunn states no
        bound).
    voidage : float
        Bed voidage epsilon (fluid volume fraction) [-], 0.35 <= voidage <= 1 fitted; at 1 the
        formula describes a single sphere (Nu -> 2 as Re -> 0).
    extrapolate : bool
        Allow Re and voidage outside the fitted range (the physical domain is still checked).

    Returns
    -------
    Nu : float
        Nusselt number alpha d_p / lambda_f [-].

    Notes
    -----
    Fitted to fixed- and fluidised-bed data over 0.35 <= voidage <= 1 and Re up to 1e5.

    Examples
    --------
    >>> round(Nu_packed_bed_Gunn(100.0, 0.7, 0.4), 4)
    22.267
    >>> round(Nu_packed_bed_Gunn(0.0, 0.7, 1.0), 12)  # a lone sphere in still fluid
    2.0

    References
    ----------
    Gunn, D. J.: Transfer of heat or mass to particles in fixed and fluidised beds.
    Int. J. Heat Mass Transfer 21 (1978) 467-476.
    """
    Re = _check("Re", Re, 0.0, 1e5, extrapolate)
    Pr = _check("Pr", Pr, 0.0, math.inf, True, physical=(0.0, math.inf, False))
    voidage = _check("voidage", voidage, 0.35, 1.0, extrapolate, physical=(0.0, 1.0, False))
    pr_third = Pr ** (1.0 / 3.0)
    return ((7.0 - 10.0 * voidage + 5.0 * voidage**2) * (1.0 + 0.7 * Re**0.2 * pr_third)
            + (1.33 - 2.4 * voidage + 1.2 * voidage**2) * Re**0.7 * pr_third)


@register("ranz_marshall", author="Ranz-Marshall", year=1952,
          ranges={"Re": (0.0, 200.0), "Pr": (0.6, 2.7)},
          reference="Ranz, W. E., Marshall, W. R.: Evaporation from drops. Chem. Eng. Prog. 48 "
                    "(1952) 141-146 and 173-180.")
def Nu_sphere_Ranz_Marshall(Re, Pr, extrapolate: bool = False) -> float:
    r"""Nusselt number of a single sphere in forced convection (Ranz and Marshall 1952).

    .. math::
        Nu = 2 + 0.6 Re^{1/2} Pr^{1/3}

    Parameters
    ----------
    Re : float
        Sphere Reynolds number rho_f U_inf d_p / mu_f [-], 0 <= Re <= 200 fitted.
    Pr : float
        Fluid Prandtl (or, for mass transfer, Schmidt) number [-], 0.6 <= Pr <= 2.7 fitted
        (evaporating drops in air; the Schmidt numbers of their vapours).
    extrapolate : bool
        Allow Re and Pr outside the fitted range (the physical domain is still checked).

    Returns
    -------
    Nu : float
        Nusselt number alpha d_p / lambda_f [-].

    Examples
    --------
    >>> round(Nu_sphere_Ranz_Marshall(10.0, 0.7), 4)
    3.6847
    >>> Nu_sphere_Ranz_Marshall(10.0, 4.3)
    Traceback (most recent call last):
    ...
    pyutils.validation.ValidationError: Pr = 4.3 is outside the correlation's range [0.6, 2.7] (pass extrapolate=True to use it anyway)

    References
    ----------
    Ranz, W. E., Marshall, W. R.: Evaporation from drops. Chem. Eng. Prog. 48 (1952) 141-146
    and 173-180.
    """
    Re = _check("Re", Re, 0.0, 200.0, extrapolate)
    Pr = _check("Pr", Pr, 0.6, 2.7, extrapolate, physical=(0.0, math.inf, False))
    return _result(2.0 + 0.6 * np.sqrt(Re) * Pr ** (1.0 / 3.0))


@register("whitaker", author="Whitaker", year=1972,
          ranges={"Re": (3.5, 7.6e4), "Pr": (0.71, 380.0)},
          reference="Whitaker, S.: Forced convection heat transfer correlations for flow in "
                    "pipes, past flat plates, single cylinders, single spheres, and for flow in "
                    "packed beds and tube bundles. AIChE J. 18 (1972) 361-371.")
def Nu_sphere_Whitaker(Re, Pr, mu=None, muw=None, extrapolate: bool = False) -> float:
    r"""Nusselt number of a single sphere in forced convection (Whitaker 1972).

    .. math::
        Nu = 2 + (0.4 Re^{1/2} + 0.06 Re^{2/3}) Pr^{0.4} (\mu/\mu_s)^{1/4}

    Fluid properties at the free-stream temperature, mu_s at the surface temperature.

    Parameters
    ----------
    Re : float
        Sphere Reynolds number rho_f U_inf d_p / mu_f [-], 3.5 <= Re <= 7.6e4 fitted.
    Pr : float
        Fluid Prandtl number [-], 0.71 <= Pr <= 380 fitted.
    mu, muw : float, optional
        Fluid viscosity at the free-stream and at the surface temperature [Pa s]; both or
        neither; 1 <= mu/muw <= 3.2 fitted. Omitted: no viscosity correction.
    extrapolate : bool
        Allow Re, Pr and mu/muw outside the fitted range (the physical domain is still checked).

    Returns
    -------
    Nu : float
        Nusselt number alpha d_p / lambda_f [-].

    Examples
    --------
    >>> round(Nu_sphere_Whitaker(10.0, 0.71), 4)
    3.3458
    >>> round(Nu_sphere_Whitaker(1.0, 0.7, extrapolate=True), 4)
    2.3988

    References
    ----------
    Whitaker, S.: Forced convection heat transfer correlations for flow in pipes, past flat
    plates, single cylinders, single spheres, and for flow in packed beds and tube bundles.
    AIChE J. 18 (1972) 361-371.
    """
    Re = _check("Re", Re, 3.5, 7.6e4, extrapolate)
    Pr = _check("Pr", Pr, 0.71, 380.0, extrapolate, physical=(0.0, math.inf, False))
    if (mu is None) != (muw is None):
        raise ValueError("mu and muw must be given together (or neither)")
    correction = 1.0
    if mu is not None:
        mu = _check("mu", mu, 0.0, math.inf, True, physical=(0.0, math.inf, False))
        muw = _check("muw", muw, 0.0, math.inf, True, physical=(0.0, math.inf, False))
        _check("mu/muw", mu / muw, 1.0, 3.2, extrapolate, physical=(0.0, math.inf, False))
        correction = (mu / muw) ** 0.25
    return _result(2.0 + (0.4 * np.sqrt(Re) + 0.06 * Re ** (2.0 / 3.0)) * Pr**0.4 * correction)


@register("richter_nikrityuk", author="Richter-Nikrityuk", year=2012,
          ranges={"Re": (10.0, 250.0), "Pr": (0.7, 0.75)},
          reference="Richter, A., Nikrityuk, P. A.: Drag forces and heat transfer coefficients "
                    "for spherical, cuboidal and ellipsoidal particles in cross flow at "
                    "sub-critical Reynolds numbers. Int. J. Heat Mass Transfer 55 (2012) "
                    "1343-1354.")
def Nu_sphere_Richter_Nikrityuk(Re, Pr, extrapolate: bool = False) -> float:
    r"""Nusselt number of a single sphere in cross flow, fitted to DNS (Richter and Nikrityuk
    2012), the group whose DNS the paper's Fig. 2 compares with (paper ref. [36]).

    .. math::
        Nu = 1.76 + 0.55 Pr^{1/3} Re^{1/2} + 0.014 Pr^{1/3} Re^{2/3}

    The form as the project's issue quotes it; the paper itself was not at hand to check the
    coefficients and the fitted range. That range here, Re in [10, 250] and Pr in [0.7, 0.75]
    (air, the DNS's fluid), is our reading of "sub-critical Reynolds numbers" and marked
    unverified; below Re = 10 it tends to 1.76 + 0.564 Pr^(1/3) at Re = 1, not to the
    conduction limit 2. At Re 1, 10 and 50 and Pr 0.7 it gives 2.26, 3.36 and 5.38, within
    1-2 % of the project's OpenFOAM sphere (2.24, 3.35, 5.48: stages/sphere_cht.py).

    Parameters
    ----------
    Re : float
        Sphere Reynolds number rho_f U_inf d_p / mu_f [-], 10 <= Re <= 250 (unverified).
    Pr : float
        Fluid Prandtl number [-], 0.7 <= Pr <= 0.75 (air; unverified).
    extrapolate : bool
        Allow Re and Pr outside that range (the physical domain is still checked).

    Returns
    -------
    Nu : float
        Nusselt number alpha d_p / lambda_f [-].

    Examples
    --------
    >>> round(Nu_sphere_Richter_Nikrityuk(10.0, 0.7), 4)
    3.362
    >>> round(Nu_sphere_Richter_Nikrityuk(1.0, 0.7, extrapolate=True), 4)
    2.2608

    References
    ----------
    Richter, A., Nikrityuk, P. A.: Drag forces and heat transfer coefficients for spherical,
    cuboidal and ellipsoidal particles in cross flow at sub-critical Reynolds numbers. Int. J.
    Heat Mass Transfer 55 (2012) 1343-1354.
    """
    Re = _check("Re", Re, 10.0, 250.0, extrapolate)
    Pr = _check("Pr", Pr, 0.7, 0.75, extrapolate, physical=(0.0, math.inf, False))
    cube_root = Pr ** (1.0 / 3.0)
    return _result(1.76 + 0.55 * cube_root * np.sqrt(Re) + 0.014 * cube_root * Re ** (2.0 / 3.0))


def implied_prandtl(name: str, reynolds: float, nusselt: float,
                    bounds: tuple[float, float] = (1e-3, 1e3)) -> float:
    """The Prandtl number at which the registered correlation ``name`` (as a single sphere,
    extrapolating) gives ``nusselt`` at ``reynolds``; nan where no Pr in ``bounds`` does (Nu
    rises with Pr in every registered form, so the root is unique).

    >>> round(implied_prandtl("ranz_marshall", 10.0, Nu_sphere_Ranz_Marshall(10.0, 0.7)), 6)
    0.7
    """
    from scipy.optimize import brentq  # why: 0.48 s to import, for this inversion only

    single = correlation(name).single_sphere

    def gap(prandtl):
        return single(reynolds, prandtl) - nusselt

    low, high = bounds
    if gap(low) * gap(high) > 0:
        return math.nan
    return float(brentq(gap, low, high, xtol=1e-12, rtol=1e-12))


def biot_from_nusselt(nusselt, conductivity_ratio) -> float:
    """The paper's Bi = alpha d_p / lambda_p (Eq. 21) from Nu = alpha d_p / lambda_f.

    ``conductivity_ratio`` is lambda_p / lambda_f [-], > 0. Uses ``fluids.core.Biot`` with
    alpha = Nu lambda_f / d_p (the result depends only on Nu lambda_f / lambda_p).

    >>> round(biot_from_nusselt(3.35, 7.0), 6)
    0.478571
    """
    nusselt = _check("nusselt", nusselt, 0.0, math.inf, True)
    ratio = _check("conductivity_ratio", conductivity_ratio, 0.0, math.inf, True,
                   physical=(0.0, math.inf, False))
    fluid_conductivity, diameter = 1.0, 1.0
    heat_transfer_coefficient = nusselt * fluid_conductivity / diameter
    return fluids.core.Biot(heat_transfer_coefficient, diameter, ratio * fluid_conductivity)


#: label -> Nu(Re, Pr) of a single sphere (voidage 1 for a bed correlation), extrapolating
#: where needed, for every registered correlation: the comparison of the sphere_cht stage
CORRELATIONS = {entry.sphere_label: entry.single_sphere for entry in REGISTRY.values()}
