"""The paper's figures on the paper's bed: Lees-Edwards shear, an amorphous start, fluxes of
region B alone (issue 10), like for like with Forgber et al. (2017).

The points are the sweeps of ``coupling/grids/*_paper.toml``. Finished points ship as reference
runs in ``coupling/reference_runs/<grid>/`` (one JSON per point, as the sweep stores it, plus
``provenance.json``: command, commit, CPU time), so quick mode reports them without rerunning;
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
"""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from coupling.sweep import GRIDS, finished, load_grid, run_sweep  # noqa: E402
from pyutils.bed_analytical import fit_morphology  # noqa: E402
from stages.paper import point_cpu  # noqa: E402
from pyutils.io import save_figure_atomic, write_json_atomic  # noqa: E402
from pyutils.paper_reference import paper_values  # noqa: E402

#: the like-for-like grids, in the order they are reported
PAPER_GRIDS = ("fig9_paper", "fig9b_paper", "fig9a_stiff_paper", "fig14_paper",
               "fig14d_paper", "fig12_paper", "fig15_paper", "fig56_paper")
#: Figs. 5 and 6 (gamma_dot = 1e-3, phi = 0.64): (Pe, Bi) -> the paper's g*
PAPER_MORPHOLOGY = {label: (table["peclet"], table["biot"], table["morphology"]) for label, table
                    in (("Fig. 5", paper_values("fig5")), ("Fig. 6", paper_values("fig6")))}
#: Fig. 15's rescaling (Sect. 4.5); the axes are not printed in the paper: assumed
#: x = gamma_dot / |phi - phi_c|^b, y = (q_cond/q_s) / |phi - phi_c|^a (Chialvo et al.'s form)
#: (phi_c = 0.613, a = 1/3, b = 7/5: pyutils/data/forgber2017.toml, [fig15_rescaling])
CRITICAL_VOLUME_FRACTION, EXPONENT_A, EXPONENT_B = (
    paper_values("fig15_rescaling")[key]
    for key in ("critical_volume_fraction", "exponent_a", "exponent_b"))
REFERENCE_RUNS = Path(__file__).resolve().parent.parent / "coupling" / "reference_runs"


def _row(point, result) -> dict:
    case, structure = point.case, result.get("structure", {})
    midpoint = result.get("conductive_flux_midpoint") or {}
    return {"phi": case.volume_fraction, "gamma_dot": case.shear_rate_dimensionless,
            "peclet": case.peclet, "biot": case.biot, "lateral": case.length_ratio,
            "conductive": result["conductive_flux"]["mean"],
            "conductive_error": result["conductive_flux"]["standard_error"],
            "conductive_midpoint": midpoint.get("mean", math.nan),
            "convective": result["convective_flux"]["mean"],
            "convective_error": result["convective_flux"]["standard_error"],
            "q6": structure.get("q6", math.nan), "layering": structure.get("layering", math.nan),
            "coordination": structure.get("coordination", math.nan),
            "overlap": structure.get("overlap_mean", math.nan),
            "velocity_slope": structure.get("velocity_slope_over_shear_rate", math.nan),
            "ordered": bool(result.get("ordered", False)),
            "settle_strain": point.settle_strain, "average_strain": point.average_strain,
            "cpu_s": point_cpu(result),
            "residual": result["energy_ledger"]["relative_residual"],
            "case": case, "profile": result.get("profile")}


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
    # a long point shipped part-way (its checkpoint): the sweep resumes it where it stopped
    for path in sorted((REFERENCE_RUNS / name / "in_progress").glob("*.npz")):
        target = out / "runs" / path.stem / "checkpoint.npz"
        if not (out / "points" / f"{path.stem}.json").exists() and not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, target)
    if run:
        results = run_sweep(points, out, progress=progress)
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


def _structure_table(rows) -> list[str]:
    lines = ["| phi | gamma_dot | Pe | Bi | box [d_p] | q_cond/q_s (region B) | midpoint rule | "
             "q_conv/q_s | Q6 | layering | Z | delta/d | slope/gamma | ordered | strain "
             "settled + averaged | CPU [s] |",
             "|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---|---:|"]
    for r in rows:
        lines.append(
            f"| {r['phi']:g} | {r['gamma_dot']:g} | {r['peclet']:g} | {r['biot']:g} | "
            f"{r['lateral']} x 15 x {r['lateral']} | {r['conductive']:.3g} ± "
            f"{r['conductive_error']:.1g} | {r['conductive_midpoint']:.3g} | "
            f"{r['convective']:.3g} ± {r['convective_error']:.1g} | {r['q6']:.3f} | "
            f"{r['layering']:.3f} | {r['coordination']:.2f} | {r['overlap']:.4f} | "
            f"{r['velocity_slope']:.2f} | {'**yes**' if r['ordered'] else 'no'} | "
            f"{r['settle_strain']:g} + {r['average_strain']:g} | {r['cpu_s']:.0f} |")
    return lines


def figure9(rows, directory: Path) -> tuple[list[str], dict]:
    """Fig. 9 a and b: slopes per decade, verdicts, chart."""
    usable = [r for r in rows if not r["ordered"] and r["peclet"] == 0.01]
    lines = ["#### Fig. 9: q_cond/q_s vs gamma_dot at Pe = 0.01 (Lees-Edwards, region B)", "",
             "| panel | phi | Bi | decade | box | slope ± s.e. | paper | verdict | slope of "
             "Z sqrt(delta/d) |", "|---|---:|---:|---|---|---:|---|---|---:|"]
    data = {}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, (panel, phi) in zip(axes, (("a", 0.58), ("b", 0.64))):
        for biot in sorted({r["biot"] for r in usable if r["phi"] == phi}):
            for lateral in sorted({r["lateral"] for r in usable}):
                chosen = sorted((r for r in usable if r["phi"] == phi and r["biot"] == biot
                                 and r["lateral"] == lateral), key=lambda r: r["gamma_dot"])
                if not chosen:
                    continue
                ax.errorbar([r["gamma_dot"] for r in chosen], [r["conductive"] for r in chosen],
                            yerr=[r["conductive_error"] for r in chosen], fmt="o-",
                            label=f"Bi = {biot:g}, {lateral} x {lateral} d_p")
                for low, high in zip(chosen, chosen[1:]):
                    slope, error = decade_slope(low, high)
                    decade = f"{low['gamma_dot']:g} -> {high['gamma_dot']:g}"
                    if phi == 0.58:
                        top = high["gamma_dot"] >= 0.1
                        claim = "below 2 (intermediate regime)" if top else "2"
                        ok = slope < 2.0 if top else abs(slope - 2.0) <= max(3 * error, 0.3)
                    else:
                        claim, ok = "0 (flat)", abs(slope) <= max(3 * error, 0.3)
                    data[f"{phi:g}/{biot:g}/{lateral}/{decade}"] = {"slope": slope,
                                                                    "standard_error": error}
                    # Eq. 10 conducts through sqrt(A_co) ~ sqrt(delta): q_cond ~ Z sqrt(delta)
                    structure = math.log10(
                        high["coordination"] * math.sqrt(high["overlap"])
                        / (low["coordination"] * math.sqrt(low["overlap"]))) / math.log10(
                        high["gamma_dot"] / low["gamma_dot"])
                    lines.append(f"| {panel} | {phi:g} | {biot:g} | {decade} | {lateral} x 15 x "
                                 f"{lateral} | {slope:.2f} ± {error:.2f} | {claim} | "
                                 f"{'agrees' if ok else 'differs'} | {structure:.2f} |")
        ax.set(xscale="log", yscale="log", xlabel="gamma_dot", ylabel="q_cond / q_s",
               title=f"Fig. 9{panel}: phi = {phi:g}, Pe = 0.01")
        ax.legend(fontsize=7)
    path = save_figure_atomic(fig, directory / "fig9_paper_bed.png")
    plt.close(fig)
    excluded = [r for r in rows if r["ordered"]]
    if excluded:
        lines += ["", "Not used (crystallised, Q6 > threshold): " + "; ".join(
            f"phi {r['phi']:g}, gamma_dot {r['gamma_dot']:g}, Bi {r['biot']:g}, "
            f"{r['lateral']} x {r['lateral']} d_p (Q6 {r['q6']:.2f})" for r in excluded) + "."]
    return lines + ["", f"![Fig. 9 on the paper's bed]({path.name})", ""], data


def figure14(rows, directory: Path) -> tuple[list[str], dict]:
    """Fig. 14 c, d: q_cond vs Pe per Bi at gamma_dot = 1e-2; the ratio Pe 100 / Pe 0.01."""
    usable = [r for r in rows if not r["ordered"] and r["gamma_dot"] == 0.01]
    lines = ["#### Fig. 14 c, d: q_cond/q_s vs Pe at gamma_dot = 1e-2", "",
             "| panel | phi | Bi | q_cond at Pe = 0.01, 1, 100 | ratio Pe 100 / 0.01 | paper | "
             "verdict |", "|---|---:|---:|---|---:|---|---|"]
    data = {}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, (panel, phi) in zip(axes, (("c", 0.60), ("d", 0.64))):
        for biot in sorted({r["biot"] for r in usable if r["phi"] == phi}):
            chosen = sorted((r for r in usable if r["phi"] == phi and r["biot"] == biot),
                            key=lambda r: r["peclet"])
            if not chosen:
                continue
            ax.errorbar([r["peclet"] for r in chosen], [r["conductive"] for r in chosen],
                        yerr=[r["conductive_error"] for r in chosen], fmt="o-",
                        label=f"Bi = {biot:g}")
            by_pe = {r["peclet"]: r["conductive"] for r in chosen}
            ratio = by_pe.get(100.0, math.nan) / by_pe.get(0.01, math.nan)
            if biot <= 0.1:
                claim, ok = "little influence (ratio ~1)", 0.5 <= ratio <= 2.0
            else:
                claim, ok = "strong growth at high Pe", ratio >= 3.0
            data[f"{phi:g}/{biot:g}"] = {"ratio": ratio, "by_peclet": by_pe}
            values = ", ".join(f"{by_pe.get(pe, math.nan):.3g}" for pe in (0.01, 1.0, 100.0))
            lines.append(f"| {panel} | {phi:g} | {biot:g} | {values} | {ratio:.3g} | {claim} | "
                         f"{'agrees' if ok else 'differs'} |")
        ax.set(xscale="log", yscale="log", xlabel="Pe", ylabel="q_cond / q_s",
               title=f"Fig. 14{panel}: phi = {phi:g}, gamma_dot = 1e-2")
        ax.legend(fontsize=7)
    path = save_figure_atomic(fig, directory / "fig14_paper_bed.png")
    plt.close(fig)
    return lines + ["", f"![Fig. 14 c, d on the paper's bed]({path.name})", ""], data


def onset_biot(rows, fraction: float = 0.9) -> float:
    """The Bi at which q_cond first falls below ``fraction`` of its low-Bi plateau (the lowest
    Bi's value), interpolated in log Bi; NaN if it never does."""
    rows = sorted(rows, key=lambda r: r["biot"])
    plateau = rows[0]["conductive"]
    for low, high in zip(rows, rows[1:]):
        if high["conductive"] < fraction * plateau:
            a, b = math.log10(low["biot"]), math.log10(high["biot"])
            qa, qb = math.log10(low["conductive"]), math.log10(high["conductive"])
            target = math.log10(fraction * plateau)
            return 10 ** (a + (b - a) * (target - qa) / (qb - qa)) if qb != qa else 10 ** b
    return math.nan


def figure12(rows, directory: Path) -> tuple[list[str], dict]:
    """Fig. 12 a, c: q_cond vs Bi at Pe = 0.01 and 100, gamma_dot = 1e-2: where it starts to
    fall (10 % below the low-Bi plateau) and how far."""
    usable = [r for r in rows if not r["ordered"] and r["gamma_dot"] == 0.01]
    lines = ["#### Fig. 12 a, c: q_cond/q_s vs Bi at gamma_dot = 1e-2", "",
             "| panel | phi | Pe | Bi values | q_cond at lowest / highest Bi | onset Bi (10 % "
             "below the plateau) | paper | verdict (onset within half a decade) |",
             "|---|---:|---:|---|---|---:|---|---|"]
    data = {}
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for panel, peclet, paper in (("a", 0.01, 1e-2), ("c", 100.0, 1.0)):
        for phi in sorted({r["phi"] for r in usable}):
            chosen = sorted((r for r in usable if r["phi"] == phi and r["peclet"] == peclet),
                            key=lambda r: r["biot"])
            if len(chosen) < 3 or chosen[0]["biot"] > 1e-3:
                continue
            onset = onset_biot(chosen)
            ok = math.isfinite(onset) and abs(math.log10(onset / paper)) <= 0.5
            data[f"{phi:g}/{peclet:g}"] = {"onset_biot": onset,
                                           "biot": [r["biot"] for r in chosen],
                                           "conductive": [r["conductive"] for r in chosen]}
            ax.errorbar([r["biot"] for r in chosen], [r["conductive"] for r in chosen],
                        yerr=[r["conductive_error"] for r in chosen], fmt="o-",
                        label=f"phi = {phi:g}, Pe = {peclet:g}")
            lines.append(f"| {panel} | {phi:g} | {peclet:g} | {chosen[0]['biot']:g} ... "
                         f"{chosen[-1]['biot']:g} ({len(chosen)}) | {chosen[0]['conductive']:.3g}"
                         f" / {chosen[-1]['conductive']:.3g} | {onset:.2g} | ~{paper:g} | "
                         f"{'agrees' if ok else 'differs'} |")
    ax.set(xscale="log", yscale="log", xlabel="Bi", ylabel="q_cond / q_s",
           title="Fig. 12 a, c: gamma_dot = 1e-2")
    ax.legend(fontsize=7)
    path = save_figure_atomic(fig, directory / "fig12_paper_bed.png")
    plt.close(fig)
    return lines + ["", f"![Fig. 12 a, c on the paper's bed]({path.name})", ""], data


def _log_rms_about_fit(x, y) -> float:
    """rms of log10 y about a quadratic in log10 x (NaN with fewer than 4 points)."""
    if len(x) < 4:
        return math.nan
    lx, ly = np.log10(x), np.log10(y)
    residual = ly - np.polyval(np.polyfit(lx, ly, 2), lx)
    return float(np.sqrt(np.mean(residual ** 2)))


def figure15(rows, directory: Path) -> tuple[list[str], dict]:
    """Fig. 15a: does the rescaling collapse phi = 0.50-0.64 onto one curve per side of phi_c?
    The scatter (rms of log10 q about a quadratic fit) before and after rescaling."""
    largest = {}  # one point per (phi, gamma_dot): the largest box run
    for r in rows:
        if not r["ordered"] and r["peclet"] == 0.01 and r["biot"] == 1e-4 \
                and r["phi"] != CRITICAL_VOLUME_FRACTION:
            key = (r["phi"], r["gamma_dot"])
            if key not in largest or r["lateral"] > largest[key]["lateral"]:
                largest[key] = r
    usable = sorted(largest.values(), key=lambda r: (r["phi"], r["gamma_dot"]))
    lines = ["#### Fig. 15a: rescaled q_cond (Bi = 1e-4, Pe = 0.01)", "",
             "x = gamma_dot / |phi - phi_c|^b, y = (q_cond/q_s) / |phi - phi_c|^a with a = 1/3, "
             "b = 7/5, phi_c = 0.613 (the paper gives the exponents, not the axes: assumed). "
             "Scatter: rms of log10 about a quadratic fit in log10, per side of phi_c.", "",
             "| side | phi values | points | scatter of q_cond vs gamma_dot | scatter of y vs x | "
             "verdict (collapse: scatter at least halved) |", "|---|---|---:|---:|---:|---|"]
    data = {}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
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
        collapses = math.isfinite(after) and after <= 0.5 * before
        data[side] = {"scatter_before": before, "scatter_after": after, "phi": phis}
        verdict = ("collapses" if collapses else "does not collapse") \
            if math.isfinite(after) and len(phis) > 1 else "too few phi"
        lines.append(f"| {side} | {', '.join(f'{phi:g}' for phi in phis)} | {len(chosen)} | "
                     f"{before:.2f} | {after:.2f} | {verdict} |")
        for phi in phis:
            mask = np.array([r["phi"] == phi for r in chosen])
            axes[0].loglog(gamma[mask], flux[mask], "o-", label=f"phi = {phi:g}")
            axes[1].loglog(x[mask], y[mask], "o", label=f"phi = {phi:g}")
    axes[0].set(xlabel="gamma_dot", ylabel="q_cond / q_s", title="as measured")
    axes[1].set(xlabel="gamma_dot / |phi - phi_c|^b", ylabel="(q_cond/q_s) / |phi - phi_c|^a",
                title="Fig. 15a rescaling")
    for ax in axes:
        ax.legend(fontsize=7)
    path = save_figure_atomic(fig, directory / "fig15_paper_bed.png")
    plt.close(fig)
    return lines + ["", f"![Fig. 15a on the paper's bed]({path.name})", ""], data


def _g(fit) -> str:
    return f"{fit.morphology:.3g} [{fit.low:.3g}, {fit.high:.3g}]"


def figure56(rows, directory: Path) -> tuple[list[str], dict]:
    """Figs. 5 and 6: the mean profile theta(y*) = T - T_f over B and g* (Eq. 36, the paper's
    exponent convention, end values held at A and C) fitted to all 13 bins and without the two
    edge bins (how much g* rests on them)."""
    lines = ["#### Figs. 5, 6: mean temperature profile and g* at gamma_dot = 1e-3, phi = 0.64",
             "", "| figure | Pe | Bi | box | g* [interval] (all bins) | g* (edge bins left out) | "
             "paper g* | "
             "theta at the 13 bins [K] |", "|---|---:|---:|---|---:|---:|---:|---|"]
    data = {}
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for name, (peclet, biot, paper) in PAPER_MORPHOLOGY.items():
        chosen = [r for r in rows if r["phi"] == 0.64 and r["gamma_dot"] == 1e-3
                  and r["peclet"] == peclet and r["biot"] == biot and not r["ordered"]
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
        data[name] = {"paper": paper, "y_star": y.tolist(), "theta": theta.tolist(),
                      **{f"g_{label}": {"morphology": fit.morphology, "low": fit.low,
                                        "high": fit.high} for label, fit in fits.items()}}
        ax.plot(y, theta, "o-", label=f"{name}: Pe = {peclet:g}, Bi = {biot:g}")
        lines.append(f"| {name} | {peclet:g} | {biot:g} | {row['lateral']} x 15 x "
                     f"{row['lateral']} | {_g(fits['all'])} | {_g(fits['inner'])} | {paper:g} | "
                     + ", ".join(f"{t:.1f}" for t in theta) + " |")
    ax.set(xlabel="y* (region B)", ylabel="theta = T - T_f [K]",
           title="Figs. 5, 6: gamma_dot = 1e-3, phi = 0.64")
    ax.legend(fontsize=7)
    path = save_figure_atomic(fig, directory / "fig56_paper_bed.png")
    plt.close(fig)
    return lines + ["", f"![Figs. 5, 6 on the paper's bed]({path.name})", ""], data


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


def section(context) -> list[str]:
    """The section of the coupled_bed stage: quick mode reports the reference runs, full mode
    runs (or resumes) the grids."""
    directory = context.directory / "paper_bed"
    rows = {name: load_rows(name, directory / "sweeps" / name, run=context.full,
                            progress=context.progress) for name in PAPER_GRIDS}
    unique = {}  # a point shared by two grids (the same parameters) is listed once
    for row in (row for name in PAPER_GRIDS for row in rows[name]):
        unique.setdefault((row["phi"], row["gamma_dot"], row["peclet"], row["biot"],
                           row["lateral"]), row)
    every = list(unique.values())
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
    fig9_lines, fig9 = figure9([r for name in ("fig9_paper", "fig9b_paper", "fig9a_stiff_paper")
                                for r in rows[name]], directory)
    fig14_lines, fig14 = figure14(rows["fig14_paper"] + rows["fig14d_paper"], directory)
    fig12_lines, fig12 = figure12(rows["fig12_paper"] + rows["fig14_paper"]
                                  + rows["fig14d_paper"], directory)
    fig15_lines, fig15 = figure15(every, directory)
    fig56_lines, fig56 = figure56(every, directory)
    lines += (fig56_lines + fig9_lines + fig12_lines + fig14_lines + fig15_lines
              + box_size(every))
    lines += ["#### Every point with its structure", ""] + _structure_table(every)
    lines += ["", f"CPU time of these points: {sum(r['cpu_s'] for r in every):.0f} s; largest "
                  f"energy residual {max(abs(r['residual']) for r in every):.1e}.", ""]
    table = [{key: value for key, value in row.items() if key not in ("case", "profile")}
             for row in every]
    write_json_atomic(directory / "paper_bed.json", {"rows": table, "fig9": fig9,
                                                     "fig12": fig12, "fig14": fig14,
                                                     "fig15": fig15, "fig56": fig56})
    return lines


def ship(sweeps: Path, *, commit: str, command: str) -> None:
    """Copy finished sweep points from ``sweeps/<grid>/points`` into the reference runs with a
    provenance file (used once per batch of reference runs, by hand)."""
    for name in PAPER_GRIDS:
        source = sweeps / name / "points"
        if not source.is_dir():
            continue
        keys = {point.key for point in load_grid(GRIDS / f"{name}.toml")[1]}
        target = REFERENCE_RUNS / name / "points"
        target.mkdir(parents=True, exist_ok=True)
        cpu = 0.0
        for path in sorted(source.glob("*.json")):
            if path.stem not in keys:  # a point of an earlier version of the grid
                continue
            stored = json.loads(path.read_text())
            result = stored["result"]
            # points of this session's first sweeps (before the one sampling pipeline) name
            # the midpoint-rule flux differently; their conductive_flux is region B's already
            if "conductive_midpoint_flux" in result:
                result["conductive_flux_midpoint"] = result.pop("conductive_midpoint_flux")
                result.setdefault("contact_rule", "both_in_region")
            cpu += point_cpu(stored["result"])
            write_json_atomic(target / path.name, stored)
        progress = REFERENCE_RUNS / name / "in_progress"
        shutil.rmtree(progress, ignore_errors=True)  # the project's own folder, rewritten
        for path in sorted((sweeps / name / "runs").glob("*/checkpoint.npz")):
            if path.parent.name in keys and not (target / f"{path.parent.name}.json").exists():
                progress.mkdir(exist_ok=True)
                shutil.copyfile(path, progress / f"{path.parent.name}.npz")
        write_json_atomic(REFERENCE_RUNS / name / "provenance.json", {
            "grid": f"coupling/grids/{name}.toml", "command": command, "commit": commit,
            "points": len(list(target.glob("*.json"))), "of": len(keys), "cpu_s": cpu,
            "machine": "2 cores, shared with other jobs (wall times are not comparable)"})
