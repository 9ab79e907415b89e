"""Coupling overhead: coupled LIGGGHTS-parscale step vs the DEM step alone, in one run.

The bed: H = 15 d_p, phi = 0.64, gamma_dot = 0.1, Pe = 1, Bi = 2, lateral size 14 d_p (3593 bed
spheres + 392 wall spheres = 3985, "4000 particles"); parscale compact4 with 10 radial nodes,
backward Euler, coupled every DEM step. One LIGGGHTS instance alternates blocks of

  DEM only : ``run N`` in one call (the binary's cost per step, conduction included),
  coupled  : ``CoupledBed.advance(N)``: per step ``run 1`` + the Fig. 1 exchange + parscale,

so that both see the same machine load; the per-step time of each block is recorded.
overhead = (coupled - DEM only) / DEM only, printed as the ratio of the medians and as the
median over rounds of each adjacent (DEM only, coupled) pair, which is less sensitive to other
jobs on the machine. A breakdown (named steps timed one by one, same load) shows where the
coupled time goes; "run 1" is LIGGGHTS' step driven one call at a time.

Usage: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/coupling_overhead.py
[--lateral 14] [--steps 200] [--rounds 5] [--json out.json]``; one rank.
"""
from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time

import numpy as np

from coupling.bed import CoupledBed, CouplingOptions
from liggghts.case import ShearedBedCase


def measure(lateral: int = 14, steps: int = 200, rounds: int = 5, nodes: int = 10) -> dict:
    case = ShearedBedCase(length_ratio=lateral, width_ratio=lateral, peclet=1.0, biot=2.0,
                          initial_profile="fin")
    dem, coupled, phases = [], [], {name: [] for name in
                                    ("run 1", "receive", "fluid", "parscale", "hold", "send")}
    with tempfile.TemporaryDirectory(prefix="coupling-overhead-") as folder:
        with CoupledBed(case, folder, options=CouplingOptions(nodes=nodes)) as bed:
            bed.advance(50)  # warm up: neighbour lists, caches, BLAS
            for _ in range(rounds):
                started = time.perf_counter()
                bed.engine.run(steps)
                dem.append((time.perf_counter() - started) / steps)
                bed.send_to_dem()  # Temp back to the surface temperatures after the DEM block
                started = time.perf_counter()
                bed.advance(steps)
                coupled.append((time.perf_counter() - started) / steps)
                # breakdown: the same named steps, timed one by one
                totals = np.zeros(6)
                for _ in range(max(steps // 4, 10)):
                    marks = [time.perf_counter()]
                    bed.dem_step()
                    marks.append(time.perf_counter())
                    bed.receive_from_dem()
                    marks.append(time.perf_counter())
                    alpha, fluid_temperature = bed.fluid_exchange()
                    marks.append(time.perf_counter())
                    bed.particle_step(alpha, fluid_temperature)
                    marks.append(time.perf_counter())
                    bed.hold_regions()
                    marks.append(time.perf_counter())
                    bed.send_to_dem()
                    marks.append(time.perf_counter())
                    totals += np.diff(marks)
                for name, value in zip(phases, totals / max(steps // 4, 10)):
                    phases[name].append(value)
            atoms, bed_particles = bed.engine.natoms, bed._bed_ids.size
            parscale_split = _parscale_split(bed)
    dem_median, coupled_median = statistics.median(dem), statistics.median(coupled)
    return {"atoms": atoms, "bed_particles": bed_particles, "nodes": nodes,
            "steps_per_block": steps, "rounds": rounds,
            "dem_only_us": [1e6 * t for t in dem], "coupled_us": [1e6 * t for t in coupled],
            "dem_only_median_us": 1e6 * dem_median, "coupled_median_us": 1e6 * coupled_median,
            "overhead_percent": 100.0 * (coupled_median - dem_median) / dem_median,
            "overhead_percent_per_round": [100.0 * (c - d) / d for c, d in zip(coupled, dem)],
            "overhead_percent_paired_median": statistics.median(
                100.0 * (c - d) / d for c, d in zip(coupled, dem)),
            "breakdown_median_us": {name: 1e6 * statistics.median(values)
                                    for name, values in phases.items()},
            "parscale_isolated_us": parscale_split}


def _parscale_split(bed, repeats: int = 200) -> dict:
    """parscale.step vs its integrator alone (no input checks, guard or heat bookkeeping), on
    the bed's own arrays, repeated back to back (warm caches): where parscale's time goes."""
    solver = bed.solver
    alpha, fluid_temperature = bed.fluid_exchange()
    heat = bed._contact_rows.copy()
    started = time.perf_counter()
    for _ in range(repeats):
        solver.step(bed.interval, heat_transfer_coefficient=alpha,
                    fluid_temperature=fluid_temperature, heat_rate=heat)
    full = (time.perf_counter() - started) / repeats
    particles = solver.particles
    kappa = particles.diffusivity / particles.radius ** 2
    biot_radius = alpha * particles.radius / particles.conductivity
    source = biot_radius * fluid_temperature + heat / (4 * np.pi * particles.radius
                                                       * particles.conductivity)
    state = solver.state.copy()
    started = time.perf_counter()
    for _ in range(repeats):
        solver.integrator.step(state, bed.interval, kappa, biot_radius, source)
    integrator = (time.perf_counter() - started) / repeats
    return {"solver_step": 1e6 * full, "integrator_step": 1e6 * integrator}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lateral", type=int, default=14, help="L_x = L_z in d_p (14: ~4000)")
    parser.add_argument("--steps", type=int, default=200, help="DEM steps per block")
    parser.add_argument("--rounds", type=int, default=5, help="DEM-only/coupled block pairs")
    parser.add_argument("--nodes", type=int, default=10, help="radial nodes")
    parser.add_argument("--json", default=None, help="also write the result here")
    args = parser.parse_args(argv)
    result = measure(args.lateral, args.steps, args.rounds, args.nodes)
    print(f"{result['atoms']} atoms ({result['bed_particles']} with {args.nodes}-node profiles), "
          f"coupled every step, {args.rounds} x {args.steps} steps per mode")
    print(f"DEM only   : {result['dem_only_median_us']:8.0f} us/step (median; blocks "
          + ", ".join(f"{t:.0f}" for t in result["dem_only_us"]) + ")")
    print(f"coupled    : {result['coupled_median_us']:8.0f} us/step (median; blocks "
          + ", ".join(f"{t:.0f}" for t in result["coupled_us"]) + ")")
    print(f"overhead   : {result['overhead_percent']:8.1f} % of the DEM step (ratio of the "
          f"medians); {result['overhead_percent_paired_median']:.1f} % (median of the paired "
          f"rounds: " + ", ".join(f"{p:.1f}" for p in result["overhead_percent_per_round"])
          + ")")
    print("breakdown  : " + ", ".join(f"{name} {value:.0f} us" for name, value in
                                      result["breakdown_median_us"].items()))
    split = result["parscale_isolated_us"]
    print(f"parscale   : step {split['solver_step']:.0f} us, of which the integrator "
          f"{split['integrator_step']:.0f} us (isolated, warm caches)")
    if args.json:
        from pyutils.io import write_json_atomic
        write_json_atomic(args.json, result)
    return result


if __name__ == "__main__":
    main()
