"""Parameter sweeps of the coupled bed: a grid file, points in parallel processes, resumable.

A grid file (TOML) names the sweep, the settings common to all points and the grid::

    [sweep]
    name = "fig12"
    settle_strain = 20.0        # strain units before sampling
    average_strain = 40.0       # strain units sampled
    samples_per_strain = 2.0
    initial_profile = "auto"    # "auto": fin (Eq. 36) for Bi >= 0.1, linear below
    engine = "lees_edwards"     # the paper's shear (LAMMPS, default) or "walls" (LIGGGHTS)

    [sweep.base]                # liggghts.case.ShearedBedCase fields shared by all points
    length_ratio = 4
    width_ratio = 4

    [sweep.options]             # coupling.bed.CouplingOptions fields
    coupling_interval = 1

    [sweep.grid]                # the Cartesian product of these lists
    peclet = [0.01, 100.0]
    biot = [1e-4, 1.0, 25.0]

    [[sweep.points]]            # and/or explicit points (each a dict of case fields)
    peclet = 1.0
    biot = 2.0

Every point is checked (ShearedBedCase validation) before anything runs. Each finished point
is written atomically to ``<out>/points/<key>.json`` together with the parameters that made it
(``key`` is a hash of them), so an interrupted sweep resumes without redoing finished points
(a file whose parameters differ is recomputed). Points run in ``workers`` separate processes
(LIGGGHTS instances never share a process); progress lines give the points done, the CPU time
spent and an estimate of the time left from the measured cost per particle-step.

CLI: ``python -m coupling.sweep GRID.toml --out DIR [--workers N]``.
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import itertools
import json
import math
import multiprocessing
import sys
import time
import tomllib
from pathlib import Path
from typing import Callable

from coupling.bed import CouplingOptions
from liggghts.case import ShearedBedCase
from pyutils.io import write_json_atomic

GRIDS = Path(__file__).resolve().parent / "grids"
_SWEEP_KEYS = {"name", "settle_strain", "average_strain", "samples_per_strain",
               "initial_profile", "engine", "base", "options", "grid", "points"}
#: the bed a point runs in: the paper's Lees-Edwards shear (LAMMPS, coupling.lees_edwards) or
#: LIGGGHTS between rough walls (coupling.bed)
ENGINES = ("lees_edwards", "walls")


#: CouplingOptions fields that do not change a point's result (kept out of its key)
RESULT_NEUTRAL_OPTIONS = ("driver",)


@dataclasses.dataclass(frozen=True)
class Point:
    """One sweep point: the case, the coupling options and the sampling plan."""

    case: ShearedBedCase
    options: CouplingOptions
    settle_strain: float
    average_strain: float
    samples_per_strain: float
    engine: str = "lees_edwards"

    def parameters(self) -> dict:
        """What makes the result (the resume key): options that cannot change it are left out
        (the driver: callback and run give the same numbers to round-off, tested)."""
        options = {key: value for key, value in dataclasses.asdict(self.options).items()
                   if key not in RESULT_NEUTRAL_OPTIONS}
        return {"case": self.case.to_dict(), "options": options,
                "settle_strain": self.settle_strain, "average_strain": self.average_strain,
                "samples_per_strain": self.samples_per_strain, "engine": self.engine}

    @property
    def key(self) -> str:
        text = json.dumps(self.parameters(), sort_keys=True)
        return hashlib.sha1(text.encode()).hexdigest()[:16]

    @property
    def cost(self) -> float:
        """Particle-steps the point needs (for the time-left estimate)."""
        particles = self.case.bed_particle_count + self.case.wall_particle_count
        return particles * (self.settle_strain + self.average_strain) * self.case.steps_per_strain


def _positive(name, value):
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"sweep.{name} must be a number, got {value!r}") from None
    if not (math.isfinite(number) and number >= 0):
        raise ValueError(f"sweep.{name} = {value!r} is outside the allowed range [0, inf)")
    return number


def load_grid(path: str | Path) -> tuple[str, list[Point]]:
    """(name, points) of a grid file; ValueError naming the field for any bad entry."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"grid file {path}: cannot be parsed: {error}") from None
    if "sweep" not in data:
        raise ValueError(f"grid file {path}: no [sweep] table")
    sweep = data["sweep"]
    unknown = sorted(set(sweep) - _SWEEP_KEYS)
    if unknown:
        raise ValueError(f"grid file {path}: unknown sweep field(s) {', '.join(unknown)}; "
                         f"known: {', '.join(sorted(_SWEEP_KEYS))}")
    settle = _positive("settle_strain", sweep.get("settle_strain", 10.0))
    average = _positive("average_strain", sweep.get("average_strain", 20.0))
    samples = _positive("samples_per_strain", sweep.get("samples_per_strain", 2.0))
    if average <= 0 or samples <= 0:
        raise ValueError("sweep.average_strain and sweep.samples_per_strain must be > 0")
    profile = sweep.get("initial_profile", "auto")
    engine = sweep.get("engine", "lees_edwards")
    if engine not in ENGINES:
        raise ValueError(f"grid file {path}: sweep.engine = {engine!r} is not one of "
                         f"{', '.join(ENGINES)}")
    base = dict(sweep.get("base", {}))
    try:
        options = CouplingOptions(**sweep.get("options", {}))
    except TypeError as error:
        raise ValueError(f"grid file {path}: sweep.options: {error}") from None
    grid = sweep.get("grid", {})
    for name, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"grid file {path}: sweep.grid.{name} must be a non-empty list")
    combos = [dict(zip(grid, values)) for values in itertools.product(*grid.values())] \
        if grid else []
    combos += [dict(point) for point in sweep.get("points", [])]
    if not combos:
        raise ValueError(f"grid file {path}: neither sweep.grid nor sweep.points gives a point")
    points = []
    for combo in combos:
        fields = {**base, **combo}
        if "initial_profile" not in fields:
            if profile == "auto":
                fields["initial_profile"] = "fin" if fields.get("biot", 1e-4) >= 0.1 \
                    else "linear"
            else:
                fields["initial_profile"] = profile
        try:
            case = ShearedBedCase.from_mapping(fields)
        except (ValueError, TypeError) as error:
            raise ValueError(f"grid file {path}: point {combo}: {error}") from None
        points.append(Point(case, options, settle, average, samples, engine))
    return str(sweep.get("name", path.stem)), points


def run_point(point: Point, directory: str | Path) -> dict:
    """Run one point (in this process) and return its JSON-ready result."""
    from coupling.lees_edwards import measure_lees_edwards
    from coupling.measure import measure_point

    measure = measure_lees_edwards if point.engine == "lees_edwards" else measure_point
    started = time.process_time()
    result = measure(point.case, directory, settle_strain=point.settle_strain,
                     average_strain=point.average_strain,
                     samples_per_strain=point.samples_per_strain, options=point.options)
    # measure_point counts this process and its children (the LAMMPS child of Lees-Edwards)
    result.setdefault("cpu_s", time.process_time() - started)
    return result


def _worker(arguments):
    point, out, runner = arguments
    path = Path(out) / "points" / f"{point.key}.json"
    result = runner(point, Path(out) / "runs" / point.key)
    write_json_atomic(path, {"parameters": point.parameters(), "key": point.key,
                             "result": result})
    return point.key, result


def finished(point: Point, out: str | Path) -> dict | None:
    """The stored result of ``point`` if it exists and was made with the same parameters."""
    path = Path(out) / "points" / f"{point.key}.json"
    if not path.exists():
        return None
    try:
        stored = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    if stored.get("parameters") != json.loads(json.dumps(point.parameters())):
        return None
    return stored["result"]


def run_sweep(points: list[Point], out: str | Path, *, workers: int = 1,
              runner: Callable[[Point, Path], dict] = run_point,
              progress: Callable[[str], None] | None = None) -> dict[str, dict]:
    """Run every point not finished yet; returns {key: result} for all points."""
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 64:
        raise ValueError(f"workers = {workers!r} is outside the allowed range [1, 64]")
    out = Path(out)
    (out / "points").mkdir(parents=True, exist_ok=True)
    say = progress or (lambda message: print(message, file=sys.stderr, flush=True))
    results, todo = {}, []
    for point in points:
        stored = finished(point, out)
        if stored is None:
            todo.append(point)
        else:
            results[point.key] = stored
    say(f"sweep: {len(points)} points, {len(results)} already done, {len(todo)} to run, "
        f"{workers} worker(s)")
    if not todo:
        return results
    started = time.perf_counter()
    cost_done, cost_left = 0.0, sum(point.cost for point in todo)
    by_key = {point.key: point for point in todo}
    tasks = [(point, str(out), runner) for point in todo]
    if workers == 1:
        iterator = map(_worker, tasks)
        pool = None
    else:
        pool = multiprocessing.get_context("spawn").Pool(workers, maxtasksperchild=1)
        iterator = pool.imap_unordered(_worker, tasks)
    try:
        for count, (key, result) in enumerate(iterator, start=1):
            results[key] = result
            cost = by_key[key].cost
            cost_done += cost
            cost_left -= cost
            elapsed = time.perf_counter() - started
            left = elapsed / cost_done * cost_left if cost_done else math.nan
            say(f"sweep: {count}/{len(todo)} run ({len(results)}/{len(points)} in all), "
                f"{elapsed:.0f} s so far, about {left:.0f} s left")
    finally:
        if pool is not None:
            pool.close()
            pool.join()
    return results


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m coupling.sweep",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("grid", help="grid file (TOML), e.g. coupling/grids/fig12.toml")
    parser.add_argument("--out", required=True, help="output folder (points/, runs/)")
    parser.add_argument("--workers", type=int, default=1, help="parallel processes")
    args = parser.parse_args(argv)
    name, points = load_grid(args.grid)
    results = run_sweep(points, args.out, workers=args.workers)
    write_json_atomic(Path(args.out) / f"{name}.json",
                      {"name": name, "points": [{"parameters": p.parameters(),
                                                 "result": results[p.key]} for p in points]})
    return 0


if __name__ == "__main__":
    sys.exit(main())
