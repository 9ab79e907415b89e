"""The pass/fail rules of the paper comparisons (pyutils.paper_checks), each on both sides of its
tolerance ([checks] of pyutils/data/forgber2017.toml)."""
import math

import pytest

from pyutils import paper_checks as checks

TOL = checks.TOLERANCES


def test_the_tolerances_are_the_files():
    assert TOL["slope_standard_errors"] == 3.0 and TOL["slope_floor"] == 0.3
    assert TOL["onset_decades"] == 0.5 and TOL["same_standard_errors"] == 2.0


def test_slopes():
    # the floor 0.3 holds for small errors, 3 s.e. for large ones
    assert checks.slope_agrees(1.71, 0.01, 2.0) and not checks.slope_agrees(1.69, 0.01, 2.0)
    assert checks.slope_agrees(1.45, 0.2, 2.0) and not checks.slope_agrees(1.35, 0.2, 2.0)
    assert checks.slope_below(1.99, 2.0) and not checks.slope_below(2.0, 2.0)
    # the sharper alternatives: no floor; below by 2 s.e.
    assert checks.slope_agrees(1.7, 0.1, 2.0, floor=False) \
        and not checks.slope_agrees(1.71, 0.01, 2.0, floor=False)
    assert checks.slope_below(1.79, 2.0, 0.1) and not checks.slope_below(1.81, 2.0, 0.1)
    # no floor for a contact law's slope two: 2 s.e.
    assert checks.near_slope(1.9, 0.06) and not checks.near_slope(1.86, 0.06)
    assert not checks.near_slope(1.46, 0.05)  # Eq. 10's measured slope (issue 21)


def test_onsets():
    assert checks.onset_agrees(3.1e-2, 1e-2) and not checks.onset_agrees(3.3e-2, 1e-2)
    assert checks.onset_agrees(0.32, 1.0) and not checks.onset_agrees(0.31, 1.0)
    assert not checks.onset_agrees(math.nan, 1.0)


def test_ratios_of_fig14():
    assert checks.little_influence(0.5) and checks.little_influence(2.0)
    assert not checks.little_influence(0.49) and not checks.little_influence(2.01)
    assert checks.orders_of_magnitude(10 ** 2.5) and checks.orders_of_magnitude(10 ** 3.5)
    assert not checks.orders_of_magnitude(10 ** 2.49) and not checks.orders_of_magnitude(0.0)
    assert checks.strong_growth(3.0) and not checks.strong_growth(2.99)
    assert checks.strong_growth(5.0, 1.0) and not checks.strong_growth(5.0, 1.01)


def test_same_within_errors():
    # combined s.e. of 3 and 4 is 5: a difference of 9.9 is within 2 of them, 10 is not
    assert checks.combined_z(10.0, 3.0, 0.1, 4.0) == pytest.approx(9.9 / 5)
    assert checks.same_within_errors(10.0, 3.0, 0.1, 4.0)
    assert not checks.same_within_errors(10.0, 3.0, 0.0, 4.0)
    assert not checks.same_within_errors(1.0, 0.0, 1.1, 0.0)  # no errors: never "the same"


def test_fig15b_fig11_fig10():
    assert checks.comparable(0.5) and checks.comparable(2.0) and not checks.comparable(2.1)
    assert checks.minimum_agrees(0.60, 3.4, 0.58, 10.0)
    assert not checks.minimum_agrees(0.62, 9.0, 0.58, 10.0)  # 0.04 from the paper's phi
    assert not checks.minimum_agrees(0.58, 3.3, 0.58, 10.0)  # below a third of tenfold
    assert checks.softer_ratio_agrees(1.1, 1.5) and checks.softer_ratio_agrees(3.0, 1.5)
    assert not checks.softer_ratio_agrees(1.09, 1.5) and not checks.softer_ratio_agrees(3.01, 1.5)
    assert checks.flat(0.5) and not checks.flat(2.01)


def test_fig15_collapse():
    assert checks.collapses(0.5, 1.0) and not checks.collapses(0.51, 1.0)
    assert not checks.collapses(math.nan, 1.0)


def test_fig56_morphology():
    assert checks.morphology_agrees(750.0, 1500.0) and checks.morphology_agrees(3000.0, 1500.0)
    assert not checks.morphology_agrees(749.0, 1500.0) and not checks.morphology_agrees(3001.0, 1500.0)
    assert not checks.morphology_agrees(math.nan, 0.5) and not checks.morphology_agrees(0.0, 0.5)
