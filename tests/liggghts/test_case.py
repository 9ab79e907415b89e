"""The case object: Table 5, Appendix 1 relations, Eqs. 20-22, validation of bad input."""
import math

import numpy as np

import pytest

from liggghts.case import TABLE5, ShearedBedCase
from liggghts.deck import deck_text, initial_packing


@pytest.mark.parametrize("shear_rate_dimensionless", sorted(TABLE5))
def test_table5_youngs_modulus_and_time_step(shear_rate_dimensionless):
    """Table 5 at d_p = rho_p = gamma = 1, nu = 0.45, v_char = gamma d_p (3 digits)."""
    case = ShearedBedCase(shear_rate_dimensionless=shear_rate_dimensionless)
    modulus, time_step = TABLE5[shear_rate_dimensionless]
    assert case.youngs_modulus == pytest.approx(modulus, rel=2e-3)
    assert case.time_step == pytest.approx(time_step, rel=1e-9)
    # the deck carries the same numbers to LIGGGHTS
    text = deck_text(case)
    assert f"youngsModulus peratomtype {case.youngs_modulus!r}" in text
    assert f"timestep {case.time_step!r}" in text


def test_table5_exact_values_pin_the_convention():
    case = ShearedBedCase(shear_rate_dimensionless=1e-1)
    assert case.youngs_modulus == pytest.approx(1322.1167, rel=1e-6)
    assert case.effective_youngs_modulus == pytest.approx(828.9133, rel=1e-6)
    # Table 5's step is t_co / 64.3 (e = 0.9)
    assert case.contact_time / case.time_step == pytest.approx(64.334, rel=1e-4)


def test_appendix1_stiffness_is_eq16_and_damping_gives_restitution():
    case = ShearedBedCase(shear_rate_dimensionless=1e-2, particle_diameter=2e-3,
                          particle_density=2500.0, shear_rate=30.0)
    assert case.spring_stiffness_from_modulus() == pytest.approx(case.spring_stiffness, rel=1e-12)
    gamma_dot = case.shear_rate * case.particle_diameter ** 1.5 / math.sqrt(
        case.spring_stiffness / case.particle_density)
    assert gamma_dot == pytest.approx(1e-2, rel=1e-12)  # Eq. 16
    m, k, eta = case.effective_mass, case.spring_stiffness, case.damping_coefficient
    omega = math.sqrt(k / m - eta ** 2 / (4 * m * m))
    assert math.exp(-math.pi * eta / (2 * m * omega)) == pytest.approx(0.9, rel=1e-12)  # Eq. 6


def test_peclet_and_biot_set_heat_capacity_and_transfer_coefficient():
    case = ShearedBedCase(peclet=100.0, biot=2.0, thermal_conductivity=0.5,
                          particle_diameter=4e-3, particle_density=800.0, shear_rate=5.0)
    a = case.thermal_conductivity / (case.particle_density * case.heat_capacity)
    assert (case.particle_diameter / 2) ** 2 * case.shear_rate / a == pytest.approx(100.0)
    assert case.heat_transfer_coefficient * case.particle_diameter / 0.5 == pytest.approx(2.0)
    assert case.pi_number == pytest.approx(50.0)
    assert case.fluid_temperature == pytest.approx(350.0)


def _bed_overlaps(case, packing):
    """delta / d of every overlapping pair with a bed sphere (walls: periodic x, z only)."""
    from scipy.spatial import cKDTree
    tree = cKDTree(packing.positions, boxsize=[case.box_length, 10 * case.box_height,
                                               case.box_width])
    pairs = tree.query_pairs(case.particle_diameter, output_type="ndarray")
    bed = packing.types == 1
    pairs = pairs[bed[pairs[:, 0]] | bed[pairs[:, 1]]]
    separation = packing.positions[pairs[:, 1]] - packing.positions[pairs[:, 0]]
    for axis, length in ((0, case.box_length), (2, case.box_width)):
        separation[:, axis] -= length * np.round(separation[:, axis] / length)
    return 1.0 - np.linalg.norm(separation, axis=1) / case.particle_diameter


def test_lattice_packing_has_the_requested_volume_fraction_and_no_overlaps():
    case = ShearedBedCase(length_ratio=4, width_ratio=4, volume_fraction=0.64, start="lattice")
    packing = initial_packing(case)
    bed = packing.types == 1
    assert bed.sum() == 293 == case.bed_particle_count
    assert case.wall_lattice == (5, 5) and packing.count == 293 + 50
    from scipy.spatial import cKDTree
    x = packing.positions.copy()
    tree = cKDTree(x, boxsize=[case.box_length, 10 * case.box_height, case.box_width])
    pairs = tree.query_pairs(0.999 * case.particle_diameter, output_type="ndarray")
    # only wall spheres overlap (their pairs are excluded from the neighbour list)
    assert np.all((packing.types[pairs[:, 0]] != 1) & (packing.types[pairs[:, 1]] != 1))
    walls = packing.types != 1
    offsets = np.abs(packing.positions[walls, 1] - np.where(
        packing.types[walls] == 2, case.bottom_wall_centre, case.top_wall_centre))
    assert 0.2 < offsets.max() <= 0.25 and offsets.min() >= 0.0


@pytest.mark.parametrize("volume_fraction", [0.30, 0.45, 0.55, 0.60, 0.64])
def test_amorphous_start_between_walls(volume_fraction):
    """The default start: exactly bed_particle_count spheres between the rough walls, Q6 over
    region B far below the ordered threshold (FCC 0.575), overlaps small (none below phi_J),
    the linear shear profile, and the same packing again for the same seed."""
    from pyutils.bed_structure import Q6_ORDERED, bed_structure

    case = ShearedBedCase(length_ratio=5, width_ratio=5, volume_fraction=volume_fraction)
    assert case.start == "amorphous"
    packing = initial_packing(case)
    bed = packing.types == 1
    assert bed.sum() == case.bed_particle_count and packing.count == bed.sum() + 2 * 7 * 7
    structure = bed_structure(packing.positions[bed], case.particle_radius,
                              [case.box_length, case.box_height, case.box_width],
                              case.region_b_bounds, velocities=packing.velocities[bed],
                              shear_rate=case.shear_rate)
    assert structure["q6"] < 0.1 < Q6_ORDERED and not structure["ordered"]  # measured <= 0.07
    overlaps = _bed_overlaps(case, packing)
    # jammed only at 0.64: measured max 0.013-0.023, mean 0.003-0.005 (walls); none below
    assert overlaps.max(initial=0.0) < (0.03 if volume_fraction > 0.62 else 1e-3)
    assert structure["overlap_mean"] < 0.006
    assert structure["velocity_slope_over_shear_rate"] == pytest.approx(1.0, abs=0.01)
    y = packing.positions[bed, 1]
    assert y.min() > case.bottom_wall_centre + 0.5 and y.max() < case.top_wall_centre - 0.5
    again = initial_packing(case)
    assert np.array_equal(again.positions, packing.positions)
    assert np.array_equal(again.velocities, packing.velocities)
    other = initial_packing(case.replace(seed=2))
    assert not np.allclose(other.positions[bed], packing.positions[bed])


@pytest.mark.parametrize("volume_fraction", [0.30, 0.64])
def test_amorphous_start_in_the_periodic_box(volume_fraction):
    """The Lees-Edwards start: the bed spheres alone, in the periodic box's y range."""
    from liggghts.lammps_bed import _box
    from pyutils.bed_structure import Q6_ORDERED, bed_structure

    case = ShearedBedCase(length_ratio=5, width_ratio=5, volume_fraction=volume_fraction)
    packing = initial_packing(case, boundary="periodic")
    assert np.all(packing.types == 1) and packing.count == case.bed_particle_count
    low, high = _box(case)
    y = packing.positions[:, 1]
    assert y.min() >= low and y.max() < high
    box = [case.box_length, case.bed_height, case.box_width]
    shifted = packing.positions - [0.0, low, 0.0]
    whole = bed_structure(shifted, case.particle_radius, box, (0.0, case.bed_height),
                          periodic=(True, True, True))
    assert whole["q6"] < 0.1 < Q6_ORDERED  # measured 0.054-0.078 (FCC 0.575)
    assert whole["overlap_max"] < (0.015 if volume_fraction > 0.62 else 1e-3)  # 0.0096


def test_an_unknown_start_or_an_unreachable_volume_fraction_is_refused():
    with pytest.raises(ValueError, match=r"start = 'poured' is not one of the allowed values 'amorphous'"):
        ShearedBedCase(start="poured")
    with pytest.raises(ValueError) as caught:
        ShearedBedCase(volume_fraction=0.66)
    message = str(caught.value)
    assert "volume_fraction = 0.66" in message and "[0.3, 0.64]" in message
    assert "reachable by start = 'amorphous'" in message


@pytest.mark.parametrize("field, value, words", [
    ("volume_fraction", 0.7, "[0.3, 0.64]"),
    ("shear_rate_dimensionless", 1.0, "[0.0001, 0.1]"),
    ("peclet", 1e3, "[0.01, 100]"),
    ("biot", -1.0, "[0, 25]"),
    ("restitution", 0.0, "(0, 1]"),
    ("height_ratio", 10, "[15, 60]"),
    ("length_ratio", 4.5, "integer"),
    ("particle_diameter", 0.0, "(0, inf)"),
    ("temperature_top", 250.0, "above temperature_bottom"),
    ("initial_profile", "parabolic", "'linear'"),
    ("peclet", "1.0", "peclet = '1.0' is not a number (a string)"),
    ("biot", np.float64(-0.5), "biot = -0.5 is outside the allowed range [0, 25]"),
    ("seed", 0, "seed = 0 is outside the allowed range: an integer in [1, inf)"),
])
def test_bad_values_name_the_field_and_the_range(field, value, words):
    with pytest.raises(ValueError) as caught:
        ShearedBedCase(**{field: value})
    assert field in str(caught.value) and words in str(caught.value)


def test_bad_case_file_gives_a_clear_error(tmp_path):
    good = tmp_path / "good.toml"
    good.write_text("[case]\nvolume_fraction = 0.6\npeclet = 100.0\nbiot = 2.0\n")
    assert ShearedBedCase.from_file(good).biot == 2.0
    bad = tmp_path / "bad.toml"
    bad.write_text("[case]\nvolume_fraction = 0.9\n")
    with pytest.raises(ValueError, match=r"bad.toml: volume_fraction = 0.9 is outside .*0.64"):
        ShearedBedCase.from_file(bad)
    typo = tmp_path / "typo.toml"
    typo.write_text("[case]\nbiott = 2.0\n")
    with pytest.raises(ValueError, match="unknown case field.*biott"):
        ShearedBedCase.from_file(typo)
    broken = tmp_path / "broken.toml"
    broken.write_text("[case\n")
    with pytest.raises(ValueError, match="cannot be parsed"):
        ShearedBedCase.from_file(broken)


def test_shipped_case_files_load_and_the_cli_rejects_a_bad_one(tmp_path):
    from pathlib import Path

    from liggghts.__main__ import main

    folder = Path(__file__).resolve().parents[2] / "liggghts" / "cases"
    fig6 = ShearedBedCase.from_file(folder / "fig6_high_biot.toml")
    assert (fig6.peclet, fig6.biot, fig6.pi_number) == (100.0, 2.0, 50.0)
    assert ShearedBedCase.from_file(folder / "fig5_low_biot.toml").biot == 1e-4
    bad = tmp_path / "bad.toml"
    bad.write_text("[case]\nheight_ratio = 5\n")
    assert main([str(bad)]) == 2


def test_an_unstable_contact_conduction_step_is_refused_before_any_run():
    """LIGGGHTS integrates Temp explicitly; at Pe = 0.01 a 4x longer step than Table 5's
    would be unstable (dt sum G / m c_p = 3.2 gamma dt / Pe = 3.2 at gamma dt = 0.01)."""
    from liggghts.case import ShearedBedCase
    case = ShearedBedCase(peclet=0.01, shear_rate_dimensionless=0.1)
    assert case.contact_conduction_number == pytest.approx(
        3.2 * case.shear_rate * case.time_step / case.peclet, rel=0.01)
    assert case.contact_conduction_number < 1.0  # the paper's Table 5 steps pass
    with pytest.raises(ValueError, match=r"strain_per_step_over_rate = 0.1 .*unstable.*"
                                         r"use strain_per_step_over_rate < 0.031"):
        ShearedBedCase(peclet=0.01, shear_rate_dimensionless=0.1, strain_per_step_over_rate=0.1)
    ShearedBedCase(peclet=1.0, strain_per_step_over_rate=0.1)  # slow conduction: fine
