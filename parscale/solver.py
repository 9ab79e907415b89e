"""The batched intra-particle heat solver: Eq. 7-8 in every particle, Robin surface condition
with per-particle heat transfer coefficient, fluid temperature and extra heat rate."""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from parscale.errors import DivergenceError, InputError
from parscale.grid import DEFAULT_SCHEME, discretisation
from parscale.integrators import DEFAULT_INTEGRATOR, make_integrator
from parscale.particles import Particles, per_particle


class ParticleHeatSolver:
    """Radial temperature profiles of many particles, advanced together.

    The state is one array, nodes x particles (particles contiguous); :attr:`state` is the
    solver's live buffer (reused by later steps: copy it to keep it), the output properties
    return new arrays. Each :meth:`step` takes
    the surface data of the coming step, per particle or shared:

    * ``heat_transfer_coefficient`` alpha [W/m^2/K] >= 0,
    * ``fluid_temperature`` T_f [K],
    * ``heat_rate`` Q [W], extra heat into the particle through its surface (contact conduction
      from the DEM arrives this way), any sign,

    so that the surface flux density into the particle is q = alpha (T_f - T_s) + Q/(4 pi R^2).

    >>> particles = Particles.create(1, radius=5e-3, conductivity=1.0, density=1000.0,
    ...                              heat_capacity=300.0)
    >>> solver = ParticleHeatSolver(particles, nodes=25, initial_temperature=800.0)
    >>> solver.advance(2.0, 0.01, heat_transfer_coefficient=100.0, fluid_temperature=300.0)
    >>> round(float(solver.surface_temperature[0]), 3)  # Crank series: 614.053 K
    614.054
    """

    def __init__(self, particles: Particles, nodes: int = 10, scheme: str = DEFAULT_SCHEME,
                 integrator: str = DEFAULT_INTEGRATOR, initial_temperature=293.15,
                 **integrator_options):
        self.particles = particles
        self.grid = discretisation(scheme, nodes)
        self.integrator = make_integrator(integrator, self.grid, **integrator_options)
        count = particles.count
        initial = np.asarray(initial_temperature, dtype=float)
        if initial.ndim <= 1:
            initial = np.broadcast_to(per_particle("initial_temperature", initial, count),
                                      (self.grid.nodes, count))
        elif initial.shape != (self.grid.nodes, count):
            raise InputError("initial_temperature", f"needs a scalar, {count} values or a "
                                                    f"{self.grid.nodes} x {count} array, got "
                                                    f"shape {initial.shape}")
        if not np.all(np.isfinite(initial)) or np.any(initial <= 0):
            raise InputError("initial_temperature", "must be finite and > 0 K")
        self.state = np.ascontiguousarray(self.grid.from_temperature(np.asarray(initial)))
        self.time = 0.0
        self.steps = 0
        #: cumulative heat into each particle through its surface [J], the integrator's quadrature
        self.boundary_heat = np.zeros(count)
        self._extra_heat = np.zeros(count)  # cumulative int Q dt [J]
        self._last_surface = None  # (alpha, T_f) of the last step, for surface_heat_rate
        self._restored_heat_rate = np.zeros(count)
        self._kappa = particles.diffusivity / particles.radius**2
        self._flux_scale = 4.0 * np.pi * particles.radius * particles.conductivity  # W per (K)
        self._inverse_flux_scale = 1.0 / self._flux_scale
        self._radius_over_conductivity = particles.radius / particles.conductivity
        self._area = particles.surface_area
        self._bound = 10.0 * float(np.max(np.abs(initial)))

    # ------------------------------------------------------------------ stepping
    def step(self, time_step: float, heat_transfer_coefficient=0.0, fluid_temperature=293.15,
             heat_rate=0.0) -> None:
        """Advance all particles by ``time_step`` [s] with the given surface data."""
        if not (isinstance(time_step, (int, float, np.floating)) and math.isfinite(time_step)
                and time_step > 0):
            raise InputError("time_step", f"must be a finite number > 0 s, got {time_step!r}")
        count = self.particles.count
        alpha = per_particle("heat_transfer_coefficient", heat_transfer_coefficient, count,
                             allow_zero=True)
        fluid = per_particle("fluid_temperature", fluid_temperature, count, positive=False)
        no_heat = np.ndim(heat_rate) == 0 and float(heat_rate) == 0.0
        heat = None if no_heat else per_particle("heat_rate", heat_rate, count, positive=False)
        biot_radius = alpha * self._radius_over_conductivity
        source = biot_radius * fluid
        if heat is not None:
            source += heat * self._inverse_flux_scale
        new, flux_integral = self.integrator.step(self.state, float(time_step), self._kappa,
                                                  biot_radius, source)
        self._guard(new, fluid, heat)
        self.state = new
        self.time += float(time_step)
        self.steps += 1
        self.boundary_heat += self._flux_scale * flux_integral  # (BDF2 keeps flux_integral)
        if heat is not None:
            self._extra_heat += heat * time_step
        self._last_surface = (alpha, fluid)

    def advance(self, duration: float, time_step: float, **surface) -> None:
        """Advance by ``duration`` in equal steps no longer than ``time_step`` (surface data
        held constant)."""
        if not (math.isfinite(duration) and duration >= 0):
            raise InputError("duration", f"must be a finite number >= 0 s, got {duration!r}")
        if duration == 0:
            return
        steps = max(1, math.ceil(duration / time_step - 1e-9))
        for _ in range(steps):
            self.step(duration / steps, **surface)

    def _guard(self, new: np.ndarray, fluid: np.ndarray, heat: np.ndarray) -> None:
        """Stop instead of carrying NaN or runaway values (e.g. an unstable explicit step).
        One pass: a NaN or inf anywhere makes the sum non-finite; an unstable mode shows at the
        surface and centre rows, which the bound checks."""
        if not math.isfinite(float(new.sum())):
            raise DivergenceError(f"{self.integrator.name}: non-finite temperature after step "
                                  f"{self.steps + 1} (t = {self.time:.6g} s); the integrator is "
                                  f"unstable for this time step")
        bound = max(self._bound, 10.0 * float(np.max(np.abs(fluid))))
        if heat is None or not np.any(heat):
            peak = max(float(np.max(np.abs(new[-1]))), float(np.max(np.abs(new[0]))))
            if peak > bound:
                raise DivergenceError(f"{self.integrator.name}: temperature {peak:.4g} K beyond "
                                      f"ten times any initial or fluid temperature after step "
                                      f"{self.steps + 1} (t = {self.time:.6g} s); the time step "
                                      f"is past the integrator's stability limit")

    # ------------------------------------------------------------------ restarts
    def checkpoint(self) -> dict:
        """Everything needed to continue this run identically (numbers and arrays only)."""
        data = dict(state=self.state.copy(), time=self.time, steps=self.steps,
                    boundary_heat=self.boundary_heat.copy(), extra_heat=self._extra_heat.copy(),
                    surface_heat_rate=self.surface_heat_rate.copy())
        data.update({f"integrator_{key}": value
                     for key, value in self.integrator.history().items()})
        return data

    def restore(self, data: Mapping) -> None:
        """Continue from a :meth:`checkpoint` of a solver with the same particles and grid."""
        state = np.array(data["state"], dtype=float)
        if state.shape != self.state.shape:
            raise InputError("checkpoint", f"state of shape {state.shape} does not fit this "
                                           f"solver ({self.state.shape})")
        self.state = np.ascontiguousarray(state)
        self.time = float(data["time"])
        self.steps = int(data["steps"])
        self.boundary_heat = np.array(data["boundary_heat"], dtype=float)
        self._extra_heat = np.array(data["extra_heat"], dtype=float)
        self._last_surface = None
        self._restored_heat_rate = np.array(data["surface_heat_rate"], dtype=float)
        self.integrator.restore_history({key[len("integrator_"):]: value
                                         for key, value in data.items()
                                         if key.startswith("integrator_")})

    # ------------------------------------------------------------------ outputs
    @property
    def fluid_heat(self) -> np.ndarray:
        """Cumulative heat exchanged with the fluid, 4 pi R^2 int alpha (T_f - T_s) dt [J]: the
        boundary heat less the extra heat rate's part, int Q dt."""
        return self.boundary_heat - self._extra_heat

    @property
    def surface_heat_rate(self) -> np.ndarray:
        """Fluid exchange rate at the end of the last step, 4 pi R^2 alpha (T_f - T_s) [W]."""
        if self._last_surface is None:  # no step yet, or just restored from a checkpoint
            return self._restored_heat_rate.copy()
        alpha, fluid = self._last_surface
        return self._area * alpha * (fluid - self.state[-1])

    @property
    def temperature(self) -> np.ndarray:
        """Node temperatures, nodes x particles [K] (r = 0 first)."""
        return self.grid.to_temperature(self.state)

    @property
    def node_radius(self) -> np.ndarray:
        """Node radii r/R (nodes,)."""
        return self.grid.node_radius

    @property
    def surface_temperature(self) -> np.ndarray:
        return self.state[-1].copy()

    @property
    def centre_temperature(self) -> np.ndarray:
        return self.grid.centre_temperature(self.state)

    @property
    def mean_temperature(self) -> np.ndarray:
        """Volume-averaged temperature [K], consistent with :attr:`stored_heat`."""
        return self.grid.mean_temperature(self.state)

    @property
    def stored_heat(self) -> np.ndarray:
        """Heat content relative to 0 K, 4 pi rho c_p R^3 (w @ y) [J] (the conserved quantity)."""
        p = self.particles
        return 4.0 * np.pi * p.density * p.heat_capacity * p.radius**3 \
            * (self.grid.heat_weights @ self.state)
