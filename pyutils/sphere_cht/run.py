"""Sphere CHT, life stage 4: running a case (chtMultiRegionFoam, serial or decomposed), the
check of the fluid/solid coupling iterations and the rerun with more of them."""
from __future__ import annotations

import dataclasses as _dataclasses
import json
import math
import os
import re
import subprocess
import time as clock
from pathlib import Path

import numpy as np

from pyutils import openfoam
from pyutils.io import write_json_atomic
from pyutils.sphere_cht.case import _set, generate_case
from pyutils.sphere_cht.parameters import COUPLING_TOLERANCE, SphereChtParameters
from pyutils.sphere_cht.post import energy_balance, max_deviation, steady_nusselt, time_series


_REGION_LINE = re.compile(r"^Solving for (fluid|solid) region (\S+)", re.MULTILINE)


def coupling_contraction(log_text: str, samples: int = 5) -> float | None:
    """The measured factor per outer iteration by which the solid's energy equation's initial
    residual falls within a time step (the rate the interface coupling converges at), as the
    median over a few time steps of the geometric mean of successive ratios; None when the log
    has too few outer iterations (or only round-off residuals) to tell."""
    steps = re.split(r"^Time = \S+\s*$", log_text, flags=re.MULTILINE)[1:]
    if not steps:
        return None
    chosen = sorted({0, 1, len(steps) // 4, len(steps) // 2, len(steps) - 1})[:samples]
    rates = []
    for index in chosen:
        text = steps[index]
        values = []
        for block in re.split(r"^(?=Solving for (?:fluid|solid) region)", text,
                              flags=re.MULTILINE):
            region = _REGION_LINE.match(block)
            if region and region.group(1) == "solid":
                match = re.search(r"Solving for h, Initial residual = (\S+),", block)
                if match:
                    values.append(float(match.group(1)))
        values = [value for value in values[1:] if value > 1e-9]  # the first is the step's change
        if len(values) >= 3:
            ratios = np.array(values[:-1]) / np.array(values[1:])
            rates.append(float(np.exp(np.mean(np.log(ratios)))))
    return float(np.median(rates)) if rates else None


def interface_mismatch(series: dict) -> float:
    """max over the steps of |Q_fluid - Q_solid| / |Q_solid| at the sphere surface."""
    solid = np.abs(np.asarray(series["heat_rate"]))
    fluid = np.abs(np.asarray(series["fluid_heat_rate"]))
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.abs(fluid - solid) / solid
    relative = relative[np.isfinite(relative)]
    return float(relative.max()) if relative.size else float("nan")


def run_case(parameters: SphereChtParameters, directory: str | os.PathLike, nprocs: int = 1,
             timeout: float | None = 3600,
             coupling_tolerance: float | None = COUPLING_TOLERANCE, *, force: bool = True,
             progress=None) -> dict:
    """Generate, run and check one case; return (and write as results.json) its results.

    Raises :class:`pyutils.openfoam.OpenFOAMError` naming the solver and time step when a step
    fails, diverges or does not converge; then no results.json exists in ``directory``.
    """
    directory = generate_case(parameters, directory, force=force)
    return run_generated_case(parameters, directory, nprocs=nprocs, timeout=timeout,
                              coupling_tolerance=coupling_tolerance, progress=progress)


def run_generated_case(parameters: SphereChtParameters, directory: str | os.PathLike,
                       nprocs: int = 1, timeout: float | None = 3600,
                       coupling_tolerance: float | None = COUPLING_TOLERANCE,
                       coupling_attempts: int = 3, progress=None) -> dict:
    """Run and check a case that :func:`generate_case` wrote for ``parameters``; see
    :func:`run_case`. A results.json left from an earlier run is removed first.

    chtMultiRegionFoam (v1912) has no convergence control for its fluid/solid coupling loop
    (the ``energyCoupling`` loopControl tests the *first* initial residual of each time step,
    which is 1 by construction: measured, it always runs all its iterations), so the check is
    made here: when the largest per-step interface heat-flux mismatch exceeds
    ``coupling_tolerance``, the case is cleaned and rerun with nOuterCorrectors raised by what
    the measured contraction rate says is missing (at most ``coupling_attempts`` runs in all;
    then OpenFOAMError). ``coupling_tolerance=None`` accepts any mismatch (for studies of it).
    """

    directory = Path(directory)
    attempts = []
    while True:
        results = _run_once(parameters, directory, nprocs, timeout, progress)
        log_text = (directory / "log.chtMultiRegionFoam").read_text(errors="replace")
        contraction = coupling_contraction(log_text)
        mismatch = interface_mismatch(results["series"])
        attempts.append({"outer_correctors": parameters.outer_correctors,
                         "interface_mismatch": mismatch, "contraction": contraction,
                         "wall_time": results["wall_time"]})
        if coupling_tolerance is None or mismatch <= coupling_tolerance:
            break
        (directory / "results.json").unlink(missing_ok=True)
        if len(attempts) >= coupling_attempts or parameters.outer_correctors >= 200:
            raise openfoam.OpenFOAMError(
                "chtMultiRegionFoam", f"fluid/solid coupling not converged: interface heat-flux "
                f"mismatch {mismatch:.2e} > {coupling_tolerance:g} with "
                f"{parameters.outer_correctors} outer correctors (contraction "
                f"{contraction if contraction else float('nan'):.3f} per corrector)",
                results["series"]["time"][-1], directory / "log.chtMultiRegionFoam")
        rate = contraction if contraction and contraction > 1.0 + 1e-3 else 1.1
        extra = math.ceil(math.log(mismatch / coupling_tolerance) / math.log(rate)) + 2
        parameters = _dataclasses.replace(
            parameters, outer_correctors=min(200, parameters.outer_correctors + extra))
        _set(directory / "system" / "fvSolution",
             {"PIMPLE/nOuterCorrectors": parameters.outer_correctors})
        recorded = json.loads((directory / "parameters.json").read_text())
        recorded["parameters"] = parameters.as_dict()
        write_json_atomic(directory / "parameters.json", recorded)
        subprocess.run(["./Allclean"], cwd=directory, env=openfoam.environment(),
                       capture_output=True, check=True)
    results["coupling"] = {"tolerance": coupling_tolerance, "interface_mismatch": mismatch,
                           "contraction": contraction,
                           "outer_correctors": parameters.outer_correctors,
                           "attempts": attempts,
                           "wall_time_all_attempts": sum(item["wall_time"] for item in attempts)}
    write_json_atomic(directory / "results.json", results)
    return results


def _run_once(parameters: SphereChtParameters, directory: Path, nprocs: int,
              timeout: float | None, progress=None) -> dict:
    (directory / "results.json").unlink(missing_ok=True)
    started = clock.perf_counter()
    openfoam.run_allrun(directory, nprocs=nprocs, timeout=timeout, progress=progress)
    wall_time = clock.perf_counter() - started
    flow = openfoam.check_solver_log(directory / "flow" / "log.simpleFoam", "simpleFoam",
                                     steady=True, converged_fields={"Ux": 1e-6, "Uy": 1e-6})
    heat = openfoam.check_solver_log(directory / "log.chtMultiRegionFoam", "chtMultiRegionFoam")
    end_time = float(parameters.time_from_fourier(
        round(parameters.fourier_end / parameters.fourier_step) * parameters.fourier_step))
    if not math.isclose(float(heat["last_time"]), end_time, rel_tol=1e-6):
        raise openfoam.OpenFOAMError("chtMultiRegionFoam", f"stopped at t = {heat['last_time']} s "
                                     f"before endTime {end_time} s", heat["last_time"],
                                     directory / "log.chtMultiRegionFoam")
    series = time_series(directory, parameters)
    if not np.all(np.isfinite(series["theta_mean"])) or np.any(series["theta_mean"] > 1 + 1e-6) \
            or np.any(series["theta_mean"] < -1e-6):
        raise openfoam.OpenFOAMError("chtMultiRegionFoam", "solid temperature left [0, 1] in theta "
                                     "(unphysical result)", heat["last_time"],
                                     directory / "log.chtMultiRegionFoam")
    balance = energy_balance(series, parameters)
    steady = steady_nusselt(series)
    biot = float(parameters.biot_from_nusselt(steady["nusselt"]))
    deviation = max_deviation(series, biot, min(1.0, parameters.fourier_end))
    results = {
        "parameters": parameters.as_dict(), "label": parameters.label(),
        "cells": _cell_counts(directory), "wall_time": wall_time, "nprocs": nprocs,
        "solver_cpu_time": _solver_cpu_time(directory),
        "flow_iterations": flow["iterations"], "heat_steps": heat["iterations"],
        "steady_nusselt": steady, "biot": biot, "deviation_cfd_nusselt": deviation,
        "energy_balance": {key: balance[key] for key in ("max_relative_error",
                                                         "final_relative_error",
                                                         "solid_side_error")},
        "series": {key: value for key, value in series.items()},
    }
    return results


def _solver_cpu_time(case: Path) -> dict:
    """The CPU seconds (ExecutionTime, master process) simpleFoam and chtMultiRegionFoam report
    at their end: a cost measure that, unlike the wall time, other work on the machine hardly
    changes."""
    times = {}
    for name, log in (("simpleFoam", case / "flow" / "log.simpleFoam"),
                      ("chtMultiRegionFoam", case / "log.chtMultiRegionFoam")):
        found = re.findall(r"^ExecutionTime = (\S+) s", log.read_text(errors="replace"),
                           re.MULTILINE) if log.is_file() else []
        times[name] = float(found[-1]) if found else None
    return times


def _cell_counts(case: Path) -> dict:
    counts = {}
    for region in ("fluid", "solid"):
        owner = case / "constant" / region / "polyMesh" / "owner"
        match = re.search(r"nCells:\s*(\d+)", owner.read_text(errors="replace")[:2000])
        counts[region] = int(match.group(1)) if match else None
    return counts
