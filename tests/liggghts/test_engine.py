"""The real LIGGGHTS through the ctypes binding: conduction, contact model, errors, platform."""
import math
import subprocess

import numpy as np
import pytest

from liggghts.case import ShearedBedCase
from liggghts.engine import Liggghts, LiggghtsInputError, preflight

from liggghts_decks import TWO_SPHERES, needs_liggghts

pytestmark = [pytest.mark.liggghts, needs_liggghts]


def _two_spheres(tmp_path, distance=0.9, conductivity=1.0, capacity=1.0, time_step=1e-3):
    deck = tmp_path / "in.two"
    deck.write_text(TWO_SPHERES.format(distance=distance, conductivity=conductivity,
                                       capacity=capacity, time_step=time_step))
    engine = Liggghts()
    engine.open_deck(deck)
    engine.run(0, setup=True)
    return engine


def test_two_sphere_conduction_follows_eq10(tmp_path):
    """Q = 2 lambda sqrt(A_co) (T_i - T_j) with A_co the overlap circle; explicit Euler decay."""
    distance, conductivity, capacity, dt = 0.9, 2.0, 3.0, 1e-3
    with _two_spheres(tmp_path, distance, conductivity, capacity, dt) as engine:
        order = np.argsort(engine.atom("id"))
        engine.fix_vector("Temp")[order] = [400.0, 300.0]
        engine.run(1)
        flux = engine.fix_vector("heatFlux")[np.argsort(engine.atom("id"))]
        area = math.pi * (0.25 - (distance / 2) ** 2)
        expected = 2 * conductivity * math.sqrt(area) * 100.0
        assert flux[0] == pytest.approx(-expected, rel=1e-9)
        assert flux[1] == pytest.approx(expected, rel=1e-9)
        engine.run(999)
        T = engine.fix_vector("Temp")[np.argsort(engine.atom("id"))]
        mass_capacity = capacity * math.pi / 6
        factor = 1 - 2 * 2 * conductivity * math.sqrt(area) * dt / mass_capacity
        assert T[0] - T[1] == pytest.approx(100.0 * factor ** 1000, rel=1e-9)
        assert T.sum() == pytest.approx(700.0, rel=1e-14)  # conduction conserves energy


def test_contact_model_gives_restitution_and_contact_time_of_the_case():
    """Two bed spheres colliding head-on: e = 0.9 and t_co of Eqs. 4-5 (Y from Eq. 40)."""
    case = ShearedBedCase(shear_rate_dimensionless=1e-1)
    deck = TWO_SPHERES.replace("youngsModulus peratomtype 1e4",
                               f"youngsModulus peratomtype {case.youngs_modulus!r}")
    import tempfile
    from pathlib import Path
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "in.collide"
        path.write_text(deck.format(distance=1.05, conductivity=1.0, capacity=1.0,
                                    time_step=case.time_step / 20)
                        + "fix integrate all nve/sphere\n")
        with Liggghts() as engine:
            engine.open_deck(path)
            engine.run(0, setup=True)
            order = np.argsort(engine.atom("id"))
            v = engine.atom("v")
            v[order[0], 0], v[order[1], 0] = 0.5, -0.5
            steps_in_contact = 0
            for _ in range(4000):
                engine.run(1)
                x = engine.atom("x")[np.argsort(engine.atom("id"))]
                if x[1, 0] - x[0, 0] < 1.0:
                    steps_in_contact += 1
                elif steps_in_contact:
                    break
            v = engine.atom("v")[np.argsort(engine.atom("id"))]
    assert (v[1, 0] - v[0, 0]) / 1.0 == pytest.approx(0.9, rel=5e-3)
    assert steps_in_contact * case.time_step / 20 == pytest.approx(case.contact_time, rel=0.02)


def test_bad_deck_raises_with_liggghts_message_and_the_process_survives(tmp_path):
    bad = tmp_path / "in.bad"
    bad.write_text(TWO_SPHERES.format(distance=0.9, conductivity=1.0, capacity=1.0,
                                      time_step=1e-3).replace("pair_coeff * *",
                                                              "pair_coeff * * bogus"))
    engine = Liggghts()
    with pytest.raises(LiggghtsInputError, match="ERROR: Incorrect args for pair coefficients"):
        engine.open_deck(bad)
    engine.close()
    with pytest.raises(LiggghtsInputError, match="ERROR: Unknown command: fix_typo"):
        typo = tmp_path / "in.typo"
        typo.write_text("fix_typo all nve\n")
        preflight(typo)
    # this process still drives LIGGGHTS afterwards
    with _two_spheres(tmp_path) as engine:
        assert engine.natoms == 2


#: a particle template whose seed is not a prime above 10,000 (LIGGGHTS' error->one)
SEED_LINE = ("fix pts1 all particletemplate/sphere 1001 atom_type 1 density constant 2500 "
             "radius constant 0.0015\n")


def test_an_error_one_reaches_the_user_through_the_pipe(tmp_path):
    """error->one ends in MPI_Abort, which discards a block-buffered stdout: the pre-flight
    must still name LIGGGHTS' own reason (it was 'liggghts exited with status 1')."""
    deck = tmp_path / "in.seed"
    deck.write_text(TWO_SPHERES.format(distance=2.0, conductivity=1.0, capacity=1.0,
                                       time_step=1e-3) + SEED_LINE)
    with pytest.raises(LiggghtsInputError, match="ERROR on proc 0: Random number generation"):
        preflight(deck)


def test_triclinic_box_drops_periodic_contacts_platform_fact(tmp_path):
    """Why the default shear is wall-driven: with `region prism` (even zero tilt) LIGGGHTS 3.8
    makes no ghost atoms, so a pair overlapping across the periodic x boundary feels no force
    (an orthogonal box pushes it apart)."""
    def velocity_after(box: str) -> tuple[float, int]:
        deck = TWO_SPHERES.format(distance=0.9, conductivity=1.0, capacity=1.0, time_step=1e-3)
        deck = deck.replace("boundary f f f", "boundary p p p").replace(
            "region box block -2 3 -2 2 -2 2 units box", f"region box {box} units box")
        deck = deck.replace("create_atoms 1 single 0 0 0 units box",
                            "create_atoms 1 single 0.45 5 5 units box").replace(
            "create_atoms 1 single 0.9 0 0 units box", "create_atoms 1 single 9.6 5 5 units box")
        deck += "fix integrate all nve/sphere\nrun 10\nprint \"VX1 $(vx[1])\"\n"
        path = tmp_path / "in.box"
        path.write_text(deck)
        out = subprocess.run(["timeout", "60", "liggghts", "-in", str(path), "-echo", "none",
                              "-log", "none"], capture_output=True, text=True,
                             cwd=tmp_path).stdout
        ghosts = int(out.split("Nghost:")[1].split()[0])
        return float(out.split("VX1")[1].split()[0]), ghosts
    vx_prism, ghosts_prism = velocity_after("prism 0 10 0 10 0 10 0 0 0")
    vx_block, ghosts_block = velocity_after("block 0 10 0 10 0 10")
    assert ghosts_prism == 0 and vx_prism == 0.0
    assert ghosts_block > 0 and vx_block > 0.1


@pytest.mark.parametrize("shear_rate_dimensionless", [1e-1, 1e-4])
def test_the_stiffest_and_softest_table5_decks_pass_liggghts_checks(tmp_path,
                                                                    shear_rate_dimensionless):
    """Table 5's Y spans 1e5 ... 1e11 Pa in these SI units; LIGGGHTS refuses Y < 5e6 without
    soft_particles and Y > 1e9 without hard_particles (both set in the deck)."""
    from liggghts.deck import render_deck
    case = ShearedBedCase(length_ratio=3, width_ratio=3, peclet=1.0,
                          shear_rate_dimensionless=shear_rate_dimensionless)
    assert (case.youngs_modulus < 5e6) if shear_rate_dimensionless == 1e-1 \
        else (case.youngs_modulus > 1e9)
    deck, _ = render_deck(case, tmp_path)
    assert "Loop time" in preflight(deck, extra_commands=("run 1",))
