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
7. the surface temperatures stay with the states: the DEM side never sees them (the contact
   heat is computed here, once per state, from the contact list);
8. checkpoint (:meth:`~CouplingLoop.checkpoint_parts`, between advances);
9. finish (:meth:`~CouplingLoop.close`).

Steps 3-7 are :meth:`~CouplingLoop.exchange`; nothing else in the loop knows which DEM runs.
"""
from __future__ import annotations

import time

import numpy as np

from coupling.bed import CoupledSnapshot, CouplingOptions, checked_steps, run_chunks
from coupling.dem.side import DemSide, Reading
from coupling.states import ThermalStates, case_list, fluid_models

#: the fluid model fields that need the particles' motion from the DEM every coupling step
MOTION_FIELDS = {"positions", "velocities", "radii"}


class CouplingLoop:
    """Fig. 1 between a :class:`~coupling.dem.side.DemSide` and K thermal states.

    ``cases``: the states' cases (one mechanics); ``side``: the DEM side (not started);
    ``options``: :class:`coupling.bed.CouplingOptions` (coupling_interval n, nodes, scheme,
    integrator); ``fluid``: None, one model, or one per state; ``resume``: the parts of a
    :mod:`coupling.checkpoint` to go on from. A context manager (start, close)."""

    def __init__(self, case, side: DemSide, *, options: CouplingOptions | None = None,
                 fluid=None, resume: dict | None = None):
        self.cases = case_list(case)
        self.case = self.cases[0]
        self.options = options if options is not None else CouplingOptions()
        if not isinstance(self.options, CouplingOptions):
            raise ValueError("options must be a coupling.bed.CouplingOptions")
        self._fluids = fluid_models(self.cases, fluid)  # checked before anything starts
        self.side = side
        self._resume = resume
        self.states: ThermalStates | None = None
        self.step_count = 0
        self.coupling_count = 0
        self._coupling_time = 0.0

    # ================================================================== 1. initialise
    @property
    def interval(self) -> float:
        """Coupling interval n dt [s]."""
        return self.options.coupling_interval * self.case.time_step

    def start(self) -> "CouplingLoop":
        resume = self._resume
        self.side.start(None if resume is None else resume["dem_restart"])
        try:
            heights = self.side.heights if resume is None \
                else np.array(resume["bed"]["heights"], float)
            self.states = ThermalStates(self.cases, self.side.count, self.side.radius, heights,
                                        options=self.options, fluids=self._fluids)
            self.states.geometry = self.side.geometry
            self._motion = bool(self.states.fields & MOTION_FIELDS)
            if resume is not None:
                bed = resume["bed"]
                self.states.restore(resume["solver"], bed)
                self.step_count, self.coupling_count = int(bed["step_count"]), \
                    int(bed["coupling_count"])
            #: DEM steps before the side began counting (a resumed run's)
            self._steps_before = self.step_count - self.side.steps
        except BaseException:
            self.side.close()
            raise
        return self

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # ================================================================== 2. the DEM advances
    def advance(self, steps: int) -> None:
        """``steps`` DEM steps (a multiple of the coupling interval n), coupling every n."""
        n = self.options.coupling_interval
        steps = checked_steps(steps, n)
        if self.states is None:
            raise RuntimeError("the bed is not started (call start() or use it in a with "
                               "block)")
        for block in run_chunks(steps, n):
            try:
                self.side.run(block, n, self.exchange, self._motion)
            finally:
                self.step_count = self._steps_before + self.side.steps

    def couple(self) -> None:
        """One coupling step: n DEM steps, then steps 3-7 of Fig. 1."""
        self.advance(self.options.coupling_interval)

    # ================================================================== 3-7. the exchange
    def exchange(self, reading: Reading) -> None:
        """Steps 3-7 of Fig. 1 for every thermal state, after the DEM advanced n steps."""
        started = time.perf_counter()
        self.states.exchange(self.interval, reading.heights, reading.first, reading.second,
                             reading.distance, reading.motion)
        self.coupling_count += 1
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
        """The parscale batch of every state's particles (rows k N + i)."""
        return self.states.solver

    @property
    def region_rows(self) -> np.ndarray:
        """Thermal region of every particle at the last coupling step (+1 A, 0 B, -1 C)."""
        return self.states.region(0)

    @property
    def alpha_rows(self) -> np.ndarray:
        """alpha [W m-2 K-1] of every particle row of state 0 at the last coupling step."""
        return self.states.alpha_rows[self.states.block(0)]

    def energy_ledger(self, state: int = 0) -> dict:
        return self.states.energy_ledger(state)

    def snapshot(self, state: int = 0) -> CoupledSnapshot:
        """Every particle by atom id (row + 1): the DEM side's mechanics and the temperatures
        and radial profiles of ``state``."""
        return self.snapshots([state])[0]

    def snapshots(self, states=None) -> list[CoupledSnapshot]:
        """One :class:`~coupling.bed.CoupledSnapshot` per state (all by default), sharing
        one reading of the mechanics (its arrays are shared, read-only)."""
        motion = self.side.motion()
        for array in (motion.positions, motion.velocities, motion.radii, motion.masses):
            array.setflags(write=False)
        ids = np.arange(1, self.side.count + 1)
        types = np.ones(ids.size, dtype=int)
        node_radius = self.states.solver.node_radius.copy()
        snaps = []
        for state in (range(self.states.states) if states is None else states):
            temperatures = self.states.temperatures(state)
            snaps.append(CoupledSnapshot(
                self.step_count, self.step_count * self.case.time_step, ids, types,
                motion.positions, motion.velocities, motion.radii, motion.masses,
                temperatures["surface"], temperatures["centre"], temperatures["mean"], ids,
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
        self.side.close()
