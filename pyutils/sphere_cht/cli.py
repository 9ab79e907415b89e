"""``python -m pyutils.sphere_cht``: generate (and optionally run) one case."""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from pyutils.cli import main_wrapper
from pyutils.machine import cores
from pyutils.sphere_cht.case import generate_case
from pyutils.sphere_cht.parameters import SphereChtParameters
from pyutils.sphere_cht.run import run_case
from pyutils.validation import integer


@main_wrapper("python -m pyutils.sphere_cht")
def main(argv: list[str] | None = None) -> int:
    """``python -m pyutils.sphere_cht DIR [--reynolds ...] [--run [-np N]] [--force]``: generate a
    case (and optionally run and check it, printing the steady Nu, Bi and energy balance)."""

    parser = argparse.ArgumentParser(prog="python -m pyutils.sphere_cht", allow_abbrev=False,
                                     description=main.__doc__.splitlines()[0])
    parser.add_argument("directory")
    for field in dataclasses.fields(SphereChtParameters):
        kind = (int if field.name in ("mesh_level", "outer_correctors")
                else str if field.name == "geometry" else float)
        parser.add_argument("--" + field.name.replace("_", "-"), type=kind, default=None)
    parser.add_argument("--run", action="store_true", help="run and check the case")
    parser.add_argument("-np", type=int, default=1, help="processes for --run")
    parser.add_argument("--force", action="store_true",
                        help="replace DIR if it is a case generated earlier (never another folder)")
    args = parser.parse_args(argv)
    chosen = {field.name: getattr(args, field.name) for field in dataclasses.fields(SphereChtParameters)
              if getattr(args, field.name) is not None}
    parameters = SphereChtParameters(**chosen)  # ValueError: refused (exit 2)
    if args.run:  # every argument checked before anything is written, by its own name
        integer("-np", args.np, 1, cores())
    if not args.run:
        print(generate_case(parameters, args.directory, force=args.force))
        return 0
    results = run_case(parameters, args.directory, nprocs=args.np, force=args.force,
                       progress=lambda line: print(line, file=sys.stderr, flush=True))
    print(json.dumps({"label": results["label"], "steady_nusselt": results["steady_nusselt"],
                      "biot": results["biot"], "deviation": results["deviation_cfd_nusselt"],
                      "energy_balance": results["energy_balance"],
                      "wall_time": results["wall_time"]}, indent=1))
    return 0
