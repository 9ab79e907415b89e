"""Lees-Edwards (LAMMPS) vs rough-wall (LIGGGHTS) shear, both coupled to parscale (issue 4
item 2 / issue 5): the coupled_bed stage's comparison table. Moved out of
:mod:`coupling.lees_edwards` (issue 11: library modules compute, stages write reports), code
unchanged.
"""
from __future__ import annotations

import math
from pathlib import Path

from coupling.bed import CouplingOptions
from coupling.lees_edwards import measure_lees_edwards
from coupling.measure import measure_point
from liggghts.case import ShearedBedCase
from pyutils.io import write_json_atomic, write_text_atomic
from stages import plans

_PLANS = plans.load("lees_edwards_vs_walls")  # stages/plans/lees_edwards_vs_walls.toml
#: the compared points (issue 4 item 2 / issue 5): case fields per point (what each is for:
#: the plan file)
COMPARE_POINTS = tuple(dict(point) for point in _PLANS["points"])
_COMPARED = (("conductive_flux", "q_cond / q_s (Eq. 10)"),
             ("convective_flux", "q_conv / q_s (Eqs. 12-14)"),
             ("total_flux", "total / q_s"),
             ("overlap", "mean overlap delta / d_p in B"),
             ("coordination", "coordination number Z in B"))


def compare_shear(target, *, quick: bool | None = None, lateral: int | None = None,
                  settle_strain: float | None = None, average_strain: float | None = None,
                  points=COMPARE_POINTS, options: CouplingOptions | None = None):
    """Conductive and convective fluxes (Eqs. 10, 12-14, over q_s of Eq. 15) and the contact
    structure of the coupled Lees-Edwards bed (:func:`measure_lees_edwards`) against the
    coupled rough-wall LIGGGHTS bed (:class:`coupling.bed.CoupledBed` through
    :func:`coupling.measure.measure_point`): same case, same parscale model, same reduction
    (:func:`coupling.measure.reduce_snapshot`). The box of the Lees-Edwards bed is the wall
    bed's interior (height H), so region B is the same slab in both.

    ``target``: a stage context (``directory``, ``full``, ``progress``) or a folder. Quick
    (default without a context's full mode): lateral 6 d_p, 10 + 40 strain units per point
    (about 70 s of CPU for the two default points); full: lateral 8 d_p, 20 + 80. ``points``:
    case fields per point (initial profile: fin for Bi >= 0.1, linear below, as the sweeps).
    Writes ``lees_edwards_vs_walls.json`` and ``.md`` into the folder (runs under
    ``runs/lees_edwards_vs_walls/``); returns (Markdown lines, data)."""
    directory = Path(getattr(target, "directory", target))
    progress = getattr(target, "progress", None)
    if quick is None:
        quick = not getattr(target, "full", False)
    plan = _PLANS["quick" if quick else "full"]
    lateral = lateral if lateral is not None else plan["lateral"]
    settle = settle_strain if settle_strain is not None else plan["settle_strain"]
    average = average_strain if average_strain is not None else plan["average_strain"]
    options = options or CouplingOptions()
    cases = []
    for point in points:  # every case validated before a solver starts
        fields = dict(point)
        fields.setdefault("initial_profile", "fin" if fields.get("biot", 1e-4) >= 0.1
                          else "linear")
        cases.append(ShearedBedCase(length_ratio=lateral, width_ratio=lateral, **fields))
    measured = []
    for case in cases:
        key = f"Pe{case.peclet:g}_Bi{case.biot:g}"
        runs = directory / "runs" / "lees_edwards_vs_walls" / key
        results = {}
        for name in ("rough_walls", "lees_edwards"):
            if progress:
                progress(f"{key} {name}: {case.bed_particle_count} bed spheres, {settle:g} + "
                         f"{average:g} strain units")
            if name == "rough_walls":
                result = measure_point(case, runs / name, settle_strain=settle,
                                       average_strain=average, options=options)
                result["engine"] = "LIGGGHTS 3.8 rough walls + parscale (coupling.bed)"
            else:
                result = measure_lees_edwards(case, runs / name, settle_strain=settle,
                                              average_strain=average, options=options)
            results[name] = result
        rows = []
        for quantity, label in _COMPARED:
            walls, shear = results["rough_walls"][quantity], results["lees_edwards"][quantity]
            ratio = error = math.nan
            if walls["mean"] and shear["mean"]:
                ratio = shear["mean"] / walls["mean"]
                error = abs(ratio) * math.hypot(shear["standard_error"] / shear["mean"],
                                                walls["standard_error"] / walls["mean"])
            rows.append({"quantity": quantity, "label": label, "rough_walls": walls,
                         "lees_edwards": shear, "ratio": ratio, "ratio_standard_error": error})
        measured.append({"key": key, "case": case.to_dict(), "rows": rows,
                         "cpu_s": {name: sum(result["cpu_s"].values())
                                   for name, result in results.items()},
                         "results": results})
    data = {"quick": quick, "lateral": lateral, "settle_strain": settle,
            "average_strain": average,
            "options": {"coupling_interval": options.coupling_interval, "nodes": options.nodes,
                        "scheme": options.scheme, "integrator": options.integrator},
            "points": measured,
            "cpu_s": sum(sum(point["cpu_s"].values()) for point in measured)}
    write_json_atomic(directory / "lees_edwards_vs_walls.json", data)
    lines = _comparison_table(data)
    write_text_atomic(directory / "lees_edwards_vs_walls.md", "\n".join(lines) + "\n")
    return lines, data


def _comparison_table(data: dict) -> list[str]:
    first = data["points"][0]["case"]
    options = data["options"]
    lines = ["### Lees-Edwards (LAMMPS) vs rough-wall (LIGGGHTS) shear, both coupled to parscale",
             "",
             f"phi = {first['volume_fraction']:g}, gamma_dot = "
             f"{first['shear_rate_dimensionless']:g}, {data['lateral']} x 15 x {data['lateral']} "
             f"d_p, {options['scheme']} {options['nodes']} nodes, coupled every "
             f"{options['coupling_interval']} DEM step(s); {data['settle_strain']:g} strain "
             f"units settling, {data['average_strain']:g} sampled; mean +- batch-means "
             f"standard error (which underestimates, liggghts/README.md). Region B is the same "
             f"slab in both beds (the Lees-Edwards box is the wall bed's interior).", "",
             "| Pe | Bi | quantity | rough walls | Lees-Edwards | LE / walls |",
             "|---:|---:|---|---:|---:|---:|"]
    for point in data["points"]:
        case = point["case"]
        for row in point["rows"]:
            walls, shear = row["rough_walls"], row["lees_edwards"]
            lines.append(f"| {case['peclet']:g} | {case['biot']:g} | {row['label']} | "
                         f"{walls['mean']:.4g} +- {walls['standard_error']:.2g} | "
                         f"{shear['mean']:.4g} +- {shear['standard_error']:.2g} | "
                         f"{row['ratio']:.3f} +- {row['ratio_standard_error']:.3f} |")
    lines.append("")
    for point in data["points"]:
        le, walls = point["results"]["lees_edwards"], point["results"]["rough_walls"]
        case = point["case"]
        lines.append(
            f"- Pe = {case['peclet']:g}, Bi = {case['biot']:g}: Lees-Edwards velocity slope / "
            f"gamma = {le['velocity']['slope_over_shear_rate']:.3f} (rms deviation "
            f"{le['velocity']['rms_deviation_over_wall_speed']:.3f} of the wall speed); energy "
            f"residual {le['energy_ledger']['relative_residual']:.1e} (LE), "
            f"{walls['energy_ledger']['relative_residual']:.1e} (walls); IPC "
            f"{1e6 * le['ipc_per_coupling_step_s']:.0f} us per coupling step; CPU "
            f"{point['cpu_s']['rough_walls']:.0f} s (walls), {point['cpu_s']['lees_edwards']:.0f}"
            f" s (LE, parent + LAMMPS child)")
    lines += ["", f"CPU time in all: {data['cpu_s']:.0f} s.", ""]
    return lines
