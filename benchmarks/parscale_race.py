"""Race ParScale-PUBLIC's C++ binary against ``python -m parscale run`` on the same generated
ParScale case folders (issue 14 item 4). Not part of CI.

    .venv/bin/python benchmarks/parscale_race.py [--build] [--prefix /work/runs/parscale_build]
        [--counts 1 1000 10000] [--nodes 25] [--repeats 3]

``--build`` clones https://github.com/CFDEMproject/ParScale-PUBLIC into PREFIX/src and builds it
as /work/shared/notes/platform.md describes (bundled SUNDIALS 2.5.0, chemkinReader,
``make fedora_fpic_noHDF5``; Debian needs qtbase5-dev and libboost-regex-dev; no source patches).
Without a build under PREFIX the race is skipped with a message (exit 0). Each race alternates
the two programs ``--repeats`` times on the same folder and prints the median wall time and the
mean relative error against Crank's series at t = 2, 5, 8, 10 s (ParScale's folder names drift,
``3.010000``: its folder nearest to each time is read). The build path has not been exercised by
the session that wrote this script (no ParScale build on the machine then): check it once.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from parscale_end_to_end import crank, make_case  # noqa: E402

BINARY = "pasc_fedora_fpic_noHDF5"


def environment(prefix: Path) -> dict:
    source = prefix / "src"
    third = source / "thirdParty"
    qt = [f"-I/usr/include/x86_64-linux-gnu/qt5{sub}" for sub in ("", "/QtCore")]
    return dict(os.environ, PASCAL_SRC_DIR=str(source / "src"), PASCAL_INST_DIR=str(prefix / "inst"),
                PASCAL_THIRDPARTY_DIR=str(third),
                PASCAL_SUNDIALS_DIR=str(third / "sundials-2.5.0"), PASCAL_QT5_DIR="/usr",
                PASCAL_HDF5_DIR="", PASCAL_C11_STD="-std=c++11",
                PASCAL_EXTRA_INCLUDES=" ".join(qt + ["-fPIC"]),
                LD_LIBRARY_PATH=":".join([str(prefix / "inst" / "lib"),
                                          str(third / "chemkinReader" / "lib"),
                                          os.environ.get("LD_LIBRARY_PATH", "")]),
                OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")


def build(prefix: Path) -> None:
    source = prefix / "src"
    if not source.exists():
        subprocess.run(["git", "clone", "--depth", "1",
                        "https://github.com/CFDEMproject/ParScale-PUBLIC", str(source)], check=True)
    env = environment(prefix)
    sundials = Path(env["PASCAL_SUNDIALS_DIR"])
    subprocess.run(["./configure", f"--prefix={env['PASCAL_INST_DIR']}",
                    "--with-cflags=-fPIC -O2", "--disable-examples"], cwd=sundials, env=env,
                   check=True)
    subprocess.run(["make", "install"], cwd=sundials, env=env, check=True)
    chemkin = Path(env["PASCAL_THIRDPARTY_DIR"]) / "chemkinReader" / "src"
    for makefile in ("Makefile.shlib", "Makefile.lib"):
        subprocess.run(["make", "-f", makefile, "fedora_fpic"], cwd=chemkin, env=env, check=True)
    subprocess.run(["make", "fedora_fpic_noHDF5"], cwd=source / "src", env=env, check=True)


def parscale_error(folder: Path, nodes: int) -> float:
    names = {float(p.name): p for p in folder.iterdir()
             if p.is_dir() and p.name.replace(".", "", 1).isdigit() and p.name != "0"}
    errors = []
    for t in (2.0, 5.0, 8.0, 10.0):
        nearest = names[min(names, key=lambda value: abs(value - t))]
        data = json.loads((nearest / "heat.json").read_text())["data"]
        values = np.array(list(data.values()))[:, :nodes]
        exact = crank(nodes, t)
        errors.append(float(np.mean(np.abs(values - exact) / exact)))
    return float(np.mean(errors))


def clean(folder: Path) -> None:
    for child in folder.iterdir():
        if child.is_dir() and child.name not in ("0", "settings"):
            shutil.rmtree(child)
        elif child.name in ("heat.vol_avg", ".parscale_output.json"):
            child.unlink()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--build", action="store_true")
    parser.add_argument("--prefix", type=Path, default=Path("/work/runs/parscale_build"))
    parser.add_argument("--counts", type=int, nargs="+", default=[1, 1000, 10000])
    parser.add_argument("--nodes", type=int, nargs="+", default=[25])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--work", type=Path, default=Path("/tmp/parscale_race"))
    args = parser.parse_args()
    if args.build:
        build(args.prefix)
    binary = args.prefix / "src" / "src" / BINARY
    if not binary.is_file():
        print(f"ParScale race skipped: no ParScale build at {binary} (run with --build, see the "
              f"docstring and /work/shared/notes/platform.md)")
        return 0
    env = environment(args.prefix)
    print(f"{'particles':>9} {'nodes':>5} {'program':>12} {'wall [s]':>9} {'error':>9}")
    for count in args.counts:
        for nodes in args.nodes:
            folder = args.work / f"race_{count}x{nodes}"
            make_case(folder, count, nodes)
            walls = {"ParScale C++": [], "parscale": []}
            errors = {}
            for _ in range(args.repeats):
                for program in walls:  # alternated
                    clean(folder)
                    begin = time.perf_counter()
                    if program == "parscale":
                        subprocess.run([sys.executable, "-m", "parscale", "run", str(folder),
                                        "-q"], cwd=ROOT, check=True)
                    else:
                        with open(folder / "in.file") as stdin:
                            subprocess.run(["mpirun", "-np", "1", str(binary)], cwd=folder,
                                           stdin=stdin, env=env, check=True,
                                           stdout=subprocess.DEVNULL)
                    walls[program].append(time.perf_counter() - begin)
                    errors[program] = parscale_error(folder, nodes)
            for program, values in walls.items():
                print(f"{count:9d} {nodes:5d} {program:>12} {statistics.median(values):9.3f} "
                      f"{errors[program]:9.2e}", flush=True)
            shutil.rmtree(folder)
    return 0


if __name__ == "__main__":
    sys.exit(main())
