"""Lees-Edwards shear through LAMMPS (PyPI), when a LAMMPS interpreter is available.

``tools/setup.sh`` builds that Python in .venv-lammps (``lammps`` and ``mpich`` from PyPI, kept
apart from the project venv: with ``mpich`` beside it, mpi4py switches to MPICH) and
./Alltest points LAMMPS_PYTHON at it.
"""
import pytest

from liggghts.case import ShearedBedCase
from liggghts.lammps_bed import lammps_available, run_lees_edwards

pytestmark = [pytest.mark.skipif(not lammps_available(),
                                 reason="no LAMMPS interpreter (set LAMMPS_PYTHON)")]


def test_lees_edwards_shear_is_homogeneous_and_conducts(tmp_path):
    # 5 x 15 x 5 d_p: the 4 x 4 box formed a shear band (slope 1.11, rms 5.8 % with the
    # setup's .venv-lammps); at 5 x 5: slope 0.95, rms 1.2 % (8 s)
    case = ShearedBedCase(length_ratio=5, width_ratio=5, peclet=0.01, biot=1e-4)
    result = run_lees_edwards(case, tmp_path, settle_strain=5.0, average_strain=15.0)
    assert result["lost_atoms"] == 0
    velocity = result["velocity"]
    assert 0.8 < velocity["slope_over_shear_rate"] < 1.1
    assert velocity["rms_deviation_over_wall_speed"] < 0.04
    # low Bi: linear profile, conduction dominates convection at Pe = 0.01
    assert result["conductive_flux"]["mean"] > 20 * abs(result["convective_flux"]["mean"])
    assert abs(result["energy_balance_b"]["relative_residual"]) < 0.02


def _slow_shear(tmp_path, volume_fraction, lateral=5):
    """The lateral x 15 x lateral d_p Lees-Edwards bed from the default (amorphous) start,
    gamma_dot = 1e-2 (4000 DEM steps per strain unit), mechanics only, 10 strain units, Q6
    every one."""
    case = ShearedBedCase(length_ratio=lateral, width_ratio=lateral,
                          volume_fraction=volume_fraction, shear_rate_dimensionless=1e-2)
    assert case.start == "amorphous"
    result = run_lees_edwards(case, tmp_path, settle_strain=0.0, average_strain=10.0,
                              samples_per_strain=1.0, heat=False)
    assert result["lost_atoms"] == 0 and result["strain"][-1] == pytest.approx(10.0)
    return result


def test_slow_shear_at_phi_058_stays_amorphous(tmp_path):
    """phi = 0.58, gamma_dot = 1e-2: amorphous over all 10 strain units (measured on 6 x 6:
    Q6 0.04-0.09, slope / gamma 0.995) and homogeneously sheared."""
    from pyutils.bed_structure import Q6_ORDERED

    result = _slow_shear(tmp_path, 0.58)
    structure = result["structure"]
    assert max(structure["q6_series"]) < Q6_ORDERED and result["ordered"] is False
    assert 0.85 < structure["velocity_slope_over_shear_rate"] < 1.15


def test_slow_shear_at_phi_064_crystallises_and_is_flagged(tmp_path):
    """phi = 0.64, gamma_dot = 1e-2 in this small periodic box: the bed starts amorphous (Q6 ~
    0.05) but the monodisperse spheres crystallise under the slow shear within a few strain
    units (measured, 5 x 5 d_p: Q6 0.09, 0.08, 0.07, 0.11, 0.13, 0.19, 0.19, 0.24, 0.26, 0.32
    at strains 1 ... 10; 6 x 6: 0.34 -> 0.46 over strains 10 ... 20), and the result is flagged
    ordered: such a bed is not the paper's amorphous bed and must not become a paper point.
    The 8 x 15 x 8 box from the same start stays amorphous (the next test)."""
    from pyutils.bed_structure import Q6_ORDERED

    result = _slow_shear(tmp_path, 0.64)
    series = result["structure"]["q6_series"]
    assert series[0] < 0.12  # amorphous after the first strain unit
    assert series[-1] > Q6_ORDERED and result["ordered"] is True


def test_slow_shear_at_phi_064_stays_amorphous_in_the_papers_box(tmp_path):
    """The paper's densest bed, phi = 0.64 at gamma_dot = 1e-2, in the 8 x 15 x 8 d_p box the
    paper-bed points use: amorphous over all 10 strain units (measured: Q6 0.032-0.064, slope /
    gamma 1.01; 44 s of LAMMPS CPU) and homogeneously sheared, unlike the 5 x 5 box above."""
    from pyutils.bed_structure import Q6_ORDERED

    result = _slow_shear(tmp_path, 0.64, lateral=8)
    structure = result["structure"]
    assert max(structure["q6_series"]) < 0.10 < Q6_ORDERED and result["ordered"] is False
    assert 0.9 < structure["velocity_slope_over_shear_rate"] < 1.1
