"""``./Allrun parscale``: verification, speed vs accuracy, stability and model choice.

Writes under results/parscale/: CSV/JSON data (with the parameters that made them) and PNG
charts, and returns the Markdown section of the summary. Quick mode takes about a minute or two;
full mode adds node counts, CVODE tolerances, 1e6 particles and the per-particle CVODE
baseline at the full 1e4 particles.
"""
from __future__ import annotations

import math
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from parscale import benchmark, cooling_curve  # noqa: E402
from parscale.grid import discretisation  # noqa: E402
from parscale.integrators import ExplicitEuler, chart_markers  # noqa: E402
from parscale.particles import Particles  # noqa: E402
from parscale.recommend import recommend  # noqa: E402
from parscale.solver import ParticleHeatSolver  # noqa: E402
from parscale.verification import ERROR_DEFINITION, TABLE6, table6_error  # noqa: E402
from pyutils.analytical import lumped_cooling_theta, sphere_cooling_mean_theta  # noqa: E402
from pyutils.io import save_figure_atomic, write_json_atomic, write_text_atomic  # noqa: E402
from stages.plans import plan  # noqa: E402

# --------------------------------------------------------------------------- sections
def verification(context):
    node_counts = plan("parscale", context.full)["verification"]["node_counts"]
    rows = []
    for scheme in ("compact4", "cds", "fv"):
        for nodes in node_counts:
            error, _ = table6_error(nodes, scheme)
            rows.append(dict(scheme=scheme, nodes=nodes, error=error))
    figure, axis = plt.subplots(figsize=(6, 4.2))
    labels = {"compact4": "compact 4th order on rT (default)",
              "cds": "ParScale CDS, Eqs. 42-43", "fv": "finite volume (conservative)"}
    orders = {}
    for scheme in labels:
        nodes = np.array([r["nodes"] for r in rows if r["scheme"] == scheme])
        errors = np.array([r["error"] for r in rows if r["scheme"] == scheme])
        axis.loglog(nodes, errors, "o-", label=labels[scheme])
        fit = np.polyfit(np.log(nodes[-4:] - 1), np.log(errors[-4:]), 1)
        orders[scheme] = -fit[0]
    axis.axhline(1e-5, color="grey", ls="--", lw=1)
    axis.text(5, 1.15e-5, "ParScale's reported error, 1e-5", fontsize=8, color="grey")
    axis.axhline(1e-6, color="k", ls=":", lw=1)
    axis.text(5, 1.15e-6, "target 1e-6 (at most 25 nodes)", fontsize=8)
    axis.set_xlabel("radial nodes N")
    axis.set_ylabel("mean relative error vs Crank series")
    axis.set_title("Table 6 sphere cooling: error per node (exact time integration)",
                   fontsize=10)
    axis.legend(fontsize=8)
    save_figure_atomic(figure, context.directory / "verification_nodes.png")
    plt.close(figure)
    write_json_atomic(context.directory / "verification_nodes.json",
                      dict(parameters=TABLE6, error_definition=ERROR_DEFINITION,
                           integrator="exponential", rows=rows, observed_order=orders))
    at25 = {r["scheme"]: r["error"] for r in rows if r["nodes"] == 25}
    lines = ["### Verification: Crank series, paper Table 6", "",
             f"Error: {ERROR_DEFINITION}. Time integration exact (exponential integrator), so "
             "only the radial discretisation is measured.", "",
             f"![error per node]({context.relative(context.directory / 'verification_nodes.png')})",
             "", "| scheme | error at 25 nodes | observed order |", "|---|---:|---:|"]
    for scheme in labels:
        lines.append(f"| {scheme} | {at25[scheme]:.2e} | {orders[scheme]:.2f} |")
    lines += ["", "The conservative finite-volume scheme is *less* accurate per node than "
              "ParScale's CDS (about 3.5x), so it is not the default; the compact 4th-order "
              "scheme is both conservative and 100x more accurate at 25 nodes.", ""]
    return "\n".join(lines), at25


def biot_sweep(context):
    biots = [1e-3, 1e-2, 0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 25.0, 50.0]
    rows = []
    for biot in biots:
        alpha = biot * TABLE6["conductivity"] / (2 * TABLE6["radius"])
        row = dict(biot=biot)
        for label, scheme, nodes in (("compact4_25", "compact4", 25), ("compact4_10", "compact4", 10),
                                     ("cds_25", "cds", 25), ("fv_25", "fv", 25),
                                     ("lumped", "lumped", 1)):
            row[label] = table6_error(nodes, scheme, alpha=alpha)[0]
        rows.append(row)
    write_json_atomic(context.directory / "biot_sweep.json",
                      dict(parameters=TABLE6, error_definition=ERROR_DEFINITION,
                           note="alpha varied to set Bi = alpha d_p / lambda_p (Eq. 21)",
                           rows=rows))
    header = "| Bi | compact4, 25 nodes | compact4, 10 nodes | CDS, 25 | FV, 25 | lumped |"
    lines = ["### Error over Bi = 1e-3 … 50 (Table 6 sphere, alpha varied)", "", header,
             "|---:|---:|---:|---:|---:|---:|"]
    for row in rows:
        lines.append(f"| {row['biot']:g} | {row['compact4_25']:.1e} | {row['compact4_10']:.1e} | "
                     f"{row['cds_25']:.1e} | {row['fv_25']:.1e} | {row['lumped']:.1e} |")
    lines.append("")
    return "\n".join(lines)


def speed_accuracy(context):
    settings = plan("parscale", context.full)["speed_accuracy"]
    count = settings["particles"]
    nodes_list = settings["nodes"]
    steps = settings["time_steps"]
    points = []

    def add(integrator, nodes, label, error, elapsed, scaled=1.0):
        points.append(dict(integrator=integrator, nodes=nodes, setting=label, error=error,
                           wall_time_s=elapsed * scaled, scaled_from_fewer_particles=scaled != 1))

    for integrator in ("backward_euler", "crank_nicolson", "bdf2"):
        for nodes in nodes_list:
            for step in steps:
                error, elapsed = table6_error(nodes, integrator=integrator, time_step=step,
                                              count=count)
                add(integrator, nodes, f"dt={step:g}s", error, elapsed)
    for nodes in nodes_list:
        error, elapsed = table6_error(nodes, integrator="exponential", time_step=0.1,
                                      count=count)
        add("exponential", nodes, "dt=0.1s", error, elapsed)
        kappa = TABLE6["conductivity"] / (TABLE6["density"] * TABLE6["heat_capacity"]) \
            / TABLE6["radius"] ** 2
        limit = ExplicitEuler(discretisation("compact4", nodes)).stable_time_step(
            kappa, TABLE6["alpha"] * TABLE6["radius"] / TABLE6["conductivity"])
        step = 2.0 / math.ceil(2.0 / (0.95 * limit))
        error, elapsed = table6_error(nodes, integrator="explicit_euler", time_step=step,
                                      count=count)
        add("explicit_euler", nodes, f"dt={step:.3g}s (0.95 of limit)", error, elapsed)
    # CVODE's cost is linear in the particle count (banded: linear in unknowns; per particle:
    # one solve each), so quick mode times fewer particles and scales, saying so in the data
    tolerances = settings["cvode_tolerances"]
    banded_count = settings["cvode_banded_particles"]
    for nodes in settings["cvode_banded_nodes"]:
        for tolerance in tolerances:
            context.progress(f"CVODE one system, {nodes} nodes, rtol {tolerance:g}")
            error, elapsed = table6_error(nodes, integrator="cvode_banded", time_step=0.1,
                                          count=banded_count, rtol=tolerance,
                                          atol=tolerance * 800)
            add("cvode_banded", nodes, f"rtol={tolerance:g}", error, elapsed,
                scaled=count / banded_count)
    few = settings["cvode_per_particle_particles"]
    for nodes in nodes_list[1:2]:
        for tolerance in tolerances[-1:]:
            context.progress(f"CVODE per particle ({few} particles), {nodes} nodes")
            for scheme in ("compact4", "cds"):
                error, elapsed = table6_error(nodes, scheme, integrator="cvode_per_particle",
                                              time_step=0.1, count=few, rtol=tolerance,
                                              atol=tolerance * 800)
                add(f"cvode_per_particle ({scheme})", nodes, f"rtol={tolerance:g}", error,
                    elapsed, scaled=count / few)
    write_json_atomic(context.directory / "speed_accuracy.json",
                      dict(parameters=TABLE6, particles=count, error_definition=ERROR_DEFINITION,
                           scheme="compact4 unless named", coupling_step_s="as in 'setting'",
                           points=points))
    figure, axis = plt.subplots(figsize=(7, 5))
    markers = {**chart_markers(), "cvode_per_particle (compact4)": "P", "cvode_per_particle (cds)": "p"}
    for integrator, marker in markers.items():
        chosen = [p for p in points if p["integrator"] == integrator]
        if chosen:
            axis.loglog([p["wall_time_s"] for p in chosen], [p["error"] for p in chosen], marker,
                        ls="none", label=integrator, ms=7)
            for p in chosen:
                axis.annotate(str(p["nodes"]), (p["wall_time_s"], p["error"]), fontsize=6,
                              xytext=(3, 2), textcoords="offset points")
    axis.axhline(1e-5, color="grey", ls="--", lw=1)
    axis.set_xlabel(f"wall time for {count:,} particles to t = 10 s [s] (this machine)")
    axis.set_ylabel("mean relative error vs Crank series")
    axis.set_title("Speed vs accuracy (numbers: radial nodes)" + (
        "" if context.full else f"; CVODE timed on {banded_count:,} (one system) and {few} "
        "(per particle) particles, scaled linearly"), fontsize=8)
    axis.legend(fontsize=7, ncol=2)
    save_figure_atomic(figure, context.directory / "speed_accuracy.png")
    plt.close(figure)
    best = {}
    for p in points:
        for digits in (3, 4, 5, 6, 7):
            if p["error"] <= 10.0 ** -digits:
                key = (digits, p["integrator"])
                if key not in best or p["wall_time_s"] < best[key]["wall_time_s"]:
                    best[key] = p
    lines = ["### Speed vs accuracy (10,000 particles, Table 6 case to 10 s)", "",
             f"![speed vs accuracy]({context.relative(context.directory / 'speed_accuracy.png')})",
             "", "Cheapest way to each accuracy (wall time for 10,000 particles):", "",
             "| error ≤ | cheapest | setting | nodes | wall time [s] |", "|---:|---|---|---:|---:|"]
    for digits in (3, 4, 5, 6, 7):
        candidates = [v for (d, _), v in best.items() if d == digits]
        if candidates:
            p = min(candidates, key=lambda v: v["wall_time_s"])
            lines.append(f"| 1e-{digits} | {p['integrator']} | {p['setting']} | {p['nodes']} | "
                         f"{p['wall_time_s']:.3g} |")
    lines.append("")
    return "\n".join(lines)


def stability(context):
    biots = np.geomspace(1e-2, 1e2, plan("parscale", context.full)["stability"]["biot_count"])
    node_counts = [5, 10, 25]
    rows = []
    particles = Particles.create(1, 1.0, 1.0, 1.0, 1.0)
    rng = np.random.default_rng(3)
    for nodes in node_counts:
        theory_integrator = ExplicitEuler(discretisation("compact4", nodes))
        h = 1.0 / (nodes - 1)
        for biot in biots:
            theory = theory_integrator.stable_time_step(1.0, biot / 2.0)
            noise = 1.0 + rng.uniform(-1e-3, 1e-3, (nodes, 1))

            def grows(fraction):
                solver = ParticleHeatSolver(particles, nodes=nodes, integrator="explicit_euler",
                                            check_stability=False, initial_temperature=noise)
                start = np.max(np.abs(solver.temperature - 1.0))
                try:
                    for _ in range(400):
                        solver.step(fraction * theory, heat_transfer_coefficient=biot / 2.0,
                                    fluid_temperature=1.0)
                except Exception:
                    return True
                return np.max(np.abs(solver.temperature - 1.0)) > start

            low, high = 0.5, 2.0
            for _ in range(12):
                middle = 0.5 * (low + high)
                low, high = (low, middle) if grows(middle) else (middle, high)
            measured = low * theory
            rows.append(dict(nodes=nodes, biot=float(biot), theory_time_step=theory,
                             measured_time_step=measured,
                             theory_grid_fourier=theory / h**2,
                             measured_grid_fourier=measured / h**2))
    # implicit integrators at multiples of the explicit limit: bounded? monotone?
    implicit = []
    nodes, biot = 25, 2.0
    limit = ExplicitEuler(discretisation("compact4", nodes)).stable_time_step(1.0, biot / 2.0)
    for multiple in (1, 10, 100, 1000):
        for integrator in ("backward_euler", "crank_nicolson", "bdf2"):
            solver = ParticleHeatSolver(particles, nodes=nodes, integrator=integrator,
                                        initial_temperature=2.0)
            overshoot = 0.0
            for _ in range(20):
                solver.step(multiple * limit, heat_transfer_coefficient=biot / 2.0,
                            fluid_temperature=1.0)
                theta = solver.temperature[:, 0] - 1.0
                overshoot = max(overshoot, float(np.max(-theta)), float(np.max(theta - 1.0)))
            implicit.append(dict(integrator=integrator, multiple_of_explicit_limit=multiple,
                                 grid_fourier=multiple * limit / (1 / 24) ** 2,
                                 max_overshoot_theta=overshoot))
    write_json_atomic(context.directory / "stability.json",
                      dict(scheme="compact4", definition="largest dt for which 400 explicit "
                           "Euler steps from a perturbed uniform state do not grow; grid "
                           "Fourier number a dt / h^2 with h = R/(N-1)", explicit=rows,
                           implicit_at_large_steps=implicit))
    figure, axis = plt.subplots(figsize=(6, 4.2))
    for nodes in node_counts:
        chosen = [r for r in rows if r["nodes"] == nodes]
        line, = axis.semilogx([r["biot"] for r in chosen],
                              [r["theory_grid_fourier"] for r in chosen], "-",
                              label=f"theory 2/|λmin|, N={nodes}")
        axis.semilogx([r["biot"] for r in chosen], [r["measured_grid_fourier"] for r in chosen],
                      "o", color=line.get_color(), label=f"measured, N={nodes}")
    axis.set_xlabel("Biot number α d/λ")
    axis.set_ylabel("largest stable grid Fourier number a Δt / h²")
    axis.set_title("Explicit Euler stability (compact4); implicit ones have none", fontsize=10)
    axis.legend(fontsize=7)
    save_figure_atomic(figure, context.directory / "stability.png")
    plt.close(figure)
    worst = max(abs(r["measured_time_step"] / r["theory_time_step"] - 1) for r in rows)
    lines = ["### Stability", "",
             f"![stability map]({context.relative(context.directory / 'stability.png')})", "",
             f"Measured explicit limit agrees with the eigenvalue bound within {100 * worst:.1f} %"
             " at every point. The stability check in `explicit_euler` uses that bound and stops "
             "with a message naming it.", "",
             f"Implicit integrators at multiples of the explicit limit (N = {nodes}, Bi = {biot:g}"
             "; overshoot = largest excursion of θ outside [0, 1] over 20 steps):", "",
             "| Δt / explicit limit | backward Euler | Crank–Nicolson | BDF2 |",
             "|---:|---:|---:|---:|"]
    for multiple in (1, 10, 100, 1000):
        values = {r["integrator"]: r["max_overshoot_theta"] for r in implicit
                  if r["multiple_of_explicit_limit"] == multiple}
        lines.append(f"| {multiple} | {values['backward_euler']:.2g} | "
                     f"{values['crank_nicolson']:.2g} | {values['bdf2']:.2g} |")
    lines += ["", "Crank–Nicolson stays bounded but rings (θ leaves [0, 1]) at large grid Fourier "
              "numbers after a step change of the fluid temperature; backward Euler and BDF2 do "
              "not (BDF2 only slightly, from its backward-Euler start). BDF2 is the default.", ""]
    return "\n".join(lines)


def model_choice(context):
    biots = np.geomspace(1e-3, 50, 30)
    fouriers = np.geomspace(1e-2, 10, 30)
    lumped_error = np.empty((biots.size, fouriers.size))
    one_d_error = np.empty_like(lumped_error)
    for index, biot in enumerate(biots):
        exact = sphere_cooling_mean_theta(fouriers, biot)
        # relative errors once the particle has equilibrated (theta < 1e-4) say nothing: masked
        equilibrated = np.where(exact < 1e-4, np.nan, 1.0)
        lumped_error[index] = equilibrated * np.abs(lumped_cooling_theta(fouriers, biot)
                                                    - exact) / exact
        one_d_error[index] = equilibrated * np.abs(cooling_curve(biot, fouriers, nodes=10)
                                                   - exact) / exact
    figure, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for axis, error, title in ((axes[0], lumped_error, "lumped model"),
                               (axes[1], one_d_error, "1-D, compact4, 10 nodes")):
        levels = np.arange(-8, 1)
        logarithm = np.log10(np.maximum(error, 1e-12))
        image = axis.contourf(fouriers, biots, logarithm, levels=levels, cmap="viridis",
                              extend="both")
        lines = axis.contour(fouriers, biots, logarithm, levels=[-3, -2], colors="w",
                             linewidths=1)
        axis.clabel(lines, fmt=lambda v: f"1e{int(v)}", fontsize=7)
        axis.set_xscale("log")
        axis.set_yscale("log")
        axis.set_xlabel("Fourier number a t / R²")
        axis.set_title(f"relative error of mean θ: {title}\n(blank: particle equilibrated, "
                       "θ < 1e-4)", fontsize=8)
    axes[0].set_ylabel("Biot number α d/λ")
    figure.colorbar(image, ax=axes, label="log10 relative error")
    save_figure_atomic(figure, context.directory / "model_choice.png")
    plt.close(figure)
    tolerances = plan("parscale", context.full)["model_choice"]["tolerances"]
    table = []
    for biot in (1e-3, 1e-2, 0.1, 1.0, 2.0, 10.0, 25.0):
        for tolerance in tolerances:
            result = recommend(biot, tolerance)
            table.append(dict(biot=biot, tolerance=tolerance, model=result.model,
                              nodes=result.nodes, estimated_error=result.estimated_error,
                              lumped_error=result.lumped_error,
                              time_step_fourier=result.time_step_fourier))
    write_json_atomic(context.directory / "model_choice.json",
                      dict(biot=biots, fourier=fouriers, lumped_error=lumped_error,
                           one_d_error=one_d_error, recommendations=table))
    lines = ["### Model choice: lumped vs 1-D", "",
             f"![model choice]({context.relative(context.directory / 'model_choice.png')})", "",
             "`parscale.recommend(biot, tolerance)` (CLI: `python -m parscale recommend --biot 2 "
             "--tolerance 1e-3`) picks the cheapest model meeting the tolerance in mean and "
             "surface temperature of a cooling transient:", "",
             "| Bi | tolerance | model | nodes | estimated error | lumped error | BDF2 step [R²/a] |",
             "|---:|---:|---|---:|---:|---:|---:|"]
    for row in table:
        lines.append(f"| {row['biot']:g} | {row['tolerance']:g} | {row['model']} | "
                     f"{row['nodes']} | {row['estimated_error']:.1e} | {row['lumped_error']:.1e}"
                     f" | {row['time_step_fourier']:.2g} |")
    lines.append("")
    return "\n".join(lines)


def speed_benchmark(context):
    settings = plan("parscale", context.full)["benchmark"]
    rows = benchmark.run(counts=tuple(settings["particle_counts"]),
                         node_counts=tuple(settings["node_counts"]), progress=context.progress,
                         per_particle_limit=settings["per_particle_limit"])
    write_json_atomic(context.directory / "benchmark.json",
                      dict(description=benchmark.__doc__, rows=rows))
    return "\n".join(["### Benchmark: time per coupling step at matched accuracy", "",
                      benchmark.markdown_table(rows), "",
                      "Per-particle CVODE calls a Python right-hand side through scikit-sundae; "
                      "ParScale's C++ callbacks are cheaper, so against ParScale itself the "
                      "speed-up is smaller than listed (its per-particle solver overhead "
                      "remains).", ""])


def run(context) -> str:
    parts = []
    for name, section in (("verification", verification), ("Bi sweep", biot_sweep),
                          ("stability", stability), ("model choice", model_choice),
                          ("speed vs accuracy", speed_accuracy),
                          ("benchmark", speed_benchmark)):
        context.progress(f"{name} …")
        started = time.perf_counter()
        result = section(context)
        text = result[0] if isinstance(result, tuple) else result
        parts.append(text + f"\n_{name}: {time.perf_counter() - started:.1f} s_\n")
    write_text_atomic(context.directory / "README.md", "\n".join(parts))
    return "\n".join(parts)
