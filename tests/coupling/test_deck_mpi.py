"""ParScale's coupling mode (coupling.deck) on 2 MPI ranks gives the 1-rank result, by atom id.

The poured bed (liggghts/examples/poured_bed_gas_cooling) with a different start temperature
and gas temperature for every id, poured downwards through the boundary between the two ranks
(LIGGGHTS splits the tall box in z) while it is coupled: the profiles must follow their ids
across re-sorting and migration. LIGGGHTS' own contact conduction is off (its
thermalConductivity 0), so each sphere follows Crank's series with its own T_0 and T_f whatever
the trajectories do (they differ between 1 and 2 ranks by round-off, amplified by collisions):
1 and 2 ranks must agree to round-off, and a profile, Temp or heatAv that went to the wrong
atom would differ by kelvins (start temperatures differ by 0.25 K per id, gas temperatures by
1 K).
"""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pyutils.analytical import sphere_cooling_theta
from tests.coupling.coupling_helpers import needs_liggghts

pytestmark = [needs_liggghts,
              pytest.mark.skipif(shutil.which("mpirun") is None, reason="no mpirun")]

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "liggghts" / "examples" / "poured_bed_gas_cooling"
COUNT = 300
#: 300 uncoupled steps of the pour, then 1000 coupled ones (every 10th step: 100 exchanges); a
#: DEM step on 2 ranks costs ~50 ms on the loaded 2-core machine (two ranks, two cores, MPI
#: waits), so the steps are few
VARIABLES = {"nParticles": COUNT, "settleSteps": 300, "coolSteps": 1000, "dumpEvery": 1300}
RADIUS, CONDUCTIVITY, DENSITY, CAPACITY, ALPHA = 3e-3, 1.0, 1000.0, 10.0, 100.0


def _start(ident: int) -> float:
    return 350.0 + 0.25 * ident


def _gas(ident: int) -> float:
    return 300.0 + ident % 7


def _case(folder: Path) -> Path:
    shutil.copytree(EXAMPLE, folder)
    script = folder / "in.liggghts"
    text = script.read_text()
    for old, new in (("couple_every 1", "couple_every 10"),
                     # the spheres enter moving down at 1 m/s: many cross z = 0.06 while coupled
                     ("distributiontemplate spheres &",
                      "distributiontemplate spheres vel constant 0. 0. -1. &")):
        assert old in text
        text = text.replace(old, new)
    script.write_text(text)
    rows = {str(i): [_start(i)] * 10 + [_gas(i)] for i in range(1, COUNT + 1)}
    (folder / "pascal" / "0" / "heat.json").write_text(json.dumps({"name": "heat",
                                                                   "data": rows}))
    pascal = folder / "pascal" / "in.pascal"
    pascal.write_text(pascal.read_text().replace("outputTimeStep 0.02", "outputTimeStep 0.005"))
    return folder


def _run(folder: Path, ranks: int) -> dict:
    arguments = [sys.executable, "-m", "coupling", "run", str(folder), "--ranks", str(ranks),
                 "--no-vtk"]
    for name, value in VARIABLES.items():
        arguments += ["--var", name, str(value)]
    done = subprocess.run(arguments, capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    return json.loads((folder / "pascal" / "coupling_summary.json").read_text())


def _table(folder: Path, time: str, name: str) -> dict:
    return {int(k): np.array(v) for k, v in
            json.loads((folder / "pascal" / time / f"{name}.json").read_text())["data"].items()}


def _dump(folder: Path) -> dict:
    """id -> (Temp, heatAv, TempMin) as LIGGGHTS' own dump wrote them at the last step."""
    lines = (folder / "post" / "bed_1300.dump").read_text().splitlines()
    return {int(f[0]): np.array([float(v) for v in f[5:8]]) for f in map(str.split, lines[9:])}


def test_two_ranks_give_the_one_rank_profiles_by_id(tmp_path):
    one = _run(_case(tmp_path / "one"), 1)
    two = _run(_case(tmp_path / "two"), 2)
    assert (one["ranks"], two["ranks"]) == (1, 2)
    print(f"poured bed: {two['rank_changes']} rank changes; wall {one['wall_time_s']:.1f} s "
          f"on 1 rank, {two['wall_time_s']:.1f} s on 2")
    assert two["rank_changes"] >= 10, two["rank_changes"]  # atoms crossed ranks
    assert one["exchanges"] == two["exchanges"] == 100 and two["atoms_final"] == COUNT
    times = ("0.005000", "0.010000")
    biot = ALPHA * RADIUS / CONDUCTIVITY * 2
    worst = {}
    for time in times:
        for name in ("heat", "heatAv", "heatFlux"):
            first, second = _table(tmp_path / "one", time, name), _table(tmp_path / "two",
                                                                         time, name)
            assert first.keys() == second.keys() == set(range(1, COUNT + 1))
            worst[name] = max(worst.get(name, 0.0), max(float(np.max(np.abs(first[i]
                                                                             - second[i])))
                                                        for i in first))
        # and the right answer for every id: its own Crank series (backward Euler, the
        # coupling's default, at 10 DEM steps per exchange: measured 2.5e-4 at 0.005 s, max
        # over nodes and ids; Crank-Nicolson gave 3.4e-5; a profile of the neighbouring id
        # would be off by 2.5e-3 or more)
        exact = sphere_cooling_theta(np.linspace(0, 1, 10), CONDUCTIVITY / (DENSITY * CAPACITY)
                                     * float(time) / RADIUS**2, biot)
        profiles = _table(tmp_path / "two", time, "heat")
        error = max(float(np.max(np.abs((profiles[i][:10] - _gas(i)) / (_start(i) - _gas(i))
                                        - exact))) for i in profiles)
        assert error < 5e-4, (time, error)
        print(f"{time} s: largest |theta - Crank| {error:.2e}")
    print(f"1 vs 2 ranks, max |difference| by id: {worst}")  # measured: 0 K for all three
    assert worst["heat"] < 1e-9 and worst["heatAv"] < 1e-9 and worst["heatFlux"] < 1e-12
    # what LIGGGHTS holds: Temp, heatAv and TempMin of each id sent back to the rank that owns it
    first, second = _dump(tmp_path / "one"), _dump(tmp_path / "two")
    assert first.keys() == second.keys() == set(range(1, COUNT + 1))
    last = _table(tmp_path / "two", "0.010000", "heat")
    mean = _table(tmp_path / "two", "0.010000", "heatAv")
    for i in second:  # the dump writes 6 significant digits (%g): 1e-3 K at 350 K
        assert np.max(np.abs(first[i] - second[i])) < 1e-9
        assert np.allclose(second[i], [last[i][9], mean[i][0], last[i][0]], rtol=0, atol=2e-3)
    for summary in (one, two):
        ledger = summary["ledger"]
        assert abs(ledger["relative_residual"]) < 1e-12
        # no contact heat: Temp written back to the wrong atoms would show up here
        assert abs(ledger["from_liggghts"]) < 1e-12 * abs(ledger["from_fluid"])
    assert two["ledger"]["from_fluid"] == pytest.approx(one["ledger"]["from_fluid"], rel=1e-12)


LATTICE_SCRIPT = """\
atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
read_data spheres.data
neighbor 0.0006 bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype 5.e6
fix m2 all property/global poissonsRatio peratomtype 0.45
fix m3 all property/global coefficientRestitution peratomtypepair 1 0.3
fix m4 all property/global coefficientFriction peratomtypepair 1 0.5
fix conductivity all property/global thermalConductivity peratomtype 1.0
fix capacity all property/global thermalCapacity peratomtype 10.0
pair_style gran model hertz tangential history
pair_coeff * *
timestep 1e-5
fix gravity all gravity 9.81 vector 0.0 0.0 -1.0
fix floor all wall/gran model hertz tangential history primitive type 1 zplane 0.0 temperature 500.
fix heat all heat/gran/conduction initial_temperature 300.
fix integrate all nve/sphere
fix pascal all couple/pascal couple_every 1
fix heatAv all property/atom heatAv scalar no yes no 0.
run 200
"""


def _lattice_start(ident: int) -> float:
    return 300.0 + 10.0 * (ident % 5)  # neighbours differ: contact heat between all of them


def _lattice_case(folder: Path, side: int = 6) -> Path:
    """side^3 spheres (d = 6 mm) on a simple cubic lattice, overlapping by 1 % so that every
    neighbour is in contact, on a floor at 500 K, contact conduction on, coupled every step;
    start temperatures 300-340 K varying from id to id."""
    (folder / "pascal" / "settings").mkdir(parents=True)
    (folder / "pascal" / "0").mkdir()
    (folder / "in.liggghts").write_text(LATTICE_SCRIPT)
    d, pitch = 0.006, 0.00594
    rows = [f"{i * side * side + j * side + k + 1} 1 {d} 1000 {(i + 0.5) * pitch + 0.0003} "
            f"{(j + 0.5) * pitch + 0.0003} {(k + 0.5) * pitch}"
            for i in range(side) for j in range(side) for k in range(side)]
    (folder / "spheres.data").write_text(
        f"spheres\n\n{side ** 3} atoms\n1 atom types\n\n0 {side * d} xlo xhi\n"
        f"0 {side * d} ylo yhi\n-0.001 {side * d} zlo zhi\n\nAtoms\n\n" + "\n".join(rows) + "\n")
    (folder / "pascal" / "in.pascal").write_text(
        f"particle_mesh nGridPoints 10\nparticle_data number_particles {side ** 3 + 1}\n"
        "coupling liggghts\nmodel propertiesThermo heatThermalConductivity_solid\n"
        "model propertiesThermo heatCapacity_solid\nmodel propertiesThermo heatDensity_solid\n"
        "model propertiesThermo heatTransferCoeff\nmodelEqn 1DSpherical heat BC0 1 BC1 2\n"
        "control outputTimeStep 0.001\n")
    for name, value in (("heatThermalConductivity_solid", 1.0), ("heatCapacity_solid", 10.0),
                        ("heatDensity_solid", 1000.0), ("heatTransferCoeff", 20.0)):
        (folder / "pascal" / "settings" / f"model_{name}.json").write_text(json.dumps(
            {"properties": {"model": "const", "const_value": value}}))
    (folder / "pascal" / "0" / "heat.json").write_text(json.dumps(
        {"name": "heat", "data": {str(i): [_lattice_start(i)] * 10 + [300.0]
                                  for i in range(1, side ** 3 + 1)}}))
    return folder


def test_two_ranks_with_contact_conduction_across_the_ranks(tmp_path):
    """A static lattice bed, contact conduction between neighbours of different temperature and
    from a hot floor: contact heat flows between atoms that live on different ranks (ghost
    atoms). Without collisions to amplify round-off the trajectories stay the same, so the
    profiles of 1 and 2 ranks must agree by id (measured: to 0 K over 200 steps)."""
    results = {}
    for ranks in (1, 2):
        folder = _lattice_case(tmp_path / f"r{ranks}")
        done = subprocess.run([sys.executable, "-m", "coupling", "run", str(folder), "--ranks",
                               str(ranks), "--no-vtk"], capture_output=True, text=True,
                              cwd=ROOT, timeout=900)
        assert done.returncode == 0, done.stderr[-3000:]
        results[ranks] = json.loads((folder / "pascal" / "coupling_summary.json").read_text())
    one, two = results[1], results[2]
    print(f"lattice: wall {one['wall_time_s']:.1f} s on 1 rank, {two['wall_time_s']:.1f} s on 2")
    assert one["exchanges"] == two["exchanges"] == 200
    heat = {r: _table(tmp_path / f"r{r}", "0.002000", "heat") for r in (1, 2)}
    change = max(float(np.max(np.abs(v[:10] - _lattice_start(i)))) for i, v in heat[1].items())
    difference = max(float(np.max(np.abs(heat[1][i] - heat[2][i]))) for i in heat[1])
    print(f"lattice with conduction: largest change {change:.3g} K, 1 vs 2 ranks "
          f"{difference:.3g} K, from_liggghts {one['ledger']['from_liggghts']:.9g} / "
          f"{two['ledger']['from_liggghts']:.9g} J")
    assert change > 0.1
    assert difference < 1e-9 * change
    assert one["ledger"]["from_liggghts"] > 0  # the floor heats the bed
    assert two["ledger"]["from_liggghts"] == pytest.approx(one["ledger"]["from_liggghts"],
                                                           rel=1e-9)
    for summary in (one, two):
        assert abs(summary["ledger"]["relative_residual"]) < 1e-11
