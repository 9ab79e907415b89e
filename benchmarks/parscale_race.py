"""Race ParScale-PUBLIC's C++ binary against ``python -m parscale run`` on the same generated
ParScale case folders (issue 14 item 4). Not part of CI.

    .venv/bin/python benchmarks/parscale_race.py [--build] [--prefix /work/runs/parscale_build]
        [--source DIR] [--counts 1 1000 10000] [--nodes 25] [--extra 10000x10] [--repeats 3]

``--build`` builds ParScale-PUBLIC from the source tree at ``--source`` (default PREFIX/src) as
/work/shared/notes/platform.md describes: its bundled SUNDIALS 2.5.0 (``./configure
--prefix=PREFIX/inst --with-cflags="-fPIC -O2" --disable-examples && make install``), its
chemkinReader (``make -f Makefile.shlib fedora_fpic``, ``make -f Makefile.lib fedora_fpic``),
then ``make fedora_fpic_noHDF5`` in src/ (binary src/pasc_fedora_fpic_noHDF5). No source
patches. Debian 12 needs ``apt-get install qtbase5-dev libboost-regex-dev`` (and OpenMPI, g++).
Where the source tree is missing it tries ``git clone`` of the public repository; without
network (this machine) bring the source yourself, e.g. with the project's fetch tool and
``git --git-dir=/work/.mirror/CFDEMproject+ParScale-PUBLIC/repo archive HEAD | tar -x -C
/work/runs/parscale_build/src``, and pass ``--source`` if it lies elsewhere. Built on this
machine on 2026-12-17 from commit b566ae0 (about 23 min wall on the loaded 2-core machine).

Without a build the race is skipped with a message (exit 0). First every ParScale-format
example the project ships (a folder with ``in.file`` under parscale/examples/) is run in the
real ParScale and in parscale (exit 1 if one fails in either; ``--skip-examples`` skips this);
then ``--repeats`` rounds, each running every (particles, nodes) case (the Table 6 sphere
replicated, benchmarks/parscale_end_to_end.make_case) once with the programs alternated
(ParScale, parscale's default integrator, parscale BDF2, then a one-step ParScale run of the
same folder); each run is printed as it ends, and at the end the medians: wall time and CPU time
(user + system of the whole process and its children: on a loaded shared machine the wall time
mostly measures the load; CPU time much less, though it too runs higher than on an idle
machine), the solve time (parscale's own report; ParScale's wall
minus its one-step run's) and the mean relative error against Crank's series at the outputs
nearest t = 2, 5, 8, 10 s, each compared at the time it holds (ParScale writes an output one
step late when its summed time falls short, ``3.010000``, and says so in its ``"time"`` key).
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
sys.path.insert(0, str(ROOT / "benchmarks"))
from parscale_end_to_end import crank, make_case  # noqa: E402

BINARY = "pasc_fedora_fpic_noHDF5"
REPOSITORY = "https://github.com/CFDEMproject/ParScale-PUBLIC"
#: the parscale runs raced: its default integrator for ParScale folders, and BDF2
PARSCALE_VARIANTS = {"parscale": [], "parscale bdf2": ["--integrator", "bdf2"]}


def environment(prefix: Path, source: Path) -> dict:
    third = source / "thirdParty"
    qt = [f"-I/usr/include/x86_64-linux-gnu/qt5{sub}" for sub in ("", "/QtCore")]
    return dict(os.environ, PASCAL_SRC_DIR=str(source / "src"), PASCAL_INST_DIR=str(prefix / "inst"),
                PASCAL_THIRDPARTY_DIR=str(third),
                PASCAL_SUNDIALS_DIR=str(third / "sundials-2.5.0"), PASCAL_QT5_DIR="/usr",
                PASCAL_HDF5_DIR="", PASCAL_C11_STD="-std=c++11",
                PASCAL_EXTRA_INCLUDES=" ".join(qt + ["-fPIC"]),
                LD_LIBRARY_PATH=":".join([str(prefix / "inst" / "lib"),
                                          str(third / "chemkinReader" / "src"),
                                          os.environ.get("LD_LIBRARY_PATH", "")]),
                OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")


def build(prefix: Path, source: Path) -> None:
    if not source.exists():
        print(f"no ParScale source at {source}: cloning {REPOSITORY}", flush=True)
        if subprocess.run(["git", "clone", "--depth", "1", REPOSITORY, str(source)]).returncode:
            raise SystemExit(f"cannot clone {REPOSITORY} (no network?): put a ParScale-PUBLIC "
                             f"source tree at {source} or pass --source DIR")
    env = environment(prefix, source)
    sundials = Path(env["PASCAL_SUNDIALS_DIR"])
    subprocess.run(["./configure", f"--prefix={env['PASCAL_INST_DIR']}",
                    "--with-cflags=-fPIC -O2", "--disable-examples"], cwd=sundials, env=env,
                   check=True)
    subprocess.run(["make", "install"], cwd=sundials, env=env, check=True)
    chemkin = Path(env["PASCAL_THIRDPARTY_DIR"]) / "chemkinReader" / "src"
    for makefile in ("Makefile.shlib", "Makefile.lib"):
        subprocess.run(["make", "-f", makefile, "fedora_fpic"], cwd=chemkin, env=env, check=True)
    subprocess.run(["make", "-j2", "fedora_fpic_noHDF5"], cwd=source / "src", env=env, check=True)


def output_folders(folder: Path) -> dict:
    """Time -> output folder: the time a folder's heat.json states (its ``"time"`` key, else the
    folder name). ParScale writes an output one step late when its summed time falls short of
    the output time (``3.010000`` holds t = 3.01 s, its ``"time"`` says so)."""
    found = {}
    for path in folder.iterdir():
        if path.is_dir() and re.fullmatch(r"\d+\.\d+", path.name) and float(path.name) > 0:
            stated = json.loads((path / "heat.json").read_text()).get("time", path.name)
            found[float(stated)] = path
    return found


def parscale_error(folder: Path, nodes: int) -> float:
    """Mean relative error against Crank's series over all nodes and particles at the output
    nearest to t = 2, 5, 8, 10 s, each compared at the time it holds."""
    names = output_folders(folder)
    errors = []
    for t in (2.0, 5.0, 8.0, 10.0):
        nearest = min(names, key=lambda value: abs(value - t))
        data = json.loads((names[nearest] / "heat.json").read_text())["data"]
        values = np.array(list(data.values()))[:, :nodes]
        exact = crank(nodes, nearest)
        errors.append(float(np.mean(np.abs(values - exact) / exact)))
    return float(np.mean(errors))


def clean(folder: Path) -> None:
    for child in folder.iterdir():
        if child.is_dir() and child.name not in ("0", "settings"):
            shutil.rmtree(child)
        elif child.name in ("heat.vol_avg", ".parscale_output.json"):
            child.unlink()


def run_program(program: str, folder: Path, binary: Path, env: dict) -> dict:
    """One whole-process run on ``folder`` (its earlier results removed first): wall and CPU
    (user + system of the process and its children) seconds, and parscale's reported solve."""
    clean(folder)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    begin = time.perf_counter()
    if program == "ParScale C++":
        with open(folder / "in.file") as stdin:
            done = subprocess.run(["mpirun", "-np", "1", str(binary)], cwd=folder, stdin=stdin,
                                  env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                  text=True)
    else:
        extra = PARSCALE_VARIANTS[program]
        done = subprocess.run([sys.executable, "-m", "parscale", "run", str(folder),
                               "--overwrite", *extra], cwd=ROOT, capture_output=True, text=True,
                              env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    wall = time.perf_counter() - begin
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode:
        raise SystemExit(f"{program} failed ({done.returncode}) in {folder}:\n"
                         f"{done.stdout[-3000:]}\n{done.stderr[-3000:] if done.stderr else ''}")
    match = re.search(r"solve ([0-9.]+) s", done.stdout or "")
    return {"wall": wall, "cpu": (after.ru_utime - before.ru_utime)
            + (after.ru_stime - before.ru_stime),
            "solve": float(match.group(1)) if match else float("nan")}


def one_step_case(folder: Path, target: Path) -> None:
    """``folder`` with one time step and one output: what ParScale spends besides solving."""
    if target.exists():
        shutil.rmtree(target)
    shutil.copytree(folder, target)
    text = (target / "in.file").read_text()
    step = re.search(r"control timeStep\s+(\S+)", text).group(1)
    text = re.sub(r"control outputTimeStep\s+\S+", f"control outputTimeStep {step}", text)
    text = re.sub(r"control run\s+\S+", f"control run {step}", text)
    (target / "in.file").write_text(text)


def check_examples(binary: Path, env: dict, work: Path) -> bool:
    """Run every ParScale-format example the project ships (a folder with in.file under
    parscale/examples/) in the real ParScale and in parscale; print whether each ran and the
    largest relative difference of their heat.json at the output times both wrote."""
    ok = True
    for example in sorted(path.parent for path in (ROOT / "parscale" / "examples").rglob("in.file")):
        results = {}
        for program in ("ParScale C++", "parscale"):
            folder = work / f"example_{example.name}_{'cpp' if program != 'parscale' else 'py'}"
            if folder.exists():
                shutil.rmtree(folder)
            shutil.copytree(example, folder)
            try:
                run_program(program, folder, binary, env)
            except SystemExit as failure:
                print(f"example {example.relative_to(ROOT)}: FAILS in {program}: {failure}")
                ok = False
                continue
            results[program] = output_folders(folder)
        if len(results) < 2:
            continue
        theirs, ours = results["ParScale C++"], results["parscale"]
        differences = []
        for t, path in ours.items():  # the times both wrote (ParScale's drift one step late)
            if t not in theirs:
                continue
            a = np.array(list(json.loads((path / "heat.json").read_text())["data"].values()))
            b = np.array(list(json.loads((theirs[t] / "heat.json").read_text())["data"]
                              .values()))
            differences.append(float(np.max(np.abs(a - b) / np.abs(b))))
        print(f"example {example.relative_to(ROOT)}: runs in ParScale C++ ({len(theirs)} output "
              f"folders) and parscale ({len(ours)}); largest relative difference of heat.json "
              f"at the {len(differences)} times both wrote: {max(differences, default=float('nan')):.1e}")
        for program in ("cpp", "py"):
            shutil.rmtree(work / f"example_{example.name}_{program}")
    return ok


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--build", action="store_true")
    parser.add_argument("--prefix", type=Path, default=Path("/work/runs/parscale_build"))
    parser.add_argument("--source", type=Path, default=None,
                        help="ParScale-PUBLIC source tree (default PREFIX/src)")
    parser.add_argument("--counts", type=int, nargs="+", default=[1, 1000, 10000])
    parser.add_argument("--nodes", type=int, nargs="+", default=[25])
    parser.add_argument("--extra", nargs="*", default=[], metavar="PARTICLESxNODES",
                        help="further (particles, nodes) pairs, e.g. 10000x10")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-examples", action="store_true",
                        help="do not run parscale/examples/ in ParScale first")
    parser.add_argument("--work", type=Path, default=Path("/tmp/parscale_race"))
    args = parser.parse_args()
    source = (args.source or args.prefix / "src").resolve()
    if args.build:
        build(args.prefix, source)
    binary = source / "src" / BINARY
    if not binary.is_file():
        print(f"ParScale race skipped: no ParScale build at {binary} (run with --build, see the "
              f"docstring and /work/shared/notes/platform.md)")
        return 0
    env = environment(args.prefix, source)
    args.work.mkdir(parents=True, exist_ok=True)
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())} on "
          f"{os.cpu_count()} cores", flush=True)
    examples_ok = True if args.skip_examples else check_examples(binary, env, args.work)
    pairs = [(count, nodes) for count in args.counts for nodes in args.nodes]
    pairs += [tuple(int(v) for v in pair.split("x")) for pair in args.extra]
    programs = ["ParScale C++", *PARSCALE_VARIANTS]
    folders = {}
    for count, nodes in pairs:
        folders[count, nodes] = args.work / f"race_{count}x{nodes}"
        make_case(folders[count, nodes], count, nodes)
        one_step_case(folders[count, nodes], args.work / f"race_{count}x{nodes}_one_step")
    runs = {(pair, program): [] for pair in pairs for program in programs}
    start_walls = {pair: [] for pair in pairs}
    errors = {}
    print("each run as it ends (wall, CPU, solve [s], error):", flush=True)
    for repeat in range(args.repeats):  # every pair once per round, the programs alternated
        for pair in pairs:
            count, nodes = pair
            folder = folders[pair]
            for program in programs:
                result = run_program(program, folder, binary, env)
                runs[pair, program].append(result)
                errors[pair, program] = parscale_error(folder, nodes)
                print(f"  round {repeat + 1} {count:9d} {nodes:5d} {program:>16} "
                      f"{result['wall']:9.3f} {result['cpu']:8.3f} {result['solve']:9.3f} "
                      f"{errors[pair, program]:9.2e}  load {os.getloadavg()[0]:.1f}", flush=True)
            start_walls[pair].append(run_program("ParScale C++", folder.with_name(
                folder.name + "_one_step"), binary, env)["wall"])
    print(f"{'particles':>9} {'nodes':>5} {'program':>16} {'wall [s]':>9} {'CPU [s]':>8} "
          f"{'solve [s]':>9} {'error':>9}  (medians of {args.repeats}; ParScale's solve = its "
          f"wall minus a one-step run's)", flush=True)
    for pair in pairs:
        count, nodes = pair
        for program in programs:
            values = runs[pair, program]
            wall = statistics.median(v["wall"] for v in values)
            cpu = statistics.median(v["cpu"] for v in values)
            solve = (wall - statistics.median(start_walls[pair]) if program == "ParScale C++"
                     else statistics.median(v["solve"] for v in values))
            print(f"{count:9d} {nodes:5d} {program:>16} {wall:9.3f} {cpu:8.3f} {solve:9.3f} "
                  f"{errors[pair, program]:9.2e}", flush=True)
        shutil.rmtree(folders[pair])
        shutil.rmtree(folders[pair].with_name(folders[pair].name + "_one_step"))
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0 if examples_ok else 1


if __name__ == "__main__":
    sys.exit(main())
