"""Does a checkpoint change a Lees-Edwards point's trajectory, and does a resumed run equal
the uninterrupted one?

One small point (4 x 15 x 4 d_p, gamma_dot = 0.1, Pe 1, Bi 2; 0.5 + AVERAGE strain units) run
three ways with :func:`coupling.measure.measure_point`: never checkpointed, checkpointed after
every chunk, and checkpointed after every chunk but killed after chunk 5 and resumed. Prints
the largest minimum-image difference of the final positions [d_p] and of the q_cond series
(relative), between the runs. The DEM is chaotic: a round-off change grows to O(1).
Usage: ``LAMMPS_PYTHON=.venv-lammps/bin/python .venv/bin/python
benchmarks/checkpoint_determinism.py [--average 8]``.
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from coupling import measure
from coupling.lees_edwards import LeesEdwardsCoupledBed
from liggghts.case import ShearedBedCase

CASE = dict(length_ratio=4, width_ratio=4, shear_rate_dimensionless=1e-1, peclet=1.0, biot=2.0,
            initial_profile="fin")


class _Stop(Exception):
    pass


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--average", type=float, default=8.0, help="strain units sampled")
    args = parser.parse_args()
    case = ShearedBedCase(**CASE)
    plan = dict(settle_strain=0.5, average_strain=args.average, samples_per_strain=4.0)
    root = Path(tempfile.mkdtemp(prefix="checkpoint-determinism-"))

    def run(name, **options):
        result = measure.measure_point(case, root / name, bed_type=LeesEdwardsCoupledBed,
                                       keep_last=True, **plan, **options)
        last = result["last_snapshot"]
        return np.asarray(last.positions)[np.argsort(last.ids)], \
            np.asarray(result["series"]["conductive"]), result["steps"]

    def stop(chunks):
        if chunks == 5:
            raise _Stop

    never, q_never, steps = run("never", checkpoint_steps=None)
    every, q_every, _ = run("every", checkpoint_steps=0)
    measure._after_chunk = stop
    try:
        run("resumed", checkpoint_steps=0)
    except _Stop:
        pass
    finally:
        measure._after_chunk = None
    resumed, q_resumed, _ = run("resumed", checkpoint_steps=0)

    def apart(p, q):
        d = p - q
        for axis, length in enumerate((case.length_ratio, case.height_ratio, case.width_ratio)):
            d[:, axis] -= length * np.round(d[:, axis] / length)
        return float(np.abs(d).max()) / case.particle_diameter

    size = float(np.abs(q_never).max())
    chunk = int(round(case.steps_per_strain / plan["samples_per_strain"]))
    print(f"{steps} DEM steps, {never.shape[0]} spheres, checkpoints after every chunk of "
          f"{chunk} steps")
    print(f"checkpointed vs never:   positions {apart(every, never):.3g} d_p apart, q_cond "
          f"series {np.abs(q_every - q_never).max() / size:.3g}")
    print(f"resumed vs checkpointed: positions {apart(resumed, every):.3g} d_p apart, q_cond "
          f"series {np.abs(q_resumed - q_every).max() / size:.3g}")


if __name__ == "__main__":
    main()
