"""End to end ``python -m parscale run DIR`` on ParScale case folders: the paper's Table 6 sphere
(parscale/examples/parscale_public_sphere) replicated to N particles, whole process timed.

    .venv/bin/python benchmarks/parscale_end_to_end.py [--counts 1 1000 10000 100000]
        [--nodes 10 25] [--repeats 3] [--work /tmp/parscale_e2e]

Prints, per (particles, nodes): the median wall time of the whole process (start-up, reading,
solving, writing), its CPU time (user + system: the process is single-threaded, so on a busy
shared machine this is what its wall time would be on an idle one), the solve time the run
reports (stepping and streaming the time folders), and the mean relative error against Crank's
series at t = 2, 5, 8, 10 s over all nodes and particles (the error ParScale's race quotes).
The ParScale C++ figures to compare with are in issue 14 / benchmarks/README.md (56.6 s at 1e4 x
25 nodes, 558 s at 1e5 x 25, 0.39 s at 1 particle).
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

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
EXAMPLE = ROOT / "parscale" / "examples" / "parscale_public_sphere"


def make_case(folder: Path, count: int, nodes: int) -> None:
    """The Table 6 example replicated to ``count`` particles with ``nodes`` grid points."""
    if folder.exists():
        shutil.rmtree(folder)
    shutil.copytree(EXAMPLE, folder)
    text = (folder / "in.file").read_text()
    text = re.sub(r"nGridPoints\s+\d+", f"nGridPoints {nodes}", text)
    text = re.sub(r"number_particles\s+\d+", f"number_particles {count}", text)
    (folder / "in.file").write_text(text)
    row = ",".join(["800"] * nodes + ["300"])
    with open(folder / "0" / "heat.json", "w") as stream:
        stream.write('{"name": "heat", "data": {\n')
        stream.write(",\n".join(f'"{i}": [{row}]' for i in range(1, count + 1)))
        stream.write("\n}}\n")
    with open(folder / "0" / "radius.json", "w") as stream:
        stream.write('{"name": "radius", "data": {\n')
        stream.write(",\n".join(f'"{i}": [0.005]' for i in range(1, count + 1)))
        stream.write("\n}}\n")


def crank(nodes: int, time_: float) -> np.ndarray:
    from pyutils.analytical import sphere_cooling_theta
    radius, conductivity, alpha = 5e-3, 1.0, 100.0
    diffusivity = conductivity / (1000.0 * 300.0)
    theta = sphere_cooling_theta(np.linspace(0, 1, nodes), diffusivity * time_ / radius**2,
                                 2 * alpha * radius / conductivity)
    return 300.0 + 500.0 * theta


def error(folder: Path, nodes: int) -> float:
    errors = []
    for t in (2.0, 5.0, 8.0, 10.0):
        data = json.loads((folder / f"{t:.6f}" / "heat.json").read_text())["data"]
        values = np.array(list(data.values()))[:, :nodes]
        exact = crank(nodes, t)
        errors.append(float(np.mean(np.abs(values - exact) / exact)))
    return float(np.mean(errors))


def run_once(folder: Path, extra: list[str]) -> tuple[float, float, float]:
    for child in folder.iterdir():  # results of the previous repeat (this script made them)
        if child.is_dir() and re.fullmatch(r"\d+\.\d{6}", child.name):
            shutil.rmtree(child)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    begin = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "parscale", "run", str(folder), "--overwrite",
                           *extra], cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - begin
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if done.returncode != 0:
        raise SystemExit(f"parscale failed ({done.returncode}):\n{done.stdout}\n{done.stderr}")
    match = re.search(r"solve ([0-9.]+) s", done.stdout)
    return wall, cpu, float(match.group(1)) if match else float("nan")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--counts", type=int, nargs="+", default=[1, 1000, 10000, 100000])
    parser.add_argument("--nodes", type=int, nargs="+", default=[10, 25])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--work", type=Path, default=Path("/tmp/parscale_e2e"))
    parser.add_argument("--extra", nargs=argparse.REMAINDER, default=[],
                        help="further arguments for 'parscale run'")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"{'particles':>9} {'nodes':>5} {'wall [s]':>9} {'CPU [s]':>8} {'solve [s]':>9} "
          f"{'error':>9}")
    for count in args.counts:
        for nodes in args.nodes:
            folder = args.work / f"table6_{count}x{nodes}"
            make_case(folder, count, nodes)
            walls, cpus, solves = [], [], []
            for _ in range(args.repeats):
                wall, cpu, solve = run_once(folder, args.extra)
                walls.append(wall)
                cpus.append(cpu)
                solves.append(solve)
            print(f"{count:9d} {nodes:5d} {statistics.median(walls):9.3f} "
                  f"{statistics.median(cpus):8.3f} {statistics.median(solves):9.3f} "
                  f"{error(folder, nodes):9.2e}", flush=True)
            shutil.rmtree(folder)
    return 0


if __name__ == "__main__":
    sys.exit(main())
