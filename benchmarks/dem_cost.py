"""DEM step cost of the sheared bed vs particle count, with and without heat.

Prints particles x steps per second (and microseconds per particle-step) for beds of about
1e3, 4e3 and 1.6e4 spheres (H = 15 d_p, phi = 0.64, gamma_dot = 0.1) in three modes:
  mechanics  : no heat fix, ``run N`` in one call
  conduction : heat/gran/conduction, ``run N`` in one call
  driver     : conduction plus liggghts.bed.ShearedBed.advance (regions A/C and fluid cooling
               written from Python before every step, ``run 1`` per step): what the coupling
               layer pays.
and the Python part of one driver step alone (extract views, clamp A/C, write heatSource).
Usage: ``.venv/bin/python benchmarks/dem_cost.py [--steps 400] [--sizes 7 15 30]``; one rank.
"""
from __future__ import annotations

import argparse
import tempfile
import time

from liggghts.bed import ShearedBed
from liggghts.case import ShearedBedCase


def measure(lateral: int, steps: int, mode: str) -> tuple[int, float]:
    case = ShearedBedCase(length_ratio=lateral, width_ratio=lateral, biot=2.0, peclet=1.0,
                          initial_profile="fin")
    with tempfile.TemporaryDirectory(prefix="dem-cost-") as folder:
        with ShearedBed(case, folder, heat=(mode != "mechanics")) as bed:
            warm = max(steps // 4, 20)
            bed.engine.run(warm)
            started = time.perf_counter()
            if mode == "driver":
                bed.advance(steps)
            elif mode == "python":
                for _ in range(steps):
                    bed._apply_thermal_conditions()
            else:
                bed.engine.run(steps)
            elapsed = time.perf_counter() - started
            return bed.engine.natoms, elapsed


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--sizes", type=int, nargs="+", default=[7, 15, 30],
                        help="lateral box sizes in d_p (7, 15, 30 give ~1e3, 4e3, 1.6e4 spheres)")
    args = parser.parse_args(argv)
    print(f"{'particles':>9} {'mode':>10} {'steps':>6} {'seconds':>8} "
          f"{'particle-steps/s':>16} {'us/particle-step':>16}")
    for lateral in args.sizes:
        for mode in ("mechanics", "conduction", "driver", "python"):
            steps = max(int(args.steps * 1000 / (18 * lateral * lateral)), 50) if lateral > 7 \
                else args.steps
            particles, seconds = measure(lateral, steps, mode)
            if mode == "python":
                print(f"{particles:>9} {'python':>10} {steps:>6} {seconds:>8.3f}   Python per "
                      f"driver step: {1e6 * seconds / steps:.1f} us", flush=True)
                continue
            rate = particles * steps / seconds
            print(f"{particles:>9} {mode:>10} {steps:>6} {seconds:>8.3f} {rate:>16.3e} "
                  f"{1e6 / rate:>16.3f}", flush=True)


if __name__ == "__main__":
    main()
