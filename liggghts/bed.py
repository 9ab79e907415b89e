"""The sheared-bed driver: LIGGGHTS in-process, regions A/C and fluid cooling from Python.

Every DEM step :meth:`ShearedBed.advance` (i) resets the temperature of the particles in region
A (top, y >= y_B_high) to T_top and in region C (bottom) to T_bot, booking the energy this
injects, (ii) writes the fluid heat source -alpha S_i (T_i - T_f) (Eqs. 11, 21) into heatSource
for region B (0 elsewhere), booking the heat given to the fluid, then (iii) runs one step. All of
it acts on each rank's local atoms, so it is the same serially and on an mpi4py communicator.

Energy bookkeeping (exact up to round-off, conduction conserves energy):
    E(t) - E(0) = clamp_top + clamp_bottom - transferred
with E = sum m c_p T over all particles; :meth:`energy_ledger` returns the four terms.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from liggghts.case import ShearedBedCase
from liggghts.deck import TYPE_BED, render_deck
from liggghts.engine import Liggghts


@dataclasses.dataclass
class Snapshot:
    """All particles at one time, rows sorted by atom id (gathered on rank 0)."""

    step: int
    time: float  # [s] since start
    ids: np.ndarray
    types: np.ndarray
    positions: np.ndarray  # (n, 3) [m]
    velocities: np.ndarray  # (n, 3) [m s-1]
    radii: np.ndarray  # [m]
    masses: np.ndarray  # [kg]
    temperatures: np.ndarray  # [K]
    heat_flux: np.ndarray  # heatFlux of heat/gran (conduction) [W]
    ledger: dict  # energy_ledger() at this time [J]


class ShearedBed:
    """Build, pre-flight and drive the sheared bed of ``case`` in ``directory``."""

    def __init__(self, case: ShearedBedCase, directory: str | Path, *, comm=None,
                 heat: bool = True, fluid_cooling: bool = True, log: bool = False,
                 initial_temperature=None):
        """``fluid_cooling=False`` leaves heatSource of region B to the caller (the coupling
        layer writes it, e.g. from an intra-particle solver, in :meth:`advance`'s callback);
        the ledger then books what the caller wrote as "transferred" (minus its sum x dt).
        ``initial_temperature(y) -> T`` [m -> K], if given, replaces the case's starting profile
        inside region B (e.g. a measured steady profile of a softer run); A/C stay clamped."""
        case.require_printed_contact_law("the rough-wall LIGGGHTS bed")
        self.case = case
        self.fluid_cooling = fluid_cooling
        self.directory = Path(directory)
        self.comm = comm
        self.heat = heat
        self.log = log
        self.engine: Liggghts | None = None
        self.step_count = 0
        self._clamp_top = 0.0
        self._clamp_bottom = 0.0
        self._transferred = 0.0
        self._energy_start = 0.0
        self.initial_temperature = initial_temperature

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> "ShearedBed":
        """Write the deck (rank 0), pre-flight it, open LIGGGHTS, set the start temperatures."""
        rank = 0 if self.comm is None else self.comm.Get_rank()
        if rank == 0:
            deck, packing = render_deck(self.case, self.directory, heat=self.heat)
        else:
            deck, packing = None, None
        if self.comm is not None:
            deck, packing = self.comm.bcast((deck, packing), root=0)
        self.engine = Liggghts(self.comm, log=(self.directory / "log.liggghts") if self.log
                               else None)
        self.engine.open_deck(deck)
        self.engine.run(0, setup=True)
        if self.heat:
            ids = np.arange(1, packing.count + 1)
            temperatures = packing.temperatures
            if self.initial_temperature is not None:
                low, high = self.case.region_b_bounds
                y = packing.positions[:, 1]
                inside = (y > low) & (y < high)
                temperatures = temperatures.copy()
                temperatures[inside] = np.asarray(self.initial_temperature(y[inside]), float)
            self.engine.scatter_by_id("Temp", ids, temperatures)
            self.engine.fix_vector("heatSource")[:] = 0.0
            self._apply_thermal_conditions(book=False)
            self._energy_start = self.total_energy()
        return self

    def close(self) -> None:
        if self.engine is not None:
            self.engine.close()
            self.engine = None

    def __enter__(self) -> "ShearedBed":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ stepping
    def _apply_thermal_conditions(self, book: bool = True) -> None:
        case, engine = self.case, self.engine
        y = engine.atom("x")[:, 1]
        mass = engine.atom("rmass")
        temperature = engine.fix_vector("Temp")
        source = engine.fix_vector("heatSource")
        low, high = case.region_b_bounds
        top = y >= high
        bottom = y <= low
        centre = ~(top | bottom)
        c_p = case.heat_capacity
        if book:
            self._clamp_top += c_p * float(np.dot(mass[top], case.temperature_top
                                                  - temperature[top]))
            self._clamp_bottom += c_p * float(np.dot(mass[bottom], case.temperature_bottom
                                                     - temperature[bottom]))
        temperature[top] = case.temperature_top
        temperature[bottom] = case.temperature_bottom
        if not self.fluid_cooling:
            source[top | bottom] = 0.0
            return
        source[:] = 0.0
        if case.biot > 0.0:
            conductance = case.heat_transfer_coefficient * case.particle_surface
            source[centre] = -conductance * (temperature[centre] - case.fluid_temperature)
            if book:
                self._transferred -= case.time_step * float(source[centre].sum())

    def advance(self, steps: int, callback=None) -> None:
        """``steps`` DEM steps, with the thermal conditions re-applied before each one.

        ``callback(bed)``, if given, runs after the A/C clamps and before each step: the place
        for a coupling layer to read ``bed.engine.atom("x")``/``fix_vector("Temp")`` and write
        ``fix_vector("heatSource")`` (views over this rank's atoms, map by ``atom("id")``).
        """
        if not self.heat:
            self.engine.run(steps)
            self.step_count += steps
            return
        for _ in range(int(steps)):
            self._apply_thermal_conditions()
            if callback is not None:
                callback(self)
                if not self.fluid_cooling:
                    self._transferred -= self.case.time_step * self._sum_local_source()
            self.engine.run(1)
        self.step_count += int(steps)

    def _sum_local_source(self) -> float:
        return float(self.engine.fix_vector("heatSource").sum())

    # ------------------------------------------------------------------ measurement
    def _sum(self, value: float) -> float:
        return value if self.comm is None else self.comm.allreduce(value)

    def total_energy(self) -> float:
        """E = sum m c_p T over all particles [J] (every rank gets it)."""
        mass = self.engine.atom("rmass")
        return self._sum(self.case.heat_capacity * float(np.dot(mass,
                                                                self.engine.fix_vector("Temp"))))

    def energy_ledger(self) -> dict:
        """{change, clamp_top, clamp_bottom, transferred, residual} [J] since start; residual =
        change - (clamp_top + clamp_bottom - transferred) is round-off if energy is conserved."""
        change = self.total_energy() - self._energy_start
        top, bottom = self._sum(self._clamp_top), self._sum(self._clamp_bottom)
        transferred = self._sum(self._transferred)
        return {"change": change, "clamp_top": top, "clamp_bottom": bottom,
                "transferred": transferred, "residual": change - (top + bottom - transferred)}

    def snapshot(self) -> Snapshot | None:
        """Everything gathered by atom id on rank 0 (None on other ranks); call on all ranks."""
        engine = self.engine
        ledger = self.energy_ledger() if self.heat else {}
        fields = {
            "ids": engine.atom("id"), "types": engine.atom("type"),
            "positions": engine.atom("x"), "velocities": engine.atom("v"),
            "radii": engine.atom("radius"), "masses": engine.atom("rmass")}
        if self.heat:
            fields["temperatures"] = engine.fix_vector("Temp")
            fields["heat_flux"] = engine.fix_vector("heatFlux")
        gathered = {name: engine.gather(value) for name, value in fields.items()}
        if gathered["ids"] is None:
            return None
        if not self.heat:
            n = len(gathered["ids"])
            gathered["temperatures"] = np.full(n, np.nan)
            gathered["heat_flux"] = np.zeros(n)
        return Snapshot(self.step_count, self.step_count * self.case.time_step, ledger=ledger,
                        **gathered)

    def bed_mask(self, snapshot: Snapshot) -> np.ndarray:
        return snapshot.types == TYPE_BED
