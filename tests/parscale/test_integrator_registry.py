"""Integrators register themselves (parscale.integrators.REGISTRY): adding one is one class.

A tiny test-only integrator, written from scratch here (backward Euler with a dense solve per
particle), is registered by defining it and is then usable by the solver, the case file and the
CLI without any other edit; it agrees with the built-in backward Euler to round-off."""
import numpy as np
import pytest

from parscale import INTEGRATORS, Particles, ParticleHeatSolver
from parscale import integrators
from parscale.case import Case
from parscale.errors import InputError
from parscale.integrators import (REGISTRY, Integrator, chart_markers, integrator_class,
                                  one_step_integrators)


def test_the_built_in_integrators_and_their_registered_properties():
    assert tuple(INTEGRATORS) == ("bdf2", "backward_euler", "crank_nicolson", "explicit_euler",
                                  "exponential", "cvode_per_particle", "cvode_banded")
    assert INTEGRATORS[0] == integrators.DEFAULT_INTEGRATOR and "bdf2" in INTEGRATORS
    assert one_step_integrators() == ("backward_euler", "crank_nicolson", "exponential")
    assert chart_markers() == {"backward_euler": "v", "crank_nicolson": "s", "bdf2": "o",
                               "explicit_euler": "x", "exponential": "*",
                               "cvode_per_particle": "P", "cvode_banded": "D"}
    for name, cls in REGISTRY.items():
        assert cls.name == name and issubclass(cls, Integrator)
    assert integrator_class("bdf2") is integrators.BDF2
    with pytest.raises(InputError, match="unknown integrator 'rk4'; allowed: bdf2, "
                                         "backward_euler"):
        integrator_class("rk4")


@pytest.fixture
def dense_backward_euler():
    """Registered by its definition; forgotten after the test."""

    class DenseBackwardEuler(Integrator):
        """(I - dt kappa (M^-1 K - Bi_R M^-1 c_b e e^T)) y' = y + dt kappa M^-1 c_b e s."""

        name, order, one_step, marker = "test_dense_backward_euler", 1, True, "1"

        def step(self, state, time_step, kappa, biot_radius, source):
            new = np.empty_like(state)
            identity = np.eye(self.size)
            for p in range(state.shape[1]):
                dt_kappa = time_step * kappa[p]
                matrix = identity - dt_kappa * (
                    self.operator - biot_radius[p] * np.outer(self.boundary_vector, self.last))
                new[:, p] = np.linalg.solve(
                    matrix, state[:, p] + dt_kappa * self.boundary_vector * source[p])
            return new, time_step * (source - biot_radius * new[-1])

    yield DenseBackwardEuler
    REGISTRY.pop(DenseBackwardEuler.name)


def test_a_registered_integrator_is_offered_everywhere(dense_backward_euler, tmp_path):
    name = dense_backward_euler.name
    assert name in INTEGRATORS and INTEGRATORS[-1] == name  # the live list, appended
    assert name in one_step_integrators() and chart_markers()[name] == "1"
    particles = Particles.create(3, radius=[4e-3, 5e-3, 6e-3], conductivity=1.0,
                                 density=1000.0, heat_capacity=300.0)
    solvers = {}
    for integrator in ("backward_euler", name):
        solver = ParticleHeatSolver(particles, nodes=12, integrator=integrator,
                                    initial_temperature=800.0)
        solver.advance(2.0, 0.05, heat_transfer_coefficient=[50.0, 100.0, 200.0],
                       fluid_temperature=300.0, heat_rate=0.01)
        solvers[integrator] = solver
    reference, new = solvers["backward_euler"], solvers[name]
    assert np.max(np.abs(reference.surface_temperature - 800.0)) > 50.0  # it did cool
    np.testing.assert_allclose(new.surface_temperature, reference.surface_temperature,
                               rtol=1e-11)
    np.testing.assert_allclose(new.boundary_heat, reference.boundary_heat, rtol=1e-9)
    # the case file's integrator.name takes it too
    data = {"initial_temperature": 800.0, "end_time": 1.0, "output_times": [1.0],
            "particles": {"count": 1, "radius": 5e-3, "conductivity": 1.0, "density": 1000.0,
                          "heat_capacity": 300.0},
            "grid": {"nodes": 8}, "integrator": {"name": name, "time_step": 0.1},
            "surface": {"heat_transfer_coefficient": 100.0, "fluid_temperature": 300.0}}
    assert Case.from_dict(data).integrator == name


def test_a_second_class_with_a_registered_name_is_refused():
    with pytest.raises(ValueError, match="integrator 'bdf2' is already registered"):
        type("Again", (Integrator,), {"name": "bdf2"})
    assert REGISTRY["bdf2"] is integrators.BDF2
