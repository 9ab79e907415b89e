"""./Allrun stage ``fluid_bed``: the fluid-coupled sheared bed (issue 6).

1. Exchange stability (:func:`exchange_stability`): one lumped (or radially resolved) particle
   batch and its fluid, one interval after another, for a grid of x = dt alpha S / (m c_p) and
   r = fluid-to-solid heat capacity ratio; where the explicit exchange fails against the theory
   of :mod:`coupling.fluid` (Eqs. in its docstring), and that the semi-implicit one holds there.
   Chart ``exchange_stability.png``, data ``exchange_stability.json``.
2. The fluid-coupled bed (:func:`fluid_bed_comparison`): the coupled LIGGGHTS-parscale bed of
   :mod:`coupling.bed` with the paper's fixed T_f, and with a fluid that warms
   (:class:`coupling.fluid.FluidColumn`: same alpha, and Gunn's alpha), over a few (Bi, Pi)
   points: conductive flux (Eq. 10) and transferred heat (Eq. 11) in region B. Chart
   ``fluid_bed_fluxes.png``, data ``fluid_bed_fluxes.json``.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from coupling.bed import CoupledBed, CouplingOptions
from coupling.fluid import (FluidColumn, amplification_factor, couple_interval,
                            explicit_stability_limit)
from coupling.fluid_exchange import ConstantExchange
from coupling.openfoam_fluid import cell_sources, compare
from liggghts.case import ShearedBedCase
from parscale import DivergenceError, Particles, ParticleHeatSolver
from pyutils import bed_fluxes, openfoam
from pyutils.correlations import Nu_packed_bed_Gunn
from pyutils.io import save_figure_atomic, write_json_atomic
from stages import plans
from stages.fluid_bed_openfoam import _live_chart, compare_coupled_runs, report_lines

# ---------------------------------------------------------------------------- 1. stability
#: the configurations charted: (label, exchange scheme, parscale scheme, integrator, Bi)
_PLANS = plans.load("fluid_bed")  # stages/plans/fluid_bed.toml
#: the stability map's configurations: (label, exchange, scheme, integrator, Bi or None)
STABILITY_CASES = tuple((case["label"], case["exchange"], case["scheme"], case["integrator"],
                         case.get("biot")) for case in _PLANS["stability_cases"])


def _lattice(per_side: int, cells: int, side: float) -> np.ndarray:
    grid = (np.arange(per_side) + 0.5) * side / per_side
    x, z = np.meshgrid(grid, grid)
    plane = np.stack([x.ravel(), np.zeros(x.size), z.ravel()], axis=1)
    return np.concatenate([plane + [0.0, k + 0.5, 0.0] for k in range(cells)])


def exchange_growth(exchange: str, x: float, r: float, *, scheme: str = "lumped",
                    integrator: str = "backward_euler", biot: float | None = None,
                    intervals: int = 30) -> float:
    """max_k |D_k| / |D_0| over ``intervals`` coupling intervals of identical particles and
    their fluid (3 periodic cells of 2 x 2 spheres, d = 1 m, m c_p = pi/6 J/K each, fixed alpha
    = 1 W m-2 K-1), D = mean particle temperature - fluid temperature; inf when the run blew
    up. > 1: unstable. ``x`` = dt alpha S/(m c_p), ``r`` = C_fluid / sum m c_p per cell."""
    per_side, cells, side = 2, 3, 3.0
    positions = _lattice(per_side, cells, side)
    count = len(positions)
    radius, alpha = 0.5, 1.0
    particle_capacity = math.pi / 6.0  # rho_p c_p = 1
    time_step = x * particle_capacity / (alpha * math.pi)
    voidage = 1.0 - per_side**2 * particle_capacity / (side * side)
    fluid_capacity = r * particle_capacity * per_side**2  # per cell [J/K]
    fluid = FluidColumn(bottom=0.0, top=float(cells), cells=cells, cross_section=side * side,
                        particle_diameter=1.0, density=1.0,
                        heat_capacity=fluid_capacity / (voidage * side * side),
                        conductivity=0.0, viscosity=1.0, initial_temperature=300.0,
                        boundary="periodic", correlation="constant",
                        heat_transfer_coefficient=alpha, exchange=exchange)
    conductivity = 1.0 if biot is None else alpha * 2.0 * radius / biot
    particles = Particles.create(count, radius, conductivity, 1.0, 1.0)
    options = {"check_stability": False} if integrator == "explicit_euler" else {}
    solver = ParticleHeatSolver(particles, nodes=10, scheme=scheme, integrator=integrator,
                                initial_temperature=400.0, **options)
    velocities = np.zeros_like(positions)
    start = 100.0
    largest = 1.0
    try:
        with np.errstate(all="raise", under="ignore"):
            for _ in range(intervals):
                couple_interval(fluid, solver, positions, velocities, radius, time_step)
                difference = float(np.mean(solver.mean_temperature) - fluid.temperature.mean())
                largest = max(largest, abs(difference) / start)
    except (FloatingPointError, DivergenceError, OverflowError):
        return math.inf
    return largest


def exchange_stability(directory: Path, *, points: int = 17, intervals: int = 30) -> dict:
    """The stability map: measured growth on a points x points grid of x and r per
    configuration of :data:`STABILITY_CASES`, the theory's classification, their agreement."""
    x_values = np.logspace(-3, 3, points)
    r_values = np.logspace(-3, 3, points)
    started = time.perf_counter()
    cases = []
    for label, exchange, scheme, integrator, biot in STABILITY_CASES:
        schemes = scheme.split("+")
        growth = np.empty((points, points))  # [r index, x index]
        for i, r in enumerate(r_values):
            for j, x in enumerate(x_values):
                growth[i, j] = max(exchange_growth(
                    exchange, float(x), float(r), scheme=name, integrator=integrator,
                    biot=(biot if name != "lumped" else None), intervals=intervals)
                    for name in schemes)
        unstable = growth > 1.0 + 1e-9
        particle = "explicit" if integrator == "explicit_euler" else "implicit"
        theory = np.abs(amplification_factor(exchange, x_values[None, :], r_values[:, None],
                                             particle=particle)) > 1.0
        lumped = schemes == ["lumped"]
        cases.append({"label": label, "exchange": exchange, "scheme": scheme,
                      "integrator": integrator, "biot": biot, "growth": growth,
                      "unstable": unstable, "theory_unstable": theory,
                      "agreement": float(np.mean(unstable == theory)) if lumped else None,
                      "unstable_points": int(unstable.sum())})
    elapsed = time.perf_counter() - started
    data = {"x": x_values, "r": r_values, "intervals": intervals, "cases": cases,
            "cpu_time_s": elapsed,
            "definition": "x = dt alpha S/(m c_p), r = eps rho_f c_f V_cell / sum m c_p; "
                          "unstable: max |D_k|/|D_0| > 1 over the intervals or a blow-up"}
    write_json_atomic(directory / "exchange_stability.json", data)
    _stability_chart(directory / "exchange_stability.png", data)
    return data


def _stability_chart(path: Path, data: dict) -> Path:
    x, r = np.asarray(data["x"]), np.asarray(data["r"])
    figure, axes = plt.subplots(2, 2, figsize=(10, 9), sharex=True, sharey=True)
    axes = axes.ravel()
    line_r = np.logspace(-3, 3, 400)
    for axis, case in zip(axes, data["cases"]):
        unstable = np.asarray(case["unstable"])
        X, R = np.meshgrid(x, r)
        axis.scatter(X[~unstable], R[~unstable], s=14, marker="o", facecolors="none",
                     edgecolors="tab:green", label="measured stable")
        axis.scatter(X[unstable], R[unstable], s=18, marker="x", color="tab:red",
                     label="measured unstable")
        particle = "explicit" if case["integrator"] == "explicit_euler" else "implicit"
        if case["exchange"] == "explicit":
            limit = explicit_stability_limit(line_r, particle=particle)
            finite = np.isfinite(limit)
            text = "2r/(1+r)" if particle == "explicit" else "2r/(1-r)"
            axis.plot(limit[finite], line_r[finite], "k-", lw=1.5,
                      label=f"theory: x = {text}")
        else:
            axis.text(2e-3, 1e2, "theory: stable for all x, r (0 < g < 1)", fontsize=8,
                      backgroundcolor="white")
        agreement = case["agreement"]
        title = case["label"]
        if agreement is not None:
            title += f"\nagreement with theory {100 * agreement:.1f} %"
        axis.set_title(title, fontsize=8)
        axis.set_xscale("log")
        axis.set_yscale("log")
        axis.set_xlim(x[0] / 1.5, x[-1] * 1.5)
        axis.set_ylim(r[0] / 1.5, r[-1] * 1.5)
        axis.set_xlabel(r"$x = \Delta t\,\alpha S/(m c_p)$")
        axis.legend(fontsize=7, loc="lower right")
    for axis in axes[::2]:
        axis.set_ylabel(r"$r = \epsilon\rho_f c_f V_{cell} / \sum m c_p$ (fluid / solid)")
    figure.suptitle("Particle-fluid heat exchange: where the explicit exchange fails, and the "
                    "semi-implicit one holds", fontsize=10)
    figure.tight_layout()
    save_figure_atomic(figure, path)
    plt.close(figure)
    return path


# ---------------------------------------------------------------------------- 2. the bed
#: the fluid of the fluid-coupled bed, in the paper's units (d_p = rho_p = lambda_p = gamma = 1)
#: (heat capacity and density ratios, Pr, renewal number: what each is, the plan file)
FLUID_BED = dict(_PLANS["fluid"])
VARIANTS = ("fixed", "warming", "warming_gunn")


def fluid_for_case(case, variant: str, *, renewal_number: float | None = None):
    """The alpha/T_f provider of one variant for a :class:`liggghts.case.ShearedBedCase`:
    "fixed" (paper: fixed alpha = Bi lambda_p/d_p and T_f), "warming" (same alpha, a fluid
    column that warms; gas renewal N_r at T_f), "warming_gunn" (alpha from Gunn with local
    voidage and slip). The fluid conductivity is the one for which Gunn's Nu at Re = 0 and the
    bed's mean voidage gives the case's alpha (Bi = Nu lambda_f / lambda_p, Eq. 21)."""
    if variant == "fixed":
        return ConstantExchange.from_case(case)
    if variant not in VARIANTS:
        raise ValueError(f"variant = {variant!r} is not one of {VARIANTS}")
    voidage = 1.0 - case.volume_fraction
    conductivity = case.heat_transfer_coefficient * case.particle_diameter / Nu_packed_bed_Gunn(
        0.0, FLUID_BED["prandtl"], voidage)
    density = FLUID_BED["density_ratio"] * case.particle_density
    volumetric = FLUID_BED["heat_capacity_ratio"] * case.particle_density * case.heat_capacity
    heat_capacity = volumetric / density
    number = FLUID_BED["renewal_number"] if renewal_number is None else renewal_number
    specific_surface = 6.0 * case.volume_fraction / case.particle_diameter
    renewal = number * specific_surface * case.heat_transfer_coefficient / (voidage * volumetric)
    options = dict(density=density, heat_capacity=heat_capacity, conductivity=conductivity,
                   viscosity=FLUID_BED["prandtl"] * conductivity / heat_capacity,
                   renewal_rate=renewal, renewal_temperature=case.fluid_temperature,
                   extrapolate=True)
    if variant == "warming":
        options.update(correlation="constant",
                       heat_transfer_coefficient=case.heat_transfer_coefficient)
    return FluidColumn.for_sheared_bed(case, **options)


def fluid_bed_point(case, variant: str, directory: Path, *, settle_strain: float,
                    average_strain: float, samples_per_strain: float = 4.0,
                    progress=None) -> dict:
    """Run the coupled bed of ``case`` with the provider of ``variant``; region B's conductive
    flux (Eq. 10, from the surface temperatures the contacts see) and transferred heat rate
    (particles to fluid, Eq. 11, from parscale's exact fluid ledger), normalised by q_s (Eq. 15)
    and q_s A_xz; time averages over the last ``average_strain`` strain units."""
    started = time.perf_counter()
    fluid = fluid_for_case(case, variant)
    low, high = case.region_b_bounds
    cross_section = case.box_length * case.box_width
    volume = (high - low) * cross_section
    box = [case.box_length, case.box_height, case.box_width]
    q_s = case.reference_flux
    every = max(int(round(case.steps_per_strain / samples_per_strain)), 1)
    samples = max(int(round(average_strain * samples_per_strain)), 4)
    conduction, times, from_fluid, removed_upper, removed_lower = [], [], [], 0.0, 0.0
    middle = 0.5 * (low + high)
    edges = np.linspace(low, high, 14)
    particle_profile, fluid_profile = [], []
    with CoupledBed(case, directory, fluid=fluid, options=CouplingOptions()) as bed:
        bed.advance(int(round(settle_strain * case.steps_per_strain)))
        start_ledger = bed.energy_ledger()
        fluid_heat = bed.solver.fluid_heat.copy()
        for _ in range(samples):
            bed.advance(every)
            snap = bed.snapshot()
            # heat each particle gave the fluid in the interval, by half of B at its end
            given = fluid_heat - bed.solver.fluid_heat
            fluid_heat = bed.solver.fluid_heat.copy()
            y_rows = snap.positions[snap.profile_ids - 1, 1]
            removed_upper += float(given[(y_rows > middle) & (y_rows < high)].sum())
            removed_lower += float(given[(y_rows > low) & (y_rows <= middle)].sum())
            contacts = bed_fluxes.find_contacts(snap.positions, snap.radii, box)
            conduction.append(bed_fluxes.conductive_flux(
                contacts, snap.positions, snap.surface_temperature, case.thermal_conductivity,
                (low, high), volume)[1])
            times.append(snap.time)
            from_fluid.append(snap.ledger["from_fluid"])
            is_bed = snap.types == 1
            particle_profile.append(bed_fluxes.mean_profile(
                snap.positions[is_bed, 1], snap.mean_temperature[is_bed], edges)[1])
            if isinstance(fluid, FluidColumn):
                fluid_profile.append(fluid.temperature.copy())
        ledger = bed.energy_ledger()
        timings = dict(bed.timings)
        final = None
        if isinstance(fluid, FluidColumn):  # the state the OpenFOAM comparison starts from
            rows = snap.profile_ids - 1
            final = {"positions": snap.positions[rows], "radii": snap.radii[rows],
                     "alpha": bed.alpha_rows.copy(), "surface": bed.solver.surface_temperature,
                     "fluid_temperature": fluid.temperature.copy(),
                     "voidage": fluid.voidage.copy()}
    times = np.asarray(times)
    duration = times[-1] - (times[0] - every * case.time_step)
    transferred = -(from_fluid[-1] - start_ledger["from_fluid"]) / duration
    conduction = np.asarray(conduction) / q_s
    average = bed_fluxes.batch_means(conduction, batches=4)
    result = {
        "variant": variant, "biot": case.biot, "peclet": case.peclet, "pi": case.pi_number,
        "conductive_flux": average.mean, "conductive_flux_error": average.standard_error,
        "transferred_heat": transferred / (abs(q_s) * cross_section),
        "transferred_heat_rate_W": transferred,
        # heat the fluid takes from the hot half of B (and gives the cold half), / (|q_s| A)
        "transferred_upper": removed_upper / duration / (abs(q_s) * cross_section),
        "transferred_lower": removed_lower / duration / (abs(q_s) * cross_section),
        "particle_profile_y": 0.5 * (edges[1:] + edges[:-1]),
        "particle_profile": np.nanmean(np.asarray(particle_profile), axis=0),
        "wall_time_s": time.perf_counter() - started, "timings_s": timings,
        "steps": int(round(settle_strain * case.steps_per_strain)) + samples * every,
        "energy_relative_residual": ledger["relative_residual"],
    }
    if isinstance(fluid, FluidColumn):
        fluid_ledger = fluid.energy_ledger()
        total = (ledger["stored_change"] + fluid_ledger["change"] - ledger["from_top"]
                 - ledger["from_bottom"] - fluid_ledger["boundary_conduction"]
                 - fluid_ledger["advection"] - fluid_ledger["renewal"])
        scale = abs(ledger["from_top"]) + abs(ledger["from_bottom"])
        result.update(fluid_profile_y=fluid.cell_centres,
                      fluid_profile=np.mean(np.asarray(fluid_profile), axis=0),
                      fluid_energy_relative_residual=total / scale,
                      mean_reynolds=float(np.mean(fluid.last_reynolds)),
                      renewal_rate=fluid.renewal_rate, final_state=final)
    if progress:
        progress(f"  {variant}: Bi {case.biot:g} Pe {case.peclet:g}: q_cond/q_s "
                 f"{average.mean:.4g} +- {average.standard_error:.2g}, Q_trans/(q_s A) "
                 f"upper half {result['transferred_upper']:.4g}, lower half "
                 f"{result['transferred_lower']:.4g} ({result['wall_time_s']:.1f} s)")
    return result


#: (Bi, Pe) of the fluid-coupled bed points (Pi = Pe / Bi, Eq. 22)
QUICK_POINTS = tuple(tuple(point) for point in _PLANS["quick"]["bed_points"])
FULL_POINTS = tuple(tuple(point) for point in _PLANS["full"]["bed_points"])


def strains_for(case) -> tuple[float, float]:
    """(settle, average) strain units. Settle: nine particle cooling times
    tau_p = m c_p / (alpha S) = 2 Pi / 3 strain units (d_p = gamma = 1), at least 6, at most
    15 (measured at Bi = Pe = 1, 4 x 15 x 4 box: q_cond and Q_trans still drift by 10-40 %
    between 2 and 6 strains, by < 5 % (within the error) between 6 and 10); average: 4."""
    cooling_strain = case.particle_density * case.heat_capacity * case.particle_diameter \
        / (6.0 * case.heat_transfer_coefficient) * case.shear_rate
    return float(min(max(9.0 * cooling_strain, 6.0), 15.0)), 4.0


def fluid_bed_comparison(directory: Path, *, full: bool, progress=None) -> dict:
    """Every (Bi, Pe) point with the three variants; JSON and chart."""
    points = FULL_POINTS if full else QUICK_POINTS
    side = _PLANS["full" if full else "quick"]["bed_lateral"]
    results = []
    for biot, peclet in points:
        case = ShearedBedCase(length_ratio=side, width_ratio=side, biot=biot, peclet=peclet)
        settle, average = strains_for(case)
        for variant in VARIANTS:
            results.append(fluid_bed_point(case, variant, directory / "runs"
                                           / f"bi{biot:g}_pe{peclet:g}_{variant}",
                                           settle_strain=settle, average_strain=average,
                                           progress=progress))
    states = [r.pop("final_state", None) for r in results]
    data = {"points": [list(p) for p in points], "box": [side, 15, side],
            "fluid": FLUID_BED, "results": results}
    write_json_atomic(directory / "fluid_bed_fluxes.json", data)
    first = next(i for i, r in enumerate(results) if r["variant"] == "warming")
    data["openfoam"] = openfoam_check(directory, results[first], states[first],
                                      ShearedBedCase(length_ratio=side, width_ratio=side,
                                                     biot=results[first]["biot"],
                                                     peclet=results[first]["peclet"]),
                                      progress=progress)
    data["openfoam_live"] = stage_check(directory, full=full, progress=progress)
    _bed_chart(directory / "fluid_bed_fluxes.png", data)
    return data


def fluid_options_for(case, variant: str = "warming_gunn", *,
                      renewal_number: float | None = None) -> dict:
    """The fluid of the fluid_bed stage's ``variant`` (:func:`stages.fluid_bed.
    fluid_for_case`: same properties, renewal, correlation) as keyword arguments for
    :meth:`FluidColumn.for_sheared_bed` / :meth:`OpenFOAMFluidColumn.for_sheared_bed`."""
    fluid = fluid_for_case(case, variant, renewal_number=renewal_number)
    options = dict(density=fluid.density, heat_capacity=fluid.heat_capacity,
                   conductivity=fluid.conductivity, viscosity=fluid.viscosity,
                   renewal_rate=fluid.renewal_rate,
                   renewal_temperature=fluid.renewal_temperature,
                   extrapolate=fluid.extrapolate, correlation=fluid.correlation)
    if fluid.correlation == "constant":
        options["heat_transfer_coefficient"] = fluid.heat_transfer_coefficient
    return options


def stage_check(directory, *, full: bool, progress=None) -> dict:
    """The fluid_bed stage's live OpenFOAM run (issue 6, item 5): :func:`compare_coupled_runs`
    on the 4 x 15 x 4 d_p bed at Bi = Pe = 1 with the stage's Gunn fluid (renewal N_r = 1),
    coupled every 100 DEM steps, 10 intervals (quick, ~6 s) or 40 (full, 10 strain units);
    JSON ``openfoam_live.json`` and chart ``openfoam_live.png`` in ``directory``."""
    directory = Path(directory)
    if not openfoam.available():
        return {"skipped": "OpenFOAM not installed"}
    case = ShearedBedCase(length_ratio=4, width_ratio=4, biot=1.0, peclet=1.0)
    result = compare_coupled_runs(case, directory / "openfoam_live", interval=100,
                                  intervals=_PLANS["full" if full else "quick"][
                                      "openfoam_intervals"],
                                  fluid_options=fluid_options_for(case))
    result["biot"], result["peclet"], result["box"] = 1.0, 1.0, [4, 15, 4]
    result["chart"] = str(_live_chart(directory / "openfoam_live.png", result))
    write_json_atomic(directory / "openfoam_live.json", result)
    if progress:
        progress(f"  OpenFOAM fluid in the loop: |dT_f| "
                 f"{result['max_abs_profile_difference_K']:.2g} K (fluid change "
                 f"{result['max_abs_fluid_change_K']:.3g} K), OpenFOAM "
                 f"{result['openfoam_s_per_call']:.2f} s per interval, runs "
                 f"{result['wall_s_openfoam']:.1f} s vs {result['wall_s_embedded']:.1f} s")
    return result


def openfoam_check(directory: Path, result: dict, state: dict, case, *, intervals: int = 50,
                   progress=None) -> dict:
    """The fluid, from a uniform T_f, under the bed's final particles (warming variant) frozen
    at their surface temperatures and alpha, advanced by the embedded column and by OpenFOAM
    (:func:`coupling.openfoam_fluid.compare`) with the voidage set to its bed mean (the
    OpenFOAM case's one DT). The time step is the explicit limit's quarter: OpenFOAM v1912
    treats the exchange sink explicitly (dt |Sp| < 2), the embedded column does not need it."""
    if not openfoam.available():
        return {"skipped": "OpenFOAM not installed"}
    fluid = fluid_for_case(case, "warming")
    column = FluidColumn.for_sheared_bed(
        case, density=fluid.density, heat_capacity=fluid.heat_capacity,
        conductivity=fluid.conductivity, viscosity=fluid.viscosity,
        renewal_rate=fluid.renewal_rate, renewal_temperature=fluid.renewal_temperature,
        correlation="constant", heat_transfer_coefficient=case.heat_transfer_coefficient,
        voidage=float(np.mean(state["voidage"])),
        initial_temperature=case.fluid_temperature)  # uniform start: a large change
    constant, coefficient = cell_sources(column, state["positions"], state["radii"],
                                         state["alpha"], state["surface"])
    rate = float(np.max(-coefficient / column.heat_capacity_per_cell)) + column.renewal_rate
    time_step = 0.5 / rate
    check = compare(column, constant, coefficient, directory / "openfoam_fluid_column",
                    time_step=time_step, intervals=intervals)
    check["explicit_limit_time_step_s"] = 2.0 / rate
    check["dem_time_step_s"] = case.time_step
    check["dem_step_over_explicit_limit"] = case.time_step * rate / 2.0
    write_json_atomic(directory / "openfoam_fluid_column.json", check)
    if progress:
        progress(f"  OpenFOAM fluid column: |dT| {check['max_abs_difference_explicit_K']:.2g} K "
                 f"(same treatment), {check['max_abs_difference_implicit_K']:.2g} K against the "
                 f"implicit exchange, change {check['max_abs_change_K']:.3g} K; OpenFOAM "
                 f"{check['openfoam_wall_s']:.2f} s, embedded {check['embedded_wall_s']:.4f} s")
    return check


def _bed_chart(path: Path, data: dict) -> Path:
    results = data["results"]
    figure, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    styles = {"fixed": ("k", "o", "fixed T_f (paper)"),
              "warming": ("tab:red", "s", "warming fluid, paper's alpha"),
              "warming_gunn": ("tab:blue", "^", "warming fluid, Gunn alpha")}
    labels = [f"Bi={p[0]:g}\nPe={p[1]:g}\nPi={p[1] / p[0]:g}" for p in data["points"]]
    positions = np.arange(len(labels))
    for offset, variant in zip((-0.2, 0.0, 0.2), VARIANTS):
        colour, marker, label = styles[variant]
        rows = [r for r in results if r["variant"] == variant]
        axes[0].errorbar(positions + offset, [r["conductive_flux"] for r in rows],
                         yerr=[r["conductive_flux_error"] for r in rows], fmt=marker,
                         color=colour, label=label, capsize=3)
        axes[1].plot(positions + offset, [r["transferred_upper"] for r in rows], marker,
                     color=colour, label=label)
    for axis, title in ((axes[0], "conductive flux in B, $q^{cond}_y / q_s$ (Eq. 10, 15)"),
                        (axes[1], "heat to the fluid from the hot half of B, "
                                  "$Q^{trans} / (|q_s| A_{xz})$ (Eq. 11)")):
        axis.set_xticks(positions, labels, fontsize=8)
        axis.set_title(title, fontsize=9)
        axis.set_yscale("log")
        axis.legend(fontsize=7)
    # profiles of the middle point
    middle = data["points"][len(data["points"]) // 2]
    for variant in VARIANTS:
        colour, marker, label = styles[variant]
        row = next(r for r in results if r["variant"] == variant and r["biot"] == middle[0]
                   and r["peclet"] == middle[1])
        axes[2].plot(row["particle_profile"], row["particle_profile_y"], marker + "-",
                     color=colour, label=f"particles, {label}", ms=4)
        if "fluid_profile" in row:
            axes[2].plot(row["fluid_profile"], row["fluid_profile_y"], "--", color=colour,
                         label=f"fluid, {label}")
    axes[2].set_xlabel("mean temperature [K]")
    axes[2].set_ylabel("y [m] (d_p = 1)")
    axes[2].set_title(f"profiles at Bi = {middle[0]:g}, Pe = {middle[1]:g}", fontsize=9)
    axes[2].legend(fontsize=6)
    figure.tight_layout()
    save_figure_atomic(figure, path)
    plt.close(figure)
    return path


# ---------------------------------------------------------------------------- the stage
def run(context) -> str:
    """The ``fluid_bed`` stage of ``./Allrun`` (see :mod:`stages.allrun`)."""
    directory = context.directory
    points = _PLANS["full" if context.full else "quick"]["stability_points"]
    context.progress(f"exchange stability map, {points} x {points} (x, r) per configuration")
    stability = exchange_stability(directory, points=points)
    context.progress(f"  {stability['cpu_time_s']:.1f} s")
    context.progress("fluid-coupled bed: fixed T_f vs warming fluid")
    bed = fluid_bed_comparison(directory, full=context.full, progress=context.progress)
    lines = ["Issue 6: the sheared bed with a fluid that warms (coupling.fluid.FluidColumn, "
             "1-D finite volumes along y) against the paper's fixed T_f.", "",
             "### Exchange stability", "",
             f"![exchange stability]({context.relative(directory / 'exchange_stability.png')})",
             "",
             "x = dt alpha S/(m c_p), r = fluid-to-solid heat capacity per cell; measured with "
             f"parscale over {stability['intervals']} intervals per point "
             f"({stability['cpu_time_s']:.1f} s CPU).", ""]
    for case in stability["cases"]:
        agreement = ("" if case["agreement"] is None
                     else f", agreement with theory {100 * case['agreement']:.1f} %")
        lines.append(f"- {case['label']}: {case['unstable_points']} unstable points of "
                     f"{points * points}{agreement}")
    lines += ["", "### Fluid-coupled bed", "",
              f"![fluxes]({context.relative(directory / 'fluid_bed_fluxes.png')})", "",
              f"Box {bed['box'][0]} x 15 x {bed['box'][2]} d_p, phi = 0.64, gamma_dot = 0.1; "
              f"fluid: rho_f c_f / (rho_p c_p) = {FLUID_BED['heat_capacity_ratio']:g}, "
              f"Pr = {FLUID_BED['prandtl']:g}, renewal number N_r = "
              f"{FLUID_BED['renewal_number']:g} (gas supply at T_f).", "",
              "| Bi | Pe | Pi | variant | q_cond/q_s | Q_trans hot half/(q_s A) | "
              "energy residual | wall time [s] |", "|---|---|---|---|---|---|---|---|"]
    for row in bed["results"]:
        residual = row.get("fluid_energy_relative_residual", row["energy_relative_residual"])
        lines.append(f"| {row['biot']:g} | {row['peclet']:g} | {row['pi']:g} | "
                     f"{row['variant']} | {row['conductive_flux']:.4g} +- "
                     f"{row['conductive_flux_error']:.2g} | {row['transferred_upper']:.4g} | "
                     f"{residual:.1e} | {row['wall_time_s']:.1f} |")
    check = bed.get("openfoam", {})
    if "skipped" in check:
        lines += ["", f"OpenFOAM option: skipped ({check['skipped']})."]
    elif check:
        lines += ["", "### OpenFOAM fluid column (openfoam_cases/fluid_column)", "",
                  f"The fluid, from a uniform T_f, under the final particles of the first "
                  f"warming run (frozen), "
                  f"{check['intervals']} steps of {check['time_step']:.3g} s, {check['cells']} "
                  f"cells, uniform voidage: OpenFOAM vs embedded column "
                  f"{check['max_abs_difference_explicit_K']:.2g} K with the same (explicit) "
                  f"source treatment (tolerance 1e-9 K), "
                  f"{check['max_abs_difference_implicit_K']:.2g} K against the embedded implicit "
                  f"exchange, for a change of {check['max_abs_change_K']:.3g} K. Cost: OpenFOAM "
                  f"{check['openfoam_wall_s']:.2f} s, embedded {check['embedded_wall_s']:.4f} s. "
                  f"OpenFOAM v1912 treats the exchange sink explicitly: its stable step is "
                  f"{check['explicit_limit_time_step_s']:.2g} s, the DEM step "
                  f"{check['dem_time_step_s']:.2g} s is {check['dem_step_over_explicit_limit']:.1f}"
                  f" times that; the embedded semi-implicit exchange has no limit."]
    lines += report_lines(bed.get("openfoam_live", {}), context.relative)
    return "\n".join(lines) + "\n"
