"""The coupling's life, once, in the order of the paper's Fig. 1.

Forgber et al. (2017), Sect. 2.3, Fig. 1: the DEM is the master; every n DEM steps the
particles' heat is advanced on what the DEM gives. :class:`CouplingLoop` is that life,
whatever the DEM side (:mod:`coupling.dem`) and however many thermal states ride on one
trajectory (:mod:`coupling.states`):

1. initialise (:meth:`~CouplingLoop.start`: the DEM side opens, or resumes from its restart;
   the thermal states are built, or restored);
2. the DEM advances n steps (:meth:`DemSide.run`, which calls the loop back);
3. read ids, positions and contacts (:class:`coupling.dem.side.Reading`);
4. the fluid gives alpha and T_f (each state's model);
5. the particles step (one parscale batch for all states, contact heat of Eq. 10 on the
   shared contacts);
6. the regions A and C are held;
7. the surface temperatures are written back to a DEM side that conducts itself (LIGGGHTS'
   rough-wall bed: :attr:`DemSide.conducts`, one state); on the others they stay with the
   states (the contact heat is computed here, once per state, from the contact list);
8. checkpoint (:meth:`~CouplingLoop.checkpoint_parts`, between advances);
9. finish (:meth:`~CouplingLoop.close`).

Steps 3-7 are :meth:`~CouplingLoop.exchange`; nothing else in the loop knows which DEM runs.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np

from coupling.dem.side import DemSide, Reading
from coupling.options import CouplingOptions, checked_steps, run_chunks
from coupling.states import (MultirateStates, ThermalStates, case_list, fluid_fields,
                             fluid_models)
from liggghts.deck import TYPE_BED, TYPE_WALL_BOTTOM, TYPE_WALL_TOP

#: the fluid model fields that need the particles' motion from the DEM every coupling step
MOTION_FIELDS = {"positions", "velocities", "radii"}


@dataclasses.dataclass
class CoupledSnapshot:
    """All particles at one time, rows sorted by atom id (rank 0). Atoms without a profile
    (the rough-wall layers, types 2, 3) have surface = centre = mean = their held temperature;
    ``profiles`` only for the coupled particles."""

    step: int
    time: float
    ids: np.ndarray
    types: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    radii: np.ndarray
    masses: np.ndarray
    surface_temperature: np.ndarray
    centre_temperature: np.ndarray
    mean_temperature: np.ndarray
    profile_ids: np.ndarray  # ids of the coupled particles, order of the profile columns
    profiles: np.ndarray  # (nodes, coupled particles) node temperatures [K]
    node_radius: np.ndarray  # r/R of the profile nodes
    ledger: dict


class CouplingLoop:
    """Fig. 1 between a :class:`~coupling.dem.side.DemSide` and K thermal states.

    ``cases``: the states' cases (one mechanics); ``side``: the DEM side (not started);
    ``options``: :class:`coupling.options.CouplingOptions` (coupling_interval n, nodes,
    scheme, integrator); ``fluid``: None, one model, or one per state; ``resume``: the parts
    of a :mod:`coupling.checkpoint` to go on from. A context manager (start, close).

    ``states``: the thermal state built by the caller instead of the cases' (a LIGGGHTS
    script's changing population, :class:`coupling.population.PopulationState`, with its own
    fluid model; ``case`` None); ``on_exchange(reading)``: called after every exchange (a
    driver's writer: a script's time folders and progress lines).

    ``state_intervals``: the DEM steps between two steps of each state (multiples of the
    loop's coupling_interval n, which is how often the loop reads the DEM;
    :class:`coupling.states.MultirateStates`); None: every state every n steps.

    Under MPI (a side with ``rank``) the thermal states live on rank 0; elsewhere the
    snapshots and ledgers are None."""

    def __init__(self, case, side: DemSide, *, options: CouplingOptions | None = None,
                 fluid=None, resume: dict | None = None, states=None, on_exchange=None,
                 state_intervals=None):
        self.options = options if options is not None else CouplingOptions()
        if not isinstance(self.options, CouplingOptions):
            raise ValueError("options must be a coupling.options.CouplingOptions")
        self._conducts = bool(getattr(side, "conducts", False))
        #: the side runs its own script (coupling.dem.script): drive() instead of advance()
        self._drives = bool(getattr(side, "drives", False))
        self._given_states = states
        if states is None:  # K thermal states of the cases' mechanics (coupling.states)
            self.cases = case_list(case)
            self.case = self.cases[0]
            self._fluids = fluid_models(self.cases, fluid)  # checked before anything starts
            if self._conducts and len(self.cases) > 1:
                raise ValueError(f"case: {len(self.cases)} thermal states on a DEM side that "
                                 f"conducts itself ({type(side).__name__}: between one set "
                                 f"of surface temperatures); give one case")
            self._motion = bool(fluid_fields(self._fluids) & MOTION_FIELDS)
            self._intervals = state_intervals
            if self._intervals is not None:
                if self._conducts:
                    raise ValueError(f"state_intervals: {type(side).__name__} conducts "
                                     f"itself between one set of surface temperatures; it "
                                     f"couples its one state every coupling_interval steps")
                self._intervals = MultirateStates.check(  # checked before anything starts
                    state_intervals, len(self.cases), self.options.coupling_interval)
                if len(set(self._intervals)) == 1 and \
                        self._intervals[0] == self.options.coupling_interval:
                    self._intervals = None  # one rate: the plain batch (the same numbers)
        else:  # a state built by the caller (a script's population: coupling.population)
            self.cases, self.case, self._fluids, self._motion = [], case, [], False
            self._intervals = None
            if state_intervals is not None:
                raise ValueError("state_intervals: only for the thermal states the loop "
                                 "builds from cases")
        self.side = side
        self._resume = resume
        self._on_exchange = on_exchange
        self.states = None
        self._started = False
        self.step_count = 0
        self.coupling_count = 0
        self._coupling_time = 0.0

    # ================================================================== 1. initialise
    @property
    def interval(self) -> float:
        """Coupling interval n dt [s]."""
        return self.options.coupling_interval * self.case.time_step

    @property
    def rank(self) -> int:
        return int(getattr(self.side, "rank", 0))

    def start(self) -> "CouplingLoop":
        resume = self._resume
        self.side.start(None if resume is None else resume["dem_restart"])
        try:
            if self.rank == 0:
                self._start_states(resume)
            if self._conducts and not self._drives:  # the DEM conducts from the states'
                # surfaces from step one (a script's first reading maps its atoms: interval 0)
                self.side.write(self.states.surface if self.rank == 0 else None)
            #: DEM steps before the side began counting (a resumed run's)
            self._steps_before = self.step_count - self.side.steps
            self._started = True
        except BaseException:
            self.side.close()
            raise
        return self

    def _start_states(self, resume: dict | None) -> None:
        if self._given_states is not None:
            self.states = self._given_states
            return
        heights = self.side.heights if resume is None \
            else np.array(resume["bed"]["heights"], float)
        if self._intervals is None:
            self.states = ThermalStates(self.cases, self.side.count, self.side.radius,
                                        heights, options=self.options, fluids=self._fluids)
        else:  # each state at its own interval (one batch per interval)
            self.states = MultirateStates(self.cases, self.side.count, self.side.radius,
                                          heights, options=self.options, fluids=self._fluids,
                                          intervals=self._intervals,
                                          base=self.options.coupling_interval)
        self.states.geometry = self.side.geometry
        if getattr(self.side, "profile_ids", None) is not None:
            self.states.ids = np.asarray(self.side.profile_ids)
        if resume is not None:
            bed = resume["bed"]
            self.states.restore(resume["solver"], bed)
            self.step_count, self.coupling_count = int(bed["step_count"]), \
                int(bed["coupling_count"])

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # ================================================================== 2. the DEM advances
    def advance(self, steps: int) -> None:
        """``steps`` DEM steps (a multiple of the coupling interval n), coupling every n."""
        n = self.options.coupling_interval
        steps = checked_steps(steps, n)
        if self._drives:
            raise RuntimeError(f"{type(self.side).__name__} runs its own script: drive() it")
        if not self._started:
            raise RuntimeError("the bed is not started (call start() or use it in a with "
                               "block)")
        for block in run_chunks(steps, n):
            try:
                self.side.run(block, n, self.exchange, self._motion)
            finally:
                self.step_count = self._steps_before + self.side.steps

    def drive(self) -> None:
        """A side that drives (a LIGGGHTS script's own ``run`` commands): the whole script,
        the side calling the exchange back every couple_every DEM steps."""
        if not self._started:
            raise RuntimeError("the loop is not started (call start() or use it in a with "
                               "block)")
        try:
            self.side.drive(self.exchange)
        finally:
            self.step_count = self.side.steps

    def couple(self) -> None:
        """One coupling step: n DEM steps, then steps 3-7 of Fig. 1."""
        self.advance(self.options.coupling_interval)

    # ================================================================== 3-7. the exchange
    def exchange(self, reading: Reading) -> None:
        """Steps 3-7 of Fig. 1 for every thermal state, after the DEM advanced n steps."""
        started = time.perf_counter()
        interval = self.interval if reading.interval is None else reading.interval
        self.states.exchange(interval, reading)
        self.coupling_count += 1
        if self._conducts:
            self.side.write(self.states.surface, self.states.solver)
        if self._on_exchange is not None:  # a writer of the driver's (a script's output)
            self._on_exchange(reading)
        self._coupling_time += time.perf_counter() - started

    @property
    def timings(self) -> dict:
        """Wall seconds: ``dem`` (the DEM side's steps), ``coupling`` (steps 4-7 here, all
        states), ``contacts`` (finding the contact list, step 3), ``ipc`` (what else the
        side spends to hand over its readings: messages, copies, waking up)."""
        side = self.side.timings
        return {"dem": side["dem"], "coupling": self._coupling_time,
                "contacts": side["contacts"],
                "ipc": max(side["exchange"] - self._coupling_time - side["contacts"], 0.0)}

    # ================================================================== what the states show
    @property
    def solver(self):
        """The parscale batch of every state's particles (rows k N + i); states at their own
        intervals are one batch per interval: ask them by state (snapshots, ledgers)."""
        if isinstance(self.states, MultirateStates):
            raise AttributeError("solver: the states step at their own intervals, one batch "
                                 "each; read a state's snapshot() or energy_ledger(state)")
        return self.states.solver

    @property
    def region_rows(self) -> np.ndarray:
        """Thermal region of every particle at the last coupling step (+1 A, 0 B, -1 C)."""
        return self.states.region(0)

    @property
    def alpha_rows(self) -> np.ndarray:
        """alpha [W m-2 K-1] of every particle row of state 0 at the last coupling step."""
        return self.states.alpha_of(0)

    def energy_ledger(self, state: int = 0) -> dict | None:
        """Heat since start [J] of ``state`` (:meth:`coupling.states.ThermalStates.
        energy_ledger`; None off rank 0)."""
        return None if self.states is None else self.states.energy_ledger(state)

    def snapshot(self, state: int = 0) -> CoupledSnapshot | None:
        """Every particle by atom id: the DEM side's mechanics and the temperatures and
        radial profiles of ``state`` (None off rank 0; call on every rank)."""
        return self.snapshots([state])[0]

    def snapshots(self, states=None) -> list[CoupledSnapshot | None]:
        """One :class:`CoupledSnapshot` per state (all by default), sharing one reading of
        the mechanics (its arrays are shared, read-only); call on every rank."""
        motion = self.side.motion()
        if self.states is None:  # off rank 0 (the side gathered to rank 0)
            return [None] * (len(self.cases) if states is None else len(states))
        for array in (motion.positions, motion.velocities, motion.radii, motion.masses):
            array.setflags(write=False)
        ids = np.arange(1, motion.radii.size + 1)
        types = np.full(ids.size, TYPE_BED) if motion.types is None else motion.types
        rows = ids - 1 if motion.profile_ids is None else motion.profile_ids - 1
        profile_ids = rows + 1
        node_radius = self.states.node_radius.copy()
        snaps = []
        for state in (range(self.states.states) if states is None else states):
            temperatures, case = self.states.temperatures(state), self.cases[state]
            fields = {}
            for name in ("surface", "centre", "mean"):
                if rows.size == ids.size:
                    fields[name] = temperatures[name]
                    continue
                values = np.where(types == TYPE_WALL_TOP, case.temperature_top,
                                  np.where(types == TYPE_WALL_BOTTOM,
                                           case.temperature_bottom, 0.0))
                values[rows] = temperatures[name]
                fields[name] = values
            snaps.append(CoupledSnapshot(
                self.step_count, self.step_count * self.case.time_step, ids, types,
                motion.positions, motion.velocities, motion.radii, motion.masses,
                fields["surface"], fields["centre"], fields["mean"], profile_ids,
                temperatures["profiles"], node_radius, self.energy_ledger(state)))
        return snaps

    # ================================================================== 8. checkpoint
    def checkpoint_parts(self) -> dict:
        """What :mod:`coupling.checkpoint` stores, between advances: the DEM side's restart
        (after which it continues exactly as a resume would), parscale's state of every
        thermal state and the accumulators."""
        restart = self.side.checkpoint()
        solver, accumulators = self.states.checkpoint()
        accumulators.update(step_count=self.step_count, coupling_count=self.coupling_count)
        return {"dem_restart": restart, "solver": solver, "bed": accumulators}

    # ================================================================== 9. finish
    def close(self) -> None:
        self._started = False
        self.side.close()
