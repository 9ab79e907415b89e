"""Pure parts of the sphere_cht stage and case generator (no OpenFOAM needed)."""
import math

import numpy as np
import pytest

from pyutils import sphere_cht
from stages import sphere_cht as stage


def test_richardson_recovers_a_second_order_limit():
    ratio = math.sqrt(2.0)
    values = [3.0 + 0.4 * (1 / ratio**level) ** 2 for level in range(3)]  # f = 3 + C h^2
    result = stage.richardson(values, ratio)
    assert result["order_observed"]
    assert result["order"] == pytest.approx(2.0, rel=1e-9)
    assert result["extrapolated"] == pytest.approx(3.0, rel=1e-12)
    assert result["errors"][-1] == pytest.approx(0.1, rel=1e-9)


def test_richardson_falls_back_to_nominal_order_when_not_monotonic():
    result = stage.richardson([3.3503, 3.3499, 3.3482])  # measured Re = 10, levels 1-3
    assert not result["order_observed"] and result["order"] == 2.0
    assert result["extrapolated"] == pytest.approx(3.3482 - 0.0017, abs=1e-9)


def test_paper_reference_values_are_found_by_parameters():
    reference = stage._reference()
    assert stage._paper_biot(reference, sphere_cht.SphereChtParameters(reynolds=50.0)) == 1.065
    assert stage._paper_biot(reference, sphere_cht.SphereChtParameters(reynolds=100.0)) is None
    fig3 = sphere_cht.SphereChtParameters(reynolds=100.0, prandtl=4.3, conductivity_ratio=1.37)
    assert stage._paper_biot(reference, fig3) == 7.65
    band = reference["max_difference_1d_vs_3d"]
    assert (band["low"], band["high"]) == (0.02, 0.05)


def test_one_d_curve_is_the_exact_series():
    fourier = np.linspace(0.01, 1.0, 50)
    exact = sphere_cht.one_d_mean_theta(fourier, 0.5)
    assert np.max(np.abs(stage.one_d_curve(0.5, fourier) - exact)) < 1e-5
    # with a constant Bi(t) the step-by-step driver is the same model
    assert np.max(np.abs(stage.one_d_transient(fourier, np.full(50, 0.5)) - exact)) < 1e-5


def test_mesh_levels_refine_by_sqrt_two():
    cells = []
    for level in (1, 2, 3):
        counts = sphere_cht.mesh_counts(sphere_cht.SphereChtParameters(mesh_level=level))
        cells.append(counts["along_top"] * counts["fluid_radial"])
    assert cells[1] / cells[0] == pytest.approx(2.0, rel=0.15)
    assert cells[2] / cells[1] == pytest.approx(2.0, rel=0.15)


def test_graded_count_fills_the_length():
    count, ratio = sphere_cht._graded_count(7.0, 0.125, 1.12)
    first = 0.125
    growth = ratio ** (1 / (count - 1))
    assert first * (growth**count - 1) / (growth - 1) == pytest.approx(7.0, rel=1e-9)
    assert growth <= 1.12


def test_the_paper_fig2_bi_are_read_against_every_correlation():
    """Issue 23 item 5: the caption's Bi as Nu (7 Bi with the paper's diameter-based Bi), the
    Pr each registered correlation needs for it, and the verdict that none serves all three Re
    at one Pr (a reading that did would be named)."""
    from pyutils import correlations
    from stages.sphere_cht import FIG2_PRANDTL_SPREAD, _reference, paper_fig2_reading
    reading = paper_fig2_reading(_reference())
    nusselt = [row["nusselt"]["diameter"] for row in reading["rows"]]
    assert nusselt == pytest.approx([2.555, 3.724, 7.455], abs=1e-9)
    for row in reading["rows"]:  # each Pr gives the paper's Nu back
        for name, by_reading in row["prandtl"].items():
            value = by_reading["diameter"]
            if value == value:
                assert correlations.correlation(name).single_sphere(
                    row["reynolds"], value) == pytest.approx(row["nusselt"]["diameter"],
                                                             rel=1e-9)
    spreads = {key: verdict["spread"] for key, verdict in reading["verdicts"].items()}
    assert set(spreads) == {f"{name}, {reading}" for name in correlations.names()
                            for reading in ("diameter", "radius")}
    assert min(spreads.values()) > FIG2_PRANDTL_SPREAD  # none: the measured answer
    # Ranz-Marshall's Pr at Re 1 and 10 near air's (0.79, 0.75), not at Re 50 (2.1)
    ranz = reading["verdicts"]["ranz_marshall, diameter"]["prandtl"]
    assert ranz == pytest.approx([0.791, 0.750, 2.126], abs=2e-3)
