"""Per-particle material and size, validated once."""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from pyutils import validation


def per_particle(name: str, value, count: int, *, positive: bool = True,
                 allow_zero: bool = False) -> np.ndarray:
    """``value`` (a scalar or ``count`` numbers) as a float array of length ``count``.

    Raises :class:`InputError` naming ``name`` for a wrong length, NaN/inf, or a value outside
    the allowed range (> 0, or >= 0 with ``allow_zero``; any finite value unless ``positive``):
    :func:`pyutils.validation.per_particle`, which checks arrays in one or two passes without
    temporaries (this runs on every coupling step for every particle).
    """
    if positive:
        return validation.per_particle(name, value, count, 0.0, low_open=not allow_zero)
    return validation.per_particle(name, value, count, -math.inf)


@dataclasses.dataclass(frozen=True)
class Particles:
    """Radius R [m], conductivity lambda_p [W/m/K], density rho_p [kg/m^3] and heat capacity
    c_p [J/kg/K] of every particle (constant within a particle, may differ between them)."""

    radius: np.ndarray
    conductivity: np.ndarray
    density: np.ndarray
    heat_capacity: np.ndarray

    @classmethod
    def create(cls, count: int, radius, conductivity, density, heat_capacity) -> "Particles":
        validation.integer("count", count, 1)  # number of particles
        return cls(per_particle("radius", radius, count),
                   per_particle("conductivity", conductivity, count),
                   per_particle("density", density, count),
                   per_particle("heat_capacity", heat_capacity, count))

    @property
    def count(self) -> int:
        return self.radius.size

    @property
    def diffusivity(self) -> np.ndarray:
        """a = lambda_p / (rho_p c_p), paper Eq. 7 [m^2/s]."""
        return self.conductivity / (self.density * self.heat_capacity)

    @property
    def volume(self) -> np.ndarray:
        return 4.0 / 3.0 * np.pi * self.radius**3

    @property
    def surface_area(self) -> np.ndarray:
        return 4.0 * np.pi * self.radius**2

    @property
    def heat_capacity_total(self) -> np.ndarray:
        """m c_p of each particle [J/K]."""
        return self.density * self.heat_capacity * self.volume

    def biot(self, heat_transfer_coefficient) -> np.ndarray:
        """Bi = alpha d_p / lambda_p, paper Eq. 21."""
        return np.asarray(heat_transfer_coefficient) * 2.0 * self.radius / self.conductivity

    def fourier(self, time) -> np.ndarray:
        """Fo = a t / R^2 (the radius-based Fourier number of Crank's series)."""
        return self.diffusivity * np.asarray(time) / self.radius**2
