"""The fin solution of Eqs. 31-38 and the least-squares g* fit."""
import math

import numpy as np
import pytest

from pyutils.bed_analytical import fin_constants, fin_gradient, fin_profile, fit_morphology


@pytest.mark.parametrize("exponent", ["paper", "exact"])
@pytest.mark.parametrize("biot, morphology", [(2.0, 0.5), (1e-4, 1500.0), (25.0, 0.2)])
def test_profile_solves_eq30_with_the_end_values(exponent, biot, morphology):
    height = 13.0
    y = np.linspace(0.0, height, 2001)
    theta = fin_profile(y, biot, morphology, height, -50.0, 50.0, exponent)
    assert theta[0] == pytest.approx(-50.0) and theta[-1] == pytest.approx(50.0)
    m = biot * morphology if exponent == "paper" else math.sqrt(biot * morphology)
    h = y[1] - y[0]
    second = (theta[2:] - 2 * theta[1:-1] + theta[:-2]) / h ** 2
    assert np.allclose(second, m * m * theta[1:-1], rtol=1e-3, atol=1e-6)
    gradient = fin_gradient(y, biot, morphology, height, -50.0, 50.0, exponent)
    assert np.allclose(gradient[1:-1], (theta[2:] - theta[:-2]) / (2 * h), rtol=1e-3, atol=1e-6)


def test_sinh_form_equals_eq36_with_eq34_35_constants():
    biot, morphology, height = 2.0, 0.5, 13.0
    c1, c2 = fin_constants(biot, morphology, height, -40.0, 60.0)
    y = np.linspace(0, height, 11)
    eq36 = c1 * np.exp(biot * morphology * y) + c2 * np.exp(-biot * morphology * y)
    assert np.allclose(fin_profile(y, biot, morphology, height, -40.0, 60.0), eq36, rtol=1e-12)


def test_large_and_small_decay_limits():
    y = np.linspace(0, 15, 31)
    steep = fin_profile(y, 25.0, 100.0, 15.0, -1.0, 1.0)  # m H = 37500: no overflow
    assert np.all(np.isfinite(steep)) and abs(steep[15]) < 1e-12
    flat = fin_profile(y, 0.0, 1.0, 15.0, -1.0, 1.0)
    assert np.allclose(flat, -1.0 + 2.0 * y / 15.0)


@pytest.mark.parametrize("exponent", ["paper", "exact"])
def test_fit_recovers_morphology_from_noisy_profile(exponent):
    rng = np.random.default_rng(3)
    y = np.linspace(0.5, 12.5, 13)
    truth = 0.5
    theta = fin_profile(y, 2.0, truth, 13.0, -50.0, 50.0, exponent)
    noisy = theta + rng.normal(0.0, 0.5, y.size)
    fit = fit_morphology(y, noisy, 2.0, 13.0, -50.0, 50.0, sigma=np.full(y.size, 0.5),
                         exponent=exponent)
    assert fit.morphology == pytest.approx(truth, rel=0.1)
    assert fit.low < truth < fit.high
    assert not fit.at_bound
    assert fit.rms_residual < 1.0 < fit.rms_residual_linear


def test_fit_of_a_linear_profile_is_flagged_as_undetermined_from_below():
    y = np.linspace(0.5, 12.5, 13)
    theta = -50.0 + 100.0 * y / 13.0
    fit = fit_morphology(y, theta, 1e-4, 13.0, -50.0, 50.0, sigma=np.full(y.size, 0.5))
    assert fit.low == 0.0  # any g* below the upper bound fits
    assert fit.high < 1e4


def test_free_end_fit_separates_edge_jumps_from_curvature():
    """A linear profile with 10 K jumps at both edges: the fixed-end fit invents curvature
    (large g*), the free-end fit finds the straight line (g* at its lower bound)."""
    y = np.linspace(0.5, 12.5, 13)
    theta = -40.0 + 80.0 * y / 13.0
    sigma = np.full(y.size, 0.2)
    fixed = fit_morphology(y, theta, 1e-4, 13.0, -50.0, 50.0, sigma=sigma)
    free = fit_morphology(y, theta, 1e-4, 13.0, -50.0, 50.0, sigma=sigma, free_ends=True)
    assert fixed.morphology > 500
    assert free.low == 0.0 and free.morphology < 10
    assert free.theta_bottom == pytest.approx(-40.0, abs=0.1)
    assert free.theta_top == pytest.approx(40.0, abs=0.1)
    # and a true fin profile with jumps is recovered with its g*
    fin = fin_profile(y, 2.0, 0.5, 13.0, -30.0, 30.0)
    recovered = fit_morphology(y, fin, 2.0, 13.0, -50.0, 50.0, sigma=sigma, free_ends=True)
    assert recovered.morphology == pytest.approx(0.5, rel=1e-3)
