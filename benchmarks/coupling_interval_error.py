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
from coupling.recommend import coupling_interval
from liggghts.case import ShearedBedCase
from pyutils.io import write_json_atomic

#: gamma_dot -> (settle strain, average strain, samples per strain, intervals)
PLANS = {1e-2: (1.0, 2.0, 4.0, (1, 2, 4, 5, 10, 20, 50)),
         1e-4: (0.006, 0.024, 400_000 / 1200, (1, 4, 12, 40, 120, 400, 1200))}
CORNERS = [(0.01, 1e-4), (0.01, 25.0), (100.0, 1e-4), (100.0, 25.0)]


def measure(shear_rate: float, states=CORNERS, intervals=None) -> list[dict]:
    settle, average, per_strain, planned = PLANS[shear_rate]
    intervals = intervals or planned
    base = ShearedBedCase(length_ratio=8, width_ratio=8, volume_fraction=0.60,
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
            rows.append({"shear_rate": shear_rate, "peclet": case.peclet, "biot": case.biot,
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
    args = parser.parse_args()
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


if __name__ == "__main__":
    main()
