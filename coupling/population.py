"""The thermal state of a changing population: one radial profile per atom of a LIGGGHTS script.

Steps 4-6 of Fig. 1 (:mod:`coupling.loop`) for the atoms of any LIGGGHTS script
(:mod:`coupling.dem.script`), where atoms are inserted, deleted and lost while the script runs.
What :mod:`coupling.states` is for the sheared beds (K states of a fixed set of particles),
:class:`PopulationState` is here: one state whose rows follow the script's atoms:

* where the side reports a :class:`~coupling.dem.script.Population`, the kept rows go on from
  their exact state, new atoms get a profile (``initial`` by id, else uniform at LIGGGHTS'
  Temp), atoms that left take their stored heat out of the ledger;
* each row's material: lambda_p of ``settings``, rho_p and c_p given there or LIGGGHTS' own
  (rmass over the sphere's volume; thermalCapacity of the type);
* the fluid model (or ParScale's surface condition, :class:`coupling.pascal_case.
  PascalBoundary`) gives alpha and T_f, and optionally a fixed heat rate;
* a pulled ``heatReset`` resets a profile before the step; the step advances every profile over
  the interval with alpha (T_f - T_s) + Q / (4 pi R^2) (Eqs. 8, 11, Q the side's contact heat);
  rows new in this call start now, not an interval ago;
* a two-way fluid gets its ``exchanged`` call with the heat each row gave.

Energy (:meth:`PopulationState.energy_ledger`), to round-off:

    stored(t) - stored(0) = from_fluid + from_liggghts + from_boundary + inserted - removed
                            + reset
"""
from __future__ import annotations

import math
import time

import numpy as np

from coupling import pascal_case as pc
from coupling.fluid_exchange import ParticleView
from parscale import ParticleHeatSolver, Particles
from parscale import kernels as parscale_kernels

#: parscale's multi-threaded step (numba threads above parscale.kernels.PARALLEL_BYTES) called
#: from inside LIGGGHTS' callback was measured 166 ms per step at 10,648 particles x 10 nodes
#: against 1.0 ms single-threaded (benchmarks/deck_overhead.py, shared 2-core machine): the
#: step runs single-threaded (the threshold is raised for the call only)
SINGLE_THREADED = True


class PopulationState:
    """One thermal state of a LIGGGHTS script's atoms. ``settings``: the particles' material
    and radial model (:class:`coupling.deck.ParticleSettings`); ``fluid``: a fluid model
    (:class:`coupling.fluid_exchange.FluidExchange`, a :class:`~coupling.pascal_case.
    PascalBoundary` for a ParScale case); ``pascal``: the case's settings (atom count and
    0/radius.json checked), or None."""

    states = 1

    def __init__(self, settings, fluid, *, pascal: pc.PascalSettings | None = None):
        self.settings = settings
        self.fluid = fluid
        self.pascal = pascal
        self._exchanged = getattr(fluid, "exchanged", None)
        self._heat_rate = getattr(fluid, "heat_rate", None)
        self._geometry = bool(getattr(fluid, "needs_geometry", True))
        self._initial = dict(settings.initial or {})
        self.used_initial: set[int] = set()
        self.solver: ParticleHeatSolver | None = None
        self.ids = np.zeros(0, dtype=np.int64)  # atom id of each row
        self.time = 0.0
        self.steps_coupled = 0
        self.exchanges = 0
        self.inserted_count = self.removed_count = 0
        self.solver_time = 0.0
        self.radius_checked = 0  # atoms listed in 0/radius.json, compared with LIGGGHTS'
        self.radius_mismatch: list[tuple[int, float, float]] = []
        self.heat = {"from_fluid": 0.0, "from_liggghts": 0.0, "from_boundary": 0.0,
                     "inserted": 0.0, "removed": 0.0, "reset": 0.0}
        self.all_gone = False  # every atom left at some point
        #: (alpha, T_f, heat rate) of the last step, for the output
        self.last_surface = (0.0, 0.0, 0.0)
        self._fluid_done = 0.0
        self._stored_start = 0.0
        self._started = False

    @property
    def surface(self) -> np.ndarray | None:
        """The rows' surface temperatures [K] (a view of parscale's state; None: no atoms)."""
        return None if self.solver is None else self.solver.state[-1]

    # ------------------------------------------------------------------ steps 4-6 of Fig. 1
    def exchange(self, interval: float, reading) -> None:
        """One exchange from a :class:`coupling.dem.script.ScriptReading`: the rows follow
        its population, then (``interval`` > 0) alpha, T_f, resets and the particle step."""
        if reading.population is not None:
            self._follow(reading.population)
        if self.solver is None or interval <= 0:
            return
        solver = self.solver
        view = ParticleView(self._getters(reading), time=self.time, interval=interval,
                            geometry=reading.geometry() if self._geometry else {}, checked=True,
                            properties=lambda name: reading.rows("fix", name))
        alpha, fluid_temperature = self.fluid.heat_transfer(view)
        fixed_rate = self._heat_rate(view) if self._heat_rate is not None else None
        self._reset(reading)
        contact, fresh = reading.contact_heat, reading.fresh
        heat_rate = contact if fixed_rate is None else contact + fixed_rate
        new_rows = np.flatnonzero(fresh) if reading.population is not None else ()
        kept_state = solver.state[:, new_rows].copy() if len(new_rows) else None
        stepping = time.perf_counter()
        before = solver.fluid_heat.copy() if self._exchanged is not None else None
        with parscale_kernels.single_threaded(SINGLE_THREADED):
            solver.step(interval, heat_transfer_coefficient=alpha,
                        fluid_temperature=fluid_temperature, heat_rate=heat_rate)
        if before is not None:  # two-way: the fluid receives what the particles gave
            self._exchanged(view, before - solver.fluid_heat, interval)
        self.solver_time += time.perf_counter() - stepping
        if kept_state is not None:  # atoms new in this call start now, not an interval ago
            solver.state[:, new_rows] = kept_state
            solver.boundary_heat[new_rows] = 0.0
            solver._extra_heat[new_rows] = 0.0
        self.heat["from_liggghts"] += reading.contact_sum * interval
        if fixed_rate is not None:
            self.heat["from_boundary"] += float(np.sum(np.broadcast_to(
                fixed_rate, fresh.shape)[~fresh])) * interval
        self.last_surface = (alpha, fluid_temperature, heat_rate)
        self.time += interval
        self.steps_coupled += reading.elapsed
        self.exchanges += 1

    def _getters(self, reading) -> dict:
        solver = self.solver
        return {"ids": lambda: self.ids,
                "positions": lambda: reading.rows("atom", "x"),
                "velocities": lambda: reading.rows("atom", "v"),
                "radii": lambda: reading.rows("atom", "radius"),
                "surface_temperature": lambda: solver.surface_temperature,
                "mean_temperature": lambda: solver.mean_temperature,
                "region": lambda: np.zeros(self.ids.size, dtype=int)}

    def _reset(self, reading) -> None:
        """``heatReset`` (pulled, where set): the whole profile at that temperature."""
        reset = reading.rows("fix", "heatReset")
        if reset is None:
            return
        rows = np.flatnonzero(reset > pc.NOT_SET)
        if rows.size:
            solver = self.solver
            before = float(solver.stored_heat[rows].sum())
            solver.state[:, rows] = solver.grid.from_temperature(
                np.broadcast_to(reset[rows], (solver.grid.nodes, rows.size)).copy())
            self.heat["reset"] += float(solver.stored_heat[rows].sum()) - before

    # ------------------------------------------------------------------ the rows follow
    def _follow(self, population) -> None:
        """The rows of ``population``: kept rows go on, new ones get a profile, gone ones
        leave the ledger with their stored heat."""
        if self.pascal is not None:
            pc.check_atom_count(self.pascal, int(population.ids.size), population.step)
        old = self.solver
        if old is not None:
            gone = ~population.kept
            if gone.any():
                self.heat["removed"] += float(old.stored_heat[gone].sum())
                self.removed_count += int(gone.sum())
            self._fluid_done += float(old.fluid_heat.sum())
        if not population.ids.size:  # every atom left (lost, deleted): wait for new ones
            self.solver, self.ids, self.all_gone = None, population.ids, True
            return
        settings, new_ids = self.settings, population.new_ids
        nodes = settings.nodes
        new_rows = slice(population.ids.size - new_ids.size, None)
        profiles = np.column_stack([self._profile_for(i, t) for i, t in zip(
            new_ids.tolist(), population.new_temperature.tolist())]) if new_ids.size \
            else np.zeros((1 if settings.scheme == "lumped" else nodes, 0))
        if settings.scheme == "lumped" and profiles.shape[1]:  # one temperature: the mean
            weights = pc.public._shell_volumes(nodes)
            profiles = (weights @ profiles / weights.sum())[None, :]
        radius = population.radius
        if self.pascal is not None and self.pascal.radius and new_ids.size:
            self.radius_checked += int(np.isin(new_ids, list(self.pascal.radius)).sum())
            self.radius_mismatch += pc.radius_mismatches(self.pascal, new_ids,
                                                         radius[new_rows])
        density = settings.density if settings.density is not None else \
            population.mass / (4.0 / 3.0 * np.pi * radius ** 3)
        heat_capacity = settings.heat_capacity if settings.heat_capacity is not None \
            else population.heat_capacity
        particles = Particles.create(int(population.ids.size), radius=radius,
                                     conductivity=settings.conductivity, density=density,
                                     heat_capacity=heat_capacity)
        kept = population.kept if old is not None else np.zeros(0, dtype=bool)
        kept_temperature = old.grid.to_temperature(old.state[:, kept]) if old is not None \
            else np.zeros((profiles.shape[0], 0))
        solver = ParticleHeatSolver(particles, nodes=nodes, scheme=settings.scheme,
                                    integrator=settings.integrator,
                                    initial_temperature=np.concatenate(
                                        [kept_temperature, profiles], axis=1))
        if old is not None:  # the kept rows continue from their exact state
            solver.state[:, :int(kept.sum())] = old.state[:, kept]
        if not self._started:
            self._stored_start = float(solver.stored_heat.sum())
            self._started = True
        else:
            self.heat["inserted"] += float(solver.stored_heat[new_rows].sum())
            self.inserted_count += int(new_ids.size)
        self.solver = solver
        self.ids = population.ids  # read-only: fluid models see it without a copy
        self.ids.setflags(write=False)

    def _profile_for(self, ident: int, temperature: float) -> np.ndarray:
        nodes = self.settings.nodes
        profile = self._initial.get(int(ident))
        if profile is not None:
            self.used_initial.add(int(ident))
            profile = np.asarray(profile, dtype=float)
            if profile.shape != (nodes,):
                raise pc.CaseError(f"initial profile of atom {ident}",
                                   f"needs {nodes} node temperatures, got {profile.shape}")
            return profile
        if not (math.isfinite(temperature) and temperature > 0):
            raise pc.CaseError(f"Temp of atom {ident}", f"LIGGGHTS gives {temperature!r} K; "
                                                       f"allowed: finite and > 0")
        return np.full(nodes, float(temperature))

    # ------------------------------------------------------------------ what the state shows
    @property
    def never_seen(self) -> list[int]:
        """Ids given an initial profile that never appeared in LIGGGHTS."""
        return sorted(set(self._initial) - self.used_initial)

    def energy_ledger(self, state: int = 0) -> dict:
        """Heat since the coupling started [J]; residual = stored change - all sources."""
        solver = self.solver
        stored = float(solver.stored_heat.sum()) if solver is not None else 0.0
        fluid = self._fluid_done + (float(solver.fluid_heat.sum()) if solver is not None
                                    else 0.0)
        heat = dict(self.heat, from_fluid=fluid)
        change = stored - self._stored_start
        sources = fluid + heat["from_liggghts"] + heat["from_boundary"] + heat["inserted"] \
            - heat["removed"] + heat["reset"]
        scale = sum(abs(v) for v in heat.values()) or 1.0
        return dict(heat, stored_change=change, residual=change - sources,
                    relative_residual=(change - sources) / scale)
