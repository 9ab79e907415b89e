"""The compiled exchange loops against the numpy formulas they replace (pure logic)."""
import numpy as np

from coupling import exchange, kernels


def _scene(seed=4, atoms=40, bed=30):
    rng = np.random.default_rng(seed)
    order = rng.permutation(atoms)  # local index of each atom: LIGGGHTS' shuffled order
    local_of_row = order[:bed].astype(np.int64)
    wall_top, wall_bottom = order[bed:bed + 5].astype(np.int64), order[bed + 5:].astype(np.int64)
    temperature = 300.0 + 100.0 * rng.random(atoms)
    heat_flux = rng.standard_normal(atoms)
    positions = rng.random((atoms, 3))
    written = 300.0 + 100.0 * rng.random(bed)
    capacity = 0.5 + rng.random(bed)
    return locals()


def test_receive_is_the_numpy_exchange():
    s = _scene()
    dt, interval, low, high, wall_capacity = 1e-3, 3e-3, 0.3, 0.7, 0.8
    bed = s["local_of_row"].size
    contact, height = np.empty(bed), np.empty(bed)
    top, bottom = np.empty(bed, np.int64), np.empty(bed, np.int64)
    flux = s["heat_flux"].copy()
    tops, bottoms, wall_top, wall_bottom, total = kernels.receive(
        s["temperature"], flux, dt, s["positions"], s["local_of_row"], s["written"],
        s["capacity"], interval, low, high, s["wall_top"], s["wall_bottom"], wall_capacity,
        400.0, 300.0, contact, height, top, bottom)
    # numpy: first LIGGGHTS' own update Temp += heatFlux dt / (m c_p), then Eq. in exchange
    rows = s["local_of_row"]
    completed = s["temperature"][rows] + s["heat_flux"][rows] * dt / s["capacity"]
    expected = exchange.contact_heat_rate(completed, s["written"], s["capacity"], interval)
    assert np.allclose(contact, expected, rtol=1e-12, atol=1e-9)
    assert abs(total - expected.sum()) < 1e-9
    y = s["positions"][rows, 1]
    assert np.array_equal(height, y)
    assert top[:tops].tolist() == np.flatnonzero(y >= high).tolist()
    assert bottom[:bottoms].tolist() == np.flatnonzero(y <= low).tolist()
    for got, atoms, held in ((wall_top, s["wall_top"], 400.0),
                             (wall_bottom, s["wall_bottom"], 300.0)):
        want = -np.sum(wall_capacity * (s["temperature"][atoms] - held)
                       + s["heat_flux"][atoms] * dt)
        assert abs(got - want) < 1e-9
    touched = np.concatenate([rows, s["wall_top"], s["wall_bottom"]])
    assert np.all(flux[touched] == 0.0)  # cleared: final_integrate must not add it again
    # the run driver (Temp already integrated): no pending flux, heatFlux untouched
    flux = s["heat_flux"].copy()
    kernels.receive(s["temperature"], flux, 0.0, s["positions"], rows, s["written"],
                    s["capacity"], interval, low, high, s["wall_top"], s["wall_bottom"],
                    wall_capacity, 400.0, 300.0, contact, height, top, bottom)
    assert np.array_equal(flux, s["heat_flux"])
    assert np.allclose(contact, exchange.contact_heat_rate(
        s["temperature"][rows], s["written"], s["capacity"], interval), rtol=1e-13)


def test_hold_books_the_heat_of_the_reset_and_send_writes_the_surface():
    rng = np.random.default_rng(7)
    nodes, particles = 6, 12
    state = 300.0 + 50.0 * rng.random((nodes, particles))
    weights = rng.random(nodes)
    unit_state = np.ones(nodes)
    unit_content = float(weights @ unit_state)
    heat_per_content = 2.0 + rng.random(particles)
    rows = np.array([1, 4, 9], dtype=np.int64)
    before = state.copy()
    needed = kernels.hold(state, rows, rows.size, 400.0, weights, unit_state, unit_content,
                          heat_per_content)
    want = np.sum(heat_per_content[rows] * (unit_content * 400.0 - weights @ before[:, rows]))
    assert abs(needed - want) < 1e-9 * abs(want)
    assert np.all(state[:, rows] == 400.0)
    others = np.setdiff1d(np.arange(particles), rows)
    assert np.array_equal(state[:, others], before[:, others])
    # one shared heat per content broadcasts
    state2 = before.copy()
    shared = kernels.hold(state2, rows, 2, 350.0, weights, unit_state, unit_content,
                          np.array([3.0]))
    assert abs(shared - np.sum(3.0 * (unit_content * 350.0 - weights @ before[:, rows[:2]]))) \
        < 1e-9
    # send: surface row into Temp by row, walls held, written kept
    local_of_row = rng.permutation(particles + 3)[:particles].astype(np.int64)
    walls = np.setdiff1d(np.arange(particles + 3), local_of_row)
    temperature, written = np.zeros(particles + 3), np.zeros(particles)
    kernels.send(state[-1], local_of_row, temperature, written, walls[:1], walls[1:], 400.0, 300.0)
    assert np.array_equal(temperature[local_of_row], state[-1])
    assert np.array_equal(written, state[-1])
    assert temperature[walls[0]] == 400.0 and np.all(temperature[walls[1:]] == 300.0)


def test_alpha_rows_and_same():
    out = np.empty(5)
    kernels.alpha_rows(np.array([7.0]), np.array([1], np.int64), 1, np.array([3, 4], np.int64),
                       1, out)
    assert out.tolist() == [7.0, 0.0, 7.0, 0.0, 7.0]
    kernels.alpha_rows(np.arange(5.0), np.zeros(0, np.int64), 0, np.zeros(0, np.int64), 0, out)
    assert out.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    a = np.arange(6, dtype=np.int32)
    assert kernels.same(a, a.copy()) and not kernels.same(a, a[::-1].copy())
