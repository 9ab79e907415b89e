"""K thermal states on one DEM trajectory: steps 4-6 of Fig. 1 for all of them at once.

Forgber et al. (2017) Sect. 2.3: the heat never acts on the mechanics (no thermal expansion,
no temperature-dependent contact law), so points that differ only in what the heat sees share
their DEM trajectory bit for bit. A :class:`ThermalStates` holds K such states of the same
particles, as one parscale batch of K x N rows (row k N + i is particle i in state k), so that
one compiled kernel call steps all of them:

* each state has its own case (Pe through c_p, Eq. 20; Bi through alpha, Eq. 21; T_top, T_bot,
  T_f, the start profile, the thickness of A and C, lambda_p), its own fluid model, radial
  profiles, ledger and contact heat;
* the contacts are shared: one list of pairs per coupling step, conductance lambda_k g_ij
  (Eq. 10 with the contact radius of LAMMPS' ``heat radius``: :func:`coupling.kernels.
  contact_conductance`; or, ``contact_law = "area"``, proportional to A_co and equal to Eq. 10
  at the case's reference overlap), contact heat Q = sum_j lambda_k g_ij (T_j - T_i) between
  the surface temperatures the states had at the start of the interval (explicit over the coupling
  interval, exactly antisymmetric, so heat only moves);
* the numerics (nodes, scheme, integrator) are those of one :class:`coupling.options.
  CouplingOptions` for all states (one batch).

Energy, per state (asserted in tests/coupling/test_ensemble.py):

    sum_i [H_i(t) - H_i(0)] = heat from A + heat from C + heat from the fluid   (round-off)

A state run in an ensemble is the same state run alone on the same trajectory: the rows of a
batch never mix (tests: within 1e-9 relative; measured bit for bit).
"""
from __future__ import annotations

import math

import numpy as np

from coupling import exchange, kernels
from coupling.fluid_exchange import ConstantExchange, ParticleView
from liggghts.case import ShearedBedCase
from liggghts.deck import initial_temperature
from parscale import ParticleHeatSolver, Particles
from parscale import kernels as parscale_kernels

#: parscale's step single-threaded (parscale.kernels.single_threaded): a sweep runs one
#: trajectory per core, and numba's threads of two such processes on two cores spun for CPU
#: (two K = 21 ensembles: 21 min of CPU each without reaching 1e6 DEM steps, against ~0.6 ms
#: a step single-threaded; coupling.deck measured the same inside LIGGGHTS' callback)
SINGLE_THREADED = True


def case_list(case) -> list[ShearedBedCase]:
    """``case`` (one :class:`~liggghts.case.ShearedBedCase` or a list of them, one per
    thermal state) as a list; ValueError naming the argument otherwise."""
    cases = list(case) if isinstance(case, (list, tuple)) else [case]
    if not cases or not all(isinstance(item, ShearedBedCase) for item in cases):
        raise ValueError(f"case must be a liggghts.case.ShearedBedCase (or a non-empty list "
                         f"of them, one per thermal state), got {type(case)}")
    return cases


def fluid_models(cases, fluid) -> list:
    """One fluid model per state of ``cases``: ``fluid`` None (each case's constant alpha and
    T_f, :meth:`~coupling.fluid_exchange.ConstantExchange.from_case`), one model for every
    state, or a list of one per state (None there too); ValueError naming the argument."""
    models = list(fluid) if isinstance(fluid, (list, tuple)) else [fluid] * len(cases)
    if len(models) != len(cases):
        raise ValueError(f"fluid: {len(models)} models for {len(cases)} thermal states "
                         f"(give one per state, or None)")
    models = [model if model is not None else ConstantExchange.from_case(case)
              for model, case in zip(models, cases)]
    for model in models:
        if not callable(getattr(model, "heat_transfer", None)):
            raise ValueError("fluid must provide heat_transfer(particles) -> (alpha, T_f) "
                             "(see coupling.fluid_exchange.FluidExchange)")
    return models


def fluid_fields(models) -> set:
    """The particle fields the fluid ``models`` read (:attr:`ParticleView.FIELDS` for a model
    that does not say)."""
    return set().union(*(set(getattr(model, "fields", ParticleView.FIELDS)) for model in models))


class ThermalStates:
    """The thermal states ``cases`` (:func:`case_list`: cases of one mechanics) of ``count``
    particles of ``radius`` [m] (one value or one per particle), each starting from its
    case's profile at ``heights`` [m] (liggghts.deck.initial_temperature), with ``fluids``
    (:func:`fluid_models`: one model per state). ``options``: a
    :class:`coupling.options.CouplingOptions` (nodes, scheme, integrator)."""

    def __init__(self, cases, count: int, radius, heights, *, options, fluids):
        self.cases = list(cases)
        cases = self.cases
        self.states = len(cases)
        self.count = int(count)
        self.fluids = list(fluids)
        self.fields = fluid_fields(self.fluids)
        self._constant = all(type(fluid) is ConstantExchange for fluid in self.fluids)
        self._exchanged = [getattr(fluid, "exchanged", None) for fluid in self.fluids]
        self.radius = np.broadcast_to(np.asarray(radius, float), (self.count,)).copy()
        rows = self.states * self.count

        def per_row(name):
            return np.repeat([float(getattr(case, name)) for case in cases], self.count)

        self.conductivity = np.array([case.thermal_conductivity for case in cases])
        particles = Particles.create(rows, radius=np.tile(self.radius, self.states),
                                     conductivity=per_row("thermal_conductivity"),
                                     density=per_row("particle_density"),
                                     heat_capacity=per_row("heat_capacity"))
        heights = np.asarray(heights, float)
        start = np.concatenate([initial_temperature(case, heights) for case in cases])
        self.solver = ParticleHeatSolver(particles, nodes=options.nodes, scheme=options.scheme,
                                         integrator=options.integrator,
                                         initial_temperature=start)
        grid = self.solver.grid
        self._unit_state = grid.from_temperature(np.ones((grid.nodes, 1)))[:, 0].copy()
        self._unit_content = float(grid.heat_weights @ self._unit_state)
        #: stored heat per unit w . y, per row (kernels.hold)
        self._heat_per_content = (4.0 * math.pi * particles.density * particles.heat_capacity
                                  * particles.radius ** 3)
        self.heights = heights.copy()
        self._bounds = [tuple(case.region_b_bounds) for case in cases]
        self._shared_bounds = len(set(self._bounds)) == 1
        self._tops = [np.empty(self.count, np.int64) for _ in cases]
        self._bottoms = [np.empty(self.count, np.int64) for _ in cases]
        self._held = [(self._tops[k][:0], self._bottoms[k][:0]) for k in range(self.states)]
        self._offset_buffer = np.empty(self.count, np.int64)
        self.contact_rows = np.zeros(rows)
        self.alpha_rows = np.zeros(rows)
        self._contact_totals = np.zeros(self.states)
        # the contact laws: row 0 Eq. 10 as printed, one row per area law's reference overlap
        self._reference_overlaps = sorted({case.contact_reference_overlap
                                           * case.particle_diameter for case in cases
                                           if case.contact_law == "area"})
        self._law = np.array([0 if case.contact_law == "sqrt_area" else 1
                              + self._reference_overlaps.index(case.contact_reference_overlap
                                                               * case.particle_diameter)
                              for case in cases], dtype=np.int64)
        self._conductance = np.zeros((1 + len(self._reference_overlaps), 0))
        self._fluid_rows = np.repeat([float(getattr(fluid, "fluid_temperature",
                                                    case.fluid_temperature))
                                      for fluid, case in zip(self.fluids, cases)], self.count)
        self._alpha_state = np.array([fluid.heat_transfer_coefficient if self._constant
                                      else 0.0 for fluid in self.fluids])
        self.hold_heat = np.zeros((self.states, 2))  # [k] = (from A, from C) [J]
        self._held_top = np.array([case.temperature_top for case in cases], float)
        self._held_bottom = np.array([case.temperature_bottom for case in cases], float)
        self.contact_heat_total = np.zeros(self.states)
        self.stored_start = self.state_sum(self.solver.stored_heat)
        self.fluid_start = self.state_sum(self.solver.fluid_heat)
        self.time = 0.0
        #: what fluid models see: the box (the DEM side's geometry) and the rows' atom ids
        self.geometry = {}
        self.ids = np.arange(1, self.count + 1)

    # ------------------------------------------------------------------ rows of a state
    @property
    def surface(self) -> np.ndarray:
        """State 0's surface temperatures by row (a view of parscale's state): what a DEM
        side that conducts itself gets written back (one state)."""
        return self.solver.state[-1, :self.count]

    def block(self, state: int) -> slice:
        """The batch rows of ``state``."""
        if not 0 <= state < self.states:
            raise IndexError(f"state = {state} is outside 0..{self.states - 1}")
        return slice(state * self.count, (state + 1) * self.count)

    def state_sum(self, values: np.ndarray) -> np.ndarray:
        """Per-row values summed per state, (K,)."""
        return np.asarray(values, float).reshape(self.states, self.count).sum(axis=1)

    def held(self, state: int) -> tuple[np.ndarray, np.ndarray]:
        """Particle rows (0..N-1) in A and in C of ``state`` at the last coupling step."""
        return self._held[state]

    def region(self, state: int = 0) -> np.ndarray:
        """Thermal region of every particle at the last coupling step (+1 A, 0 B, -1 C)."""
        return exchange.region_of(self.heights, self._bounds[state])

    # ------------------------------------------------------------------ steps 4-6 of Fig. 1
    def exchange(self, interval: float, reading) -> None:
        """One coupling interval [s] for every state from a :class:`coupling.dem.side.
        Reading`: regions from its heights, contact heat on its pairs (or, from a side that
        conducts itself, its ``contact_heat``: one state), alpha and T_f from each fluid
        model, the particle step, A and C held."""
        heights = self.heights = reading.heights
        for k in range(self.states):  # the regions A and C (one pass when all share them)
            if k and self._shared_bounds:
                self._held[k] = self._held[0]
                continue
            low, high = self._bounds[k]
            tops, bottoms = kernels.held_rows(heights, low, high, self._tops[k],
                                              self._bottoms[k])
            self._held[k] = (self._tops[k][:tops], self._bottoms[k][:bottoms])
        if reading.contact_heat is None:
            self._contact_heat(interval, reading.first, reading.second, reading.distance)
        else:  # the DEM conducted (one state): its heat, and what held its own A and C
            top, bottom = reading.held_heat
            self.contact_rows[:] = reading.contact_heat
            self.hold_heat[0] += (top, bottom)
            self.contact_heat_total[0] += float(reading.contact_heat.sum()) * interval \
                - top - bottom
        alpha, fluid_temperature = self._fluid(interval, reading.motion)
        before = (self.solver.fluid_heat.copy() if any(self._exchanged) else None)
        with parscale_kernels.single_threaded(SINGLE_THREADED):
            self.solver.step(interval, heat_transfer_coefficient=alpha,
                             fluid_temperature=fluid_temperature, heat_rate=self.contact_rows)
        if before is not None:  # two-way: each fluid receives what its state gave
            given = before - self.solver.fluid_heat
            for k, exchanged in enumerate(self._exchanged):
                if exchanged is not None:
                    exchanged(self._views[k], given[self.block(k)], interval)
        self.time += interval
        self._hold()

    def _contact_heat(self, interval: float, first, second, distance) -> None:
        """Q per row of every state on the shared pairs (Eq. 10, or the area law), between
        the surface temperatures at the start of the interval."""
        pairs = first.size
        if self._conductance.shape[1] < pairs:
            self._conductance = np.empty((self._conductance.shape[0],
                                          max(pairs, 2 * self._conductance.shape[1])))
        conductance = self._conductance
        kernels.contact_conductance(first, second, distance, pairs, self.radius,
                                    conductance[0])
        for law, reference in enumerate(self._reference_overlaps, start=1):  # area laws
            kernels.area_law(first, second, distance, pairs, self.radius, reference,
                             conductance[0], conductance[law])
        state = self.solver.state
        kernels.contact_heat_states(first, second, conductance, self._law, pairs, state[-1],
                                    self.count, self.conductivity, self.contact_rows,
                                    self._contact_totals)
        self.contact_heat_total += self._contact_totals * interval

    def _fluid(self, interval: float, motion: dict):
        """alpha (0 in A and C: the paper cools B only) and T_f per row, from each model."""
        alpha = self.alpha_rows
        if self._constant and self._shared_bounds:  # one compiled pass for the batch
            top, bottom = self._held[0]
            kernels.alpha_states(self._alpha_state, self.count, top, top.size, bottom,
                                 bottom.size, alpha)
            return alpha, self._fluid_rows
        if self._constant:
            for k in range(self.states):
                alpha[self.block(k)] = self._alpha_state[k]
            self._zero_held(alpha)
            return alpha, self._fluid_rows
        fluid_rows = self._fluid_rows
        self._views = []
        for k, model in enumerate(self.fluids):
            view = self.particle_view(k, interval, motion)
            self._views.append(view)
            value, temperature = model.heat_transfer(view)
            for name, given in (("heat_transfer_coefficient", value),
                                ("fluid_temperature", temperature)):
                if np.ndim(given) and np.shape(given) != (self.count,):
                    raise ValueError(f"the fluid model returned {name} of shape "
                                     f"{np.shape(given)}; expected a scalar or {self.count} "
                                     f"values (one per coupled particle)")
            alpha[self.block(k)] = value
            fluid_rows[self.block(k)] = temperature
        self._zero_held(alpha)
        return alpha, fluid_rows

    def _zero_held(self, alpha: np.ndarray) -> None:
        for k, (top, bottom) in enumerate(self._held):
            offset = k * self.count
            alpha[top + offset] = 0.0
            alpha[bottom + offset] = 0.0

    def _hold(self) -> None:
        """Reset A to T_top and C to T_bot (whole profile) in every state; book the heat:
        stored heat at the held temperature minus stored heat before (kernels.hold)."""
        state, weights = self.solver.state, self.solver.grid.heat_weights
        if self._shared_bounds:  # one compiled call for the batch (the same sums)
            top, bottom = self._held[0]
            kernels.hold_states(state, top, top.size, bottom, bottom.size, self.count,
                                self._held_top, self._held_bottom, weights, self._unit_state,
                                self._unit_content, self._heat_per_content, self.hold_heat)
            return
        rows = self._offset_buffer
        for k, case in enumerate(self.cases):
            for side, (held, temperature) in enumerate(zip(
                    self._held[k], (case.temperature_top, case.temperature_bottom))):
                if held.size:
                    kernels.offset_rows(held, held.size, k * self.count, rows)
                    self.hold_heat[k, side] += kernels.hold(
                        state, rows, held.size, temperature, weights, self._unit_state,
                        self._unit_content, self._heat_per_content)

    # ------------------------------------------------------------------ what a state shows
    def particle_view(self, state: int, interval: float, motion: dict) -> ParticleView:
        """State ``state``'s particles as its fluid model sees them (positions, velocities
        and radii when the DEM side sent them: ``motion``)."""
        block, solver = self.block(state), self.solver
        getters = {"ids": lambda: self.ids,
                   "surface_temperature": lambda: solver.state[-1, block],
                   "mean_temperature": lambda: solver.mean_temperature[block],
                   "region": lambda: self.region(state)}
        for name in ("positions", "velocities", "radii"):
            if name in motion:
                getters[name] = (lambda values: (lambda: values))(motion[name])
        return ParticleView(getters, time=self.time, interval=interval, geometry=self.geometry)

    @property
    def node_radius(self) -> np.ndarray:
        """r/R of the profile nodes."""
        return self.solver.node_radius

    def alpha_of(self, state: int) -> np.ndarray:
        """alpha [W m-2 K-1] of every particle of ``state`` at the last coupling step."""
        return self.alpha_rows[self.block(state)]

    def temperatures(self, state: int) -> dict:
        """Surface, centre and mean temperatures [K] and profiles (nodes x N) of ``state``."""
        block, solver = self.block(state), self.solver
        return {"surface": solver.state[-1, block].copy(),
                "centre": solver.centre_temperature[block],
                "mean": solver.mean_temperature[block],
                "profiles": solver.temperature[:, block]}

    def energy_ledger(self, state: int = 0) -> dict:
        """Heat since start [J] of ``state``: stored change, from A (top), from C (bottom),
        from the fluid, the sum of all contact heat, and the residual stored - (top + bottom
        + fluid), which is round-off."""
        block = self.block(state)
        stored = float(self.solver.stored_heat[block].sum() - self.stored_start[state])
        fluid = float(self.solver.fluid_heat[block].sum() - self.fluid_start[state])
        top, bottom = (float(value) for value in self.hold_heat[state])
        scale = abs(top) + abs(bottom) + abs(fluid)
        residual = exchange.energy_residual(stored, top, bottom, fluid)
        return {"stored_change": stored, "from_top": top, "from_bottom": bottom,
                "from_fluid": fluid, "contact_sum": float(self.contact_heat_total[state]),
                "residual": residual,
                "relative_residual": residual / scale if scale > 0 else 0.0}

    # ------------------------------------------------------------------ checkpoint
    def checkpoint(self) -> tuple[dict, dict]:
        """(parscale's checkpoint, the accumulators), numbers and arrays only."""
        return self.solver.checkpoint(), {
            "heights": self.heights.copy(), "hold_heat": self.hold_heat.copy(),
            "contact_heat_total": self.contact_heat_total.copy(),
            "stored_start": self.stored_start.copy(), "fluid_start": self.fluid_start.copy(),
            "time": self.time}

    def restore(self, solver: dict, accumulators: dict) -> None:
        self.solver.restore(solver)
        self.heights = np.array(accumulators["heights"], float)
        self.hold_heat = np.array(accumulators["hold_heat"], float).reshape(self.states, 2)
        for name in ("contact_heat_total", "stored_start", "fluid_start"):
            setattr(self, name, np.array(accumulators[name], float).reshape(self.states))
        self.time = float(accumulators["time"])


class MultirateStates:
    """K thermal states of one trajectory, each coupled at its own interval: state k every
    ``intervals[k]`` DEM steps (each a multiple of the loop's ``base`` interval n), so a state
    whose scene allows a long interval (:func:`coupling.recommend.coupling_interval`) does not
    step at the pace of the ensemble's most demanding one.

    The states of one interval are one :class:`ThermalStates` batch (one kernel call); at the
    loop's j-th exchange (every n steps) the batch of interval r n steps when j is a multiple
    of r, over (r n) dt, on that exchange's reading. A state so is the state run alone at its
    own interval on the same trajectory: the same readings (the contacts at the same steps),
    the same interval, the same arithmetic (tests: within 1e-9 relative). What the loop and
    the measurement read (ledgers, temperatures, regions) is addressed by the state's index
    as in :class:`ThermalStates`; the sampling plan must fall on every state's interval
    (:func:`coupling.measure.sampling_plan`)."""

    def __init__(self, cases, count: int, radius, heights, *, options, fluids, intervals,
                 base: int):
        self.cases = list(cases)
        self.states = len(self.cases)
        self.count = int(count)
        intervals = self.check(intervals, self.states, base)
        self.intervals = intervals
        self.base = int(base)
        self.time_step = float(self.cases[0].time_step)
        self._groups = []  # (ratio r, state indices, ThermalStates)
        self._where = [None] * self.states  # state -> (group, index in it)
        for value in sorted(set(intervals)):
            members = [k for k in range(self.states) if intervals[k] == value]
            batch = ThermalStates([self.cases[k] for k in members], count, radius, heights,
                                  options=options, fluids=[fluids[k] for k in members])
            for local, k in enumerate(members):
                self._where[k] = (len(self._groups), local)
            self._groups.append((value // self.base, members, batch))
        self.exchanges = 0  # the loop's exchanges so far (every n DEM steps)

    @staticmethod
    def check(intervals, states: int, base: int) -> list[int]:
        """``intervals`` as integers; ValueError naming the field unless there is one per
        state, each a multiple of ``base`` (the loop's coupling_interval)."""
        values = list(intervals)
        if len(values) != states:
            raise ValueError(f"state_intervals: {len(values)} intervals for {states} thermal "
                             f"states (give one per state)")
        for value in values:
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                    or value < base or value % base:
                raise ValueError(f"state_intervals: {value!r} is not a whole multiple of the "
                                 f"loop's coupling_interval {base} DEM steps; allowed: "
                                 f"{base}, {2 * base}, {3 * base}, ...")
        return [int(value) for value in values]

    def _batch(self, state: int) -> tuple[ThermalStates, int]:
        if not 0 <= state < self.states:
            raise IndexError(f"state = {state} is outside 0..{self.states - 1}")
        group, local = self._where[state]
        return self._groups[group][2], local

    # ------------------------------------------------------------------ the loop's side
    @property
    def geometry(self) -> dict:
        return self._groups[0][2].geometry

    @geometry.setter
    def geometry(self, value: dict) -> None:
        for _, _, batch in self._groups:
            batch.geometry = value

    @property
    def ids(self) -> np.ndarray:
        return self._groups[0][2].ids

    @ids.setter
    def ids(self, value) -> None:
        for _, _, batch in self._groups:
            batch.ids = value

    @property
    def node_radius(self) -> np.ndarray:
        return self._groups[0][2].solver.node_radius

    def exchange(self, interval: float, reading) -> None:
        """The loop's exchange (every n DEM steps): each batch whose interval r n has passed
        steps over (r n) dt on this reading (``interval``, the loop's n dt, is not used: the
        batch's interval is computed as a state alone computes it)."""
        self.exchanges += 1
        for ratio, _, batch in self._groups:
            if self.exchanges % ratio == 0:
                batch.exchange(ratio * self.base * self.time_step, reading)

    # ------------------------------------------------------------------ what a state shows
    def region(self, state: int = 0) -> np.ndarray:
        batch, local = self._batch(state)
        return batch.region(local)

    def alpha_of(self, state: int) -> np.ndarray:
        batch, local = self._batch(state)
        return batch.alpha_of(local)

    def temperatures(self, state: int) -> dict:
        batch, local = self._batch(state)
        return batch.temperatures(local)

    def energy_ledger(self, state: int = 0) -> dict:
        batch, local = self._batch(state)
        return batch.energy_ledger(local)

    # ------------------------------------------------------------------ checkpoint
    def checkpoint(self) -> tuple[dict, dict]:
        """Each batch's (parscale, accumulators) under ``g<i>.``, and the exchange count."""
        solver, accumulators = {}, {"exchanges": self.exchanges,
                                    "heights": self._groups[0][2].heights.copy()}
        for index, (_, _, batch) in enumerate(self._groups):
            parts, sums = batch.checkpoint()
            solver.update({f"g{index}.{key}": value for key, value in parts.items()})
            accumulators.update({f"g{index}.{key}": value for key, value in sums.items()})
        return solver, accumulators

    def restore(self, solver: dict, accumulators: dict) -> None:
        for index, (_, _, batch) in enumerate(self._groups):
            prefix = f"g{index}."
            batch.restore({key[len(prefix):]: value for key, value in solver.items()
                           if key.startswith(prefix)},
                          {key[len(prefix):]: value for key, value in accumulators.items()
                           if key.startswith(prefix)})
        self.exchanges = int(accumulators["exchanges"])
