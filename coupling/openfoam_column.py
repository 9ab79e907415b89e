"""OpenFOAM in the live coupling loop: :class:`OpenFOAMFluidColumn` is a
:class:`coupling.fluid.FluidColumn` whose fluid temperature field is advanced by OpenFOAM
(scalarTransportFoam, Debian v1912) every coupling interval (issue 6, items 1 and 5).

It implements the same :class:`coupling.fluid_exchange.FluidExchange` interface
(``heat_transfer``, ``exchanged``, ``fields``), so
``CoupledBed(case, directory, fluid=OpenFOAMFluidColumn.for_sheared_bed(case, directory=...,
voidage=..., ...))`` runs the real OpenFOAM once per coupling interval, and
:func:`compare_coupled_runs` runs the same bed with the embedded column and with OpenFOAM.

How one coupling interval dt (n DEM steps) runs
-----------------------------------------------
1. ``heat_transfer`` (inherited): the particles are binned, alpha_i comes from the correlation,
   and the **predictor** of the semi-implicit exchange is solved in Python, from OpenFOAM's last
   field: backward Euler of (F1) with the exchange implicit in T_f (CFDEM's Sp = -G,
   Su = G T_s). The particles see T_f,i from that prediction (``exchange="explicit"``: from
   OpenFOAM's last field directly).
2. parscale advances the particles with alpha_i, T_f,i and reports the heat each gave the fluid.
3. ``exchanged``: that heat, spread over the cells with the particles' surface weights, goes to
   OpenFOAM as an **explicit** per-cell source (scalarSemiImplicitSource, Su only, Sp = 0), and
   OpenFOAM solves one backward-Euler step of dt from the current field: the **corrector**. Its
   result is the fluid state.

Why this split (stability with v1912): OpenFOAM v1912's scalarSemiImplicitSource passes Sp
through ``fvm::SuSp``, which treats a negative Sp (a sink, the exchange) *explicitly* (measured,
see openfoam_cases/fluid_column/README.md); an exchange in OpenFOAM would then be stable only
for dt |Sp| < 2, and the DEM step alone is ~7 times over that at Bi = Pe = 1. v1912 ships no
fvOption that puts a per-cell negative coefficient on the diagonal for a single-region solver
(interRegionHeatTransfer does, but needs a second mesh region; coded sources need wmake, not
installed). So the implicit part of the particle exchange stays in Python (the predictor, the
formulas of FluidColumn), and OpenFOAM receives the heat already computed with it: a known
source, for which backward Euler is unconditionally stable. The exchange is as stable as the
embedded semi-implicit one (results/fluid_bed/exchange_stability.png), and the energy is exact:
what the particles gave is what OpenFOAM's cells receive.

The gas renewal (k_r, a supply at T_r: a cross-flow along x, the docstring of
:mod:`coupling.fluid`) is a sink too, and stiff (k_r dt ~ 700 at the fluid_bed stage's
N_r = 1 and 100 DEM steps). Here it is made implicit by a route v1912 supports: it *is* a
cross-flow, so the mesh's x faces become an ``inlet`` patch (fixedValue T_r) and an ``outlet``
patch (zeroGradient) and U = (u_x, 0, 0): upwind ``div(phi,T)`` puts the outflow on the
diagonal (implicit) and the inflow at T_r in the source. The inlet face also conducts
(DT A_x 2/dx (T_r - T)); u_x is chosen so that flow plus that conduction equal the column's
renewal conductance exactly, eps rho_f c_f V k_r, hence OpenFOAM solves the same discrete
equation as the column's corrector.

Scope (refused in the constructor with a ValueError): a uniform, imposed voidage (one DT in
scalarTransportFoam; and no displacement flux, which needs a varying voidage); no through-flow
along y; boundary "adiabatic" or "fixed" (not "periodic").

Cost: one scalarTransportFoam process per interval (mesh and cell sets are made once), about
0.1-0.3 s on this machine, against well under a millisecond for the embedded corrector; so
exchange every 50-200 DEM steps (``CouplingOptions(coupling_interval=...)``).

Energy ledger (:meth:`FluidColumn.energy_ledger`): the stored heat is OpenFOAM's field (written
with 17 digits); "particles" books the sources OpenFOAM received, "renewal" and
"boundary_conduction" are evaluated from OpenFOAM's new field with the conductances above (the
backward-Euler fluxes OpenFOAM applied); the residual is the linear solver's (tolerance 1e-14).
``shadow=True`` (default) also runs the embedded corrector on the same sources each interval and
records the largest difference (``max_shadow_difference_K``).
"""
from __future__ import annotations

import math
import re
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np

from coupling.fluid import FluidColumn, _real
from coupling.openfoam_fluid import CASE_TOOLS, TEMPLATE, _dictionary, read_temperature
from pyutils.io import adopt_folder, claim_folder, write_text_atomic
from pyutils.openfoam import generated_case

__all__ = ["OpenFOAMFluidColumn", "compare_coupled_runs"]


class OpenFOAMFluidColumn(FluidColumn):
    """A :class:`~coupling.fluid.FluidColumn` whose state OpenFOAM advances every interval (see
    the module docstring). Extra parameters: ``directory`` (the OpenFOAM case, regenerated
    here), ``timeout`` [s] per OpenFOAM call, ``shadow`` (compare each OpenFOAM step with the
    embedded corrector on the same sources). ``voidage`` must be one value (imposed)."""

    def __init__(self, *, directory, timeout: float = 120.0, shadow: bool = True, **column):
        super().__init__(**column)
        if self.imposed_voidage is None or np.ptp(self.imposed_voidage) > 1e-12:
            raise ValueError("voidage must be given as one value (a uniform, imposed voidage: "
                             "scalarTransportFoam has one constant DT)")
        if self.periodic:
            raise ValueError("boundary = 'periodic' is not generated for OpenFOAM (use "
                             "'adiabatic' or 'fixed')")
        if self.through_flow_velocity != 0.0:
            raise ValueError("through_flow_velocity must be 0 for the OpenFOAM column")
        self.timeout = _real("timeout", timeout, 0.0, math.inf, low_open=True, unit="s")
        self.shadow = bool(shadow)
        self.directory = Path(directory)
        self.openfoam_calls = 0
        self.openfoam_wall_s = 0.0
        self.setup_wall_s = 0.0
        self.max_shadow_difference_K = 0.0
        self._written_step: float | None = None
        self._env = None
        self._geometry()
        self._make_case()

    # ------------------------------------------------------------------ case
    def _geometry(self) -> None:
        """Cell extents: x by z with dx dz = A_xz; dx large enough that the inlet face's
        conduction stays below the renewal conductance (u_x > 0)."""
        rho_c = self.density * self.heat_capacity
        self.diffusivity = self.conductivity / rho_c
        side = math.sqrt(self.cross_section)
        dx = side
        if self.renewal_rate > 0:
            dx = max(side, math.sqrt(8.0 * self.diffusivity / self.renewal_rate))
        self.dx, self.dz = dx, self.cross_section / dx
        self.inlet_area = self.cell_size * self.dz  # one cell's x face
        self.cross_velocity = 0.0
        if self.renewal_rate > 0:
            inlet_conduction = self.diffusivity * self.inlet_area * 2.0 / self.dx  # [m3 s-1]
            flow = self.cell_volume * self.renewal_rate - inlet_conduction
            self.cross_velocity = flow / self.inlet_area
            assert self.cross_velocity > 0

    def _make_case(self) -> None:
        started = time.perf_counter()
        from pyutils.openfoam import environment

        self._env = environment()
        adopt_folder(self.directory, generated_case)  # a case generated before the stamps
        directory = claim_folder(self.directory, force=True)  # replaces only a case it made
        shutil.copytree(TEMPLATE, directory, dirs_exist_ok=True)
        (directory / ".tools").write_text(str(CASE_TOOLS) + "\n")
        n, dx, dz = self.cells, self.dx, self.dz
        cross = self.renewal_rate > 0
        vertices = [(0, self.bottom, 0), (dx, self.bottom, 0), (dx, self.top, 0),
                    (0, self.top, 0), (0, self.bottom, dz), (dx, self.bottom, dz),
                    (dx, self.top, dz), (0, self.top, dz)]
        sides = ("    inlet { type patch; faces ((0 4 7 3)); }\n"
                 "    outlet { type patch; faces ((1 2 6 5)); }\n"
                 "    sides { type empty; faces ((0 3 2 1) (4 5 6 7)); }\n") if cross else \
            "    sides { type empty; faces ((0 3 7 4) (1 5 6 2) (0 1 2 3) (4 7 6 5)); }\n"
        text = "convertToMeters 1;\n\nvertices\n(\n" + "".join(
            f"    ({float(x)!r} {float(y)!r} {float(z)!r})\n" for x, y, z in vertices) + ");\n\n"
        text += f"blocks\n(\n    hex (0 1 2 3 4 5 6 7) (1 {n} 1) simpleGrading (1 1 1)\n);\n\n"
        text += ("edges\n(\n);\n\nboundary\n(\n"
                 "    bottom { type wall; faces ((0 4 5 1)); }\n"
                 "    top { type wall; faces ((3 2 6 7)); }\n" + sides
                 + ");\n\nmergePatchPairs\n(\n);\n")
        write_text_atomic(directory / "system" / "blockMeshDict",
                          _dictionary("blockMeshDict", text))
        write_text_atomic(directory / "constant" / "transportProperties", _dictionary(
            "transportProperties",
            f"DT              [0 2 -1 0 0 0 0] {float(self.diffusivity)!r};\n"))
        actions = []
        big = 10.0 * (dx + dz + 1.0)
        for k in range(n):
            y0 = self.bottom + k * self.cell_size
            low, high = y0 + 0.25 * self.cell_size, y0 + 0.75 * self.cell_size
            actions.append(f"    {{ name cell{k}; type cellSet; action new; source boxToCell; "
                           f"box (-1 {float(low)!r} -1) ({big!r} {float(high)!r} {big!r}); }}\n")
        write_text_atomic(directory / "system" / "topoSetDict", _dictionary(
            "topoSetDict", "actions\n(\n" + "".join(actions) + ");\n"))
        self._write_control(1.0)
        self._write_sources(np.zeros(n))
        if self.boundary == "fixed":
            self._walls = (f"    bottom {{ type fixedValue; value uniform "
                           f"{float(self.bottom_temperature)!r}; }}\n"
                           f"    top {{ type fixedValue; value uniform "
                           f"{float(self.top_temperature)!r}; }}\n")
        else:
            self._walls = "    bottom { type zeroGradient; }\n    top { type zeroGradient; }\n"
        if cross:
            self._walls += (f"    inlet {{ type fixedValue; value uniform "
                            f"{float(self.renewal_temperature)!r}; }}\n"
                            "    outlet { type zeroGradient; }\n")
        (directory / "0").mkdir(exist_ok=True)
        velocity = f"({float(self.cross_velocity)!r} 0 0)"
        patches = ("    inlet { type fixedValue; value uniform " + velocity + "; }\n"
                   "    outlet { type zeroGradient; }\n") if cross else ""
        write_text_atomic(directory / "0" / "U", _dictionary("U", (
            "dimensions      [0 1 -1 0 0 0 0];\n\n"
            f"internalField   uniform {velocity};\n\n"
            "boundaryField\n{\n"
            f"    bottom {{ type fixedValue; value uniform {velocity}; }}\n"
            f"    top {{ type fixedValue; value uniform {velocity}; }}\n" + patches
            + "    sides { type empty; }\n}\n"), cls="volVectorField"))
        write_text_atomic(directory / "parameters.json", "{\"live\": true}\n")
        self._write_temperature(self.temperature)
        for application in ("blockMesh", "topoSet"):
            self._run(application)
        self.setup_wall_s = time.perf_counter() - started

    def _write_control(self, time_step: float) -> None:
        write_text_atomic(self.directory / "system" / "controlDict", _dictionary(
            "controlDict", (
                "application     scalarTransportFoam;\nstartFrom       startTime;\n"
                "startTime       0;\nstopAt          endTime;\n"
                f"endTime         {float(time_step)!r};\n"
                f"deltaT          {float(time_step)!r};\n"
                "writeControl    timeStep;\nwriteInterval   1;\npurgeWrite      0;\n"
                "writeFormat     ascii;\nwritePrecision  17;\nwriteCompression off;\n"
                "timeFormat      general;\ntimePrecision   17;\nrunTimeModifiable false;\n")))
        self._written_step = time_step

    def _write_sources(self, heat_rate: np.ndarray) -> None:
        """Per-cell explicit heat rates [W] as scalarSemiImplicitSource Su (Sp = 0)."""
        capacity = float(self.voidage[0]) * self.density * self.heat_capacity  # [J m-3 K-1]
        rate = np.asarray(heat_rate, float) / capacity  # [K s-1 m3] (volumeMode absolute)
        text = "".join(
            f"cellSource{k}\n{{\n    type            scalarSemiImplicitSource;\n"
            f"    active          yes;\n    timeStart       0;\n    duration        1e30;\n"
            f"    selectionMode   cellSet;\n    cellSet         cell{k};\n"
            f"    volumeMode      absolute;\n"
            f"    injectionRateSuSp\n    {{\n        T ({float(rate[k])!r} 0);\n    }}\n}}\n\n"
            for k in range(self.cells))
        write_text_atomic(self.directory / "constant" / "fvOptions",
                          _dictionary("fvOptions", text))

    def _write_temperature(self, temperature: np.ndarray) -> None:
        values = "\n".join(repr(float(t)) for t in temperature)
        write_text_atomic(self.directory / "0" / "T", _dictionary("T", (
            "dimensions      [0 0 0 1 0 0 0];\n\n"
            f"internalField   nonuniform List<scalar>\n{self.cells}\n(\n{values}\n);\n\n"
            "boundaryField\n{\n" + self._walls + "    sides { type empty; }\n}\n"),
            cls="volScalarField"))

    def _run(self, application: str) -> None:
        log = self.directory / f"log.{application}"
        with open(log, "w") as handle:
            process = subprocess.run([application], cwd=self.directory, env=self._env,
                                     stdout=handle, stderr=subprocess.STDOUT,
                                     timeout=self.timeout)
        if process.returncode != 0:
            from pyutils.openfoam import OpenFOAMError

            text = log.read_text(errors="replace")
            fatal = re.search(r"(FOAM FATAL[^\n]*\n\s*\n?[^\n]*)", text)
            raise OpenFOAMError(application, " ".join(fatal.group(1).split()) if fatal else
                                f"exited with status {process.returncode}", None, log)

    def _clear_times(self) -> None:
        for entry in self.directory.iterdir():
            if entry.is_dir() and entry.name != "0" and re.fullmatch(r"[0-9.eE+-]+",
                                                                      entry.name):
                shutil.rmtree(entry)

    def openfoam_step(self, time_step: float, heat: np.ndarray) -> np.ndarray:
        """One OpenFOAM backward-Euler step of ``time_step`` from the current field with the
        explicit heat ``heat`` [J] per cell over the step; returns the new cell temperatures."""
        started = time.perf_counter()
        if self._written_step != time_step:
            self._write_control(time_step)
        self._write_sources(np.asarray(heat, float) / time_step)
        self._write_temperature(self.temperature)
        self._clear_times()
        self._run("scalarTransportFoam")
        new = read_temperature(self.directory)
        if new.shape != (self.cells,):
            raise RuntimeError(f"OpenFOAM returned {new.shape} temperatures, expected "
                               f"{self.cells} (no time folder written?)")
        self.openfoam_calls += 1
        self.openfoam_wall_s += time.perf_counter() - started
        return new

    # ------------------------------------------------------------------ the corrector
    def exchange(self, particle_heat_to_fluid, time_step: float) -> None:
        """The corrector in OpenFOAM: the heat [J] each particle gave the fluid over the
        interval, as explicit cell sources (see the module docstring)."""
        dt, heat, source = self._cell_sources(particle_heat_to_fluid, time_step)
        new = self.openfoam_step(dt, source)
        if self.shadow:
            embedded = self._solve(dt, source=source)
            self.max_shadow_difference_K = max(self.max_shadow_difference_K,
                                               float(np.max(np.abs(new - embedded))))
        # book the fluxes OpenFOAM applied, from its new field (backward Euler)
        capacity = self.heat_capacity_per_cell
        if self.renewal_rate > 0:
            self._book["renewal"] += dt * float(np.sum(capacity * self.renewal_rate
                                                       * (self.renewal_temperature - new)))
        if self.boundary == "fixed":
            for row, wall in ((0, self.bottom_temperature), (-1, self.top_temperature)):
                g = 2.0 * self.voidage[row] * self.conductivity * self.cross_section \
                    / self.cell_size
                self._book["boundary_conduction"] += dt * g * (wall - new[row])
        self._book["particles"] += float(heat.sum())
        self.temperature = new
        self._previous_voidage = self.voidage.copy()
        self._pending = None
        self.time += dt
        self.steps += 1
        if not np.all(np.isfinite(self.temperature)) or np.any(self.temperature <= 0):
            raise FloatingPointError(f"OpenFOAM fluid temperature left (0, inf) K after "
                                     f"interval {self.steps}")


# ---------------------------------------------------------------------------- item 5
def _run_bed(case, directory: Path, fluid, *, interval: int, intervals: int) -> dict:
    from coupling.bed import CoupledBed, CouplingOptions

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


def fluid_options_for(case, variant: str = "warming_gunn", *,
                      renewal_number: float | None = None) -> dict:
    """The fluid of the fluid_bed stage's ``variant`` (:func:`coupling.fluid_stage.
    fluid_for_case`: same properties, renewal, correlation) as keyword arguments for
    :meth:`FluidColumn.for_sheared_bed` / :meth:`OpenFOAMFluidColumn.for_sheared_bed`."""
    from coupling.fluid_stage import fluid_for_case

    fluid = fluid_for_case(case, variant, renewal_number=renewal_number)
    options = dict(density=fluid.density, heat_capacity=fluid.heat_capacity,
                   conductivity=fluid.conductivity, viscosity=fluid.viscosity,
                   renewal_rate=fluid.renewal_rate,
                   renewal_temperature=fluid.renewal_temperature,
                   extrapolate=fluid.extrapolate, correlation=fluid.correlation)
    if fluid.correlation == "constant":
        options["heat_transfer_coefficient"] = fluid.heat_transfer_coefficient
    return options


def stage_check(directory, *, full: bool, progress=None) -> dict:
    """The fluid_bed stage's live OpenFOAM run (issue 6, item 5): :func:`compare_coupled_runs`
    on the 4 x 15 x 4 d_p bed at Bi = Pe = 1 with the stage's Gunn fluid (renewal N_r = 1),
    coupled every 100 DEM steps, 10 intervals (quick, ~6 s) or 40 (full, 10 strain units);
    JSON ``openfoam_live.json`` and chart ``openfoam_live.png`` in ``directory``."""
    from liggghts.case import ShearedBedCase
    from pyutils import openfoam
    from pyutils.io import write_json_atomic

    directory = Path(directory)
    if not openfoam.available():
        return {"skipped": "OpenFOAM not installed"}
    case = ShearedBedCase(length_ratio=4, width_ratio=4, biot=1.0, peclet=1.0)
    result = compare_coupled_runs(case, directory / "openfoam_live", interval=100,
                                  intervals=40 if full else 10,
                                  fluid_options=fluid_options_for(case))
    result["biot"], result["peclet"], result["box"] = 1.0, 1.0, [4, 15, 4]
    result["chart"] = str(_live_chart(directory / "openfoam_live.png", result))
    write_json_atomic(directory / "openfoam_live.json", result)
    if progress:
        progress(f"  OpenFOAM fluid in the loop: |dT_f| "
                 f"{result['max_abs_profile_difference_K']:.2g} K (fluid change "
                 f"{result['max_abs_fluid_change_K']:.3g} K), OpenFOAM "
                 f"{result['openfoam_s_per_call']:.2f} s per interval, runs "
                 f"{result['wall_s_openfoam']:.1f} s vs {result['wall_s_embedded']:.1f} s")
    return result


def _live_chart(path: Path, result: dict) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pyutils.io import save_figure_atomic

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
