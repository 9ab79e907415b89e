"""The coupled sheared bed on Lees-Edwards shear: LAMMPS (a child process) + parscale, Fig. 1.

Forgber et al. (2017), Sect. 2.3 (Fig. 1) and Sect. 4, on the homogeneous shear of the paper:
Debian's LIGGGHTS 3.8 has no Lees-Edwards boundary, so :class:`coupling.bed.CoupledBed` shears
between rough walls; here the DEM is LAMMPS' GRANULAR package in a fully periodic triclinic box
(:class:`coupling.dem.lammps.LammpsSide`). Regions A and C are the top and bottom
thermal_layer_ratio d_p of the periodic box, as lammps_bed defines them (so, through the
periodic boundary, A touches C).

:class:`LeesEdwardsCoupledBed` is the one coupling loop (:class:`coupling.loop.CouplingLoop`)
on that side: every n DEM steps LAMMPS hands over the heights and its contact list, and the
loop steps every thermal state (:mod:`coupling.states`): contact heat of Eq. 10 on the shared
contacts, alpha and T_f from each state's fluid model, one parscale batch, A and C held. One
trajectory carries K states (``LeesEdwardsCoupledBed([case_1, ..., case_K], ...)``: cases that
differ only in what the heat sees, :func:`liggghts.case.ShearedBedCase.mechanics`).

Energy, per state (asserted in tests/coupling):

    sum_i [H_i(t) - H_i(0)] = heat from A + heat from C + heat from the fluid   (round-off)

In the periodic box A touches C across the boundary: the heat from A and from C includes what
flows straight from A to C (measured at Pe = 1, Bi = 2: ~5x the heat A gives the rough-wall
bed), so here the heat from A is not the heat through B; use the fluxes of region B.

:func:`measure_lees_edwards` samples one point, or one ensemble of points, (fluxes Eqs. 9-15
as :func:`coupling.measure.measure_point` does for the rough-wall bed).
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from coupling.bed import CouplingOptions
from coupling.dem.lammps import LammpsChildError, LammpsHereSide, LammpsSide
from coupling.fluid_exchange import FluidExchange
from coupling.loop import CouplingLoop
from coupling.states import case_list
from coupling.measure import measure_ensemble
from liggghts.case import ShearedBedCase
from liggghts.lammps_bed import _box

__all__ = ["LammpsChildError", "LeesEdwardsCoupledBed", "measure_lees_edwards",
           "measure_lees_edwards_ensemble"]


class LeesEdwardsCoupledBed(CouplingLoop):
    """The Lees-Edwards sheared bed of ``case`` (or of a list of cases of one mechanics, one
    per thermal state) with a radial temperature profile in every particle; the public API
    of :class:`coupling.bed.CoupledBed` (``options.driver``, ``processor_grid`` and
    ``sort_every`` do not apply and are ignored), with ``snapshot(state)``,
    ``energy_ledger(state)`` and ``snapshots()`` for the states. ``same_process``: LAMMPS in
    this process (:class:`coupling.dem.lammps.LammpsHereSide`; only where LIGGGHTS is not, and
    LIGGGHTS cannot open here afterwards), not in a child: the same numbers, no IPC.
    ``lammps_conducts``: one state coupled every DEM step with Eq. 10 as printed takes its
    contact heat from LAMMPS' own ``heat radius`` conduction between the surface
    temperatures the loop writes back (:class:`coupling.dem.lammps.LammpsSide` ``conducts``:
    the same numbers to round-off, no contact list here). Default (None, False): the contact
    list, as for K states, with the exchange of each reading beside LAMMPS' next steps
    (pipelined: 2.1x faster at K = 1 in a child, benchmarks/ensemble_cost.py ``--conducts``),
    which a DEM side that must wait for the temperatures it conducts from cannot be.

    >>> case = ShearedBedCase(length_ratio=4, width_ratio=4, peclet=1.0, biot=2.0)
    >>> with LeesEdwardsCoupledBed(case, "run") as bed:            # doctest: +SKIP
    ...     bed.advance(400)
    ...     print(bed.energy_ledger()["relative_residual"])
    """

    #: the box is periodic in y (coupling.measure unwraps displacements with its height)
    periodic_in_y = True

    def __init__(self, case, directory: str | Path, *,
                 fluid: FluidExchange | list | None = None,
                 options: CouplingOptions | None = None, resume: dict | None = None,
                 same_process: bool = False, state_intervals=None,
                 lammps_conducts: bool | None = None):
        cases = case_list(case)
        mechanics = cases[0].mechanics()
        for other in cases[1:]:
            if other.mechanics() != mechanics:
                changed = sorted(key for key in mechanics
                                 if other.mechanics().get(key) != mechanics[key])
                raise ValueError(f"case: the thermal states of one bed must share their "
                                 f"mechanics; {', '.join(changed)} differ")
        self.directory = Path(directory)
        interval = (options or CouplingOptions()).coupling_interval
        alone = len(cases) == 1 and interval == 1 and (state_intervals is None or list(
            state_intervals) == [1]) and cases[0].contact_law == "sqrt_area"
        if lammps_conducts and not alone:
            raise ValueError("lammps_conducts: LAMMPS conducts for one thermal state coupled "
                             "every DEM step with Eq. 10 as printed (contact_law "
                             "\"sqrt_area\"); here the contact list is needed")
        side_type = LammpsHereSide if same_process else LammpsSide
        side = side_type(cases[0], directory, conducts=bool(lammps_conducts))
        super().__init__(cases, side, options=options, fluid=fluid, resume=resume,
                         state_intervals=state_intervals)

    @property
    def child_pid(self) -> int | None:
        return self.side.child_pid

    @property
    def child_timings(self) -> dict:
        return self.side.child_timings

    def command(self, text: str) -> None:
        """One LAMMPS command in the child between runs (LammpsSide.command)."""
        self.side.command(text)

    def ping(self) -> float:
        """One empty round trip to the child [s]."""
        return self.side.ping()


# ====================================================================== one measured point
def measure_lees_edwards(case: ShearedBedCase, directory: str | Path, *, settle_strain: float,
                         average_strain: float, samples_per_strain: float = 2.0,
                         options: CouplingOptions | None = None, fluid=None, bins: int = 13,
                         progress: Callable[[str], None] | None = None,
                         checkpoint_steps: int | None = None, same_process: bool = False) -> dict:
    """Run and reduce one Lees-Edwards point: :func:`coupling.measure.measure_point` (the same
    sampling, reduction and keys as for the rough-wall bed: q^cond of Eq. 10 from the surface
    temperatures, q^conv of Eqs. 9, 12-14 from the mean temperatures, Q^trans of Eq. 11,
    normalised with q_s of Eq. 15, MSER start, batch-means errors) on a
    :class:`LeesEdwardsCoupledBed`, plus the mean velocity profile u_x(y) over the box and its
    slope over region B against gamma (homogeneous shear: 1), the CPU time of both processes
    and the IPC cost per coupling step."""
    return measure_lees_edwards_ensemble(
        [case], directory, settle_strain=settle_strain, average_strain=average_strain,
        samples_per_strain=samples_per_strain, options=options, fluid=fluid, bins=bins,
        progress=progress, checkpoint_steps=checkpoint_steps, same_process=same_process)[0]


def measure_lees_edwards_ensemble(cases, directory: str | Path, *, settle_strain: float,
                                  average_strain: float, samples_per_strain: float = 2.0,
                                  options: CouplingOptions | None = None, fluid=None,
                                  bins: int = 13, progress: Callable[[str], None] | None = None,
                                  checkpoint_steps: int | None = None,
                                  same_process: bool = False,
                                  state_intervals=None,
                                  lammps_conducts: bool | None = None) -> list[dict]:
    """:func:`measure_lees_edwards` for K thermal states on one trajectory (``cases`` of one
    mechanics; ``fluid``: None or one model per state): one result per state
    (:func:`coupling.measure.measure_ensemble`; ``state_intervals``: each state's own
    coupling interval, there; ``same_process``, ``lammps_conducts``: of
    :class:`LeesEdwardsCoupledBed`)."""
    cases = case_list(cases)
    results = measure_ensemble(cases, directory, settle_strain=settle_strain,
                               average_strain=average_strain,
                               samples_per_strain=samples_per_strain, options=options,
                               fluid=fluid, bins=bins, progress=progress,
                               bed_type=LeesEdwardsCoupledBed,
                               velocity_edges=np.linspace(*_box(cases[0]), 16),
                               checkpoint_steps=checkpoint_steps,
                               bed_arguments={"same_process": bool(same_process),
                                              "lammps_conducts": lammps_conducts},
                               state_intervals=state_intervals)
    for result in results:
        result["engine"] = "LAMMPS Lees-Edwards (fix deform xy erate remap v) + parscale"
    return results
