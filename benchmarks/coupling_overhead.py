"""Coupling overhead: coupled LIGGGHTS-parscale step vs the DEM step alone, in one run.

The bed: H = 15 d_p, phi = 0.64, gamma_dot = 0.1, Pe = 1, Bi = 2, lateral size 14 d_p (3594
bed spheres + 648 wall spheres = 4242 atoms, "4000 particles"); parscale compact4 with 10
radial nodes, backward Euler, coupled every DEM step. One LIGGGHTS instance alternates blocks of

  DEM only : ``run N`` in one call, the coupling callback switched off (the binary's cost per
             step, contact conduction included);
  coupled  : ``CoupledBed.advance(N)`` with the default callback driver: one ``run N`` in which
             LIGGGHTS calls the Fig. 1 exchange + parscale at every step (liggghts.callback);

so that both see the same machine load; the per-step time of each block is recorded.
overhead = (coupled - DEM only) / DEM only, printed as the ratio of the medians and as the
median over rounds of each adjacent (DEM only, coupled) pair, which is less sensitive to other
jobs on the machine. A breakdown (the loop's own timings of the coupled blocks: LIGGGHTS'
steps, the side's read and write, the thermal step) shows where the coupled time goes.

Usage: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/coupling_overhead.py
[--lateral 14] [--steps 200] [--rounds 5] [--json out.json]``; one rank.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time

import numpy as np

from coupling.bed import CoupledBed, CouplingOptions
from liggghts.case import ShearedBedCase

#: the coupled step by the loop's timings: LIGGGHTS' steps, the side's read and write, the
#: thermal state's step (fluid, parscale, A and C held)
PHASES = ("dem", "read and write", "thermal step")


def _block(function, steps: int, cpu: list) -> float:
    """Wall time per step of ``function``; its CPU time per step (this process only, so
    other jobs on the machine do not count) is appended to ``cpu``."""
    started, cpu_started = time.perf_counter(), time.process_time()
    function()
    cpu.append((time.process_time() - cpu_started) / steps)
    return (time.perf_counter() - started) / steps


def measure(lateral: int = 14, steps: int = 200, rounds: int = 5, nodes: int = 10,
            overlap: bool = True) -> dict:
    case = ShearedBedCase(length_ratio=lateral, width_ratio=lateral, peclet=1.0, biot=2.0,
                          initial_profile="fin")
    modes = {"dem": [], "coupled": []}
    cpu = {"dem": [], "coupled": []}
    phases = {name: [] for name in PHASES}
    with tempfile.TemporaryDirectory(prefix="coupling-overhead-") as folder:
        with CoupledBed(case, folder, options=CouplingOptions(nodes=nodes),
                        overlap=overlap) as bed:
            bed.advance(50)  # warm up: neighbour lists, caches, BLAS, the callback's views

            def dem_only():
                bed.engine.run(steps)

            for _ in range(rounds):
                bed.coupling_enabled = False
                modes["dem"].append(_block(dem_only, steps, cpu["dem"]))
                bed.side.write(bed.solver.state[-1])  # Temp back to the surfaces
                bed.coupling_enabled = True
                before = dict(bed.timings)
                modes["coupled"].append(_block(lambda: bed.advance(steps), steps, cpu["coupled"]))
                # where the coupled step goes: the loop's own timings of the block
                after = bed.timings
                for name, key in zip(PHASES, ("dem", "ipc", "coupling")):
                    phases[name].append((after[key] - before[key]) / steps)
            atoms, bed_particles = bed.engine.natoms, bed.side.count
            parscale_split = _parscale_split(bed)
    median = {name: statistics.median(values) for name, values in modes.items()}
    cpu_median = {name: statistics.median(values) for name, values in cpu.items()}
    dem, coupled = modes["dem"], modes["coupled"]
    return {"atoms": atoms, "bed_particles": bed_particles, "nodes": nodes,
            "steps_per_block": steps, "rounds": rounds, "driver": "callback",
            "dem_only_us": [1e6 * t for t in dem], "coupled_us": [1e6 * t for t in coupled],
            "dem_only_median_us": 1e6 * median["dem"],
            "coupled_median_us": 1e6 * median["coupled"],
            "overhead_percent": 100.0 * (median["coupled"] - median["dem"]) / median["dem"],
            "overhead_percent_per_round": [100.0 * (c - d) / d for c, d in zip(coupled, dem)],
            "overhead_percent_paired_median": statistics.median(
                100.0 * (c - d) / d for c, d in zip(coupled, dem)),
            "cpu_median_us": {name: 1e6 * value for name, value in cpu_median.items()},
            "cpu_overhead_percent": 100.0 * (cpu_median["coupled"] - cpu_median["dem"])
            / cpu_median["dem"],
            "cpu_overhead_percent_per_round": [100.0 * (c - d) / d for c, d in
                                               zip(cpu["coupled"], cpu["dem"])],
            "breakdown_median_us": {name: 1e6 * statistics.median(values)
                                    for name, values in phases.items()},
            "parscale_isolated_us": parscale_split}


def _parscale_split(bed, repeats: int = 200) -> dict:
    """parscale.step vs its integrator alone (no input checks, guard or heat bookkeeping), on
    the bed's own arrays, repeated back to back (warm caches): where parscale's time goes."""
    solver = bed.solver
    alpha = bed.alpha_rows.copy()
    fluid_temperature = bed.case.fluid_temperature
    heat = bed.states.contact_rows.copy()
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
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--lateral", type=int, default=14, help="L_x = L_z in d_p (14: ~4000)")
    parser.add_argument("--steps", type=int, default=200, help="DEM steps per block")
    parser.add_argument("--rounds", type=int, default=5, help="DEM-only/coupled block pairs")
    parser.add_argument("--nodes", type=int, default=10, help="radial nodes")
    parser.add_argument("--json", default=None, help="also write the result here")
    parser.add_argument("--inside", action="store_true",
                        help="every exchange inside LIGGGHTS' call (default: a quiet step's "
                             "beside LIGGGHTS' next step; CPU time then counts both threads)")
    args = parser.parse_args(argv)
    result = measure(args.lateral, args.steps, args.rounds, args.nodes,
                     overlap=not args.inside)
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
    print(f"CPU time   : DEM only {result['cpu_median_us']['dem']:.0f}, coupled "
          f"{result['cpu_median_us']['coupled']:.0f} us/step: overhead "
          f"{result['cpu_overhead_percent']:.1f} % (rounds: " + ", ".join(
              f"{p:.1f}" for p in result["cpu_overhead_percent_per_round"])
          + "; this process's CPU only, immune to other jobs)")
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
