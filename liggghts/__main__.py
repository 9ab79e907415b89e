"""``python -m liggghts CASE.toml [--settle S] [--average A] [--out DIR] [--engine E] [--force]``.

Validates the case file and the strains (a bad one exits with code 2 and a message naming the
field, before any solver starts), runs one sheared-bed point and writes DIR/result.json
(fluxes, profiles, g* fits). DIR must be new, empty or an earlier output of this command
(replaced only with ``--force``). Exit codes: see :mod:`pyutils.cli`.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from liggghts.case import ShearedBedCase
from pyutils.cli import main_wrapper
from pyutils.io import claim_folder, hold_folder, write_json_atomic
from pyutils.validation import positive


def _strain(name: str, value: float, *, zero_allowed: bool) -> float:
    return positive(f"--{name}", value, allow_zero=zero_allowed, unit="strain units")


@main_wrapper("python -m liggghts")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m liggghts", allow_abbrev=False,
                                     description=__doc__.splitlines()[0])
    parser.add_argument("case", type=Path)
    parser.add_argument("--settle", type=float, default=30.0,
                        help="strain before sampling, >= 0")
    parser.add_argument("--average", type=float, default=60.0, help="strain sampled, > 0")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: next "
                        "to the case file, named after it)")
    parser.add_argument("--engine", choices=("liggghts", "lammps"), default="liggghts")
    parser.add_argument("--summary", action="store_true", help="print the derived parameters")
    parser.add_argument("--force", action="store_true",
                        help="replace an earlier output folder of this command")
    args = parser.parse_args(argv)
    try:
        case = ShearedBedCase.from_file(args.case)
    except OSError as error:
        raise ValueError(f"case file {args.case}: cannot be read: {error.strerror or error}") \
            from None
    if args.summary:
        for name, value in case.summary().items():
            print(f"{name:28s} {value:.6g}")
        return 0
    settle = _strain("settle", args.settle, zero_allowed=True)
    average = _strain("average", args.average, zero_allowed=False)
    if args.engine == "lammps":
        from liggghts.lammps_bed import require_lammps
        require_lammps()  # before the folder is made: a refusal leaves nothing behind
    out = Path(args.out or args.case.with_suffix(""))
    _lock = hold_folder(out)  # held to the end; before --force empties it, never under a run
    out = claim_folder(out, force=args.force)
    if args.engine == "liggghts":
        from liggghts.measure import measure_point  # why: loads LIGGGHTS, never with LAMMPS
        result = measure_point(case, out / "run", settle_strain=settle, average_strain=average,
                               progress=print)
    else:
        from liggghts.lammps_bed import run_lees_edwards  # why: LAMMPS engine, not LIGGGHTS
        result = run_lees_edwards(case, out / "run", settle_strain=settle,
                                  average_strain=average)
    write_json_atomic(out / "result.json", result)
    fit = result["fit"]["paper_free_ends"] or {}
    print(f"q_cond/q_s = {result['conductive_flux']['mean']:.4g} +- "
          f"{result['conductive_flux']['standard_error']:.2g}, q_conv/q_s = "
          f"{result['convective_flux']['mean']:.4g}, g* (free ends) = "
          f"{fit.get('morphology', float('nan')):.4g}; wrote {out / 'result.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
