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
#: 1000 uncoupled steps of the pour, then 1500 coupled ones (every 10th step: 150 exchanges)
VARIABLES = {"nParticles": COUNT, "settleSteps": 1000, "coolSteps": 1500, "dumpEvery": 2500}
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
    lines = (folder / "post" / "bed_2500.dump").read_text().splitlines()
    return {int(f[0]): np.array([float(v) for v in f[5:8]]) for f in map(str.split, lines[9:])}


def test_two_ranks_give_the_one_rank_profiles_by_id(tmp_path):
    one = _run(_case(tmp_path / "one"), 1)
    two = _run(_case(tmp_path / "two"), 2)
    assert (one["ranks"], two["ranks"]) == (1, 2)
    assert two["rank_changes"] >= 10, two["rank_changes"]  # atoms crossed (measured 54)
    assert one["exchanges"] == two["exchanges"] == 150 and two["atoms_final"] == COUNT
    times = ("0.005", "0.01", "0.015")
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
        # and the right answer for every id: its own Crank series (Crank-Nicolson at 10 DEM
        # steps per exchange: measured 3.4e-5 at 0.005 s, 4.6e-6 at 0.02 s, max over nodes
        # and ids; a profile of the neighbouring id would be off by 2.5e-3 or more)
        exact = sphere_cooling_theta(np.linspace(0, 1, 10), CONDUCTIVITY / (DENSITY * CAPACITY)
                                     * float(time) / RADIUS**2, biot)
        profiles = _table(tmp_path / "two", time, "heat")
        error = max(float(np.max(np.abs((profiles[i][:10] - _gas(i)) / (_start(i) - _gas(i))
                                        - exact))) for i in profiles)
        assert error < 1e-4, (time, error)
        print(f"{time} s: largest |theta - Crank| {error:.2e}")
    print(f"1 vs 2 ranks, max |difference| by id: {worst}")  # measured: 0 K for all three
    assert worst["heat"] < 1e-9 and worst["heatAv"] < 1e-9 and worst["heatFlux"] < 1e-12
    # what LIGGGHTS holds: Temp, heatAv and TempMin of each id sent back to the rank that owns it
    first, second = _dump(tmp_path / "one"), _dump(tmp_path / "two")
    assert first.keys() == second.keys() == set(range(1, COUNT + 1))
    last = _table(tmp_path / "two", "0.015", "heat")
    mean = _table(tmp_path / "two", "0.015", "heatAv")
    for i in second:  # the dump writes 6 significant digits (%g): 1e-3 K at 350 K
        assert np.max(np.abs(first[i] - second[i])) < 1e-9
        assert np.allclose(second[i], [last[i][9], mean[i][0], last[i][0]], rtol=0, atol=2e-3)
    for summary in (one, two):
        ledger = summary["ledger"]
        assert abs(ledger["relative_residual"]) < 1e-12
        # no contact heat: Temp written back to the wrong atoms would show up here
        assert abs(ledger["from_liggghts"]) < 1e-12 * abs(ledger["from_fluid"])
    assert two["ledger"]["from_fluid"] == pytest.approx(one["ledger"]["from_fluid"], rel=1e-12)
