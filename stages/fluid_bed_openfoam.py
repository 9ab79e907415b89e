"""The fluid_bed stage's live OpenFOAM run (issue 6, item 5): the coupled bed twice, with the
embedded :class:`coupling.fluid.FluidColumn` and with
:class:`coupling.openfoam_column.OpenFOAMFluidColumn` (OpenFOAM advancing the fluid every
coupling interval), their T_f profiles, heat rates and energy ledgers compared; the chart and
the Markdown lines of the stage report. Moved out of :mod:`coupling.openfoam_column` (issue 11:
library modules compute, stages report), code unchanged.
"""
from __future__ import annotations

import time
from pathlib import Path

import matplotlib
import numpy as np

from coupling.bed import CoupledBed, CouplingOptions
from coupling.fluid import FluidColumn
from coupling.openfoam_column import OpenFOAMFluidColumn
from pyutils.io import save_figure_atomic

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def _run_bed(case, directory: Path, fluid, *, interval: int, intervals: int) -> dict:
    started = time.perf_counter()
    profiles = []
    with CoupledBed(case, directory, fluid=fluid,
                    options=CouplingOptions(coupling_interval=interval)) as bed:
        start_fluid = 0.0
        for _ in range(intervals):
            bed.advance(interval)
            profiles.append(fluid.temperature.copy())
        ledger = bed.energy_ledger()
        timings = dict(bed.timings)
        surface = bed.solver.surface_temperature.copy()
        fluid_heat = bed.solver.fluid_heat.copy()
    wall = time.perf_counter() - started
    fluid_ledger = fluid.energy_ledger()
    boundaries = (fluid_ledger["boundary_conduction"] + fluid_ledger["advection"]
                  + fluid_ledger["renewal"])
    residual = (ledger["stored_change"] + fluid_ledger["change"]
                - (ledger["from_top"] + ledger["from_bottom"] + boundaries))
    scale = abs(ledger["from_top"]) + abs(ledger["from_bottom"]) + abs(boundaries)
    duration = intervals * interval * case.time_step
    return {"profiles": np.asarray(profiles), "ledger": ledger, "fluid_ledger": fluid_ledger,
            "energy_residual_J": residual, "energy_relative_residual": residual / scale,
            "transferred_heat_rate_W": -(ledger["from_fluid"] - start_fluid) / duration,
            "from_top_rate_W": ledger["from_top"] / duration,
            "from_bottom_rate_W": ledger["from_bottom"] / duration,
            "surface_temperature": surface, "particle_fluid_heat": fluid_heat,
            "wall_s": wall, "timings_s": timings}


def compare_coupled_runs(case, directory, *, interval: int = 100, intervals: int = 10,
                         fluid_options: dict | None = None) -> dict:
    """The coupled bed of ``case`` (real LIGGGHTS + parscale) twice, on the same deck and
    coupling interval (``interval`` DEM steps, ``intervals`` of them): with the embedded
    :class:`FluidColumn` and with :class:`OpenFOAMFluidColumn` (same fluid, same uniform
    voidage = 1 - phi of the case). Returns the T_f profile differences, the heat rates from
    A, C and to the fluid in both, their energy ledgers and the costs."""
    directory = Path(directory)
    options = dict(fluid_options or {})
    options.setdefault("voidage", 1.0 - case.volume_fraction)
    embedded = FluidColumn.for_sheared_bed(case, **options)
    openfoam = OpenFOAMFluidColumn.for_sheared_bed(case, directory=directory / "openfoam_case",
                                                   **options)
    one = _run_bed(case, directory / "embedded", embedded, interval=interval,
                   intervals=intervals)
    two = _run_bed(case, directory / "openfoam", openfoam, interval=interval,
                   intervals=intervals)
    change = float(np.max(np.abs(one["profiles"] - case.fluid_temperature)))
    difference = float(np.max(np.abs(one["profiles"] - two["profiles"])))
    rates = {}
    for name in ("transferred_heat_rate_W", "from_top_rate_W", "from_bottom_rate_W"):
        a, b = one[name], two[name]
        rates[name] = {"embedded": a, "openfoam": b,
                       "relative_difference": abs(a - b) / max(abs(a), 1e-300)}
    return {
        "interval_steps": interval, "intervals": intervals, "dem_time_step_s": case.time_step,
        "coupling_interval_s": interval * case.time_step, "cells": embedded.cells,
        "bed_particles": int(one["surface_temperature"].size),
        "voidage": float(embedded.voidage[0]), "renewal_rate": embedded.renewal_rate,
        "renewal_times_interval": embedded.renewal_rate * interval * case.time_step,
        "cell_y": embedded.cell_centres.tolist(),
        "profile_embedded": one["profiles"][-1].tolist(),
        "profile_openfoam": two["profiles"][-1].tolist(),
        "max_abs_fluid_change_K": change,
        "max_abs_profile_difference_K": difference,
        "max_abs_surface_difference_K": float(np.max(np.abs(one["surface_temperature"]
                                                            - two["surface_temperature"]))),
        "rates": rates,
        "max_shadow_difference_K": openfoam.max_shadow_difference_K,
        "energy_relative_residual_embedded": one["energy_relative_residual"],
        "energy_relative_residual_openfoam": two["energy_relative_residual"],
        "energy_residual_J_openfoam": two["energy_residual_J"],
        "heat_through_reservoirs_J_openfoam": abs(two["ledger"]["from_top"])
        + abs(two["ledger"]["from_bottom"]),
        "fluid_ledger_openfoam": two["fluid_ledger"],
        "wall_s_embedded": one["wall_s"], "wall_s_openfoam": two["wall_s"],
        "coupling_s_embedded": one["timings_s"]["coupling"],
        "coupling_s_openfoam": two["timings_s"]["coupling"],
        "dem_s_embedded": one["timings_s"]["dem"], "dem_s_openfoam": two["timings_s"]["dem"],
        "openfoam_calls": openfoam.openfoam_calls,
        "openfoam_wall_s": openfoam.openfoam_wall_s,
        "openfoam_s_per_call": openfoam.openfoam_wall_s / max(openfoam.openfoam_calls, 1),
        "openfoam_setup_s": openfoam.setup_wall_s,
    }


def _live_chart(path: Path, result: dict) -> Path:
    y = np.asarray(result["cell_y"])
    embedded = np.asarray(result["profile_embedded"])
    openfoam = np.asarray(result["profile_openfoam"])
    figure, axes = plt.subplots(1, 2, figsize=(10, 4.4))
    axes[0].plot(embedded, y, "o-", color="tab:red", label="embedded 1-D FluidColumn")
    axes[0].plot(openfoam, y, "x--", color="k", label="OpenFOAM (scalarTransportFoam)")
    axes[0].set_xlabel("fluid temperature T_f [K]")
    axes[0].set_ylabel("y [m] (d_p = 1)")
    axes[0].set_title(f"T_f after {result['intervals']} intervals of "
                      f"{result['interval_steps']} DEM steps", fontsize=9)
    axes[0].legend(fontsize=8)
    difference = np.abs(openfoam - embedded)
    axes[1].semilogx(np.maximum(difference, 1e-16), y, "s-", color="tab:blue")
    axes[1].set_xlabel("|T_f OpenFOAM - T_f embedded| [K] (1e-16 = equal)")
    axes[1].set_title(f"OpenFOAM {result['openfoam_s_per_call']:.2f} s per interval; runs "
                      f"{result['wall_s_openfoam']:.1f} s vs {result['wall_s_embedded']:.1f} s",
                      fontsize=9)
    figure.tight_layout()
    save_figure_atomic(figure, path)
    plt.close(figure)
    return path


def report_lines(check: dict, relative) -> list[str]:
    """Markdown lines for the stage report (``relative``: path -> link text)."""
    if not check:
        return []
    if "skipped" in check:
        return ["", f"OpenFOAM in the coupling loop: skipped ({check['skipped']})."]
    rates = check["rates"]
    return ["", "### OpenFOAM fluid in the coupling loop (coupling.openfoam_column)", "",
            f"![OpenFOAM vs embedded]({relative(check['chart'])})", "",
            f"Real LIGGGHTS bed {check['box'][0]} x {check['box'][1]} x {check['box'][2]} d_p "
            f"({check['bed_particles']} bed spheres), Bi = Pe = 1, Gunn alpha, voidage "
            f"{check['voidage']:.2f} (uniform), renewal k_r dt = "
            f"{check['renewal_times_interval']:.3g}; exchange every {check['interval_steps']} "
            f"DEM steps ({check['coupling_interval_s']:.3g} s), {check['intervals']} intervals. "
            f"OpenFOAM advances the fluid every interval (particle heat as explicit sources "
            f"after the Python predictor; renewal implicit as an x cross-flow).",
            "",
            f"- T_f profile: max |OpenFOAM - embedded| = "
            f"{check['max_abs_profile_difference_K']:.2g} K (tolerance 1e-9 K) for a fluid "
            f"change of {check['max_abs_fluid_change_K']:.3g} K",
            f"- heat rates (to the fluid / from A / from C): "
            f"{rates['transferred_heat_rate_W']['openfoam']:.5g} / "
            f"{rates['from_top_rate_W']['openfoam']:.5g} / "
            f"{rates['from_bottom_rate_W']['openfoam']:.5g} W, relative differences "
            + ", ".join(f"{r['relative_difference']:.1e}" for r in rates.values())
            + " (tolerance 1e-9)",
            f"- energy (particles + fluid vs A, C and renewal), relative residual: OpenFOAM "
            f"{check['energy_relative_residual_openfoam']:.1e}, embedded "
            f"{check['energy_relative_residual_embedded']:.1e}",
            f"- cost: OpenFOAM run {check['wall_s_openfoam']:.1f} s ({check['openfoam_calls']} "
            f"calls, {check['openfoam_s_per_call']:.2f} s each, mesh once "
            f"{check['openfoam_setup_s']:.2f} s), embedded run {check['wall_s_embedded']:.1f} s "
            f"(coupling {check['coupling_s_embedded']:.3f} s)"]
