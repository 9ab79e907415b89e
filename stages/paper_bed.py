"""The paper's figures on the paper's bed: Lees-Edwards shear, an amorphous start, fluxes of
region B alone (issue 10), like for like with Forgber et al. (2017).

The points are the sweeps of ``coupling/grids/*_paper.toml``. Finished points ship as reference
runs in ``coupling/reference_runs/<grid>/`` (one JSON per point, as the sweep stores it, plus
``provenance.json``: command, commit, CPU time; ``tools/ship_reference_runs.py`` copies them
there), so quick mode reports them without rerunning;
full mode resumes each sweep from them and runs what is missing; a point that outlived a session
ships its checkpoint (``in_progress/<key>.npz``, :mod:`coupling.checkpoint`) and full mode
resumes it from there. A point whose bed crystallised
(``ordered``: Q6 over the window > the threshold of :mod:`pyutils.bed_structure`) is listed with
its structure but never used for a comparison.

Each figure gets a table, a chart and a verdict against the paper's own sentence:

* Fig. 9a (phi = 0.58, Pe = 0.01): "With increasing dimensionless shear rate the dimensionless
  conductive heat flux increases with a constant slope of two in double logarithmic space ...
  Only at the highest studied shear rate this is not true any more".
* Fig. 9b (phi = 0.64): "the dimensionless conductive heat flux is not affected by the
  dimensionless shear rate anymore".
* Fig. 12 a, c (Pe = 0.01 and 100 at gamma_dot = 1e-2): "constant for very low Biot numbers,
  and monotonically decreases with increasing Biot number ... For Pe = 0.01 this point is
  Bi ~ 1e-2, while for Pe = 100 this point is located at Bi ~ 1".
* Fig. 15a (Bi = 1e-4): "a regime map for the conductive fluxes can be constructed by
  appropriate re-scaling ... exponents a = 1/3, b = 7/5 and phi_c = 0.613".
* Figs. 5, 6 (gamma_dot = 1e-3, phi = 0.64): the mean profile and g* of Eq. 36 (paper 1500 at
  Pe = 0.01, Bi = 1e-4; 0.5 at Pe = 100, Bi = 2), fitted with and without B's edge bins.
* Fig. 14 c, d (phi = 0.60, 0.64 at gamma_dot = 1e-2): "a change in the Peclet number has very
  little influence on the conductive heat flux for ... Bi <= 0.1"; at high Bi "the enhancement of
  the conductive heat flux is only seen for relatively high Peclet numbers" (panels b-d).
* Fig. 13 a, b (phi = 0.58, 0.64 at gamma_dot = 1e-2): at fixed Pi = Pe/Bi "the conductive heat
  flux decreases upon an increase of the Peclet number".
* Fig. 15b (Bi = 2): the same rescaling as panel a.
* Figs. 10, 11 (Bi = 1e-4): q_conv/q_s against Pe and phi, with the measured self-diffusivity
  D* and the diffusion estimate 4 phi D* Pe beside Rognon et al.'s scaling; Fig. 11a "a minimum
  for the convective flux at phi ~ 0.58"; Fig. 10 "1.5 times larger heat flux when increasing
  gamma_dot from 1e-4 to 1e-1" (the lower phi).
"""
from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import re
import shutil
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from coupling.cluster import default_workers  # noqa: E402
from stages import paper_panels  # noqa: E402
from coupling.sweep import (GRIDS, finished, group_name, groups_of, load_grid,  # noqa: E402
                            run_sweep)
from pyutils.bed_analytical import fin_profile, fit_morphology  # noqa: E402
from pyutils.bed_sampling import DRIFT_CONFIDENCE, paired_ratio, window_drift  # noqa: E402
from pyutils.bed_structure import Q6_PEAK_ORDERED  # noqa: E402
from pyutils.io import save_figure_atomic, write_json_atomic, write_text_atomic  # noqa: E402
from pyutils import paper_checks as checks  # noqa: E402
from pyutils.paper_reference import paper_values  # noqa: E402

#: which grid's row is listed where two grids hold the same point (the same phi, gamma_dot, Pe,
#: Bi, box, A/C and seed, maybe another strain plan): the earlier grid's, unless only the later
#: measured D*. A grid a figure check declares (:func:`figure_check`) that is not here comes
#: after these.
GRID_PRECEDENCE = ("fig9_paper", "fig9b_paper", "fig9a_stiff_paper", "fig14_paper",
                   "fig14d_paper", "fig12_paper", "fig12ce_paper", "fig13_paper", "fig15_paper",
                   "fig15b_paper", "fig56_paper", "fig11_paper", "fig10_paper",
                   "fig14ab_paper", "fig12bdf_stiff_paper", "fig14a_stiff_paper",
                   "fig9a_area_law", "fig12bdf_area_uniform", "fig15b_peclet",
                   "fig14b_uniform_control", "conventions_paper", "fig12bdf_long_relax")
#: Figs. 5 and 6 (gamma_dot = 1e-3, phi = 0.64): (Pe, Bi) -> the paper's g*
PAPER_MORPHOLOGY = {label: (table["peclet"], table["biot"], table["morphology"]) for label, table
                    in (("Fig. 5", paper_values("fig5")), ("Fig. 6", paper_values("fig6")))}
#: Fig. 15's rescaling (Sect. 4.5); the axes are not printed in the paper: assumed
#: x = gamma_dot / |phi - phi_c|^b, y = (q_cond/q_s) / |phi - phi_c|^a (Chialvo et al.'s form)
#: (phi_c = 0.613, a = 1/3, b = 7/5: pyutils/data/forgber2017.toml, [fig15_rescaling])
CRITICAL_VOLUME_FRACTION, EXPONENT_A, EXPONENT_B = (
    paper_values("fig15_rescaling")[key]
    for key in ("critical_volume_fraction", "exponent_a", "exponent_b"))
#: the paper's statements the verdicts compare with (pyutils/data/forgber2017.toml, with sources)
FIG9, FIG10, FIG11, FIG12, ROGNON = (paper_values(name) for name in
                                     ("fig9", "fig10", "fig11", "fig12", "rognon"))
REFERENCE_RUNS = Path(__file__).resolve().parent.parent / "coupling" / "reference_runs"


def point_cpu(result) -> float:
    """CPU seconds of a point (this process and its children), or its wall time if older."""
    cpu = result.get("cpu_s", result.get("wall_time_s", math.nan))
    return float(sum(cpu.values())) if isinstance(cpu, dict) else float(cpu)


def _legend(ax) -> None:
    """A legend where the axes have labelled artists (an empty panel gets none)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)


def _row(point, result) -> dict:
    case, structure = point.case, result.get("structure", {})
    midpoint = result.get("conductive_flux_midpoint") or {}
    diffusion = result.get("self_diffusivity") or {}  # absent in points run before D*
    return {"phi": case.volume_fraction, "gamma_dot": case.shear_rate_dimensionless,
            "peclet": case.peclet, "biot": case.biot, "lateral": case.length_ratio,
            "seed": case.seed,  # another realisation of the same point: another seed
            "conductive": result["conductive_flux"]["mean"],
            "conductive_error": result["conductive_flux"]["standard_error"],
            "conductive_midpoint": midpoint.get("mean", math.nan),
            "convective": result["convective_flux"]["mean"],
            "convective_error": result["convective_flux"]["standard_error"],
            "diffusivity": diffusion.get("value", math.nan),
            "diffusivity_error": diffusion.get("standard_error") or math.nan,
            "layer": case.thermal_layer_ratio,
            "q6": structure.get("q6", math.nan), "layering": structure.get("layering", math.nan),
            "coordination": structure.get("coordination", math.nan),
            "overlap": structure.get("overlap_mean", math.nan),
            "velocity_slope": structure.get("velocity_slope_over_shear_rate", math.nan),
            # points stored before the peak rule of pyutils.bed_structure are judged by it too
            "ordered": bool(result.get("ordered", False))
            or structure.get("q6_max", 0.0) > Q6_PEAK_ORDERED,
            # q_cond drifting over the averaging window (pyutils.bed_sampling.window_drift;
            # judged from the stored series for points run before the test)
            "drifting": (result.get("conductive_drift") or window_drift(
                result["series"]["conductive"], result["steady_start_sample"]))["drifting"],
            "settle_strain": point.settle_strain, "average_strain": point.average_strain,
            "cpu_s": point_cpu(result),
            "law": case.contact_law,
            # points of one ensemble share a trajectory (coupling.sweep): their series pair up
            "trajectory": json.dumps([case.mechanics(), point.settle_strain,
                                      point.average_strain, point.samples_per_strain],
                                     sort_keys=True) if result.get("ensemble") else None,
            "series": result["series"]["conductive"],
            "series_midpoint": result["series"].get("conductive_midpoint"),
            "steady_start": result["steady_start_sample"],
            "residual": result["energy_ledger"]["relative_residual"],
            "case": case, "profile": result.get("profile")}


def _members(points) -> dict[str, list[str]]:
    """The run folders a grid's sweep makes (coupling.sweep: a point alone in runs/<key>, a
    trajectory of several in runs/<mechanics key>) -> the keys of their points."""
    members = {}
    for group in groups_of(points):
        members[group_name(group) if len(group) > 1 else group[0].key] = \
            [point.key for point in group]
    return members


def load_rows(name: str, out: Path, *, run: bool, progress=None) -> list[dict]:
    """The rows of grid ``name``: stored points from ``out`` (seeded from the reference runs),
    and, with ``run``, the missing ones computed (resumable)."""
    _, points = load_grid(GRIDS / f"{name}.toml")
    reference = REFERENCE_RUNS / name / "points"
    (out / "points").mkdir(parents=True, exist_ok=True)
    for path in sorted(reference.glob("*.json")) if reference.is_dir() else []:
        target = out / "points" / path.name
        if not target.exists():
            shutil.copyfile(path, target)
    # a long point or trajectory (its points' mechanics key, coupling.sweep) shipped part-way
    # (its checkpoint): the sweep resumes it where it stopped
    members = _members(points)
    for path in sorted((REFERENCE_RUNS / name / "in_progress").glob("*.npz")):
        target = out / "runs" / path.stem / "checkpoint.npz"
        unfinished = [key for key in members.get(path.stem, [])
                      if not (out / "points" / f"{key}.json").exists()]
        if unfinished and not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, target)
    if run:
        # the sweep's one path (coupling.cluster): an embedded Dask cluster sized to the
        # machine, two cores a task (the LAMMPS child and its parent)
        results = run_sweep(points, out, progress=progress, task_cores=2,
                            workers=default_workers(2))
    else:
        results = {point.key: stored for point in points
                   if (stored := finished(point, out)) is not None}
    return [_row(point, results[point.key]) for point in points if point.key in results]


def decade_slope(low: dict, high: dict) -> tuple[float, float]:
    """d log q_cond / d log gamma_dot between two rows and its standard error (from the
    points' batch-means errors, independent runs)."""
    ratio = math.log10(high["gamma_dot"] / low["gamma_dot"])
    slope = math.log10(high["conductive"] / low["conductive"]) / ratio
    relative = math.hypot(low["conductive_error"] / low["conductive"],
                          high["conductive_error"] / high["conductive"])
    return slope, relative / math.log(10.0) / abs(ratio)


def steady(row) -> bool:
    """A point amorphous (not ordered) and steady over its window (q_cond not drifting)."""
    return not row["ordered"] and not row.get("drifting", False)


def usable(row) -> bool:
    """A point the figures use: :func:`steady` and conducting by Eq. 10 as printed (the area
    law has a section of its own)."""
    return steady(row) and row.get("law", "sqrt_area") == "sqrt_area"


usable_point = usable  # for the functions whose own ``usable`` is their list of points


#: the columns of points.csv (a row of the section's rows each)
STRUCTURE_COLUMNS = ("phi", "gamma_dot", "peclet", "biot", "lateral", "layer", "seed", "law",
                     "conductive", "conductive_error", "conductive_midpoint", "convective",
                     "convective_error", "q6", "layering", "coordination", "overlap",
                     "velocity_slope", "ordered", "drifting", "settle_strain", "average_strain",
                     "cpu_s")


def _structure_csv(rows, path: Path) -> Path:
    """Every point with its structure as CSV (the table the summary links; issue 23: full
    tables beside the summary, not in it)."""
    stream = io.StringIO()
    writer = csv.writer(stream)
    writer.writerow(STRUCTURE_COLUMNS)
    for r in rows:
        writer.writerow([r.get(name, "sqrt_area" if name == "law" else "") for name in
                         STRUCTURE_COLUMNS])
    return write_text_atomic(path, stream.getvalue())


def figure9(rows, directory: Path) -> tuple[list[str], dict]:
    """Fig. 9 a and b: slopes per decade, verdicts, chart."""
    chosen_rows = [r for r in rows if usable(r) and r["peclet"] == 0.01]
    lines = ["#### Fig. 9: q_cond/q_s vs gamma_dot at Pe = 0.01 (Lees-Edwards, region B)", "",
             "| panel | phi | Bi | decade | box | slope ± s.e. | paper | verdict | against "
             "the sharper tolerance | slope of Z sqrt(delta/d) |",
             "|---|---:|---:|---|---|---:|---|---|---|---:|"]
    data = {}
    for panel, phi in (("a", 0.58), ("b", 0.64)):
        for biot in sorted({r["biot"] for r in chosen_rows if r["phi"] == phi}):
            for lateral in sorted({r["lateral"] for r in chosen_rows}):
                chosen = sorted((r for r in chosen_rows if r["phi"] == phi and r["biot"] == biot
                                 and r["lateral"] == lateral), key=lambda r: r["gamma_dot"])
                if not chosen:
                    continue
                for low, high in zip(chosen, chosen[1:]):
                    slope, error = decade_slope(low, high)
                    decade = f"{low['gamma_dot']:g} -> {high['gamma_dot']:g}"
                    if phi == 0.58:
                        top = high["gamma_dot"] >= 0.1
                        paper = FIG9["slope_panel_a"]
                        claim = f"below {paper:g} (intermediate regime)" if top else f"{paper:g}"
                        ok = checks.slope_below(slope, paper) if top else \
                            checks.slope_agrees(slope, error, paper)
                        sharp = checks.slope_below(slope, paper, error) if top else \
                            checks.slope_agrees(slope, error, paper, floor=False)
                        sharper = "below by 2 s.e." if top else "3 s.e., no 0.3 floor"
                    else:
                        paper = FIG9["slope_panel_b"]
                        claim = f"{paper:g} (flat)"
                        ok = checks.slope_agrees(slope, error, paper)
                        sharp = checks.slope_agrees(slope, error, paper, floor=False)
                        sharper = "3 s.e., no 0.3 floor"
                    tolerance = "robust" if sharp == ok else f"fragile: {sharper}"
                    data[f"{phi:g}/{biot:g}/{lateral}/{decade}"] = {
                        "slope": slope, "standard_error": error,
                        "verdict": "agrees" if ok else "differs", "tolerance": tolerance}
                    # Eq. 10 conducts through sqrt(A_co) ~ sqrt(delta): q_cond ~ Z sqrt(delta)
                    structure = math.log10(
                        high["coordination"] * math.sqrt(high["overlap"])
                        / (low["coordination"] * math.sqrt(low["overlap"]))) / math.log10(
                        high["gamma_dot"] / low["gamma_dot"])
                    lines.append(f"| {panel} | {phi:g} | {biot:g} | {decade} | {lateral} x 15 x "
                                 f"{lateral} | {slope:.2f} ± {error:.2f} | {claim} | "
                                 f"{'agrees' if ok else 'differs'} | {tolerance} | "
                                 f"{structure:.2f} |")
    path = directory / "fig9_paper_bed.png"
    paper_panels.figure9(_panel_rows(rows), usable, FIG9["slope_panel_a"], path)
    excluded = [r for r in rows if r["ordered"]]
    if excluded:
        lines += ["", "Not used (crystallised, Q6 > threshold): " + "; ".join(
            f"phi {r['phi']:g}, gamma_dot {r['gamma_dot']:g}, Bi {r['biot']:g}, "
            f"{r['lateral']} x {r['lateral']} d_p (Q6 {r['q6']:.2f})" for r in excluded) + "."]
    drifting = [r for r in rows if r.get("drifting") and not r["ordered"]]
    if drifting:
        lines += ["", f"Not used (q_cond drifts over the window: its halves differ at "
                      f"{DRIFT_CONFIDENCE:.0%} confidence, Student's t on batch means): "
                      + "; ".join(
                          f"phi {r['phi']:g}, gamma_dot {r['gamma_dot']:g}, Bi {r['biot']:g}"
                          for r in drifting) + "."]
    return lines + ["", f"![Fig. 9 on the paper's bed]({path.name})", ""], data


def area_and_uniform(rows, eq10_rows) -> tuple[list[str], dict]:
    """Issue 21 items 3 and 4 on fig12bdf's phi = 0.60 trajectory at gamma_dot = 1e-4 (every
    state paired with its Eq. 10 twin of fig12bdf_stiff_paper, the same trajectory): Figs. 12
    b, d, f and 14 a under a conductance proportional to A_co, and whether the paper's uniform
    start reaches the q_cond of the linear/fin start (criterion fixed before the run: the
    means differ by less than 2 combined standard errors)."""
    twins = {(r["peclet"], r["biot"]): r for r in eq10_rows
             if r["phi"] == 0.60 and r["gamma_dot"] == 1e-4 and r["law"] == "sqrt_area"
             and r["case"].initial_profile != "uniform" and r["lateral"] == 8}
    area = sorted((r for r in rows if r["law"] == "area"), key=lambda r: (r["peclet"], r["biot"]))
    uniform = [r for r in rows if r["law"] == "sqrt_area"
               and r["case"].initial_profile == "uniform"]
    if not area and not uniform:
        return [], {}
    lines = ["#### Figs. 12 and 14 under the area law; the steady state from a uniform start "
             "(gamma_dot 1e-4)", "",
             "On fig12bdf_stiff_paper's trajectories (the same mechanics, so the same "
             "trajectory: phi 0.60 for the area law and the uniform start, phi 0.64 for the "
             "uniform-start control): each state is paired with its Eq. 10 twin there.", ""]
    data = {"area": {}, "uniform": {}}
    if area:
        lines += ["| Pe | Bi | q_cond, Eq. 10 | q_cond, G ~ A_co | area / Eq. 10 (paired) |",
                  "|---:|---:|---:|---:|---:|"]
        for r in area:
            twin = twins.get((r["peclet"], r["biot"]))
            if twin is None:
                continue
            pair = paired_ratio(r["series"], twin["series"],
                                max(r["steady_start"], twin["steady_start"]))
            data["area"][f"{r['peclet']:g}/{r['biot']:g}"] = {
                "eq10": twin["conductive"], "area": r["conductive"], "ratio": pair["ratio"],
                "ratio_error": pair["standard_error"], "usable": steady(r)}
            lines.append(f"| {r['peclet']:g} | {r['biot']:g} | {twin['conductive']:.3g} | "
                         f"{r['conductive']:.3g} ± {r['conductive_error']:.1g} | "
                         f"{pair['ratio']:.3g} ± {pair['standard_error']:.2g} |")
        lines += ["", "| figure | Pe | onset Bi, Eq. 10 | onset Bi, G ~ A_co | paper |",
                  "|---|---:|---:|---:|---|"]
        for panel, peclet, paper in (("12b", 0.01, FIG12["onset_biot_low_peclet"]),
                                     ("12d", 100.0, FIG12["onset_biot_high_peclet"]),
                                     ("12f", 1.0, math.nan)):
            laws = []
            for chosen in ([r for r in area if r["peclet"] == peclet],
                           [twins[key] for key in sorted(twins) if key[0] == peclet]):
                chosen = sorted((r for r in chosen if steady(r)),
                                key=lambda r: r["biot"])
                laws.append(onset_biot(chosen) if len(chosen) >= 3 else math.nan)
            data["area"][f"onset/{peclet:g}"] = {"eq10": laws[1], "area": laws[0]}
            lines.append(f"| {panel} | {peclet:g} | {laws[1]:.2g} | {laws[0]:.2g} | "
                         f"{f'~{paper:g}' if math.isfinite(paper) else 'not stated'} |")
        lines += ["", "| figure | Bi | Pe 100 / 0.01, Eq. 10 | Pe 100 / 0.01, G ~ A_co |",
                  "|---|---:|---:|---:|"]
        for biot in sorted({r["biot"] for r in area}):
            ratios = []
            for source in ({r["peclet"]: r for r in area if r["biot"] == biot},
                           {key[0]: row for key, row in twins.items() if key[1] == biot}):
                if 0.01 in source and 100.0 in source:
                    high, low = source[100.0], source[0.01]
                    ratios.append(paired_ratio(high["series"], low["series"],
                                               max(high["steady_start"], low["steady_start"])))
                else:
                    ratios.append(None)
            shown = [f"{q['ratio']:.3g} ± {q['standard_error']:.2g}" if q else "-"
                     for q in ratios]
            lines.append(f"| 14a | {biot:g} | {shown[1]} | {shown[0]} |")
        lines.append("")
    if uniform:
        uniform_lines, data["uniform"] = uniform_start(uniform, eq10_rows)
        lines += uniform_lines
    return lines, data


def _same_q_cond(row, other) -> tuple[float, bool]:
    """Two rows' q_cond: their difference in combined standard errors, and whether they give
    the same (pyutils.paper_checks.same_within_errors)."""
    values = (row["conductive"], row["conductive_error"], other["conductive"],
              other["conductive_error"])
    return checks.combined_z(*values), checks.same_within_errors(*values)


def uniform_start(uniform, eq10_rows) -> tuple[list[str], dict]:
    """Issue 21 item 4: each state run from the paper's uniform start beside its twin from the
    case's start on the same trajectory (gamma_dot 1e-4); the criterion, fixed in the grids
    before their runs: the same q_cond within 2 combined standard errors."""
    twins = {(r["phi"], r["peclet"], r["biot"]): r for r in eq10_rows
             if r["gamma_dot"] == 1e-4 and r["law"] == "sqrt_area" and r["lateral"] == 8
             and r["case"].initial_profile != "uniform"}
    lines = ["| phi | Pe | Bi | q_cond from the case's start | from a uniform start | "
             "difference / combined s.e. | same q_cond (< 2 s.e.) | drifting |",
             "|---:|---:|---:|---|---|---:|---|---|"]
    data = {}
    for r in sorted(uniform, key=lambda r: (r["phi"], r["peclet"], r["biot"])):
        twin = twins.get((r["phi"], r["peclet"], r["biot"]))
        if twin is None:
            continue
        ratio, same = _same_q_cond(r, twin)
        data[f"{r['phi']:g}/{r['peclet']:g}/{r['biot']:g}"] = {
            "start": twin["case"].initial_profile, "case_start": twin["conductive"],
            "uniform": r["conductive"], "z": ratio, "same": same}
        lines.append(f"| {r['phi']:g} | {r['peclet']:g} | {r['biot']:g} | "
                     f"{twin['conductive']:.3g} ± {twin['conductive_error']:.1g} "
                     f"({twin['case'].initial_profile}) | {r['conductive']:.3g} ± "
                     f"{r['conductive_error']:.1g} | {ratio:.2f} | "
                     f"{'yes' if same else '**no**'} | {'yes' if r.get('drifting') else 'no'} |")
    return lines + [""], data


def long_relaxation(rows, stiff_rows) -> tuple[list[str], dict]:
    """Issue 21 item 4's failed uniform-start check (phi 0.60, gamma_dot 1e-4): the same
    mechanics settled 20 strain units instead of 5 (coupling/grids/fig12bdf_long_relax.toml),
    both starts on one trajectory. Criteria, fixed in the grid before its run: "relaxed" where
    the uniform and the linear start give the same q_cond within 2 combined standard errors;
    fig12bdf's low-Bi verdicts "steady" where the linear start here gives
    fig12bdf_stiff_paper's q_cond (5 + 10 strain units) within 2 combined standard errors."""
    short = {(r["peclet"], r["biot"]): r for r in stiff_rows
             if r["phi"] == 0.60 and r["gamma_dot"] == 1e-4 and r["law"] == "sqrt_area"
             and r["lateral"] == 8 and r["case"].initial_profile != "uniform"}
    starts = {}
    for r in rows:
        starts.setdefault((r["peclet"], r["biot"]), {})[r["case"].initial_profile] = r
    pairs = {key: found for key, found in sorted(starts.items())
             if "uniform" in found and "linear" in found}
    if not pairs:
        return [], {}
    lines = ["#### The uniform start at phi 0.60, relaxed longer (gamma_dot 1e-4)", "",
             "fig12bdf_area_uniform's uniform start at phi 0.60 missed its linear-start twin "
             "after 5 + 10 strain units; here the same mechanics settles 20 strain units, then "
             "averages 10 (coupling/grids/fig12bdf_long_relax.toml, criteria fixed before the "
             "run).", "",
             "| Pe | Bi | q_cond, linear start | uniform start | difference / combined s.e. | "
             "relaxed (< 2) | fig12bdf_stiff_paper (5 + 10 strain) | difference / s.e. | "
             "steady (< 2) |", "|---:|---:|---|---|---:|---|---|---:|---|"]
    data = {}
    for (peclet, biot), found in pairs.items():
        linear, uniform = found["linear"], found["uniform"]
        z_start, relaxed = _same_q_cond(uniform, linear)
        item = {"linear": linear["conductive"], "linear_error": linear["conductive_error"],
                "uniform": uniform["conductive"], "uniform_error": uniform["conductive_error"],
                "z": z_start, "relaxed": relaxed,
                "drifting": bool(linear.get("drifting") or uniform.get("drifting"))}
        twin = short.get((peclet, biot))
        shown = "- | - | -"
        if twin is not None:
            item["short"], item["short_error"] = twin["conductive"], twin["conductive_error"]
            item["z_short"], item["steady"] = _same_q_cond(linear, twin)
            shown = (f"{twin['conductive']:.3g} ± {twin['conductive_error']:.1g} | "
                     f"{item['z_short']:.2f} | {'yes' if item['steady'] else '**no**'}")
        data[f"{peclet:g}/{biot:g}"] = item
        lines.append(f"| {peclet:g} | {biot:g} | {linear['conductive']:.3g} ± "
                     f"{linear['conductive_error']:.1g} | {uniform['conductive']:.3g} ± "
                     f"{uniform['conductive_error']:.1g} | {z_start:.2f} | "
                     f"{'yes' if relaxed else '**no**'} | {shown} |")
    relaxed = sum(item["relaxed"] for item in data.values())
    steady_count = sum(bool(item.get("steady")) for item in data.values())
    compared = sum("steady" in item for item in data.values())
    lines += ["", f"Relaxed: {relaxed} of {len(data)} states; fig12bdf's phi 0.60 low-Bi "
                  f"q_cond steady: {steady_count} of {compared}.", ""]
    twins = [(found["linear"], short[key]) for key, found in pairs.items() if key in short]
    if twins:  # the later window against the earlier one of the same trajectory: structure
        late, early = twins[0]
        q_ratios = [a["conductive"] / b["conductive"] for a, b in twins]
        data["structure"] = {"coordination": late["coordination"],
                             "coordination_short": early["coordination"],
                             "overlap": late["overlap"], "overlap_short": early["overlap"],
                             "q_ratio": q_ratios}
        lines += [f"Over strain units 20-30 the linear start's q_cond is "
                  f"{min(q_ratios):.2f}-{max(q_ratios):.2f}x that over 5-15 "
                  f"(fig12bdf_stiff_paper, the same trajectory earlier); region B's "
                  f"coordination there is {late['coordination']:.2f} against "
                  f"{early['coordination']:.2f} "
                  f"({late['coordination'] / early['coordination']:.2f}x) and the mean "
                  f"overlap {late['overlap'] / early['overlap']:.2f}x: the bed's contacts, "
                  f"not the thermal start, move q_cond between the two windows.", ""]
    return lines, data


def area_law(rows, directory: Path) -> tuple[list[str], dict]:
    """Issue 21's test of Fig. 9a's "constant slope of two": q_cond's slope per decade of
    gamma_dot under Eq. 10 (G ~ sqrt(A_co)) and under G ~ A_co, both laws states of the same
    trajectories (coupling/grids/fig9a_area_law.toml). Criterion, fixed before the runs: a law
    gives the paper's slope where |slope - 2| <= 2 standard errors in both slow decades
    (1e-2 -> 1e-3 -> 1e-4), the paper's "for low shear rates"."""
    mine = [r for r in rows if not r["ordered"] and not r.get("drifting", False)]
    lines = ["#### Fig. 9a's slope two: Eq. 10 against a conductance proportional to A_co", "",
             "| law | Bi | decade | slope ± s.e. | within 2 s.e. of 2 |",
             "|---|---:|---|---:|---|"]
    data, verdicts = {}, {}
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for law in ("sqrt_area", "area"):
        for biot in sorted({r["biot"] for r in mine if r["law"] == law}):
            chosen = sorted((r for r in mine if r["law"] == law and r["biot"] == biot),
                            key=lambda r: r["gamma_dot"])
            if len(chosen) < 2:
                continue
            ax.errorbar([r["gamma_dot"] for r in chosen], [r["conductive"] for r in chosen],
                        yerr=[r["conductive_error"] for r in chosen],
                        fmt="o-" if law == "sqrt_area" else "s--",
                        label=f"{'Eq. 10' if law == 'sqrt_area' else 'G ~ A_co'}, Bi {biot:g}")
            slow = {}
            for low, high in zip(chosen, chosen[1:]):
                slope, error = decade_slope(low, high)
                decade = f"{low['gamma_dot']:g} -> {high['gamma_dot']:g}"
                near = checks.near_slope(slope, error, 2.0)
                if high["gamma_dot"] <= 1e-2:
                    slow[high["gamma_dot"]] = near
                data[f"{law}/{biot:g}/{decade}"] = {"slope": slope, "standard_error": error}
                lines.append(f"| {'Eq. 10' if law == 'sqrt_area' else 'G ~ A_co'} | {biot:g} | "
                             f"{decade} | {slope:.2f} ± {error:.2f} | "
                             f"{'yes' if near else 'no'} |")
            # judged once both slow decades (-> 1e-3 and -> 1e-2) are measured
            if len(slow) == 2:
                verdicts[f"{law}/{biot:g}"] = all(slow.values())
    ax.set(xscale="log", yscale="log", xlabel="gamma_dot", ylabel="q_cond / q_s",
           title="Fig. 9a, phi 0.58, Pe 0.01: two contact laws")
    _legend(ax)
    path = save_figure_atomic(fig, directory / "fig9a_area_law.png")
    plt.close(fig)
    if not data:
        return lines[:1] + ["", "Not run yet (coupling/grids/fig9a_area_law.toml).", ""], {}
    if not verdicts:
        return lines + ["", "Not judged yet: the decade 1e-4 -> 1e-3 is not measured "
                        "(its trajectory is in progress).", "",
                        f"![Fig. 9a under two contact laws]({path.name})", ""], \
            {"slopes": data, "slope_two": {}}
    gives = [key for key, ok in verdicts.items() if ok]
    lines += ["", "Slope two in both slow decades: " + (", ".join(gives) if gives else "neither "
              "law at any Bi") + ". The default stays Eq. 10 as printed.", "",
              f"![Fig. 9a under two contact laws]({path.name})", ""]
    return lines, {"slopes": data, "slope_two": verdicts}


#: Fig. 14's panels: (panel, phi, gamma_dot); the paper's a and b are at gamma_dot = 1e-4, run
#: there as far as a session reaches (fig14a_stiff_paper) and at 1e-3 (a*, b*: the trend towards
#: them)
FIGURE14_PANELS = (("a", 0.60, 1e-4), ("a*", 0.60, 1e-3), ("c", 0.60, 1e-2),
                   ("b", 0.64, 1e-4), ("b*", 0.64, 1e-3), ("d", 0.64, 1e-2))


def _boxes(rows) -> str:
    """The lateral boxes of one curve's points, e.g. "8" or "6, 8" (a curve may mix boxes: each
    point is the largest amorphous box run for it)."""
    return ", ".join(str(lateral) for lateral in sorted({r["lateral"] for r in rows}))


def figure14(rows, directory: Path) -> tuple[list[str], dict]:
    """Fig. 14 c, d (gamma_dot = 1e-2), a, b (1e-4) where run, and a*, b* (the same phi at 1e-3,
    towards the paper's 1e-4): q_cond vs Pe per Bi; the ratio Pe 100 / Pe 0.01."""
    kept = _largest_box(rows)
    lines = ["#### Fig. 14: q_cond/q_s vs Pe (a, b at gamma_dot = 1e-4 where run; a*, b* at "
             "1e-3; c, d at 1e-2)", "",
             "| panel | phi | gamma_dot | Bi | box [d_p] | q_cond at Pe = 0.01, 1, 100 | "
             "ratio Pe 100 / 0.01 ± error | paper | verdict | robustness (contact rule, "
             "window; strong growth: 3x at 2 s.e.) |",
             "|---|---:|---:|---:|---|---|---:|---|---|---|"]
    data = {}
    for panel, phi, gamma in FIGURE14_PANELS:
        mine = [r for r in kept if r["phi"] == phi and r["gamma_dot"] == gamma]
        for biot in sorted({r["biot"] for r in mine}):
            chosen = sorted((r for r in mine if r["biot"] == biot), key=lambda r: r["peclet"])
            by_pe = {r["peclet"]: r["conductive"] for r in chosen}
            if 0.01 not in by_pe or 100.0 not in by_pe:
                continue
            ratio = by_pe[100.0] / by_pe[0.01]
            errors = {r["peclet"]: r["conductive_error"] / r["conductive"] for r in chosen}
            ratio_error = ratio * math.hypot(errors[100.0], errors[0.01])
            high, low = (next(r for r in chosen if r["peclet"] == pe) for pe in (100.0, 0.01))
            paired = high.get("trajectory") is not None \
                and high.get("trajectory") == low.get("trajectory")
            if paired:  # two states of one trajectory: their shared noise cancels
                pair = paired_ratio(high["series"], low["series"],
                                    max(high["steady_start"], low["steady_start"]))
                ratio, ratio_error = pair["ratio"], pair["standard_error"]
            def claimed(value, panel=panel, biot=biot):  # the claim and its test
                if biot <= 0.1:
                    return "little influence (ratio ~1)", checks.little_influence(value)
                if panel == "a" and biot == 25.0:
                    # "in some cases (e.g., Fig. 14, panel a, Bi = 25) we observe changes up
                    # to three orders of magnitude": within half a decade of 1e3
                    return "up to three orders of magnitude", \
                        checks.orders_of_magnitude(value, 3.0)
                return "strong growth at high Pe", checks.strong_growth(value)

            claim, ok = claimed(ratio)
            if panel == "a" and biot == 25.0 and not ok:
                claim += (f" (measured: {math.log10(ratio):.1f} decades, "
                          f"{'more' if ratio > 1e3 else 'fewer'})")

            def judged(variant, fraction, claimed=claimed):  # one choice's ratio, judged
                values = {r["peclet"]: r["conductive"] for r in variant}
                return claimed(values[100.0] / values[0.01])[1]

            robust = robustness(judged, [high, low], fractions=False)
            if biot > 0.1 and not (panel == "a" and biot == 25.0) \
                    and checks.strong_growth(ratio, ratio_error) != ok:
                # the sharper tolerance: a ratio of 3 still 2 s.e. below the measured one
                robust = ("fragile: " if robust == "robust" else robust + "; ") \
                    + "3x at 2 s.e."
            data[f"{phi:g}/{gamma:g}/{biot:g}"] = {"ratio": ratio, "ratio_error": ratio_error,
                                                   "by_peclet": by_pe, "paired": paired,
                                                   "robustness": robust, "panel": panel,
                                                   "phi": phi, "gamma_dot": gamma,
                                                   "biot": biot, "claim": claim,
                                                   "verdict": "agrees" if ok else "differs"}
            values = ", ".join(f"{by_pe[pe]:.3g}" if pe in by_pe else "-"
                               for pe in (0.01, 1.0, 100.0))
            lines.append(f"| {panel} | {phi:g} | {gamma:g} | {biot:g} | {_boxes(chosen)} | "
                         f"{values} | {ratio:.3g} ± {ratio_error:.2g}"
                         f"{' (paired)' if paired else ''} | {claim} | "
                         f"{'agrees' if ok else 'differs'} | {robust} |")
    path = directory / "fig14_paper_bed.png"
    paper_panels.figure14(_panel_rows(rows), usable, path)
    return lines + ["", f"![Fig. 14 on the paper's bed, panel for panel]({path.name})", "",
                    "Panels a-d as the paper's (phi and gamma_dot per panel, a curve per Bi), "
                    "a*, b* at our gamma_dot = 1e-3; hollow points are ordered or drifting "
                    "and left out of the verdicts.", ""], data


def _first_fall(rows, fraction: float = 0.9):
    """The rows (sorted by Bi) on both sides of q_cond's first fall below ``fraction`` of its
    low-Bi plateau (the lowest Bi's value), and the plateau; (None, None, plateau) if none."""
    rows = sorted(rows, key=lambda r: r["biot"])
    plateau = rows[0]["conductive"]
    for low, high in zip(rows, rows[1:]):
        if high["conductive"] < fraction * plateau:
            return low, high, plateau
    return None, None, plateau


def onset_biot(rows, fraction: float = 0.9) -> float:
    """The Bi at which q_cond first falls below ``fraction`` of its low-Bi plateau (the lowest
    Bi's value), interpolated in log Bi; NaN if it never does."""
    low, high, plateau = _first_fall(rows, fraction)
    if low is None:
        return math.nan
    a, b = math.log10(low["biot"]), math.log10(high["biot"])
    qa, qb = math.log10(low["conductive"]), math.log10(high["conductive"])
    target = math.log10(fraction * plateau)
    return 10 ** (a + (b - a) * (target - qa) / (qb - qa)) if qb != qa else 10 ** b


def _onset_bracket(rows, fraction: float = 0.9):
    """(Bi before, Bi after) the first fall below ``fraction`` of the plateau, or None."""
    low, high, _ = _first_fall(rows, fraction)
    return None if low is None else (low["biot"], high["biot"])


#: the choices the paper leaves open (issue 21): the onset's fall below the plateau, the
#: contact rule, the averaging window
ONSET_FRACTIONS = {"10 %": 0.9, "30 %": 0.7, "50 %": 0.5}
RULES = ("region B", "midpoint")
WINDOWS = ("MSER", "whole", "second half")


def _variant(row, rule: str, window: str) -> dict:
    """``row`` with q_cond taken under ``rule`` over ``window``: the stored means for the MSER
    window, the stored series' means otherwise."""
    if window == "MSER":
        return dict(row, conductive=row["conductive"] if rule == "region B"
                    else row.get("conductive_midpoint", math.nan))
    series = row.get("series") if rule == "region B" else row.get("series_midpoint")
    if series is None:
        return dict(row, conductive=math.nan)
    values = np.asarray(series, float)
    start = 0 if window == "whole" else values.size // 2
    return dict(row, conductive=float(values[start:].mean()))


def robustness(verdict_of, rows, *, fractions: bool = True) -> str:
    """"robust" when ``verdict_of(rows, fraction)`` is the same under every onset fraction
    (when ``fractions``), contact rule and window (:data:`ONSET_FRACTIONS`, :data:`RULES`,
    :data:`WINDOWS`); else "fragile: " and each choice that flips it alone (from 10 %,
    region B, MSER), and how many combinations more."""
    base = verdict_of(rows, ONSET_FRACTIONS["10 %"])
    names = list(ONSET_FRACTIONS) if fractions else ["10 %"]
    alone, combined = [], 0
    for name in names:
        for rule in RULES:
            for window in WINDOWS:
                variant = [_variant(row, rule, window) for row in rows]
                if any(not math.isfinite(row["conductive"]) for row in variant):
                    continue
                changed = [choice for choice, default in ((name, "10 %"), (rule, "region B"),
                                                          (window, "MSER"))
                           if choice != default]
                if changed and verdict_of(variant, ONSET_FRACTIONS[name]) != base:
                    if len(changed) == 1:
                        alone.append(changed[0])
                    else:
                        combined += 1
    if not alone and not combined:
        return "robust"
    return "fragile: " + (", ".join(alone) if alone else "no single choice") + (
        f" (and {combined} combinations)" if combined else "")


def figure12(rows, directory: Path) -> tuple[list[str], dict]:
    """Fig. 12 a, c, e: q_cond vs Bi at Pe = 0.01, 100 and 1, gamma_dot = 1e-2: where it starts
    to fall (10 % below the low-Bi plateau) and how far (the paper states the onset at Pe = 0.01
    and 100 only: panel e's onset is judged against those measured at the same phi in a and c);
    panels b, d, f (gamma_dot = 1e-4) where run, and the same at 1e-3 (b*, d*, f*: towards
    them): the fall from the lowest to the highest Bi, an onset where three or more Bi were
    run."""
    kept = _largest_box(rows)
    lines = ["#### Fig. 12: q_cond/q_s vs Bi (a, c, e at gamma_dot = 1e-2; b, d, f at 1e-4 where "
             "run; b*, d*, f* at 1e-3)", "",
             "| panel | phi | gamma_dot | Pe | Bi values | box [d_p] | q_cond at lowest / highest "
             "Bi | fall | onset Bi (10 % below the plateau) | paper | verdict (onset within half "
             "a decade) | robustness (onset 10/30/50 %, contact rule, window) |",
             "|---|---:|---:|---:|---|---|---|---:|---:|---|---|---|"]
    data = {}

    def key(phi, peclet, gamma):  # the data's key of one curve
        return f"{phi:g}/{peclet:g}" if gamma == 0.01 else f"{phi:g}/{peclet:g}/{gamma:g}"

    #: the Pe = 1 panels and the Pe = 0.01 / 100 panels at their gamma_dot they lie between
    between = {"e": "a and c", "f": "b and d", "f*": "b* and d*"}
    low_pe, high_pe = FIG12["onset_biot_low_peclet"], FIG12["onset_biot_high_peclet"]
    for panel, gamma, peclet, paper in (("a", 0.01, 0.01, low_pe), ("c", 0.01, 100.0, high_pe),
                                        ("e", 0.01, 1.0, math.nan),
                                        ("b", 1e-4, 0.01, low_pe),
                                        ("d", 1e-4, 100.0, high_pe),
                                        ("f", 1e-4, 1.0, math.nan),
                                        ("b*", 1e-3, 0.01, low_pe),
                                        ("d*", 1e-3, 100.0, high_pe),
                                        ("f*", 1e-3, 1.0, math.nan)):
        mine = [r for r in kept if r["gamma_dot"] == gamma and r["peclet"] == peclet]
        for phi in sorted({r["phi"] for r in mine}):
            chosen = sorted((r for r in mine if r["phi"] == phi), key=lambda r: r["biot"])
            if len(chosen) < 2 or chosen[0]["biot"] > 1e-3:
                continue
            fall = chosen[-1]["conductive"] / chosen[0]["conductive"]
            stated = math.isfinite(paper)  # panel e: the paper gives no onset
            onset = onset_biot(chosen) if len(chosen) >= 3 else math.nan
            ok = checks.onset_agrees(onset, paper)
            verdict = ("agrees" if ok else "differs") if len(chosen) >= 3 else \
                "too few Bi for an onset"
            bracket = _onset_bracket(chosen)
            if math.isfinite(onset) and bracket and bracket[1] / bracket[0] > 10.01:
                # the fall happens between two Bi more than a decade apart: not resolved
                low, high = bracket
                verdict = (f"onset between Bi {low:g} and {high:g}, unresolved"
                           if not stated else
                           f"consistent (onset between Bi {low:g} and {high:g}, unresolved)"
                           if low <= paper <= high else
                           f"differs (onset between Bi {low:g} and {high:g})")
                onset = math.nan
            if not stated and math.isfinite(onset):
                # the paper states no Pe = 1 onset ("this trend is also seen for other Peclet
                # numbers"): judged against the onsets measured at Pe = 0.01 and 100 at the
                # same gamma_dot (a, c for e)
                sides = [data.get(key(phi, pe, gamma), {}).get("onset_biot", math.nan)
                         for pe in (0.01, 100.0)]
                pair = between[panel]
                verdict = (f"between {pair} (as the paper's trend)" if sides[0] <= onset <=
                           sides[1] else f"outside {pair}" if all(map(math.isfinite, sides))
                           else f"no onset at {pair.replace(' and ', ' or ')} to compare")
            data[key(phi, peclet, gamma)] = {
                "onset_biot": onset, "fall": fall, "biot": [r["biot"] for r in chosen],
                "conductive": [r["conductive"] for r in chosen]}
            resolved = not (bracket and bracket[1] / bracket[0] > 10.01)
            if stated and len(chosen) >= 3 and resolved:
                def judged(variant, fraction, paper=paper):  # the verdict's rule, one choice
                    found = onset_biot(variant, fraction)
                    return checks.onset_agrees(found, paper)
                robust = robustness(judged, chosen)
            else:  # no onset rule applied: too few Bi, a bracket not resolved, Pe = 1
                robust = "-"
            data[key(phi, peclet, gamma)].update(
                robustness=robust, verdict=verdict, panel=panel, phi=phi, gamma_dot=gamma,
                peclet=peclet, paper=paper if stated else None)
            lines.append(f"| {panel} | {phi:g} | {gamma:g} | {peclet:g} | {chosen[0]['biot']:g} "
                         f"... {chosen[-1]['biot']:g} ({len(chosen)}) | {_boxes(chosen)} | "
                         f"{chosen[0]['conductive']:.3g} / {chosen[-1]['conductive']:.3g} | "
                         f"{fall:.2g} | {onset:.2g} | "
                         f"{f'~{paper:g}' if stated else 'not stated'} | {verdict} | {robust} |")
    path = directory / "fig12_paper_bed.png"
    paper_panels.figure12(_panel_rows(rows), usable, {0.01: low_pe, 100.0: high_pe},
                          path)
    return lines + ["", f"![Fig. 12 on the paper's bed, panel for panel]({path.name})", "",
                    "Panels a-f as the paper's (Pe per row, gamma_dot per column, a curve per "
                    "phi), b*, d*, f* at our gamma_dot = 1e-3; hollow points are ordered or "
                    "drifting and left out of the verdicts; red: the paper's onsets.", ""], data


def _log_rms_about_fit(x, y) -> float:
    """rms of log10 y about a quadratic in log10 x (NaN with fewer than 4 points)."""
    if len(x) < 4:
        return math.nan
    lx, ly = np.log10(x), np.log10(y)
    residual = ly - np.polyval(np.polyfit(lx, ly, 2), lx)
    return float(np.sqrt(np.mean(residual ** 2)))


def _best_exponent_a(x, flux, distance) -> tuple[float, float]:
    """The exponent a in y = q / |phi - phi_c|^a that makes the rescaled points scatter least
    about one curve (x fixed, i.e. b fixed), searched in [-3, 3], and that scatter: a
    measurement to set beside the paper's a = 1/3 (NaN with too few points)."""
    if len(x) < 4 or len(set(np.round(distance, 9))) < 2:
        return math.nan, math.nan
    from scipy.optimize import minimize_scalar
    best = minimize_scalar(lambda a: _log_rms_about_fit(x, flux / distance ** a),
                           bounds=(-3.0, 3.0), method="bounded", options={"xatol": 1e-4})
    return float(best.x), float(best.fun)


#: Fig. 15's panels: the Bi of each (Pe = 0.01)
FIGURE15_PANELS = {"a": 1e-4, "b": 2.0}


def figure15(rows, directory: Path, panel: str = "a") -> tuple[list[str], dict]:
    """Fig. 15a (Bi = 1e-4) or 15b (Bi = 2): does the rescaling collapse phi = 0.50-0.64 onto
    one curve per side of phi_c? The scatter (rms of log10 q about a quadratic fit) before and
    after rescaling."""
    biot = FIGURE15_PANELS[panel]
    # one point per (phi, gamma_dot): the largest box that stayed amorphous
    usable = sorted((r for r in _largest_box(rows) if r["peclet"] == 0.01 and r["biot"] == biot
                     and r["phi"] != CRITICAL_VOLUME_FRACTION),
                    key=lambda r: (r["phi"], r["gamma_dot"]))
    lines = [f"#### Fig. 15{panel}: rescaled q_cond (Bi = {biot:g}, Pe = 0.01)", "",
             "x = gamma_dot / |phi - phi_c|^b, y = (q_cond/q_s) / |phi - phi_c|^a with a = 1/3, "
             "b = 7/5, phi_c = 0.613 (the paper gives the exponents, not the axes: assumed). "
             "Scatter: rms of log10 about a quadratic fit in log10, per side of phi_c.", "",
             "| side | phi values | gamma_dot values | points | scatter of q_cond vs gamma_dot | "
             "scatter of y vs x | verdict (collapse: scatter at least halved) | a that "
             "collapses best (b = 7/5) and its scatter |",
             "|---|---|---|---:|---:|---:|---|---|"]
    data = {}
    for side, chosen in (("phi < phi_c", [r for r in usable
                                          if r["phi"] < CRITICAL_VOLUME_FRACTION]),
                         ("phi > phi_c", [r for r in usable
                                          if r["phi"] > CRITICAL_VOLUME_FRACTION])):
        if not chosen:
            continue
        distance = np.array([abs(r["phi"] - CRITICAL_VOLUME_FRACTION) for r in chosen])
        gamma = np.array([r["gamma_dot"] for r in chosen])
        flux = np.array([r["conductive"] for r in chosen])
        x, y = gamma / distance ** EXPONENT_B, flux / distance ** EXPONENT_A
        before, after = _log_rms_about_fit(gamma, flux), _log_rms_about_fit(x, y)
        phis = sorted({r["phi"] for r in chosen})
        collapses = checks.collapses(after, before)
        best_a, best_scatter = _best_exponent_a(x, flux, distance)
        data[side] = {"scatter_before": before, "scatter_after": after, "phi": phis,
                      "best_a": best_a, "scatter_best_a": best_scatter}
        verdict = ("collapses" if collapses else "does not collapse") \
            if math.isfinite(after) and len(phis) > 1 else "too few points to test"
        lines.append(f"| {side} | {', '.join(f'{phi:g}' for phi in phis)} | "
                     f"{', '.join(f'{g:g}' for g in sorted(set(gamma)))} | {len(chosen)} | "
                     f"{before:.2f} | {after:.2f} | {verdict} | "
                     f"{best_a:.2f} ({best_scatter:.2f}) |")
    name = "fig15_paper_bed.png" if panel == "a" else f"fig15{panel}_paper_bed.png"
    path = directory / name
    paper_panels.figure15(_panel_rows(rows), usable_point, CRITICAL_VOLUME_FRACTION, EXPONENT_A,
                          EXPONENT_B, biot, panel, path)
    lines += ["", f"![Fig. 15{panel} on the paper's bed]({path.name})", ""]
    if panel == "b":
        peclet_lines, data["peclet"] = figure15b_peclet(rows)
        lines += peclet_lines
    return lines, data


def figure15b_peclet(rows) -> tuple[list[str], dict]:
    """Fig. 15b's claim at Pe = 100 (Pi = 50): "conductive heat fluxes are still of comparable
    magnitude to that observed for Bi = 1e-4". The criterion (fixed in fig15b_peclet.toml
    before its run): q_cond(Bi 2, Pe 100) within a factor 2 of q_cond(Bi 1e-4, Pe 0.01) at the
    same phi and gamma_dot; Pe = 1 beside it."""
    chosen = {(r["phi"], r["gamma_dot"], r["peclet"], r["biot"]): r for r in _largest_box(rows)}
    cases = sorted({(phi, gamma) for phi, gamma, peclet, biot in chosen
                    if biot == 2.0 and peclet == 100.0})
    if not cases:
        return [], {}
    lines = ["Fig. 15b's claim at Pe = 100 (Pi = 50): \"conductive heat fluxes are still of "
             "comparable magnitude to that observed for Bi = 1e-4\" (within a factor 2, fixed "
             "before the run):", "",
             "| phi | gamma_dot | q_cond Bi 1e-4, Pe 0.01 | Bi 2, Pe 0.01 | Bi 2, Pe 1 | Bi 2, "
             "Pe 100 | Pe 100 / (Bi 1e-4) | verdict |", "|---:|---:|---:|---:|---:|---:|---:|---|"]
    data = {}
    for phi, gamma in cases:
        low = chosen.get((phi, gamma, 0.01, 1e-4))
        values = [chosen.get((phi, gamma, pe, 2.0)) for pe in (0.01, 1.0, 100.0)]
        if low is None:
            continue
        ratio = values[2]["conductive"] / low["conductive"]
        ok = checks.comparable(ratio)
        data[f"{phi:g}/{gamma:g}"] = {"ratio": ratio, "verdict": "agrees" if ok else "differs"}
        shown = [f"{v['conductive']:.3g}" if v else "-" for v in values]
        lines.append(f"| {phi:g} | {gamma:g} | {low['conductive']:.3g} | {' | '.join(shown)} | "
                     f"{ratio:.2f} | {'agrees' if ok else 'differs'} |")
    return lines + [""], data


def paper_onset_biot(peclet: float) -> float:
    """The Bi at which q_cond starts to fall in the paper's Fig. 12 ("For Pe = 0.01 this point
    is Bi ~ 1e-2, while for Pe = 100 this point is located at Bi ~ 1"), interpolated linearly
    in log Pe between the two (0.1 at Pe = 1; held beyond them).

    >>> [round(paper_onset_biot(pe), 6) for pe in (0.01, 1.0, 100.0)]
    [0.01, 0.1, 1.0]
    """
    low, high = math.log10(FIG12["onset_biot_low_peclet"]), \
        math.log10(FIG12["onset_biot_high_peclet"])
    fraction = (min(max(math.log10(peclet), -2.0), 2.0) + 2.0) / 4.0  # Pe 0.01 ... 100
    return 10.0 ** (low + fraction * (high - low))


def _panel_rows(rows) -> list[dict]:
    """One row per (phi, gamma_dot, Pe, Bi) for the charts: the figures' own (the largest
    usable box), else the largest flagged one (drawn hollow), Eq. 10's law only."""
    chosen = {(r["phi"], r["gamma_dot"], r["peclet"], r["biot"]): r for r in _largest_box(rows)}
    for r in sorted(rows, key=lambda r: r["lateral"]):
        key = (r["phi"], r["gamma_dot"], r["peclet"], r["biot"])
        if key not in chosen or not usable(chosen[key]):
            if r.get("law", "sqrt_area") == "sqrt_area":
                chosen[key] = r
    return list(chosen.values())


def _largest_box(rows) -> list[dict]:
    """One row per (phi, gamma_dot, Pe, Bi): the largest lateral box that stayed amorphous and
    steady (:func:`usable`)."""
    chosen = {}
    for r in rows:
        key = (r["phi"], r["gamma_dot"], r["peclet"], r["biot"])
        if usable(r) and (key not in chosen or r["lateral"] > chosen[key]["lateral"]):
            chosen[key] = r
    return list(chosen.values())


def figure13(rows, directory: Path) -> tuple[list[str], dict]:
    """Fig. 13 a, b (phi = 0.58, 0.64 at gamma_dot = 1e-2): q_cond against Pi^-1 = Bi/Pe, and at
    a fixed Pi how q_cond changes with Pe (paper, panel a: "the conductive heat flux decreases
    upon an increase of the Peclet number"; panel b: "similar trends")."""
    usable = [r for r in _largest_box(rows) if r["gamma_dot"] == 0.01 and r["biot"] > 0]
    lines = ["#### Fig. 13: q_cond/q_s vs Pi^-1 = Bi/Pe at gamma_dot = 1e-2", "",
             "| panel | phi | Pi^-1 | q_cond at Pe = 0.01, 1, 100 (Bi = Pe Pi^-1) | ratio "
             "highest / lowest Pe | paper | verdict (falls by more than 2 s.e.) |",
             "|---|---:|---:|---|---:|---|---|"]
    data = {}
    for panel, phi in (("a", 0.58), ("b", 0.64)):
        mine = [r for r in usable if r["phi"] == phi]
        by_pi = {}
        for r in mine:
            by_pi.setdefault(round(math.log10(r["biot"] / r["peclet"]), 3), []).append(r)
        for exponent, group in sorted(by_pi.items()):
            group = sorted(group, key=lambda r: r["peclet"])
            if len(group) < 2:
                continue
            low, high = group[0], group[-1]
            ratio = high["conductive"] / low["conductive"]
            falls = low["conductive"] - high["conductive"] > 2 * math.hypot(
                low["conductive_error"], high["conductive_error"])
            by_pe = {r["peclet"]: r["conductive"] for r in group}
            data[f"{phi:g}/{10 ** exponent:g}"] = {"by_peclet": by_pe, "ratio": ratio,
                                                   "falls": falls}
            values = ", ".join(f"{by_pe[pe]:.3g}" if pe in by_pe else "-"
                               for pe in (0.01, 1.0, 100.0))
            if all(r["biot"] < paper_onset_biot(r["peclet"]) for r in group):
                # every point on Fig. 12's plateau at its Pe: no intra-particle gradient yet
                claim = "no fall expected (every Bi below Fig. 12's onset at its Pe)"
                verdict = "agrees (flat)" if not falls else "differs (falls)"
            else:
                claim, verdict = "falls with Pe", "agrees" if falls else "differs"
            lines.append(f"| {panel} | {phi:g} | {10 ** exponent:g} | {values} | {ratio:.3g} | "
                         f"{claim} | {verdict} |")
    path = directory / "fig13_paper_bed.png"
    paper_panels.figure13(_panel_rows(rows), usable_point, path)
    return lines + ["", f"![Fig. 13 on the paper's bed]({path.name})", ""], data


def figure10_11(rows, directory: Path) -> tuple[list[str], dict]:
    """Figs. 10-11 at Bi = 1e-4: q_conv/q_s against Pe and phi, beside the measured
    self-diffusivity D* (pyutils.bed_diffusion) and its estimate 4 phi D* Pe, and Rognon et
    al.'s q_conv ~ 1e-2 q_s tau with tau ~ gamma_dot Pe (the paper's reading). Verdicts: Fig. 11a
    "a minimum for the convective flux at phi ~ 0.58" and "increases by approximately one order
    of magnitude" above it; Fig. 10 "1.5 times larger heat flux when increasing gamma_dot" (at
    the lower phi)."""
    usable = sorted((r for r in _largest_box(rows) if r["biot"] == 1e-4 and r["peclet"] >= 1.0),
                    key=lambda r: (r["gamma_dot"], r["peclet"], r["phi"]))
    lines = ["#### Figs. 10, 11: q_conv/q_s vs Pe and phi at Bi = 1e-4, with D*", "",
             "D* = D_yy / (gamma d_p^2) from the particles' mean squared displacement in y over "
             "the averaging window; the diffusion estimate of q_conv/q_s is 4 phi D* Pe (Eq. 9 "
             "with the particle mass, a linear profile); Rognon et al.'s scaling as the paper "
             "reads it: 1e-2 gamma_dot Pe.", "",
             "| phi | gamma_dot | Pe | box | q_conv/q_s | D* | 4 phi D* Pe | measured / "
             "estimate | Rognon 1e-2 gamma_dot Pe |", "|---:|---:|---:|---|---:|---:|---:|---:|---:|"]
    data = {"points": []}
    for r in usable:
        estimate = 4.0 * r["phi"] * r["diffusivity"] * r["peclet"]
        rognon = ROGNON["convective_coefficient"] * r["gamma_dot"] * r["peclet"]
        data["points"].append({k: r[k] for k in ("phi", "gamma_dot", "peclet", "convective",
                                                 "convective_error", "diffusivity",
                                                 "diffusivity_error")}
                              | {"estimate": estimate, "rognon": rognon})
        shown_d = (f"{r['diffusivity']:.3f} ± {r['diffusivity_error']:.3f}"
                   if math.isfinite(r["diffusivity"]) else "not measured (older point)")
        lines.append(f"| {r['phi']:g} | {r['gamma_dot']:g} | {r['peclet']:g} | {r['lateral']} x "
                     f"15 x {r['lateral']} | {r['convective']:.3g} ± {r['convective_error']:.1g} | "
                     f"{shown_d} | {estimate:.3g} | {r['convective'] / estimate:.2f} | "
                     f"{rognon:.2g} |")
    verdicts = ["", "| claim | measured | verdict |", "|---|---|---|"]
    for gamma, panel in ((0.1, "11a"), (0.01, "11b")):
        series = sorted((r for r in usable if r["gamma_dot"] == gamma and r["peclet"] == 100.0),
                        key=lambda r: r["phi"])
        if len(series) < 3:
            continue
        # the measured q_conv where its error is below 30 %, else the diffusion estimate (its
        # D* has a few % error; measured / estimate is 0.8-1.2 where both are precise)
        noisy = any(r["convective_error"] > 0.3 * abs(r["convective"]) for r in series)
        measured_d = [r for r in series if math.isfinite(r["diffusivity"])]
        basis = "4 phi D* Pe" if noisy and len(measured_d) >= 3 else "measured q_conv"
        if basis != "measured q_conv":
            series = measured_d  # the points run before D* was measured have no estimate
        value = {id(r): (4 * r["phi"] * r["diffusivity"] * 100.0 if basis != "measured q_conv"
                         else r["convective"]) for r in series}
        lowest = min(series, key=lambda r: value[id(r)])
        above = [r for r in series if r["phi"] > lowest["phi"]]
        jump = max((value[id(r)] for r in above), default=math.nan) / value[id(lowest)]
        data[f"fig{panel}"] = {"minimum_phi": lowest["phi"], "jump_above_minimum": jump,
                               "basis": basis}
        # within 0.03 of the paper's minimum, and at least a third of its tenfold rise
        ok = checks.minimum_agrees(lowest["phi"], jump, FIG11["minimum_volume_fraction"],
                                   FIG11["rise_above_minimum"])
        verdicts.append(
            f"| Fig. {panel} (gamma_dot = {gamma:g}, Pe = 100): minimum of q_conv at phi ~ 0.58, "
            f"about 10x above it | {basis}: minimum at phi = {lowest['phi']:g}; largest above it "
            f"{jump:.2g}x | {'agrees' if ok else 'differs'} |")
    for phi in (0.54, 0.62):
        series = sorted((r for r in usable if r["phi"] == phi and r["peclet"] == 100.0),
                        key=lambda r: r["gamma_dot"])
        if len(series) < 2:
            continue
        low, high = series[0], series[-1]
        noisy = any(r["convective_error"] > 0.3 * abs(r["convective"]) for r in (low, high))
        if noisy and math.isfinite(low["diffusivity"]) and math.isfinite(high["diffusivity"]):
            basis, ratio = "4 phi D* Pe", high["diffusivity"] / low["diffusivity"]
        else:
            basis, ratio = "measured q_conv", high["convective"] / low["convective"]
        data[f"fig10/{phi:g}"] = {"ratio": ratio, "basis": basis,
                                  "gamma_dot": [low["gamma_dot"], high["gamma_dot"]]}
        claim = "~1.5x larger at the softer end (lower phi)" if phi < 0.6 else \
            "little change with gamma_dot (quasi-static, as Rognon)"
        # the paper's 1.5x (lower phi) within a factor of 2 either way, but above 1.1; flat
        # within a factor of 2 at the higher phi
        softer = FIG10["softer_over_stiffer"]
        ok = checks.softer_ratio_agrees(ratio, softer) if phi < 0.6 else checks.flat(ratio)
        verdicts.append(f"| Fig. 10 (phi = {phi:g}, Pe = 100): {claim} | {basis} at gamma_dot "
                        f"{high['gamma_dot']:g} / {low['gamma_dot']:g} = {ratio:.2f} | "
                        f"{'agrees' if ok else 'differs'} |")
    measured = [p for p in data["points"] if math.isfinite(p["diffusivity"])]
    if measured:
        ratios = np.array([p["convective"] / p["estimate"] for p in measured])
        data["measured_over_estimate"] = {"median": float(np.median(ratios)),
                                          "min": float(ratios.min()), "max": float(ratios.max())}
    paper_panels.figure10_11([r for r in _panel_rows(rows) if r["peclet"] >= 1.0],
                             usable_point, ROGNON["convective_coefficient"],
                             directory / "fig10_11_paper_bed.png")
    return lines + verdicts + ["", "![Fig. 10 on the paper's bed](fig10_paper_bed.png)", "",
                               "![Fig. 11 on the paper's bed](fig11_paper_bed.png)", ""], data


def _g(fit) -> str:
    return f"{fit.morphology:.3g} [{fit.low:.3g}, {fit.high:.3g}]"


def figure56(rows, directory: Path) -> tuple[list[str], dict]:
    """Figs. 5 and 6: the mean profile theta(y*) = T - T_f over B and g* (Eq. 36, the paper's
    exponent convention, end values held at A and C) fitted to all 13 bins and without the two
    edge bins (how much g* rests on them), at the paper's gamma_dot = 1e-3 and, where run, at
    1e-2 and 1e-1 (how g* depends on gamma_dot). The paper does not say how its g* was
    "adjusted": beside the held ends, a fit with free ends (a temperature jump at B's edges is
    not read as curvature). The verdict at 1e-3 (``paper_checks.morphology_agrees``) is the
    held-end fit's, and "robust" only if the edge-bin and free-end fits give it too."""
    lines = ["#### Figs. 5, 6: mean temperature profile and g* at phi = 0.64 (the paper's "
             "gamma_dot = 1e-3; 1e-2 and 1e-1 beside it)",
             "", "| figure | gamma_dot | Pe | Bi | box | g* [interval] (all bins) | g* (edge bins "
             "left out) | g* (free ends) | paper g* (at 1e-3) | verdict | robustness (edge "
             "bins, ends) | theta at the 13 bins [K] |",
             "|---|---:|---:|---:|---|---:|---:|---:|---:|---|---|---|"]
    data = {}
    variants = {"all": "held ends", "inner": "edge bins left out", "free": "free ends"}
    profiles = {}
    for name, (peclet, biot, paper) in PAPER_MORPHOLOGY.items():
        profiles[name] = []
        for gamma in (1e-3, 1e-2, 1e-1):
            chosen = [r for r in rows if r["phi"] == 0.64 and r["gamma_dot"] == gamma
                      and r["peclet"] == peclet and r["biot"] == biot and usable(r)
                      and r.get("profile")]
            if not chosen:
                continue
            row = max(chosen, key=lambda r: r["lateral"])
            case, profile = row["case"], row["profile"]
            y = np.asarray(profile["y_star"], float)
            theta = np.asarray(profile["mean_temperature"], float) - case.fluid_temperature
            height = case.region_b_height / case.particle_diameter
            ends = (case.temperature_bottom - case.fluid_temperature,
                    case.temperature_top - case.fluid_temperature)
            fits = {label: fit_morphology(y[part], theta[part], biot, height, *ends)
                    for label, part in (("all", slice(None)), ("inner", slice(1, -1)))}
            fits["free"] = fit_morphology(y, theta, biot, height, *ends, free_ends=True)
            key = name if gamma == 1e-3 else f"{name} at gamma_dot {gamma:g}"
            judged = {label: checks.morphology_agrees(fit.morphology, paper)
                      for label, fit in fits.items()}
            flips = [variants[label] for label in ("inner", "free")
                     if judged[label] != judged["all"]]
            verdict = "agrees" if judged["all"] else "differs"
            robust = "robust" if not flips else "fragile: " + ", ".join(flips)
            data[key] = {"paper": paper, "gamma_dot": gamma, "peclet": peclet, "biot": biot,
                         "lateral": row["lateral"], "y_star": y.tolist(),
                         "theta": theta.tolist(),
                         **{f"g_{label}": {"morphology": fit.morphology, "low": fit.low,
                                           "high": fit.high} for label, fit in fits.items()}}
            if gamma == 1e-3:
                data[key].update(verdict=verdict, robustness=robust)
            paper_curve = None
            if gamma == 1e-3:  # the paper's value on the chart: Eq. 36 with its g*
                fine = np.linspace(0.0, height, 200)
                paper_curve = (fine, fin_profile(fine, biot, paper, height, *ends))
            profiles[name].append((gamma, y, theta, paper_curve,
                                   f"Pe = {peclet:g}, Bi = {biot:g}, paper g* = {paper:g}"))
            lines.append(f"| {name} | {gamma:g} | {peclet:g} | {biot:g} | {row['lateral']} x 15 x "
                         f"{row['lateral']} | {_g(fits['all'])} | {_g(fits['inner'])} | "
                         f"{_g(fits['free'])} | {paper:g} | "
                         + (f"{verdict} | {robust} | " if gamma == 1e-3 else "- | - | ")
                         + ", ".join(f"{t:.1f}" for t in theta) + " |")
    path = directory / "fig56_paper_bed.png"
    paper_panels.figure56(profiles, path)
    notes = ["", "Verdict: our g* within a factor 2 of the paper's (the paper adjusted its g* to "
             "the profile and does not say how; the factor was chosen after the held and "
             "free-end g* of Fig. 5 were first seen, issue 21). Robust: the fits without the "
             "edge bins and with free ends give the same verdict."]
    return lines + notes + ["", f"![Figs. 5, 6 on the paper's bed]({path.name})", ""], data


def layer_thickness(rows) -> tuple[list[str], dict]:
    """The A/C thickness convention (pyutils.bed_fluxes' table): q_cond/q_s and q_conv/q_s with
    A and C 2 d_p thick against 1 d_p, the same phi, gamma_dot, Pe, Bi and box."""
    lines = ["#### The thickness of A and C (not given in the paper): 1 d_p vs 2 d_p", "",
             "| phi | gamma_dot | Pe | Bi | q_cond/q_s, 1 d_p | 2 d_p | ratio 2 / 1 | q_conv/q_s, "
             "1 d_p | 2 d_p |", "|---:|---:|---:|---:|---|---|---:|---|---|"]
    data = {}
    def same(r):
        return (r["phi"], r["gamma_dot"], r["peclet"], r["biot"], r["lateral"])
    thin = {same(r): r for r in rows if r["layer"] == 1.0 and usable(r)}
    for thick in sorted((r for r in rows if r["layer"] == 2.0 and usable(r)
                         and same(r) in thin), key=same):
        one = thin[same(thick)]
        ratio = thick["conductive"] / one["conductive"]
        data["/".join(f"{v:g}" for v in same(thick))] = {"ratio": ratio}
        lines.append(f"| {thick['phi']:g} | {thick['gamma_dot']:g} | {thick['peclet']:g} | "
                     f"{thick['biot']:g} | {one['conductive']:.3g} ± {one['conductive_error']:.1g}"
                     f" | {thick['conductive']:.3g} ± {thick['conductive_error']:.1g} | "
                     f"{ratio:.3f} | {one['convective']:.3g} ± {one['convective_error']:.1g} | "
                     f"{thick['convective']:.3g} ± {thick['convective_error']:.1g} |")
    return (lines + [""], data) if data else ([], data)


def box_size(rows) -> list[str]:
    """Points run on two lateral boxes (the same phi, gamma_dot, Pe, Bi): the ratio of q_cond,
    the check that the smaller box is large enough (or, where it crystallised, what the crystal
    does)."""
    lines = ["#### Box size and crystal controls", "",
             "| phi | gamma_dot | Pe | Bi | q_cond small box | q_cond 8 x 8 | ratio | Q6 small / "
             "8 x 8 |", "|---:|---:|---:|---:|---|---|---:|---|"]
    def same(r):
        return (r["phi"], r["gamma_dot"], r["peclet"], r["biot"])
    large = {same(r): r for r in rows if r["lateral"] == 8}
    pairs = [(r, large[same(r)]) for r in rows if r["lateral"] < 8 and same(r) in large]
    for small, big in pairs:
        lines.append(f"| {small['phi']:g} | {small['gamma_dot']:g} | {small['peclet']:g} | "
                     f"{small['biot']:g} | {small['conductive']:.3g} ± "
                     f"{small['conductive_error']:.1g} ({small['lateral']} x {small['lateral']}"
                     f"{', ordered' if small['ordered'] else ''}) | {big['conductive']:.3g} ± "
                     f"{big['conductive_error']:.1g} | "
                     f"{small['conductive'] / big['conductive']:.3f} | {small['q6']:.2f} / "
                     f"{big['q6']:.2f} |")
    return lines + [""] if pairs else []


# ====================================================================== the figure checks
@dataclasses.dataclass(frozen=True)
class Inputs:
    """What a figure check reads: ``grids`` (each grid's rows), ``every`` (the figures'
    points: each point once, A and C 1 d_p thick), ``listed`` (each point once), the charts'
    ``directory``, and ``results`` (the data of the checks registered before it, by name)."""

    grids: dict
    every: list
    listed: list
    directory: Path
    results: dict


@dataclasses.dataclass(frozen=True)
class FigureCheck:
    """One comparison with the paper: ``function(inputs) -> (Markdown lines, data)``, the
    ``grids`` it brings (grid name -> what its points are for, the CPU table), and its
    ``position`` in the section (ascending; registration order is the order they run)."""

    name: str
    function: object
    grids: dict
    position: int


#: name -> FigureCheck, in the order they run (a check may read earlier ones' results)
CHECKS: dict[str, FigureCheck] = {}


def figure_check(name: str, *, position: int, grids: dict | None = None):
    """Register a figure check under ``name`` (its key in paper_bed.json): the decorated
    ``function(inputs: Inputs) -> (lines, data)`` runs in :func:`section`, its lines go to
    ``position``; ``grids`` (name -> description) are loaded for it. Adding a comparison is
    this one function and its grid file (``coupling/grids/<name>.toml``)."""
    def add(function):
        if name in CHECKS:
            raise ValueError(f"figure check {name!r} is already registered")
        CHECKS[name] = FigureCheck(name, function, dict(grids or {}), position)
        return function
    return add


def paper_grids() -> tuple[str, ...]:
    """Every grid the checks bring, in :data:`GRID_PRECEDENCE` (then registration) order."""
    declared = [grid for check in CHECKS.values() for grid in check.grids]
    return tuple(dict.fromkeys([*(g for g in GRID_PRECEDENCE if g in declared), *declared]))


def _grid_rows(inputs: Inputs, *names: str) -> list:
    return [row for name in names for row in inputs.grids.get(name, [])]


@figure_check("fig9", position=30, grids={
    "fig9_paper": "9a, 9b (6 x 6)", "fig9b_paper": "9b, box size (8 x 8)",
    "fig9a_stiff_paper": "9a at gamma_dot 1e-4, box at 1e-3"})
def _check_fig9(inputs: Inputs):
    # Fig. 9 b's slowest decade: fig12bdf's phi 0.64 trajectory holds Pe 0.01, Bi 1e-4 at 1e-4
    return figure9(_grid_rows(inputs, "fig9_paper", "fig9b_paper", "fig9a_stiff_paper",
                              "fig12bdf_stiff_paper"), inputs.directory)


@figure_check("area_law", position=40, grids={
    "fig9a_area_law": "9a under Eq. 10 and G ~ A_co (8 x 8)"})
def _check_area_law(inputs: Inputs):
    return area_law(inputs.grids.get("fig9a_area_law", []), inputs.directory)


@figure_check("area_and_uniform", position=50, grids={
    "fig12bdf_area_uniform": "12b, 12d, 12f, 14a under the area law; uniform start (phi 0.60, "
                             "gamma_dot 1e-4, fig12bdf's trajectory)",
    "fig14b_uniform_control": "control of 12b/d/f, 14b at phi 0.64, gamma_dot 1e-4: the "
                              "uniform start (fig12bdf's trajectory)"})
def _check_area_and_uniform(inputs: Inputs):
    return area_and_uniform(_grid_rows(inputs, "fig12bdf_area_uniform",
                                       "fig14b_uniform_control"),
                            inputs.grids.get("fig12bdf_stiff_paper", []))


@figure_check("long_relax", position=55, grids={
    "fig12bdf_long_relax": "steady state of fig12bdf's phi 0.60 at low Bi: 20 strain units "
                           "settled, both starts (gamma_dot 1e-4)"})
def _check_long_relax(inputs: Inputs):
    return long_relaxation(inputs.grids.get("fig12bdf_long_relax", []),
                           inputs.grids.get("fig12bdf_stiff_paper", []))


@figure_check("fig14", position=100, grids={
    "fig14_paper": "14c, 12a/c", "fig14d_paper": "14d, 12, 13b",
    "fig14ab_paper": "14a*, 14b* (gamma_dot 1e-3)",
    "fig12bdf_stiff_paper": "12b, 12d, 12f, 14a, 14b (gamma_dot 1e-4, 8 x 8; one trajectory "
                            "per phi)",
    "fig14a_stiff_paper": "14a, 12b, 12d (gamma_dot 1e-4, 8 x 8)"})
def _check_fig14(inputs: Inputs):
    return figure14(inputs.every, inputs.directory)


@figure_check("fig12", position=80, grids={
    "fig12_paper": "12a, 12c, 12e", "fig12ce_paper": "12c, 12e (phi 0.50-0.58)"})
def _check_fig12(inputs: Inputs):
    return figure12(inputs.every, inputs.directory)


@figure_check("fig13", position=90, grids={"fig13_paper": "13"})
def _check_fig13(inputs: Inputs):
    return figure13(inputs.every, inputs.directory)


@figure_check("fig15", position=110, grids={"fig15_paper": "15a (also above phi_c), 14a*"})
def _check_fig15(inputs: Inputs):
    return figure15(inputs.every, inputs.directory, "a")


@figure_check("fig15b", position=120, grids={
    "fig15b_paper": "15b", "fig15b_peclet": "15b at Pe 1 and 100 (fig15b_paper's "
                                            "trajectories)"})
def _check_fig15b(inputs: Inputs):
    return figure15(inputs.every, inputs.directory, "b")


@figure_check("fig56", position=20, grids={"fig56_paper": "5, 6"})
def _check_fig56(inputs: Inputs):
    return figure56(inputs.every, inputs.directory)


@figure_check("fig10_11", position=60, grids={"fig11_paper": "11a, 11b, 10",
                                               "fig10_paper": "10"})
def _check_fig10_11(inputs: Inputs):
    return figure10_11(inputs.every, inputs.directory)


@figure_check("layer_thickness", position=130, grids={"conventions_paper": "A/C thickness"})
def _check_layer_thickness(inputs: Inputs):
    return layer_thickness(inputs.listed)


@figure_check("box_size", position=140)
def _check_box_size(inputs: Inputs):
    return box_size(inputs.every), {}


@figure_check("statements", position=10)
def _check_statements(inputs: Inputs):
    """Every tested statement as one record (the report's verdict table reads them from
    paper_bed.json); the slow panels' table of them leads the section."""
    results = inputs.results
    records = statements(results["fig12"], results["fig14"], results["area_law"],
                         results["fig15b"], inputs.grids, results["fig56"], every=inputs.every)
    return slow_verdicts(records, results["area_and_uniform"].get("uniform"),
                         results.get("long_relax")), records


def section(context) -> list[str]:
    """The section of the coupled_bed stage: quick mode reports the reference runs, full mode
    runs (or resumes) the grids."""
    directory = context.directory / "paper_bed"
    grids = paper_grids()
    rows = {name: load_rows(name, directory / "sweeps" / name, run=context.full,
                            progress=context.progress) for name in grids}
    unique = {}  # a point shared by two grids (the same parameters) is listed once
    for row in (row for name in grids for row in rows[name]):
        key = (row["phi"], row["gamma_dot"], row["peclet"], row["biot"], row["lateral"],
               row["layer"], row["seed"])
        # the same point run twice: the run that measured D* is listed
        if key not in unique or (math.isfinite(row["diffusivity"])
                                 and not math.isfinite(unique[key]["diffusivity"])):
            unique[key] = row
    listed = list(unique.values())
    every = [row for row in listed if row["layer"] == 1.0]  # A, C 1 d_p: the figures' points
    mode = "run in this full-mode call" if context.full else \
        "the shipped reference runs (coupling/reference_runs/), not rerun in quick mode"
    lines = ["### The paper's figures on the paper's bed", "",
             f"Lees-Edwards shear (LAMMPS), an amorphous start, q_cond over contacts between free "
             f"particles of region B; H = 15 d_p; points: {mode}. Structure over the averaging "
             f"window: Q6 with bonds < 1.2 d (random packing 0.01-0.09, FCC 0.575; ordered above "
             f"0.15), layering amplitude of the density in y, coordination Z, mean overlap, "
             f"velocity slope/gamma (homogeneous shear: 1). Errors: batch means over the MSER "
             f"steady window.", ""]
    if not every:
        return lines + ["No points stored yet.", ""]
    results, parts = {}, {}
    for check in CHECKS.values():  # in registration order: a check may read earlier results
        parts[check.name], results[check.name] = check.function(
            Inputs(rows, every, listed, directory, results))
    for check in sorted(CHECKS.values(), key=lambda check: check.position):
        lines += parts[check.name]
    lines += ["#### CPU time per grid (the figures' points)", "",
              "| grid | figure | points | CPU [s] |", "|---|---|---:|---:|"]
    described = {grid: text for check in CHECKS.values() for grid, text in check.grids.items()}
    for name in grids:
        if rows[name]:
            lines.append(f"| `coupling/grids/{name}.toml` | {described[name]} | "
                         f"{len(rows[name])} | {sum(r['cpu_s'] for r in rows[name]):.0f} |")
    table_path = _structure_csv(listed, directory / "points.csv")
    ordered = sum(bool(r["ordered"]) for r in listed)
    drifting = sum(bool(r.get("drifting")) for r in listed)
    lines += ["", "#### Every point with its structure", "",
              f"{len(listed)} points ({ordered} ordered, {drifting} drifting over their window: "
              f"left out of the figures), one row each with its structure (Q6, layering, Z, "
              f"overlap, velocity slope), strain and CPU: "
              f"[points.csv]({context.relative(table_path)})."]
    lines += ["", f"CPU time of these points: {sum(r['cpu_s'] for r in listed):.0f} s; largest "
                  f"energy residual {max(abs(r['residual']) for r in listed):.1e}.", ""]
    # the charts as the summary (in results/) and the report refer to them
    lines = [re.sub(r"\]\(([^/()]+\.png)\)",
                    lambda match: f"]({context.relative(directory / match.group(1))})", line)
             if line.startswith("![") else line for line in lines]
    table = [{key: value for key, value in row.items()
              if key not in ("case", "profile", "series")} for row in listed]
    write_json_atomic(directory / "paper_bed.json", {
        "rows": table, **results})
    return lines


def statements(fig12: dict, fig14: dict, area: dict, fig15b: dict, rows: dict,
               fig56: dict | None = None, every: list | None = None) -> list[dict]:
    """One record per tested statement of the paper, from the figure checks' data: ``figure``
    (panel), ``anchor`` (its section), ``statement`` (which sentence:
    :data:`stages.report.SENTENCES`), ``phi``, ``gamma_dot``, ``condition`` (Pe or Bi),
    ``paper`` (its claim, short), ``ours``, ``verdict``, ``robustness``, ``cpu`` (the CPU of
    the grid that holds it, where one grid does) and ``points_cpu`` (the CPU of the points it
    rests on, from ``every``: each point once, its share of a shared trajectory). The one
    builder behind the slow panels' table and the report's verdict table."""
    cpu = {name: sum(r["cpu_s"] for r in rows.get(name, [])) for name in rows}
    slow = cpu.get("fig12bdf_stiff_paper", 0.0)
    every = every or []

    def spent(phi, gamma_dot, keep) -> float:
        return float(sum(r["cpu_s"] for r in every if r["phi"] == phi
                         and r["gamma_dot"] == gamma_dot and keep(r)))

    records = []
    for item in sorted((v for v in fig12.values() if "verdict" in v),
                       key=lambda v: (v["gamma_dot"], v["panel"], v["phi"])):
        onset = item["onset_biot"]
        ours = f"onset Bi {onset:.2g}" if math.isfinite(onset) else \
            f"fall {item['fall']:.2g} over Bi {item['biot'][0]:g}-{item['biot'][-1]:g}"
        statement = {0.01: "12 onset Pe 0.01", 100.0: "12 onset Pe 100"}.get(
            item["peclet"], "12 onset Pe 1")
        records.append({
            "figure": f"12{item['panel']}", "anchor": "fig12", "statement": statement,
            "phi": item["phi"], "gamma_dot": item["gamma_dot"],
            "condition": f"Pe {item['peclet']:g}",
            "paper": f"onset Bi ~{item['paper']:g}" if item.get("paper") else "not stated",
            "ours": ours, "verdict": item["verdict"], "robustness": item["robustness"],
            "cpu": slow if item["gamma_dot"] == 1e-4 else None,
            "points_cpu": spent(item["phi"], item["gamma_dot"],
                                lambda r, pe=item["peclet"]: r["peclet"] == pe)})
    for item in sorted((v for v in fig14.values() if "verdict" in v),
                       key=lambda v: (v["gamma_dot"], v["panel"], v["phi"], v["biot"])):
        statement = "14 low Bi" if item["biot"] <= 0.1 else \
            "14 Bi 25" if item["panel"] == "a" and item["biot"] == 25.0 else "14 high Bi"
        records.append({
            "figure": f"14{item['panel']}", "anchor": "fig14", "statement": statement,
            "phi": item["phi"], "gamma_dot": item["gamma_dot"],
            "condition": f"Bi {item['biot']:g}", "paper": item["claim"],
            "ours": f"Pe 100 / 0.01 = {item['ratio']:.3g} ± {item['ratio_error']:.2g}"
                    + (" (paired)" if item.get("paired") else ""),
            "verdict": item["verdict"], "robustness": item.get("robustness", "-"),
            "cpu": slow if item["gamma_dot"] == 1e-4 else None,
            "points_cpu": spent(item["phi"], item["gamma_dot"],
                                lambda r, bi=item["biot"]: r["biot"] == bi
                                and r["peclet"] in (0.01, 100.0))})
    slopes = area.get("slopes", {})
    for law, name in (("sqrt_area", "Eq. 10"), ("area", "G ~ A_co")):
        found = slopes.get(f"{law}/0.0001/0.0001 -> 0.001")
        if found:
            close = checks.near_slope(found["slope"], found["standard_error"], 2.0)
            records.append({
                "figure": f"9a, {name}", "anchor": "fig9a", "statement": "9a slope",
                "phi": 0.58, "gamma_dot": 1e-4, "condition": "Pe 0.01, Bi 1e-4",
                "paper": "slope 2",
                "ours": f"{found['slope']:.2f} ± {found['standard_error']:.2f} "
                        f"(gamma_dot 1e-4 -> 1e-3)",
                "verdict": "agrees" if close else "differs",
                "robustness": "within 2 s.e. of 2", "cpu": cpu.get("fig9a_area_law", 0.0),
                "points_cpu": cpu.get("fig9a_area_law", 0.0)})
    for key, item in sorted(fig15b.get("peclet", {}).items()):
        phi, gamma = (float(part) for part in key.split("/"))
        records.append({
            "figure": "15b", "anchor": "fig15b", "statement": "15b Pe 100", "phi": phi,
            "gamma_dot": gamma, "condition": "Bi 2, Pe 100",
            "paper": "comparable to Bi 1e-4 (factor 2)",
            "ours": f"q_cond(Bi 2, Pe 100) / q_cond(Bi 1e-4) = {item['ratio']:.2f}",
            "verdict": item["verdict"], "robustness": "-", "cpu": None,
            "points_cpu": spent(phi, gamma, lambda r: r["biot"] == 1e-4 or (
                r["biot"] == 2.0 and r["peclet"] == 100.0))})
    for name, item in sorted((fig56 or {}).items()):
        if "verdict" not in item:  # only the paper's gamma_dot = 1e-3 is judged
            continue
        held, free = item["g_all"]["morphology"], item["g_free"]["morphology"]
        records.append({
            "figure": name.removeprefix("Fig. "), "anchor": "fig56",
            "statement": f"{name.removeprefix('Fig. ')[0]} g*", "phi": 0.64,
            "gamma_dot": item["gamma_dot"],
            "condition": f"Pe {item['peclet']:g}, Bi {item['biot']:g}",
            "paper": f"g* = {item['paper']:g}",
            "ours": f"g* = {held:.3g} (ends held), {free:.3g} (free ends)",
            "verdict": item["verdict"], "robustness": item["robustness"],
            "cpu": cpu.get("fig56_paper", 0.0), "points_cpu": cpu.get("fig56_paper", 0.0)})
    return records


def slow_verdicts(records: list[dict], uniform: dict | None = None,
                  longer: dict | None = None) -> list[str]:
    """The verdicts at the paper's gamma_dot = 1e-4, where its headline claims live, as one
    table (issue 21): the :func:`statements` there, each with how robust it is to the choices
    the paper leaves open (onset threshold, contact rule, window) and the CPU of its grid."""
    table = ["#### The slow panels (gamma_dot = 1e-4) at a glance", "",
             "| figure | phi | Pe / Bi | paper | ours | verdict | robustness | CPU [s] "
             "(grid) |", "|---|---:|---|---|---|---|---|---:|"]
    order = {"fig12": 0, "fig14": 1, "fig9a": 2}
    chosen = [r for r in records if r["gamma_dot"] == 1e-4 and r["anchor"] in order]
    for record in sorted(chosen, key=lambda r: order[r["anchor"]]):
        table.append(f"| {record['figure']} | {record['phi']:g} | {record['condition']} | "
                     f"{record['paper']} | {record['ours']} | {record['verdict']} | "
                     f"{record['robustness']} | {record['cpu']:.0f} |")
    if len(table) == 4:
        return []
    notes = ["", "Verdicts as in the figures' sections below; \"fragile\" names the choice "
                 "that flips one. Points flagged ordered or drifting are left out."]
    failed = [key for key, item in (uniform or {}).items() if not item["same"]]
    if uniform:
        notes.append(f"Steady state (the paper's uniform start against the case's start, on "
                     f"the same trajectory): {len(uniform) - len(failed)} of {len(uniform)} "
                     f"states agree within 2 s.e."
                     + (f"; not relaxed in the run: phi/Pe/Bi = {', '.join(failed)}: the "
                        f"verdicts at those states rest on a start not yet forgotten"
                        if failed else "") + ".")
    states = {key: item for key, item in (longer or {}).items() if "relaxed" in item}
    if states:
        relaxed = sum(item["relaxed"] for item in states.values())
        steady = sum(bool(item.get("steady")) for item in states.values())
        notes.append(f"Settled 20 strain units instead of 5 (fig12bdf_long_relax, phi 0.60, Pe "
                     f"{', '.join(key.split('/')[0] for key in states)} at Bi "
                     f"{next(iter(states)).split('/')[1]}), the uniform start relaxes to the "
                     f"linear one in {relaxed} of {len(states)} states, and the linear start "
                     f"gives the 5 + 10 window's q_cond within 2 s.e. in {steady} of "
                     f"{len(states)} (below: the later window's bed has more contacts).")
    return table + notes + [""]
