"""``./Allrun sheared_bed``: the low-Bi (Fig. 5) and high-Bi (Fig. 6) beds with fitted g*.

Forgber et al. (2017) Sect. 3.3.1-3.3.2: phi = 0.64, Pe = 0.01, Bi = 1e-4 (linear profile,
paper g* = 1500) and Pe = 100, Bi = 2 (fin profile, paper g* = 0.5), at gamma_dot = 1e-3 in the
paper. Here gamma_dot = 1e-1 and 1e-2 in both engines, and the paper's 1e-3 for the 6 x 6
LIGGGHTS beds (the gamma_dot study below), to show whether the profile changes with gamma_dot
(it does: liggghts/README.md). LIGGGHTS with rough-wall shear (no
Lees-Edwards in this build; the LIGGGHTS beds run on the coupling's one loop with lumped
particles, coupling.lumped). Quick mode (133 s measured, LAMMPS included): 4 x 15 x 4 d_p
beds (too narrow for Fig. 6: its g* comes out about 2x the 6 x 6 value), both gamma_dots for
Fig. 5, gamma_dot = 1e-1 for Fig. 6; full mode (~40 min): 6 x 15 x 6 d_p, both gamma_dots for
both figures, longer averages, plus ~40 min for the two 1e-3 runs. SHEARED_BED_REUSE=1 reuses
stored results made from the same case (results are written atomically, one JSON per run).

gamma_dot study (issue 4 item 6): full mode also runs the paper's gamma_dot = 1e-3 for both
figures on the 6 x 6 LIGGGHTS bed (liggghts.rate_study: 60 strain units = 2.4e6 DEM steps for
Fig. 5, 120 for Fig. 6, ~13 min per 60 on one core, started from the 1e-2 run's measured mean
profile and sampled from the start so the settling is measured) and stores the 1e-1, 1e-2 and 1e-3 results in
``rate_study/``; quick mode reads those stored runs and reports the same comparison (profile
differences in standard errors, g* per gamma_dot, settling) without rerunning them.
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from liggghts.case import ShearedBedCase, figure_spec  # noqa: E402
from liggghts.lammps_bed import lammps_available, run_lees_edwards  # noqa: E402
from coupling.lumped import measure_lumped_point  # noqa: E402
from liggghts.measure import analytic_curve, morphology_fits  # noqa: E402
from liggghts.rate_study import (continued, cooling_ratio, relaxation_fit,  # noqa: E402
                                 run_from_profile, settled, window_profiles)
from pyutils.bed_sampling import upgrade  # noqa: E402
from pyutils.io import save_figure_atomic, write_json_atomic  # noqa: E402
from stages import plans  # noqa: E402
from stages.allrun import StageContext  # noqa: E402

#: the paper's Figs. 5 and 6 (Pe, Bi, initial profile, paper g*) from liggghts/cases/*.toml
FIGURES = {name: figure_spec(name) for name in ("fig5_low_biot", "fig6_high_biot")}


def _plan(full: bool):
    """(lateral size in d_p, [(figure, engine, gamma_dot, settle strain, average strain)]),
    from ``stages/plans/sheared_bed.toml`` (what each entry is for is said there)."""
    settings = plans.plan("sheared_bed", full)
    return settings["lateral"], [(run["figure"], run["engine"], run["gamma_dot"],
                                  run["settle"], run["average"]) for run in settings["runs"]]


def run(context) -> str:
    lateral, plan = _plan(context.full)
    have_lammps = lammps_available()
    if not have_lammps:
        context.progress("no LAMMPS interpreter (set LAMMPS_PYTHON): Lees-Edwards runs skipped")
    results = {}
    for name, engine, gamma_dot, settle, average in plan:
        if engine == "lammps" and not have_lammps:
            continue
        spec = dict(FIGURES[name])
        paper_g = spec.pop("paper_g")
        case = ShearedBedCase(volume_fraction=0.64, shear_rate_dimensionless=gamma_dot,
                              length_ratio=lateral, width_ratio=lateral, **spec)
        key = f"{name}_{engine}_gd{gamma_dot:g}"
        context.progress(f"{key}: {case.bed_particle_count} spheres, "
                         f"{(settle + average) * case.steps_per_strain:.0f} steps")
        folder = context.directory / "runs" / key
        stored = _reusable(context.directory / f"{key}.json", case, engine)
        if stored is not None:
            context.progress(f"{key}: reusing the stored result (SHEARED_BED_REUSE=1)")
            results[key] = stored
            continue
        if engine == "liggghts":
            # the one loop with lumped particles (coupling.lumped): issue 4's point
            result = measure_lumped_point(case, folder, settle_strain=settle,
                                          average_strain=average, progress=context.progress)
            result["engine"] = "LIGGGHTS rough walls"
        else:
            result = run_lees_edwards(case, folder, settle_strain=settle,
                                      average_strain=average)
        result["paper_morphology"] = paper_g
        results[key] = result
        write_json_atomic(context.directory / f"{key}.json", result)
    study = _rate_study(context, results)
    return _report(context, results, study)


#: gamma_dot study: 6 x 15 x 6 d_p, LIGGGHTS rough walls, strain sampled at gamma_dot = 1e-3
#: per figure (stages/plans/sheared_bed.toml, [rate_study], says why these)
RATE_STUDY_STRAIN = dict(plans.load("sheared_bed")["rate_study"]["strain"])
#: the gamma_dot study's full-mode results (1e-1, 1e-2, 1e-3; Fig. 6 at 1e-3 continued once),
#: stored with the code so that quick mode can report them from a fresh checkout; a full run
#: writes its own into results/sheared_bed/rate_study/, which quick mode then prefers
REFERENCE_RUNS = Path(__file__).resolve().parent.parent / "liggghts" / "reference_runs"


def _rate_study(context, results) -> dict:
    """{figure: {gamma_dot: result}} for the 6 x 6 LIGGGHTS beds at 1e-1, 1e-2, 1e-3.

    Full mode runs gamma_dot = 1e-3 (liggghts.rate_study) from this run's 1e-2 profile and
    stores all three in ``rate_study/``; quick mode only reads what a full run stored there
    (a few s; the section says so), so it stays a few minutes.
    """
    folder = context.directory / "rate_study"
    if not context.full and not any(folder.glob("*.json")):
        folder = REFERENCE_RUNS  # a fresh checkout: the runs stored with the code
    study = {}
    for figure in FIGURES:
        stored = {}
        if context.full:
            spec = dict(FIGURES[figure])
            paper_g = spec.pop("paper_g")
            for gamma_dot in (1e-1, 1e-2):
                key = f"{figure}_liggghts_gd{gamma_dot:g}"
                if key in results:
                    stored[gamma_dot] = results[key]
                    write_json_atomic(folder / f"{key}.json", results[key])
            if 1e-2 in stored:
                case = ShearedBedCase(volume_fraction=0.64, shear_rate_dimensionless=1e-3,
                                      length_ratio=6, width_ratio=6, **spec)
                key = f"{figure}_liggghts_gd0.001"
                reuse = _reusable(folder / f"{key}.json", case, "liggghts")
                if reuse is None:
                    strain = RATE_STUDY_STRAIN[figure]
                    context.progress(f"{key}: {strain * case.steps_per_strain:.0f} "
                                     "steps from the 1e-2 profile")
                    reuse = run_from_profile(case, folder / "runs" / key, stored[1e-2],
                                             strain=strain, wall_budget=7200.0,
                                             out_json=folder / f"{key}.json",
                                             extra={"paper_morphology": paper_g})
                stored[1e-3] = reuse
        else:
            for path in sorted(folder.glob(f"{figure}_liggghts_gd*.json")):
                if path.stem.endswith("_cont"):
                    continue
                # stored runs predate the region-B contact rule: upgrade labels them
                result = upgrade(json.loads(path.read_text()))
                continuation = path.with_name(f"{path.stem}_cont.json")
                if continuation.is_file():  # a run continued from its end profile
                    result = continued(result, upgrade(json.loads(continuation.read_text())))
                stored[result["case"]["shear_rate_dimensionless"]] = result
        if stored:
            study[figure] = dict(sorted(stored.items(), reverse=True))
    return study


def _centre_velocity(result: dict) -> float:
    """Mean v_x at mid-height over the wall speed: the plug's speed when the shear localises
    at the walls (0 for symmetric slip)."""
    v = result["velocity"]
    return float(np.interp(0.5 * (v["y"][0] + v["y"][-1]), v["y"], v["mean"])
                 / result["derived"]["wall_speed"])


def _spread(result: dict) -> str:
    """' [low-high]': g* of each quarter of the averaged strain (rate_study.settled)."""
    spread = result.get("fit", {}).get("paper", {}).get("quarter_spread")
    return f" [{spread[0]:.3g}-{spread[1]:.3g}]" if spread else ""


def _profile_difference(a: dict, b: dict) -> tuple[float, float, float, float]:
    """(rms [K], signed max [K], max / combined sigma, chi2 per bin) of theta_a - theta_b."""
    difference = np.array(a["theta"]) - np.array(b["theta"])
    sigma = np.hypot(a["standard_error"], b["standard_error"])
    worst = int(np.argmax(np.abs(difference)))
    return (float(np.sqrt(np.mean(difference ** 2))), float(difference[worst]),
            float(abs(difference[worst]) / sigma[worst]),
            float(np.mean((difference / sigma) ** 2)))


def _rate_report(context, study) -> list[str]:

    if not study:
        return ["", "gamma_dot study: no stored 6 x 6 runs in rate_study/ (run "
                "`./Allrun sheared_bed --full` once)."]
    lattice = not context.full  # the shipped runs predate the amorphous start (issue 10)
    lines = ["", "### gamma_dot study (paper: 1e-3), 6 x 15 x 6 d_p, LIGGGHTS rough walls",
             "", *(["**These stored runs started from the old lattice, which crystallises at "
                    "gamma_dot <= 1e-2, and used the midpoint contact rule: they describe that "
                    "bed, not the paper's (liggghts/README.md). The paper's figures on the "
                    "paper's bed are in the coupled_bed section.**", ""] if lattice else []),
             ("Run in full mode" if context.full else "Stored full-mode runs, read from "
                  "rate_study/ or, in a fresh checkout, liggghts/reference_runs/ (quick mode "
                  "does not rerun them)")
             + ". gamma_dot = 1e-3 starts region B from the 1e-2 run's measured mean profile "
             "and is sampled from the start; 'settling' compares the mean profile of the "
             "first and last quarter of that run (the drift away from the 1e-2 start). "
             "Differences in K (T_top - T_bot = 100 K); sigma = combined batch-means "
             "standard error per bin; chi2/bin = mean of (difference / sigma)^2 over the 13 "
             "bins of B. g* brackets: the fit to each quarter of the averaged strain (the "
             "spread that slow fluctuations leave; batch means of a few strain units "
             "understate it). A run continued from its own end profile (rate_study, "
             "*_cont.json) is shown as one run on one strain axis.", "",
             "| figure | gamma_dot | steps | strain averaged | q_cond/q_s | q_total/q_s | "
             "upper-half cooling / flux | velocity slope / gamma | centre v_x / wall speed | "
             "g* paper conv. | g* free ends | g* in paper |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]

    study = {figure: {gamma_dot: (settled(r) if "profile_series" in r else r)
                      for gamma_dot, r in runs.items()} for figure, runs in study.items()}
    for figure, runs in study.items():
        for gamma_dot, r in runs.items():
            fit = morphology_fits(r["profile"], r["case"]["biot"])
            strain = r["strain"]
            span = r.get("averaged_strain", (strain[r["steady_start_sample"]], strain[-1]))
            lines.append(
                f"| {figure} | {gamma_dot:g} | {r['steps']:.3g} | "
                f"{span[0]:.0f}-{span[1]:.0f} | "
                f"{r['conductive_flux']['mean']:.3f} ± "
                f"{r['conductive_flux']['standard_error']:.3f} | "
                f"{r['total_flux']['mean']:.3f} ± {r['total_flux']['standard_error']:.3f} | "
                f"{cooling_ratio(r):.3g} | "
                f"{r['velocity']['slope_over_shear_rate']:.2f} | "
                f"{_centre_velocity(r):+.2f} | "
                f"{fit['paper']['morphology']:.3g}{_spread(r)} | "
                f"{fit['paper_free_ends']['morphology']:.3g} "
                f"| {r.get('paper_morphology', FIGURES[figure]['paper_g']):g} |")
    lines += ["", "| figure | comparison | rms [K] | max [K] | max / sigma | chi2/bin |",
              "|---|---|---|---|---|---|"]
    for figure, runs in study.items():
        rates = list(runs)
        for soft, stiff in zip(rates, rates[1:]):
            rms, worst, ratio, chi2 = _profile_difference(runs[soft]["profile"],
                                                          runs[stiff]["profile"])
            lines.append(f"| {figure} | {soft:g} vs {stiff:g} | {rms:.2f} | {worst:+.2f} | "
                         f"{ratio:.1f} | {chi2:.1f} |")
        slow = runs.get(1e-3)
        if slow is not None and "profile_series" in slow:
            windows = window_profiles(slow, 4)
            for first, last in ((0, 3), (2, 3)):
                a, b = windows[first], windows[last]
                rms, worst, ratio, chi2 = _profile_difference(b, a)
                lines.append(f"| {figure} | settling at 1e-3: strain {b['strain'][0]:.0f}-"
                             f"{b['strain'][1]:.0f} vs {a['strain'][0]:.0f}-"
                             f"{a['strain'][1]:.0f} | {rms:.2f} | {worst:+.2f} | "
                             f"{ratio:.1f} | {chi2:.1f} |")
            relax = relaxation_fit(slow)
            if relax["tau"] > 0.5 * (slow["strain"][-1] - relax["strain_range"][0]) * 10:
                lines.append(f"| {figure} | 1e-3 extrapolation: no decay resolved (best "
                             f"tau = {relax['tau']:.3g} strain: a steady drift; not settled) "
                             "| | | | |")
                continue
            extrapolated = {"theta": relax["theta_inf"],
                            "standard_error": slow["profile"]["standard_error"]}
            rms, worst, ratio, chi2 = _profile_difference(extrapolated, slow["profile"])
            lines.append(f"| {figure} | 1e-3 extrapolated (one exponential, tau = "
                         f"{relax['tau']:.3g} strain) vs its second-half mean | {rms:.2f} | "
                         f"{worst:+.2f} | {ratio:.1f} | {chi2:.1f} |")
    path = _plot_rate_study(context.directory / "rate_study_profiles.png", study)
    lines += ["", f"![gamma_dot study]({context.relative(path)})"]
    return lines


def _plot_rate_study(path, study):
    fig, axes = plt.subplots(1, len(study), figsize=(5 * len(study), 4), squeeze=False)
    for ax, (figure, runs) in zip(axes[0], study.items()):
        for index, (gamma_dot, r) in enumerate(runs.items()):
            p = r["profile"]
            ax.errorbar(p["theta"], p["y_star"], xerr=p["standard_error"], fmt="o-", ms=3,
                        lw=0.8, color=f"C{index}", label=f"gamma_dot = {gamma_dot:g}")
        ax.set_xlabel("theta = T - T_f [K]")
        ax.set_ylabel("y* (region B)")
        ax.set_title(f"{figure.replace('_', ' ')}, 6 x 15 x 6, walls")
        ax.legend(fontsize=7)
    return save_figure_atomic(fig, path)


def _reusable(path, case: ShearedBedCase, engine: str):
    """The stored result at ``path`` if SHEARED_BED_REUSE=1 and it was made from the same case
    (the wall fields do not matter to the Lees-Edwards engine)."""
    if os.environ.get("SHEARED_BED_REUSE") != "1" or not path.exists():
        return None
    stored = json.loads(path.read_text())
    wanted = case.to_dict()
    if engine == "lammps":
        for name in ("wall_spacing_ratio", "wall_roughness"):
            wanted.pop(name, None)
            stored["case"].pop(name, None)
    return stored if stored["case"] == wanted else None


def _report(context, results, study=None) -> str:
    for result in results.values():  # (re)fit from the stored profile: old results gain new fits
        result["fit"] = morphology_fits(result["profile"], result["case"]["biot"])
    lines = ["LIGGGHTS 3.8 with rough-wall shear (default) and, where available, LAMMPS with Lees-Edwards shear; lumped particle temperatures; region B between "
             "the held layers A (top, T_top = 400 K) and C (bottom, T_bot = 300 K); fluid at "
             "T_f = 350 K. g* fitted to the mean profile with Eq. 36 as printed ('paper', "
             "exp(Bi g* y*)) and with the exact root of Eq. 30 ('exact', exp(sqrt(Bi g*) y*)), "
             "end values held at T_bot/T_top (as in the paper) or fitted too ('free ends': "
             "insensitive to temperature jumps at the edges of B). Brackets: 1-sigma range "
             "from the statistical errors of the profile only.",
             "", "| run | spheres | gamma_dot | q_cond/q_s | q_conv/q_s | g* paper conv. | "
             "g* paper conv., free ends | g* exact | g* in paper | velocity slope / gamma | "
             "steady from strain | B energy residual / P_A | wall s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for key, r in results.items():
        fit = r["fit"]["paper"]
        free = r["fit"]["paper_free_ends"]
        exact = r["fit"]["exact"]
        lines.append(
            f"| {key} | {r['particles']} | {r['case']['shear_rate_dimensionless']:g} | "
            f"{r['conductive_flux']['mean']:.3f} ± {r['conductive_flux']['standard_error']:.3f} | "
            f"{r['convective_flux']['mean']:.3f} ± {r['convective_flux']['standard_error']:.3f} | "
            f"{fit['morphology']:.3g} [{fit['low']:.3g}, {fit['high']:.3g}] | "
            f"{free['morphology']:.3g} [{free['low']:.3g}, {free['high']:.3g}] | "
            f"{exact['morphology']:.3g} | {r['paper_morphology']:g} | "
            f"{r['velocity']['slope_over_shear_rate']:.2f} | "
            f"{r['strain'][r['steady_start_sample']]:.0f} | "
            f"{r['energy_balance_b']['relative_residual']:+.3f}"
            f"{'' if r['energy_balance_b']['closed'] else ' (open)'} | {r['wall_time_s']:.0f} |")
    lines.append("")
    for figure in FIGURES:
        chosen = {k: r for k, r in results.items() if k.startswith(figure)}
        if not chosen:  # no run of this figure in the plan: no empty picture in the report
            continue
        path = _plot_profiles(context.directory / f"{figure}_profile.png", figure, chosen)
        lines.append(f"![{figure}]({context.relative(path)})")
    path = _plot_velocity(context.directory / "velocity_profiles.png", results)
    lines.append(f"![velocity]({context.relative(path)})")
    lines += ["", "Notes: with rough walls the velocity slope in region B differs from the "
              "nominal shear rate (slip, and shear localisation at the stiffer gamma_dot); this "
              "LIGGGHTS build cannot apply Lees-Edwards shear (triclinic boxes lose periodic "
              "contacts), LAMMPS can. The 'boundary' flux is the heat the clamps feed into A "
              "and take out of C per cross-section (exact ledger); for a uniform flux (Fig. 5, "
              "walls) it must equal the volume average of Eqs. 9+10. In the periodic "
              "Lees-Edwards box A and C touch across the boundary, so it does not apply there.",
              "", "| run | total flux/q_s (Eqs. 9+10) | boundary flux/q_s (ledger) |",
              "|---|---|---|"]
    for key, r in results.items():
        lines.append(f"| {key} | {r['total_flux']['mean']:.3f} ± "
                     f"{r['total_flux']['standard_error']:.3f} | {r['boundary_flux']:.3f} |")
    lines += ["", "Does the mean profile change with gamma_dot? Differences of theta(y*) between "
              "gamma_dot = 1e-1 and 1e-2 (same figure, same engine), in K (T_top - T_bot = "
              "100 K), with the largest difference in units of its combined standard error.",
              "", "| figure, engine | rms difference [K] | max difference [K] | max / sigma |",
              "|---|---|---|---|"]
    for figure in FIGURES:
        for engine in ("liggghts", "lammps"):
            soft = results.get(f"{figure}_{engine}_gd0.1")
            stiff = results.get(f"{figure}_{engine}_gd0.01")
            if soft is None or stiff is None:
                continue
            difference = np.array(soft["profile"]["theta"]) - np.array(stiff["profile"]["theta"])
            sigma = np.hypot(soft["profile"]["standard_error"], stiff["profile"]["standard_error"])
            worst = int(np.argmax(np.abs(difference)))
            lines.append(f"| {figure}, {engine} | {np.sqrt(np.mean(difference ** 2)):.2f} | "
                         f"{difference[worst]:+.2f} | {abs(difference[worst]) / sigma[worst]:.1f} |")
    if study is not None:
        lines += _rate_report(context, study)
    return "\n".join(lines) + "\n"


def _plot_profiles(path, figure, results):
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for index, (key, r) in enumerate(results.items()):
        p = r["profile"]
        colour = f"C{index}"
        engine = "LAMMPS LE" if "lammps" in key else "LIGGGHTS walls"
        ax.errorbar(p["theta"], p["y_star"], xerr=p["standard_error"], fmt="os"[index % 2],
                    color=colour, ms=4,
                    label=f"{engine}, gamma_dot = {r['case']['shear_rate_dimensionless']:g}")
        g = r["fit"]["paper"]["morphology"]
        y, theta = analytic_curve(r, g)
        ax.plot(theta, y, "-", color=colour, lw=1, label=f"Eq. 36 fit, g* = {g:.3g}")
        free = r["fit"]["paper_free_ends"]
        y, theta = analytic_curve(r, free["morphology"],
                                  ends=(free["theta_bottom"], free["theta_top"]))
        ax.plot(theta, y, ":", color=colour, lw=1.5,
                label=f"free ends, g* = {free['morphology']:.3g}")
    if results:
        r = next(iter(results.values()))
        y, theta = analytic_curve(r, r["paper_morphology"])
        ax.plot(theta, y, "k--", label=f"Eq. 36, paper g* = {r['paper_morphology']:g}")
    ax.set_xlabel("theta = T - T_f [K]")
    ax.set_ylabel("y* = y / d_p (region B)")
    ax.set_title(figure.replace("_", " "))
    ax.legend(fontsize=7)
    return save_figure_atomic(fig, path)


def _plot_velocity(path, results):
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for index, (key, r) in enumerate(results.items()):
        v = r["velocity"]
        speed = r["derived"]["wall_speed"]
        ax.plot(np.array(v["mean"]) / speed, v["y"], "o-", ms=3, color=f"C{index}", label=key)
    if results:
        r = next(iter(results.values()))
        y = np.array(r["velocity"]["y"])
        mid = 0.5 * (y[0] + y[-1])
        ax.plot((y - mid) / (y[-1] - mid), y, "k--", label="linear (homogeneous shear)")
    ax.set_xlabel("v_x / wall speed")
    ax.set_ylabel("y [d_p]")
    ax.legend(fontsize=6)
    return save_figure_atomic(fig, path)


def rerender(directory) -> str:
    """Rebuild the section from the JSON results in ``directory`` (no runs)."""
    directory = Path(directory)
    results = {path.stem: json.loads(path.read_text())
               for path in sorted(directory.glob("fig*.json"))}
    context = StageContext("sheared_bed", directory, directory.parent, True)
    reader = StageContext("sheared_bed", directory, directory.parent, False)  # reads only
    return _report(context, results, _rate_study(reader, {}))


if __name__ == "__main__":
    print(rerender(sys.argv[1]))
