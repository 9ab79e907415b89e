"""``./Allrun sheared_bed``: the low-Bi (Fig. 5) and high-Bi (Fig. 6) beds with fitted g*.

Forgber et al. (2017) Sect. 3.3.1-3.3.2: phi = 0.64, Pe = 0.01, Bi = 1e-4 (linear profile,
paper g* = 1500) and Pe = 100, Bi = 2 (fin profile, paper g* = 0.5), at gamma_dot = 1e-3 in the
paper. Here the stiffest gamma_dots this 2-core machine affords, 1e-1 and 1e-2, both measured
to show whether the profile changes with gamma_dot. LIGGGHTS with rough-wall shear (no
Lees-Edwards in this build). Quick mode: 4 x 15 x 4 d_p beds; full mode: 8 x 15 x 8 d_p and
longer averages.
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from liggghts.case import ShearedBedCase  # noqa: E402
from liggghts.measure import analytic_curve, measure_point  # noqa: E402
from pyutils.io import save_figure_atomic, write_json_atomic  # noqa: E402

FIGURES = {
    "fig5_low_biot": dict(peclet=0.01, biot=1e-4, initial_profile="linear", paper_g=1500.0),
    "fig6_high_biot": dict(peclet=100.0, biot=2.0, initial_profile="fin", paper_g=0.5),
}


def _plan(full: bool):
    lateral = 8 if full else 4
    # (gamma_dot, settle strain, average strain); Fig. 6 relaxes on (2/3) Pi = 33 strain units
    if full:
        return lateral, {1e-1: (80.0, 160.0), 1e-2: (60.0, 80.0)}
    return lateral, {1e-1: (50.0, 60.0), 1e-2: (25.0, 20.0)}


def run(context) -> str:
    lateral, plan = _plan(context.full)
    results = {}
    for name, spec in FIGURES.items():
        spec = dict(spec)
        paper_g = spec.pop("paper_g")
        for gamma_dot, (settle, average) in plan.items():
            case = ShearedBedCase(volume_fraction=0.64, shear_rate_dimensionless=gamma_dot,
                                  length_ratio=lateral, width_ratio=lateral, **spec)
            key = f"{name}_gd{gamma_dot:g}"
            context.progress(f"{key}: {case.bed_particle_count} spheres, "
                             f"{(settle + average) * case.steps_per_strain:.0f} steps")
            result = measure_point(case, context.directory / "runs" / key, settle_strain=settle,
                                   average_strain=average, progress=context.progress)
            result["paper_morphology"] = paper_g
            results[key] = result
            write_json_atomic(context.directory / f"{key}.json", result)
    return _report(context, results)


def _report(context, results) -> str:
    lines = ["LIGGGHTS 3.8, rough-wall shear, lumped particle temperatures; region B between "
             "the held layers A (top, T_top = 400 K) and C (bottom, T_bot = 300 K); fluid at "
             "T_f = 350 K. g* fitted to the mean profile with Eq. 36 as printed ('paper', "
             "exp(Bi g* y*)) and with the exact root of Eq. 30 ('exact', exp(sqrt(Bi g*) y*)).",
             "", "| run | spheres | gamma_dot | q_cond/q_s | q_conv/q_s | g* paper conv. | "
             "g* exact | g* in paper | velocity slope / gamma | B energy residual / P_A | "
             "wall s |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for key, r in results.items():
        fit = r["fit"]["paper"]
        exact = r["fit"]["exact"]
        lines.append(
            f"| {key} | {r['particles']} | {r['case']['shear_rate_dimensionless']:g} | "
            f"{r['conductive_flux']['mean']:.3f} ± {r['conductive_flux']['standard_error']:.3f} | "
            f"{r['convective_flux']['mean']:.3f} ± {r['convective_flux']['standard_error']:.3f} | "
            f"{fit['morphology']:.3g} [{fit['low']:.3g}, {fit['high']:.3g}] | "
            f"{exact['morphology']:.3g} | {r['paper_morphology']:g} | "
            f"{r['velocity']['slope_over_shear_rate']:.2f} | "
            f"{r['energy_balance_b']['relative_residual']:+.3f} | {r['wall_time_s']:.0f} |")
    lines.append("")
    for figure in FIGURES:
        chosen = {k: r for k, r in results.items() if k.startswith(figure)}
        path = _plot_profiles(context.directory / f"{figure}_profile.png", figure, chosen)
        lines.append(f"![{figure}]({context.relative(path)})")
    path = _plot_velocity(context.directory / "velocity_profiles.png", results)
    lines.append(f"![velocity]({context.relative(path)})")
    lines += ["", "Notes: the velocity slope in region B is below the nominal shear rate "
              "(slip and shear localisation at the rough walls); this LIGGGHTS build cannot "
              "apply Lees-Edwards shear (triclinic boxes lose periodic contacts)."]
    return "\n".join(lines) + "\n"


def _plot_profiles(path, figure, results):
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for index, (key, r) in enumerate(results.items()):
        p = r["profile"]
        colour = f"C{index}"
        ax.errorbar(p["theta"], p["y_star"], xerr=p["standard_error"], fmt="o", color=colour,
                    label=f"LIGGGHTS, gamma_dot = {r['case']['shear_rate_dimensionless']:g}")
        g = r["fit"]["paper"]["morphology"]
        y, theta = analytic_curve(r, g)
        ax.plot(theta, y, "-", color=colour, label=f"Eq. 36 fit, g* = {g:.3g}")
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
