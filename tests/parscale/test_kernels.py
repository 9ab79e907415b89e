"""The compiled one-pass implicit step (parscale.kernels) against the numpy reference path."""
import numpy as np
import pytest

from parscale import DivergenceError, InputError, Particles, ParticleHeatSolver, kernels

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")

COUNT = 1300  # not a multiple of the block: a partial last block


@pytest.fixture(params=[False, True], ids=["serial", "parallel"])
def parallel(request, monkeypatch):
    """Run a test on the single-threaded kernel and on the parallel one (threshold 0: every
    state takes the prange block loop, as states above kernels.PARALLEL_BYTES do)."""
    monkeypatch.setattr(kernels, "PARALLEL_BYTES", 0 if request.param else 10**18)
    monkeypatch.setattr(kernels, "ADAPTIVE", False)  # the mode asked for, not the faster one
    return request.param


def _advanced_blocks(count, failing, parallel):
    """Blocks a step advances when block ``failing`` diverges: single-threaded the blocks
    before it; parallel (kernels.WORK_CHUNKS contiguous chunks of blocks, dealt out to the
    threads) every block but the failing one and the later blocks of its own chunk."""
    total = -(-count // kernels.BLOCK)
    chunks = min(kernels.WORK_CHUNKS, total) if parallel and kernels.CHUNKS > 1 else 1
    advanced = []
    for c in range(chunks):
        first, stop = c * total // chunks, (c + 1) * total // chunks
        advanced += range(first, min(stop, failing) if first <= failing < stop else stop)
    return advanced


def _columns(blocks, count):
    mask = np.zeros(count, dtype=bool)
    for k in blocks:
        mask[k * kernels.BLOCK:(k + 1) * kernels.BLOCK] = True
    return mask


def _pair(scheme, integrator, uniform, nodes=10, count=COUNT, seed=11):
    rng = np.random.default_rng(seed)
    radius = 2e-3 if uniform else rng.uniform(1e-3, 4e-3, count)
    conductivity = 0.5 if uniform else rng.uniform(0.2, 2.0, count)
    particles = Particles.create(count, radius, conductivity, 2500.0, 800.0)
    initial = rng.uniform(300.0, 900.0, count)
    compiled, reference = (ParticleHeatSolver(particles, nodes=nodes, scheme=scheme,
                                              integrator=integrator, initial_temperature=initial)
                           for _ in range(2))
    reference.integrator.compiled = False
    assert compiled.compiled and not reference.compiled
    return compiled, reference, rng


def _surface(rng, count, step):
    """alpha, T_f, Q as the coupling gives them: arrays, scalars, some alpha = 0, Q absent."""
    alpha = rng.uniform(0.0, 500.0, count)
    alpha[::7] = 0.0
    fluid = rng.uniform(300.0, 900.0, count) if step % 2 else 450.0
    heat = rng.normal(0.0, 0.05, count) if step % 3 else 0.0
    return alpha, fluid, heat


@pytest.mark.parametrize("scheme", ["compact4", "cds", "fv", "lumped"])
@pytest.mark.parametrize("integrator", ["bdf2", "backward_euler", "crank_nicolson"])
@pytest.mark.parametrize("uniform", [True, False])
def test_compiled_step_matches_numpy_path(scheme, integrator, uniform):
    compiled, reference, rng = _pair(scheme, integrator, uniform)
    for step in range(14):
        time_step = 0.01 if step < 8 else 0.03  # a step-size change restarts BDF2
        surface = _surface(rng, COUNT, step)
        compiled.step(time_step, *surface)
        reference.step(time_step, *surface)
    scale = np.max(np.abs(reference.state))
    np.testing.assert_allclose(compiled.state, reference.state, rtol=0, atol=1e-12 * scale)
    heat_scale = np.max(np.abs(reference.boundary_heat))
    np.testing.assert_allclose(compiled.boundary_heat, reference.boundary_heat, rtol=0,
                               atol=1e-12 * heat_scale)
    np.testing.assert_allclose(compiled.fluid_heat, reference.fluid_heat, rtol=0,
                               atol=1e-12 * heat_scale)
    np.testing.assert_allclose(compiled.surface_heat_rate, reference.surface_heat_rate,
                               rtol=1e-10, atol=1e-12 * np.max(np.abs(reference.surface_heat_rate)))


@pytest.mark.parametrize("nodes", [3, 4, 25])
@pytest.mark.parametrize("uniform", [True, False])
def test_small_and_large_grids_match(nodes, uniform):
    compiled, reference, rng = _pair("compact4", "bdf2", uniform, nodes=nodes, count=37)
    for step in range(6):
        surface = _surface(rng, 37, step)
        compiled.step(0.02, *surface)
        reference.step(0.02, *surface)
    np.testing.assert_allclose(compiled.state, reference.state, rtol=0,
                               atol=1e-12 * np.max(np.abs(reference.state)))


@pytest.mark.parametrize("integrator", ["bdf2", "backward_euler", "crank_nicolson"])
@pytest.mark.parametrize("uniform", [True, False])
def test_integrator_interface_matches_numpy_path(integrator, uniform):
    # Integrator.step(state, dt, kappa, Bi_R, source), as the benchmarks call it
    compiled, reference, rng = _pair("compact4", integrator, uniform)
    state_c = state_r = compiled.state
    kappa = compiled._kappa
    for step in range(5):
        biot = rng.uniform(0.0, 3.0, COUNT)
        source = biot * rng.uniform(300.0, 900.0, COUNT)
        state_c, flux_c = compiled.integrator.step(state_c, 0.05, kappa, biot, source)
        state_r, flux_r = reference.integrator.step(state_r, 0.05, kappa, biot, source)
        state_c, state_r = state_c.copy(), state_r.copy()
        np.testing.assert_allclose(state_c, state_r, rtol=1e-12)
        np.testing.assert_allclose(flux_c, flux_r, rtol=0,
                                   atol=1e-12 * np.max(np.abs(0.05 * source)))


def test_a_rejected_step_changes_nothing(parallel):
    # bad input found inside the kernel: the state, the heat and BDF2's history stay as they
    # were, so the run continues exactly as if the call had not been made
    compiled, _, rng = _pair("compact4", "bdf2", True)
    twin, _, _ = _pair("compact4", "bdf2", True)
    surfaces = [_surface(rng, COUNT, step) for step in range(6)]
    _step_alike(surfaces[:3], compiled, twin)
    state, booked = compiled.state.copy(), compiled.boundary_heat.copy()
    bad = surfaces[3][0].copy()
    bad[5] = np.nan
    with pytest.raises(InputError, match="heat_transfer_coefficient.*particle 5"):
        compiled.step(0.01, bad, 400.0)
    bad[5] = -1.0
    with pytest.raises(InputError, match="heat_transfer_coefficient.*particle 5"):
        compiled.step(0.01, bad, 400.0)
    fluid = np.full(COUNT, 400.0)
    fluid[-1] = np.inf
    with pytest.raises(InputError, match=f"fluid_temperature.*particle {COUNT - 1}"):
        compiled.step(0.01, surfaces[3][0], fluid)
    heat = np.zeros(COUNT)
    heat[100] = np.nan
    with pytest.raises(InputError, match="heat_rate.*particle 100"):
        compiled.step(0.01, surfaces[3][0], 400.0, heat)
    with pytest.raises(InputError, match="heat_rate"):
        compiled.step(0.01, surfaces[3][0], 400.0, np.zeros(COUNT - 1))
    with pytest.raises(InputError, match="fluid_temperature"):
        compiled.step(0.01, surfaces[3][0], float("nan"))
    np.testing.assert_array_equal(compiled.state, state)
    np.testing.assert_array_equal(compiled.boundary_heat, booked)
    _step_alike(surfaces[3:], compiled, twin)
    _assert_identical(compiled, twin)
    assert compiled.steps == twin.steps == 6


@pytest.mark.parametrize("compiled_path", [True, False])
def test_divergence_guard_in_both_paths(compiled_path, parallel):
    particles = Particles.create(50, 2e-3, 0.5, 2500.0, 800.0)
    solver = ParticleHeatSolver(particles, nodes=8, integrator="backward_euler",
                                initial_temperature=500.0)
    solver.integrator.compiled = compiled_path
    with pytest.raises(DivergenceError, match="non-finite"), \
            np.errstate(over="ignore", invalid="ignore"):
        solver.step(0.01, 1e5, 1e308)  # finite input, overflowing source and result
    solver._bound = 100.0  # a bound below the state: the guard's second check fires
    with pytest.raises(DivergenceError, match="beyond ten times"):
        solver.step(0.01, 100.0, 5.0)
    solver.step(0.01, 100.0, 5.0, heat_rate=1e-3)  # with a heat rate the bound is not checked
    assert solver.steps == 1


def test_kernel_uses_one_compiled_specialisation():
    # scalars, lists, int arrays and per-particle arrays all reach the same compiled kernel
    compiled, _, rng = _pair("compact4", "backward_euler", False, count=20)
    compiled.step(0.01, 100, 400)
    compiled.step(0.01, [50.0] * 20, np.full(20, 400, dtype=int), heat_rate=np.zeros(20))
    compiled.step(0.01, rng.uniform(0, 100, 20), 400.0, heat_rate=0.1)
    assert len(kernels.implicit_step.signatures) == 1
    assert len(kernels.parallel_step.signatures) <= 1  # the same arguments, when it has run


def test_numpy_fallback_without_numba():
    # PARSCALE_NUMBA=0 stands for a machine without numba: the numpy path is chosen by itself
    import os
    import subprocess
    import sys

    code = ("from parscale import Particles, ParticleHeatSolver, kernels\n"
            "s = ParticleHeatSolver(Particles.create(3, 2e-3, 0.5, 2500.0, 800.0))\n"
            "s.step(0.1, 100.0, 300.0)\n"
            "print(kernels.AVAILABLE, s.compiled, round(float(s.surface_temperature[0]), 6))\n")
    environment = dict(os.environ, PARSCALE_NUMBA="0")
    output = subprocess.run([sys.executable, "-c", code], env=environment, check=True,
                            capture_output=True, text=True).stdout.split()
    assert output[:2] == ["False", "False"]
    solver = ParticleHeatSolver(Particles.create(3, 2e-3, 0.5, 2500.0, 800.0))
    solver.step(0.1, 100.0, 300.0)
    assert float(output[2]) == pytest.approx(float(solver.surface_temperature[0]), abs=2e-6)


@pytest.mark.parametrize("scheme", ["compact4", "fv", "lumped"])
def test_no_heat_drift_over_many_small_steps(scheme):
    # the coupled bed: thousands of particles, DEM-sized steps, contact heat only. The kernel
    # solves for the increment y' - y, so the heat balance keeps round-off of the changes,
    # not of the temperatures: measured 3e-17 of the stored heat after 400 steps (the numpy
    # path, which solves for y', 1e-14 for compact4 and 2e-14 for fv)
    rng = np.random.default_rng(5)
    count = 2000
    solver = ParticleHeatSolver(Particles.create(count, 1e-3, 1.0, 2500.0, 800.0), nodes=10,
                                scheme=scheme, integrator="backward_euler",
                                initial_temperature=rng.uniform(300.0, 400.0, count))
    before = solver.stored_heat.sum()
    for _ in range(400):
        solver.step(1e-5, 0.0, 350.0, heat_rate=rng.normal(0.0, 1e-3, count))
    stored = solver.stored_heat.sum()
    assert abs(stored - before - solver.boundary_heat.sum()) < 1e-15 * stored
    assert abs(stored - before) > 1e-10 * stored  # heat really moved


def _diverging_surface(count, bad):
    """Finite inputs (they pass the pre-pass) whose source overflows at particle ``bad``."""
    alpha = np.full(count, 100.0)
    fluid = np.full(count, 400.0)
    if bad is not None:
        fluid[bad] = 1e308
        alpha[bad] = 1e5
    return alpha, fluid


def _step_alike(surfaces, *solvers):
    """The same surface data, step by step (0.01 s), into every solver."""
    for surface in surfaces:
        for solver in solvers:
            solver.step(0.01, *surface)


def _assert_identical(first, second):
    np.testing.assert_array_equal(first.state, second.state)
    np.testing.assert_array_equal(first.boundary_heat, second.boundary_heat)


def _assert_partly_advanced(compiled, saved, before, booked, advanced, integrator):
    """After a failed step: the ``advanced`` columns hold what a clean step from ``saved``
    gives (state and heat), the others what they held ``before`` (and had ``booked``)."""
    reference = ParticleHeatSolver(compiled.particles, nodes=10, scheme="compact4",
                                   integrator=integrator)
    reference.restore(saved)
    reference.step(0.01, *_diverging_surface(COUNT, None))  # the others as there
    np.testing.assert_array_equal(compiled.state[:, advanced], reference.state[:, advanced])
    np.testing.assert_array_equal(compiled.state[:, ~advanced], before[:, ~advanced])
    np.testing.assert_array_equal(compiled.boundary_heat[advanced],
                                  reference.boundary_heat[advanced])
    np.testing.assert_array_equal(compiled.boundary_heat[~advanced], booked[~advanced])


@pytest.mark.parametrize("integrator", ["bdf2", "backward_euler", "crank_nicolson"])
def test_divergence_in_a_later_block_stops_there_and_needs_a_restore(integrator, parallel):
    # the compiled step updates the state in place, block by block: a divergence found in
    # the third block leaves the first two advanced (state and heat), the rest as they were,
    # and the solver refuses to go on until restore() gives it a checkpoint. (Parallel, two
    # chunks: blocks 0 | 1, 2; the second thread advances block 1 and stops at block 2.)
    assert _advanced_blocks(COUNT, 2, parallel) == [0, 1]
    compiled, _, rng = _pair("compact4", integrator, True)
    twin, _, _ = _pair("compact4", integrator, True)
    surfaces = [_surface(rng, COUNT, step) for step in range(6)]
    _step_alike(surfaces[:3], compiled, twin)
    saved = compiled.checkpoint()
    before, booked = compiled.state.copy(), compiled.boundary_heat.copy()
    bad = 2 * kernels.BLOCK + 40
    done = 2 * kernels.BLOCK  # particles of the blocks before the failing one
    with pytest.raises(DivergenceError, match=f"non-finite.*partially advanced at step 4 "
                                              f"\\(particles 0-{done - 1} took it"), \
            np.errstate(over="ignore", invalid="ignore"):
        compiled.step(0.01, *_diverging_surface(COUNT, bad))
    _assert_partly_advanced(compiled, saved, before, booked, np.arange(COUNT) < done,
                            integrator)
    assert compiled.steps == 3
    with pytest.raises(DivergenceError, match="restore"):
        compiled.step(0.01, *surfaces[3])
    compiled.restore(saved)
    _step_alike(surfaces[3:], compiled, twin)
    _assert_identical(compiled, twin)
    assert compiled.steps == twin.steps == 6


@pytest.mark.parametrize("integrator", ["bdf2", "backward_euler"])
def test_divergence_in_the_first_block_changes_nothing(integrator, monkeypatch):
    monkeypatch.setattr(kernels, "PARALLEL_BYTES", 10**18)  # single-threaded
    compiled, _, rng = _pair("compact4", integrator, True)
    twin, _, _ = _pair("compact4", integrator, True)
    surfaces = [_surface(rng, COUNT, step) for step in range(5)]
    _step_alike(surfaces[:2], compiled, twin)
    with pytest.raises(DivergenceError, match="non-finite") as raised, \
            np.errstate(over="ignore", invalid="ignore"):
        compiled.step(0.01, *_diverging_surface(COUNT, 7))
    assert "restore" not in str(raised.value)
    _step_alike(surfaces[2:], compiled, twin)  # no restore needed
    _assert_identical(compiled, twin)


@pytest.mark.parametrize("integrator", ["bdf2", "backward_euler", "crank_nicolson"])
def test_step_updates_in_place_and_state_stays_writable_between_steps(integrator):
    # backward Euler / Crank-Nicolson: one buffer; BDF2: y^{k+1} over y^{k-1}, two buffers take
    # turns. Writing state columns between steps (the coupled bed resets held particles so)
    # acts as on the numpy path
    compiled, reference, rng = _pair("compact4", integrator, False)
    buffers = set()
    held = np.arange(0, COUNT, 97)
    for step in range(8):
        surface = _surface(rng, COUNT, step)
        for solver in (compiled, reference):
            solver.state[:, held] = 0.5 * solver.state[:, held] + 150.0
            solver.step(0.01, *surface)
        buffers.add(id(compiled.state))
        if integrator != "bdf2":
            assert len(buffers) == 1
    if integrator == "bdf2":
        assert len(buffers) == 2
    np.testing.assert_allclose(compiled.state, reference.state, rtol=0,
                               atol=1e-12 * np.max(np.abs(reference.state)))
    np.testing.assert_allclose(compiled.boundary_heat, reference.boundary_heat, rtol=0,
                               atol=1e-12 * np.max(np.abs(reference.boundary_heat)))


@pytest.mark.parametrize("integrator", ["bdf2", "backward_euler"])
def test_checkpoint_continues_bit_identically(integrator):
    compiled, _, rng = _pair("compact4", integrator, True)
    surfaces = [_surface(rng, COUNT, step) for step in range(7)]
    for surface in surfaces[:3]:
        compiled.step(0.01, *surface)
    saved = compiled.checkpoint()
    resumed = ParticleHeatSolver(compiled.particles, nodes=10, scheme="compact4",
                                 integrator=integrator)
    resumed.restore(saved)
    _step_alike(surfaces[3:], compiled, resumed)
    _assert_identical(compiled, resumed)


@pytest.mark.parametrize("integrator", ["bdf2", "backward_euler", "crank_nicolson"])
@pytest.mark.parametrize("uniform", [True, False])
@pytest.mark.parametrize("scheme", ["compact4", "lumped"])
def test_parallel_step_matches_serial_bit_for_bit(integrator, uniform, scheme, monkeypatch):
    # a few thousand particles (7 blocks, the last one partial) through the prange block
    # loop (threshold 0) and the single-threaded one: every block runs the same code on the
    # same columns, so state, heat and BDF2's history agree exactly
    count = 3300
    monkeypatch.setattr(kernels, "ADAPTIVE", False)
    serial, _, rng = _pair(scheme, integrator, uniform, count=count, seed=3)
    threaded, _, _ = _pair(scheme, integrator, uniform, count=count, seed=3)
    for step in range(10):
        time_step = 0.01 if step < 6 else 0.02
        surface = _surface(rng, count, step)
        monkeypatch.setattr(kernels, "PARALLEL_BYTES", 10**18)
        assert not kernels.uses_parallel(serial.state)
        serial.step(time_step, *surface)
        monkeypatch.setattr(kernels, "PARALLEL_BYTES", 0)
        assert kernels.uses_parallel(threaded.state) == (kernels.CHUNKS > 1)
        threaded.step(time_step, *surface)
    np.testing.assert_array_equal(threaded.state, serial.state)
    np.testing.assert_array_equal(threaded.boundary_heat, serial.boundary_heat)
    np.testing.assert_array_equal(threaded.fluid_heat, serial.fluid_heat)
    np.testing.assert_array_equal(threaded.surface_heat_rate, serial.surface_heat_rate)


@pytest.mark.parametrize("integrator", ["bdf2", "backward_euler"])
def test_parallel_divergence_in_the_first_block_leaves_the_other_threads_advanced(
        integrator, parallel):
    # single-threaded, a divergence in block 0 stops the step before anything is written:
    # the solver carries on. In parallel the other chunks' blocks run beside it and stay
    # advanced (state and heat): then the solver refuses to go on until restore()
    compiled, _, rng = _pair("compact4", integrator, True)
    twin, _, _ = _pair("compact4", integrator, True)
    surfaces = [_surface(rng, COUNT, step) for step in range(5)]
    _step_alike(surfaces[:2], compiled, twin)
    saved = compiled.checkpoint()
    before, booked = compiled.state.copy(), compiled.boundary_heat.copy()
    advanced = _columns(_advanced_blocks(COUNT, 0, parallel), COUNT)
    with pytest.raises(DivergenceError, match="non-finite") as raised, \
            np.errstate(over="ignore", invalid="ignore"):
        compiled.step(0.01, *_diverging_surface(COUNT, 7))
    _assert_partly_advanced(compiled, saved, before, booked, advanced, integrator)
    assert compiled.steps == 2
    if not advanced.any():
        assert "restore" not in str(raised.value)
    else:
        first = int(np.flatnonzero(advanced)[0])
        assert f"particles {first}-{COUNT - 1} took it, the others did not" in str(raised.value)
        with pytest.raises(DivergenceError, match="restore"):
            compiled.step(0.01, *surfaces[2])
        compiled.restore(saved)
    _step_alike(surfaces[2:], compiled, twin)
    _assert_identical(compiled, twin)
    assert compiled.steps == twin.steps == 5


def test_thread_choice_follows_the_measured_cost():
    """Adaptive threading (issue 14 item 3): after one uncounted step of each mode the cheaper
    one runs, the other every EXPLORE_EVERY steps; when the load turns, so does the choice."""
    choice = kernels.ThreadChoice()
    cost = {True: 5.0, False: 1.0}  # a loaded machine: threads 5x slower per byte
    modes = []
    for _ in range(200):
        mode = choice.choose()
        modes.append(mode)
        choice.record(mode, cost[mode] * 1e6, 10**6)
    steady = modes[10:]
    assert modes[:4] == [True, True, False, False]  # warm-up, then one counted step of each
    assert 0 < steady.count(True) <= len(steady) // kernels.EXPLORE_EVERY + 1
    cost = {True: 0.5, False: 1.0}  # the machine is free again: threads pay
    for _ in range(300):
        mode = choice.choose()
        modes.append(mode)
        choice.record(mode, cost[mode] * 1e6, 10**6)
    assert modes[-100:].count(False) <= 100 // kernels.EXPLORE_EVERY + 1
