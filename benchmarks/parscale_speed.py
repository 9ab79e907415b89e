#!/usr/bin/env python
"""Benchmark: batched implicit (BDF2) vs CVODE per particle (ParScale's way) vs one-system
CVODE, at matched accuracy, 1e3 ... 1e6 particles, 10 and 25 nodes. Prints its figures.

    .venv/bin/python benchmarks/parscale_speed.py           # full table (several minutes)
    .venv/bin/python benchmarks/parscale_speed.py --quick   # 1e3 ... 1e5, 10 nodes
    .venv/bin/python benchmarks/parscale_speed.py --coupled # only the coupled-bed step

Both table modes then print the cost per particle-step of backward Euler and BDF2 at 1e4, 1e5
(and, full, 1e6) particles x 10 nodes with its spread (wall time: above
parscale.kernels.PARALLEL_BYTES of state the step runs on all of numba's threads), and end with the coupled-bed step: ParticleHeatSolver.step as coupling/bed.py
calls it every DEM step (3600 particles x 10 nodes, compact4, backward Euler, alpha and Q per
particle), compiled kernel and numpy path measured in the same run.
"""
import argparse
import os
import sys

# memory-bound small products: BLAS threads only add overhead (see README); set before numpy loads
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from parscale import benchmark, kernels  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--coupled", action="store_true", help="only the coupled-bed step")
    args = parser.parse_args()
    if args.coupled:
        print_coupled()
        return 0
    if args.quick:
        rows = benchmark.run(counts=(1_000, 10_000, 100_000), node_counts=(10,))
    else:
        rows = benchmark.run()
    print()
    print(benchmark.markdown_table(rows))
    counts = (10_000, 100_000) if args.quick else (10_000, 100_000, 1_000_000)
    flat = benchmark.flatness(counts=counts)
    print(f"\ncost per particle-step, 10 nodes, solver.step (wall time: states above "
          f"{kernels.PARALLEL_BYTES / 1e6:g} MB step on {kernels.CHUNKS} threads; fastest of 7 "
          f"steps, minimum of 5 rounds; spread: the largest deviation from the mean of the "
          f"counts, target 20 %):")
    print(benchmark.format_flatness(flat))
    print_coupled()
    return 0


def print_coupled():
    """solver.step at the coupled bed's size, compiled and numpy path interleaved (medians of
    repeated rounds: other jobs share the machine)."""
    results = {}
    for _ in range(3):
        for compiled in (True, False):
            for per_particle in (False, True):
                median, fastest = benchmark.coupled_step_time(compiled=compiled,
                                                              fluid_per_particle=per_particle,
                                                              repeats=1000)
                results.setdefault((compiled, per_particle), []).append((median, fastest))
    print("\ncoupled-bed step, 3600 particles x 10 nodes, compact4, backward_euler, alpha and Q "
          "per particle [us, median (fastest)]:")
    for (compiled, per_particle), values in results.items():
        median = 1e6 * float(np.median([value[0] for value in values]))
        fastest = 1e6 * min(value[1] for value in values)
        print(f"  {'compiled kernel' if compiled else 'numpy path     '}  T_f "
              f"{'per particle' if per_particle else 'shared      '}: {median:6.1f} "
              f"({fastest:.1f})")


if __name__ == "__main__":
    sys.exit(main())
