"""What a DEM side offers the coupling loop (:mod:`coupling.loop`), and nothing else.

A DEM side owns the mechanics (Eqs. 1-6): it moves the particles and, every n-th DEM step,
hands the loop a :class:`Reading` (heights and the contact list) and waits for the loop's
step before it goes on. It knows nothing of temperatures: the heat never acts on the
mechanics, so one side can carry many thermal states (:mod:`coupling.states`).

Sides: :class:`coupling.dem.lammps.LammpsSide` (the paper's Lees-Edwards bed, LAMMPS in a
child process, or :class:`~coupling.dem.lammps.LammpsHereSide` in this one),
:class:`coupling.dem.liggghts.LiggghtsBedSide` (the rough-wall bed in LIGGGHTS, which conducts
itself) and :class:`coupling.dem.mock.MockSide` (scripted contacts, for the loop's unit tests).
Adding a side is one module here that implements :class:`DemSide`.
"""
from __future__ import annotations

import dataclasses
from typing import Callable, Protocol, runtime_checkable

import numpy as np


@dataclasses.dataclass
class Reading:
    """One coupling step's view of the DEM (step 3 of Fig. 1), rows = particle rows 0..N-1.

    ``step``: DEM steps since the side's start; ``heights``: y [m]; ``first``, ``second``:
    rows of the two particles of every contact (overlapping pairs), ``distance``: their
    centre distance [m]; ``motion``: ``positions``, ``velocities``, ``radii`` when the loop
    asked for them (a fluid model that reads them), else empty.

    A side that conducts itself (:attr:`DemSide.conducts`: the DEM integrates Eq. 10 from the
    surface temperatures the loop wrote back) gives no pairs but ``contact_heat``, the heat
    rate Q [W] every row received over the interval, and ``held_heat``, the heat [J] that held
    its own particles of A and C (rough-wall layers) at their temperatures over it.
    ``interval`` [s]: the DEM time since the last exchange where the side's own runs make it
    vary (a script's, :mod:`coupling.dem.script`); None: the loop's n dt."""

    step: int
    heights: np.ndarray
    first: np.ndarray
    second: np.ndarray
    distance: np.ndarray
    motion: dict = dataclasses.field(default_factory=dict)
    contact_heat: np.ndarray | None = None
    held_heat: tuple[float, float] = (0.0, 0.0)
    interval: float | None = None


@dataclasses.dataclass
class Motion:
    """Every particle at one time (a snapshot's mechanics), by atom id: positions (x wrapped
    into the box), velocities [m s-1], radii [m], masses [kg]. ``types`` (None: all bed
    particles, liggghts.deck.TYPE_BED) and ``profile_ids``, the atom ids of the coupled rows in
    row order (None: 1..N), where the side has atoms without a profile (held wall layers)."""

    step: int
    positions: np.ndarray
    velocities: np.ndarray
    radii: np.ndarray
    masses: np.ndarray
    types: np.ndarray | None = None
    profile_ids: np.ndarray | None = None


@runtime_checkable
class DemSide(Protocol):
    """The mechanics behind the coupling loop.

    Attributes: ``count`` (particles), ``radius`` (per row [m]), ``heights`` (y at the start
    or the restart [m]), ``geometry`` (box_lengths, bed_limits, region_b_bounds, for fluid
    models), ``periodic_in_y`` (y displacements unwrap with the box height), ``timings``
    (wall seconds: ``dem``; ``exchange``, the hand-overs with the loop's step; ``contacts``,
    finding the contacts), ``steps`` (DEM steps since :meth:`start`).

    Optional: ``conducts`` (True: the DEM conducts between the surfaces itself; its readings
    carry ``contact_heat`` and the loop writes the surface temperatures back with
    ``write(surface)`` after every exchange and at the start; one thermal state), ``rank``
    (under MPI: the loop's thermal state lives on rank 0; there ``exchange`` is called),
    ``profile_ids`` (atom ids of the rows)."""

    count: int
    steps: int

    def start(self, restart: bytes | None = None) -> None:
        """Open the DEM (from its own restart file's bytes when given)."""

    def run(self, steps: int, every: int, exchange: Callable[[Reading], None],
            motion: bool) -> None:
        """Advance ``steps`` DEM steps, calling ``exchange`` with a :class:`Reading` after
        every ``every``-th (``motion``: with positions, velocities and radii). An exception
        raised by ``exchange`` stops the run at that step and propagates."""

    def motion(self) -> Motion:
        """The particles now."""

    def checkpoint(self) -> bytes:
        """The DEM's restart file; the run continues exactly as a resume from it would."""

    def close(self) -> None:
        """Stop the DEM and remove what the side made."""
