"""Heat bookkeeping: the change of stored heat equals the integrated boundary heat."""
import numpy as np
import pytest

from parscale import Particles, ParticleHeatSolver, discretisation

COUNT = 6


def _varying_run(scheme, integrator, steps=40, uniform=False, time_step=0.01):
    rng = np.random.default_rng(7)
    radius = 2e-3 if uniform else rng.uniform(1e-3, 4e-3, COUNT)
    particles = Particles.create(COUNT, radius, rng.uniform(0.2, 2.0, COUNT) if not uniform
                                 else 0.5, 2500.0, 800.0)
    solver = ParticleHeatSolver(particles, nodes=8, scheme=scheme, integrator=integrator,
                                initial_temperature=rng.uniform(300, 900, COUNT))
    before = solver.stored_heat.copy()
    for _ in range(steps):  # alpha, T_f and Q change every step, as in coupled stepping
        solver.step(time_step, heat_transfer_coefficient=rng.uniform(0, 500, COUNT),
                    fluid_temperature=rng.uniform(300, 900, COUNT),
                    heat_rate=rng.normal(0, 0.05, COUNT))
    return solver, solver.stored_heat - before


@pytest.mark.parametrize("scheme", ["compact4", "fv", "lumped"])
@pytest.mark.parametrize("integrator", ["backward_euler", "crank_nicolson", "bdf2",
                                        "explicit_euler", "exponential"])
@pytest.mark.parametrize("uniform", [True, False])
def test_stored_heat_change_equals_boundary_heat(scheme, integrator, uniform):
    time_step = 1e-3 if integrator == "explicit_euler" else 0.01  # within its stability limit
    solver, change = _varying_run(scheme, integrator, uniform=uniform, time_step=time_step)
    scale = np.max(np.abs(solver.stored_heat))
    np.testing.assert_allclose(change, solver.boundary_heat, rtol=0, atol=1e-13 * scale)
    assert np.all(np.abs(change) > 1e-6 * scale)  # heat really moved


def test_parscale_cds_balance_misses_a_surface_fraction_h_squared():
    # ParScale's ghost-node Robin row conserves heat through a surface 4 pi R^2 (1 - h^2):
    # exactly that fraction of the boundary heat arrives in the stored heat.
    solver, change = _varying_run("cds", "bdf2")
    h = 1.0 / (8 - 1)
    scale = np.max(np.abs(solver.stored_heat))
    np.testing.assert_allclose(change, (1 - h**2) * solver.boundary_heat, rtol=0,
                               atol=1e-13 * scale)
    assert np.all(np.abs(change - solver.boundary_heat) > 1e-3 * np.abs(change))


def test_fluid_heat_plus_contact_heat_is_boundary_heat():
    particles = Particles.create(2, 3e-3, 1.0, 1000.0, 1000.0)
    solver = ParticleHeatSolver(particles, nodes=6, initial_temperature=500.0)
    for _ in range(10):
        solver.step(0.05, heat_transfer_coefficient=[50.0, 0.0], fluid_temperature=300.0,
                    heat_rate=[0.2, -0.1])
    np.testing.assert_allclose(solver.boundary_heat - solver.fluid_heat, [0.2 * 0.5, -0.1 * 0.5],
                               rtol=1e-12)
    assert abs(solver.fluid_heat[1]) < 1e-15
    assert solver.fluid_heat[0] < -0.05  # the hot particle lost heat to the fluid


def test_uniform_temperature_has_the_exact_volume_average():
    for scheme in ("compact4", "fv", "lumped"):
        grid = discretisation(scheme, 11)
        assert grid.uniform_content == pytest.approx(1.0 / 3.0, rel=1e-14)
