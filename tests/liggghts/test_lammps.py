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
