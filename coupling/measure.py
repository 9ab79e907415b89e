"""Run one coupled sheared-bed point and reduce it to the paper's fluxes (Eqs. 9-15).

:func:`measure_point` runs a :class:`~coupling.bed.CoupledBed` for ``settle_strain`` strain
units, samples ``average_strain`` more, and reduces each sample with
:mod:`pyutils.bed_fluxes`:

* conductive flux q^cond (Eq. 10) from the contact list with the *surface* temperatures (what
  LIGGGHTS conducts between),
* convective flux q^conv (Eqs. 9, 12-14) with the *volume-averaged* temperatures T_vol,avg,
  drift-corrected and particle-number weighted,
* transferred heat (Eq. 11) of region B from the surface temperatures,

all normalised with q_s = -lambda_p dT/dy (Eq. 15). Time averages start at the MSER
steady-state estimate of the total flux; errors are batch means. The energy ledger of the
whole run (parscale's stored heat against A, C and the fluid) is part of the result.
"""
from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Callable

import numpy as np

from coupling.bed import CoupledBed, CoupledSnapshot, CouplingOptions
from liggghts.case import ShearedBedCase
from pyutils import bed_fluxes as bf
from pyutils import bed_structure


def reduce_snapshot(case: ShearedBedCase, snap: CoupledSnapshot) -> dict:
    """Fluxes of one snapshot [W m-2, W], not normalised."""
    low, high = case.region_b_bounds
    region = (low, high)
    volume = (high - low) * case.box_length * case.box_width
    contacts = bf.find_contacts(snap.positions, snap.radii,
                                [case.box_length, case.box_height, case.box_width])
    free = snap.types == 1  # bed particles (the rough-wall layers are held, in A and C)
    conduction, midpoint = (bf.conductive_flux(contacts, snap.positions, snap.surface_temperature,
                                               case.thermal_conductivity, region, volume,
                                               rule=rule, free=free)[1]
                            for rule in bf.CONTACT_RULES)
    convection = bf.convective_flux(snap.masses, case.heat_capacity, snap.mean_temperature,
                                    snap.velocities, snap.positions, region, volume)
    transfer = bf.transferred_heat_rate(snap.surface_temperature, case.fluid_temperature,
                                        case.heat_transfer_coefficient, case.particle_surface,
                                        snap.positions, region)
    structure = contact_structure(contacts, snap.positions, snap.radii, region)
    return {"conductive": float(conduction), "conductive_midpoint": float(midpoint),
            "convective": float(convection.flux[1]),
            "count": convection.count, "transferred": transfer, **structure}


def contact_structure(contacts, positions, radii, region) -> dict:
    """Mean overlap delta/d_p of the contacts with their midpoint in ``region`` and the
    coordination number Z (contacts per particle centred there). Why these: Eq. 10 conducts
    through sqrt(A_co) ~ sqrt(R delta), so q_cond ~ Z sqrt(delta/d_p); in the quasi-static
    regime delta/d_p does not change with the stiffness (the paper's Fig. 9b argument), in
    the inertial regime contact forces scale with rho d^2 (gamma d)^2 and delta/d_p with
    gamma_dot^2 (Eq. 16)."""
    x = np.asarray(positions, float)
    radii = np.asarray(radii, float)
    midpoint_y = x[contacts.first, 1] + 0.5 * contacts.separation[:, 1]
    inside = bf.region_mask(midpoint_y, region)
    first, second = contacts.first[inside], contacts.second[inside]
    distance = np.linalg.norm(contacts.separation[inside], axis=1)
    overlap = (radii[first] + radii[second] - distance) / (radii[first] + radii[second])
    particles = int(np.count_nonzero(bf.region_mask(x[:, 1], region)))
    return {"overlap": float(overlap.mean()) if overlap.size else 0.0,
            "coordination": 2.0 * overlap.size / particles if particles else 0.0}


def _children_cpu() -> float:
    """CPU seconds of this process's finished and waited-for children (e.g. LAMMPS)."""
    import resource
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def measure_point(case: ShearedBedCase, directory: str | Path, *, settle_strain: float,
                  average_strain: float, samples_per_strain: float = 2.0,
                  options: CouplingOptions | None = None, fluid=None, bins: int = 13,
                  progress: Callable[[str], None] | None = None,
                  keep_last: bool = False, bed_type=CoupledBed,
                  velocity_edges=None) -> dict:
    """Run and reduce one point (serial); returns a JSON-ready dict with its parameters.

    ``keep_last`` adds the last :class:`CoupledSnapshot` under ``"last_snapshot"`` (not JSON).
    ``bed_type``: the coupled bed, :class:`~coupling.bed.CoupledBed` (rough walls) or
    :class:`coupling.lees_edwards.LeesEdwardsCoupledBed`, anything built as
    ``bed_type(case, directory, options=, fluid=)`` with advance/snapshot/energy_ledger.
    ``velocity_edges`` [m]: also the mean u_x(y) in these bins and its slope over region B
    against gamma (homogeneous shear: 1). ``cpu_s`` counts this process and its children.
    """
    if not (math.isfinite(settle_strain) and settle_strain >= 0):
        raise ValueError(f"settle_strain = {settle_strain!r} is outside the allowed range "
                         f"[0, inf) strain units")
    if not (math.isfinite(average_strain) and average_strain > 0):
        raise ValueError(f"average_strain = {average_strain!r} is outside the allowed range "
                         f"(0, inf) strain units")
    if not (math.isfinite(samples_per_strain) and samples_per_strain > 0):
        raise ValueError(f"samples_per_strain = {samples_per_strain!r} must be > 0")
    options = options or CouplingOptions()
    n = options.coupling_interval
    steps_per_strain = case.steps_per_strain
    every = max(int(round(steps_per_strain / samples_per_strain / n)), 1) * n
    samples = max(int(round(average_strain * steps_per_strain / every)), 4)
    settle = int(round(settle_strain * steps_per_strain / n)) * n
    started, cpu_started, children_started = (time.perf_counter(), time.process_time(),
                                              _children_cpu())
    low, high = case.region_b_bounds
    edges = np.linspace(low, high, bins + 1)
    velocity_profiles = []
    series = {"conductive": [], "conductive_midpoint": [], "convective": [], "count": [], "transferred": [], "time": [],
              "from_top": [], "from_bottom": [], "from_fluid": [], "overlap": [],
              "coordination": []}
    mean_profiles, surface_profiles, structure_samples = [], [], []
    with bed_type(case, directory, options=options, fluid=fluid) as bed:
        bed.advance(settle)
        last = None
        for index in range(samples):
            bed.advance(every)
            snap = bed.snapshot()
            fluxes = reduce_snapshot(case, snap)
            for key in ("conductive", "conductive_midpoint", "convective", "count",
                        "transferred", "overlap",
                        "coordination"):
                series[key].append(fluxes[key])
            series["time"].append(snap.time)
            for key in ("from_top", "from_bottom", "from_fluid"):
                series[key].append(snap.ledger[key])
            inner = snap.types == 1
            structure_samples.append(bed_structure.snapshot_structure(
                snap.positions[inner], snap.radii[inner],
                [case.box_length, case.box_height, case.box_width], (low, high),
                velocities=snap.velocities[inner]))
            mean_profiles.append(bf.mean_profile(snap.positions[inner, 1],
                                                 snap.mean_temperature[inner], edges)[1])
            surface_profiles.append(bf.mean_profile(snap.positions[inner, 1],
                                                    snap.surface_temperature[inner], edges)[1])
            if velocity_edges is not None:
                velocity_profiles.append(bf.mean_profile(snap.positions[:, 1],
                                                         snap.velocities[:, 0],
                                                         velocity_edges)[1])
            last = snap
            if progress and index % max(samples // 4, 1) == 0:
                progress(f"  sample {index + 1}/{samples}")
        ledger = bed.energy_ledger()
        timings = dict(bed.timings)
        steps, couplings = bed.step_count, bed.coupling_count
    wall = time.perf_counter() - started
    cpu = {"parent": time.process_time() - cpu_started,
           "children": _children_cpu() - children_started}
    q_s = case.reference_flux
    conduction = np.array(series["conductive"]) / q_s
    convection = np.array(series["convective"]) / q_s
    counts = np.array(series["count"], float)
    total = conduction + convection
    start = bf.steady_state_start(total)
    if len(total) - start < 8:
        start = max(len(total) - 8, 0)
    steady = slice(start, None)

    def average(values, weights=None):
        values = np.asarray(values)[steady]
        result = bf.batch_means(values, batches=8, weights=None if weights is None
                                else np.asarray(weights)[steady])
        return {"mean": result.mean, "standard_error": result.standard_error}

    times = np.array(series["time"])
    duration = times[-1] - times[start] if len(times) > start + 1 else math.nan
    powers = {key: (series[key][-1] - series[key][start]) / duration
              for key in ("from_top", "from_bottom", "from_fluid")}
    centres = 0.5 * (edges[1:] + edges[:-1])
    result = {
        "case": case.to_dict(), "derived": case.summary(),
        "options": {"coupling_interval": options.coupling_interval, "nodes": options.nodes,
                    "scheme": options.scheme, "integrator": options.integrator},
        "fluid": repr(fluid) if fluid is not None else "constant (case)",
        "settle_strain": settle_strain, "average_strain": average_strain,
        "samples": samples, "steady_start_sample": int(start), "steps": steps,
        "particles": int(len(last.ids)), "wall_time_s": wall, "cpu_s": cpu,
        "timings_s": timings,
        "strain": (times * case.shear_rate).tolist(), "reference_flux": q_s,
        # q_cond with the midpoint rule (contacts with their midpoint in B, held particles
        # included): shown beside the default (both particles free in B), see bed_fluxes
        "conductive_midpoint_flux": average(np.array(series["conductive_midpoint"]) / q_s),
        "series": {"conductive": conduction.tolist(), "convective": convection.tolist(),
                   "count": counts.tolist(), "transferred": series["transferred"]},
        "conductive_flux": average(conduction),
        "convective_flux": average(convection, counts),  # Eq. 14 weighting
        "total_flux": average(total),
        "transferred_heat_rate": average(series["transferred"]),
        "overlap": average(series["overlap"]),  # mean delta/d_p of B's contacts
        "coordination": average(series["coordination"]),
        "powers_steady": powers,
        "energy_ledger": ledger,
        "profile": {"y_star": ((centres - low) / case.particle_diameter).tolist(),
                    "mean_temperature": np.nanmean(np.array(mean_profiles)[steady],
                                                   axis=0).tolist(),
                    "surface_temperature": np.nanmean(np.array(surface_profiles)[steady],
                                                      axis=0).tolist()},
    }
    # structure of the bed spheres in B over the window (pyutils.bed_structure); an ordered
    # (crystallised) bed is not the paper's amorphous bed: never a paper point
    result["structure"] = bed_structure.window_structure(structure_samples[steady],
                                                         case.shear_rate)
    result["structure"]["q6_series"] = [sample.q6 for sample in structure_samples]
    result["ordered"] = result["structure"]["ordered"]
    if "ipc" in timings:
        result["ipc_per_coupling_step_s"] = timings["ipc"] / max(couplings, 1)
    if velocity_edges is not None:
        result["velocity"] = _velocity_profile(case, np.asarray(velocity_edges),
                                               np.nanmean(np.array(velocity_profiles)[steady],
                                                          axis=0))
    if keep_last:
        result["last_snapshot"] = last
    return result


def _velocity_profile(case: ShearedBedCase, edges: np.ndarray, velocity: np.ndarray) -> dict:
    """Mean u_x(y), its slope over region B against gamma and the rms deviation from the
    fitted line over the wall speed."""
    low, high = case.region_b_bounds
    centres = 0.5 * (edges[1:] + edges[:-1])
    inside = (centres > low) & (centres < high)
    slope, offset = np.polyfit(centres[inside], velocity[inside], 1)
    deviation = velocity[inside] - (slope * centres[inside] + offset)
    return {"y": centres.tolist(), "mean": velocity.tolist(),
            "slope_over_shear_rate": float(slope / case.shear_rate),
            "rms_deviation_over_wall_speed":
                float(np.sqrt(np.mean(deviation ** 2)) / case.wall_speed)}
