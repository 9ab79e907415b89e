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

from coupling.fluid import FluidColumn
from coupling.openfoam_fluid import CASE_TOOLS, TEMPLATE, _dictionary, read_temperature
from pyutils.io import adopt_folder, claim_folder, copy_template, write_text_atomic
from pyutils.openfoam import OpenFOAMError, environment, generated_case
from pyutils.validation import positive

__all__ = ["OpenFOAMFluidColumn"]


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
        self.timeout = positive("timeout", timeout, unit="s")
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
        self._env = environment()
        adopt_folder(self.directory, generated_case)  # a case generated before the stamps
        directory = claim_folder(self.directory, force=True)  # replaces only a case it made
        copy_template(TEMPLATE, directory)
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
