"""Parameter sweeps of the coupled bed: a grid file, points in parallel processes, resumable.

A grid file (TOML) names the sweep, the settings common to all points and the grid::

    [sweep]
    name = "fig12"
    settle_strain = 20.0        # strain units before sampling
    average_strain = 40.0       # strain units sampled
    samples_per_strain = 2.0
    initial_profile = "auto"    # "auto": fin (Eq. 36) for Bi >= 0.1, linear below
    engine = "lees_edwards"     # the paper's shear (LAMMPS, default) or "walls" (LIGGGHTS)
    checkpoint_steps = 1000000  # DEM steps between a point's checkpoints (default 1e6)

    [sweep.base]                # liggghts.case.ShearedBedCase fields shared by all points
    length_ratio = 4
    width_ratio = 4

    [sweep.options]             # coupling.bed.CouplingOptions fields
    coupling_interval = "scene" # DEM steps per coupling step, or "scene" (the default of
                                # the Lees-Edwards engine; the rough-wall bed's is 1): each
                                # point at its coupling.recommend.coupling_interval, on the
                                # trajectory of its mechanics

    [sweep.grid]                # the Cartesian product of these lists
    peclet = [0.01, 100.0]
    biot = [1e-4, 1.0, 25.0]

    [[sweep.points]]            # and/or explicit points (each a dict of case fields)
    peclet = 1.0
    biot = 2.0

Every point is checked (ShearedBedCase validation) before anything runs. Points that differ
only in what the heat sees (Pe, Bi, the held temperatures, the start profile:
:data:`liggghts.case.THERMAL_FIELDS`) share their DEM trajectory bit for bit, so the sweep
groups them by mechanics (same phi, gamma_dot, box, seed, strain plan, options and engine) and
runs each group as one ensemble of thermal states on one trajectory
(:func:`coupling.lees_edwards.measure_lees_edwards_ensemble`, Lees-Edwards engine; a group
checkpoints and resumes as one point does); each point is still stored and reported alone.
Each finished point is written atomically to ``<out>/points/<key>.json`` together with the
parameters that made it (``key`` is a hash of them), so an interrupted sweep resumes without
redoing finished points (a file whose parameters differ is recomputed). Groups run in
Dask workers (:mod:`coupling.cluster`; LIGGGHTS instances never share a process at once);
progress lines give the points done, the time spent and an estimate of the time left from the
measured cost per particle-step, and the Dask dashboard's address when one is served. A worker
that dies takes nothing with it: its task runs again on another worker and resumes from the
group's checkpoint; finished points are never redone.

CLI: ``python -m coupling.sweep GRID.toml --out DIR [--workers N | --scheduler ADDRESS]``: the
tasks run on Dask (:mod:`coupling.cluster`), an embedded cluster sized to the machine by
default, a researcher's cluster with ``--scheduler``. A stored point is reused
only if it passes :func:`result_problem` (finite required fields); a damaged one is named and
recomputed. ``--out`` must be new, empty or an earlier sweep's folder (never another folder),
and no other sweep may be writing into it (refused: :func:`pyutils.io.exclusive`).
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
import hashlib
import itertools
import json
import math
import sys
import time
import tomllib
import uuid
from pathlib import Path
from typing import Callable

from coupling import cluster
from coupling.bed import CouplingOptions
from coupling.lees_edwards import measure_lees_edwards, measure_lees_edwards_ensemble
from coupling.measure import CHECKPOINT_STEPS, compatible_interval, measure_point
from coupling.recommend import coupling_interval, ensemble_interval
from liggghts.case import ShearedBedCase
from liggghts.lammps_bed import require_lammps
from pyutils.bed_sampling import upgrade
from pyutils.cli import main_wrapper
from pyutils.io import (adopt_folder, claim_folder, exclusive, finite_or_none,
                        write_json_atomic)
from pyutils.validation import integer, plain, positive

GRIDS = Path(__file__).resolve().parent / "grids"
_SWEEP_KEYS = {"name", "settle_strain", "average_strain", "samples_per_strain",
               "initial_profile", "engine", "checkpoint_steps", "base", "options", "grid",
               "points"}
#: the bed a point runs in: the paper's Lees-Edwards shear (LAMMPS, coupling.lees_edwards) or
#: LIGGGHTS between rough walls (coupling.bed)
ENGINES = ("lees_edwards", "walls")


#: CouplingOptions fields that do not change a point's result (kept out of its key)
RESULT_NEUTRAL_OPTIONS = ("driver",)
#: What a point's result must hold (finite numbers) to be reused or summarised: the fields the
#: sweep's readers (coupling.paper) take from it, as paths of keys.
RESULT_REQUIRED = (("conductive_flux", "mean"), ("conductive_flux", "standard_error"),
                   ("convective_flux", "mean"), ("convective_flux", "standard_error"),
                   ("total_flux", "mean"), ("energy_ledger", "relative_residual"))


def result_problem(result) -> str | None:
    """Why ``result`` is not a usable point result (None: it is): not a dict, a required field
    (:data:`RESULT_REQUIRED`) missing, or not a finite number."""
    if not isinstance(result, dict):
        return f"the result is a {type(result).__name__}, not a table of fields"
    for keys in RESULT_REQUIRED:
        value = result
        for key in keys:
            value = value.get(key) if isinstance(value, dict) else None
        name = ".".join(keys)
        if value is None:
            return f"required field {name} is missing"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"field {name} = {plain(value)} is not a number"
        if not math.isfinite(value):
            return f"field {name} = {value} is not finite"
    return None


@dataclasses.dataclass(frozen=True)
class Point:
    """One sweep point: the case, the coupling options and the sampling plan."""

    case: ShearedBedCase
    options: CouplingOptions
    settle_strain: float
    average_strain: float
    samples_per_strain: float
    engine: str = "lees_edwards"
    #: DEM steps between a point's checkpoints (where they fall is part of the trajectory:
    #: a point's key holds it unless it is the default)
    checkpoint_steps: int = CHECKPOINT_STEPS
    #: the coupling interval is the scene's (``coupling_interval = "scene"``): the point
    #: shares its trajectory with points of other intervals (not in the key)
    scene: bool = False

    def parameters(self) -> dict:
        """What makes the result (the resume key): options that cannot change it are left out
        (the driver: callback and run give the same numbers to round-off, tested)."""
        options = {key: value for key, value in dataclasses.asdict(self.options).items()
                   if key not in RESULT_NEUTRAL_OPTIONS}
        parameters = {"case": self.case.to_dict(), "options": options,
                      "settle_strain": self.settle_strain,
                      "average_strain": self.average_strain,
                      "samples_per_strain": self.samples_per_strain, "engine": self.engine}
        if self.checkpoint_steps != CHECKPOINT_STEPS:  # the stored keys stay as they were
            parameters["checkpoint_steps"] = self.checkpoint_steps
        return parameters

    @property
    def key(self) -> str:
        text = json.dumps(self.parameters(), sort_keys=True)
        return hashlib.sha1(text.encode()).hexdigest()[:16]

    @property
    def mechanics_key(self) -> str:
        """What makes the point's DEM trajectory: the same for points that may share one
        (Lees-Edwards engine; each rough-wall point is its own: that bed carries one
        thermal state)."""
        if self.engine != "lees_edwards":
            return self.key
        parameters = self.parameters()
        parameters["case"] = self.case.mechanics()
        if self.scene:  # each state at its own interval on the one trajectory
            parameters["options"] = {key: value for key, value in parameters["options"].items()
                                     if key != "coupling_interval"}
            parameters["scene"] = True
        text = json.dumps(parameters, sort_keys=True)
        return "m" + hashlib.sha1(text.encode()).hexdigest()[:15]

    @property
    def cost(self) -> float:
        """Particle-steps the point needs (for the time-left estimate)."""
        particles = self.case.bed_particle_count + self.case.wall_particle_count
        return particles * (self.settle_strain + self.average_strain) * self.case.steps_per_strain


def load_grid(path: str | Path) -> tuple[str, list[Point]]:
    """(name, points) of a grid file; ValueError naming the field for any bad entry."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as error:
        raise ValueError(f"grid file {path}: cannot be read: {error.strerror or error}") \
            from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"grid file {path}: cannot be parsed: {error}") from None
    if not isinstance(data.get("sweep"), dict):
        raise ValueError(f"grid file {path}: no [sweep] table")
    sweep = data["sweep"]
    name = sweep.get("name", path.stem)
    if not (isinstance(name, str) and name not in ("", ".", "..") and "/" not in name
            and "\\" not in name and not name.startswith("~") and "\0" not in name):
        raise ValueError(f"grid file {path}: sweep.name = {name!r} must be a plain file name "
                         f"(no folders, not absolute): the summary is written as "
                         f"<out>/<name>.json and must stay inside --out")
    unknown = sorted(set(sweep) - _SWEEP_KEYS)
    if unknown:
        raise ValueError(f"grid file {path}: unknown sweep field(s) {', '.join(unknown)}; "
                         f"known: {', '.join(sorted(_SWEEP_KEYS))}")
    settle = positive("sweep.settle_strain", sweep.get("settle_strain", 10.0), allow_zero=True)
    average = positive("sweep.average_strain", sweep.get("average_strain", 20.0))
    samples = positive("sweep.samples_per_strain", sweep.get("samples_per_strain", 2.0))
    profile = sweep.get("initial_profile", "auto")
    checkpoint_steps = integer("sweep.checkpoint_steps",
                               sweep.get("checkpoint_steps", CHECKPOINT_STEPS), 1, 10**12)
    for table in ("base", "options", "grid"):
        if not isinstance(sweep.get(table, {}), dict):
            raise ValueError(f"grid file {path}: sweep.{table} must be a table ([sweep.{table}])")
    engine = sweep.get("engine", "lees_edwards")
    if engine not in ENGINES:
        raise ValueError(f"grid file {path}: sweep.engine = {engine!r} is not one of "
                         f"{', '.join(ENGINES)}")
    base = dict(sweep.get("base", {}))
    option_fields = dict(sweep.get("options", {}))
    if engine == "lees_edwards":  # the default there: the scene's interval
        option_fields.setdefault("coupling_interval", SCENE)
    scene = option_fields.get("coupling_interval") == SCENE
    if scene:
        if engine != "lees_edwards":
            raise ValueError(f"grid file {path}: sweep.options.coupling_interval = \"scene\" "
                             f"is measured on the Lees-Edwards bed only (sweep.engine = "
                             f"\"lees_edwards\"); give the rough-wall bed an integer")
        option_fields["coupling_interval"] = 1  # resolved per trajectory below
    try:
        options = CouplingOptions(**option_fields)
    except TypeError as error:
        raise ValueError(f"grid file {path}: sweep.options: {error}") from None
    grid = sweep.get("grid", {})
    for field, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"grid file {path}: sweep.grid.{field} must be a non-empty list")
    combos = [dict(zip(grid, values)) for values in itertools.product(*grid.values())] \
        if grid else []
    explicit = sweep.get("points", [])
    if not isinstance(explicit, list) or not all(isinstance(item, dict) for item in explicit):
        raise ValueError(f"grid file {path}: sweep.points must be a list of tables "
                         f"([[sweep.points]])")
    combos += [dict(point) for point in explicit]
    if not combos:
        raise ValueError(f"grid file {path}: neither sweep.grid nor sweep.points gives a point")
    points = []
    for combo in combos:
        fields = {**base, **combo}
        try:
            if "initial_profile" not in fields:
                if profile == "auto":
                    fields["initial_profile"] = "fin" if fields.get("biot", 1e-4) >= 0.1 \
                        else "linear"
                else:
                    fields["initial_profile"] = profile
            case = ShearedBedCase.from_mapping(fields)
        except (ValueError, TypeError) as error:
            raise ValueError(f"grid file {path}: point {combo}: {error}") from None
        points.append(Point(case, options, settle, average, samples, engine,
                            checkpoint_steps, scene))
    return name, (scene_intervals(points) if scene else points)


#: ``[sweep.options] coupling_interval = "scene"``: each point couples at its scene's interval
#: (coupling.recommend.coupling_interval), on the trajectory it shares with its mechanics
SCENE = "scene"


def scene_intervals(points: list[Point]) -> list[Point]:
    """``points`` with each one's coupling interval the scene's: a trajectory is read every
    n DEM steps, n the smallest of its states' :func:`coupling.recommend.coupling_interval`
    (:func:`~coupling.recommend.ensemble_interval`), and each state steps at the largest
    multiple of n up to its own scene's interval that keeps the sampling plan
    (:func:`coupling.measure.compatible_interval`: sampled where it is sampled alone). The
    resolved integer is what each point's key holds; the point equals the point run alone
    at it (:class:`coupling.states.MultirateStates`)."""
    interval = {}
    for group in groups_of(points):
        base = ensemble_interval([member.case for member in group])
        for point in group:
            interval[id(point)] = compatible_interval(
                point.case, point.settle_strain, point.average_strain,
                point.samples_per_strain, base, coupling_interval(point.case))
    return [dataclasses.replace(point, options=dataclasses.replace(
        point.options, coupling_interval=interval[id(point)])) for point in points]


def run_point(point: Point, directory: str | Path, *, same_process: bool = False) -> dict:
    """Run one point (in this process) and return its JSON-ready result.

    The point checkpoints itself every ``point.checkpoint_steps`` DEM steps (default 1e6,
    ~8 min on 8 x 15 x 8 d_p here) into
    ``directory/checkpoint.npz`` (:func:`coupling.measure.measure_point`); an interrupted
    sweep, run again, resumes every unfinished point from there. ``cpu_s``: CPU seconds of
    this process and its children, over all sessions the point ran in."""

    extra = {"same_process": same_process} if point.engine == "lees_edwards" else {}
    measure = measure_lees_edwards if point.engine == "lees_edwards" else measure_point
    result = measure(point.case, directory, settle_strain=point.settle_strain,
                     average_strain=point.average_strain,
                     samples_per_strain=point.samples_per_strain, options=point.options,
                     checkpoint_steps=point.checkpoint_steps, **extra)
    return _total_cpu(result)


def run_group(points: list[Point], directory: str | Path, *,
              same_process: bool = False) -> list[dict]:
    """Run the points of one mechanics (:attr:`Point.mechanics_key`) as one ensemble of
    thermal states on one trajectory; one JSON-ready result per point, as :func:`run_point`
    gives it alone (to round-off), ``cpu_s`` its share of the ensemble's. ``same_process``:
    LAMMPS in this process (the same numbers, no IPC; only where LIGGGHTS never opens)."""
    first = points[0]

    def say(message: str) -> None:
        print(f"sweep: trajectory {group_name(points)} ({len(points)} points):{message}",
              file=sys.stderr, flush=True)

    intervals = [point.options.coupling_interval for point in points]
    base = min(intervals)  # the trajectory is read every base steps, each state at its own
    if len(set(intervals)) > 1:
        say(f" read every {base} DEM steps, its points coupled every "
            f"{', '.join(str(value) for value in sorted(set(intervals)))} (the scene's)")
    results = measure_lees_edwards_ensemble(
        [point.case for point in points], directory, settle_strain=first.settle_strain,
        average_strain=first.average_strain, samples_per_strain=first.samples_per_strain,
        options=dataclasses.replace(first.options, coupling_interval=base),
        checkpoint_steps=first.checkpoint_steps, same_process=same_process, progress=say,
        state_intervals=None if len(set(intervals)) == 1 else intervals)
    return [_total_cpu(result) for result in results]


def _total_cpu(result: dict) -> dict:
    """``result`` with ``cpu_s`` one number: this process's and its children's seconds."""
    result["cpu_s"] = float(result["cpu_s"]["parent"] + result["cpu_s"]["children"])
    return result


def group_name(group: list[Point]) -> str:
    """The folder (``runs/<name>``) and task name of a group: its points' mechanics key, or,
    where all of them couple at one interval, the key of that interval's points (what a
    sweep named before the scene's intervals: an interrupted group resumes from its
    checkpoint there)."""
    first = group[0]
    if first.scene and len({point.options.coupling_interval for point in group}) == 1:
        return dataclasses.replace(first, scene=False).mechanics_key
    return first.mechanics_key


def groups_of(points: list[Point]) -> list[list[Point]]:
    """The points by :attr:`Point.mechanics_key`, in the order they first appear."""
    groups: dict[str, list[Point]] = {}
    for point in points:
        groups.setdefault(point.mechanics_key, []).append(point)
    return list(groups.values())


def _worker(arguments):
    """One task: a group's points, run and stored (what is stored already is returned as it
    is: a task that ran again after its worker died never redoes a finished point)."""
    group, out, runner, group_runner = arguments
    stored = [finished(point, out) for point in group]
    if all(result is not None for result in stored):
        return [(point.key, result) for point, result in zip(group, stored)]
    if len(group) == 1 or group_runner is None:
        results = [runner(point, Path(out) / "runs" / point.key) for point in group]
    else:
        results = group_runner(group, Path(out) / "runs" / group_name(group))
    for point, result in zip(group, results):
        problem = result_problem(result)
        if problem is not None:  # a diverged or broken run is never stored as done
            raise RuntimeError(f"sweep point {point.key} (peclet {point.case.peclet:g}, biot "
                               f"{point.case.biot:g}): {problem}; nothing stored for it")
    for point, result in zip(group, results):
        write_json_atomic(Path(out) / "points" / f"{point.key}.json",
                          {"parameters": point.parameters(), "key": point.key,
                           "result": result})
    return [(point.key, result) for point, result in zip(group, results)]


def finished(point: Point, out: str | Path,
             say: Callable[[str], None] | None = None) -> dict | None:
    """The stored result of ``point`` if it exists, was made with the same parameters and
    passes :func:`result_problem`; otherwise None (recompute), and a file that exists but is
    damaged (not JSON, binary, a list, a result that fails the check) is named to ``say``."""
    path = Path(out) / "points" / f"{point.key}.json"
    if not path.exists():
        return None
    try:
        stored = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        problem = f"not readable as JSON ({error})"
    else:
        if not isinstance(stored, dict):
            problem = f"holds a {type(stored).__name__}, not a point"
        elif stored.get("parameters") != json.loads(json.dumps(point.parameters())):
            return None  # another point's parameters (recomputed, as a key clash would be)
        else:
            problem = result_problem(stored.get("result"))
            if problem is None:
                # a point stored before the region-B contact rule keeps its midpoint-rule
                # q_cond, labelled
                return upgrade(stored["result"])
    if say is not None:
        say(f"sweep: stored point {path} is damaged ({problem}): recomputing it")
    return None


def _legacy_sweep(folder: Path) -> bool:
    entries = list(folder.iterdir())
    return (folder / "points").is_dir() and all(
        (entry.name in ("points", "runs") and entry.is_dir())
        or (entry.suffix == ".json" and entry.is_file()) for entry in entries)


def run_sweep(points: list[Point], out: str | Path, *, workers: int = 1,
              runner: Callable[[Point, Path], dict] = run_point,
              group_runner: Callable[[list[Point], Path], list[dict]] | None = None,
              progress: Callable[[str], None] | None = None, scheduler: str | None = None,
              task_cores: int = 1) -> dict[str, dict]:
    """Run every point not finished yet; returns {key: result} for all points. The points of
    one mechanics run together through ``group_runner`` (default :func:`run_group` with the
    default ``runner``; with another ``runner`` and no ``group_runner`` each point alone).

    Each group is one Dask task (:mod:`coupling.cluster`) declaring ``task_cores`` cores: on
    an embedded cluster of ``workers`` workers (1: a thread of this process), or on the
    workers of the Dask scheduler at ``scheduler``."""
    integer("workers", workers, 1, 64)
    integer("task_cores", task_cores, 1, 64)
    if group_runner is None and runner is run_point:
        group_runner = run_group
    adopt_folder(out, _legacy_sweep)  # made before stamps: points/ runs/ and summaries only
    out = claim_folder(out, keep=True)  # a sweep's own folder resumes; the user's is refused
    with exclusive(out):  # a second sweep into the same folder is refused: no mixed points
        return _run_sweep(points, out, workers, runner, group_runner, progress, scheduler,
                          task_cores)


def _run_sweep(points, out: Path, workers, runner, group_runner, progress, scheduler,
               task_cores) -> dict[str, dict]:
    folder = out / "points"
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{folder} is a file, not the sweep's folder of points: move it away")
    folder.mkdir(parents=True, exist_ok=True)
    for point in points:  # a point's file must be a file (its result is written there)
        path = folder / f"{point.key}.json"
        if path.exists() and not path.is_file():
            raise ValueError(f"{path} is not a file (a point's result goes there): move it "
                             f"away")
    say = progress or (lambda message: print(message, file=sys.stderr, flush=True))
    results, todo = {}, []
    for point in points:
        stored = finished(point, out, say)
        if stored is None:
            todo.append(point)
        else:
            results[point.key] = stored
    every_step = [point for point in todo if point.scene and point.options.coupling_interval
                  != 1 and finished(dataclasses.replace(point, options=dataclasses.replace(
                      point.options, coupling_interval=1)), out) is not None]
    if every_step:  # a sweep begun before the scene's interval was the default
        say(f"sweep: {len(every_step)} of the points to run are stored coupled every DEM step "
            f"(coupling_interval = 1), but this grid couples at the scene's interval "
            f"(coupling_interval = \"scene\", the Lees-Edwards default): they are run at "
            f"it; to reuse the stored ones, name [sweep.options] coupling_interval = 1")
    groups = groups_of(todo) if group_runner is not None else [[point] for point in todo]
    where = f"Dask scheduler {scheduler}" if scheduler else f"{workers} worker(s)"
    say(f"sweep: {len(points)} points, {len(results)} already done, {len(todo)} to run"
        + (f" on {len(groups)} trajectories" if len(groups) < len(todo) else "")
        + f", {where}")
    if not todo:
        return results
    # a group costs one trajectory (its thermal states ride on it)
    cost_of = {group[0].key: max(point.cost for point in group) for group in groups}
    cost_done, cost_left = 0.0, sum(cost_of.values())
    tag = uuid.uuid4().hex[:8]  # one sweep's tasks, never another's cached result
    done = cluster.run_tasks(_worker, [(group, str(out), runner, group_runner)
                                       for group in groups],
                             keys=[f"sweep-{group_name(group)}-{tag}" for group in groups],
                             scheduler=scheduler, workers=min(workers, len(groups)),
                             task_cores=task_cores, say=say)
    started = time.perf_counter()
    count, cpu = 0, 0.0
    for finished_group in done:
        for key, result in finished_group:
            results[key] = result
            spent = result.get("cpu_s") if isinstance(result, dict) else None
            cpu += float(spent) if isinstance(spent, (int, float)) else 0.0
        count += len(finished_group)
        cost = cost_of[finished_group[0][0]]
        cost_done += cost
        cost_left -= cost
        elapsed = time.perf_counter() - started
        say(f"sweep: {count}/{len(todo)} run ({len(results)}/{len(points)} in all), "
            f"{elapsed:.0f} s so far, {cpu:.0f} s of CPU, "
            f"{_time_left(elapsed, cost_done, cost_left)}")
    return results


def _time_left(elapsed: float, cost_done: float, cost_left: float) -> str:
    """'about N s left' from the cost per particle-step so far (never negative: the float
    sum of the remaining costs can end a hair below zero)."""
    if cost_done <= 0:
        return "time left unknown"
    return f"about {max(0.0, elapsed / cost_done * max(cost_left, 0.0)):.0f} s left"


def write_summary(path: str | Path, name: str, points: list[Point],
                  results: dict[str, dict]) -> Path:
    """``<out>/<name>.json``: every point's parameters and result; a non-finite value is
    written as ``null`` (strict JSON, no ``NaN`` literal)."""
    return write_json_atomic(path, finite_or_none(
        {"name": name, "points": [{"parameters": p.parameters(), "result": results[p.key]}
                                  for p in points]}), allow_nan=False)


@main_wrapper("python -m coupling.sweep")
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m coupling.sweep", allow_abbrev=False,
                                     description=__doc__.splitlines()[0])
    parser.add_argument("grid", help="grid file (TOML), e.g. coupling/grids/fig12_paper.toml")
    parser.add_argument("--out", required=True, help="output folder (points/, runs/)")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes of the embedded Dask cluster (default: one "
                             "per core a task needs, sized to this machine)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="send the tasks to this Dask scheduler (tcp://host:8786 or a "
                             "scheduler file) instead of an embedded cluster")
    args = parser.parse_args(argv)
    name, points = load_grid(args.grid)
    # a Lees-Edwards grid never opens LIGGGHTS: LAMMPS runs in the sweep's own processes
    # (the same numbers as in a child, without its messages), one core a task
    same = all(point.engine == "lees_edwards" for point in points)
    if any(point.engine == "lees_edwards" for point in points):
        require_lammps()  # refused before the output folder is made
    task_cores = 1
    if args.scheduler is not None and args.workers is not None:
        raise ValueError("--workers sizes the embedded cluster: with --scheduler the "
                         "scheduler's workers run the tasks (give one of the two)")
    workers = args.workers if args.workers is not None else cluster.default_workers(task_cores)
    results = run_sweep(points, args.out, workers=workers, scheduler=args.scheduler,
                        task_cores=task_cores,
                        runner=functools.partial(run_point, same_process=same),
                        group_runner=functools.partial(run_group, same_process=same))
    write_summary(Path(args.out) / f"{name}.json", name, points, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
