"""The coupled-mode step (issue 14 item 2): time per coupling step of parscale's coupled path
against ParScale-PUBLIC's per-particle CVODE, at 1e3, 1e4, 1e5 particles x 10 and 25 nodes.

    .venv/bin/python benchmarks/parscale_coupled_step.py [--counts 1000 10000 100000]
        [--nodes 10 25] [--time-step 1e-3] [--short-steps 5] [--extra-steps N] [--repeats 2]
        [--prefix /work/runs/parscale_build] [--source DIR]

parscale: ``ParticleHeatSolver.step`` as coupling/bed.py's ``particle_step`` calls it every
coupling step (compact4, backward Euler: the coupling's defaults), with alpha, T_f and a heat rate
Q given per particle and changed every step (the Table 6 sphere, alpha = 100 W/m^2/K,
T_f = 300 K, each varied by a few per cent from step to step, Q ~ 1e-3 W). It runs in a child
process twice: with numba's default threads (what a user gets) and with NUMBA_NUM_THREADS=1 (one
core, as ParScale uses); the median of the timed steps (after 5 untimed ones) is printed.

ParScale: the real binary built by benchmarks/parscale_race.py ``--build``, on the Table 6 sphere
replicated to N particles (benchmarks/parscale_end_to_end.make_case), with ``control timeStep``
= the coupling time step, one output at the end, the integrator settings of ParScale's own heat
verification case (CVODE, CVDiag, relTol 1e-3, absTol 1e-5, deltaTInit 1e-6, maxord 3: the
settings the project's ParScale example ships), and ``coupling json`` ramping the fluid
temperature linearly (``applyToAllParticles``, ``applyAt fluid``, ``pullEvery 1``), so T_f
changes every step and ParScale pulls it every step. Its per-step cost is the difference of a
short and a long run divided by the difference of their step counts (``--short-steps``,
``--extra-steps``), which removes start-up, reading and writing; measured in CPU time (user +
system of mpirun and ParScale: on a shared, loaded machine the wall-time difference of two runs
is noise) and, for reference, in wall time. parscale's 1-thread CPU per step is
``time.process_time`` over the timed steps; the ratio of the two CPU figures is the comparison
on one core each. How this mirrors coupled mode, and what differs, is in
benchmarks/README.md (section "The coupled-mode step").

The two programs alternate; each row repeats ``--repeats`` times and prints medians. Without a
ParScale build the ParScale column is skipped with a message. Not part of CI.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from parscale_end_to_end import make_case  # noqa: E402
from parscale_race import BINARY, environment  # noqa: E402

CHILD = r"""
import json, sys, time
import numpy as np
from parscale import Particles, ParticleHeatSolver, kernels
count, nodes, dt, steps = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
particles = Particles.create(count, radius=5e-3, conductivity=1.0, density=1000.0,
                             heat_capacity=300.0)
# the coupling's solver (coupling/bed.py: compact4, backward_euler by default)
solver = ParticleHeatSolver(particles, nodes=nodes, scheme="compact4",
                            integrator="backward_euler", initial_temperature=800.0)
rng = np.random.default_rng(1)
base_alpha = 100.0 * (1.0 + 0.1 * rng.random(count))
base_fluid = 300.0 + 5.0 * rng.random(count)
alpha, fluid, heat = np.empty(count), np.empty(count), np.empty(count)
times = []
cpu = 0.0
for step in range(steps + 5):
    phase = 0.1 * step
    # new surface data every step, written into the arrays the coupling hands on
    np.multiply(base_alpha, 1.0 + 0.05 * np.sin(phase), out=alpha)
    np.add(base_fluid, 10.0 * np.sin(0.5 * phase), out=fluid)
    np.multiply(base_alpha, 1e-5 * np.cos(phase), out=heat)
    begin, begin_cpu = time.perf_counter(), time.process_time()
    solver.step(dt, heat_transfer_coefficient=alpha, fluid_temperature=fluid, heat_rate=heat)
    if step >= 5:  # the first steps compile / load the kernel and start the threads
        times.append(time.perf_counter() - begin)
        cpu += time.process_time() - begin_cpu
print(json.dumps({"median": float(np.median(times)), "fastest": float(min(times)),
                  "cpu": cpu / steps,
                  "threads": kernels.CHUNKS, "parallel": bool(kernels.uses_parallel(solver.state)),
                  "surface": float(solver.surface_temperature.mean())}))
"""

COUPLING_JSON = """{
  "properties": {"verbose": false, "pullEvery": 1},
  "setBCs": {
    "fluidTemperature": {
      "dataField": "heat", "type": "applyToAllParticles", "applyAt": "fluid",
      "times": [0, %(end)g], "values": [300, %(end_value)g]
    }
  }
}
"""


def parscale_step(count: int, nodes: int, dt: float, steps: int, threads: str | None) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    if threads is not None:
        env["NUMBA_NUM_THREADS"] = threads
    done = subprocess.run([sys.executable, "-c", CHILD, str(count), str(nodes), str(dt),
                           str(steps)], cwd=ROOT, env=env, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"parscale child failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def parscale_public_case(folder: Path, count: int, nodes: int, dt: float, steps: int) -> None:
    """The Table 6 case with timeStep dt, ``steps`` steps, one output, T_f ramped by json."""
    make_case(folder, count, nodes)
    end = steps * dt
    text = (folder / "in.file").read_text()
    text = re.sub(r"control outputTimeStep\s+\S+", f"control outputTimeStep {end:.10g}", text)
    text = re.sub(r"control timeStep\s+\S+", f"control timeStep {dt:.10g}", text)
    text = re.sub(r"control run\s+\S+", f"control run {end:.10g}", text)
    text = re.sub(r"^coupling\s+none", "coupling json", text, flags=re.M)
    (folder / "in.file").write_text(text)
    # T_f rises by 10 K per 100 steps: a new value every step
    (folder / "settings" / "coupling_json.json").write_text(
        COUPLING_JSON % {"end": end, "end_value": 300.0 + 0.1 * steps})


def parscale_public_run(folder: Path, binary: Path, env: dict) -> tuple[float, float]:
    """Wall and CPU seconds (user + system of mpirun and ParScale) of one whole run."""
    for child in folder.iterdir():
        if child.is_dir() and child.name not in ("0", "settings"):
            shutil.rmtree(child)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    begin = time.perf_counter()
    with open(folder / "in.file") as stdin:
        done = subprocess.run(["mpirun", "-np", "1", str(binary)], cwd=folder, stdin=stdin,
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True)
    wall = time.perf_counter() - begin
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode:
        raise SystemExit(f"ParScale failed in {folder}:\n{done.stdout[-3000:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--counts", type=int, nargs="+", default=[1000, 10000, 100000])
    parser.add_argument("--nodes", type=int, nargs="+", default=[10, 25])
    parser.add_argument("--time-step", type=float, default=1e-3, help="coupling dt [s]")
    parser.add_argument("--short-steps", type=int, default=5,
                        help="ParScale's short run [steps]")
    parser.add_argument("--extra-steps", type=int, default=None,
                        help="steps the long run adds (default: 4e6 / (particles x nodes), "
                             "within 10 ... 200)")
    parser.add_argument("--parscale-steps", type=int, default=200,
                        help="timed parscale steps per measurement")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--prefix", type=Path, default=Path("/work/runs/parscale_build"))
    parser.add_argument("--source", type=Path, default=None)
    parser.add_argument("--work", type=Path, default=Path("/tmp/parscale_coupled_step"))
    args = parser.parse_args()
    source = (args.source or args.prefix / "src").resolve()
    binary = source / "src" / BINARY
    have_binary = binary.is_file()
    if not have_binary:
        print(f"ParScale column skipped: no ParScale build at {binary} (benchmarks/"
              f"parscale_race.py --build)")
    env = environment(args.prefix, source)
    dt = args.time_step
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; "
          f"coupling dt {dt:g} s")
    print(f"{'particles':>9} {'nodes':>5} | {'ParScale CPU':>12} {'wall':>8} | "
          f"{'parscale':>8} {'1 thread':>8} {'1 thr CPU':>9} | {'ratio CPU':>9} "
          f"{'ratio wall':>10}   [ms per step; ratios: ParScale CPU / parscale 1-thread CPU, "
          f"ParScale wall / parscale default wall]")
    for count in args.counts:
        for nodes in args.nodes:
            cases = {}
            short = args.short_steps
            long_ = short + (args.extra_steps or min(200, max(10, round(4e6 / (count * nodes)))))
            if have_binary:
                for steps in (short, long_):
                    cases[steps] = args.work / f"c{count}x{nodes}_{steps}"
                    parscale_public_case(cases[steps], count, nodes, dt, steps)
            ours, single, single_cpu, their_wall, their_cpu = [], [], [], [], []
            for _ in range(args.repeats):  # alternated
                ours.append(parscale_step(count, nodes, dt, args.parscale_steps, None)["median"])
                if have_binary:
                    runs = {steps: parscale_public_run(cases[steps], binary, env)
                            for steps in (short, long_)}
                    their_wall.append((runs[long_][0] - runs[short][0]) / (long_ - short))
                    their_cpu.append((runs[long_][1] - runs[short][1]) / (long_ - short))
                one = parscale_step(count, nodes, dt, args.parscale_steps, "1")
                single.append(one["median"])
                single_cpu.append(one["cpu"])
            mine = 1e3 * statistics.median(ours)
            one, one_cpu = 1e3 * statistics.median(single), 1e3 * statistics.median(single_cpu)
            if their_cpu:
                cvode_cpu = 1e3 * statistics.median(their_cpu)
                cvode_wall = 1e3 * statistics.median(their_wall)
                print(f"{count:9d} {nodes:5d} | {cvode_cpu:12.3f} {cvode_wall:8.3f} | "
                      f"{mine:8.3f} {one:8.3f} {one_cpu:9.3f} | {cvode_cpu / one_cpu:9.0f} "
                      f"{cvode_wall / mine:10.0f}", flush=True)
            else:
                print(f"{count:9d} {nodes:5d} | {'-':>12} {'-':>8} | {mine:8.3f} {one:8.3f} "
                      f"{one_cpu:9.3f} |", flush=True)
            for folder in cases.values():
                shutil.rmtree(folder)
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
