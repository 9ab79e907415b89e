"""Structure of the sheared bed from the amorphous start: Lees-Edwards (LAMMPS) and rough walls.

Issue 10 items 1 and 3: Q6 (bonds < 1.2 d, centres in B), layering, coordination Z, mean
overlap delta/d and velocity slope / gamma over region B, averaged over the sampled window
(pyutils.bed_structure), for the Lees-Edwards bed (liggghts.lammps_bed.run_lees_edwards) at
phi 0.64 and 0.58, gamma_dot 1e-2 and 1e-1, and the LIGGGHTS rough-wall bed
(liggghts.measure.measure_point) at phi 0.64, gamma_dot 1e-2; ``--controls`` adds the same two
beds at phi 0.64, gamma_dot 1e-2 from the old lattice start. 6 x 15 x 6 d_p (and one 8 x 15 x 8
point), 10 strain units settling + 10 sampled (as /work/shared/notes/bed_structure.md). The
Lees-Edwards points run mechanics only (``heat=False``: the structure does not depend on the
temperatures), so their q_cond/q_s column is nan.

Resumable: each point is one JSON file in OUT (written whole or not at all); a point whose file
exists is read, not rerun. Prints the table. Usage:
``.venv/bin/python benchmarks/bed_structure.py OUT [--lateral 6] [--settle 10] [--average 10]
[--controls]`` (LAMMPS_PYTHON as in ./Alltest).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import time
from pathlib import Path

from liggghts.case import ShearedBedCase
from pyutils.io import write_json_atomic

#: (bed, phi, gamma_dot, start, lateral box size in d_p; None: --lateral)
POINTS = [("lees_edwards", 0.64, 1e-2, "amorphous", None),
          ("lees_edwards", 0.58, 1e-2, "amorphous", None),
          ("lees_edwards", 0.64, 1e-1, "amorphous", None),
          ("lees_edwards", 0.58, 1e-1, "amorphous", None),
          ("rough_walls", 0.64, 1e-2, "amorphous", None),
          ("lees_edwards", 0.64, 1e-2, "amorphous", 8)]
CONTROLS = [("lees_edwards", 0.64, 1e-2, "lattice", None),
            ("rough_walls", 0.64, 1e-2, "lattice", None)]


def run_point(bed, phi, gamma_dot, start, out, lateral, settle, average):
    from liggghts.lammps_bed import run_lees_edwards
    from liggghts.measure import measure_point

    case = ShearedBedCase(length_ratio=lateral, width_ratio=lateral, volume_fraction=phi,
                          shear_rate_dimensionless=gamma_dot, start=start)
    folder = out / "runs" / f"{bed}_phi{phi:g}_gd{gamma_dot:g}_{start}_L{lateral}"
    started = time.process_time()
    if bed == "lees_edwards":  # mechanics only: the structure does not depend on the heat
        result = run_lees_edwards(case, folder, settle_strain=settle, average_strain=average,
                                  heat=False)
    else:
        result = measure_point(case, folder, settle_strain=settle, average_strain=average)
    result["cpu_s_parent"] = time.process_time() - started
    return result


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--lateral", type=int, default=6)
    parser.add_argument("--settle", type=float, default=10.0)
    parser.add_argument("--average", type=float, default=10.0)
    parser.add_argument("--controls", action="store_true")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    rows = []
    for bed, phi, gamma_dot, start, lateral in POINTS + (CONTROLS if args.controls else []):
        lateral = lateral or args.lateral
        path = args.out / f"{bed}_phi{phi:g}_gd{gamma_dot:g}_{start}_L{lateral}.json"
        if path.exists():
            result = json.loads(path.read_text())
        else:
            print(f"running {path.name} ...", flush=True)
            result = run_point(bed, phi, gamma_dot, start, args.out, lateral,
                               args.settle, args.average)
            result["provenance"] = {"command": f"benchmarks/bed_structure.py {args.out} "
                                               f"--lateral {args.lateral} --settle "
                                               f"{args.settle} --average {args.average}",
                                    "commit": commit}
            write_json_atomic(path, result)
        s = result["structure"]
        flux = result.get("conductive_flux", {}).get("mean", float("nan"))
        rows.append(f"| {bed} | {start} | {lateral} | {phi:g} | {gamma_dot:g} | {s['q6']:.3f} "
                    f"({s['q6_min']:.3f}-{s['q6_max']:.3f}) | {s['layering']:.3f} | "
                    f"{s['coordination']:.2f} | {s['overlap_mean']:.4f} | "
                    f"{s['velocity_slope_over_shear_rate']:.3f} | {s['ordered']} | "
                    f"{flux:.3f} | {result['wall_time_s']:.0f} |")
        print(rows[-1], flush=True)
    print("| bed | start | L/d_p | phi | gamma_dot | Q6 (window min-max) | layering | Z | "
          "delta/d | slope/gamma | ordered | q_cond/q_s | wall s |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
