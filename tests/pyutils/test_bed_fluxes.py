"""Flux definitions (Eqs. 9-15) and statistics on hand-made inputs."""
import math

import numpy as np
import pytest

from pyutils import bed_fluxes as bf


def test_overlap_area_and_contact_heat_rate_eq10():
    # two unit spheres at distance 0.9: a^2 = 0.25 - 0.45^2 = 0.0475
    area = bf.overlap_area(0.9, 0.5, 0.5)
    assert area == pytest.approx(math.pi * 0.0475)
    assert bf.overlap_area(1.01, 0.5, 0.5) == 0.0
    q = bf.contact_heat_rate(area, 310.0, 300.0, 2.0)
    assert q == pytest.approx(2 * 2.0 * math.sqrt(math.pi * 0.0475) * 10.0)


def test_find_contacts_across_the_periodic_boundary_only_in_x_and_z():
    x = np.array([[0.1, 5.0, 2.0], [9.3, 5.0, 2.0],  # x-periodic pair, distance 0.8
                  [5.0, 0.2, 2.0], [5.0, 9.6, 2.0],  # would touch only if y wrapped
                  [5.0, 5.0, 5.0], [5.0, 5.9, 5.0]])  # plain pair
    contacts = bf.find_contacts(x, np.full(6, 0.5), [9.4, 10.0, 10.0])
    pairs = sorted(zip(contacts.first.tolist(), contacts.second.tolist()))
    assert pairs == [(0, 1), (4, 5)]
    index = pairs.index((0, 1))
    order = np.argsort(contacts.first)
    assert contacts.separation[order][index][0] == pytest.approx(-0.2)


def test_conductive_flux_of_a_vertical_chain_points_down_the_gradient():
    # 3 spheres stacked in y, hotter on top, contacts at distance 0.9
    x = np.array([[1.0, 1.0, 1.0], [1.0, 1.9, 1.0], [1.0, 2.8, 1.0]])
    T = np.array([300.0, 310.0, 320.0])
    contacts = bf.find_contacts(x, np.full(3, 0.5), [5.0, 5.0, 5.0])
    q = bf.conductive_flux(contacts, x, T, 1.0, (0.0, 5.0), volume=25.0)
    per_contact = 2 * math.sqrt(math.pi * 0.0475) * 10.0 * 0.9
    assert q[1] == pytest.approx(-2 * per_contact / 25.0)
    assert q[0] == pytest.approx(0.0) and q[2] == pytest.approx(0.0)
    # region (0, 2.0) holds particles 0 and 1: their contact counts under both rules; the
    # contact 1-2 has its midpoint at 2.35, outside, and particle 2 is outside too
    for rule in bf.CONTACT_RULES:
        q_low = bf.conductive_flux(contacts, x, T, 1.0, (0.0, 2.0), volume=25.0, rule=rule)
        assert q_low[1] == pytest.approx(-per_contact / 25.0)
    # region (0, 1.8): only particle 0 inside; the midpoint rule still counts contact 0-1
    assert np.array_equal(bf.conductive_flux(contacts, x, T, 1.0, (0.0, 1.8), 25.0), np.zeros(3))
    assert bf.conductive_flux(contacts, x, T, 1.0, (0.0, 1.8), volume=25.0,
                              rule="midpoint")[1] == pytest.approx(-per_contact / 25.0)


def test_a_held_neighbour_counts_only_under_the_midpoint_rule():
    # particle 0 held (centre at y = 1.0 <= y_low = 1.2, region C), 1 and 2 in B at T_f:
    # contact 0-1 has its midpoint at 1.45, inside B; B itself conducts nothing
    x = np.array([[1.0, 1.0, 1.0], [1.0, 1.9, 1.0], [1.0, 2.8, 1.0]])
    T = np.array([280.0, 300.0, 300.0])
    contacts = bf.find_contacts(x, np.full(3, 0.5), [5.0, 5.0, 5.0])
    region = (1.2, 4.0)
    assert np.array_equal(bf.conductive_flux(contacts, x, T, 1.0, region, 25.0), np.zeros(3))
    per_contact = 2 * math.sqrt(math.pi * 0.0475) * 20.0 * 0.9
    midpoint = bf.conductive_flux(contacts, x, T, 1.0, region, 25.0, rule="midpoint")
    assert midpoint[1] == pytest.approx(-per_contact / 25.0)
    # ``free`` drops a particle of B from the sum (e.g. a wall sphere whose centre is in B)
    free = np.array([True, True, False])
    T_free = np.array([280.0, 300.0, 320.0])
    assert np.array_equal(bf.conductive_flux(contacts, x, T_free, 1.0, region, 25.0, free=free),
                          np.zeros(3))
    with pytest.raises(ValueError, match="rule = 'centre' is not one of the allowed values "
                                         "'both_in_region', 'midpoint'"):
        bf.conductive_flux(contacts, x, T, 1.0, region, 25.0, rule="centre")


def random_overlapping_packing(seed=3, count=300, box=(6.0, 15.0, 6.0), growth=1.2):
    """An amorphous contact network like a sheared-bed snapshot (d = 1): random sequential
    addition of non-overlapping unit spheres in a box periodic in x and z (phi = 0.3), then
    every radius grown by ``growth`` so that neighbours overlap (delta/d up to 0.17)."""
    rng = np.random.default_rng(seed)
    size = np.array(box)
    placed = []
    while len(placed) < count:
        trial = rng.uniform([0, 0.5, 0], size - [0, 0.5, 0])
        if placed:
            d = np.array(placed) - trial
            d[:, [0, 2]] -= size[[0, 2]] * np.round(d[:, [0, 2]] / size[[0, 2]])
            if np.min(np.einsum("ij,ij->i", d, d)) < 1.0:
                continue
        placed.append(trial)
    return np.array(placed), np.full(count, 0.5 * growth), size


def test_isothermal_b_conducts_nothing_on_a_random_packing_but_the_midpoint_rule_does():
    """The region-B floor (issue 10 item 2): A (top 1 d) at 310 K, C (bottom 1 d) at 290 K,
    every particle of B at T_f = 300 K. Both-in-B: q_cond = 0 exactly; midpoint: > 0 from the
    contacts of held and free particles at B's edges (0.12-0.22 of q_s on real beds)."""
    x, radii, size = random_overlapping_packing()
    region = (1.0, 14.0)
    T = np.full(len(x), 300.0)
    T[x[:, 1] >= region[1]] = 310.0
    T[x[:, 1] <= region[0]] = 290.0
    contacts = bf.find_contacts(x, radii, size)
    assert len(contacts) > 300  # a real network, not a handful of pairs
    volume = (region[1] - region[0]) * size[0] * size[2]
    q_s = bf.reference_flux(1.0, 20.0 / 15.0)
    both = bf.conductive_flux(contacts, x, T, 1.0, region, volume)
    midpoint = bf.conductive_flux(contacts, x, T, 1.0, region, volume, rule="midpoint")
    assert np.array_equal(both, np.zeros(3))
    assert midpoint[1] / q_s > 0.01  # heat flows down (sign of q_s), a visible floor
    # with a linear field across B both rules see conduction, the midpoint rule more of it
    linear = 290.0 + 20.0 * x[:, 1] / 15.0
    both_linear = bf.conductive_flux(contacts, x, linear, 1.0, region, volume)[1] / q_s
    midpoint_linear = bf.conductive_flux(contacts, x, linear, 1.0, region, volume,
                                         rule="midpoint")[1] / q_s
    assert 0 < both_linear < midpoint_linear


def test_convective_flux_removes_drift_and_ignores_the_temperature_origin():
    rng = np.random.default_rng(1)
    n = 200
    x = np.column_stack([rng.uniform(0, 5, n), rng.uniform(0, 10, n), rng.uniform(0, 5, n)])
    v = rng.normal(0, 1, (n, 3))
    T = 300 + 5 * (x[:, 1] - 5) + rng.normal(0, 1, n)
    m = np.full(n, 2.0)
    base = bf.convective_flux(m, 3.0, T, v, x, (2.0, 8.0), 6 * 25)
    shifted = bf.convective_flux(m, 3.0, T + 1000.0, v + [0, 0.7, 0], x, (2.0, 8.0), 6 * 25)
    assert np.allclose(base.flux, shifted.flux)
    inside = (x[:, 1] > 2) & (x[:, 1] < 8)
    assert base.count == inside.sum()
    vd = v[inside].mean(axis=0)
    expected = (2 * 3 * T[inside][:, None] * (v[inside] - vd)).sum(axis=0) / 150
    assert np.allclose(base.flux, expected)
    assert np.allclose(base.drift, vd * (2 * 3 * T[inside]).sum() / 150)


def test_transferred_rate_reference_flux_and_number_weighting():
    x = np.array([[0, 1.0, 0], [0, 5.0, 0], [0, 9.0, 0]])
    Q = bf.transferred_heat_rate(np.array([400.0, 360.0, 300.0]), 350.0, 2.0, math.pi, x,
                                 (2.0, 8.0))
    assert Q == pytest.approx(2.0 * math.pi * 10.0)
    assert bf.reference_flux(0.5, 100.0 / 13.0) == pytest.approx(-50.0 / 13.0)
    assert bf.number_weighted_mean([1.0, 3.0], [1, 3]) == pytest.approx(2.5)


def test_batch_means_standard_error_of_a_correlated_series():
    rng = np.random.default_rng(7)
    n, rho = 20000, 0.9
    noise = rng.normal(0, 1, n)
    x = np.empty(n)
    x[0] = 0
    for i in range(1, n):
        x[i] = rho * x[i - 1] + noise[i]
    average = bf.batch_means(x + 5.0, batches=20)
    # exact: sigma^2/(1-rho^2) * (1+rho)/(1-rho) / n for the AR(1) mean
    exact = math.sqrt(1 / (1 - rho ** 2) * (1 + rho) / (1 - rho) / n)
    assert average.mean == pytest.approx(5.0, abs=4 * exact)
    assert average.standard_error == pytest.approx(exact, rel=0.4)


def test_steady_state_detector_finds_the_end_of_a_transient():
    rng = np.random.default_rng(2)
    t = np.arange(2000)
    series = 10.0 * np.exp(-t / 100.0) + rng.normal(0, 0.2, t.size)
    start = bf.steady_state_start(series)
    assert 250 < start < 700
    assert abs(bf.relative_drift(series[start:])) < 0.2


def test_mean_profile_bins():
    centres, means, counts = bf.mean_profile([0.5, 0.6, 1.5, 3.5], [1, 3, 5, 7], [0, 1, 2, 3])
    assert np.allclose(centres, [0.5, 1.5, 2.5])
    assert means[0] == 2 and means[1] == 5 and np.isnan(means[2])
    assert list(counts) == [2, 1, 0]
