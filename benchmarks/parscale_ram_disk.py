"""parscale's whole run on a disk against a RAM disk: how much of writing ParScale's time folders
is the program and how much the bytes (issue 24 item 14).

The Table-6 folder replicated to ``--count`` particles x ``--nodes`` nodes
(:func:`parscale_end_to_end.make_case`, 10 output times) is made once under ``--disk`` and once
under ``--ram`` (tmpfs), and ``python -m parscale run DIR --overwrite`` runs on each in turn,
``--repeats`` times. Then the bare bytes: 10 new files of one time folder's ``heat.json`` size
written with ``os.write`` into each place. Prints wall and CPU time, the run's own solve and
streaming figures, and the bytes' time; compare only numbers from one run.

    .venv/bin/python benchmarks/parscale_ram_disk.py [--count 100000] [--nodes 25]
"""
from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from parscale_end_to_end import make_case  # noqa: E402


def run(folder: Path) -> str:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "parscale", "run", str(folder), "--overwrite"],
                          capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"parscale failed ({done.returncode}): {done.stderr[-2000:]}")
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    found = re.search(r"solve ([\d.]+) s \(of which streaming output ([\d.]+) s\)", done.stdout)
    solve, streaming = found.groups() if found else ("?", "?")
    return f"wall {wall:.2f} s, CPU {cpu:.2f} s, solve {solve} s (streaming {streaming} s)"


def bare_bytes(place: Path, size: int) -> float:
    payload = os.urandom(size)
    started = time.perf_counter()
    for index in range(10):
        descriptor = os.open(place / f"bytes{index}", os.O_WRONLY | os.O_CREAT | os.O_TRUNC,
                             0o644)
        os.write(descriptor, payload)
        os.close(descriptor)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--count", type=int, default=100_000)
    parser.add_argument("--nodes", type=int, default=25)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--disk", type=Path, default=ROOT.parent / "runs")
    parser.add_argument("--ram", type=Path, default=Path("/dev/shm"))
    args = parser.parse_args()
    scratch = {}
    try:
        for name, base in (("disk", args.disk), ("ram disk", args.ram)):
            base.mkdir(parents=True, exist_ok=True)
            scratch[name] = Path(tempfile.mkdtemp(prefix="parscale-ram-disk-", dir=base))
            make_case(scratch[name] / "case", args.count, args.nodes)
        for repeat in range(args.repeats):
            for name, folder in scratch.items():
                print(f"{repeat} {name:8s} {run(folder / 'case')}", flush=True)
        size = max(path.stat().st_size for path in (scratch["disk"] / "case").glob("*/heat.json"))
        for name, folder in scratch.items():
            seconds = [bare_bytes(folder, size) for _ in range(2)]
            print(f"{name:8s} 10 x {size / 1e6:.1f} MB with os.write: "
                  f"{', '.join(f'{s:.2f}' for s in seconds)} s")
    finally:
        for folder in scratch.values():  # made by this script
            shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
