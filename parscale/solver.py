"""The batched intra-particle heat solver: Eq. 7-8 in every particle, Robin surface condition
with per-particle heat transfer coefficient, fluid temperature and extra heat rate."""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from parscale._lazy import lazy_module
from parscale.errors import DivergenceError, InputError
from parscale.grid import DEFAULT_SCHEME, discretisation
from parscale.integrators import DEFAULT_INTEGRATOR, make_integrator
from parscale.particles import Particles, per_particle

kernels = lazy_module("parscale.kernels")  # numba: loaded where a compiled step runs

_FLOAT = np.dtype(float)
_SCALARS = (float, int, np.float64)  # exact types: bool, np.bool_ and others take the slow path
#: the surface inputs: name, must be >= 0
_SURFACE = (("heat_transfer_coefficient", True), ("fluid_temperature", False),
            ("heat_rate", False))


def _shared(values: np.ndarray) -> np.ndarray:
    """A per-particle constant as the kernel takes it: one value when all particles share it."""
    values = np.ascontiguousarray(values, dtype=float)
    return values[:1].copy() if np.all(values == values[0]) else values.copy()


def _surface_input(name: str, value, count: int, nonnegative: bool, buffer: np.ndarray):
    """A surface input for the compiled step as (array for the kernel, value to keep): one value
    per particle is passed on as it is (the kernel checks it: alpha >= 0, all finite), a scalar
    is checked here and written into ``buffer`` (length 1). Only cheap checks here."""
    if type(value) is np.ndarray:
        if value.shape == (count,) and count > 1 and value.dtype == _FLOAT:
            layout = value.flags
            if layout.c_contiguous and layout.writeable:
                return value, value
    elif type(value) in _SCALARS:
        scalar = float(value)
        if math.isfinite(scalar) and (scalar >= 0.0 or not nonnegative):
            buffer[0] = scalar
            return buffer, scalar
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        scalar = float(per_particle(name, array, 1, positive=nonnegative, allow_zero=True)[0])
        buffer[0] = scalar
        return buffer, scalar
    array = per_particle(name, array, count, positive=nonnegative, allow_zero=True)
    if not (array.flags.c_contiguous and array.flags.writeable):
        array = array.copy()
    return array, array


class ParticleHeatSolver:
    """Radial temperature profiles of many particles, advanced together.

    The state is one array, nodes x particles (particles contiguous); :attr:`state` is the
    solver's live buffer, which may be written in place between steps (the coupling resets
    held particles this way) and which later steps overwrite: the compiled step updates it in
    place (BDF2: the new state goes into the buffer of the one before, two buffers take turns,
    so read :attr:`state` again after each step); copy it to keep it. The output properties
    return new arrays. A step that stops at a bad input changes nothing; one whose result
    diverges (non-finite, or beyond ten times any initial or fluid temperature) raises
    :class:`DivergenceError`, and if the compiled step had already written some blocks of
    particles the solver refuses further steps until :meth:`restore` gives it a checkpoint. Each :meth:`step` takes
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
        # the compiled one-pass step (parscale.kernels), where the integrator has one
        self._rl = _shared(self._radius_over_conductivity)
        self._iq = _shared(self._inverse_flux_scale)
        self._fs = _shared(self._flux_scale)
        self._scalars = np.zeros((3, 1))  # scalar alpha, T_f, Q as the kernel takes them
        #: (step, advanced (start, stop) particle ranges, count) after a diverging compiled
        #: step that advanced some blocks of particles; None while the state is whole
        self._partial = None

    @property
    def compiled(self) -> bool:
        """Whether :meth:`step` runs the compiled one-pass kernel (else the numpy path)."""
        return bool(getattr(self.integrator, "compiled", False))

    # ------------------------------------------------------------------ stepping
    def step(self, time_step: float, heat_transfer_coefficient=0.0, fluid_temperature=293.15,
             heat_rate=0.0) -> None:
        """Advance all particles by ``time_step`` [s] with the given surface data."""
        if not (isinstance(time_step, (int, float, np.floating)) and math.isfinite(time_step)
                and time_step > 0):
            raise InputError("time_step", f"must be a finite number > 0 s, got {time_step!r}")
        if self._partial is not None:
            self._raise_partial()
        count = self.particles.count
        if self.compiled:
            self._compiled_step(float(time_step), heat_transfer_coefficient, fluid_temperature,
                                heat_rate, count)
            return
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

    def _compiled_step(self, time_step, alpha_in, fluid_in, heat_in, count) -> None:
        """:meth:`step` in one pass (parscale.kernels), updating the state in place: source,
        step, flux bookkeeping and the checks of inputs (before anything is written: a bad
        input changes nothing) and result (per block of particles, before it is written)."""
        scalars = self._scalars
        alpha, alpha_kept = _surface_input("heat_transfer_coefficient", alpha_in, count, True,
                                           scalars[0])
        fluid, fluid_kept = _surface_input("fluid_temperature", fluid_in, count, False,
                                           scalars[1])
        heat, _ = _surface_input("heat_rate", heat_in, count, False, scalars[2])
        new, status = self.integrator.surface_step(self.state, time_step, self._kappa, self._rl,
                                                   self._iq, self._fs, alpha, fluid, heat,
                                                   self.boundary_heat, self._extra_heat,
                                                   self._bound)
        if status:
            self._reject(status, (alpha_in, fluid_in, heat_in), count, new)
        self.state = new
        self.time += time_step
        self.steps += 1
        self._last_surface = (alpha_kept, fluid_kept)

    def _reject(self, status: int, surface, count: int, new: np.ndarray):
        """Raise the error a kernel status stands for (the messages of the numpy path). A
        divergence found after the first block of particles was written leaves the solver
        partly advanced: it keeps that state and refuses further steps until :meth:`restore`."""
        if status in (kernels.BAD_INPUT, kernels.INPUT_NOT_FINITE):
            for (name, nonnegative), value in zip(_SURFACE, surface):  # names a bad input
                per_particle(name, value, count, positive=nonnegative, allow_zero=True)
            if status == kernels.BAD_INPUT:
                raise InputError("heat_transfer_coefficient", "must be >= 0")
            raise InputError("heat_transfer_coefficient, fluid_temperature, heat_rate",
                             "must be finite")
        advanced = int(self.integrator.kernel_stats[2])
        note = ""
        if advanced > 0:
            self.state = new
            self._partial = (self.steps + 1, self.integrator.advanced_blocks(count), count)
            ranges = self._partial[1]
            where = (f"stopped at particle {advanced}" if ranges == [(0, advanced)]
                     else f"advanced {advanced}")
            note = f"; the step {where} of {count}: {self._partial_text()}"
        if status == kernels.NOT_FINITE:
            self._raise_non_finite(note)
        self._raise_beyond(float(self.integrator.kernel_stats[0]), note)

    def _partial_text(self) -> str:
        step, ranges, count = self._partial
        if len(ranges) == 1 and ranges[0][0] == 0:  # the blocks before the failing one
            advanced = ranges[0][1]
            which = f"particles 0-{advanced - 1} took it, {advanced}-{count - 1} did not"
        else:  # the parallel step: threads beside a failing block went on
            took = ", ".join(f"{start}-{stop - 1}" for start, stop in ranges)
            which = f"particles {took} took it, the others did not"
        return (f"the state was partially advanced at step {step} ({which}; heat booked "
                f"likewise) and must be "
                f"restored from a checkpoint with restore() before stepping on")

    def _raise_partial(self):
        raise DivergenceError(f"{self.integrator.name}: {self._partial_text()}")

    def _raise_non_finite(self, note=""):
        raise DivergenceError(f"{self.integrator.name}: non-finite temperature after step "
                              f"{self.steps + 1} (t = {self.time:.6g} s); the integrator is "
                              f"unstable for this time step{note}")

    def _raise_beyond(self, peak, note=""):
        raise DivergenceError(f"{self.integrator.name}: temperature {peak:.4g} K beyond "
                              f"ten times any initial or fluid temperature after step "
                              f"{self.steps + 1} (t = {self.time:.6g} s); the time step "
                              f"is past the integrator's stability limit{note}")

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
            self._raise_non_finite()
        bound = max(self._bound, 10.0 * float(np.max(np.abs(fluid))))
        if heat is None or not np.any(heat):
            peak = max(float(np.max(np.abs(new[-1]))), float(np.max(np.abs(new[0]))))
            if peak > bound:
                self._raise_beyond(peak)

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
        self._partial = None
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
