"""Where alpha and T_f of every particle come from: one interface for every fluid model.

The coupling loop (:class:`coupling.bed.CoupledBed`) asks a :class:`FluidExchange` once per
coupling step for the heat transfer coefficient alpha [W m-2 K-1] and the fluid temperature
T_f [K] of each coupled particle (paper Eq. 11, q_trans = alpha (T_s - T_f)) and never looks at
how they were obtained. Three kinds plug in the same way:

* :class:`ConstantExchange`: fixed alpha and T_f (the paper's sheared bed, Sect. 2 and 4:
  alpha = Bi lambda_p / d_p from Eq. 21, T_f = (T_top + T_bot)/2);
* :class:`CorrelationExchange`: a registered Nusselt correlation
  (:mod:`pyutils.correlations`, e.g. ``correlation="gunn"``: Gunn's Nu(Re, Pr, voidage)) with
  the *local* voidage of the slab of the bed that holds each particle (:func:`slab_voidage`);
  :class:`GunnExchange` is the Gunn one;
* a fluid model with its own temperature field, e.g. :class:`coupling.fluid.FluidColumn`,
  which implements the interface itself: ``heat_transfer`` and, for two-way coupling,
  ``exchanged(particles, heat_to_fluid, interval)``, which the loop calls after the particle
  step with the heat [J] each particle gave the fluid.

``particles`` is a :class:`ParticleView`: its fields are computed only when a model reads
them, so a constant model costs nothing per step. Under MPI only the fields a model lists in
its ``fields`` attribute are gathered (all of them when it has none).
"""
from __future__ import annotations

import math
from typing import Callable, Protocol, runtime_checkable

import numpy as np

from pyutils import correlations
from pyutils.validation import in_range, positive

__all__ = ["ParticleView", "FluidExchange", "ConstantExchange", "CorrelationExchange",
           "GunnExchange", "slab_voidage"]


class ParticleView:
    """Read-only, lazily evaluated particle data for one coupling step; rows are the solver's
    rows (one per coupled particle). Fields: ``ids``, ``positions`` (n x 3) [m],
    ``velocities`` (n x 3) [m s-1], ``radii`` [m], ``surface_temperature``,
    ``mean_temperature`` [K], ``region`` (+1 A, 0 B, -1 C); plus ``time`` [s], ``interval``
    (the coupling interval n dt) [s] and ``geometry`` (dict: box_lengths (L_x, L_y, L_z),
    bed_limits (y of the inner wall faces), region_b_bounds). ``property(name)``: a per-atom
    property a LIGGGHTS script declares (``fix property/atom``, e.g. heatFluid), per row, or
    None where the DEM side has none of that name."""

    FIELDS = ("ids", "positions", "velocities", "radii", "surface_temperature",
              "mean_temperature", "region")

    def __init__(self, getters: dict[str, Callable[[], np.ndarray]], *, time: float,
                 interval: float, geometry: dict, checked: bool = False,
                 properties: Callable[[str], np.ndarray | None] | None = None):
        if not checked:  # (a coupling loop passes the getters it has checked before)
            unknown = set(getters) - set(self.FIELDS)
            if unknown:
                raise ValueError(f"unknown particle field(s) {sorted(unknown)}; known: "
                                 f"{self.FIELDS}")
        self._getters = getters
        self._cache: dict[str, np.ndarray] = {}
        self.time = time
        self.interval = interval
        self.geometry = geometry
        self._properties = properties

    def property(self, name: str) -> np.ndarray | None:
        """The per-atom property ``name`` of the DEM side per row (None: not declared)."""
        return None if self._properties is None else self._properties(name)

    def __getattr__(self, name: str) -> np.ndarray:
        if name in ParticleView.FIELDS:
            cache = self.__dict__["_cache"]
            if name not in cache:
                getters = self.__dict__["_getters"]
                if name not in getters:
                    raise AttributeError(f"particle field {name!r} is not provided here")
                value = getters[name]()
                if not (isinstance(value, np.ndarray) and not value.flags.writeable):
                    value = np.array(value)  # a copy the model cannot write through
                    value.setflags(write=False)
                cache[name] = value
            return cache[name]
        raise AttributeError(name)


@runtime_checkable
class FluidExchange(Protocol):
    """What the coupling loop needs from a fluid: alpha and T_f per particle."""

    def heat_transfer(self, particles: ParticleView):
        """(heat_transfer_coefficient [W m-2 K-1] >= 0, fluid_temperature [K] > 0), each a
        scalar or one value per particle row. Optional companion (two-way coupling):
        ``exchanged(particles, heat_to_fluid, interval)`` with the heat [J] per row."""
        ...


class ConstantExchange:
    """The same alpha and T_f for every particle (paper Sect. 4)."""

    fields: tuple[str, ...] = ()

    def __init__(self, heat_transfer_coefficient: float, fluid_temperature: float):
        self.heat_transfer_coefficient = positive("heat_transfer_coefficient",
                                                  heat_transfer_coefficient, allow_zero=True,
                                                  unit="W m-2 K-1")
        self.fluid_temperature = positive("fluid_temperature", fluid_temperature, unit="K")

    @classmethod
    def from_case(cls, case) -> "ConstantExchange":
        """alpha = Bi lambda_p / d_p (Eq. 21) and T_f = (T_top + T_bot)/2 of a
        :class:`liggghts.case.ShearedBedCase`."""
        return cls(case.heat_transfer_coefficient, case.fluid_temperature)

    def heat_transfer(self, particles: ParticleView):
        return self.heat_transfer_coefficient, self.fluid_temperature

    def __repr__(self) -> str:
        return (f"ConstantExchange(heat_transfer_coefficient={self.heat_transfer_coefficient!r},"
                f" fluid_temperature={self.fluid_temperature!r})")


def slab_voidage(y, radii, edges, cross_section: float) -> np.ndarray:
    """Voidage (fluid volume fraction) of each slab [edges[k], edges[k+1]] of a box with
    horizontal area ``cross_section`` [m2], from the exact volume of every sphere (centre
    height ``y``, radius ``radii``) inside each slab: spherical segments, int pi (R^2 - z^2) dz.
    Clipped to [0, 1].

    >>> slab_voidage([0.5], [0.5], [0.0, 1.0], 1.0).round(6).tolist()  # d = 1 sphere in 1 m3
    [0.476401]
    """
    y = np.asarray(y, float)[:, None]
    radius = np.broadcast_to(np.asarray(radii, float), y.shape[:1])[:, None]
    edges = np.asarray(edges, float)
    if edges.ndim != 1 or edges.size < 2 or np.any(np.diff(edges) <= 0):
        raise ValueError("edges must be an increasing 1-D array of at least two slab limits")
    positive("cross_section", cross_section, unit="m2")
    low = np.clip(edges[None, :-1] - y, -radius, radius)
    high = np.clip(edges[None, 1:] - y, -radius, radius)

    def primitive(z):
        return math.pi * (radius ** 2 * z - z ** 3 / 3.0)

    solid = (primitive(high) - primitive(low)).sum(axis=0)
    return np.clip(1.0 - solid / (cross_section * np.diff(edges)), 0.0, 1.0)


class CorrelationExchange:
    """alpha_i = Nu(Re, Pr, epsilon_i) lambda_f / d_i with a registered correlation
    (:func:`pyutils.correlations.correlation`; Nu = alpha d / lambda_f, so Bi = Nu lambda_f /
    lambda_p, Eq. 21), the local voidage epsilon_i of the slab (``slab_diameters`` mean
    diameters thick, across the periodic box) holding particle i, and a fixed fluid
    temperature. Re and Pr are fixed (the correlation's fitted range is checked here).

    A bed correlation is fitted down to some voidage (Gunn: 0.35); slabs of a dense bed can fall
    below it, so epsilon is clipped to [``lowest_voidage``, 1] (default: the fitted lower end; a
    stated choice, not extrapolation). A single-sphere correlation ignores the voidage.
    """

    fields = ("positions", "radii")

    def __init__(self, fluid_conductivity: float, reynolds: float, prandtl: float,
                 fluid_temperature: float, *, correlation: str = "gunn",
                 slab_diameters: float = 2.0, lowest_voidage: float | None = None):
        self.correlation = correlations.correlation(correlation)
        self.fluid_conductivity = positive("fluid_conductivity", fluid_conductivity,
                                           unit="W m-1 K-1")
        self.reynolds = positive("reynolds", reynolds, allow_zero=True)
        self.prandtl = positive("prandtl", prandtl)
        self.fluid_temperature = positive("fluid_temperature", fluid_temperature, unit="K")
        self.slab_diameters = positive("slab_diameters", slab_diameters)
        fitted = self.correlation.ranges.get("voidage", (0.0, 1.0))[0]
        if lowest_voidage is None:
            lowest_voidage = fitted
        try:
            self.lowest_voidage = in_range("lowest_voidage", lowest_voidage, fitted, 1.0,
                                           high_open=True)
        except ValueError as error:
            if not self.correlation.voidage:
                raise
            raise type(error)(error.field, f"{error} ({self.correlation.author}'s fitted range "
                                           f"starts at {fitted:g})") from None
        self.correlation.nusselt(self.reynolds, self.prandtl, self.lowest_voidage)  # Re, Pr
        self.last_voidage: np.ndarray | None = None

    def nusselt(self, voidage) -> np.ndarray:
        """Nu at each voidage (evaluated once per distinct slab value)."""
        voidage = np.clip(np.asarray(voidage, float), self.lowest_voidage, 1.0)
        unique, inverse = np.unique(voidage, return_inverse=True)
        values = np.array([self.correlation.nusselt(self.reynolds, self.prandtl, e)
                           for e in unique])
        return values[inverse].reshape(voidage.shape)

    def heat_transfer(self, particles: ParticleView):
        low, high = particles.geometry["bed_limits"]
        lengths = particles.geometry["box_lengths"]
        radii = particles.radii
        thickness = self.slab_diameters * 2.0 * float(np.mean(radii))
        slabs = max(int(round((high - low) / thickness)), 1)
        edges = np.linspace(low, high, slabs + 1)
        y = particles.positions[:, 1]
        voidage = slab_voidage(y, radii, edges, lengths[0] * lengths[2])
        index = np.clip(np.searchsorted(edges, y, side="right") - 1, 0, slabs - 1)
        self.last_voidage = voidage
        return (self.nusselt(voidage)[index] * self.fluid_conductivity / (2.0 * radii),
                self.fluid_temperature)


class GunnExchange(CorrelationExchange):
    """:class:`CorrelationExchange` with Gunn's correlation (Gunn 1978), the default."""

    def __init__(self, fluid_conductivity: float, reynolds: float, prandtl: float,
                 fluid_temperature: float, *, slab_diameters: float = 2.0,
                 lowest_voidage: float = 0.35):
        super().__init__(fluid_conductivity, reynolds, prandtl, fluid_temperature,
                         correlation="gunn", slab_diameters=slab_diameters,
                         lowest_voidage=lowest_voidage)
