"""IPC cost of the Lees-Edwards coupled bed (coupling.lees_edwards): LAMMPS in a child process,
parscale here, per-atom arrays in a memory-mapped file, one message each way per coupling step.

The bed: H = 15 d_p, phi = 0.64, gamma_dot = 0.1, Pe = 1, Bi = 2, lateral ``--lateral`` d_p
(6: 660 spheres); compact4, 10 nodes, backward Euler. Two beds run side by side, alternating
blocks of ``--steps`` DEM steps so that both see the same machine load:

  coupled  : coupled every DEM step (n = 1);
  DEM only : the same bed coupled every ``--steps`` steps (one exchange per block).

Per coupling step of the coupled bed it prints (medians over ``--rounds`` blocks):
  ipc       the child's callback time less the parent's steps 2-6: buffer copies in the
            child, the two messages and the waking up of each process (bed.timings["ipc"]);
  of which  child work (callback less its wait for the parent) and message latency (the
            child's wait less the parent's work);
  coupling  steps 2-6 in the parent (bed.timings["coupling"]);
  overhead  (coupled - DEM only) per step: everything coupling every step costs, including
            LAMMPS calling Python;
and an empty round trip (``bed.ping()``: min and median of 500).

Usage: ``OPENBLAS_NUM_THREADS=1 LAMMPS_PYTHON=$PWD/.venv-lammps/bin/python .venv/bin/python
benchmarks/lees_edwards_ipc.py [--lateral 6] [--steps 400] [--rounds 5] [--json out.json]``.
The 2 vCPUs here are shared with other jobs: the message latency is mostly the scheduler
waking the other process, and grows with the machine's load (see the load average printed).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time

from coupling.bed import CouplingOptions
from coupling.lees_edwards import LeesEdwardsCoupledBed
from liggghts.case import ShearedBedCase


def measure(lateral: int = 6, steps: int = 400, rounds: int = 5) -> dict:
    case = ShearedBedCase(length_ratio=lateral, width_ratio=lateral, peclet=1.0, biot=2.0,
                          initial_profile="fin")
    names = ("ipc", "child_work", "latency", "coupling", "coupled_step", "dem_step")
    samples = {name: [] for name in names}
    with tempfile.TemporaryDirectory(prefix="lees-edwards-ipc-") as folder:
        with LeesEdwardsCoupledBed(case, f"{folder}/coupled") as coupled, \
                LeesEdwardsCoupledBed(case, f"{folder}/dem",
                                      options=CouplingOptions(coupling_interval=steps)) as dem:
            coupled.advance(steps)  # warm up: compiled kernels, neighbour lists, views
            dem.advance(steps)
            pings = sorted(coupled.ping() for _ in range(500))
            for _ in range(rounds):
                before = dict(coupled.timings), dict(coupled.child_timings)
                count = coupled.coupling_count
                started = time.perf_counter()
                coupled.advance(steps)
                samples["coupled_step"].append((time.perf_counter() - started) / steps)
                started = time.perf_counter()
                dem.advance(steps)
                samples["dem_step"].append((time.perf_counter() - started) / steps)
                couplings = coupled.coupling_count - count
                timing = {k: v - before[0][k] for k, v in coupled.timings.items()}
                child = {k: v - before[1][k] for k, v in coupled.child_timings.items()}
                samples["ipc"].append(timing["ipc"] / couplings)
                samples["coupling"].append(timing["coupling"] / couplings)
                samples["child_work"].append((child["callback"] - child["wait"]) / couplings)
                samples["latency"].append((child["wait"] - timing["coupling"]) / couplings)
            particles = coupled.solver.particles.count
    result = {name: statistics.median(values) for name, values in samples.items()}
    result["overhead"] = result["coupled_step"] - result["dem_step"]
    result.update(particles=particles, steps=steps, rounds=rounds, ping_min=pings[0],
                  ping_median=pings[len(pings) // 2], load_average=os.getloadavg()[0])
    return result


def main() -> None:
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--lateral", type=int, default=6)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--json", help="also write the figures to this JSON file")
    args = parser.parse_args()
    result = measure(args.lateral, args.steps, args.rounds)
    us = 1e6
    print(f"{result['particles']} particles, load average {result['load_average']:.2f}")
    print(f"empty round trip: min {us * result['ping_min']:.1f} us, median "
          f"{us * result['ping_median']:.1f} us")
    print(f"per coupling step: ipc {us * result['ipc']:.0f} us (child work "
          f"{us * result['child_work']:.0f} us, message latency {us * result['latency']:.0f} us)"
          f", coupling (parscale etc.) {us * result['coupling']:.0f} us")
    print(f"DEM step {us * result['dem_step']:.0f} us, coupled step "
          f"{us * result['coupled_step']:.0f} us: overhead {us * result['overhead']:.0f} us "
          f"({result['overhead'] / result['dem_step']:.0%} of the DEM step)")
    if args.json:
        with open(args.json, "w") as stream:
            json.dump(result, stream, indent=1)


if __name__ == "__main__":
    main()
