"""Fig. 5 without cooling (Bi = 0): does the conduction-only profile change with gamma_dot?

Separates the two causes of the gamma_dot dependence in liggghts/README.md: the same 6 x 6 bed
and seed as the stage's Fig. 5 runs with biot = 0. 1e-2: 20 settle + 40 averaged strain units
from the linear start; 1e-3: ``python -m stages.rate_study_bi0 STRAIN WALL_BUDGET_S`` strain
units from the 1e-2 Bi = 0 profile (run here: 40, 660). Results in
results/sheared_bed/rate_study_bi0/ (the stage does not read them).

A one-off experiment run by hand, not a stage of ./Allrun (not in stages.allrun.STAGES): its
finding is quoted in liggghts/README.md ("Which of the two, measured"). Moved here from
liggghts/ (issue 11) because it writes results/, which library packages never do.
"""
import argparse
import json
import math
import sys
from pathlib import Path

from liggghts.case import ShearedBedCase
from liggghts.measure import measure_point
from liggghts.rate_study import run_from_profile
from pyutils.cli import main_wrapper
from pyutils.io import write_json_atomic

OUT = Path(__file__).resolve().parent.parent / "results" / "sheared_bed" / "rate_study_bi0"
BASE = dict(volume_fraction=0.64, length_ratio=6, width_ratio=6, peclet=0.01, biot=0.0,
            initial_profile="linear")


def main(strain: float, budget: float) -> None:
    if not (math.isfinite(strain) and strain > 0 and math.isfinite(budget) and budget > 0):
        raise ValueError(f"STRAIN = {strain:g} and WALL_BUDGET_S = {budget:g} must be in "
                         f"(0, inf)")
    OUT.mkdir(parents=True, exist_ok=True)
    soft = OUT / "fig5_bi0_liggghts_gd0.01.json"
    if not soft.exists():
        case = ShearedBedCase(shear_rate_dimensionless=1e-2, **BASE)
        write_json_atomic(soft, measure_point(case, OUT / "runs" / "gd0.01", settle_strain=20,
                                              average_strain=40))
    start = json.loads(soft.read_text())
    case = ShearedBedCase(shear_rate_dimensionless=1e-3, **BASE)
    run_from_profile(case, OUT / "runs" / "gd0.001", start, strain=strain, wall_budget=budget,
                     out_json=OUT / "fig5_bi0_liggghts_gd0.001.json")


@main_wrapper("python -m stages.rate_study_bi0")
def _cli(argv: list[str] | None = None) -> int:

    parser = argparse.ArgumentParser(prog="python -m stages.rate_study_bi0",
                                     allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("strain", type=float, help="strain units at 1e-3, > 0")
    parser.add_argument("wall_budget", type=float, help="wall-time budget [s], > 0")
    args = parser.parse_args(argv)
    main(args.strain, args.wall_budget)
    return 0


if __name__ == "__main__":
    sys.exit(_cli())
