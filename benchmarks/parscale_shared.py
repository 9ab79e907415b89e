"""The threaded kernel on a shared machine (issue 14 item 3): median time per BDF2 step of the
README's example (1e5 particles x 10 nodes, scalar alpha, T_f, Q) with and without one
competing busy process, for parscale's default (serial or threaded step by its measured cost,
parscale.kernels.ThreadChoice; threaded: OpenMP with passive waiting and 8 chunks of blocks per
thread dealt out dynamically), always threaded (PARSCALE_ADAPTIVE_THREADS=0), the static
split into one chunk per thread, the old behaviour (static and spinning, OMP_WAIT_POLICY=ACTIVE)
and one thread.

    .venv/bin/python benchmarks/parscale_shared.py [--steps 200] [--count 100000]

Each configuration runs in its own process (the OpenMP runtime reads its settings once); the
configurations alternate and repeat twice. Prints the median, fastest and 90th percentile.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHILD = r"""
import json, sys, time
import numpy as np
from parscale import Particles, ParticleHeatSolver, kernels
count, steps = int(sys.argv[1]), int(sys.argv[2])
solver = ParticleHeatSolver(Particles.create(count, 5e-3, 1.0, 1000.0, 300.0), nodes=10,
                            integrator="bdf2", initial_temperature=800.0)
for _ in range(5):  # compile / load, launch the threads
    solver.step(1e-3, heat_transfer_coefficient=100.0, fluid_temperature=300.0, heat_rate=0.01)
times = []
for _ in range(steps):
    begin = time.perf_counter()
    solver.step(1e-3, heat_transfer_coefficient=100.0, fluid_temperature=300.0, heat_rate=0.01)
    times.append(time.perf_counter() - begin)
print(json.dumps({"times": times, "threads": kernels.CHUNKS,
                  "parallel": kernels.uses_parallel(solver.state)}))
"""
CONFIGURATIONS = {
    "default": {},  # adaptive: serial or threaded by measured cost, passive wait, 8 chunks
    "always threaded": {"PARSCALE_ADAPTIVE_THREADS": "0"},  # the default before adaptive
    "static chunks": {"PARSCALE_CHUNKS_PER_THREAD": "1"},
    "static, spinning (old)": {"PARSCALE_CHUNKS_PER_THREAD": "1", "OMP_WAIT_POLICY": "ACTIVE"},
    "one thread": {"NUMBA_NUM_THREADS": "1"},
}


def measure(environment: dict, count: int, steps: int) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", **environment)
    done = subprocess.run([sys.executable, "-c", CHILD, str(count), str(steps)], cwd=ROOT,
                          env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--count", type=int, default=100_000)
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; "
          f"{args.count} particles x 10 nodes, BDF2, {args.steps} steps per run")
    results: dict = {}
    for repeat in range(2):
        for busy in (False, True):
            competitor = subprocess.Popen([sys.executable, "-c", "while True: pass"]) \
                if busy else None
            try:
                for name, environment in CONFIGURATIONS.items():
                    found = measure(environment, args.count, args.steps)
                    results.setdefault((name, busy), []).extend(found["times"])
                    results[(name, busy, "threads")] = found["threads"]
            finally:
                if competitor is not None:
                    competitor.kill()
                    competitor.wait()
    # (a competitor is killed in the finally above; ^C kills it too)
    print(f"{'configuration':<24} {'competitor':>10} {'threads':>7} {'median ms':>9} "
          f"{'fastest':>8} {'p90':>8}")
    import numpy as np
    for busy in (False, True):
        for name in CONFIGURATIONS:
            times = np.array(results[(name, busy)]) * 1e3
            print(f"{name:<24} {'busy' if busy else 'none':>10} "
                  f"{results[(name, busy, 'threads')]:>7} {np.median(times):9.2f} "
                  f"{times.min():8.2f} {np.percentile(times, 90):8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
