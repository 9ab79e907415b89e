"""Self-diffusion of the particles in the gradient direction y, and the convective heat flux it
predicts (paper Sect. 4.3, Figs. 10-11; pure functions, no I/O).

Forgber et al. (2017) compare q^conv with Rognon et al.'s scaling, q^conv,y ~ 1e-2 q_s tau with
tau ~ gamma_dot Pe, and explain it through "random particle motion". That motion is measured here
as the self-diffusivity D_yy of the bed spheres: the mean squared displacement in y,

    MSD(tau) = < (Y_i(t + tau) - Y_i(t))^2 >_{i, t}  ->  2 D tau   (tau >> 1 / gamma),

with Y_i the unwrapped height of particle i. The dimensionless value is D* = D / (gamma d_p^2)
(gamma the shear rate [s-1]). If particle motion is diffusive, it carries the heat of the
particles' volume-averaged temperature like a conductivity phi rho_p c_p D, so against
q_s = -lambda_p dT/dy (Eq. 15) on a linear profile

    q^conv / q_s = phi rho_p c_p D / lambda_p = 4 phi D* Pe      (Pe of Eq. 20, (d_p/2)^2 gamma / a)

(:func:`diffusive_convective_flux`). This estimate uses the particle mass m of Eq. 9 (the
convention of :mod:`pyutils.bed_fluxes`; m_eff would halve it) and holds where the mean
temperature profile over B is linear (low Bi).

:class:`DisplacementTracker` unwraps y from snapshot to snapshot (the minimum image of each step
in a box periodic in y, as the Lees-Edwards box is; a box with walls passes ``period=None``) and
keeps the cumulative displacement of each particle per sample; its state is plain JSON
(checkpoints). :func:`self_diffusivity` fits D from the window of samples the flux averages use.
"""
from __future__ import annotations

import math

import numpy as np

from pyutils.validation import positive


class DisplacementTracker:
    """Cumulative y displacement of each particle, one row per sample, by particle id.

    ``period`` [m]: the box's period in y (None: not periodic). Between two samples a particle
    must move less than half the period (the minimum image); at 0.5 strain units per sample a
    sheared bed's spheres move ~0.2 d_p."""

    def __init__(self, period: float | None = None):
        if period is not None:
            positive("period", period, unit="m")
        self.period = period
        self.ids: list[int] | None = None
        self.last: list[float] | None = None
        self.rows: list[list[float]] = []

    def __len__(self) -> int:
        return len(self.rows)

    def add(self, ids, heights) -> None:
        """One sample: particle ``ids`` and their heights y [m] (any order). The set of ids must
        stay the one of the first sample (bed spheres are neither inserted nor deleted)."""
        ids = np.asarray(ids, dtype=np.int64)
        heights = np.asarray(heights, float)
        order = np.argsort(ids, kind="stable")
        ids, heights = ids[order], heights[order]
        if self.ids is None:
            self.ids = ids.tolist()
            self.last = heights.tolist()
            self.rows.append([0.0] * ids.size)
            return
        if ids.size != len(self.ids) or np.any(ids != np.asarray(self.ids)):
            raise ValueError("DisplacementTracker.add: the particle ids changed between samples "
                             f"({len(self.ids)} tracked, {ids.size} given)")
        step = heights - np.asarray(self.last)
        if self.period is not None:
            step -= self.period * np.round(step / self.period)
        self.last = heights.tolist()
        self.rows.append((np.asarray(self.rows[-1]) + step).tolist())

    def array(self) -> np.ndarray:
        """(samples, particles) cumulative displacements [m]."""
        return np.asarray(self.rows, float).reshape(len(self.rows), -1)

    def state(self) -> dict:
        return {"period": self.period, "ids": self.ids, "last": self.last,
                "rows": [list(row) for row in self.rows]}

    @classmethod
    def from_state(cls, state: dict | None) -> "DisplacementTracker":
        tracker = cls(None)
        if state:
            tracker.period = state.get("period")
            tracker.ids, tracker.last = state.get("ids"), state.get("last")
            tracker.rows = [list(row) for row in state.get("rows", [])]
        return tracker


def mean_squared_displacement(displacements, start: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(lags in samples 1..K, MSD per lag [m2] per particle) from ``displacements`` (samples x
    particles, cumulative), every time origin from ``start`` on (K = samples left - 1). The
    second array is (K, particles): each particle's MSD averaged over its origins."""
    window = np.asarray(displacements, float)[start:]
    lags = np.arange(1, window.shape[0])
    per_particle = np.array([np.mean((window[lag:] - window[:-lag]) ** 2, axis=0)
                             for lag in lags]).reshape(lags.size, window.shape[1])
    return lags, per_particle


def self_diffusivity(times, displacements, *, start: int = 0, shear_rate: float,
                     diameter: float, min_strain: float = 1.0, max_fraction: float = 1.0 / 3.0,
                     groups: int = 8) -> dict | None:
    """D* = D_yy / (gamma d_p^2) from cumulative y displacements (samples x particles) at
    ``times`` [s]: MSD(tau) over the window from sample ``start``, fitted with a straight line
    (slope 2 D, free intercept: the short-time caging offset) over lags from ``min_strain``
    strain units up to ``max_fraction`` of the window. ``standard_error`` from ``groups``
    disjoint groups of particles fitted separately. None when the window is too short for two
    lags in that range."""
    positive("shear_rate", shear_rate, unit="s-1")
    positive("diameter", diameter, unit="m")
    times = np.asarray(times, float)[start:]
    lags, per_particle = mean_squared_displacement(displacements, start)
    if lags.size < 2:
        return None
    interval = float(np.mean(np.diff(times)))
    strain = lags * interval * shear_rate
    use = (strain >= min_strain - 1e-9) & (lags <= max(2, int(max_fraction * times.size)))
    if np.count_nonzero(use) < 2:
        return None
    tau = lags[use] * interval

    def fit(msd):
        slope, intercept = np.polyfit(tau, msd[use], 1)
        return 0.5 * slope / (shear_rate * diameter ** 2), intercept

    value, intercept = fit(per_particle.mean(axis=1))
    count = per_particle.shape[1]
    chunks = [chunk for chunk in np.array_split(np.arange(count), min(groups, count))
              if chunk.size]
    values = [fit(per_particle[:, chunk].mean(axis=1))[0] for chunk in chunks]
    error = float(np.std(values, ddof=1) / math.sqrt(len(values))) if len(values) > 1 else None
    return {"value": float(value), "standard_error": error, "particles": int(count),
            "fit_strain": [float(strain[use][0]), float(strain[use][-1])],
            "intercept_over_d2": float(intercept / diameter ** 2),
            "lag_strain": strain.tolist(),
            "msd_over_d2": (per_particle.mean(axis=1) / diameter ** 2).tolist()}


def diffusive_convective_flux(diffusivity_star, volume_fraction, peclet):
    """q^conv / q_s = 4 phi D* Pe: the convective flux of Eq. 9 that diffusive particle motion
    of D* = D / (gamma d_p^2) carries on a linear profile (this module's docstring).

    >>> round(float(diffusive_convective_flux(0.04, 0.6, 100.0)), 6)
    9.6
    """
    return 4.0 * np.asarray(volume_fraction) * np.asarray(diffusivity_star) * np.asarray(peclet)
