"""What coupling every n DEM steps costs in accuracy on the paper's Lees-Edwards bed: q_cond of
each thermal state against coupling every step, on the same trajectory.

The heat never acts on the mechanics, so every n runs the same trajectory bit for bit
(tests/coupling/test_ensemble.py) and the difference of q_cond is the coupling interval's
alone, free of sampling noise. The bed: 8 x 15 x 8 d_p, phi = 0.60; the four corners of Fig. 14
(Pe 0.01 and 100 x Bi 1e-4 and 25) in one ensemble; at gamma_dot = 1e-2 after 1 strain unit,
8 samples over 2 more; at 1e-4 (400,000 steps per strain unit) after 2,400 steps, 8 samples
1,200 steps apart (a start transient: the harder case for a long interval). The intervals
divide the sample spacing, so every n samples the same steps. It prints, per state, the
relative difference of the mean q_cond and the largest of a single sample, and the interval
the scene asks for (coupling.recommend.coupling_interval), whose error must stay <= 1e-3.

``--validate``: the rule (with its exchange-time limit, coupling.recommend.
INTERVAL_EXCHANGE_FRACTION, read from the first 80 rows) on scenes it was not read from: phi
0.60 at gamma_dot 1e-3 and phi 0.64 at 1e-4 (:data:`VALIDATION`), each state at the rule's
n (the largest divisor of the 1,200-step sample spacing not above it). The criterion, fixed
before the run: every state's mean q_cond error there is at most 1e-3.

Usage: ``OPENBLAS_NUM_THREADS=1 LAMMPS_PYTHON=$PWD/.venv-lammps/bin/python .venv/bin/python
benchmarks/coupling_interval_error.py [--shear-rates 1e-4] [--peclets 0.01 1 --biots 0.1 5]
[--intervals 1 4 12] [--json out.json]`` (about 3 min here; LAMMPS in this process).
"""
from __future__ import annotations

import argparse
import tempfile

import numpy as np

from coupling.bed import CouplingOptions
from coupling.lees_edwards import measure_lees_edwards_ensemble
from coupling.recommend import INTERVAL_TOLERANCE, coupling_interval
from liggghts.case import ShearedBedCase
from pyutils.io import write_json_atomic

#: gamma_dot -> (settle strain, average strain, samples per strain, intervals)
PLANS = {1e-2: (1.0, 2.0, 4.0, (1, 2, 4, 5, 10, 20, 50)),
         1e-3: (0.06, 0.24, 40_000 / 1200, (1, 4, 12, 40)),
         1e-4: (0.006, 0.024, 400_000 / 1200, (1, 4, 12, 40, 120, 400, 1200))}
CORNERS = [(0.01, 1e-4), (0.01, 25.0), (100.0, 1e-4), (100.0, 25.0)]
#: (gamma_dot, phi) -> (Pe, Bi) states: scenes the rule was not read from (a new gamma_dot, a
#: new phi), with states where each of its three limits binds
VALIDATION = {(1e-3, 0.60): [(1.0, 1.0), (1.0, 5.0), (100.0, 25.0), (1.0, 1e-3), (0.1, 0.01)],
              (1e-4, 0.64): [(0.1, 1.0), (1.0, 5.0), (1.0, 25.0), (100.0, 25.0),
                             (0.01, 1e-4)]}
#: the sample spacing of the 1e-3 and 1e-4 plans [DEM steps]
SPACING = 1200


def rule_interval(case) -> int:
    """The rule's n, lowered to the largest divisor of the sample spacing (so that every n
    samples the same steps)."""
    n = coupling_interval(case)
    return max(d for d in range(1, n + 1) if SPACING % d == 0)


def measure(shear_rate: float, states=CORNERS, intervals=None,
            volume_fraction: float = 0.60) -> list[dict]:
    settle, average, per_strain, planned = PLANS[shear_rate]
    intervals = intervals or planned
    base = ShearedBedCase(length_ratio=8, width_ratio=8, volume_fraction=volume_fraction,
                          shear_rate_dimensionless=shear_rate)
    cases = [base.replace(peclet=pe, biot=bi, initial_profile="fin" if bi >= 0.1 else "linear")
             for pe, bi in states]
    series = {}
    with tempfile.TemporaryDirectory(prefix="interval-error-") as folder:
        for n in intervals:
            results = measure_lees_edwards_ensemble(
                cases, f"{folder}/{n}", settle_strain=settle, average_strain=average,
                samples_per_strain=per_strain, options=CouplingOptions(coupling_interval=n),
                same_process=True)
            series[n] = [np.array(result["series"]["conductive"]) for result in results]
            assert all(len(values) == 8 for values in series[n])
    rows = []
    for index, case in enumerate(cases):
        reference = series[1][index]
        for n in intervals:
            values = series[n][index]
            rows.append({"shear_rate": shear_rate, "volume_fraction": volume_fraction,
                         "peclet": case.peclet, "biot": case.biot,
                         "interval": n, "scene_interval": coupling_interval(case),
                         "mean_error": float(abs(values.mean() - reference.mean())
                                             / abs(reference.mean())),
                         "sample_error": float(np.max(np.abs(values - reference))
                                               / np.max(np.abs(reference))),
                         "q_cond": float(values.mean())})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--shear-rates", type=float, nargs="+", default=sorted(PLANS))
    parser.add_argument("--peclets", type=float, nargs="+", help="with --biots: their grid "
                                                                  "instead of Fig. 14's corners")
    parser.add_argument("--biots", type=float, nargs="+")
    parser.add_argument("--intervals", type=int, nargs="+", help="(1 first; dividing the "
                                                                  "sample spacing)")
    parser.add_argument("--json", help="also write the figures here")
    parser.add_argument("--validate", action="store_true",
                        help="the rule on the scenes it was not read from (VALIDATION)")
    args = parser.parse_args()
    if args.validate:
        validate(args.json)
        return
    states = ([(pe, bi) for pe in args.peclets for bi in args.biots]
              if args.peclets and args.biots else CORNERS)
    rows = []
    for shear_rate in args.shear_rates:
        for row in measure(shear_rate, states, args.intervals):
            rows.append(row)
            mark = " <- the scene's" if row["interval"] == row["scene_interval"] else ""
            print(f"gamma_dot {row['shear_rate']:g}  Pe {row['peclet']:g}  Bi {row['biot']:g}"
                  f"  n {row['interval']:5d}  q_cond {row['q_cond']:.4e}  mean error "
                  f"{row['mean_error']:.1e}  largest sample error {row['sample_error']:.1e}"
                  f"{mark}", flush=True)
    if args.json:
        write_json_atomic(args.json, rows)


def validate(json_path=None) -> None:
    """Each VALIDATION state at its rule's n against n = 1 on the same trajectory."""
    rows, failed = [], 0
    for (shear_rate, phi), states in VALIDATION.items():
        base = ShearedBedCase(length_ratio=8, width_ratio=8, volume_fraction=phi,
                              shear_rate_dimensionless=shear_rate)
        chosen = {state: rule_interval(base.replace(peclet=state[0], biot=state[1]))
                  for state in states}
        intervals = sorted({1, *chosen.values()})
        for row in measure(shear_rate, states, intervals, volume_fraction=phi):
            if row["interval"] != chosen[(row["peclet"], row["biot"])]:
                continue
            row["passes"] = row["mean_error"] <= INTERVAL_TOLERANCE
            failed += not row["passes"]
            rows.append(row)
            print(f"gamma_dot {shear_rate:g}  phi {phi:g}  Pe {row['peclet']:g}  Bi "
                  f"{row['biot']:g}  the rule's n {row['interval']:4d} (unrounded "
                  f"{row['scene_interval']})  mean error {row['mean_error']:.1e}  largest "
                  f"sample error {row['sample_error']:.1e}  "
                  f"{'within' if row['passes'] else 'BEYOND'} 1e-3", flush=True)
    print(f"the rule holds for {len(rows) - failed} of {len(rows)} states it was not read from")
    if json_path:
        write_json_atomic(json_path, rows)


if __name__ == "__main__":
    main()
