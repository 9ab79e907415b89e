"""ParScale's coupling mode for any LIGGGHTS script (coupling.deck, coupling.pascal_case), with the
real LIGGGHTS on the project's example scenes in reduced size (40 spheres)."""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from coupling import pascal_case as pc
from coupling.deck import CoupledDeck, ParticleSettings, run_case
from coupling.fluid_exchange import ConstantExchange
from pyutils.analytical import sphere_cooling_theta
from tests.coupling.coupling_helpers import needs_liggghts

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "liggghts" / "examples"
SMALL = {"nParticles": 40, "settleSteps": 15000, "dumpEvery": 100000}
#: pascal/ of poured_bed_gas_cooling: lambda, rho, c_p, alpha, T0, T_f
RADIUS, CONDUCTIVITY, DENSITY, CAPACITY, ALPHA, T0, TF = 3e-3, 1.0, 1000.0, 10.0, 100.0, 400.0, 300.0


def _copy(name: str, tmp_path: Path) -> Path:
    target = tmp_path / name
    shutil.copytree(EXAMPLES / name, target)
    return target


def _heat_json(folder: Path, ids, temperature: float, boundary: float, nodes: int = 10):
    rows = {str(i): [temperature] * nodes + [boundary] for i in ids}
    (folder / "pascal" / "0" / "heat.json").write_text(json.dumps({"name": "heat",
                                                                   "data": rows}))


def _crank_error(output: Path) -> tuple[float, int, int]:
    """Mean relative error of theta = T - T_f against Crank's series, over every node of every
    particle at every output time, the number of output times and of particles."""
    diffusivity = CONDUCTIVITY / (DENSITY * CAPACITY)
    biot = ALPHA * 2 * RADIUS / CONDUCTIVITY
    errors, times, count = [], 0, 0
    for folder in sorted(p for p in output.iterdir() if p.is_dir() and p.name[0].isdigit()):
        time = float(folder.name)
        if time == 0 or not (folder / "heat.json").is_file():
            continue
        data = json.loads((folder / "heat.json").read_text())["data"]
        profiles = np.array([values[:10] for values in data.values()])
        exact = TF + (T0 - TF) * sphere_cooling_theta(np.linspace(0, 1, 10),
                                                      diffusivity * time / RADIUS**2, biot)
        errors.append(np.abs(profiles - exact) / np.abs(exact - TF))
        times, count = times + 1, len(data)
    return float(np.mean(errors)), times, count


@needs_liggghts
def test_parscale_case_follows_crank_series(tmp_path):
    """Conduction off, constant alpha and T_f: every sphere of the poured bed follows the
    single-sphere series (Crank Eq. 6.40) within 1e-5 (mean relative error of T - T_f, 10
    nodes, over the output times up to Fo = 0.89); heatAv/TempMin reach LIGGGHTS' dump."""
    case = _copy("poured_bed_gas_cooling", tmp_path)
    _heat_json(case, range(1, 41), T0, TF)
    summary = run_case(case, variables=dict(SMALL, coolSteps=8000, dumpEvery=23000))
    error, times, count = _crank_error(case / "pascal")
    assert (times, count) == (4, 40)
    # the coupling's default, backward Euler (first order at dt = 1e-5 s): measured 2.2e-5;
    # the spatial error alone (Crank-Nicolson, below) 1e-5
    assert error <= 3e-5, error
    assert summary["exchanges"] == 8000 and summary["steps"] == 8000
    assert abs(summary["ledger"]["relative_residual"]) <= 1e-12
    assert summary["ledger"]["from_liggghts"] == 0.0  # LIGGGHTS thermalConductivity 0: none
    assert summary["ids_never_seen"] == []
    # the pushed per-atom properties as the script's own dump sees them: heatAv is the
    # profile's mean, TempMin its centre, Temp its surface (last exchange = last step)
    last = json.loads((case / "pascal" / "0.080000" / "heat.json").read_text())["data"]
    mean = json.loads((case / "pascal" / "0.080000" / "heatAv.json").read_text())["data"]
    assert (case / "pascal" / "0.080000" / "particles.vtu").is_file()
    rows = {}
    dump = (case / "post").glob("bed_23000.dump")
    for line in next(dump).read_text().splitlines()[9:]:
        fields = line.split()
        rows[fields[0]] = [float(v) for v in fields[5:8]]
    for ident, (temp, heat_av, temp_min) in rows.items():
        assert temp == pytest.approx(last[ident][9], abs=1e-3)  # dump: 6 digits
        assert heat_av == pytest.approx(mean[ident][0], abs=1e-3)
        assert temp_min == pytest.approx(last[ident][0], abs=1e-3)
    assert temp < temp_min  # cooling: the surface is colder than the centre


@needs_liggghts
def test_crank_nicolson_leaves_the_spatial_error_of_the_crank_series(tmp_path):
    """The same case with ``--integrator crank_nicolson`` (second order in time): 1e-5, the
    10-node spatial error alone (its bound was 1e-5 while it was the default), about half of
    backward Euler's."""
    case = _copy("poured_bed_gas_cooling", tmp_path)
    _heat_json(case, range(1, 41), T0, TF)
    run_case(case, variables=dict(SMALL, coolSteps=8000, dumpEvery=23000),
             particles={"integrator": "crank_nicolson"})
    error, _, _ = _crank_error(case / "pascal")
    assert error <= 1.2e-5, error


@needs_liggghts
def test_hot_wall_ledger_against_liggghts_own_heat_flux(tmp_path):
    """Contact conduction on, a hot floor: stored heat = heat from the gas + heat through the
    floor to 1e-9; the heat through LIGGGHTS equals LIGGGHTS' own sum of heatFlux over every
    coupled step (printed by the script, a measurement independent of the coupling's Temp
    accumulator) to 1e-6 (the print's 10 digits)."""
    case = _copy("hot_wall_bed", tmp_path)
    _heat_json(case, range(1, 41), 300.0, 300.0)
    script = case / "in.liggghts"
    text = script.read_text().replace(
        "run           ${heatSteps}",
        "compute hf all reduce sum f_heatFlux\nvariable hf equal c_hf\n"
        "fix hfprint all print 1 \"${hf}\" file heat_flux.txt screen no\n"
        "run           ${heatSteps}")
    script.write_text(text)
    summary = run_case(case, variables=dict(SMALL, heatSteps=3000))
    ledger = summary["ledger"]
    assert abs(ledger["relative_residual"]) <= 1e-9
    assert ledger["from_liggghts"] > 10 * abs(ledger["from_fluid"]) > 0  # the floor heats
    rates = np.loadtxt(case / "heat_flux.txt", comments="#")
    assert rates.size in (3000, 3001)  # (fix print may print at the run's set-up too)
    assert rates[-3000:].sum() * 1e-5 == pytest.approx(ledger["from_liggghts"], rel=1e-6)


@needs_liggghts
def test_atoms_that_come_and_go_keep_the_ledger(tmp_path):
    """Half the bed deleted between two runs, then new spheres inserted: deleted atoms leave
    with their stored heat, inserted ones not in 0/heat.json start uniform at LIGGGHTS' Temp
    (heat/gran's 400 K), the ledger closes to 1e-9."""
    case = _copy("poured_bed_gas_cooling", tmp_path)
    _heat_json(case, range(1, 41), 350.0, TF)  # listed atoms start at 350 K, not 400 K
    script = case / "in.liggghts"
    text = script.read_text() + (
        "region        half block 0.0 0.03 0.0 0.06 0.0 0.12 units box\n"
        "delete_atoms  region half compress no\n"
        "region        top block 0.004 0.056 0.004 0.056 0.06 0.116 units box\n"
        "fix           more all insert/pack seed 49979687 distributiontemplate spheres "
        "insert_every once overlapcheck yes all_in yes particles_in_region 15 region top\n"
        "run           2000\n")
    script.write_text(text)
    summary = run_case(case, variables=dict(SMALL, coolSteps=2000), vtk=False)
    ledger = summary["ledger"]
    assert summary["removed"] > 5 and summary["inserted"] >= 10  # insert/pack: up to 15
    assert abs(ledger["relative_residual"]) <= 1e-9
    volume = 4 / 3 * np.pi * RADIUS**3
    assert ledger["inserted"] == pytest.approx(summary["inserted"] * DENSITY * CAPACITY * volume
                                               * 400.0, rel=1e-12)
    assert summary["atoms_final"] == 40 - summary["removed"] + summary["inserted"]


@needs_liggghts
def test_python_api_on_a_plain_deck(tmp_path):
    """CoupledDeck on a script without couple/pascal and without pascal/: the coupling fix goes
    before the first run, alpha and T_f from ConstantExchange, profiles by the Crank series."""
    case = _copy("poured_bed_gas_cooling", tmp_path)
    shutil.rmtree(case / "pascal")
    script = case / "in.liggghts"
    lines = [line for line in script.read_text().splitlines() if "couple/pascal" not in line]
    script.write_text("\n".join(lines) + "\n")
    deck = CoupledDeck(script, ParticleSettings(nodes=10, conductivity=CONDUCTIVITY,
                                                density=DENSITY, heat_capacity=CAPACITY),
                       ConstantExchange(ALPHA, TF), output=tmp_path / "out", output_step=0.02,
                       variables=dict(SMALL, coolSteps=4000), vtk=False,
                       couple_before_run=-1)
    try:
        summary = deck.run()
    finally:
        deck.close()
    error, times, count = _crank_error(tmp_path / "out")  # LIGGGHTS' Temp: 400 K
    # backward Euler, the default (measured 1.4e-5; Crank-Nicolson held 1e-5)
    assert (times, count) == (2, 40) and error <= 2e-5, error
    assert summary["exchanges"] == 4000


@needs_liggghts
def test_a_two_way_fluid_model_is_told_what_it_received(tmp_path):
    """A fluid model with ``exchanged`` (two-way coupling, coupling.fluid_exchange) gets, every
    exchange, the heat each particle gave it: in all, minus the particles' heat from the
    fluid (before, CoupledDeck never called it and a two-way model was one-way here)."""
    class TwoWay(ConstantExchange):
        received, calls = 0.0, 0

        def exchanged(self, particles, heat, interval):
            assert heat.shape == particles.surface_temperature.shape and interval > 0
            self.received += float(heat.sum())
            self.calls += 1

    case = _copy("poured_bed_gas_cooling", tmp_path)
    shutil.rmtree(case / "pascal")
    script = case / "in.liggghts"
    lines = [line for line in script.read_text().splitlines() if "couple/pascal" not in line]
    script.write_text("\n".join(lines) + "\n")
    fluid = TwoWay(ALPHA, TF)
    deck = CoupledDeck(script, ParticleSettings(nodes=10, conductivity=CONDUCTIVITY,
                                                density=DENSITY, heat_capacity=CAPACITY),
                       fluid, output=tmp_path / "out", output_step=0.02,
                       variables=dict(SMALL, coolSteps=400), vtk=False, couple_before_run=-1)
    try:
        summary = deck.run()
        ledger = deck.ledger()
    finally:
        deck.close()
    assert fluid.calls == summary["exchanges"] == 400
    assert ledger["from_fluid"] < 0  # hot particles, cooler gas
    assert fluid.received == pytest.approx(-ledger["from_fluid"], rel=1e-12)


@needs_liggghts
def test_a_two_way_fluid_through_the_command(tmp_path):
    """``python -m coupling run CASE --fluid column.toml``: the 1-D fluid column over the
    script's box (coupling.fluid.BoxColumn) warms with what the particles give it, through the
    loop's one call of ``exchanged``: what the column booked from the particles is what the
    particles lost to the fluid, and its own ledger closes. A one-way model would leave the
    column's change at 0. A key the column does not take is refused before anything runs."""
    case = _copy("poured_bed_gas_cooling", tmp_path)
    fluid = tmp_path / "column fluid.toml"
    fluid.write_text('[fluid]\nmodel = "column"\ncells = 3\ndensity = 1.2\n'
                     'heat_capacity = 1000.0\nconductivity = 0.026\nviscosity = 1.8e-5\n'
                     'initial_temperature = 300.0\n')
    variables = [item for name, value in dict(SMALL, coolSteps=400).items()
                 for item in ("--var", name, value)]
    code, error = _cli(case, "--fluid", fluid, *variables, "--no-vtk")
    assert code == 0, error
    summary = json.loads((case / "pascal" / "coupling_summary.json").read_text())
    ledger, column = summary["ledger"], summary["fluid_ledger"]
    assert summary["fluid"].startswith("BoxColumn(") and summary["exchanges"] == 400
    assert ledger["from_fluid"] < 0 < column["change"]  # hot spheres warm the gas
    assert column["particles"] == pytest.approx(-ledger["from_fluid"], rel=1e-9)
    assert abs(column["residual"]) <= 1e-9 * column["change"]
    assert abs(ledger["relative_residual"]) <= 1e-9
    fluid.write_text('[fluid]\nmodel = "column"\ncolour = 3\n')
    code, error = _cli(case, "--fluid", fluid, "--force")
    assert code == 2 and "colour" in error and "allowed: cells" in error, error


# ---------------------------------------------------------------------- bad cases
def _cli(*arguments):
    done = subprocess.run([sys.executable, "-m", "coupling", "run", *map(str, arguments)],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    return done.returncode, done.stderr


def test_no_pascal_folder_is_refused(tmp_path):
    case = _copy("poured_bed_gas_cooling", tmp_path)
    shutil.rmtree(case / "pascal")
    code, error = _cli(case)
    assert code == 2 and "no pascal/ folder" in error and "Traceback" not in error


def test_unsupported_property_and_bad_options_name_the_line(tmp_path):
    case = _copy("poured_bed_gas_cooling", tmp_path)
    script = case / "in.liggghts"
    original = script.read_text()
    script.write_text(original.replace(
        "fix           TempMin", "fix           heatChemMax all property/atom heatChemMax "
                                 "scalar no yes no 0.\nfix           TempMin"))
    with pytest.raises(pc.CaseError, match=r"in.liggghts:\d+:heatChemMax.*supported: heatAv"):
        pc.read_script(script)
    script.write_text(original.replace("couple_every 1", "couple_every ${n}"))
    with pytest.raises(pc.CaseError, match="couple_every.*not a variable"):
        pc.read_script(script)
    script.write_text(original.replace("fix           heat all heat/gran initial_temperature 400.",
                                       ""))
    with pytest.raises(pc.CaseError, match="needs LIGGGHTS' particle temperature"):
        pc.read_script(script)
    pascal = case / "pascal" / "in.pascal"
    pascal.write_text(pascal.read_text() + "control run 1.0\n")
    with pytest.raises(pc.CaseError, match="in.pascal:15:control.run"):
        pc.read_pascal(case)


@needs_liggghts
def test_liggghts_error_in_script_is_named(tmp_path):
    case = _copy("poured_bed_gas_cooling", tmp_path)
    script = case / "in.liggghts"
    script.write_text(script.read_text().replace("fix           integrate all nve/sphere",
                                                 "fix           integrate all nve/spheer"))
    code, error = _cli(case)
    assert code == 2 and "in.liggghts: ERROR" in error and "nve/spheer" in error, error
    assert not (case / "pascal" / "coupling_summary.json").exists()


@needs_liggghts
def test_too_few_particles_in_pascal(tmp_path):
    """number_particles below the atoms LIGGGHTS has: refused, naming in.pascal's line; the
    particle count itself (as in ParScale's tutorial) and one more are accepted."""
    case = _copy("poured_bed_gas_cooling", tmp_path)
    pascal = case / "pascal" / "in.pascal"
    pascal.write_text(pascal.read_text().replace("number_particles 401", "number_particles 30"))
    code, error = _cli(case, "--var", "nParticles", 40, "--var", "settleSteps", 10,
                       "--var", "coolSteps", 10, "--no-vtk")
    assert code == 2, error
    assert "in.pascal:3:particle_data.number_particles" in error and "40 atoms" in error
    assert not (case / "pascal" / "coupling_summary.json").exists()
    settings = pc.read_pascal(case)
    for accepted in (40, 41):
        settings.number_particles = accepted
        pc.check_atom_count(settings, 40, 0)


@needs_liggghts
def test_run_example_returns_the_stage_numbers(tmp_path):
    """The stage function on the poured bed, reduced: lumped particles (one temperature, the
    same loop) cool faster at Bi = 0.6 than the 1-D profiles (the surface is colder than the
    mean, so the 1-D gas exchange is smaller), and recommend asks for a radial model."""
    from coupling.deck_examples import run_example
    result = run_example("poured_bed_gas_cooling", tmp_path, uncoupled=True)
    assert result["biot"] == pytest.approx(0.6)
    assert result["recommend"]["model"] == "1-D"
    assert 0.01 < result["lumped_relative_heat_difference"] < 0.2
    assert result["lumped_mean_temperature"] < result["mean_temperature"]
    assert result["surface_temperature"] < result["mean_temperature"] < \
        result["centre_temperature"]
    assert abs(result["summary"]["ledger"]["relative_residual"]) <= 1e-9
    assert result["seconds_per_step_alone"] > 0 and result["coupled_over_alone"] > 1
