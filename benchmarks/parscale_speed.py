#!/usr/bin/env python
"""Benchmark: batched implicit (BDF2) vs CVODE per particle (ParScale's way) vs one-system
CVODE, at matched accuracy, 1e3 ... 1e6 particles, 10 and 25 nodes. Prints its figures.

    .venv/bin/python benchmarks/parscale_speed.py           # full table (several minutes)
    .venv/bin/python benchmarks/parscale_speed.py --quick   # 1e3 ... 1e5, 10 nodes
"""
import argparse
import os
import sys

# memory-bound small products: BLAS threads only add overhead (see README); set before numpy loads
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from parscale import benchmark  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    if args.quick:
        rows = benchmark.run(counts=(1_000, 10_000, 100_000), node_counts=(10,))
    else:
        rows = benchmark.run()
    print()
    print(benchmark.markdown_table(rows))
    flat = [row["bdf2_ns_per_particle_step"] for row in rows
            if row["particles"] >= 10_000 and row["nodes"] == 10]
    print(f"\ncost per particle-step from 1e4 up, 10 nodes: {min(flat):.0f} ... {max(flat):.0f} ns"
          f" (spread {100 * (max(flat) / min(flat) - 1):.0f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
