"""The single-sphere conjugate heat-transfer case (openfoam_cases/sphere_cht) with the real
OpenFOAM: generated dictionaries, one coarse run shared by the physics assertions (about 10 s
here), a 2-process run, and bad cases that must fail loudly, naming the solver and step.

Measured at level 1 on this platform (Re = 10, Pr = 0.7, lambda_p/lambda_f = 7): steady
Nu = 3.3503, max |theta_1D - theta_CFD| = 0.15 % of theta_0 up to Fo = 1, energy balance 1e-5.
"""
import json
import math

import numpy as np
import pytest

from pyutils import openfoam, sphere_cht
from pyutils.correlations import Nu_sphere_Whitaker

pytestmark = [pytest.mark.openfoam,
              pytest.mark.skipif(not openfoam.available(), reason="OpenFOAM is not installed")]


def _read(path):
    from PyFoam.RunDictionary.ParsedParameterFile import ParsedParameterFile

    return ParsedParameterFile(str(path))


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    """Re = 10, Pr = 0.7, lambda_p/lambda_f = 7, mesh level 1, to Fo = 1: one run for all."""
    parameters = sphere_cht.SphereChtParameters(reynolds=10.0, prandtl=0.7, conductivity_ratio=7.0)
    directory = tmp_path_factory.mktemp("sphere_cht") / parameters.label()
    results = sphere_cht.run_case(parameters, directory)
    return parameters, directory, results


# ----- generation (no solver) ---------------------------------------------------------------
def test_generated_dictionaries_carry_re_pr_and_conductivity_ratio(tmp_path):
    parameters = sphere_cht.SphereChtParameters(reynolds=37.0, prandtl=2.1, conductivity_ratio=3.3,
                                                heat_capacity_ratio=500.0, fourier_end=0.5)
    case = sphere_cht.generate_case(parameters, tmp_path / "case")
    nu = float(_read(case / "flow" / "constant" / "transportProperties")["nu"])
    inlet = _read(case / "flow" / "0.orig" / "U")["boundaryField"]["inlet"]["value"]
    velocity = float(str(inlet).split("(")[1].split()[0])
    fluid = _read(case / "constant" / "fluid" / "thermophysicalProperties")["mixture"]
    solid = _read(case / "constant" / "solid" / "thermophysicalProperties")["mixture"]
    diameter = 1.0  # the sphere spans x in [-0.5, 0.5] (checked below from the vertices)
    vertices = _read(case / "system" / "blockMeshDict")["vertices"]
    xs = sorted({float(str(vertex).strip("()").split()[0]) for vertex in vertices})
    assert -0.5 in xs and 0.5 in xs
    # Re = U d / nu, with the heat stage's mu = rho nu (rho = 1)
    assert velocity * diameter / nu == pytest.approx(37.0, rel=1e-10)
    density = float(fluid["equationOfState"]["rho"])
    assert velocity * diameter * density / float(fluid["transport"]["mu"]) == pytest.approx(37.0, rel=1e-10)
    assert float(fluid["transport"]["Pr"]) == pytest.approx(2.1, rel=1e-12)
    fluid_cp = float(fluid["thermodynamics"]["Cp"])
    fluid_conductivity = float(fluid["transport"]["mu"]) * fluid_cp / float(fluid["transport"]["Pr"])
    assert float(solid["transport"]["kappa"]) / fluid_conductivity == pytest.approx(3.3, rel=1e-10)
    capacity_ratio = (float(solid["equationOfState"]["rho"]) * float(solid["thermodynamics"]["Cp"])
                      / (density * fluid_cp))
    assert capacity_ratio == pytest.approx(500.0, rel=1e-10)
    # end time = Fo_end R^2 / a_p; Table 3 initial temperatures: sphere theta = 1, fluid 0
    control = _read(case / "system" / "controlDict")
    diffusivity = float(solid["transport"]["kappa"]) / (float(solid["equationOfState"]["rho"])
                                                       * float(solid["thermodynamics"]["Cp"]))
    assert float(control["endTime"]) * diffusivity / 0.25 == pytest.approx(0.5, rel=1e-9)
    assert str(_read(case / "0.orig" / "solid" / "T")["internalField"]) == "uniform 400"
    assert str(_read(case / "0.orig" / "fluid" / "T")["internalField"]) == "uniform 300"
    recorded = json.loads((case / "parameters.json").read_text())["parameters"]
    assert (recorded["reynolds"], recorded["prandtl"], recorded["conductivity_ratio"]) == (37.0, 2.1, 3.3)


def test_table_3_boundary_conditions(tmp_path):
    case = sphere_cht.generate_case(sphere_cht.SphereChtParameters(), tmp_path / "case")
    u = _read(case / "flow" / "0.orig" / "U")["boundaryField"]
    p = _read(case / "flow" / "0.orig" / "p")["boundaryField"]
    t = _read(case / "0.orig" / "fluid" / "T")["boundaryField"]
    assert (u["inlet"]["type"], u["outlet"]["type"], u["lateral"]["type"],
            u["fluid_to_solid"]["type"]) == ("fixedValue", "zeroGradient", "slip", "noSlip")
    assert p["outlet"]["type"] == "fixedValue" and p['".*"']["type"] == "zeroGradient"
    assert (t["inlet"]["type"], t["outlet"]["type"], t["lateral"]["type"]) == (
        "fixedValue", "zeroGradient", "zeroGradient")
    assert t["fluid_to_solid"]["type"] == "compressible::turbulentTemperatureCoupledBaffleMixed"


@pytest.mark.parametrize("field, value, message", [
    ("reynolds", 0.0, r"reynolds = 0 is outside the allowed range \[0.1, 300\]"),
    ("prandtl", -1.0, r"prandtl = -1 is outside the allowed range \[0.1, 100\]"),
    ("conductivity_ratio", float("nan"), r"conductivity_ratio = nan is not finite"),
    ("mesh_level", 2.5, r"mesh_level = 2.5 is not an integer: the allowed range is an integer "
                        r"in \[1, 6\]"),
    ("fourier_end", 50.0, r"fourier_end = 50 is outside the allowed range \[0.001, 20\]"),
])
def test_bad_input_is_refused_before_any_solver(tmp_path, field, value, message):
    with pytest.raises(ValueError, match=message):
        sphere_cht.run_case(sphere_cht.SphereChtParameters(**{field: value}), tmp_path / "case")
    assert not (tmp_path / "case").exists()


# ----- the coarse run -----------------------------------------------------------------------
def test_steady_nusselt(coarse):
    parameters, _, results = coarse
    nusselt = results["steady_nusselt"]["nusselt"]
    assert nusselt == pytest.approx(3.3503, abs=3e-3)  # regression (level 1, measured 3.3503)
    assert abs(results["steady_nusselt"]["drift"]) < 1e-3  # quasi-steady over Fo 0.5-1
    # Whitaker's sphere correlation, Re = 10, Pr = 0.7 (just below its fitted 0.71): 3.338
    assert nusselt == pytest.approx(Nu_sphere_Whitaker(10.0, 0.7, extrapolate=True), rel=0.01)
    assert results["biot"] == pytest.approx(nusselt / 7.0, rel=1e-12)


def test_one_d_with_cfd_nusselt_matches_cfd_within_one_percent(coarse):
    parameters, _, results = coarse
    deviation = results["deviation_cfd_nusselt"]
    assert deviation["absolute"] < 0.01  # the target at Re >= 10
    assert deviation["absolute"] == pytest.approx(0.0015, abs=7e-4)  # measured 0.148 %
    # independently: parscale's 1-D solver with the same Bi on the CFD's Fo grid
    import parscale

    series = results["series"]
    chosen = series["fourier"] <= 1.0 + 1e-9
    model = parscale.cooling_curve(results["biot"], series["fourier"][chosen], nodes=25)
    assert np.max(np.abs(model - series["theta_mean"][chosen])) < 0.003
    assert series["theta_mean"][-1] == pytest.approx(0.5030, abs=2e-3)  # Fo = 1


def test_energy_balance_within_half_a_percent(coarse):
    _, _, results = coarse
    balance = results["energy_balance"]
    # solid heat loss against the heat the fluid received through the interface
    assert balance["max_relative_error"] < 0.005
    # same with the solid's own surface flux: only round-off (wedge factor, time integration)
    assert balance["solid_side_error"] < 1e-6


def test_surface_non_uniformity_and_series(coarse):
    parameters, directory, results = coarse
    series = results["series"]
    assert series["fourier"][-1] == pytest.approx(1.0, rel=1e-9)
    assert len(series["fourier"]) == 400
    assert np.all(np.diff(series["theta_mean"]) < 0)  # monotonic cooling
    assert series["non_uniformity"][-1] == pytest.approx(0.152, abs=0.01)
    assert series["volume"] == pytest.approx(math.pi / 6, rel=0.01)  # faceted sphere
    assert series["area"] == pytest.approx(math.pi, rel=0.01)
    stored = json.loads((directory / "results.json").read_text())
    assert stored["steady_nusselt"]["nusselt"] == results["steady_nusselt"]["nusselt"]


def test_surface_profile_has_rear_hot_spot(coarse):
    _, directory, results = coarse
    vtk = sphere_cht.export_vtk(directory, results["series"]["time"][-1])
    profile = sphere_cht.surface_profile(vtk)
    assert profile["rear"] > profile["front"]  # the wake is warmer: rear surface hotter
    assert profile["hot_spot_axial"] > 0  # maximum shifted towards the rear stagnation point


def test_two_processes_match_serial(coarse, tmp_path):
    parameters, _, serial = coarse
    short = sphere_cht.SphereChtParameters(reynolds=10.0, fourier_end=0.1)
    parallel = sphere_cht.run_case(short, tmp_path / "parallel", nprocs=2)
    steps = len(parallel["series"]["theta_mean"])
    assert steps == 40
    assert np.allclose(parallel["series"]["theta_mean"], serial["series"]["theta_mean"][:steps],
                       rtol=0, atol=1e-6)
    assert (tmp_path / "parallel" / "processor1").is_dir()


# ----- bad cases ----------------------------------------------------------------------------
def test_diverging_heat_stage_names_solver_and_step(tmp_path):
    parameters = sphere_cht.SphereChtParameters(fourier_end=0.05)
    case = sphere_cht.generate_case(parameters, tmp_path / "bad")
    solid = _read(case / "constant" / "solid" / "thermophysicalProperties")
    solid["mixture"]["transport"]["kappa"] = -float(solid["mixture"]["transport"]["kappa"])
    solid.writeFile()  # a hand-edited case: negative conductivity makes the solid blow up
    with pytest.raises(openfoam.OpenFOAMError,
                       match=r"chtMultiRegionFoam at time step 0\.625: diverged") as caught:
        sphere_cht.run_generated_case(parameters, case)
    assert caught.value.application == "chtMultiRegionFoam"
    assert caught.value.log.name == "log.chtMultiRegionFoam"
    assert not (case / "results.json").exists()


def test_unconverged_flow_is_an_error(tmp_path):
    parameters = sphere_cht.SphereChtParameters(fourier_end=0.01)
    case = sphere_cht.generate_case(parameters, tmp_path / "short")
    control = _read(case / "flow" / "system" / "controlDict")
    control["endTime"] = 20
    control.writeFile()
    with pytest.raises(openfoam.OpenFOAMError,
                       match=r"simpleFoam at time step 20: did not converge") as caught:
        sphere_cht.run_generated_case(parameters, case)
    assert caught.value.application == "simpleFoam"
    assert not (case / "results.json").exists()


# ----- fluid/solid coupling iterations ------------------------------------------------------
def test_coupling_converged_and_measured(coarse):
    _, directory, results = coarse
    coupling = results["coupling"]
    # every accepted run: per-step interface heat-flux mismatch below the tolerance
    assert coupling["interface_mismatch"] <= sphere_cht.COUPLING_TOLERANCE
    assert results["energy_balance"]["max_relative_error"] <= 2 * sphere_cht.COUPLING_TOLERANCE
    assert len(coupling["attempts"]) == 1  # the estimated count sufficed (no rerun)
    # measured 3.9 per outer corrector at level 1 (Re = 10, lambda ratio 7); the estimate
    # that chose the count stays below it
    text = (directory / "log.chtMultiRegionFoam").read_text()
    assert sphere_cht.coupling_contraction(text) == pytest.approx(3.9, rel=0.1)
    assert sphere_cht.estimated_contraction(sphere_cht.SphereChtParameters()) < 3.9


def test_default_outer_correctors_grow_with_refinement_and_low_conductivity_ratio():
    counts = {(ratio, level): sphere_cht.SphereChtParameters(
        reynolds=100.0, prandtl=4.3 if ratio < 2 else 0.7, conductivity_ratio=ratio,
        mesh_level=level).outer_correctors for ratio in (7.0, 1.37) for level in (1, 2, 3)}
    assert counts[7.0, 1] < counts[7.0, 2] < counts[7.0, 3]
    assert counts[1.37, 1] < counts[1.37, 2] < counts[1.37, 3]
    assert all(counts[1.37, level] > counts[7.0, level] for level in (1, 2, 3))
    # Re = 10 level 1 (the CI case) keeps its 8
    assert sphere_cht.SphereChtParameters().outer_correctors == 8


def test_unconverged_coupling_is_rerun_then_refused(tmp_path):
    # Re = 100, Pr = 4.3, ratio 1.37 contracts by only ~1.7 per corrector at level 1
    parameters = sphere_cht.SphereChtParameters(reynolds=100.0, prandtl=4.3,
                                                conductivity_ratio=1.37, fourier_end=0.01,
                                                write_fourier=0.01, outer_correctors=3)
    results = sphere_cht.run_case(parameters, tmp_path / "rerun")
    attempts = results["coupling"]["attempts"]
    assert len(attempts) == 2 and attempts[0]["interface_mismatch"] > 1e-2
    assert results["coupling"]["interface_mismatch"] <= sphere_cht.COUPLING_TOLERANCE
    assert results["parameters"]["outer_correctors"] > 3
    recorded = json.loads((tmp_path / "rerun" / "parameters.json").read_text())["parameters"]
    assert recorded["outer_correctors"] == results["parameters"]["outer_correctors"]
    # one attempt allowed: refused straight away, no result written
    with pytest.raises(openfoam.OpenFOAMError, match="coupling not converged"):
        case = sphere_cht.generate_case(parameters, tmp_path / "once")
        sphere_cht.run_generated_case(parameters, case, coupling_attempts=1)
    assert not (tmp_path / "once" / "results.json").exists()


# ----- 3-D geometry (mesh only; the 3-D run is part of the stage's full mode) -----------------
def test_3d_quarter_mesh(tmp_path):
    import subprocess

    parameters = sphere_cht.SphereChtParameters(geometry="3d")
    assert parameters.label().endswith("_3d") and parameters.sector_factor == 4.0
    case = sphere_cht.generate_case(parameters, tmp_path / "case3d")
    env = openfoam.environment()
    for command in (["blockMesh"], ["checkMesh"], ["splitMeshRegions", "-cellZones", "-overwrite"]):
        done = subprocess.run(command, cwd=case, env=env, capture_output=True, text=True)
        assert done.returncode == 0, done.stdout[-2000:]
        if command == ["checkMesh"]:
            assert "Mesh OK." in done.stdout
            # the meridional plane carries exactly the wedge's cells
            wedge = sphere_cht.generate_case(sphere_cht.SphereChtParameters(), tmp_path / "w")
            subprocess.run(["blockMesh"], cwd=wedge, env=env, capture_output=True, check=True)
            wedge_cells = int(next(line for line in (wedge / "constant" / "polyMesh" / "owner")
                                   .read_text().splitlines() if "nCells" in line)
                              .split("nCells:")[1].split()[0])
    text = (case / "constant" / "fluid" / "polyMesh" / "boundary").read_text()
    for patch in ("inlet", "outlet", "lateral", "symmetry_y0", "symmetry_z0", "fluid_to_solid"):
        assert patch in text
    assert "symmetryPlane" in text and "wedge" not in text
    symmetry = int(text.split("symmetry_y0")[1].split("nFaces")[1].split(";")[0])
    solid_symmetry = int((case / "constant" / "solid" / "polyMesh" / "boundary").read_text()
                         .split("symmetry_y0")[1].split("nFaces")[1].split(";")[0])
    assert symmetry + solid_symmetry == wedge_cells


def test_compare_geometries_arithmetic():
    from stages.sphere_cht import compare_geometries

    fourier = np.linspace(0.0025, 1.0, 400)

    def run(level, nu, theta_offset, wall, cells):
        return {"parameters": {"mesh_level": level}, "cells": {"fluid": cells, "solid": 0},
                "steady_nusselt": {"nusselt": nu}, "wall_time": wall,
                "solver_cpu_time": {"simpleFoam": wall / 4, "chtMultiRegionFoam": wall / 4},
                "series": {"fourier": fourier, "theta_mean": np.exp(-fourier) + theta_offset},
                "label": f"l{level}", "energy_balance": {"max_relative_error": 0.0}}
    three_d = run(1, 3.3, 0.002, 200.0, 30000)
    three_d["parameters"]["outer_correctors"] = 8
    result = compare_geometries(three_d, [run(1, 3.35, 0.0, 10.0, 2400)], 3.34)
    row = result["wedge"][0]
    assert row["theta_max_difference"] == pytest.approx(0.002)
    assert row["nusselt_3d_minus_wedge"] == pytest.approx(3.3 / 3.35 - 1)
    assert row["wall_time_ratio"] == pytest.approx(20.0) and row["cpu_time_ratio"] == pytest.approx(20.0)
    assert row["cell_ratio"] == pytest.approx(12.5)
    assert result["nusselt_error"] == pytest.approx(abs(3.3 / 3.34 - 1))
