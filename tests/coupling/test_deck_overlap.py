"""The exchange beside LIGGGHTS' next step (coupling.dem.script's overlap) gives the numbers of
the exchange inside LIGGGHTS' call, with the real LIGGGHTS on the hot-wall example (40 spheres
still settling, so that LIGGGHTS re-neighbours and re-sorts them), a hot floor, the pushed
properties in the script's dumps, atoms inserted during a coupled run and couple_every 3."""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from coupling.deck import CoupledDeck
from tests.coupling.coupling_helpers import needs_liggghts

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "liggghts" / "examples" / "hot_wall_bed"
SIZES = {"nParticles": 40, "settleSteps": 12000, "heatSteps": 1500, "dumpEvery": 500}
#: a second coupled run: spheres poured in every 400 steps while the coupling runs, atoms
#: re-sorted every 50 steps
MORE = """
atom_modify   sort 50 0.003
region        top block 0.004 0.056 0.004 0.056 0.08 0.116 units box
fix           more all insert/pack seed 49979687 distributiontemplate spheres &
              insert_every 400 overlapcheck yes all_in yes particles_in_region 60 region top
run           1600
"""


def _case(tmp_path: Path, label: str, every: int) -> Path:
    case = tmp_path / label
    shutil.copytree(EXAMPLE, case)
    rows = {str(i): [300.0] * 10 + [300.0] for i in range(1, 41)}
    (case / "pascal" / "0" / "heat.json").write_text(json.dumps({"name": "heat",
                                                                  "data": rows}))
    script = case / "in.liggghts"
    text = script.read_text().replace("couple/pascal couple_every 1",
                                      f"couple/pascal couple_every {every}")
    script.write_text(text + MORE)
    return case


def _run(case: Path, overlap: bool):
    deck = CoupledDeck.from_case(case, "in.liggghts", variables=SIZES, vtk=False,
                                 overlap=overlap)
    try:
        summary = deck.run()
        return (summary, deck.ids.copy(), deck.solver.temperature.copy(),
                {"overlapped": deck.side.overlapped, "inline": deck.side.inline,
                 "by_id": deck.side.joined_by_id})
    finally:
        deck.close()


@needs_liggghts
@pytest.mark.parametrize("every", [1, 3])
def test_the_exchange_beside_liggghts_gives_the_same_numbers(tmp_path, every):
    inside, inside_ids, inside_profiles, inside_counts = _run(
        _case(tmp_path, "inside", every), overlap=False)
    beside, beside_ids, beside_profiles, counts = _run(_case(tmp_path, "beside", every),
                                                       overlap=True)
    assert inside_counts["overlapped"] == 0
    exchanges = beside["exchanges"]
    assert exchanges == inside["exchanges"] == (1500 + 1600) // every
    # quiet steps run beside; the dump steps (every 500), the runs' last steps and the
    # steps atoms came in run inside the call
    assert counts["overlapped"] >= exchanges - 20, counts
    assert beside["inserted"] == inside["inserted"] >= 10
    assert np.array_equal(beside_ids, inside_ids)
    assert counts["by_id"] >= 2, counts  # LIGGGHTS re-sorted or inserted during a join
    # the same T_s is written either way (inside: T_s - heatFlux dt/(m c_p), which LIGGGHTS
    # adds back, so a round-off apart)
    assert np.abs(beside_profiles - inside_profiles).max() <= 1e-9
    for name, value in inside["ledger"].items():
        assert beside["ledger"][name] == pytest.approx(value, rel=1e-10, abs=1e-12), name
    assert abs(beside["ledger"]["relative_residual"]) <= 1e-9
    assert beside["ledger"]["from_liggghts"] > 0.01  # the floor heats the bed (0.04 J, ~1 K)
    # the script's dumps see the same Temp, heatAv, TempMin
    for dump in sorted((tmp_path / "inside" / "post").glob("bed_*.dump")):
        twin = tmp_path / "beside" / "post" / dump.name
        assert twin.read_text() == dump.read_text(), dump.name


@needs_liggghts
def test_a_wall_defined_before_the_heat_fix_conducts_from_the_written_temperatures(tmp_path):
    """The lattice bed of test_deck_mpi: its hot floor (``wall/gran ... temperature``) is
    defined before the heat fix and reads Temp at its own post_force, so the join must come
    before every fix (with the join just before the heat fix the floor conducted from the
    last step's Temp: 2.8e-5 K off over 200 steps). Here the two paths agree to the bit."""
    from tests.coupling.test_deck_mpi import _lattice_case
    profiles, counts = {}, {}
    for overlap in (False, True):
        deck = CoupledDeck.from_case(_lattice_case(tmp_path / str(overlap)), vtk=False,
                                     overlap=overlap)
        try:
            summary = deck.run()
            profiles[overlap] = deck.solver.temperature.copy()
            counts[overlap] = deck.side.overlapped
        finally:
            deck.close()
    assert summary["ledger"]["from_liggghts"] > 0.01  # the floor heats the lattice
    # 200 steps: inside the call only the first (it maps the atoms) and the two output steps
    assert counts == {False: 0, True: 198}
    assert np.array_equal(profiles[True], profiles[False])


@needs_liggghts
def test_an_error_in_an_exchange_beside_liggghts_fails_the_run(tmp_path):
    """A fluid model that fails in its 500th exchange, which runs beside LIGGGHTS: the run
    raises its error, as inside the call, and the result set is marked failed."""
    from coupling.fluid_exchange import ConstantExchange

    class FailsLater(ConstantExchange):
        calls = 0

        def heat_transfer(self, particles):
            self.calls += 1
            if self.calls == 500:
                raise ValueError("the fluid model failed at its 500th call")
            return super().heat_transfer(particles)

    case = _case(tmp_path, "case", 1)
    deck = CoupledDeck.from_case(case, "in.liggghts", variables=SIZES, vtk=False,
                                 fluid=FailsLater(20.0, 300.0))
    try:
        with pytest.raises(ValueError, match="failed at its 500th call"):
            deck.run()
        assert deck.side.overlapped >= 490
    finally:
        deck.close()
    status = json.loads((case / "pascal" / "coupling_status.json").read_text())
    assert status["status"] == "failed" and "500th call" in status["message"]
    assert not (case / "pascal" / "coupling_summary.json").exists()


@needs_liggghts
def test_periodic_images_conduct_from_the_written_temperatures(tmp_path):
    """The lattice bed periodic in x and y (touching across the boundaries): LIGGGHTS sends
    Temp to the periodic images before the join writes it, so the join sends it again
    (liggghts.callback.forward_comm); without that the images conducted from the last step's
    Temp. Bit for bit the exchange inside the call."""
    from tests.coupling.test_deck_mpi import _lattice_case
    profiles = {}
    for overlap in (False, True):
        case = _lattice_case(tmp_path / str(overlap))
        script = case / "in.liggghts"
        script.write_text(script.read_text().replace("boundary f f f", "boundary p p f"))
        data = case / "spheres.data"
        side = round(round(len(data.read_text().split("Atoms")[1].split()) / 7) ** (1 / 3))
        pitch = 0.00594
        lines = data.read_text().splitlines()
        for axis in ("x", "y"):  # the box one pitch per sphere: touching images
            at = next(i for i, line in enumerate(lines) if line.endswith(f"{axis}lo {axis}hi"))
            lines[at] = f"0.0003 {side * pitch + 0.0003!r} {axis}lo {axis}hi"
        data.write_text("\n".join(lines) + "\n")
        deck = CoupledDeck.from_case(case, vtk=False, overlap=overlap)
        try:
            summary = deck.run()
            profiles[overlap] = deck.solver.temperature.copy()
            assert (deck.side.overlapped > 150) is overlap
        finally:
            deck.close()
    assert summary["ledger"]["from_liggghts"] > 0.01
    assert abs(summary["ledger"]["relative_residual"]) <= 1e-9
    assert np.array_equal(profiles[True], profiles[False])
