"""coupling.fluid: the 1-D fluid column, its exchange with parscale particles, bad input.

Pure model tests with synthetic particles (positions, velocities chosen here); the stack test
with the real LIGGGHTS lives in test_fluid_bed.py.
"""
import math

import numpy as np
import pytest

from coupling.fluid import (MINIMUM_CELLS_ACROSS_BED, FluidColumn, amplification_factor,
                            couple_interval, explicit_stability_limit, sphere_split)
from parscale import Particles, ParticleHeatSolver
from pyutils import correlations
from pyutils.correlations import Nu_packed_bed_Gunn, Nu_sphere_Ranz_Marshall

# a gas-like fluid in the paper's units (d_p = rho_p = gamma = 1): Pr = 0.7
FLUID = dict(density=1.0, heat_capacity=0.01, conductivity=0.05, viscosity=3.5)


def column(**changes):
    options = dict(bottom=0.0, top=6.0, cells=6, cross_section=9.0, particle_diameter=1.0,
                   initial_temperature=300.0, boundary="periodic", extrapolate=True, **FLUID)
    options.update(changes)
    return FluidColumn(**options)


def lattice(per_cell_side=2, cells=6, cell_size=1.0, side=3.0):
    """Spheres of diameter 1 at the centre height of every cell, on a square x-z grid."""
    grid = (np.arange(per_cell_side) + 0.5) * side / per_cell_side
    x, z = np.meshgrid(grid, grid)
    plane = np.stack([x.ravel(), np.zeros(x.size), z.ravel()], axis=1)
    layers = [plane + [0.0, (k + 0.5) * cell_size, 0.0] for k in range(cells)]
    return np.concatenate(layers)


def couple(fluid, solver, positions, velocities, radius, time_step, steps, move=None):
    """The coupling interval of coupling.fluid's docstring, ``steps`` times."""
    for _ in range(steps):
        couple_interval(fluid, solver, positions, velocities, radius, time_step)
        if move is not None:
            positions = move(positions)
    return positions


# ---------------------------------------------------------------------------- binning
def test_sphere_split_conserves_volume_and_surface_and_wraps():
    rng = np.random.default_rng(3)
    y = rng.uniform(-1.0, 7.0, 200)
    radii = rng.uniform(0.2, 0.5, 200)
    index, weight, volume = sphere_split(y, radii, 0.0, 1.0, 6, periodic=True)
    np.testing.assert_allclose(volume.sum(axis=1), 4 / 3 * np.pi * radii**3, rtol=1e-13)
    np.testing.assert_allclose(weight.sum(axis=1), 1.0, rtol=1e-13)
    assert index.min() >= 0 and index.max() <= 5
    # a sphere straddling the periodic seam splits between the last and the first cell
    index, weight, _ = sphere_split(np.array([6.1]), np.array([0.5]), 0.0, 1.0, 6, True)
    assert index.tolist() == [[5, 0]]
    np.testing.assert_allclose(weight, [[0.4, 0.6]], rtol=1e-12)


def test_sphere_split_outside_a_walled_domain_drops_volume_keeps_the_particle():
    index, weight, volume = sphere_split(np.array([-0.2, -3.0]), np.array([0.5, 0.5]), 0.0,
                                         1.0, 4, periodic=False)
    assert index[0, 1] == 0 and weight[0].tolist() == [0.0, 1.0]
    cap = np.pi * 0.3**2 * (1.5 - 0.3) / 3  # the part above y = 0: a cap of height 0.3
    assert volume[0].sum() == pytest.approx(cap, rel=1e-12)
    assert index[1, 0] == 0 and weight[1].tolist() == [1.0, 0.0] and volume[1].sum() == 0.0


def test_voidage_from_particle_volumes_and_slip_reynolds_give_gunn_alpha():
    fluid = column()
    positions = lattice(per_cell_side=2)
    velocities = np.zeros_like(positions)
    velocities[:, 0] = 0.2 * positions[:, 1]  # the mean shear: no slip from it
    velocities[0, 2] = 0.1  # one particle with a spanwise fluctuation
    alpha, fluid_temperature = fluid.surface_conditions(positions, velocities, 0.5,
                                                        surface_temperature=350.0,
                                                        time_step=0.1)
    voidage = 1.0 - 4 * (np.pi / 6) / 9.0
    np.testing.assert_allclose(fluid.voidage, voidage, rtol=1e-13)
    # the cell mean of particle 0's layer moves by 0.1/4 in z: slip 0.075 for particle 0
    reynolds = voidage * 1.0 * 0.075 * 1.0 / FLUID["viscosity"]
    prandtl = FLUID["heat_capacity"] * FLUID["viscosity"] / FLUID["conductivity"]
    expected = Nu_packed_bed_Gunn(reynolds, prandtl, voidage, extrapolate=True) * 0.05
    assert alpha[0] == pytest.approx(expected, rel=1e-12)
    # particles of the same layer move with -0.025 relative to the mean
    reynolds_other = voidage * 0.025 / FLUID["viscosity"]
    assert alpha[1] == pytest.approx(Nu_packed_bed_Gunn(reynolds_other, prandtl, voidage,
                                                        extrapolate=True) * 0.05, rel=1e-12)
    assert alpha[-1] == pytest.approx(Nu_packed_bed_Gunn(0.0, prandtl, voidage) * 0.05)
    fluid.exchange(np.zeros(len(positions)), 0.1)
    ranz = column(correlation="ranz_marshall")
    alpha, _ = ranz.surface_conditions(positions, velocities, 0.5, surface_temperature=350.0,
                                       time_step=0.1)
    assert alpha[0] == pytest.approx(Nu_sphere_Ranz_Marshall(reynolds, prandtl) * 0.05,
                                     rel=1e-12)


def test_through_flow_adds_interstitial_velocity_to_the_slip():
    fluid = column(through_flow_velocity=0.3, correlation="ranz_marshall")
    positions = lattice(per_cell_side=2)
    alpha, _ = fluid.surface_conditions(positions, np.zeros_like(positions), 0.5,
                                        surface_temperature=300.0, time_step=0.1)
    voidage = fluid.voidage[0]
    reynolds = voidage * (0.3 / voidage) / FLUID["viscosity"]  # = u_s d rho / mu
    prandtl = FLUID["heat_capacity"] * FLUID["viscosity"] / FLUID["conductivity"]
    np.testing.assert_allclose(alpha, Nu_sphere_Ranz_Marshall(reynolds, prandtl) * 0.05,
                               rtol=1e-12)


# ---------------------------------------------------------------------------- fluid transport
def test_conduction_between_fixed_walls_reaches_the_linear_profile():
    fluid = column(boundary="fixed", bottom_temperature=300.0, top_temperature=400.0,
                   voidage=0.5)
    empty = np.zeros((0, 3))
    for _ in range(40):
        fluid.surface_conditions(empty, empty, np.zeros(0), surface_temperature=np.zeros(0),
                                 time_step=1e3)
        fluid.exchange(np.zeros(0), 1e3)
    expected = 300.0 + 100.0 * fluid.cell_centres / 6.0
    np.testing.assert_allclose(fluid.temperature, expected, rtol=1e-10)
    ledger = fluid.energy_ledger()
    assert abs(ledger["residual"]) < 1e-9 * ledger["stored"]


def test_through_flow_with_renewal_matches_the_upwind_recursion():
    # steady u_s dT/dy = -eps k_r (T - T_r) with upwind cells: (T_k - T_r) = (T_k-1 - T_r) / q
    fluid = column(boundary="adiabatic", through_flow_velocity=0.5, inlet_temperature=400.0,
                   renewal_rate=0.2, renewal_temperature=300.0, voidage=0.6,
                   conductivity=1e-12, correlation="gunn")
    empty = np.zeros((0, 3))
    for _ in range(60):
        fluid.surface_conditions(empty, empty, np.zeros(0), surface_temperature=np.zeros(0),
                                 time_step=50.0)
        fluid.exchange(np.zeros(0), 50.0)
    q = 1.0 + 0.6 * 9.0 * 0.2 / (0.5 * 9.0)
    expected = 300.0 + 100.0 / q ** np.arange(1, 7)
    np.testing.assert_allclose(fluid.temperature, expected, rtol=1e-9)
    ledger = fluid.energy_ledger()
    assert abs(ledger["residual"]) < 1e-10 * ledger["stored"]
    assert ledger["advection"] > 0 and ledger["renewal"] < 0


# ---------------------------------------------------------------------------- exchange
def _lumped_pair(scheme, particle_integrator, x, r, per_cell_side=2):
    """One lumped-exchange interval of identical cells (periodic, no gradients): returns the
    measured factor on D = T_p - T_f and the theory for x and r."""
    positions = lattice(per_cell_side=per_cell_side)
    count = len(positions)
    probe = column(exchange=scheme)
    alpha, _ = probe.surface_conditions(positions, np.zeros_like(positions), 0.5,
                                        surface_temperature=400.0, time_step=1.0)
    alpha = float(alpha[0])
    particle_capacity = 1.0 * 0.04 * np.pi / 6
    time_step = x * particle_capacity / (alpha * np.pi)
    fluid_capacity = r * particle_capacity * per_cell_side**2
    fluid = column(exchange=scheme, heat_capacity=fluid_capacity
                   / (probe.voidage[0] * 1.0 * 9.0), viscosity=3.5)
    # keep Pr (alpha is unchanged: Re = 0, same voidage and lambda_f)
    fluid.prandtl = 0.7
    particles = Particles.create(count, 0.5, 1.0, 1.0, 0.04)
    options = {"check_stability": False} if particle_integrator == "explicit_euler" else {}
    solver = ParticleHeatSolver(particles, scheme="lumped", integrator=particle_integrator,
                                initial_temperature=400.0, **options)
    couple(fluid, solver, positions, np.zeros_like(positions), 0.5, time_step, 1)
    factor = (solver.mean_temperature[0] - fluid.temperature[0]) / (400.0 - 300.0)
    particle = "explicit" if particle_integrator == "explicit_euler" else "implicit"
    return factor, float(amplification_factor(scheme, x, r, particle=particle))


@pytest.mark.parametrize("scheme", ["explicit", "semi_implicit"])
@pytest.mark.parametrize("integrator", ["backward_euler", "explicit_euler"])
@pytest.mark.parametrize("x, r", [(0.5, 0.01), (3.0, 0.3), (0.1, 5.0)])
def test_measured_amplification_factor_equals_theory(scheme, integrator, x, r):
    measured, theory = _lumped_pair(scheme, integrator, x, r)
    assert measured == pytest.approx(theory, rel=1e-9, abs=1e-12)


def test_explicit_fails_where_theory_says_and_semi_implicit_holds_there():
    r = 0.01
    limit = float(explicit_stability_limit(r))
    _, beyond = _lumped_pair("explicit", "backward_euler", 1.2 * limit, r)
    _, within = _lumped_pair("explicit", "backward_euler", 0.8 * limit, r)
    assert abs(beyond) > 1.0 > abs(within)
    for x in (1.2 * limit, 10.0, 1e3):
        measured, _ = _lumped_pair("semi_implicit", "backward_euler", x, r)
        assert 0.0 < measured < 1.0


def test_explicit_exchange_past_its_limit_stops_with_a_clear_error():
    positions = lattice()
    fluid = column(exchange="explicit", heat_capacity=1e-4)
    solver = ParticleHeatSolver(Particles.create(len(positions), 0.5, 1.0, 1.0, 0.04),
                                scheme="lumped", initial_temperature=400.0)
    with pytest.raises(FloatingPointError, match="explicit exchange is unstable"):
        couple(fluid, solver, positions, np.zeros_like(positions), 0.5, 5.0, 30)


def test_huge_renewal_reproduces_the_papers_fixed_fluid_temperature():
    positions = lattice()
    count = len(positions)
    initial = 300.0 + 20.0 * positions[:, 1]
    fluid = column(boundary="periodic", renewal_rate=1e12, renewal_temperature=300.0)
    coupled = ParticleHeatSolver(Particles.create(count, 0.5, 1.0, 1.0, 0.04), nodes=6,
                                 initial_temperature=initial)
    couple(fluid, coupled, positions, np.zeros_like(positions), 0.5, 0.5, 20)
    fixed = ParticleHeatSolver(Particles.create(count, 0.5, 1.0, 1.0, 0.04), nodes=6,
                               initial_temperature=initial)
    alpha = Nu_packed_bed_Gunn(0.0, 0.7, fluid.voidage[0]) * 0.05
    for _ in range(20):
        fixed.step(0.5, heat_transfer_coefficient=alpha, fluid_temperature=300.0)
    np.testing.assert_allclose(coupled.mean_temperature, fixed.mean_temperature, rtol=1e-9)


@pytest.mark.parametrize("scheme", ["semi_implicit", "explicit"])
@pytest.mark.parametrize("boundary", ["periodic", "fixed"])
def test_energy_of_fluid_particles_and_boundaries_is_conserved(scheme, boundary):
    """Moving, fluctuating synthetic particles: change of fluid + particle heat = heat through
    the boundaries (conduction, advected enthalpy, renewal): |residual| <= 1e-10 of the heat
    stored and <= 1e-8 of the heat exchanged (measured: ~1.4e-12 of the stored heat, parscale's
    round-off of stored heat against boundary heat); the fluid's own ledger to 1e-12."""
    rng = np.random.default_rng(11)
    count = 36
    positions = rng.uniform([0, 0.5, 0], [3, 5.5, 3], (count, 3))
    velocities = rng.normal(0, 0.05, (count, 3))
    velocities[:, 0] += 0.1 * positions[:, 1]
    extra = {} if boundary == "periodic" else dict(
        bottom_temperature=290.0, top_temperature=360.0, through_flow_velocity=0.02,
        renewal_rate=0.05, renewal_temperature=310.0)
    fluid = column(boundary=boundary, exchange=scheme, heat_capacity=0.05, **extra)
    solver = ParticleHeatSolver(Particles.create(count, 0.5, 1.0, 1.0, 0.04), nodes=6,
                                initial_temperature=300.0 + 15.0 * positions[:, 1])
    start = solver.stored_heat.sum()

    def move(current):
        moved = current + 0.1 * velocities
        if boundary != "periodic":  # stay clear of the walls, bounce
            outside = (moved[:, 1] < 0.5) | (moved[:, 1] > 5.5)
            velocities[outside, 1] *= -1
            moved = current + 0.1 * velocities
        return moved

    couple(fluid, solver, positions, velocities, 0.5, 0.1, 150, move=move)
    ledger = fluid.energy_ledger()
    particles_change = solver.stored_heat.sum() - start
    boundaries = ledger["boundary_conduction"] + ledger["advection"] + ledger["renewal"]
    residual = ledger["change"] + particles_change - boundaries
    stored = ledger["stored"] + solver.stored_heat.sum()
    assert abs(ledger["particles"]) > 1.0  # heat really moved between the phases
    assert abs(residual) <= 1e-10 * stored
    assert abs(residual) <= 1e-8 * abs(ledger["particles"])
    assert abs(ledger["residual"]) <= 1e-12 * stored


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("changes, message", [
    (dict(heat_capacity=-1.0), r"heat_capacity \(fluid c_f\) = -1 is outside the allowed "
                               r"range \(0, inf\) J kg-1 K-1"),
    (dict(density=0.0), r"density \(fluid rho_f\) = 0 is outside .*\(0, inf\)"),
    (dict(voidage=0.0), r"voidage = 0 is outside the allowed range \(0, 1\]"),
    (dict(voidage=1.2), r"voidage = 1.2 is outside the allowed range \(0, 1\]"),
    (dict(voidage=[0.5] * 5), r"voidage needs one value or 6 values"),
    (dict(cells=2), r"cells = 2 is outside the allowed range \[3, 6\]: the fluid grid is "
                    r"coarser than the bed"),
    (dict(cells=1), r"fluid grid is coarser than the bed"),
    (dict(cells=12), r"cells = 12 is outside the allowed range \[3, 6\]: cell size 0.5 m is "
                     r"finer than the particle diameter 1 m"),
    (dict(cells=4.0), r"cells = 4.0 is not an integer: the allowed range is an integer in \[3, 6\]"),
    (dict(top=-1.0), r"top = -1 is outside the allowed range \(0, inf\) m \(above bottom\)"),
    (dict(boundary="fixed"), r"boundary = 'fixed' needs bottom_temperature"),
    (dict(boundary="open"), r"boundary = 'open' is not one of"),
    (dict(correlation="wakao"), r"correlation = 'wakao' is not one of"),
    (dict(exchange="implicit"), r"exchange = 'implicit' is not one of"),
    (dict(renewal_rate=-1.0), r"renewal_rate = -1 is outside the allowed range \[0, inf\)"),
    (dict(initial_temperature=-5.0), r"initial_temperature .* \(0, inf\) K"),
    (dict(viscosity=float("nan")), r"viscosity \(fluid mu_f\) = nan is not finite: the allowed range is "
                                        r"\(0, inf\) Pa s"),
    (dict(conductivity="0.5"), r"conductivity \(fluid lambda_f\) = '0.5' is not a number"),
    (dict(fixed_solid_volume=[0.0] * 5 + [10.0]), r"fixed_solid_volume = 10 \(cell 5\) is "
                                                  r"outside the allowed range \[0, 9\) m3"),
    (dict(correlation="whitaker", extrapolate=False, viscosity=2000.0),
     r"Prandtl number .* outside Whitaker's range \[0.71, 380\]"),
    (dict(correlation="ranz_marshall", extrapolate=False, viscosity=35.0),
     r"Prandtl number .* outside Ranz-Marshall's range"),
])
def test_bad_input_names_the_field_and_range_before_anything_runs(changes, message):
    with pytest.raises(ValueError, match=message):
        column(**changes)


def test_bad_particles_are_refused_when_they_arrive():
    fluid = column()
    positions = lattice()
    with pytest.raises(ValueError, match="larger than the fluid cell size"):
        fluid.surface_conditions(positions, np.zeros_like(positions), 0.6,
                                 surface_temperature=300.0, time_step=0.1)
    with pytest.raises(ValueError, match="needs surface_temperature"):
        fluid.surface_conditions(positions, np.zeros_like(positions), 0.5)
    crowded = np.concatenate([positions] * 5)
    with pytest.raises(ValueError, match="voidage computed from particle volumes"):
        fluid.surface_conditions(crowded, np.zeros_like(crowded), 0.5,
                                 surface_temperature=300.0, time_step=0.1)
    with pytest.raises(RuntimeError, match="needs surface_conditions"):
        fluid.exchange(np.zeros(len(positions)), 0.1)


def test_grid_rule_constant_and_sheared_bed_column():
    from liggghts.case import ShearedBedCase

    case = ShearedBedCase()
    fluid = FluidColumn.for_sheared_bed(case, **FLUID)
    assert fluid.height == pytest.approx(case.bed_height + case.particle_diameter)
    assert fluid.cells == int(case.height_ratio) + 1 and fluid.cell_size == pytest.approx(1.0)
    walls = case.wall_particle_count / 2 * case.particle_volume / 2
    assert fluid.fixed_solid_volume[0] == fluid.fixed_solid_volume[-1] == pytest.approx(walls)
    assert fluid.temperature[0] == case.fluid_temperature
    assert MINIMUM_CELLS_ACROSS_BED == 3
    assert math.isinf(float(explicit_stability_limit(1.5)))


# ---------------------------------------------------------------------------- the stack
@pytest.mark.liggghts
def test_fluid_coupled_bed_with_real_liggghts_conserves_energy(tmp_path):
    """The real LIGGGHTS bed through coupling.bed with the fluid column as its alpha/T_f
    provider (Gunn, semi-implicit): change of heat in particles + fluid = heat from A and C
    (+ fluid boundaries, here adiabatic: 0), |residual| <= 1e-9 of the heat through A and C
    (measured ~1e-11)."""
    from coupling.bed import CoupledBed, CouplingOptions
    from liggghts.case import ShearedBedCase

    case = ShearedBedCase(length_ratio=4, width_ratio=4, biot=1.0, peclet=1.0)
    fluid_conductivity = case.biot * case.thermal_conductivity / Nu_packed_bed_Gunn(
        0.0, 0.7, 1.0 - case.volume_fraction)
    density = 1e-3 * case.particle_density
    heat_capacity = 0.1 * case.particle_density * case.heat_capacity / density
    fluid = FluidColumn.for_sheared_bed(case, density=density, heat_capacity=heat_capacity,
                                        conductivity=fluid_conductivity,
                                        viscosity=0.7 * fluid_conductivity / heat_capacity,
                                        extrapolate=True)
    with CoupledBed(case, tmp_path, fluid=fluid, options=CouplingOptions()) as bed:
        bed.advance(200)
        ledger = bed.energy_ledger()
    fluid_ledger = fluid.energy_ledger()
    assert fluid.steps == 200
    assert fluid_ledger["particles"] == pytest.approx(-ledger["from_fluid"], rel=1e-9,
                                                      abs=1e-9)
    boundaries = (fluid_ledger["boundary_conduction"] + fluid_ledger["advection"]
                  + fluid_ledger["renewal"])
    residual = (ledger["stored_change"] + fluid_ledger["change"]
                - (ledger["from_top"] + ledger["from_bottom"] + boundaries))
    scale = abs(ledger["from_top"]) + abs(ledger["from_bottom"])
    assert scale > 10.0
    assert abs(residual) <= 1e-9 * scale
    assert abs(boundaries) <= 1e-9 * scale  # closed, adiabatic column: no displacement leak
    # the fluid warmed near A and cooled near C (it started uniform at T_f)
    assert fluid.temperature[-2] > case.fluid_temperature + 5.0
    assert fluid.temperature[1] < case.fluid_temperature - 5.0
    assert np.all(fluid.last_nusselt[np.isfinite(fluid.last_nusselt)] >= 0)


# ---------------------------------------------------------------------------- OpenFOAM option
def _frozen_column(**changes):
    from coupling.openfoam_fluid import cell_sources

    options = dict(bottom=1.0, top=17.0, cells=16, cross_section=16.0, particle_diameter=1.0,
                   density=1e-3, heat_capacity=4.0, conductivity=0.25, viscosity=0.04,
                   initial_temperature=350.0, boundary="adiabatic", voidage=0.4,
                   correlation="constant", heat_transfer_coefficient=1.0)
    options.update(changes)
    fluid = FluidColumn(**options)
    rng = np.random.default_rng(2)
    positions = rng.uniform([0, 2, 0], [4, 16, 4], (200, 3))
    surface = 300.0 + 100.0 * (positions[:, 1] - 1.0) / 16.0
    return fluid, cell_sources(fluid, positions, 0.5, np.full(200, 0.01), surface)


def test_cell_sources_step_is_the_exact_implicit_update():
    fluid, (constant, coefficient) = _frozen_column(conductivity=0.0)
    capacity = fluid.heat_capacity_per_cell
    fluid.advance_with_cell_sources(0.01, constant, coefficient)
    expected = (capacity * 350.0 / 0.01 + constant) / (capacity / 0.01 - coefficient)
    np.testing.assert_allclose(fluid.temperature, expected, rtol=1e-13)
    assert abs(fluid.energy_ledger()["residual"]) < 1e-12 * fluid.stored_heat()


def test_openfoam_case_refuses_what_scalar_transport_foam_cannot_represent(tmp_path):
    from coupling.openfoam_fluid import write_case

    fluid, (constant, coefficient) = _frozen_column(voidage=np.linspace(0.3, 0.5, 16))
    with pytest.raises(ValueError, match="uniform voidage"):
        write_case(fluid, constant, coefficient, tmp_path / "case", time_step=0.01,
                   intervals=2)
    fluid, _ = _frozen_column(boundary="periodic")
    with pytest.raises(ValueError, match="periodic"):
        write_case(fluid, constant, coefficient, tmp_path / "case", time_step=0.01,
                   intervals=2)


@pytest.mark.openfoam
@pytest.mark.parametrize("boundary", ["adiabatic", "fixed"])
def test_openfoam_fluid_agrees_with_the_embedded_column(tmp_path, boundary):
    """Same sources, same treatment: |T_OpenFOAM - T_column| <= 1e-9 K (measured 4e-13 K);
    against the column's implicit exchange within 5 % of the change (the time discretisation;
    OpenFOAM v1912 treats Sp < 0 explicitly)."""
    from coupling.openfoam_fluid import compare
    from pyutils.openfoam import available

    if not available():
        pytest.skip("OpenFOAM is not installed")
    extra = dict(bottom_temperature=300.0, top_temperature=400.0) if boundary == "fixed" else {}
    fluid, (constant, coefficient) = _frozen_column(boundary=boundary, renewal_rate=5.0,
                                                    renewal_temperature=350.0, **extra)
    result = compare(fluid, constant, coefficient, tmp_path / "case", time_step=0.01,
                     intervals=20)
    assert result["max_abs_change_K"] > 10.0
    assert result["max_abs_difference_explicit_K"] <= 1e-9
    assert result["relative_difference_implicit"] < 0.05


# ---------------------------------------------------------------------------- the stage
def test_stage_stability_map_agrees_with_theory_and_writes_its_chart(tmp_path):
    from stages.fluid_bed import exchange_stability

    data = exchange_stability(tmp_path, points=5, intervals=20)
    assert (tmp_path / "exchange_stability.png").stat().st_size > 10_000
    assert (tmp_path / "exchange_stability.json").is_file()
    lumped = [case for case in data["cases"] if case["agreement"] is not None]
    assert len(lumped) == 2 and all(case["agreement"] == 1.0 for case in lumped)
    explicit, semi_implicit = data["cases"][0], data["cases"][-1]
    assert explicit["unstable_points"] > 0 and semi_implicit["unstable_points"] == 0


@pytest.mark.parametrize("name", correlations.names())
def test_the_column_takes_every_registered_correlation(name):
    """alpha_i = Nu lambda_f / d_p with Nu from the registry, whatever the correlation."""
    positions = lattice()
    velocities = np.zeros_like(positions)
    velocities[:, 0] = np.where(np.arange(len(positions)) % 2 == 0, 0.1, -0.1)
    radii = np.full(len(positions), 0.5)
    fluid = column(correlation=name, exchange="explicit")
    alpha, _ = fluid.surface_conditions(positions, velocities, radii)
    expected = correlations.correlation(name).nusselt(
        fluid.last_reynolds, fluid.prandtl, np.full(len(radii), fluid.voidage[0]),
        extrapolate=True) * fluid.conductivity / (2.0 * radii)
    np.testing.assert_allclose(alpha, expected, rtol=1e-14)
    assert np.all(fluid.last_reynolds > 0)
