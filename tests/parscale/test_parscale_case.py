"""The native case file: schema, validation (every bad input names its field), simulate()."""
import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

import parscale
from parscale.case import Case, simulate
from parscale.errors import InputError
from pyutils.analytical import sphere_cooling_theta

EXAMPLE = Path(parscale.__file__).parent / "examples" / "sphere_cooling.toml"

BASE = {
    "particles": {"count": 2, "radius": [5e-3, 4e-3], "conductivity": 1.0, "density": 1000.0,
                  "heat_capacity": 300.0},
    "grid": {"nodes": 12},
    "integrator": {"time_step": 0.05},
    "initial_temperature": 800.0,
    "surface": {"heat_transfer_coefficient": 100.0, "fluid_temperature": 300.0},
    "end_time": 2.0,
    "output_times": [1.0, 2.0],
}


def crank_surface(time, radius=5e-3, conductivity=1.0, density=1000.0, heat_capacity=300.0,
                  alpha=100.0, initial=800.0, fluid=300.0):
    fourier = conductivity / (density * heat_capacity) * time / radius**2
    biot = alpha * 2 * radius / conductivity
    return fluid + (initial - fluid) * float(sphere_cooling_theta(1.0, fourier, biot))


def mutated(path, value):
    """BASE with ``path`` (dotted) set to ``value``, or deleted where value is DELETE."""
    data = copy.deepcopy(BASE)
    *parents, last = path.split(".")
    table = data
    for key in parents:
        table = table[key]
    if value is DELETE:
        del table[last]
    else:
        table[last] = value
    return data


DELETE = object()

#: (dotted path, bad value, field named in the error, words the message must contain)
BAD = [
    ("particles.radius", 0.0, "particles.radius",
     "particles.radius = 0 is outside the allowed range (0, inf)"),
    ("particles.radius", [5e-3, -1e-3], "particles.radius",
     "particles.radius = -0.001 (particle 1) is outside the allowed range (0, inf)"),
    ("particles.radius", [5e-3, 4e-3, 3e-3], "particles.radius", "2 values"),
    ("particles.radius", float("nan"), "particles.radius", "finite"),
    ("particles.radius", "large", "particles.radius", "number"),
    ("particles.conductivity", DELETE, "particles.conductivity", "required"),
    ("particles.density", [1000.0, float("nan")], "particles.density", "finite"),
    ("particles.heat_capacity", [300.0], "particles.heat_capacity", "2 values"),
    ("particles.count", 0, "particles.count", "an integer in [1, inf)"),
    ("particles.count", True, "particles.count", "integer"),
    ("particles.shape", "sphere", "particles.shape", "allowed in particles: count, radius"),
    ("grid.nodes", 2, "grid.nodes", "grid.nodes = 2 is outside the allowed range: an integer "
                                      "in [3, inf)"),
    ("grid.nodes", 10.5, "grid.nodes", "integer"),
    ("grid.nodes", DELETE, "grid.nodes", "required"),
    ("grid.scheme", "upwind", "grid.scheme",
     "grid.scheme = 'upwind' is not one of the allowed values 'compact4', 'cds', 'fv', 'lumped'"),
    ("integrator.name", "rk4", "integrator.name", "allowed values 'bdf2', 'backward_euler'"),
    ("integrator.time_step", 0.0, "integrator.time_step", "= 0 is outside the allowed range "
                                                         "(0, inf) s"),
    ("integrator.time_step", DELETE, "integrator.time_step", "required"),
    ("initial_temperature", [800.0, float("nan")], "initial_temperature", "finite"),
    ("initial_temperature", [[800.0] * 2] * 11, "initial_temperature", "12 x 2"),
    ("initial_temperature", -5.0, "initial_temperature", "= -5 is outside the allowed range "
                                                        "(0, inf)"),
    ("surface.heat_transfer_coefficient", -1.0, "surface.heat_transfer_coefficient",
     "= -1 is outside the allowed range [0, inf)"),
    ("surface.heat_transfer_coefficient", DELETE, "surface.heat_transfer_coefficient",
     "required"),
    ("surface.fluid_temperature", 0.0, "surface.fluid_temperature", "(0, inf)"),
    ("surface.fluid_temperature", [300.0, float("inf")], "surface.fluid_temperature", "finite"),
    ("surface.heat_rate", [1.0, 2.0, 3.0], "surface.heat_rate", "2 values"),
    ("surface.boundary", "dirichlet", "surface.boundary", "allowed values 'convective', 'neumann'"),
    ("surface.boundary", "robin", "surface.boundary", "allowed values 'convective', 'neumann'"),
    ("surface.bc", 1, "surface.bc", "allowed in surface"),
    ("end_time", -1.0, "end_time", "end_time = -1 is outside the allowed range (0, inf) s"),
    ("end_time", "10", "end_time", "end_time = '10' is not a number (a string)"),
    ("particles.conductivity", "1.0", "particles.conductivity", "= '1.0' is not a number"),
    ("particles.density", [1000.0, True], "particles.density", "True is not a number"),
    ("end_time", DELETE, "end_time", "required"),
    ("output_times", [0.0], "output_times", "(0, end_time"),
    ("output_times", [1.0, 3.0], "output_times", "(0, end_time"),
    ("output_times", [2.0, 1.0], "output_times", "increasing"),
    ("output_times", [], "output_times", "non-empty"),
    ("colour", "red", "colour", "allowed in the top level"),
    ("particles", DELETE, "particles", "required"),
]


@pytest.mark.parametrize("path, value, field, words", BAD,
                         ids=[f"{p}={v!r}"[:40] for p, v, _, _ in BAD])
def test_bad_input_names_the_field_and_the_allowed_values(path, value, field, words):
    with pytest.raises(InputError) as caught:
        Case.from_dict(mutated(path, value))
    assert caught.value.field == field
    assert words in str(caught.value)
    assert isinstance(caught.value, ValueError)


def test_neumann_rejects_convective_data_and_needs_a_heat_rate():
    data = mutated("surface.boundary", "neumann")
    with pytest.raises(InputError, match="not used with boundary = 'neumann'") as caught:
        Case.from_dict(data)
    assert caught.value.field == "surface.heat_transfer_coefficient"
    data["surface"] = {"boundary": "neumann"}
    with pytest.raises(InputError, match="required for boundary = 'neumann'"):
        Case.from_dict(data)


def test_lumped_scheme_rejects_a_radial_profile():
    data = mutated("grid.scheme", "lumped")
    data["initial_temperature"] = [[800.0, 700.0]] * 12
    with pytest.raises(InputError, match="lumped model takes one value") as caught:
        Case.from_dict(data)
    assert caught.value.field == "initial_temperature"


def test_example_file_round_trips_through_toml_and_json(tmp_path):
    case = Case.load(EXAMPLE)
    assert case.count == 1 and case.nodes == 25 and case.integrator == "bdf2"
    assert case.output_times.tolist() == [2.0, 5.0, 8.0, 10.0]
    again = Case.from_dict(case.to_dict())
    assert again.to_dict() == case.to_dict()
    path = tmp_path / "case.json"
    path.write_text(json.dumps(case.to_dict()))
    assert Case.load(path).to_dict() == case.to_dict()


def test_case_is_frozen_and_its_arrays_read_only():
    case = Case.from_dict(BASE)
    with pytest.raises(Exception):
        case.nodes = 5
    with pytest.raises(ValueError):
        case.radius[0] = 1.0
    assert case.replace(integrator="exponential").integrator == "exponential"
    with pytest.raises(InputError, match="grid.nodes"):
        case.replace(nodes=1)


@pytest.mark.parametrize("text, suffix, words", [
    ("[particles\ncount = 1", ".toml", "not valid TOML"),
    ('{"end_time": NaN}', ".json", "NaN is not allowed"),
    ("count: 1", ".yaml", "allowed: .toml, .json"),
])
def test_unreadable_case_files(tmp_path, text, suffix, words):
    path = tmp_path / f"case{suffix}"
    path.write_text(text)
    with pytest.raises(InputError, match=words) as caught:
        Case.load(path)
    assert caught.value.field == "case"


def test_simulate_matches_crank_and_closes_the_heat_balance():
    """Surface temperature at the output times vs Crank's series, absolute error in K."""
    result = simulate(Case.load(EXAMPLE))
    surface = result.profiles[:, -1, 0]
    expected = [crank_surface(t) for t in (2.0, 5.0, 8.0, 10.0)]
    assert abs(expected[0] - 614.053) < 5e-4
    np.testing.assert_allclose(surface, expected, atol=1e-3)
    np.testing.assert_allclose(result.stored_heat_change, result.boundary_heat, rtol=1e-12)
    # the series starts at 0, contains the output times and agrees with the profiles
    assert result.series_time[0] == 0.0
    for index, time in enumerate(result.output_times):
        row = int(np.flatnonzero(result.series_time == time)[0])
        assert result.surface_temperature[row, 0] == pytest.approx(surface[index], abs=1e-9)
    assert np.all(np.diff(result.series_time) > 0)


def test_neumann_heat_rate_heats_the_mean_temperature_by_q_t_over_m_c():
    data = copy.deepcopy(BASE)
    data["surface"] = {"boundary": "neumann", "heat_rate": [0.5, -0.2]}
    result = simulate(Case.from_dict(data))
    radius = np.array([5e-3, 4e-3])
    heat_capacity = 1000.0 * 300.0 * 4.0 / 3.0 * math.pi * radius**3
    expected = 800.0 + np.array([0.5, -0.2]) * 2.0 / heat_capacity
    np.testing.assert_allclose(result.mean_temperature[-1], expected, rtol=1e-10)


def test_progress_reports_every_tenth_of_the_end_time():
    reports = []
    simulate(Case.from_dict(BASE), progress=lambda t, end, wall: reports.append(t))
    np.testing.assert_allclose(reports, np.linspace(0.2, 2.0, 10))


def test_series_is_thinned_for_long_runs():
    data = mutated("integrator.time_step", 2.0 / 5000)
    result = simulate(Case.from_dict(data))
    assert result.steps == 5000
    assert len(result.series_time) <= 1000 + 3
    assert set(result.output_times) <= set(result.series_time)
