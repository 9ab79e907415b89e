"""Particle-fluid heat transfer correlations: Nusselt numbers for spheres and beds of spheres.

Named and documented the way ``fluids`` and ``ht`` do (``Nu_<geometry>_<Author>``): every
function gives its formula, its arguments with units, the range it was fitted on, a doctest and
the reference. Every function takes scalars or numpy arrays (one value per particle; a scalar in gives a
float out). Arguments outside their physical domain (negative Re, Pr <= 0, voidage outside
(0, 1]) always raise ValueError; arguments outside the fitted range raise too unless
``extrapolate=True`` is passed, so an extrapolation is always a visible decision.

The Nusselt number is Nu = alpha d_p / lambda_f; the paper's Biot number (Eq. 21) follows as
Bi = alpha d_p / lambda_p = Nu lambda_f / lambda_p (:func:`biot_from_nusselt`).

Neither ``ht`` (1.2) nor ``fluids`` has Gunn's bed correlation or a single-sphere forced
convection correlation (checked), hence this module; ``fluids`` supplies the dimensionless
groups.
"""
from __future__ import annotations

import math

import fluids
import numpy as np

__all__ = ["Nu_packed_bed_Gunn", "Nu_sphere_Ranz_Marshall", "Nu_sphere_Whitaker",
           "biot_from_nusselt", "CORRELATIONS"]


def _number(name: str, value):
    """``value`` as a float, or as a float array when an array is given (the correlations are
    evaluated for every particle of a bed at once)."""
    try:
        number = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not np.all(np.isfinite(number)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return float(number) if number.ndim == 0 else number


def _check(name: str, value, low: float, high: float, extrapolate: bool,
           physical: tuple[float, float, bool] = (0.0, math.inf, True)):
    """Check the physical domain (always) and the fitted range [low, high] (unless extrapolating).

    ``physical`` = (lowest, highest, lowest included). Arrays are checked element by element;
    the message names the first offending value."""
    number = _number(name, value)
    lowest, highest, closed = physical
    values = np.atleast_1d(number)
    bad = (values < lowest) | (values > highest)
    if not closed:
        bad |= values == lowest
    if np.any(bad):
        bracket = "[" if closed else "("
        shown = value if np.ndim(value) == 0 else values[np.argmax(bad)]
        raise ValueError(f"{name} must be in {bracket}{lowest:g}, {highest:g}], got {shown!r}")
    outside = (values < low) | (values > high)
    if not extrapolate and np.any(outside):
        first = float(values[np.argmax(outside)])
        raise ValueError(f"{name} = {first:g} is outside the correlation's range "
                         f"[{low:g}, {high:g}] (pass extrapolate=True to use it anyway)")
    return number


def _result(value):
    """A float for scalar arguments, the array otherwise."""
    return float(value) if np.ndim(value) == 0 else value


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
    ValueError: Pr = 4.3 is outside the correlation's range [0.6, 2.7] (pass extrapolate=True to use it anyway)

    References
    ----------
    Ranz, W. E., Marshall, W. R.: Evaporation from drops. Chem. Eng. Prog. 48 (1952) 141-146
    and 173-180.
    """
    Re = _check("Re", Re, 0.0, 200.0, extrapolate)
    Pr = _check("Pr", Pr, 0.6, 2.7, extrapolate, physical=(0.0, math.inf, False))
    return _result(2.0 + 0.6 * np.sqrt(Re) * Pr ** (1.0 / 3.0))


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


#: name -> Nu(Re, Pr) of a single sphere (voidage 1 for Gunn), extrapolating where needed:
#: the comparison of the sphere_cht stage uses these.
CORRELATIONS = {
    "Gunn (1978), voidage 1": lambda Re, Pr: Nu_packed_bed_Gunn(Re, Pr, 1.0, extrapolate=True),
    "Ranz-Marshall (1952)": lambda Re, Pr: Nu_sphere_Ranz_Marshall(Re, Pr, extrapolate=True),
    "Whitaker (1972)": lambda Re, Pr: Nu_sphere_Whitaker(Re, Pr, extrapolate=True),
}
