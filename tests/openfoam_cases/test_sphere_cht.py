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
    ("reynolds", 0.0, r"reynolds must be in \[0.1, 300.0\], got 0.0"),
    ("prandtl", -1.0, r"prandtl must be in \[0.1, 100.0\]"),
    ("conductivity_ratio", float("nan"), r"conductivity_ratio must be in"),
    ("mesh_level", 2.5, r"mesh_level must be an integer in \[1, 6\]"),
    ("fourier_end", 50.0, r"fourier_end must be in \[0.001, 20.0\]"),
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
