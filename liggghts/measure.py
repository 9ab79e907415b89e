"""Measure one sheared-bed point: fluxes (Eqs. 9-15), profiles and the fitted g* (Eq. 36).

:func:`measure_point` runs a :class:`~liggghts.bed.ShearedBed` for ``settle_strain`` strain
units, then samples ``average_strain`` more, and reduces the snapshots with
the one sampling pipeline of :mod:`pyutils.bed_sampling` (fluxes of region B alone, its result
schema) and :mod:`pyutils.bed_analytical`. Averages use the samples after the
steady-state start found by the MSER rule on the total flux, errors are batch means.

Energy balance of region B (stated tolerance: |residual| < 3 standard errors, or < 2 % of the
heat entering through A): at a statistical steady state the power the clamps inject into A and
C, which A and C pass on to B, equals the heat B gives to the fluid,
    <P_A> + <P_C> = <Q_trans,B> + d<E_B>/dt.
P_A, P_C come from the driver's exact ledger, Q_trans,B from Eq. 11 on the snapshots.
"""
from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Callable

import numpy as np

from liggghts.bed import ShearedBed
from liggghts.case import ShearedBedCase
from pyutils import bed_fluxes as bf
from pyutils import bed_sampling as sampling
from pyutils import bed_structure
from pyutils.bed_analytical import fin_profile, fit_morphology


def measure_point(case: ShearedBedCase, directory: str | Path, *, settle_strain: float,
                  average_strain: float, samples_per_strain: float = 2.0, bins: int = 13,
                  comm=None, progress: Callable[[str], None] | None = None,
                  bed=None, as_snapshot=None) -> dict | None:
    """Run and reduce one point; returns a JSON-ready dict on rank 0 (None elsewhere).

    ``bed(case, directory)``: the bed to sample instead of issue 4's
    ``ShearedBed(case, directory, comm=comm)``, a context manager with ``advance(steps)``,
    ``snapshot()`` and ``step_count``; ``as_snapshot``: what turns its snapshot into a
    :class:`~liggghts.bed.Snapshot` (the coupling loop's lumped bed: coupling.lumped)."""
    started = time.perf_counter()
    steps_per_strain = case.steps_per_strain
    every = max(int(round(steps_per_strain / samples_per_strain)), 1)
    samples = max(int(round(average_strain * samples_per_strain)), 4)
    sampled = ShearedBed(case, directory, comm=comm) if bed is None else bed(case, directory)
    with sampled:
        sampled.advance(int(round(settle_strain * steps_per_strain)))
        snapshots = []
        for index in range(samples):
            sampled.advance(every)
            snapshot = sampled.snapshot()
            if snapshot is not None:
                snapshots.append(snapshot if as_snapshot is None else as_snapshot(snapshot))
            if progress and index % max(samples // 4, 1) == 0:
                progress(f"  sample {index}/{samples}")
    if comm is not None and comm.Get_rank() != 0:
        return None
    wall = time.perf_counter() - started
    return reduce_snapshots(case, snapshots, bins=bins, wall_time=wall,
                            settle_strain=settle_strain, steps=sampled.step_count)


def reduce_snapshots(case: ShearedBedCase, snapshots, *, bins: int = 13, wall_time=math.nan,
                     settle_strain=math.nan, steps=0) -> dict:
    """The averaged point (the schema of :mod:`pyutils.bed_sampling`) plus region B's energy
    balance, the boundary flux and the g* fits, from LIGGGHTS (or lumped LAMMPS) snapshots."""
    low, high = case.region_b_bounds
    cross_section = case.box_length * case.box_width
    box = [case.box_length, case.box_height, case.box_width]
    edges = np.linspace(low, high, bins + 1)
    wall_edges = np.linspace(case.bottom_wall_centre + 0.5 * case.particle_diameter,
                             case.top_wall_centre - 0.5 * case.particle_diameter, 16)
    record = sampling.Samples()
    energy_b, clamp_top, clamp_bottom = [], [], []
    for snap in snapshots:
        bed = snap.types == 1
        fluxes = sampling.snapshot_fluxes(case, snap.positions, snap.velocities, snap.radii,
                                          snap.masses, bed, snap.temperatures, snap.temperatures,
                                          box)
        y = snap.positions[bed, 1]
        record.add(snap.time, fluxes,
                   {"temperature": bf.mean_profile(y, snap.temperatures[bed], edges)[1],
                    "velocity": bf.mean_profile(y, snap.velocities[bed, 0], wall_edges)[1]})
        inside = bf.region_mask(snap.positions[:, 1], (low, high))
        # referenced to T_f: particles crossing B's edges then carry m c_p (T - T_f), small
        energy_b.append(case.heat_capacity * float(np.dot(
            snap.masses[inside], snap.temperatures[inside] - case.fluid_temperature)))
        clamp_top.append(snap.ledger["clamp_top"])
        clamp_bottom.append(snap.ledger["clamp_bottom"])
    averaged = sampling.steady_average(case, record, temperature_edges=edges,
                                       velocity_edges=wall_edges, batches=8)
    start = averaged["steady_start_sample"]
    times, transfer = np.asarray(record.times), record.array("transferred")

    # powers from the exact ledger between consecutive samples
    dt = np.diff(times)
    power_top = np.diff(clamp_top) / dt
    power_bottom = np.diff(clamp_bottom) / dt
    transfer_mid = 0.5 * (transfer[1:] + transfer[:-1])
    d_energy = np.diff(energy_b) / dt
    residual = power_top + power_bottom - transfer_mid - d_energy
    pair = slice(max(start, 0), None)
    duration = times[-1] - times[start]
    balance = {
        "power_top": float((clamp_top[-1] - clamp_top[start]) / duration),
        "power_bottom": float((clamp_bottom[-1] - clamp_bottom[start]) / duration),
        "transferred": float(transfer_mid[pair].mean()),
        "storage": float((energy_b[-1] - energy_b[start]) / duration),
        "transferred_ledger": float((snapshots[-1].ledger["transferred"]
                                     - snapshots[start].ledger["transferred"]) / duration),
    }
    balance["residual"] = (balance["power_top"] + balance["power_bottom"]
                           - balance["transferred"] - balance["storage"])
    residual_error = bf.batch_means(residual[pair], batches=8).standard_error
    # the residual is (dE_A + dE_C)/dt: bounded fluctuations, so it averages out over the window
    balance["residual_standard_error"] = residual_error
    balance["relative_residual"] = balance["residual"] / abs(balance["power_top"])
    balance["closed"] = bool(abs(balance["residual"]) < max(3 * residual_error,
                                                             0.02 * abs(balance["power_top"])))
    # flux closure: uniform flux (low Bi) => volume average = mean of boundary fluxes
    boundary_flux = -0.5 * (balance["power_top"] - balance["power_bottom"]) / cross_section
    # structure of the bed spheres in B over the sampled window (pyutils.bed_structure)
    structure_samples = [bed_structure.snapshot_structure(
        snap.positions[snap.types == 1], snap.radii[snap.types == 1], box, (low, high),
        velocities=snap.velocities[snap.types == 1]) for snap in snapshots]
    structure = bed_structure.window_structure(structure_samples[start:], case.shear_rate)
    structure["q6_series"] = [sample.q6 for sample in structure_samples]
    return {
        "case": case.to_dict(), "derived": case.summary(),
        "wall_time_s": wall_time, "steps": steps, "settle_strain": settle_strain,
        "particles": int(len(snapshots[0].ids)),
        **averaged,
        "boundary_flux": boundary_flux / case.reference_flux,
        "energy_balance_b": balance,
        "fit": morphology_fits(averaged["profile"], case.biot),
        # an ordered (crystallised) bed is not the paper's amorphous bed: never a paper point
        "structure": structure, "ordered": structure["ordered"],
    }


def morphology_fits(profile: dict, biot: float) -> dict:
    """g* fits of Eq. 36 to a measured profile: "paper" / "exact" exponent conventions with the
    end values held at the A/C temperatures (the paper's Eqs. 32-33), and "paper_free_ends" /
    "exact_free_ends" with the end values fitted too (robust to jumps at B's edges)."""
    fits = {}
    for exponent in ("paper", "exact"):
        for free in (False, True):
            name = exponent + ("_free_ends" if free else "")
            if biot <= 0:
                fits[name] = None
                continue
            fit = fit_morphology(np.array(profile["y_star"]), np.array(profile["theta"]), biot,
                                 profile["height_star"], profile["theta_bottom"],
                                 profile["theta_top"], sigma=np.array(profile["standard_error"]),
                                 exponent=exponent, free_ends=free)
            fits[name] = {"morphology": fit.morphology, "low": fit.low, "high": fit.high,
                          "rms_residual": fit.rms_residual,
                          "rms_residual_linear": fit.rms_residual_linear,
                          "at_bound": fit.at_bound, "theta_bottom": fit.theta_bottom,
                          "theta_top": fit.theta_top}
    return fits


def analytic_curve(result: dict, morphology: float, exponent: str = "paper", points: int = 200,
                   ends: tuple[float, float] | None = None):
    """(y*, theta) of Eq. 36 over region B for a result's boundary values (or ``ends``)."""
    profile = result["profile"]
    bottom, top = ends if ends is not None else (profile["theta_bottom"], profile["theta_top"])
    y = np.linspace(0.0, profile["height_star"], points)
    return y, fin_profile(y, result["case"]["biot"], morphology, profile["height_star"],
                          bottom, top, exponent)
