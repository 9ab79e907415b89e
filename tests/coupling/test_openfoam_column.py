"""coupling.openfoam_column: OpenFOAM advancing the fluid in the live coupling loop (issue 6,
items 1 and 5), against the embedded 1-D FluidColumn, with the real OpenFOAM and LIGGGHTS."""
import numpy as np
import pytest

from coupling.fluid import FluidColumn


def _needs_openfoam():
    from pyutils.openfoam import available

    if not available():
        pytest.skip("OpenFOAM is not installed")


COLUMN = dict(bottom=1.0, top=17.0, cells=16, cross_section=16.0, particle_diameter=1.0,
              density=2e-3, heat_capacity=50.0, conductivity=0.25, viscosity=0.04,
              initial_temperature=np.linspace(320.0, 380.0, 16), voidage=0.36,
              correlation="constant", heat_transfer_coefficient=1.0)


def test_openfoam_column_refuses_what_it_cannot_represent_before_running(tmp_path):
    from coupling.openfoam_column import OpenFOAMFluidColumn

    for changes, message in ((dict(voidage=None), "voidage must be given as one value"),
                             (dict(voidage=np.linspace(0.3, 0.5, 16)), "one value"),
                             (dict(boundary="periodic"), "periodic"),
                             (dict(through_flow_velocity=0.1), "through_flow")):
        with pytest.raises(ValueError, match=message):
            OpenFOAMFluidColumn(directory=tmp_path / "case", **{**COLUMN, **changes})
        assert not (tmp_path / "case").exists()


@pytest.mark.openfoam
@pytest.mark.parametrize("boundary, renewal", [("adiabatic", 0.0), ("fixed", 2666.0)])
def test_openfoam_step_is_the_embedded_corrector_even_with_a_stiff_renewal(tmp_path, boundary,
                                                                           renewal):
    """One OpenFOAM step with explicit cell heat = the column's backward-Euler corrector to
    1e-9 K (measured 1e-13 K), also at k_r dt = 667 (renewal as an x cross-flow: implicit)."""
    from coupling.openfoam_column import OpenFOAMFluidColumn

    _needs_openfoam()
    extra = dict(bottom_temperature=300.0, top_temperature=400.0) if boundary == "fixed" else {}
    fluid = OpenFOAMFluidColumn(directory=tmp_path / "case", boundary=boundary,
                                renewal_rate=renewal, renewal_temperature=350.0,
                                **COLUMN, **extra)
    fluid._previous_voidage = fluid.voidage.copy()
    heat = np.random.default_rng(1).normal(0.0, 50.0, 16)
    new = fluid.openfoam_step(0.25, heat)
    embedded = fluid._solve(0.25, source=heat)
    assert np.max(np.abs(new - fluid.temperature)) > 0.1
    assert np.max(np.abs(new - embedded)) <= 1e-9


@pytest.mark.openfoam
@pytest.mark.liggghts
def test_coupled_bed_with_openfoam_fluid_agrees_with_embedded_column(tmp_path):
    """The real LIGGGHTS bed (4 x 15 x 4 d_p, 293 bed spheres, Bi = Pe = 1, Gunn alpha, the
    fluid_bed stage's fluid with renewal N_r = 1) coupled every 100 DEM steps for 6 intervals,
    once with FluidColumn and once with OpenFOAMFluidColumn: T_f profile within 1e-9 K
    (measured 2e-13 K), heat rates from A, from C and to the fluid within 1e-9 relative,
    energy across fluid, particles, A/C and the renewal within 1e-9 of the heat through A and C
    (measured 1.5e-12) in both runs; OpenFOAM ran once per interval and its field is the
    column's state."""
    from stages.fluid_bed import fluid_options_for
    from stages.fluid_bed_openfoam import compare_coupled_runs
    from coupling.openfoam_fluid import read_temperature
    from liggghts.case import ShearedBedCase

    _needs_openfoam()
    case = ShearedBedCase(length_ratio=4, width_ratio=4, biot=1.0, peclet=1.0)
    result = compare_coupled_runs(case, tmp_path, interval=100, intervals=6,
                                  fluid_options=fluid_options_for(case))
    assert result["openfoam_calls"] == 6
    assert result["max_abs_fluid_change_K"] > 5.0  # the fluid warmed and cooled
    assert result["max_abs_profile_difference_K"] <= 1e-9
    assert result["max_shadow_difference_K"] <= 1e-9
    for rate in result["rates"].values():
        assert abs(rate["embedded"]) > 1.0
        assert rate["relative_difference"] <= 1e-9
    for key in ("energy_relative_residual_embedded", "energy_relative_residual_openfoam"):
        assert abs(result[key]) <= 1e-9
    np.testing.assert_array_equal(read_temperature(tmp_path / "openfoam_case"),
                                  result["profile_openfoam"])
    assert result["openfoam_s_per_call"] > 0 and result["wall_s_embedded"] > 0
