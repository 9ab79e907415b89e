"""``./Allrun sheared_bed``: the low-Bi (Fig. 5) and high-Bi (Fig. 6) beds with fitted g*.

Forgber et al. (2017) Sect. 3.3.1-3.3.2: phi = 0.64, Pe = 0.01, Bi = 1e-4 (linear profile,
paper g* = 1500) and Pe = 100, Bi = 2 (fin profile, paper g* = 0.5), at gamma_dot = 1e-3 in the
paper. Here gamma_dot = 1e-2 (the stiffest this 2-core machine affords) and 1e-1, both measured
to show whether the profile changes with gamma_dot. LIGGGHTS with rough-wall shear (no
Lees-Edwards in this build). Quick mode (133 s measured, LAMMPS included): 4 x 15 x 4 d_p
beds (too narrow for Fig. 6: its g* comes out about 2x the 6 x 6 value), both gamma_dots for
Fig. 5, gamma_dot = 1e-1 for Fig. 6; full mode (~40 min): 6 x 15 x 6 d_p, both gamma_dots for
both figures, longer averages. SHEARED_BED_REUSE=1 reuses stored results made from the same
case (results are written atomically, one JSON per run).
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from liggghts.case import ShearedBedCase  # noqa: E402
from liggghts.lammps_bed import lammps_available, run_lees_edwards  # noqa: E402
from liggghts.measure import analytic_curve, measure_point, morphology_fits  # noqa: E402
from pyutils.io import save_figure_atomic, write_json_atomic  # noqa: E402

FIGURES = {
    "fig5_low_biot": dict(peclet=0.01, biot=1e-4, initial_profile="linear", paper_g=1500.0),
    "fig6_high_biot": dict(peclet=100.0, biot=2.0, initial_profile="fin", paper_g=0.5),
}


def _plan(full: bool):
    """(lateral size in d_p, [(figure, engine, gamma_dot, settle strain, average strain)]).

    Fig. 6 relaxes on the cooling time (2/3) Pi = 33 strain units, so it settles longest.
    Engines: "liggghts" (rough walls, the default) and "lammps" (Lees-Edwards, only when a
    LAMMPS interpreter is available, see liggghts.lammps_bed).
    """
    if full:
        return 6, [("fig5_low_biot", "liggghts", 1e-1, 40.0, 120.0),
                   ("fig5_low_biot", "liggghts", 1e-2, 20.0, 40.0),
                   ("fig6_high_biot", "liggghts", 1e-1, 100.0, 120.0),
                   ("fig6_high_biot", "liggghts", 1e-2, 60.0, 40.0),
                   ("fig5_low_biot", "lammps", 1e-1, 40.0, 120.0),
                   ("fig5_low_biot", "lammps", 1e-2, 20.0, 40.0),
                   ("fig6_high_biot", "lammps", 1e-1, 100.0, 120.0),
                   ("fig6_high_biot", "lammps", 1e-2, 60.0, 40.0)]
    return 4, [("fig5_low_biot", "liggghts", 1e-1, 30.0, 60.0),
               ("fig5_low_biot", "liggghts", 1e-2, 15.0, 20.0),
               ("fig6_high_biot", "liggghts", 1e-1, 100.0, 60.0),
               ("fig5_low_biot", "lammps", 1e-1, 30.0, 60.0),
               ("fig6_high_biot", "lammps", 1e-1, 100.0, 60.0)]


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
            result = measure_point(case, folder, settle_strain=settle, average_strain=average,
                                   progress=context.progress)
            result["engine"] = "LIGGGHTS rough walls"
        else:
            result = run_lees_edwards(case, folder, settle_strain=settle,
                                      average_strain=average)
        result["paper_morphology"] = paper_g
        results[key] = result
        write_json_atomic(context.directory / f"{key}.json", result)
    return _report(context, results)


def _reusable(path, case: ShearedBedCase, engine: str):
    """The stored result at ``path`` if SHEARED_BED_REUSE=1 and it was made from the same case
    (the wall fields do not matter to the Lees-Edwards engine)."""
    import json
    import os

    if os.environ.get("SHEARED_BED_REUSE") != "1" or not path.exists():
        return None
    stored = json.loads(path.read_text())
    wanted = case.to_dict()
    if engine == "lammps":
        for name in ("wall_spacing_ratio", "wall_roughness"):
            wanted.pop(name, None)
            stored["case"].pop(name, None)
    return stored if stored["case"] == wanted else None


def _report(context, results) -> str:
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
    import json
    from pathlib import Path

    from pyutils.allrun import StageContext

    directory = Path(directory)
    results = {path.stem: json.loads(path.read_text())
               for path in sorted(directory.glob("fig*.json"))}
    context = StageContext("sheared_bed", directory, directory.parent, True)
    return _report(context, results)


if __name__ == "__main__":
    import sys

    print(rerender(sys.argv[1]))
