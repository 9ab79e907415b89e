"""parscale against Crank's series for a convectively cooled sphere (paper Appendix 3, Table 6).

Error definition used throughout (as ParScale's "average relative error"): the mean over all
radial nodes and the four output times t = 2, 5, 8, 10 s of |T_num - T_exact| / T_exact, with
T in kelvin.
"""
import numpy as np
import pytest

from parscale import Particles, ParticleHeatSolver
from pyutils.analytical import sphere_cooling_theta

# Table 6
HEAT_CAPACITY, DENSITY, CONDUCTIVITY = 300.0, 1000.0, 1.0
ALPHA, RADIUS, T0, TF = 100.0, 5e-3, 800.0, 300.0
TIMES = (2.0, 5.0, 8.0, 10.0)
BIOT = ALPHA * 2 * RADIUS / CONDUCTIVITY  # paper Eq. 21: 1.0


def table6_error(nodes, scheme="compact4", integrator="exponential", time_step=0.5, **options):
    particles = Particles.create(1, RADIUS, CONDUCTIVITY, DENSITY, HEAT_CAPACITY)
    solver = ParticleHeatSolver(particles, nodes=nodes, scheme=scheme, integrator=integrator,
                                initial_temperature=T0, **options)
    errors = []
    for time in TIMES:
        solver.advance(time - solver.time, time_step, heat_transfer_coefficient=ALPHA,
                       fluid_temperature=TF)
        fourier = particles.fourier(time)[0]
        exact = TF + (T0 - TF) * sphere_cooling_theta(solver.node_radius, fourier, BIOT)
        errors.append(np.abs(solver.temperature[:, 0] - exact) / exact)
    return float(np.mean(errors))


def test_table6_default_scheme_beats_parscale_tenfold_with_25_nodes():
    # ParScale: 1e-5 (paper, Appendix 3). Ours: <= 1e-6 with at most 25 nodes.
    error = table6_error(25)
    assert error <= 1e-6
    assert error == pytest.approx(4.93e-8, rel=0.05)  # measured; a regression moves it


def test_table6_bdf2_in_coupled_stepping_reaches_1e6():
    assert table6_error(25, integrator="bdf2", time_step=2e-3) <= 1e-6


def test_parscale_scheme_cds_error_is_that_of_second_order_differences():
    # ParScale's own Eqs. 42-43: 5e-6 at 25 nodes, consistent with its reported 1e-5
    assert table6_error(25, scheme="cds") == pytest.approx(4.97e-6, rel=0.05)


@pytest.mark.parametrize("scheme, order", [("compact4", 4.0), ("cds", 2.0), ("fv", 2.0)])
def test_spatial_order_of_convergence(scheme, order):
    coarse, fine = table6_error(9, scheme), table6_error(17, scheme)
    observed = np.log(coarse / fine) / np.log(16 / 8)
    assert observed == pytest.approx(order, abs=0.35)


def _time_error(integrator, time_step, **options):
    """Error in the node temperatures at t = 2 s against the exact-in-time solution on the same
    grid, so that only the time discretisation is measured."""
    particles = Particles.create(1, RADIUS, CONDUCTIVITY, DENSITY, HEAT_CAPACITY)

    def run(name, dt, **kw):
        solver = ParticleHeatSolver(particles, nodes=10, integrator=name, initial_temperature=T0,
                                    **kw)
        solver.advance(2.0, dt, heat_transfer_coefficient=ALPHA, fluid_temperature=TF)
        return solver.temperature[:, 0]

    reference = run("exponential", 2.0)
    return float(np.max(np.abs(run(integrator, time_step, **options) - reference)))


@pytest.mark.parametrize("integrator, order, time_step", [
    ("backward_euler", 1, 0.02), ("crank_nicolson", 2, 0.02), ("bdf2", 2, 0.02),
    ("explicit_euler", 1, 0.004)])
def test_temporal_order_of_convergence(integrator, order, time_step):
    coarse = _time_error(integrator, time_step)
    fine = _time_error(integrator, time_step / 2)
    assert np.log2(coarse / fine) == pytest.approx(order, abs=0.15)


def test_exponential_integrator_is_exact_in_time():
    # one step of 2 s against 400 steps: identical to round-off
    assert _time_error("exponential", 2.0 / 400) < 1e-9


@pytest.mark.parametrize("integrator", ["cvode_per_particle", "cvode_banded"])
def test_cvode_matches_exact_in_time_solution(integrator):
    assert _time_error(integrator, 0.1, rtol=1e-10, atol=1e-10) < 2e-6
