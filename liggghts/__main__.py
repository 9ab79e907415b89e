"""``python -m liggghts CASE.toml [--settle S] [--average A] [--out DIR] [--engine E]``.

Validates the case file (a bad one exits with its ValueError, before any solver starts),
runs one sheared-bed point and writes DIR/result.json (fluxes, profiles, g* fits).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from liggghts.case import ShearedBedCase
from pyutils.io import write_json_atomic


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m liggghts", description=__doc__.splitlines()[0])
    parser.add_argument("case", type=Path)
    parser.add_argument("--settle", type=float, default=30.0, help="strain before sampling")
    parser.add_argument("--average", type=float, default=60.0, help="strain sampled")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: next "
                        "to the case file, named after it)")
    parser.add_argument("--engine", choices=("liggghts", "lammps"), default="liggghts")
    parser.add_argument("--summary", action="store_true", help="print the derived parameters")
    args = parser.parse_args(argv)
    try:
        case = ShearedBedCase.from_file(args.case)
    except (OSError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if args.summary:
        for name, value in case.summary().items():
            print(f"{name:28s} {value:.6g}")
        return 0
    out = args.out or args.case.with_suffix("")
    if args.engine == "liggghts":
        from liggghts.measure import measure_point  # why: loads LIGGGHTS, never with LAMMPS
        result = measure_point(case, out / "run", settle_strain=args.settle,
                               average_strain=args.average, progress=print)
    else:
        from liggghts.lammps_bed import run_lees_edwards  # why: LAMMPS engine, not LIGGGHTS
        result = run_lees_edwards(case, out / "run", settle_strain=args.settle,
                                  average_strain=args.average)
    write_json_atomic(out / "result.json", result)
    fit = result["fit"]["paper_free_ends"] or {}
    print(f"q_cond/q_s = {result['conductive_flux']['mean']:.4g} +- "
          f"{result['conductive_flux']['standard_error']:.2g}, q_conv/q_s = "
          f"{result['convective_flux']['mean']:.4g}, g* (free ends) = "
          f"{fit.get('morphology', float('nan')):.4g}; wrote {out / 'result.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
