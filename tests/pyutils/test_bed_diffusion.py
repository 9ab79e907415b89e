"""D* from unwrapped y displacements (pyutils.bed_diffusion) against random walks of known D."""
import json

import numpy as np
import pytest

from pyutils import bed_diffusion as bd
from pyutils import bed_sampling


def _walk(diffusivity, samples=120, particles=400, interval=0.5, seed=3):
    """Heights of independent Brownian particles, D [m2 s-1], sampled every ``interval`` s."""
    rng = np.random.default_rng(seed)
    steps = rng.normal(0.0, np.sqrt(2 * diffusivity * interval), (samples - 1, particles))
    start = rng.uniform(0.0, 15.0, particles)
    return np.arange(samples) * interval, np.vstack([start, start + np.cumsum(steps, axis=0)])


def test_known_diffusivity_is_recovered_within_its_error():
    times, heights = _walk(0.04)
    tracker = bd.DisplacementTracker(None)
    for row in heights:
        tracker.add(np.arange(1, heights.shape[1] + 1), row)
    result = bd.self_diffusivity(times, tracker.array(), shear_rate=1.0, diameter=1.0)
    assert result["value"] == pytest.approx(0.04, rel=0.08)
    assert result["standard_error"] < 0.006
    assert abs(result["value"] - 0.04) < 4 * result["standard_error"]
    # units: D* = D / (gamma d^2): half the time at twice the shear rate is the same D*
    scaled = bd.self_diffusivity(times / 2.0, tracker.array(), shear_rate=2.0, diameter=1.0)
    assert scaled["value"] == pytest.approx(result["value"], rel=1e-9)


def test_periodic_box_unwraps_to_the_same_displacements():
    """Wrapped into a box of period 15 (as the Lees-Edwards box is in y), the tracker rebuilds
    the unwrapped displacements exactly, and ids may come in any order."""
    times, heights = _walk(0.04)
    ids = np.arange(1, heights.shape[1] + 1)
    plain, wrapped = bd.DisplacementTracker(None), bd.DisplacementTracker(15.0)
    rng = np.random.default_rng(0)
    for row in heights:
        plain.add(ids, row)
        order = rng.permutation(ids.size)
        wrapped.add(ids[order], np.mod(row, 15.0)[order])
    np.testing.assert_allclose(wrapped.array(), plain.array(), atol=1e-12)
    assert np.any(np.abs(plain.array()) > 1.0)


def test_changed_ids_are_refused():
    tracker = bd.DisplacementTracker(10.0)
    tracker.add([1, 2, 3], [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="ids changed"):
        tracker.add([1, 2], [0.0, 1.0])
    with pytest.raises(ValueError, match="period = -1 is outside"):
        bd.DisplacementTracker(-1.0)


def test_short_window_gives_none():
    times, heights = _walk(0.04, samples=3)
    tracker = bd.DisplacementTracker(None)
    for row in heights:
        tracker.add(np.arange(heights.shape[1]), row)
    assert bd.self_diffusivity(times, tracker.array(), shear_rate=1.0, diameter=1.0) is None


def test_samples_state_round_trip_keeps_the_tracker_and_old_states_load():
    samples = bed_sampling.Samples()
    times, heights = _walk(0.04, samples=5, particles=7)
    for time, row in zip(times, heights):
        samples.add(time, {"conductive": 1.0})
        samples.track(np.arange(7), row, period=15.0)
    state = json.loads(json.dumps(samples.state()))
    again = bed_sampling.Samples.from_state(state)
    np.testing.assert_array_equal(again.displacements.array(), samples.displacements.array())
    assert again.displacements.period == 15.0
    del state["displacements"]  # a checkpoint written before D* was measured
    assert bed_sampling.Samples.from_state(state).displacements is None


def test_diffusive_flux_estimate():
    """q_conv/q_s = phi rho c_p D / lambda = 4 phi D* Pe (Pe = (d/2)^2 gamma rho c_p / lambda)."""
    diameter, gamma, rho, c_p, conductivity, phi, d_star = 1.0, 1.0, 1.0, 2.0, 0.5, 0.6, 0.04
    peclet = (diameter / 2) ** 2 * gamma * rho * c_p / conductivity
    direct = phi * rho * c_p * d_star * gamma * diameter ** 2 / conductivity
    assert bd.diffusive_convective_flux(d_star, phi, peclet) == pytest.approx(direct, rel=1e-12)
