"""``python -m coupling run CASE_DIR [--input SCRIPT]``: a LIGGGHTS + ParScale case folder.

CASE_DIR holds the LIGGGHTS script (``in.liggghts`` or ``--input``) with ``fix ... couple/pascal``
and ParScale's ``pascal/`` folder (``in.pascal`` with ``coupling liggghts``, ``settings/``,
``0/``); see :mod:`coupling.pascal_case` and :mod:`coupling.deck`. Output (default: into
``pascal/``, as ParScale): a folder per output time with heat.json, heatAv.json, heatFlux.json
and particles.vtu, plus ``coupling_summary.json`` (written last: the run completed) and
LIGGGHTS' logs. The same as the console script ``particlebed run``.

Exit codes: 0 done; 2 bad input, named (file, line, field) on stderr, or a LIGGGHTS ERROR in
the script (its pre-flight, before anything runs); 1 the run stopped (a solver diverged, an
exchange failed mid-run: no summary is written); 130 interrupted (the convention of
:mod:`pyutils.cli`).
"""
from __future__ import annotations

import argparse
import sys
import warnings

from pyutils.cli import EXIT_FAILED as EXIT_RUN
from pyutils.cli import EXIT_REFUSED as EXIT_INPUT
from pyutils.cli import main_wrapper


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m coupling", allow_abbrev=False,
                                     description="Radial particle temperature profiles in a "
                                                 "LIGGGHTS simulation (ParScale's coupling)")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    run = commands.add_parser("run", allow_abbrev=False, help="run a LIGGGHTS + pascal/ case folder")
    run.add_argument("case", metavar="CASE_DIR")
    run.add_argument("--input", "-i", default="in.liggghts", metavar="SCRIPT",
                     help="the LIGGGHTS script in CASE_DIR (default in.liggghts)")
    run.add_argument("--output", "-o", metavar="DIR", help="output folder (default "
                                                           "CASE_DIR/pascal)")
    run.add_argument("--var", nargs=2, action="append", default=[], metavar=("NAME", "VALUE"),
                     help="set a LIGGGHTS index variable before the script (repeatable)")
    run.add_argument("--integrator", choices=("crank_nicolson", "backward_euler",
                                              "exponential"), default="crank_nicolson")
    run.add_argument("--scheme", default="compact4")
    run.add_argument("--no-vtk", action="store_true", help="no particles.vtu per output")
    return parser


@main_wrapper("python -m coupling")
def main(argv=None) -> int:
    arguments = _parser().parse_args(argv)
    from coupling.deck import run_case
    from liggghts.engine import LiggghtsInputError
    from parscale.errors import DivergenceError, InputError

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            summary = run_case(arguments.case, arguments.input, output=arguments.output,
                               variables=dict(arguments.var), vtk=not arguments.no_vtk,
                               particles={"scheme": arguments.scheme,
                                          "integrator": arguments.integrator})
        for warning in caught:
            print(f"warning: {warning.message}", file=sys.stderr)
    except (InputError, LiggghtsInputError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_INPUT
    except (DivergenceError, RuntimeError) as error:
        print(f"error: the run stopped: {error}", file=sys.stderr)
        return EXIT_RUN
    ledger = summary["ledger"]
    print(f"done: {summary['exchanges']} exchanges over {summary['steps']} DEM steps "
          f"({summary['time']:.6g} s), {summary['atoms_final']} atoms, {summary['outputs']} "
          f"output times; heat ledger residual {ledger['relative_residual']:.2e} (relative)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
