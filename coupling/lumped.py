"""Issue 4's lumped point (:func:`liggghts.measure.measure_point`) on the one coupling loop.

The rough-wall LIGGGHTS bed with lumped particles: :class:`coupling.bed.CoupledBed` with
``CouplingOptions(scheme="lumped")`` (one temperature per particle, stepped by parscale inside
the Fig. 1 loop, contact heat from LIGGGHTS' heat/gran, A and C held by the loop), sampled and
reduced by :func:`liggghts.measure.measure_point` itself (its plan: ``settle_strain``, then a
snapshot every 1/``samples_per_strain`` strain units; its reduction: profile, g* fits, region
B's energy balance, structure). It replaces :class:`liggghts.bed.ShearedBed`'s own per-step
loop (LIGGGHTS integrating Temp, ``run 1`` per step) for the coupling layer's users; that
driver stays in ``liggghts/`` for the LIGGGHTS-only commands and as the reference the loop is
tested against (region B equal to round-off at Bi = 0: tests/coupling/test_lumped.py).
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

from coupling.bed import CoupledBed, CouplingOptions
from liggghts.bed import Snapshot
from liggghts.case import ShearedBedCase
from liggghts.measure import measure_point

#: the loop's options for issue 4's bed: lumped particles, coupled every DEM step
LUMPED = CouplingOptions(scheme="lumped")


def lumped_snapshot(snap) -> Snapshot:
    """A :class:`coupling.loop.CoupledSnapshot` of a lumped bed in the shape of issue 4's
    :class:`liggghts.bed.Snapshot`: the particle temperature (lumped: surface = mean), and the
    ledger as that driver books it (heat the fluid received = - heat from the fluid)."""
    ledger = snap.ledger
    return Snapshot(snap.step, snap.time, snap.ids, snap.types, snap.positions, snap.velocities,
                    snap.radii, snap.masses, snap.mean_temperature,
                    heat_flux=None,
                    ledger={"clamp_top": ledger["from_top"],
                            "clamp_bottom": ledger["from_bottom"],
                            "transferred": -ledger["from_fluid"],
                            "residual": ledger["residual"]})


def measure_lumped_point(case: ShearedBedCase, directory: str | Path, *, settle_strain: float,
                         average_strain: float, samples_per_strain: float = 2.0,
                         bins: int = 13, progress: Callable[[str], None] | None = None,
                         options: CouplingOptions = LUMPED) -> dict:
    """Run and reduce one lumped point on the loop: :func:`liggghts.measure.measure_point`
    (its sampling plan and reduction) on :class:`~coupling.bed.CoupledBed` with ``options``
    (serial), plus ``loop`` (how it ran)."""
    if options.scheme != "lumped":
        raise ValueError(f"options.scheme = {options.scheme!r}: this is the lumped point "
                         f"(coupling.measure.measure_point runs the radial model)")
    result = measure_point(case, directory, settle_strain=settle_strain,
                           average_strain=average_strain, samples_per_strain=samples_per_strain,
                           bins=bins, progress=progress, as_snapshot=lumped_snapshot,
                           bed=lambda bed_case, folder: CoupledBed(bed_case, folder,
                                                                  options=options))
    result["loop"] = {"bed": "coupling.bed.CoupledBed", "scheme": options.scheme,
                      "integrator": options.integrator,
                      "coupling_interval": options.coupling_interval}
    return result
