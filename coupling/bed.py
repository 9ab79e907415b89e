"""The coupled LIGGGHTS-parscale sheared bed between rough walls: the Fig. 1 loop on LIGGGHTS.

Forgber et al. (2017), Sect. 2.3, Fig. 1 (LIGGGHTS is the master), on the bed of Sect. 4,
Fig. 7. :class:`CoupledBed` is the one coupling loop (:class:`coupling.loop.CouplingLoop`) on
the rough-wall side (:class:`coupling.dem.liggghts.LiggghtsBedSide`); every n DEM steps:

1. LIGGGHTS advances n DEM steps (motion, Eqs. 1-6, and contact conduction, Eq. 10, from the
   surface temperatures held in Temp);
2. the side reads, per particle by atom id, the contact heat rate of the interval
   (:func:`coupling.exchange.contact_heat_rate`) and the height (regions A, B, C), and the
   heat that held the rough-wall layers;
3. alpha and T_f per particle from the :class:`~coupling.fluid_exchange.FluidExchange`
   (constant, a correlation, or a fluid model);
4. parscale advances every radial profile (Eq. 8) over the interval with the surface flux
   alpha (T_f - T_s) + Q/(4 pi R^2) (Eq. 11 + contact heat) (:mod:`coupling.states`);
5. particles in A and C are reset to T_top and T_bot, and the heat this needs is booked;
6. the surface temperatures go back into LIGGGHTS' Temp, so that the next contacts conduct
   between surfaces.

LIGGGHTS' own Temp update is used as the accumulator of the contact heat and is overwritten in
step 6, so it never counts twice (see :mod:`coupling.exchange`); heatSource stays 0 because
the fluid exchange lives in parscale. The rough-wall layers (types 2, 3) belong to A and C
and are held as LIGGGHTS particles without a radial model; their contact heat is part of the
holding heat.

Energy (asserted in tests/coupling with the real LIGGGHTS):

    sum_i [H_i(t) - H_i(0)] = heat from A + heat from C + heat from the fluid

with H_i parscale's stored heat; the residual is the sum of all contact heat, zero to
round-off because conduction only moves heat between particles.

MPI: every rank advances LIGGGHTS on its atoms; rank 0 holds the parscale batch; per coupling
step the ranks send (id, contact heat, y) to rank 0 and receive the surface temperatures of
all particles, which each writes into its own atoms by id.

:class:`~coupling.options.CouplingOptions`, ``checked_steps`` and ``run_chunks`` live in
:mod:`coupling.options` and :class:`~coupling.loop.CoupledSnapshot` in :mod:`coupling.loop`;
they are importable from here as before.
"""
from __future__ import annotations

from pathlib import Path

from coupling.dem.liggghts import LiggghtsBedSide, restart_deck_text
from coupling.fluid_exchange import FluidExchange
from coupling.loop import CoupledSnapshot, CouplingLoop
from coupling.options import DRIVERS, RUN_CHUNK, CouplingOptions, checked_steps, run_chunks
from coupling.states import case_list

__all__ = ["CoupledBed", "CoupledSnapshot", "CouplingOptions", "DRIVERS", "RUN_CHUNK",
           "checked_steps", "restart_deck_text", "run_chunks"]


class CoupledBed(CouplingLoop):
    """The sheared bed of ``case`` with a radial temperature profile in every bed particle
    (one thermal state: LIGGGHTS conducts between one set of surfaces). ``comm``: an mpi4py
    communicator (every rank calls every method; ledgers and snapshots on rank 0); ``log``:
    keep ``log.liggghts``; ``resume``: the parts of a checkpoint (serial); ``overlap``
    (default; serial, callback driver): a quiet step's exchange runs beside LIGGGHTS' next
    step, bit for bit the numbers of the exchange inside the call (``overlap=False``).

    >>> import tempfile
    >>> from liggghts.case import ShearedBedCase
    >>> folder = tempfile.TemporaryDirectory()
    >>> bed = CoupledBed(ShearedBedCase(length_ratio=4, width_ratio=4), folder.name)
    >>> with bed:
    ...     bed.advance(400)             # 400 DEM steps, coupled every options.coupling_interval
    ...     ledger = bed.energy_ledger()
    >>> abs(ledger["relative_residual"]) < 1e-10   # stored heat = from A + from C + from fluid
    True
    >>> folder.cleanup()
    """

    def __init__(self, case, directory: str | Path, *,
                 fluid: FluidExchange | None = None, options: CouplingOptions | None = None,
                 comm=None, log: bool = False, resume: dict | None = None,
                 overlap: bool = True):
        cases = case_list(case)
        if len(cases) != 1:
            raise ValueError(f"case: the rough-wall bed carries one thermal state (LIGGGHTS "
                             f"conducts between one set of surfaces), got {len(cases)}")
        if resume is not None and comm is not None:
            raise ValueError("resume: a checkpoint resumes a serial bed only (comm=None)")
        options = options if options is not None else CouplingOptions()
        if not isinstance(options, CouplingOptions):
            raise ValueError("options must be a coupling.options.CouplingOptions")
        self.directory = Path(directory)
        side = LiggghtsBedSide(cases[0], directory, options=options, comm=comm, log=log,
                               overlap=overlap)
        super().__init__(cases, side, options=options, fluid=fluid, resume=resume)
        self.comm = comm

    @property
    def engine(self):
        """The LIGGGHTS of the side (:class:`liggghts.engine.Liggghts`)."""
        return self.side.engine

    @property
    def map_rebuilds(self) -> int:
        """How often the side re-mapped atoms to rows (LIGGGHTS re-sorted or migrated)."""
        return self.side.map_rebuilds

    @property
    def coupling_enabled(self) -> bool:
        """False: LIGGGHTS runs without the exchange (benchmarks: the DEM alone)."""
        return self.side.coupling_enabled

    @coupling_enabled.setter
    def coupling_enabled(self, value: bool) -> None:
        self.side.coupling_enabled = bool(value)
