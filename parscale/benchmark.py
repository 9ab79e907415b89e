"""Speed of the batched implicit integrator against CVODE, per particle (ParScale's approach)
and as one banded system, at matched accuracy (issue 2, Sect. 6).

The scene is the Table 6 sphere (cooling from 800 K in 300 K fluid, alpha = 100) stepped with
a coupling step of 0.1 s, as a DEM coupling would: every step restarts the integrator with new
surface data. Accuracy is matched first: BDF2's error against Crank's series at t = 2, 5, 8,
10 s is measured, then CVODE's tolerance is loosened from 1e-10 by decades while its error stays
at or below BDF2's. Timings are the fastest of repeated steps (other processes share the machine); compare
ratios measured in one run.
"""
from __future__ import annotations

import time

import numpy as np

from parscale import verification
from parscale.particles import Particles
from parscale.solver import ParticleHeatSolver

TABLE6 = verification.TABLE6
RADIUS, CONDUCTIVITY, DENSITY, HEAT_CAPACITY = (TABLE6[key] for key in (
    "radius", "conductivity", "density", "heat_capacity"))
ALPHA, T0, TF = TABLE6["alpha"], TABLE6["initial_temperature"], TABLE6["fluid_temperature"]
COUPLING_STEP = 0.1


def _solver(count, nodes, integrator, **options):
    particles = Particles.create(count, RADIUS, CONDUCTIVITY, DENSITY, HEAT_CAPACITY)
    return ParticleHeatSolver(particles, nodes=nodes, integrator=integrator,
                              initial_temperature=T0, **options)


def table6_error(nodes, integrator, time_step=COUPLING_STEP, count=1, **options):
    """Error of :func:`parscale.verification.table6_error` with coupling steps of 0.1 s."""
    return verification.table6_error(nodes, integrator=integrator, time_step=time_step,
                                     count=count, **options)[0]


def matched_tolerance(nodes, integrator="cvode_banded"):
    """Loosest CVODE tolerance whose Table 6 error is within that of BDF2 (plus 5 %)."""
    target = table6_error(nodes, "bdf2")
    chosen = 1e-10
    for tolerance in (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
        error = table6_error(nodes, integrator, count=2, rtol=tolerance, atol=tolerance * T0)
        if error <= 1.05 * target:
            chosen = tolerance
            break
    return chosen, target, error


def time_per_step(count, nodes, integrator, repeats=7, warmup=2, compiled=True, **options):
    """Fastest of ``repeats`` solver steps (``compiled=False``: the numpy reference path)."""
    solver = _solver(count, nodes, integrator, **options)
    if not compiled:
        solver.integrator.compiled = False
    alpha = np.full(count, ALPHA)
    fluid = np.full(count, TF)
    for _ in range(warmup):
        solver.step(COUPLING_STEP, alpha, fluid)
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        solver.step(COUPLING_STEP, alpha, fluid)
        samples.append(time.perf_counter() - started)
    return min(samples)  # the least disturbed repeat: other processes share this machine


def integrator_only_time(count, nodes, integrator="bdf2", repeats=20):
    """Fastest time of the integrator's step alone (no input validation or outputs): the
    compiled in-place step the solver runs (``surface_step``), else ``Integrator.step``."""
    solver = _solver(count, nodes, integrator)
    kappa = solver._kappa
    alpha = np.full(count, ALPHA)
    fluid = np.full(count, TF)
    if solver.compiled:
        def step():
            solver.state, status = solver.integrator.surface_step(
                solver.state, COUPLING_STEP, kappa, solver._rl, solver._iq, solver._fs, alpha,
                fluid, solver._scalars[2], solver.boundary_heat, solver._extra_heat,
                solver._bound)
            assert status == 0
    else:
        biot_radius = alpha * RADIUS / CONDUCTIVITY
        source = biot_radius * TF

        def step():
            solver.state, _ = solver.integrator.step(solver.state, COUPLING_STEP, kappa,
                                                     biot_radius, source)
    for _ in range(3):
        step()
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        step()
        samples.append(time.perf_counter() - started)
    return min(samples), solver.state


def flatness(counts=(10_000, 100_000, 1_000_000), nodes=10,
             integrators=("backward_euler", "bdf2"), rounds=5, progress=None):
    """ns per particle-step of ``solver.step`` (:func:`time_per_step`, the fastest of 7 steps)
    per integrator and particle count, the minimum over ``rounds`` rounds that visit every
    count in turn (so a disturbance by other jobs hits the counts alike), and the spread:
    the largest deviation of the counts' figures from their mean, relative to the mean
    (issue 2 asks for at most 20 %)."""
    samples = {(name, count): [] for name in integrators for count in counts}
    for round_ in range(rounds):
        for name in integrators:
            for count in counts:
                samples[name, count].append(1e9 * time_per_step(count, nodes, name) / count)
        if progress:
            progress(f"flatness round {round_ + 1}/{rounds}")
    result = {}
    for name in integrators:
        figures = [min(samples[name, count]) for count in counts]
        mean = sum(figures) / len(figures)
        result[name] = dict(counts=list(counts), ns_per_particle_step=figures, mean=mean,
                            spread=max(max(figures) - mean, mean - min(figures)) / mean)
    return result


def format_flatness(result) -> str:
    lines = []
    for name, row in result.items():
        figures = " / ".join(f"{value:.1f}" for value in row["ns_per_particle_step"])
        counts = " / ".join(f"{count:.0e}" for count in row["counts"])
        lines.append(f"  {name:<15s} {figures} ns per particle-step at {counts} particles: mean "
                     f"{row['mean']:.1f}, max/min within {100 * row['spread']:.0f} % of it")
    return "\n".join(lines)


def coupled_step_time(count=3600, nodes=10, scheme="compact4", integrator="backward_euler",
                      fluid_per_particle=False, compiled=True, repeats=2000, seed=1):
    """Median and fastest time [s] of ``ParticleHeatSolver.step`` as the coupled bed calls it
    every DEM step (coupling/bed.py: ~3600 particles, compact4, backward Euler, alpha and the
    contact heat rate Q per particle, T_f shared or per particle); ``compiled=False`` times the
    numpy reference path."""
    rng = np.random.default_rng(seed)
    particles = Particles.create(count, 1e-3, 1.0, 2500.0, 800.0)
    solver = ParticleHeatSolver(particles, nodes=nodes, scheme=scheme, integrator=integrator,
                                initial_temperature=rng.uniform(300.0, 400.0, count))
    solver.integrator.compiled = compiled and solver.compiled
    alpha = rng.uniform(50.0, 150.0, count)
    alpha[:count // 20] = 0.0  # held particles
    heat = rng.normal(0.0, 1e-3, count)
    fluid = np.full(count, 350.0) if fluid_per_particle else 350.0
    samples = []
    for index in range(repeats + 50):
        started = time.perf_counter()
        solver.step(1e-5, heat_transfer_coefficient=alpha, fluid_temperature=fluid,
                    heat_rate=heat)
        if index >= 50:
            samples.append(time.perf_counter() - started)
    return float(np.median(samples)), float(np.min(samples))


def copy_pass_time(state, repeats=50):
    target = np.empty_like(state)
    np.copyto(target, state)
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        np.copyto(target, state)
        samples.append(time.perf_counter() - started)
    return min(samples)


def run(counts=(1_000, 10_000, 100_000, 1_000_000), node_counts=(10, 25),
        per_particle_limit=10_000, banded_limit=100_000, progress=print):
    """Rows of timings; CVODE per particle above ``per_particle_limit`` particles and one-system
    CVODE above ``banded_limit`` are not run (marked None): their cost grows linearly."""
    rows = []
    for nodes in node_counts:
        tolerance, bdf2_error, cvode_error = matched_tolerance(nodes)
        progress(f"{nodes} nodes: BDF2 error {bdf2_error:.2e}; CVODE rtol {tolerance:g} gives "
                 f"{cvode_error:.2e}")
        for count in counts:
            implicit = time_per_step(count, nodes, "bdf2")
            reference = time_per_step(count, nodes, "bdf2", compiled=False)
            per_particle = None
            if count <= per_particle_limit:
                per_particle = time_per_step(count, nodes, "cvode_per_particle", repeats=1,
                                             warmup=0, rtol=tolerance, atol=tolerance * T0)
            banded = None
            if count * nodes <= banded_limit * 10:
                banded = time_per_step(count, nodes, "cvode_banded", repeats=2, warmup=1,
                                       rtol=tolerance, atol=tolerance * T0)
            integrator_alone, state = integrator_only_time(count, nodes)
            copy = copy_pass_time(state)
            row = dict(particles=count, nodes=nodes, cvode_tolerance=tolerance,
                       bdf2_error=bdf2_error, cvode_error=cvode_error,
                       bdf2_step_s=implicit, bdf2_integrator_s=integrator_alone,
                       bdf2_numpy_step_s=reference,
                       cvode_per_particle_step_s=per_particle, cvode_banded_step_s=banded,
                       copy_pass_s=copy,
                       bdf2_ns_per_particle_step=1e9 * implicit / count,
                       speedup_vs_per_particle=None if per_particle is None
                       else per_particle / implicit,
                       speedup_vs_banded=None if banded is None else banded / implicit,
                       integrator_over_copy=integrator_alone / copy)
            rows.append(row)
            progress(format_row(row))
    return rows


def format_row(row) -> str:
    def ms(value):
        return "—" if value is None else f"{1e3 * value:.3g}"

    def ratio(value):
        return "—" if value is None else f"{value:.0f}x"

    return (f"{row['particles']:>9,d} x {row['nodes']:>2d}: BDF2 {ms(row['bdf2_step_s'])} ms "
            f"({row['bdf2_ns_per_particle_step']:.0f} ns/particle-step; numpy path "
            f"{ms(row['bdf2_numpy_step_s'])} ms), integrator alone "
            f"{row['integrator_over_copy']:.1f} copy passes; CVODE per particle "
            f"{ms(row['cvode_per_particle_step_s'])} ms ({ratio(row['speedup_vs_per_particle'])}"
            f"), CVODE one system {ms(row['cvode_banded_step_s'])} ms "
            f"({ratio(row['speedup_vs_banded'])})")


def markdown_table(rows) -> str:
    def ms(value):
        return "—" if value is None else f"{1e3 * value:.3g}"

    def ratio(value):
        return "—" if value is None else f"{value:.0f}×"

    lines = ["| particles | nodes | BDF2 step [ms] | ns / particle-step | numpy path [ms] "
             "| integrator / copy pass "
             "| CVODE per particle [ms] | speed-up | CVODE one system [ms] | speed-up |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for row in rows:
        lines.append(f"| {row['particles']:,} | {row['nodes']} | {ms(row['bdf2_step_s'])} | "
                     f"{row['bdf2_ns_per_particle_step']:.0f} | "
                     f"{ms(row.get('bdf2_numpy_step_s'))} | "
                     f"{row['integrator_over_copy']:.1f} | "
                     f"{ms(row['cvode_per_particle_step_s'])} | "
                     f"{ratio(row['speedup_vs_per_particle'])} | "
                     f"{ms(row['cvode_banded_step_s'])} | {ratio(row['speedup_vs_banded'])} |")
    return "\n".join(lines)
