"""ParScale-PUBLIC case folders: reading in.file / settings / 0, phase-fraction weighting,
the mapping onto Case, bad input, and writing in ParScale's layout."""
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import parscale
from parscale import parscale_public
from parscale.case import simulate
from parscale.errors import InputError

EXAMPLE = Path(parscale.__file__).parent / "examples" / "parscale_public_sphere"
NODES = 25


@pytest.fixture
def folder(tmp_path):
    target = tmp_path / "case"
    shutil.copytree(EXAMPLE, target)
    return target


def edit_in_file(folder, old, new):
    path = folder / "in.file"
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new))


def write_data(folder, name, data):
    (folder / "0" / f"{name}.json").write_text(json.dumps({"name": name, "data": data}))


def write_model(folder, name, value, model="const"):
    (folder / "settings" / f"model_{name}.json").write_text(
        json.dumps({"properties": {"model": model, "const_value": value}}))


def append(folder, text):
    with (folder / "in.file").open("a") as stream:
        stream.write(text)


def declare(folder, *names):
    append(folder, "".join(f"model propertiesThermo {name}  # added by the test\n"
                           for name in names))


def test_example_maps_onto_the_table_6_case():
    loaded = parscale_public.load(EXAMPLE)
    case = loaded.case
    assert (case.count, case.nodes, case.boundary) == (1, NODES, "convective")
    assert case.radius.tolist() == [5e-3]
    assert (case.conductivity[0], case.density[0], case.heat_capacity[0]) == (1.0, 1000.0, 300.0)
    assert case.heat_transfer_coefficient[0] == 100.0 and case.fluid_temperature[0] == 300.0
    assert case.initial_temperature.shape == (NODES, 1)
    assert np.all(case.initial_temperature == 800.0)
    assert case.output_times.tolist() == [float(k) for k in range(1, 11)]
    assert case.end_time == 10.0 and case.time_step == 0.01
    # constant surface data and one particle: the exponential integrator, exact in time
    assert case.integrator == "exponential" and case.scheme == "compact4"
    assert loaded.particle_ids == ("1",) and loaded.write_volume_average
    assert parscale_public.load(EXAMPLE, integrator="bdf2", scheme="cds").case.scheme == "cds"


def test_property_models_after_the_model_eqn_line_are_noted(folder):
    """ParScale binds only the property models listed before the modelEqn line (it segfaults in
    its first step otherwise, seen in benchmarks/parscale_race.py): the example lists them
    first, and a folder that lists one later runs here with a note naming it."""
    assert not [note for note in parscale_public.load(EXAMPLE).notes if "modelEqn" in note]
    text = (folder / "in.file").read_text()
    line = "model propertiesThermo heatTransferCoeff\n"
    (folder / "in.file").write_text(text.replace(line, "") + line)
    notes = [note for note in parscale_public.load(folder).notes if "modelEqn" in note]
    assert len(notes) == 1 and "heatTransferCoeff" in notes[0] and "before it" in notes[0]
    assert parscale_public.load(folder).case.heat_transfer_coefficient[0] == 100.0


def test_gas_fraction_half_weights_lambda_rho_and_cp(folder):
    """Gas fraction 0.5 everywhere: each property is the fraction-weighted sum (ParScale)."""
    write_data(folder, "gasPhaseFraction", {"1": [0.5] * NODES + [0.0]})  # N + 1, like heat.json
    for name, value in (("ThermalConductivity_gas", 0.03), ("Density_gas", 1.2),
                        ("Capacity_gas", 1000.0)):
        write_model(folder, f"heat{name}", value)
        declare(folder, f"heat{name}")
    case = parscale_public.load(folder).case
    assert case.conductivity[0] == pytest.approx(0.5 * 1.0 + 0.5 * 0.03)  # 0.515 W/m/K
    assert case.density[0] == pytest.approx(0.5 * 1000.0 + 0.5 * 1.2)  # 500.6 kg/m^3
    assert case.heat_capacity[0] == pytest.approx(0.5 * 300.0 + 0.5 * 1000.0)  # 650 J/kg/K


def test_gas_and_liquid_fractions_and_node_varying_fractions(folder):
    gas = np.linspace(0.0, 0.4, NODES)  # N values (no boundary value) are accepted too
    write_data(folder, "gasPhaseFraction", {"1": gas.tolist()})
    write_data(folder, "liquidPhaseFraction", {"1": [0.25] * NODES + [0.0]})
    properties = {"gas": (0.03, 1.2, 1000.0), "liquid": (0.6, 998.0, 4180.0)}
    for phase, (conductivity, density, capacity) in properties.items():
        for stem, value in (("ThermalConductivity", conductivity), ("Density", density),
                            ("Capacity", capacity)):
            write_model(folder, f"heat{stem}_{phase}", value)
            declare(folder, f"heat{stem}_{phase}")
    loaded = parscale_public.load(folder)
    # ParScale's shell volumes: [i - 1/2, i + 1/2] (in dx) clipped to [0, N - 1]
    shells = np.array([min(i + 0.5, NODES - 1) ** 3 - max(i - 0.5, 0) ** 3
                       for i in range(NODES)])
    assert shells.sum() == pytest.approx((NODES - 1) ** 3)
    phi_gas = float(gas @ shells / shells.sum())
    phi_liquid, phi_solid = 0.25, 1.0 - phi_gas - 0.25
    assert loaded.phase_fractions["gas"][0] == pytest.approx(phi_gas)
    expected = [phi_solid * s + phi_gas * g + phi_liquid * l
                for s, g, l in zip((1.0, 1000.0, 300.0), properties["gas"], properties["liquid"])]
    case = loaded.case
    np.testing.assert_allclose([case.conductivity[0], case.density[0], case.heat_capacity[0]],
                               expected, rtol=1e-13)


def test_gas_fraction_without_gas_properties_is_a_missing_property(folder):
    write_data(folder, "gasPhaseFraction", {"1": [0.5] * NODES + [0.0]})
    with pytest.raises(InputError, match="heatThermalConductivity_gas is required"):
        parscale_public.load(folder)


def _replace_heat(folder, values):
    write_data(folder, "heat", {"1": values})


def _set_radius(folder, value):
    write_data(folder, "radius", {"1": [value]})


def _const(folder, name, text):
    (folder / "settings" / f"model_{name}.json").write_text(text)


#: (how to break the example, field fragment named in the error, message fragment)
BAD = {
    "nodes below 3": (lambda f: edit_in_file(f, "nGridPoints 25", "nGridPoints 2"),
                      "nGridPoints", ">= 3"),
    "zero radius": (lambda f: _set_radius(f, 0.0), "0/radius.json:data.1", "> 0"),
    "negative radius": (lambda f: _set_radius(f, -5e-3), "0/radius.json:data.1", "> 0"),
    "heat.json too short": (lambda f: _replace_heat(f, [800.0] * NODES),
                            "0/heat.json:data.1", "26 values"),
    "NaN temperature": (lambda f: (f / "0" / "heat.json").write_text(
        '{"name": "heat", "data": {"1": [NaN' + ", 800" * 24 + ', 300]}}'),
        "0/heat.json", "NaN is not allowed"),
    "unknown BC1 code": (lambda f: edit_in_file(f, "BC1 2", "BC1 7"),
                         "modelEqn.BC1", "0 (Neumann (fixed heat rate)), 1 (Dirichlet"),
    "unknown BC0 code": (lambda f: edit_in_file(f, "BC0 1", "BC0 x"), "modelEqn.BC0",
                         "unknown boundary condition code"),
    "Dirichlet surface": (lambda f: edit_in_file(f, "BC1 2", "BC1 1"), "modelEqn.BC1",
                          "allowed here: 0 (Neumann, fixed heat rate), 2 (convective)"),
    "missing property file": (lambda f: (f / "settings" / "model_heatCapacity_solid.json")
                              .unlink(), "settings/model_heatCapacity_solid.json", "missing"),
    "undeclared property": (lambda f: edit_in_file(
        f, "model propertiesThermo heatDensity_solid", ""),
        "model propertiesThermo heatDensity_solid", "required (missing)"),
    "NaN property": (lambda f: _const(f, "heatDensity_solid",
                                      '{"properties": {"model": "const", "const_value": NaN}}'),
                     "settings/model_heatDensity_solid.json", "NaN is not allowed"),
    "negative property": (lambda f: write_model(f, "heatThermalConductivity_solid", -1.0),
                          "model_heatThermalConductivity_solid.json:properties.const_value",
                          "> 0"),
    "negative transfer coefficient": (lambda f: write_model(f, "heatTransferCoeff", -1.0),
                                      "model_heatTransferCoeff.json", ">= 0"),
    "unknown property model": (lambda f: write_model(f, "heatCapacity_solid", 1.0, "poly"),
                               "properties.model", "allowed: const"),
    "unknown property key": (lambda f: _const(
        f, "heatCapacity_solid",
        '{"properties": {"model": "const", "const_value": 1, "unit": "J"}}'),
        "properties.unit", "allowed: model, const_value"),
    "unknown command": (lambda f: append(f, "frobnicate 1\n"),
                        "frobnicate", "allowed: particle_mesh"),
    "wrong particle count": (lambda f: edit_in_file(f, "number_particles 1",
                                                    "number_particles 2"),
                             "0/radius.json:data", "number_particles says 2"),
    "active species equation": (lambda f: append(f, "modelEqn 1DSpherical speciesA BC0 0 BC1 2\n"),
                                "modelEqn", "mark species"),
    "chemistry": (lambda f: append(f, "modelchemistry SingleReaction myChem\n"), "modelchemistry",
                  "not supported"),
    "LIGGGHTS coupling": (lambda f: edit_in_file(f, "coupling none", "coupling liggghts"),
                          "coupling", "allowed: 'none'"),
    "missing run": (lambda f: edit_in_file(f, "control run 10", ""), "control run",
                    "required (missing)"),
    "output step past the run": (lambda f: edit_in_file(f, "outputTimeStep 1",
                                                        "outputTimeStep 20"),
                                 "outputTimeStep", "nothing would be written"),
    "NaN time step": (lambda f: edit_in_file(f, "timeStep 0.01", "timeStep nan"),
                      "timeStep", "finite"),
    "unknown modelEqn option": (lambda f: edit_in_file(f, "writeVolAvgProp", "fastMode"),
                                "modelEqn.fastMode", "unknown option"),
    "mismatched phase ids": (lambda f: write_data(f, "gasPhaseFraction", {"2": [0.1] * NODES}),
                             "0/gasPhaseFraction.json:data", "particle ids differ"),
    "phase fraction above one": (lambda f: write_data(f, "gasPhaseFraction",
                                                      {"1": [1.5] * NODES}),
                                 "0/gasPhaseFraction.json:data.1", "[0, 1]"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_parscale_input_names_the_file_and_field(folder, name):
    breaker, field, words = BAD[name]
    breaker(folder)
    with pytest.raises(InputError) as caught:
        parscale_public.load(folder)
    assert field in caught.value.field, caught.value.field
    assert words in str(caught.value)
    assert "np." not in str(caught.value)  # plain numbers, not np.float64(...)


def test_comments_and_inactive_equations(folder):
    # '#inactive' after a comment sign is a comment: the heat equation stays active
    edit_in_file(folder, "writeVolAvgProp", "writeVolAvgProp #inactive")
    append(folder, "\n   # a comment line\n"
                   "modelEqn 1DSpherical speciesA solid BC0 0 BC1 2 inactive # ignored\n"
                   "modelEqn 1DCartesian heatOther BC0 0 BC1 9 inactive\n")
    assert parscale_public.load(folder).case.boundary == "convective"
    edit_in_file(folder, "writeVolAvgProp #inactive", "writeVolAvgProp inactive")
    with pytest.raises(InputError, match="no active 'modelEqn 1DSpherical heat"):
        parscale_public.load(folder)


def test_neumann_surface_takes_the_last_value_as_heat_rate_in_watts(folder):
    """BC1 0: the last heat.json value is the heat rate into the particle [W]; the volume-
    averaged temperature rises by Q t / (m c_p)."""
    edit_in_file(folder, "BC1 2", "BC1 0")
    _replace_heat(folder, [800.0] * NODES + [0.25])
    loaded = parscale_public.load(folder)
    case = loaded.case
    assert case.boundary == "neumann" and case.heat_rate[0] == 0.25
    result = simulate(case)
    heat_capacity = 1000.0 * 300.0 * 4.0 / 3.0 * math.pi * 5e-3**3
    assert result.mean_temperature[-1, 0] == pytest.approx(800.0 + 0.25 * 10.0 / heat_capacity,
                                                           rel=1e-12)


def test_output_times_and_folder_names():
    assert parscale_public.output_times(0.1, 0.35) == [0.1, 0.2, 0.3]
    assert parscale_public.output_times(0.02, 0.0501) == [0.02, 0.04]
    assert parscale_public.output_times(1.0, 3.0) == [1.0, 2.0, 3.0]
    # ParScale's sprintf("%.6f") at the exact times (its own drift to 3.010000 is not copied)
    assert parscale_public.time_folder_name(3 * 0.1) == "0.300000"
    assert parscale_public.time_folder_name(2.0) == "2.000000"
    assert parscale_public.time_folder_name(1e-5) == "0.000010"
    assert parscale_public.time_value(2.0) == "2" and parscale_public.time_value(0.3) == "0.3"


def test_output_steps_that_parscale_names_could_not_tell_apart_are_refused(folder):
    edit_in_file(folder, "control outputTimeStep 1", "control outputTimeStep 4e-7")
    edit_in_file(folder, "control run 10", "control run 2e-6")
    with pytest.raises(InputError, match="outputTimeStep"):
        parscale_public.load(folder)


def test_two_particles_written_back_in_the_input_shape(folder, tmp_path):
    edit_in_file(folder, "number_particles 1", "number_particles 2")
    write_data(folder, "radius", {"0": [5e-3], "7": [2e-3]})
    heat_in = {"0": [800.0] * NODES + [300.0], "7": [600.0] * NODES + [350.0]}
    write_data(folder, "heat", heat_in)
    edit_in_file(folder, "control run 10", "control run 2")
    loaded, result, written = parscale_public.run(folder, tmp_path / "out")
    assert loaded.particle_ids == ("0", "7")
    folders = sorted(p.name for p in (tmp_path / "out").iterdir() if p.is_dir())
    assert folders == ["1.000000", "2.000000"]
    for name in folders:
        document = json.loads((tmp_path / "out" / name / "heat.json").read_text())
        assert document["name"] == "heat"
        assert set(document["data"]) == set(heat_in)
        for key, values in heat_in.items():
            assert len(document["data"][key]) == len(values)
            assert document["data"][key][-1] == values[-1]  # the boundary value, unchanged
        average = json.loads((tmp_path / "out" / name / "heatAv.json").read_text())
        assert set(average["data"]) == set(heat_in)
    out = json.loads((tmp_path / "out" / "2.000000" / "heat.json").read_text())["data"]
    assert out["7"][NODES - 1] > 350.0 and out["7"][NODES - 1] < 600.0
    assert (folder / "0" / "heat.json").read_text() == json.dumps({"name": "heat",
                                                                  "data": heat_in})


def test_lumped_scheme_takes_the_volume_average_and_writes_uniform_profiles(folder, tmp_path):
    _replace_heat(folder, [900.0] + [800.0] * (NODES - 1) + [300.0])
    loaded = parscale_public.load(folder, scheme="lumped")
    shells = np.array([min(i + 0.5, NODES - 1) ** 3 - max(i - 0.5, 0) ** 3
                       for i in range(NODES)])
    expected = 800.0 + 100.0 * shells[0] / shells.sum()
    assert loaded.case.initial_temperature.tolist() == [pytest.approx(expected)]
    parscale_public.write_results(loaded, simulate(loaded.case), tmp_path / "out")
    values = json.loads((tmp_path / "out" / "2.000000" / "heat.json").read_text())["data"]["1"]
    assert len(values) == NODES + 1 and len(set(values[:NODES])) == 1 and values[-1] == 300.0


def test_stepping_output_to_output_equals_stepping_every_time_step(folder):
    """The exponential integrator is exact in time for constant surface data: one step per
    output interval gives the profiles of 1000 steps of 0.01 s (to round-off), for two groups
    of particles (radius, T_f) and the Table 6 error stays 4.9e-8."""
    edit_in_file(folder, "number_particles 1", "number_particles 3")
    write_data(folder, "radius", {"1": [5e-3], "2": [3e-3], "3": [5e-3]})
    write_data(folder, "heat", {"1": [800.0] * NODES + [300.0], "2": [700.0] * NODES + [350.0],
                                "3": [800.0] * NODES + [300.0]})
    loaded = parscale_public.load(folder)
    assert loaded.case.integrator == "exponential"
    fine = simulate(loaded.case)
    coarse = simulate(loaded.case, step_to_outputs=True)
    assert (fine.steps, coarse.steps) == (1000, 10)
    np.testing.assert_allclose(coarse.profiles, fine.profiles, rtol=1e-11)
    np.testing.assert_allclose(coarse.surface_heat_rate, fine.surface_heat_rate, rtol=1e-8)
    np.testing.assert_allclose(coarse.boundary_heat, fine.boundary_heat, rtol=1e-9)


def test_one_reader_for_stand_alone_and_coupled_command_files(folder):
    """_parse_in_file reads ParScale's command file for both modes (coupling.pascal_case uses
    it for pascal/in.pascal): coupled mode needs 'coupling liggghts', refuses 'control run' and
    does not need 'control run' / 'control timeStep'; errors name the file given."""
    path = folder / "in.file"
    standalone = parscale_public._parse_in_file(path)
    edit_in_file(folder, "coupling none", "coupling liggghts")
    text = path.read_text()
    with pytest.raises(InputError, match=r"in.file:\d+:coupling: 'coupling liggghts' couples"):
        parscale_public._parse_in_file(path)
    with pytest.raises(InputError, match=r"^pascal/in.pascal:\d+:control.run: no 'control run' "
                                         r"in coupled mode"):
        parscale_public._parse_in_file(path, coupling="liggghts", name="pascal/in.pascal")
    path.write_text("\n".join(line for line in text.splitlines()
                              if not line.startswith(("control run", "control timeStep"))))
    coupled = parscale_public._parse_in_file(path, coupling="liggghts", name="pascal/in.pascal")
    for key in ("nodes", "count", "output_step", "equation", "bc1", "models"):
        assert coupled[key] == standalone[key], key
    assert "run" not in coupled and coupled["count_field"].startswith("pascal/in.pascal:")
    edit_in_file(folder, "coupling liggghts", "coupling none")
    with pytest.raises(InputError, match=r"pascal/in.pascal:\d+:coupling: got 'none'; a case "
                                         r"with a LIGGGHTS script needs 'coupling liggghts'"):
        parscale_public._parse_in_file(path, coupling="liggghts", name="pascal/in.pascal")
    with pytest.raises(ValueError, match="coupling = 'json'"):
        parscale_public._parse_in_file(path, coupling="json")


def test_phase_fractions_written_with_every_output_where_a_species_equation_names_the_phase(
        folder, tmp_path):
    """ParScale keeps a gas (liquid) fraction field where a species equation, active or not,
    lives in that phase, and writes it into every time folder (its heatConductionTransientBC
    case: gasPhaseFraction.json and liquidPhaseFraction.json beside heat.json). The files hold
    the fractions as read from 0/ (unchanged: updatePhaseFraction is refused)."""
    edit_in_file(folder, "number_particles 1", "number_particles 2")
    write_data(folder, "radius", {"1": [5e-3], "2": [4e-3]})
    write_data(folder, "heat", {"1": [800.0] * NODES + [300.0], "2": [700.0] * NODES + [300.0]})
    gas = {"1": [0.1] * NODES + [0.0], "2": np.linspace(0.0, 0.2, NODES).tolist() + [0.0]}
    liquid = {"1": [0.0] * NODES, "2": [0.05] * NODES}  # N values: written as read
    write_data(folder, "gasPhaseFraction", gas)
    write_data(folder, "liquidPhaseFraction", liquid)
    for phase, values in (("gas", (0.03, 1.2, 1000.0)), ("liquid", (0.6, 998.0, 4180.0))):
        for stem, value in zip(("ThermalConductivity", "Density", "Capacity"), values):
            write_model(folder, f"heat{stem}_{phase}", value)
            declare(folder, f"heat{stem}_{phase}")
    edit_in_file(folder, "control run 10", "control run 2")
    plain = tmp_path / "plain"
    parscale_public.run(folder, plain)  # no species equation: no fraction files (as ParScale)
    assert not list(plain.glob("*/*PhaseFraction.json"))
    append(folder, "modelEqn 1DSpherical species gas BC0 1 BC1 2 inactive\n"
                   "modelEqn 1DSpherical liquidSpecies liquid BC0 1 BC1 1 inactive\n")
    out = tmp_path / "out"
    parscale_public.run(folder, out)
    for name, expected in (("gasPhaseFraction", gas), ("liquidPhaseFraction", liquid)):
        for time_folder in ("1.000000", "2.000000"):
            document = json.loads((out / time_folder / f"{name}.json").read_text())
            assert document["name"] == name and float(document["time"]) == float(time_folder)
            assert set(document["data"]) == set(expected)
            for key, values in expected.items():  # 15 significant digits, as heat.json
                np.testing.assert_allclose(document["data"][key], values, rtol=1e-14, atol=0)
    heat = json.loads((out / "2.000000" / "heat.json").read_text())["data"]
    assert heat == json.loads((plain / "2.000000" / "heat.json").read_text())["data"]
