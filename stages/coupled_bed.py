"""``./Allrun coupled_bed``: the coupled LIGGGHTS-parscale sheared bed (paper Sect. 2.3, 4).

Quick mode (a few minutes, one core):

1. Fig. 8-like pictures: phi = 0.64 at gamma_dot = 0.1 (the cheapest point: 400 DEM steps per
   strain; the paper shows gamma_dot = 1e-3), (Pe, Bi) = (0.01, 1e-5), (0.01, 25), (100, 1e-5),
   (100, 25), started uniform at T_f and sheared for a few strain units ("before the
   statistical steady state", as the paper's Fig. 8); bed coloured by surface temperature,
   cut-away with the radial profiles; VTK files of the particles (surface, centre, mean T).
2. The coupling-interval error: the same bed coupled every n = 1 ... 50 DEM steps against
   n = 1 (the DEM trajectory is the same for every n: temperatures do not move particles).
3. Lumped vs 1-D particles in the same bed: heat from A and conductive flux vs Bi and Pe,
   and the bed-level model recommendation built on it.

4. The paper's figures on the paper's bed (:mod:`stages.paper_bed`): quick mode reports the
   shipped reference runs; full mode runs or resumes the ``coupling/grids/*_paper.toml`` grids
   through :mod:`coupling.sweep`, each with its CPU time. (The older full-mode grids, not like
   for like with the paper's panels, were retired with ``stages/paper.py``.)
"""
from __future__ import annotations

import math
import os
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from coupling.bed import CoupledBed, CouplingOptions  # noqa: E402
from coupling.deck_examples import SCENES, run_example  # noqa: E402
from coupling.measure import reduce_snapshot  # noqa: E402
from coupling.output import save_snapshot, write_particles_vtk  # noqa: E402
from coupling.recommend import (INTERVAL_TOLERANCE, describe_table,  # noqa: E402
                                interval_reference, recommend_bed)
from liggghts.case import ShearedBedCase  # noqa: E402
from liggghts.lammps_bed import lammps_available  # noqa: E402
from pyutils.io import save_figure_atomic, write_json_atomic  # noqa: E402
from stages.lees_edwards_vs_walls import compare_shear  # noqa: E402
from stages import paper_bed  # noqa: E402
from stages.render import render_in_child  # noqa: E402
from stages import plans  # noqa: E402

_PLANS = plans.load("coupled_bed")  # stages/plans/coupled_bed.toml
#: (Pe, Bi) of the paper's Fig. 8 pictures
FIGURE8_POINTS = tuple(tuple(point) for point in _PLANS["figure8"]["points"])
#: DEM steps per exchange of the coupling-interval study
COUPLING_INTERVALS = tuple(_PLANS["coupling_interval"]["intervals"])


# ------------------------------------------------------------------------------ Fig. 8
def figure8(context, *, lateral: int, strain: float) -> tuple[list[str], dict]:
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    lines, data = [], {}
    images = []
    for peclet, biot in FIGURE8_POINTS:
        case = ShearedBedCase(volume_fraction=0.64, shear_rate_dimensionless=0.1,
                              peclet=peclet, biot=biot, initial_profile="uniform",
                              length_ratio=lateral, width_ratio=lateral)
        key = f"fig8_Pe{peclet:g}_Bi{biot:g}"
        folder = context.directory / "runs" / key
        steps = int(round(strain * case.steps_per_strain))
        context.progress(f"{key}: {case.bed_particle_count} bed spheres, {steps} steps")
        started = time.process_time()
        with CoupledBed(case, folder) as bed:
            bed.advance(steps)
            snap = bed.snapshot()
            ledger = bed.energy_ledger()
        cpu = time.process_time() - started
        vtk = write_particles_vtk(snap, context.directory / f"{key}.vtu")
        npz = save_snapshot(snap, folder / "snapshot.npz",
                            box_lengths=[case.box_length, case.box_height, case.box_width])
        image = render_in_child(npz, context.directory / f"{key}.png",
                                title=f"Pe = {peclet:g}, Bi = {biot:g}",
                                temperature_range=(case.temperature_bottom,
                                                   case.temperature_top))
        bed_rows = snap.types == 1
        gradient = snap.surface_temperature[bed_rows] - snap.mean_temperature[bed_rows]
        data[key] = {"peclet": peclet, "biot": biot, "steps": steps, "cpu_s": cpu,
                     "ledger": ledger,
                     "max_abs_surface_minus_mean_K": float(np.max(np.abs(gradient))),
                     "rms_surface_minus_mean_K": float(np.sqrt(np.mean(gradient ** 2)))}
        images.append((key, image, vtk))
    lines += ["### Fig. 8: beds before the statistical steady state", "",
              f"phi = 0.64, gamma_dot = 0.1, {lateral} x 15 x {lateral} d_p, started uniform at "
              f"T_f = 350 K, {strain:g} strain units, 10-node compact4 profiles, coupled every "
              "DEM step. Spheres: surface temperature; cut faces: the radial profile of each "
              "cut particle.", "",
              "| Pe | Bi | max abs(T_s - T_mean) [K] | rms [K] | energy residual / heat through A | CPU s |",
              "|---:|---:|---:|---:|---:|---:|"]
    for key, value in data.items():
        lines.append(f"| {value['peclet']:g} | {value['biot']:g} | "
                     f"{value['max_abs_surface_minus_mean_K']:.3g} | "
                     f"{value['rms_surface_minus_mean_K']:.3g} | "
                     f"{value['ledger']['residual'] / abs(value['ledger']['from_top']):.1e} | "
                     f"{value['cpu_s']:.0f} |")
    lines.append("")
    for key, image, vtk in images:
        lines.append(f"![{key}]({context.relative(image)})")
    lines += ["", "VTK (ParaView: Glyph by radius, colour by surface/centre/mean_temperature): "
              + ", ".join(f"`{context.relative(vtk)}`" for _, _, vtk in images), "",
              "As in the paper, intra-particle gradients appear at Pe = 100 (particles carry a "
              "hot or cold core away from A and C while their surface follows the fluid and the "
              "contacts) and are largest at Pe = 100, Bi = 25; at Pe = 0.01 particles are "
              "uniform inside.", ""]
    return lines, data


# ------------------------------------------------------------------------------ interval
def coupling_interval_error(context, *, strain: float) -> tuple[list[str], dict]:
    case = ShearedBedCase(length_ratio=4, width_ratio=4, peclet=1.0, biot=2.0,
                          initial_profile="fin")
    steps = int(round(strain * case.steps_per_strain / 100)) * 100
    results = {}
    for n in COUPLING_INTERVALS:
        started = time.perf_counter()
        with CoupledBed(case, context.directory / "runs" / f"interval_{n}",
                        options=CouplingOptions(coupling_interval=n)) as bed:
            bed.advance(steps)
            snap = bed.snapshot()
            ledger = bed.energy_ledger()
            timing = dict(bed.timings)
        results[n] = {"snapshot": snap, "ledger": ledger, "timing": timing,
                      "wall_s": time.perf_counter() - started}
        context.progress(f"coupling every {n} steps: {results[n]['wall_s']:.1f} s")
    reference = results[1]
    span = case.temperature_top - case.temperature_bottom
    bed = reference["snapshot"].types == 1
    table = {}
    for n, value in results.items():
        snap, ledger = value["snapshot"], value["ledger"]
        table[n] = {
            "trajectory_max_difference_dp": float(np.max(np.abs(
                snap.positions - reference["snapshot"].positions)) / case.particle_diameter),
            "rms_mean_temperature_error": float(np.sqrt(np.mean(
                (snap.mean_temperature - reference["snapshot"].mean_temperature)[bed] ** 2))
                / span),
            "rms_surface_temperature_error": float(np.sqrt(np.mean(
                (snap.surface_temperature - reference["snapshot"].surface_temperature)[bed]
                ** 2)) / span),
            "heat_from_top_error": ledger["from_top"] / reference["ledger"]["from_top"] - 1.0,
            "heat_from_fluid_error": ledger["from_fluid"] / reference["ledger"]["from_fluid"]
            - 1.0,
            "energy_residual": ledger["relative_residual"],
            "coupling_time_per_dem_step_us": 1e6 * value["timing"]["coupling"] / steps,
            "dem_time_per_step_us": 1e6 * value["timing"]["dem"] / steps}
    write_json_atomic(context.directory / "coupling_interval.json",
                      {"case": case.to_dict(), "steps": steps, "by_interval": table})
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    ns = [n for n in table if n > 1]
    for key, label in (("rms_mean_temperature_error", "rms T_mean error / (T_top - T_bot)"),
                       ("rms_surface_temperature_error", "rms T_s error / (T_top - T_bot)"),
                       ("heat_from_top_error", "|heat from A| relative error"),
                       ("heat_from_fluid_error", "|heat to fluid| relative error")):
        ax.loglog(ns, [abs(table[n][key]) for n in ns], "o-", label=label)
    ax.loglog(ns, [abs(table[ns[0]]["rms_mean_temperature_error"]) * n / ns[0] for n in ns],
              "k:", label="slope 1")
    ax.set_xticks(ns, [str(n) for n in ns])
    ax.minorticks_off()
    ax.set_xlabel("coupling interval n [DEM steps]")
    ax.set_ylabel("error against n = 1")
    ax.legend(fontsize=7)
    ax.set_title(f"Pe = 1, Bi = 2, gamma_dot = 0.1, {strain:g} strain units")
    bx.semilogx(list(table), [table[n]["coupling_time_per_dem_step_us"] for n in table], "o-",
                label="coupling")
    bx.semilogx(list(table), [table[n]["dem_time_per_step_us"] for n in table], "s-",
                label="DEM")
    bx.set_xlabel("coupling interval n [DEM steps]")
    bx.set_ylabel("wall time per DEM step [us]")
    bx.legend()
    path = save_figure_atomic(fig, context.directory / "coupling_interval.png")
    plt.close(fig)
    lines = ["### Coupling every n DEM steps", "",
             f"Small bed (4 x 15 x 4 d_p, {int(bed.sum())} bed spheres), Pe = 1, Bi = 2, "
             f"gamma_dot = 0.1, {steps} DEM steps from the fin profile, coupled every n steps "
             "(between couplings LIGGGHTS integrates Temp lumped from the contact heat alone; "
             "parscale then takes the accumulated heat as a constant rate over n dt). Errors "
             "against n = 1 at the same time; the DEM trajectory is identical for all n "
             "(largest position difference in the table).", "",
             "| n | rms T_mean error | rms T_s error | heat from A | heat to fluid | "
             "trajectory diff [d_p] | energy residual | coupling us/step | DEM us/step |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for n, row in table.items():
        lines.append(f"| {n} | {row['rms_mean_temperature_error']:.2e} | "
                     f"{row['rms_surface_temperature_error']:.2e} | "
                     f"{row['heat_from_top_error']:+.2e} | {row['heat_from_fluid_error']:+.2e} | "
                     f"{row['trajectory_max_difference_dp']:.1e} | {row['energy_residual']:.0e} | "
                     f"{row['coupling_time_per_dem_step_us']:.0f} | "
                     f"{row['dem_time_per_step_us']:.0f} |")
    lines += ["", f"![coupling interval]({context.relative(path)})", ""]
    return lines, table


def lees_edwards_interval(context) -> tuple[list[str], dict]:
    """The coupling-interval error on the paper's Lees-Edwards bed at gamma_dot = 1e-2 and
    1e-4 (measured rows, coupling.recommend.interval_reference): q_cond's error against
    coupling every step on the same trajectory, per thermal state, the 1e-3 it may cost and
    the interval coupling.recommend.coupling_interval chooses."""
    data = interval_reference()
    rows = data["rows"]
    rates = sorted({row["shear_rate"] for row in rows}, reverse=True)
    fig, axes = plt.subplots(1, len(rates), figsize=(5 * len(rates), 4), squeeze=False)
    every_state = sorted({(row["peclet"], row["biot"]) for row in rows})
    colours = plt.get_cmap("tab20")  # one colour per state, the same in every panel
    style = {state: (colours(index % 20), "os^v"[(index // 10) % 4])
             for index, state in enumerate(every_state)}
    for ax, rate in zip(axes[0], rates):
        mine = [row for row in rows if row["shear_rate"] == rate and row["interval"] > 1]
        states = sorted({(row["peclet"], row["biot"]) for row in mine})
        for peclet, biot in states:
            curve = sorted((row for row in mine if (row["peclet"], row["biot"]) == (peclet,
                                                                                     biot)),
                           key=lambda row: row["interval"])
            errors = [max(row["mean_error"], 1e-10) for row in curve]
            colour, marker = style[(peclet, biot)]
            line, = ax.loglog([row["interval"] for row in curve], errors, marker + "-", lw=1,
                              ms=3, color=colour, label=f"Pe {peclet:g}, Bi {biot:g}")
            scene = [row for row in curve if row["interval"] == row["scene_interval"]]
            for row in scene:  # the interval the scene rule picks: a large open marker
                ax.loglog(row["interval"], max(row["mean_error"], 1e-10), "o", ms=9,
                          mfc="none", color=line.get_color())
        intervals = sorted({row["interval"] for row in mine})
        ax.set_xticks(intervals, [str(n) for n in intervals])
        ax.minorticks_off()
        ax.axhline(INTERVAL_TOLERANCE, color="k", ls="--", lw=1)
        ax.text(ax.get_xlim()[0] * 1.1, INTERVAL_TOLERANCE * 1.3, "1e-3: what n may cost",
                fontsize=7)
        ax.set_xlabel("coupling interval n [DEM steps]")
        ax.set_ylabel("|q_cond(n) / q_cond(1) - 1|")
        ax.set_title(f"Lees-Edwards, 8 x 15 x 8 d_p, phi 0.60, gamma_dot {rate:g}",
                     fontsize=9)
    handles = {}
    for ax in axes[0]:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, handle)
    axes[0][-1].legend(handles.values(), handles.keys(), fontsize=6, loc="center left",
                       bbox_to_anchor=(1.02, 0.5), title="circled: the rule's n",
                       title_fontsize=6)
    fig.tight_layout()
    path = save_figure_atomic(fig, context.directory / "coupling_interval_lees_edwards.png")
    plt.close(fig)
    scene = [row for row in rows if row["interval"] == row["scene_interval"]]
    lines = ["### Coupling every n DEM steps on the paper's Lees-Edwards bed", "",
             "The same trajectory for every n (the heat does not act on the DEM), so the "
             "difference of q_cond is the interval's alone. The rule "
             "(`coupling.recommend.coupling_interval`, fixed before these were measured) picks "
             "the circled n; it may cost 1e-3 of q_cond. Measured by "
             f"`{data['provenance']['command']}` at {data['provenance']['commit']}. Sweeps "
             "couple every step unless a grid sets `coupling_interval` (an integer, or "
             "`\"scene\"`: each trajectory at its states' smallest rule n).", "",
             "| gamma_dot | Pe | Bi | the rule's n | q_cond error there | within 1e-3 |",
             "|---:|---:|---:|---:|---:|:---:|"]
    for row in sorted(scene, key=lambda row: (-row["shear_rate"], row["peclet"], row["biot"])):
        lines.append(f"| {row['shear_rate']:g} | {row['peclet']:g} | {row['biot']:g} | "
                     f"{row['interval']} | {row['mean_error']:.1e} | "
                     f"{'yes' if row['passes'] else '**no**'} |")
    failed = [row for row in scene if not row["passes"]]
    lines += ["", f"The first rule (circled) holds for {len(scene) - len(failed)} of "
              f"{len(scene)} measured states" + (": it fails at low Pe and high Bi, where "
                                                 "q_cond is a small remainder of the fluid's "
                                                 "pinning of the surfaces." if failed
                                                 else "."), ""]
    checked = data.get("validation", {})
    if checked.get("rows"):
        held = [row for row in checked["rows"] if row["mean_error"] <= INTERVAL_TOLERANCE]
        lines += ["Since then the rule also keeps n below 6e-4 of a particle's exchange "
                  "time with the fluid (tau_f = 2/3 Pi steps per strain unit; read from "
                  "these rows: every error above lies below 1.6 n / tau_f). On scenes it "
                  f"was not read from ({checked['provenance']['bed']}; criterion fixed "
                  f"before the run: {checked['provenance']['criterion']}) it holds for "
                  f"{len(held)} of {len(checked['rows'])} states:", "",
                  "| gamma_dot | phi | Pe | Bi | the rule's n | q_cond error there | "
                  "within 1e-3 |", "|---:|---:|---:|---:|---:|---:|:---:|"]
        for row in checked["rows"]:
            lines.append(f"| {row['shear_rate']:g} | {row['volume_fraction']:g} | "
                         f"{row['peclet']:g} | {row['biot']:g} | {row['interval']} | "
                         f"{row['mean_error']:.1e} | "
                         f"{'yes' if row['mean_error'] <= INTERVAL_TOLERANCE else '**no**'} |")
        lines.append("")
    lines += [f"![coupling interval, Lees-Edwards]({context.relative(path)})", ""]
    return lines, {"rows": scene, "failed": len(failed),
                   "validation": checked.get("rows", [])}


# ------------------------------------------------------------------------------ lumped vs 1-D
def lumped_versus_radial(context, *, points, strain: float) -> tuple[list[str], dict]:
    rows = []
    for peclet, biot in points:
        case = ShearedBedCase(length_ratio=4, width_ratio=4, peclet=peclet, biot=biot,
                              initial_profile="fin" if biot >= 0.1 else "linear")
        steps = int(round(strain * case.steps_per_strain))
        measured = {}
        for scheme in ("compact4", "lumped"):
            with CoupledBed(case, context.directory / "runs" / f"model_{scheme}",
                            options=CouplingOptions(scheme=scheme)) as bed:
                bed.advance(steps // 2)
                start = bed.energy_ledger()
                fluxes = []
                for _ in range(10):
                    bed.advance(int(math.ceil(steps / 20)))
                    fluxes.append(reduce_snapshot(case, bed.snapshot()))
                end = bed.energy_ledger()
                duration = (bed.step_count - steps // 2) * case.time_step
            measured[scheme] = {
                "power_top": (end["from_top"] - start["from_top"]) / duration,
                "power_fluid": (end["from_fluid"] - start["from_fluid"]) / duration,
                "conductive": float(np.mean([f["conductive"] for f in fluxes]))
                / case.reference_flux}
        radial, lumped = measured["compact4"], measured["lumped"]
        rows.append({"peclet": peclet, "biot": biot, "pi": case.pi_number, "radial": radial,
                     "lumped": lumped,
                     "power_top_difference": lumped["power_top"] / radial["power_top"] - 1.0,
                     "conductive_difference": lumped["conductive"] / radial["conductive"] - 1.0})
        context.progress(f"lumped vs 1-D at Pe = {peclet:g}, Bi = {biot:g}: heat from A "
                         f"{rows[-1]['power_top_difference']:+.3f}")
    write_json_atomic(context.directory / "lumped_vs_1d.json", {"strain": strain, "rows": rows})
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for peclet in sorted({row["peclet"] for row in rows}):
        chosen = [row for row in rows if row["peclet"] == peclet]
        biots = [row["biot"] for row in chosen]
        axes[0].loglog(biots, [max(abs(row["power_top_difference"]), 1e-6) for row in chosen],
                       "o-", label=f"Pe = {peclet:g}")
        axes[1].loglog(biots, [max(abs(row["conductive_difference"]), 1e-6) for row in chosen],
                       "o-", label=f"Pe = {peclet:g}")
    axes[0].set_ylabel("|lumped / 1-D - 1|: heat through A")
    axes[1].set_ylabel("|lumped / 1-D - 1|: conductive flux (Eq. 10)")
    for ax in axes:
        ax.set_xlabel("Bi")
        ax.axhline(0.05, color="k", ls=":", lw=0.8)
        ax.legend()
    path = save_figure_atomic(fig, context.directory / "lumped_vs_1d.png")
    plt.close(fig)
    lines = ["### Where the intra-particle model matters: lumped vs 1-D in the same bed", "",
             f"4 x 15 x 4 d_p, phi = 0.64, gamma_dot = 0.1, {strain:g} strain units (the "
             "second half averaged), identical DEM trajectories; 1-D = compact4, 10 nodes.", "",
             "| Pe | Bi | Pi = Pe/Bi | heat through A: lumped / 1-D - 1 | q_cond: lumped / 1-D - 1 |"
             " q_cond/q_s (1-D) |", "|---:|---:|---:|---:|---:|---:|"]
    for row in rows:
        lines.append(f"| {row['peclet']:g} | {row['biot']:g} | {row['pi']:.3g} | "
                     f"{row['power_top_difference']:+.3f} | {row['conductive_difference']:+.3f} "
                     f"| {row['radial']['conductive']:.3g} |")
    lines += ["", f"![lumped vs 1-D]({context.relative(path)})", ""]
    return lines, rows


# ------------------------------------------------------------------------------ stage
def deck_scenes(context) -> tuple[list[str], dict]:
    """The two example scenes of liggghts/examples/ (any LIGGGHTS script with intra-particle
    profiles, coupling.deck): profiles vs lumped particles, the heat ledger, time per step
    against LIGGGHTS alone, and recommend's choice. Quick mode: 40 spheres."""
    size = "full size" if context.full else "reduced: 40 spheres"
    lines = ["### Any LIGGGHTS script with intra-particle profiles (`python -m coupling run`)", "",
             f"The example scenes of `liggghts/examples/` ({size}), each run coupled with "
             f"10-node profiles, with lumped particles, and as LIGGGHTS alone.", "",
             "| scene | Bi | mean T [K] | largest centre - surface [K] | heat, lumped vs 1-D | "
             "ledger residual | time per step, coupled / LIGGGHTS alone | recommend |",
             "|---|---:|---:|---:|---:|---:|---:|---|"]
    results = {}
    for name in SCENES:
        result = run_example(name, context.directory / "scenes" / name,
                             reduced=not context.full)
        results[name] = result
        advice = result.get("recommend", {})
        lines.append(f"| {name} | {result['biot']:.3g} | {result['mean_temperature']:.2f} | "
                     f"{result['largest_centre_surface_difference']:.2f} | "
                     f"{100 * result['lumped_relative_heat_difference']:+.1f} % | "
                     f"{result['summary']['ledger']['relative_residual']:.1e} | "
                     f"{result['coupled_over_alone']:.2f} | {advice.get('model', '-')}"
                     f"{', ' + str(advice['nodes']) + ' nodes' if advice.get('nodes') else ''} |")
    lines += ["", "At 40 spheres the fixed cost of an exchange dominates the time per step; at "
                  "10,648 spheres coupled every step it is +2 % (`benchmarks/deck_overhead.py`, "
                  "coupling/README.md).", ""]
    return lines, results


def run(context) -> str:
    sections = ["Coupled LIGGGHTS 3.8 + parscale (compact4, 10 nodes, backward Euler), coupling "
                "sequence of the paper's Fig. 1 (coupling/bed.py; LIGGGHTS calls the exchange "
                "inside one run through fix external, liggghts/callback.py); rough-wall shear "
                "(no Lees-Edwards in this LIGGGHTS build; the same loop on LAMMPS' Lees-Edwards "
                "shear is coupling/lees_edwards.py, compared below). Energy: parscale's stored "
                "heat of all "
                "particles = heat from A + heat from C + heat from the fluid, residual below "
                "1e-10 of the heat through A in every run (tests/coupling).", ""]
    plan = _PLANS["full" if context.full else "quick"]
    timings = {}
    started = time.process_time()
    lines, fig8 = figure8(context, lateral=plan["figure8"]["lateral"],
                          strain=plan["figure8"]["strain"])
    timings["fig8"] = time.process_time() - started
    sections += lines
    started = time.process_time()
    lines, interval = coupling_interval_error(context, strain=plan["coupling_interval"]["strain"])
    timings["coupling_interval"] = time.process_time() - started
    sections += lines
    lines, lees_edwards_interval_rows = lees_edwards_interval(context)
    sections += lines
    started = time.process_time()
    lumped = plan["lumped_vs_1d"]
    points = [(pe, bi) for pe in lumped["peclets"] for bi in lumped["biots"]]
    lines, models = lumped_versus_radial(context, points=points, strain=lumped["strain"])
    timings["lumped_vs_1d"] = time.process_time() - started
    sections += lines
    sections += ["### Bed-level model choice", "", describe_table(models), ""]
    for peclet, biot in ((0.01, 1e-3), (100.0, 25.0), (1.0, 2.0)):
        sections.append(f"- `recommend_bed(peclet={peclet:g}, biot={biot:g})`: "
                        f"{recommend_bed(peclet, biot, measurements=models).describe()}")
    sections.append("")
    if lammps_available():
        lines, shear = compare_shear(context)
        timings["lees_edwards_vs_walls"] = shear["cpu_s"]  # this process + LAMMPS children
        sections += lines
    else:
        sections += ["Lees-Edwards vs rough walls skipped: no LAMMPS interpreter "
                     "(LAMMPS_PYTHON, tools/setup.sh builds .venv-lammps).", ""]
    started = time.process_time()
    lines, scenes = deck_scenes(context)
    timings["deck_scenes"] = time.process_time() - started
    sections += lines
    started = time.process_time()
    sections += paper_bed.section(context)  # quick: the reference runs; full: runs the grids
    timings["paper_bed_driver"] = time.process_time() - started
    sections += ["CPU time per part [s]: " + ", ".join(f"{k} {v:.0f}" for k, v in
                                                       timings.items()), ""]
    write_json_atomic(context.directory / "summary.json",
                      {"figure8": fig8, "coupling_interval": {str(k): v for k, v in
                                                              interval.items()},
                       "coupling_interval_lees_edwards": lees_edwards_interval_rows,
                       "lumped_vs_1d": models, "deck_scenes": scenes, "cpu_s": timings})
    return "\n".join(sections) + "\n"
