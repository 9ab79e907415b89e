"""Batches, fast and general paths, models, limits and bad input."""
import numpy as np
import pytest

from parscale import (DivergenceError, InputError, Particles, ParticleHeatSolver,
                      StabilityError, cooling_curve)
from parscale.integrators import ExplicitEuler
from pyutils.analytical import lumped_cooling_theta, sphere_cooling_mean_theta


@pytest.mark.parametrize("integrator", ["backward_euler", "crank_nicolson", "bdf2"])
def test_general_thomas_path_matches_dense_fast_path(integrator):
    # particles with different radii use the batched Thomas solve; each alone uses the dense
    # inverse with a Sherman-Morrison surface row: both must agree
    radii = np.array([1e-3, 2e-3, 3e-3])
    batch = ParticleHeatSolver(Particles.create(3, radii, 0.5, 2000.0, 900.0), nodes=12,
                               integrator=integrator, initial_temperature=700.0)
    alone = [ParticleHeatSolver(Particles.create(1, r, 0.5, 2000.0, 900.0), nodes=12,
                                integrator=integrator, initial_temperature=700.0) for r in radii]
    alphas = np.array([30.0, 300.0, 3000.0])
    for step in range(20):
        batch.step(0.05, alphas, 300.0 + step, heat_rate=0.01)
        for index, solver in enumerate(alone):
            solver.step(0.05, alphas[index], 300.0 + step, heat_rate=0.01)
    np.testing.assert_allclose(batch.temperature,
                               np.hstack([solver.temperature for solver in alone]), rtol=1e-12)


def test_a_million_particles_step_together():
    count = 1_000_000
    solver = ParticleHeatSolver(Particles.create(count, 5e-3, 1.0, 1000.0, 300.0), nodes=10,
                                initial_temperature=800.0)
    alpha = np.full(count, 100.0)
    alpha[-1] = 0.0  # one insulated particle keeps its heat
    for _ in range(3):
        solver.step(0.1, alpha, 300.0)
    single = ParticleHeatSolver(Particles.create(1, 5e-3, 1.0, 1000.0, 300.0), nodes=10,
                                initial_temperature=800.0)
    for _ in range(3):
        single.step(0.1, 100.0, 300.0)
    np.testing.assert_allclose(solver.temperature[:, 0], single.temperature[:, 0], rtol=1e-13)
    np.testing.assert_allclose(solver.temperature[:, -1], 800.0, rtol=1e-13)
    assert solver.state.shape == (9, count) and solver.state.flags.c_contiguous


@pytest.mark.parametrize("biot", [1e-3, 1e-2])
def test_lumped_model_within_half_percent_of_1d_for_small_biot(biot):
    fourier = np.linspace(0, 2.0 / (1.5 * biot), 41)  # until theta ~ exp(-2)
    one_d = sphere_cooling_mean_theta(fourier, biot)
    lumped = cooling_curve(biot, fourier, scheme="lumped", steps_per_unit_fourier=20)
    np.testing.assert_allclose(lumped, lumped_cooling_theta(fourier, biot), rtol=1e-10)
    assert np.max(np.abs(lumped - one_d) / one_d) < 5e-3


def test_lumped_model_fails_at_biot_one():
    fourier = np.linspace(0, 1.0, 11)
    deviation = np.abs(cooling_curve(1.0, fourier, scheme="lumped") -
                       sphere_cooling_mean_theta(fourier, 1.0)) / sphere_cooling_mean_theta(fourier, 1.0)
    assert np.max(deviation) > 0.05


def test_cooling_curve_matches_crank_mean():
    fourier = np.array([0.0, 0.1, 0.5, 1.0, 2.0])
    np.testing.assert_allclose(cooling_curve(2.0, fourier), sphere_cooling_mean_theta(fourier, 2.0),
                               rtol=1e-6)


def test_explicit_euler_refuses_a_step_past_its_limit():
    particles = Particles.create(1, 5e-3, 1.0, 1000.0, 300.0)
    solver = ParticleHeatSolver(particles, nodes=10, integrator="explicit_euler",
                                initial_temperature=800.0)
    limit = solver.integrator.stable_time_step(solver._kappa[0], 0.5)
    solver.advance(50 * limit, 0.999 * limit, heat_transfer_coefficient=100.0,
                   fluid_temperature=300.0)
    assert 300.0 < solver.mean_temperature[0] < 800.0
    with pytest.raises(StabilityError, match="stability limit"):
        solver.step(1.01 * limit, heat_transfer_coefficient=100.0, fluid_temperature=300.0)


def test_unchecked_explicit_euler_diverges_with_a_message_not_nan():
    particles = Particles.create(1, 5e-3, 1.0, 1000.0, 300.0)
    solver = ParticleHeatSolver(particles, nodes=10, integrator="explicit_euler",
                                check_stability=False, initial_temperature=800.0)
    limit = solver.integrator.stable_time_step(solver._kappa[0], 0.5)
    with pytest.raises(DivergenceError, match="stability"):
        solver.advance(2000 * limit, 1.5 * limit, heat_transfer_coefficient=100.0,
                       fluid_temperature=300.0)
    assert np.all(np.isfinite(solver.state))  # the last good state is kept


@pytest.mark.parametrize("scheme", ["cds", "compact4"])
@pytest.mark.parametrize("alpha", [0.0, 2000.0])
def test_explicit_limit_separates_stable_from_unstable_steps(scheme, alpha):
    particles = Particles.create(1, 5e-3, 1.0, 1000.0, 300.0)
    noisy = 800.0 + np.random.default_rng(1).uniform(-1, 1, (12, 1))  # excites every mode

    def final_deviation(fraction):
        solver = ParticleHeatSolver(particles, nodes=12, scheme=scheme,
                                    integrator="explicit_euler", check_stability=False,
                                    initial_temperature=noisy)
        limit = solver.integrator.stable_time_step(solver._kappa[0], alpha * 5e-3 / 1.0)
        try:
            solver.advance(3000 * limit, fraction * limit, heat_transfer_coefficient=alpha,
                           fluid_temperature=800.0, heat_rate=0.0)
        except DivergenceError:
            return np.inf
        return float(np.max(np.abs(solver.temperature - 800.0)))

    # just below the computed limit the noise decays, just above it the top mode grows
    assert final_deviation(0.98) < 1.0
    assert final_deviation(1.05) == np.inf


@pytest.mark.parametrize("field, kwargs", [
    ("radius", dict(radius=-1e-3)), ("radius", dict(radius=0.0)),
    ("conductivity", dict(conductivity=float("nan"))),
    ("density", dict(density=[1.0, 2.0, 3.0])),
])
def test_bad_particles_name_the_field(field, kwargs):
    values = dict(radius=1e-3, conductivity=1.0, density=1000.0, heat_capacity=500.0)
    values.update(kwargs)
    with pytest.raises(InputError, match=field):
        Particles.create(2, **values)


def test_bad_solver_input_names_the_field():
    particles = Particles.create(2, 1e-3, 1.0, 1000.0, 500.0)
    with pytest.raises(InputError, match="nodes"):
        ParticleHeatSolver(particles, nodes=2)
    with pytest.raises(InputError, match="scheme"):
        ParticleHeatSolver(particles, scheme="spectral")
    with pytest.raises(InputError, match="integrator"):
        ParticleHeatSolver(particles, integrator="rk4")
    solver = ParticleHeatSolver(particles)
    with pytest.raises(InputError, match="heat_transfer_coefficient"):
        solver.step(0.1, heat_transfer_coefficient=[1.0, -1.0])
    with pytest.raises(InputError, match="fluid_temperature"):
        solver.step(0.1, fluid_temperature=[300.0, 300.0, 300.0])
    with pytest.raises(InputError, match="time_step"):
        solver.step(float("nan"))
    assert solver.steps == 0


@pytest.mark.parametrize("scheme, nodes", [("compact4", 3), ("compact4", 10), ("cds", 10),
                                           ("fv", 10), ("lumped", 1)])
def test_outputs_agree_with_the_node_temperatures(scheme, nodes):
    from pyutils.analytical import sphere_cooling_theta

    particles = Particles.create(2, 5e-3, 1.0, 1000.0, 300.0)
    solver = ParticleHeatSolver(particles, nodes=nodes, scheme=scheme, initial_temperature=800.0)
    solver.advance(5.0, 0.01, heat_transfer_coefficient=100.0, fluid_temperature=300.0)
    temperature = solver.temperature
    np.testing.assert_array_equal(solver.centre_temperature, temperature[0])
    np.testing.assert_array_equal(solver.surface_temperature, temperature[-1])
    if scheme != "lumped":  # the centre is where the sphere is hottest: Crank at r = 0
        exact = 300 + 500 * sphere_cooling_theta(0.0, particles.fourier(5.0)[0], 1.0)
        assert solver.centre_temperature[0] == pytest.approx(exact, rel=0.02 if nodes == 3
                                                             else 2e-4)
