"""The native writer at scale (issue 13 item 9): 1e5 particles x 10 nodes x 200 output times.

    .venv/bin/python benchmarks/parscale_writer.py [--count 100000] [--nodes 10]
        [--outputs 200] [--time-step 0.05] [--work /tmp/parscale_writer]

Runs ``python -m parscale run`` on a generated native case (the Table 6 sphere, BDF2) and
prints the whole process's wall and CPU time, the solve time, the part of it spent streaming
the output files, the peak resident memory (ru_maxrss of the child) and the size written.
The writer streams ``profiles.npy`` / ``surface.npy`` per output time (and the CSV twins only
where the profiles hold <= 1e7 values), so memory should not grow with the output count.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--count", type=int, default=100_000)
    parser.add_argument("--nodes", type=int, default=10)
    parser.add_argument("--outputs", type=int, default=200)
    parser.add_argument("--time-step", type=float, default=0.05)
    parser.add_argument("--work", type=Path, default=Path("/tmp/parscale_writer"))
    args = parser.parse_args()
    if args.work.exists():
        shutil.rmtree(args.work)
    args.work.mkdir(parents=True)
    end = 10.0
    case = {"title": "writer benchmark",
            "particles": {"count": args.count, "radius": 5e-3, "conductivity": 1.0,
                          "density": 1000.0, "heat_capacity": 300.0},
            "grid": {"nodes": args.nodes}, "integrator": {"name": "bdf2",
                                                          "time_step": args.time_step},
            "initial_temperature": 800.0,
            "surface": {"heat_transfer_coefficient": 100.0, "fluid_temperature": 300.0},
            "end_time": end,
            "output_times": [end * (k + 1) / args.outputs for k in range(args.outputs)]}
    path = args.work / "case.json"
    path.write_text(json.dumps(case))
    output = args.work / "out"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    begin = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "parscale", "run", str(path), "-o",
                           str(output)], cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - begin
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        print(done.stdout[-2000:], done.stderr[-2000:])
        return 1
    line = done.stdout.strip().splitlines()[-1]
    solve = float(re.search(r"solve ([0-9.]+) s", line).group(1))
    streaming = float(re.search(r"streaming output ([0-9.]+) s", line).group(1))
    written = sum(p.stat().st_size for p in output.iterdir())
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"{args.count} particles x {args.nodes} nodes x {args.outputs} output times, "
          f"{int(end / args.time_step)} BDF2 steps")
    print(f"wall {wall:.2f} s, CPU {cpu:.2f} s, solve {solve:.2f} s, of which streaming the "
          f"output {streaming:.2f} s (stepping alone {solve - streaming:.2f} s), then "
          f"{line.split('write ')[1].split(',')[0]} for series.csv/result.json and the commit")
    print(f"peak memory {after.ru_maxrss / 1024:.0f} MiB (ru_maxrss of the children), "
          f"written {written / 2**30:.2f} GiB: {', '.join(sorted(p.name for p in output.iterdir()))}")
    shutil.rmtree(args.work)
    return 0


if __name__ == "__main__":
    sys.exit(main())
