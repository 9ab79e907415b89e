"""``./Allrun`` stage ``sphere_cht``: does the 1-D particle model hold for one cooling sphere?

The paper's Sect. 3.2 (Figs. 2-3, Table 3) with the real OpenFOAM: for each parameter set an
axisymmetric conjugate heat-transfer case (pyutils.sphere_cht) at several mesh levels, its steady
Nusselt number with an estimated discretisation error (Richardson extrapolation), and the 1-D
model (parscale.cooling_curve, checked against the exact series of pyutils.analytical) with Bi
from (i) the CFD's own Nu and (ii) each correlation of pyutils.correlations, against the CFD's
volume-averaged solid temperature. The paper's Bi values for Nikrityuk's DNS and its 2 %-5 %
statement are drawn on the charts as data (pyutils/data/forgber2017.toml, [sphere_cht]).

Quick mode: Re = 10 only, mesh levels 1-3 (a few minutes). Full mode: the Fig. 2 set
(Re = 1, 10, 50, 100; lambda_p/lambda_f = 7; Pr = 0.7) and the Fig. 3 set (Pr = 4.3,
lambda_p/lambda_f = 1.37; Re = 1, 100), mesh levels 1-3 each, a domain study at Re = 1 and 100,
Fig. 3-like pictures and the surface-temperature profiles that show the Re = 1 asymmetry, and
the geometry study: one 3-D case (quarter domain, two symmetry planes) at Re = 10 against the
wedge's mesh levels, its Nu and theta(Fo) error and its cost ratio
(``python -m stages.sphere_cht --geometry-study DIR`` runs that part alone).

Deviations are |theta_1D - theta_CFD| in units of the initial difference (theta_0 = 1), the
measure of the paper's "2 %-5 %".
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import parscale  # noqa: E402
from parscale import Particles, ParticleHeatSolver
from pyutils import sphere_cht
from pyutils import correlations
from pyutils.correlations import CORRELATIONS
from pyutils.cli import main_wrapper
from pyutils.io import claim_folder, hold_folder, save_figure_atomic, write_json_atomic
from pyutils.paper_reference import PAPER_FILE, paper_values
from stages import plans, sphere_cht_pictures

#: the paper's values of Sect. 3.2 (its [sphere_cht] table)
REFERENCE = PAPER_FILE

_PLANS = plans.load("sphere_cht")  # stages/plans/sphere_cht.toml
#: name -> (title, SphereChtParameters keyword arguments)
PARAMETER_SETS = {name: (entry["title"], dict(entry["parameters"]))
                  for name, entry in _PLANS["sets"].items()}
QUICK_SETS = tuple(_PLANS["quick"]["sets"])
MESH_LEVELS = tuple(_PLANS["mesh"]["levels"])
#: refinement ratio between mesh levels (each direction)
REFINEMENT = math.sqrt(2.0)
#: domain study: set -> enlarged (domain_radius, upstream_length, downstream_length), level 1
DOMAIN_STUDY = {name: tuple(sizes) for name, sizes in _PLANS["full"]["domain_study"].items()}
#: Fig. 3 pictures: set -> Fo
PICTURES = dict(_PLANS["full"]["pictures"])
FOURIER_MAX = 1.0
#: geometry study (full mode): the 3-D case's parameter set and mesh level
GEOMETRY_STUDY = (_PLANS["geometry_study"]["set"], _PLANS["geometry_study"]["mesh_level"])
#: the 1 % target of the 1-D model with the CFD's Nu holds for Re >= this
TARGET_REYNOLDS = 10.0


def richardson(values: list[float], ratio: float = REFINEMENT) -> dict:
    """Richardson extrapolation of a quantity on three successively refined meshes.

    Observed order p = ln(|f1 - f2| / |f2 - f3|) / ln(ratio); if the differences change sign or
    p falls outside [0.5, 4] the nominal second order is used (``order_observed`` False). The
    error estimate of each level is |f - f_extrapolated|; ``gci`` is the finest level's grid
    convergence index with the usual safety factor 1.25.
    """
    f1, f2, f3 = values[-3:]
    nominal = 2.0
    observed = False
    order = nominal
    if (f1 - f2) * (f2 - f3) > 0 and f2 != f3:
        candidate = math.log(abs(f1 - f2) / abs(f2 - f3)) / math.log(ratio)
        if 0.5 <= candidate <= 4.0:
            order, observed = candidate, True
    extrapolated = f3 + (f3 - f2) / (ratio**order - 1.0)
    return {"extrapolated": extrapolated, "order": order, "order_observed": observed,
            "errors": [abs(value - extrapolated) for value in values],
            "gci": 1.25 * abs(f3 - f2) / (ratio**order - 1.0)}


def one_d_curve(biot: float, fourier: np.ndarray) -> np.ndarray:
    """parscale's 1-D model (paper Eq. 8, Robin surface) at the CFD's Fourier numbers."""
    return parscale.cooling_curve(float(biot), np.asarray(fourier, float), nodes=25)


def one_d_transient(fourier: np.ndarray, biot: np.ndarray) -> np.ndarray:
    """The 1-D model driven by the CFD's own Bi(t) = Nu(t)/(lambda_p/lambda_f) step by step:
    what a spherically symmetric particle does with the true, time-dependent surface exchange.
    Its remaining difference from the CFD is the effect of the non-uniform surface temperature."""
    particles = Particles.create(1, radius=1.0, conductivity=1.0, density=1.0, heat_capacity=1.0)
    solver = ParticleHeatSolver(particles, nodes=25, integrator="exponential",
                                initial_temperature=2.0)
    mean = np.empty(len(fourier))
    previous = 0.0
    for index, (target, value) in enumerate(zip(fourier, biot)):
        solver.advance(target - previous, 1.0 / 400.0, heat_transfer_coefficient=value / 2.0,
                       fluid_temperature=1.0)
        previous = target
        mean[index] = solver.mean_temperature[0] - 1.0
    return mean


def _reference() -> dict:
    return paper_values("sphere_cht")


def _paper_biot(reference: dict, parameters) -> float | None:
    for table in ("fig2_caption", "fig3_caption"):
        block = reference[table]
        if not math.isclose(block["conductivity_ratio"], parameters.conductivity_ratio):
            continue
        if "prandtl" in block and not math.isclose(block["prandtl"], parameters.prandtl):
            continue
        if "prandtl" not in block and not math.isclose(parameters.prandtl, 0.7):
            continue
        for case in block["cases"]:
            if math.isclose(case["reynolds"], parameters.reynolds):
                return case["biot"]
    return None


#: a single Pr "reproduces" the paper's three Fig. 2 Bi with a correlation if the Pr each Re
#: needs agree within this factor (the implied Pr were seen while it was written; the
#: verdict is the same for any factor below the closest reading's 2.08)
FIG2_PRANDTL_SPREAD = 1.1


def paper_fig2_reading(reference: dict) -> dict:
    """What the paper's Fig. 2 Bi values imply (issue 23, item 5): each read as Nu with the
    paper's diameter-based Bi = Nu lambda_f / lambda_p (Eq. 21) and, as the alternative, a
    radius-based Bi = alpha R / lambda_p (Nu twice as large); for every registered single-sphere
    correlation the Pr it needs to give that Nu at each Re (pyutils.correlations.
    implied_prandtl), and whether one Pr serves all three (:data:`FIG2_PRANDTL_SPREAD`)."""
    block = reference["fig2_caption"]
    ratio = block["conductivity_ratio"]
    readings = {"diameter": 1.0, "radius": 2.0}
    rows = []
    for case in block["cases"]:
        row = {"reynolds": case["reynolds"], "biot": case["biot"],
               "nusselt": {name: case["biot"] * ratio * factor
                           for name, factor in readings.items()},
               "prandtl": {}}
        for name in correlations.names():
            row["prandtl"][name] = {reading: correlations.implied_prandtl(
                name, case["reynolds"], nusselt) for reading, nusselt in row["nusselt"].items()}
        rows.append(row)
    verdicts = {}
    for name in correlations.names():
        for reading in readings:
            values = [row["prandtl"][name][reading] for row in rows]
            finite = all(math.isfinite(v) for v in values)
            spread = max(values) / min(values) if finite else math.inf
            verdicts[f"{name}, {reading}"] = {"prandtl": values, "spread": spread,
                                              "one_prandtl": spread <= FIG2_PRANDTL_SPREAD}
    return {"rows": rows, "verdicts": verdicts, "conductivity_ratio": ratio,
            "spread_allowed": FIG2_PRANDTL_SPREAD}


def _run_levels(context, name: str, settings: dict) -> list[dict]:
    runs = []
    for level in MESH_LEVELS:
        parameters = sphere_cht.SphereChtParameters(mesh_level=level, **settings)
        context.progress(f"{name}: mesh level {level} ({parameters.label()})")
        result = sphere_cht.run_case(parameters, context.directory / "cases" / parameters.label())
        context.progress(f"{name}: level {level}: Nu = {result['steady_nusselt']['nusselt']:.4f}, "
                         f"{result['cells']['fluid'] + result['cells']['solid']} cells, "
                         f"{result['wall_time']:.0f} s")
        runs.append(result)
    return runs


def _compare(parameters, series: dict, nusselt: float, reference: dict) -> dict:
    """Max deviation up to Fo = 1 of the 1-D model with each Bi source against the CFD."""
    chosen = series["fourier"] <= FOURIER_MAX * (1 + 1e-9)
    fourier = np.asarray(series["fourier"])[chosen]
    cfd = np.asarray(series["theta_mean"])[chosen]
    sources = {"CFD Nu (this work)": nusselt}
    for label, correlation in CORRELATIONS.items():
        sources[label] = correlation(parameters.reynolds, parameters.prandtl)
    paper = _paper_biot(reference, parameters)
    if paper is not None:
        sources["paper's Bi for Nikrityuk's DNS"] = paper * parameters.conductivity_ratio
    rows, curves = {}, {}
    for label, value in sources.items():
        biot = float(parameters.biot_from_nusselt(value))
        model = one_d_curve(biot, fourier)
        difference = model - cfd
        index = int(np.argmax(np.abs(difference)))
        rows[label] = {"nusselt": float(value), "biot": biot,
                       "max_deviation": float(abs(difference[index])),
                       "signed_deviation": float(difference[index]),
                       "fourier_at_max": float(fourier[index])}
        curves[label] = model
    exact = sphere_cht.one_d_mean_theta(fourier, rows["CFD Nu (this work)"]["biot"])
    transient = one_d_transient(fourier, np.asarray(series["nusselt"])[chosen]
                                / parameters.conductivity_ratio)
    return {"rows": rows, "curves": curves, "fourier": fourier, "cfd": cfd,
            "parscale_vs_exact": float(np.max(np.abs(curves["CFD Nu (this work)"] - exact))),
            "transient_nu_deviation": float(np.max(np.abs(transient - cfd))),
            "transient_curve": transient}


def compare_geometries(three_d: dict, wedge_runs: list[dict], extrapolated: float) -> dict:
    """The 3-D case against the wedge's mesh levels (same parameters): relative Nu differences,
    the largest |theta_3D - theta_wedge| over the common Fo <= 1 (theta_0 units), the error of
    each against the wedge's Richardson-extrapolated Nu, and cost ratios (wall time of the whole
    chain, and the solvers' CPU time, which other load on the machine hardly changes)."""
    def cpu(run):
        times = run.get("solver_cpu_time") or {}
        values = [value for value in times.values() if value is not None]
        return float(sum(values)) if values else None

    nu_3d = three_d["steady_nusselt"]["nusselt"]
    fourier = np.asarray(three_d["series"]["fourier"])
    chosen = fourier <= FOURIER_MAX * (1 + 1e-9)
    theta_3d = np.asarray(three_d["series"]["theta_mean"])[chosen]
    rows = []
    for run in wedge_runs:
        wedge_fourier = np.asarray(run["series"]["fourier"])
        theta = np.interp(fourier[chosen], wedge_fourier, np.asarray(run["series"]["theta_mean"]))
        nu = run["steady_nusselt"]["nusselt"]
        rows.append({
            "mesh_level": run["parameters"]["mesh_level"],
            "cells": run["cells"]["fluid"] + run["cells"]["solid"],
            "nusselt": nu, "nusselt_error": abs(nu / extrapolated - 1.0),
            "nusselt_3d_minus_wedge": nu_3d / nu - 1.0,
            "theta_max_difference": float(np.max(np.abs(theta_3d - theta))),
            "wall_time": run["wall_time"], "cpu_time": cpu(run),
            "wall_time_ratio": three_d["wall_time"] / run["wall_time"],
            "cpu_time_ratio": (cpu(three_d) / cpu(run)) if cpu(three_d) and cpu(run) else None,
            "cell_ratio": (three_d["cells"]["fluid"] + three_d["cells"]["solid"])
            / (run["cells"]["fluid"] + run["cells"]["solid"]),
        })
    return {"label": three_d["label"], "mesh_level": three_d["parameters"]["mesh_level"],
            "cells": three_d["cells"]["fluid"] + three_d["cells"]["solid"],
            "nusselt": nu_3d, "nusselt_error": abs(nu_3d / extrapolated - 1.0),
            "wedge_extrapolated": extrapolated, "wall_time": three_d["wall_time"],
            "cpu_time": cpu(three_d), "energy_balance": three_d["energy_balance"],
            "outer_correctors": three_d["parameters"]["outer_correctors"],
            "theta_end": float(theta_3d[-1]), "wedge": rows}


def geometry_study(directory: Path, progress=print, wedge_runs: list[dict] | None = None,
                   reuse: bool = False) -> dict:
    """Run the 3-D case of :data:`GEOMETRY_STUDY` (and, unless given, the wedge's mesh levels
    of the same set) under ``directory/cases`` and compare them (:func:`compare_geometries`).
    ``reuse`` takes a case's stored results.json when its parameters are the requested ones."""
    name, level = GEOMETRY_STUDY
    _, settings = PARAMETER_SETS[name]

    def run(parameters):
        case = directory / "cases" / parameters.label()
        stored = case / "results.json"
        if reuse and stored.is_file():
            result = json.loads(stored.read_text())
            wanted = json.loads(json.dumps(parameters.as_dict()))
            # the run may have raised outer_correctors to converge the coupling
            same = all(result["parameters"].get(key) == value for key, value in wanted.items()
                       if key != "outer_correctors")
            converged = (result.get("coupling", {}).get("interface_mismatch", 1.0)
                         <= sphere_cht.COUPLING_TOLERANCE)
            if same and converged:
                progress(f"{name}: reusing {case}")
                result["series"] = {k: np.asarray(v) for k, v in result["series"].items()}
                return result
        progress(f"{name}: {parameters.label()}")
        return sphere_cht.run_case(parameters, case)

    if wedge_runs is None:
        wedge_runs = [run(sphere_cht.SphereChtParameters(mesh_level=wedge_level, **settings))
                      for wedge_level in MESH_LEVELS]
    three_d = run(sphere_cht.SphereChtParameters(mesh_level=level, geometry="3d", **settings))
    progress(f"{name}: 3-D: Nu = {three_d['steady_nusselt']['nusselt']:.4f}, "
             f"{three_d['cells']['fluid'] + three_d['cells']['solid']} cells, "
             f"{three_d['wall_time']:.0f} s")
    extrapolated = richardson([run["steady_nusselt"]["nusselt"] for run in wedge_runs])
    result = compare_geometries(three_d, wedge_runs, extrapolated["extrapolated"])
    result["set"] = name
    result["three_d_series"] = {key: three_d["series"][key] for key in ("fourier", "theta_mean",
                                                                        "nusselt")}
    return result


# ----- charts -------------------------------------------------------------------------------
def _chart_cooling(path: Path, title: str, comparison: dict, reference: dict):
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(7, 7.5), sharex=True,
                                         gridspec_kw={"height_ratios": [3, 2]})
    fourier, cfd = comparison["fourier"], comparison["cfd"]
    every = max(1, len(fourier) // 25)
    top.plot(fourier[::every], cfd[::every], "ko", mfc="none", label="CFD (OpenFOAM, finest mesh)")
    styles = ["-", "--", "-.", ":", (0, (5, 1, 1, 1, 1, 1))]
    for (label, row), style in zip(comparison["rows"].items(), styles):
        curve = comparison["curves"][label]
        text = f"1-D, {label}: Nu = {row['nusselt']:.3f}, Bi = {row['biot']:.3f}"
        top.plot(fourier, curve, linestyle=style, label=text)
        bottom.plot(fourier, 100 * (curve - cfd), linestyle=style)
    bottom.plot(fourier, 100 * (comparison["transient_curve"] - cfd), color="grey", lw=0.8,
                label="1-D with the CFD's Nu(t)")
    band = reference["max_difference_1d_vs_3d"]
    for level, shade in ((band["high"], 0.08), (band["low"], 0.15)):
        bottom.axhspan(-100 * level, 100 * level, color="tab:red", alpha=shade, lw=0)
    bottom.text(0.01, 0.03, "shaded: paper's 1-D vs 3-D difference, 2 % and 5 % (Nikrityuk)",
                transform=bottom.transAxes, fontsize=8, color="tab:red")
    bottom.set_ylim(-6, 6)
    top.set_ylabel("volume-averaged θ")
    top.set_title(title, fontsize=10)
    top.legend(fontsize=7)
    bottom.set_ylabel("θ_1D − θ_CFD [% of θ0]")
    bottom.set_xlabel("Fo = a_p t / R²")
    bottom.legend(fontsize=7, loc="lower right")
    for axis in (top, bottom):
        axis.grid(alpha=0.3)
    save_figure_atomic(figure, path)
    plt.close(figure)


def _chart_histories(path: Path, finest: dict):
    figure, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    for name, result in finest.items():
        series = result["series"]
        fourier = np.asarray(series["fourier"])
        left.plot(fourier, series["nusselt"], label=name)
        right.plot(fourier, series["non_uniformity"], label=name)
    left.set_xlabel("Fo")
    left.set_ylabel("surface-averaged Nu(t)")
    left.set_xscale("log")
    right.set_xlabel("Fo")
    right.set_ylabel("(θs,max − θs,min) / θs,mean")
    right.set_xscale("log")
    for axis in (left, right):
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8)
    save_figure_atomic(figure, path)
    plt.close(figure)


def _chart_cost(path: Path, studies: dict, geometry: dict | None = None):
    figure, axis = plt.subplots(figsize=(6.5, 4.5))
    colours = {}
    for name, study in studies.items():
        times = [run["wall_time"] for run in study["runs"]]
        errors = [max(error, 1e-7) / study["richardson"]["extrapolated"]
                  for error in study["richardson"]["errors"]]
        line, = axis.loglog(times, errors, "o-", label=f"{name} (wedge)")
        colours[name] = line.get_color()
        for level, x, y in zip(MESH_LEVELS, times, errors):
            axis.annotate(f"L{level}", (x, y), fontsize=7, xytext=(3, 3),
                          textcoords="offset points")
    if geometry is not None:
        axis.loglog([geometry["wall_time"]], [max(geometry["nusselt_error"], 1e-7)], "*",
                    markersize=14, color=colours.get(geometry["set"], "k"),
                    label=f"{geometry['set']}: 3-D quarter, L{geometry['mesh_level']} "
                          f"({geometry['cells']} cells)")
    axis.set_xlabel("wall time of the whole chain [s] (1 core, shared machine)")
    axis.set_ylabel("|Nu − Nu_extrapolated (wedge)| / Nu_extrapolated")
    axis.grid(alpha=0.3, which="both")
    axis.legend(fontsize=8)
    save_figure_atomic(figure, path)
    plt.close(figure)


def _chart_profiles(path: Path, profiles: dict):
    figure, axis = plt.subplots(figsize=(6.5, 4.5))
    for label, profile in profiles.items():
        axis.plot(profile["angle"], np.asarray(profile["theta"]) / np.mean(profile["theta"]),
                  label=f"{label} (hottest solid point at x/R = {profile['hot_spot_axial']:+.2f})")
    axis.set_xlabel("polar angle from the front stagnation point [degree]")
    axis.set_ylabel("surface θ / its mean")
    axis.grid(alpha=0.3)
    axis.legend(fontsize=7)
    save_figure_atomic(figure, path)
    plt.close(figure)


# ----- the stage ----------------------------------------------------------------------------
def run(context) -> str:
    started = time.perf_counter()
    reference = _reference()
    plan = _PLANS["full" if context.full else "quick"]
    names = list(plan["sets"])
    studies, finest, comparisons = {}, {}, {}
    for name in names:
        title, settings = PARAMETER_SETS[name]
        runs = _run_levels(context, name, settings)
        nusselt = [run["steady_nusselt"]["nusselt"] for run in runs]
        study = {"runs": runs, "richardson": richardson(nusselt)}
        studies[name] = study
        best = runs[-1]
        finest[name] = best
        parameters = sphere_cht.SphereChtParameters(**best["parameters"])
        comparison = _compare(parameters, best["series"], nusselt[-1], reference)
        comparisons[name] = comparison
        _chart_cooling(context.directory / f"cooling_{name}.png", title, comparison, reference)

    domain = {}
    if plan["domain_study"]:
        for name, (radius, upstream, downstream) in plan["domain_study"].items():
            _, settings = PARAMETER_SETS[name]
            parameters = sphere_cht.SphereChtParameters(
                mesh_level=1, domain_radius=radius, upstream_length=upstream,
                downstream_length=downstream, **settings)
            context.progress(f"{name}: domain study {parameters.label()}")
            result = sphere_cht.run_case(parameters,
                                         context.directory / "cases" / parameters.label())
            base = studies[name]["runs"][0]
            domain[name] = {
                "default": [base["parameters"][key] for key in
                            ("domain_radius", "upstream_length", "downstream_length")],
                "enlarged": [radius, upstream, downstream],
                "nusselt_default": base["steady_nusselt"]["nusselt"],
                "nusselt_enlarged": result["steady_nusselt"]["nusselt"],
                "wall_time": result["wall_time"]}
            domain[name]["relative_change"] = (domain[name]["nusselt_enlarged"]
                                               / domain[name]["nusselt_default"] - 1.0)

    # pictures and surface profiles from the finest runs
    pictures, profiles = {}, {}
    wanted = plan["pictures"]
    for name, fourier in wanted.items():
        result = finest[name]
        parameters = sphere_cht.SphereChtParameters(**result["parameters"])
        case = context.directory / "cases" / parameters.label()
        vtk = sphere_cht.export_vtk(case, float(parameters.time_from_fourier(fourier)))
        shown = float(parameters.fourier_from_time(vtk["time"]))
        picture = context.directory / f"temperature_{name}.png"
        sphere_cht_pictures.render_temperature(
            vtk, picture, f"{PARAMETER_SETS[name][0]}, Fo = {shown:.2f}")
        pictures[name] = picture
        profile = sphere_cht.surface_profile(vtk)
        profile["fourier"] = shown
        profiles[f"{name}, Fo = {shown:.2f}"] = profile
    if plan["profiles_at_fourier_one"]:
        for name in plan["profiles_at_fourier_one"]:
            result = finest[name]
            parameters = sphere_cht.SphereChtParameters(**result["parameters"])
            case = context.directory / "cases" / parameters.label()
            vtk = sphere_cht.export_vtk(case, float(parameters.time_from_fourier(1.0)))
            profile = sphere_cht.surface_profile(vtk)
            profile["fourier"] = float(parameters.fourier_from_time(vtk["time"]))
            profiles[f"{name}, Fo = {profile['fourier']:.2f}"] = profile

    geometry = None
    if plan["geometry_study"]:
        name, _ = GEOMETRY_STUDY
        geometry = geometry_study(context.directory, context.progress,
                                  wedge_runs=studies[name]["runs"])
        write_json_atomic(context.directory / "geometry_study.json", geometry)

    _chart_histories(context.directory / "nusselt_history.png", finest)
    _chart_cost(context.directory / "wall_time_vs_error.png", studies, geometry)
    if profiles:
        _chart_profiles(context.directory / "surface_profiles.png", profiles)

    data = {
        "reference": reference, "mode": "full" if context.full else "quick",
        "deviation_definition": "max over Fo <= 1 of |theta_1D - theta_CFD| / theta_0",
        "sets": {name: {
            "title": PARAMETER_SETS[name][0],
            "levels": [{"mesh_level": run["parameters"]["mesh_level"], "cells": run["cells"],
                        "steady_nusselt": run["steady_nusselt"], "wall_time": run["wall_time"],
                        "energy_balance": run["energy_balance"],
                        "outer_correctors": run["parameters"]["outer_correctors"]}
                       for run in studies[name]["runs"]],
            "richardson": studies[name]["richardson"],
            "comparison": {key: comparisons[name][key] for key in
                           ("rows", "parscale_vs_exact", "transient_nu_deviation")},
            "final_non_uniformity": float(finest[name]["series"]["non_uniformity"][-1]),
        } for name in names},
        "domain_study": domain,
        "geometry_study": None if geometry is None else {
            key: value for key, value in geometry.items() if key != "three_d_series"},
        "surface_profiles": {label: {key: value for key, value in profile.items()
                                     if key not in ("angle", "theta")}
                             for label, profile in profiles.items()},
        "paper_fig2_reading": paper_fig2_reading(reference),
        "wall_time": time.perf_counter() - started,
    }
    write_json_atomic(context.directory / "sphere_cht.json", data)
    return _markdown(context, data, names, pictures, profiles)


def _fig2_reading_lines(data: dict, names: list) -> list[str]:
    """What the paper's Fig. 2 Bi imply, beside our CFD and Richter & Nikrityuk's DNS fit."""
    reading = data["paper_fig2_reading"]
    cfd = {}
    for name in names:
        parameters = PARAMETER_SETS[name][1]
        if math.isclose(parameters.get("prandtl", 0.7), 0.7) and math.isclose(
                parameters.get("conductivity_ratio", 7.0), reading["conductivity_ratio"]):
            cfd[parameters["reynolds"]] = \
                data["sets"][name]["comparison"]["rows"]["CFD Nu (this work)"]["nusselt"]
    lines = ["", "### What the paper's Fig. 2 Bi values imply", "",
             "The caption gives Bi ≈ 0.365, 0.532, 1.065 at Re 1, 10, 50 and λp/λf = 7, no Pr. "
             "Read with the paper's Bi = α d_p/λ_p (Eq. 21) they are Nu = 7 Bi; a radius-based "
             "Bi would double that. Beside them: our CFD at Pr 0.7 and Richter & Nikrityuk's "
             "fit to their DNS (the group the figure compares with), and the Pr each "
             "correlation needs to give the paper's Nu (nan: none does).", "",
             "| Re | paper Nu (d_p) | paper Nu (R) | our CFD, Pr 0.7 | Richter-Nikrityuk, Pr 0.7 | "
             + " | ".join(f"Pr for {name} (d_p)" for name in correlations.names()) + " |",
             "|---|---|---|---|---|" + "---|" * len(correlations.names())]
    for row in reading["rows"]:
        re = row["reynolds"]
        ours = f"{cfd[re]:.2f}" if re in cfd else "not run"
        fit = correlations.correlation("richter_nikrityuk").single_sphere(re, 0.7)
        lines.append(f"| {re:g} | {row['nusselt']['diameter']:.2f} | "
                     f"{row['nusselt']['radius']:.2f} | {ours} | {fit:.2f} | "
                     + " | ".join(f"{row['prandtl'][name]['diameter']:.3g}"
                                  for name in correlations.names()) + " |")
    consistent = [key for key, verdict in reading["verdicts"].items() if verdict["one_prandtl"]]
    best = min(reading["verdicts"].items(), key=lambda item: item[1]["spread"])
    lines += ["", "Verdict (one Pr serves all three Re if the Pr they need agree within a "
              f"factor {reading['spread_allowed']:g}; any factor below the closest reading's "
              f"spread gives the same verdict): "
              + (f"consistent with {', '.join(consistent)}." if consistent else
                 f"no registered correlation, with either Bi definition, gives the three Bi "
                 f"at one Pr (closest: {best[0]}, Pr {' / '.join(f'{v:.3g}' for v in best[1]['prandtl'])}, "
                 f"a factor {best[1]['spread']:.2f} apart). At Pr 0.7 our CFD and the DNS fit "
                 f"agree within a few per cent at every Re, and both lie below the paper's Nu "
                 f"(most at Re 50): the caption's Bi are not those of a sphere in air by any "
                 f"of these correlations."), ""]
    return lines


def _markdown(context, data: dict, names: list, pictures: dict, profiles: dict) -> str:
    lines = [
        "Single sphere cooling in a uniform stream (paper Sect. 3.2, Table 3), real OpenFOAM "
        "v1912: axisymmetric wedge, steady simpleFoam flow frozen into chtMultiRegionFoam "
        "(`openfoam_cases/sphere_cht`). Our CFD is the resolved reference: the paper gives no "
        "DNS numbers beyond the Bi values of its Fig. 2/3 captions, drawn here as data "
        "(`pyutils/data/forgber2017.toml`, `[sphere_cht]`). Deviations are "
        "|θ_1D − θ_CFD| in % of θ0, up to Fo = 1; the 1-D model is `parscale.cooling_curve`.",
        "",
        "### Steady Nusselt number and discretisation error",
        "",
        "| set | Nu L1 | Nu L2 | Nu L3 | Nu extrapolated | est. error of L3 | order | cells L3 | "
        "wall time L1/L2/L3 [s] | outer correctors L1/L2/L3 | energy balance (max over "
        "steps, L1/L2/L3) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in names:
        entry = data["sets"][name]
        levels = entry["levels"]
        nu = [level["steady_nusselt"]["nusselt"] for level in levels]
        rich = entry["richardson"]
        cells = levels[-1]["cells"]["fluid"] + levels[-1]["cells"]["solid"]
        times = "/".join(f"{level['wall_time']:.0f}" for level in levels)
        order = f"{rich['order']:.2f}" + ("" if rich["order_observed"] else " (nominal)")
        lines.append(
            f"| {entry['title']} | {nu[0]:.4f} | {nu[1]:.4f} | {nu[2]:.4f} | "
            f"{rich['extrapolated']:.4f} | {rich['errors'][-1]:.1e} "
            f"({100 * rich['errors'][-1] / rich['extrapolated']:.2f} %) | {order} | {cells} | "
            f"{times} | {'/'.join(str(level['outer_correctors']) for level in levels)} | "
            + "/".join(f"{100 * level['energy_balance']['max_relative_error']:.3f}"
                       for level in levels) + " % |")
    lines += ["", "### 1-D model vs CFD: maximum deviation up to Fo = 1", ""]
    labels = []
    for name in names:
        for label in data["sets"][name]["comparison"]["rows"]:
            if label not in labels:
                labels.append(label)
    lines.append("| set | " + " | ".join(labels) + " | 1-D with CFD Nu(t) |")
    lines.append("|---|" + "---|" * (len(labels) + 1))
    for name in names:
        entry = data["sets"][name]["comparison"]
        cells = []
        for label in labels:
            row = entry["rows"].get(label)
            cells.append("–" if row is None else
                         f"{100 * row['max_deviation']:.2f} % (Bi {row['biot']:.3f})")
        lines.append(f"| {data['sets'][name]['title']} | " + " | ".join(cells)
                     + f" | {100 * entry['transient_nu_deviation']:.2f} % |")
    def _short(name):
        title = data["sets"][name]["title"]
        return (title.split(": ")[1].split(",")[0]
                + (" (Pr 4.3)" if "4.3" in title else ""))

    def _deviation(name):
        rows = data["sets"][name]["comparison"]["rows"]
        return f"{100 * rows['CFD Nu (this work)']['max_deviation']:.2f} %"

    in_target = [name for name in names
                 if PARAMETER_SETS[name][1]["reynolds"] >= TARGET_REYNOLDS]
    below = [name for name in names if name not in in_target]
    target = ("Target: 1-D with the CFD's Nu within 1 % at every Re ≥ 10: "
              + ", ".join(f"{_short(name)}: {_deviation(name)}" for name in in_target) + ".")
    if below:
        target += (" Below the target's range (Re < 10; quantified here, the cause shown by "
                   "the surface profiles and the Nu(t) column): "
                   + ", ".join(f"{_short(name)}: {_deviation(name)}" for name in below) + ".")
    lines += ["", target,
              "The column '1-D with CFD Nu(t)' drives the 1-D model with the CFD's own, "
              "time-dependent Bi(t): what remains there is the effect of the non-uniform "
              "(non-spherical) surface temperature; the rest of the constant-Nu deviation is the "
              "start-up transient of the fluid's thermal field.", ""]
    lines += _fig2_reading_lines(data, names)
    for name in names:
        lines.append(f"![cooling {name}]({context.relative(context.directory / f'cooling_{name}.png')})")
    lines += ["", "Nu(t) and the surface non-uniformity (max − min)/mean of θ over the sphere:", "",
              f"![Nu history]({context.relative(context.directory / 'nusselt_history.png')})",
              "", "Speed against accuracy of the mesh levels (whole chain, one core):", "",
              f"![wall time vs error]({context.relative(context.directory / 'wall_time_vs_error.png')})",
              ""]
    geometry = data.get("geometry_study")
    if geometry:
        lines += [f"### Wedge against 3-D ({geometry['set']}, the 3-D case at level "
                  f"{geometry['mesh_level']})", "",
                  f"3-D quarter domain (two symmetry planes, cubed-sphere O-grid, the wedge's "
                  f"meridional spacing also around the axis): {geometry['cells']} cells, "
                  f"Nu = {geometry['nusselt']:.4f} ({100 * geometry['nusselt_error']:.2f} % from "
                  f"the wedge's extrapolated {geometry['wedge_extrapolated']:.4f}), wall time "
                  f"{geometry['wall_time']:.0f} s, energy balance "
                  f"{100 * geometry['energy_balance']['max_relative_error']:.3f} %.", "",
                  "| wedge level | cells | Nu wedge | Nu 3-D / Nu wedge − 1 | "
                  "max \\|θ_3D − θ_wedge\\| (Fo ≤ 1) | cost 3-D / wedge (wall) | (solver CPU) | "
                  "cells 3-D / wedge |", "|---|---|---|---|---|---|---|---|"]
        for row in geometry["wedge"]:
            cpu = "–" if row["cpu_time_ratio"] is None else f"{row['cpu_time_ratio']:.1f}"
            lines.append(f"| L{row['mesh_level']} | {row['cells']} | {row['nusselt']:.4f} | "
                         f"{100 * row['nusselt_3d_minus_wedge']:+.3f} % | "
                         f"{100 * row['theta_max_difference']:.3f} % | "
                         f"{row['wall_time_ratio']:.1f} | {cpu} | {row['cell_ratio']:.1f} |")
        lines.append("")
    if data["domain_study"]:
        lines += ["### Domain study (level 1)", "",
                  "| set | default domain (radius, up, down) [d_p] | enlarged | Nu default | "
                  "Nu enlarged | change |", "|---|---|---|---|---|---|"]
        for name, entry in data["domain_study"].items():
            lines.append(f"| {name} | {entry['default']} | {entry['enlarged']} | "
                         f"{entry['nusselt_default']:.4f} | {entry['nusselt_enlarged']:.4f} | "
                         f"{100 * entry['relative_change']:+.2f} % |")
        lines.append("")
    if profiles:
        lines += ["### Surface temperature and hot spot", "",
                  "| case | θ front | θ rear | hottest solid point x/R (+ = rear) | "
                  "solid θ max − min |", "|---|---|---|---|---|"]
        for label, profile in profiles.items():
            lines.append(f"| {label} | {profile['front']:.4f} | {profile['rear']:.4f} | "
                         f"{profile['hot_spot_axial']:+.2f} | "
                         f"{profile['solid_max'] - profile['solid_min']:.3f} |")
        lines += ["", f"![surface profiles]({context.relative(context.directory / 'surface_profiles.png')})", ""]
    for name, picture in pictures.items():
        lines.append(f"![temperature {name}]({context.relative(picture)})")
    lines += ["", "Data: `sphere_cht/sphere_cht.json`; cases (with logs) under `sphere_cht/cases/`."]
    return "\n".join(lines) + "\n"


@main_wrapper("python -m stages.sphere_cht")
def main(argv: list[str] | None = None) -> int:
    """``python -m stages.sphere_cht --geometry-study DIR [--reuse]``: the 3-D vs wedge
    part of the full mode alone (Re = 10: wedge levels 1-3 and the 3-D case), written to
    DIR/geometry_study.json and DIR/wall_time_vs_error_geometry.png."""

    parser = argparse.ArgumentParser(prog="python -m stages.sphere_cht", allow_abbrev=False)
    parser.add_argument("--geometry-study", metavar="DIR", required=True, type=Path)
    parser.add_argument("--reuse", action="store_true",
                        help="reuse cases whose results.json has the requested parameters")
    args = parser.parse_args(argv)
    directory = claim_folder(args.geometry_study, keep=True)  # never a folder not ours
    _lock = hold_folder(directory)  # one study at a time writes it (held to the end)
    result = geometry_study(directory, reuse=args.reuse)
    write_json_atomic(directory / "geometry_study.json", result)
    name = result["set"]
    _, settings = PARAMETER_SETS[name]
    runs = []
    for level in MESH_LEVELS:
        label = sphere_cht.SphereChtParameters(mesh_level=level, **settings).label()
        runs.append(json.loads((directory / "cases" / label / "results.json").read_text()))
    study = {"runs": runs, "richardson": richardson([run["steady_nusselt"]["nusselt"]
                                                     for run in runs])}
    _chart_cost(directory / "wall_time_vs_error_geometry.png", {name: study}, result)
    summary = {key: value for key, value in result.items() if key not in ("three_d_series",)}
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
