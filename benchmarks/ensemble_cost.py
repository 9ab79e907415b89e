"""Wall time per DEM step of the paper's Lees-Edwards bed with K thermal states on one
trajectory (coupling.lees_edwards, coupling.states), split into DEM, contacts, exchange and the
particle solve.

The bed: the paper's 8 x 15 x 8 d_p at phi = 0.60 (1,100 spheres), gamma_dot = 1e-2 and 1e-4;
K = 1, 4 and 18 states (Fig. 12's panel set: Pe 0.01, 1, 100 x Bi 1e-4 ... 25, the first K),
10 nodes, compact4, backward Euler; coupled every n DEM steps (``--intervals``, default 1 and
the scene's interval, coupling.recommend.coupling_interval), and (``n own``) each state at
its own scene interval on a trajectory read every n = the smallest of them (coupling.states.
MultirateStates; the intervals as coupling.sweep resolves ``coupling_interval = "scene"``
for the paper's plan, 5 + 10 strain units, 2 samples a strain unit). After a warm-up of one block,
``--steps`` DEM steps are timed; per DEM step it prints (microseconds):

  wall       the whole step;
  dem        LAMMPS' run less its callbacks (the child);
  contacts   finding the overlapping pairs here (a Verlet list in the box's shearing frame;
             0 where LAMMPS conducts, ``--conducts yes``: coupling.dem.lammps);
  solve      steps 4-7 for all K states (fluid, parscale, A and C held);
  ipc        the rest of the exchange: the child's copies, two messages, waking up (LAMMPS
             in a child) or LAMMPS calling Python (``--where here``: in this process); 0
             where the exchange runs beside the DEM (the default: contacts and solve are
             then off the critical path, and "outside" is the child's callback);
  outside    everything but the DEM, over the DEM time (target: <= 0.2 at K = 1);
and the wall time of K states over that of K = 1 (target: <= 2 at K = 18).

Usage: ``OPENBLAS_NUM_THREADS=1 LAMMPS_PYTHON=$PWD/.venv-lammps/bin/python .venv/bin/python
benchmarks/ensemble_cost.py [--steps 4000] [--where child here] [--json out.json]``.
The 2 vCPUs here are shared: compare figures of one run only.
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

from coupling.bed import CouplingOptions
from coupling.lees_edwards import LeesEdwardsCoupledBed
from coupling.measure import compatible_interval
from coupling.recommend import coupling_interval, ensemble_interval
from liggghts.case import ShearedBedCase
from pyutils.io import write_json_atomic

PECLET = (0.01, 1.0, 100.0)
BIOT = (1e-4, 1e-2, 0.1, 1.0, 5.0, 25.0)


def states(shear_rate: float, count: int) -> list[ShearedBedCase]:
    base = ShearedBedCase(length_ratio=8, width_ratio=8, volume_fraction=0.60,
                          shear_rate_dimensionless=shear_rate)
    return [base.replace(peclet=peclet, biot=biot,
                         initial_profile="fin" if biot >= 0.1 else "linear")
            for peclet in PECLET for biot in BIOT][:count]


def own_intervals(cases) -> tuple[int, list[int]]:
    """(the reading interval, each state's interval) as coupling.sweep.scene_intervals
    resolves them for the paper's plan."""
    base = ensemble_interval(cases)
    return base, [compatible_interval(case, 5.0, 10.0, 2.0, base, coupling_interval(case))
                  for case in cases]


def measure(cases, interval: int, steps: int, same_process: bool = False,
            state_intervals=None, conducts: bool | None = None) -> dict:
    steps -= steps % interval
    with tempfile.TemporaryDirectory(prefix="ensemble-cost-") as folder:
        options = CouplingOptions(coupling_interval=interval)
        with LeesEdwardsCoupledBed(cases, folder, options=options, same_process=same_process,
                                   state_intervals=state_intervals,
                                   lammps_conducts=conducts) as bed:
            warm = max(interval, 200 - 200 % interval)
            bed.advance(warm)
            before = dict(bed.timings)
            started = time.perf_counter()
            bed.advance(steps)
            wall = time.perf_counter() - started
            split = {key: (bed.timings[key] - before[key]) / steps * 1e6 for key in before}
    split = {"wall": wall / steps * 1e6, "dem": split["dem"], "contacts": split["contacts"],
             "solve": split["coupling"], "ipc": split["ipc"]}
    split["outside"] = (split["wall"] - split["dem"]) / split["dem"]
    return split


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--states", type=int, nargs="+", default=[1, 4, 18])
    parser.add_argument("--shear-rates", type=float, nargs="+", default=[1e-2, 1e-4])
    parser.add_argument("--intervals", type=int, nargs="*", default=None,
                        help="coupling intervals (default: 1 and the scene's)")
    parser.add_argument("--where", nargs="+", choices=("child", "here"),
                        default=["child", "here"],
                        help="LAMMPS in a child process, in this one, or both")
    parser.add_argument("--json", help="also write the figures here")
    parser.add_argument("--conducts", choices=("auto", "no", "yes"), default="auto",
                        help="one state coupled every step: LAMMPS conducts (yes), the "
                             "contact list (no), or the bed's default (auto)")
    parser.add_argument("--own", action=argparse.BooleanOptionalAction, default=True,
                        help="also each state at its own scene interval (rows 'n own'; "
                             "K/K=1 against one state read as often)")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}; us per DEM step, 8 x 15 x 8 d_p, "
          f"phi 0.60")
    rows = []
    for shear_rate in args.shear_rates:
        scene = min(coupling_interval(case) for case in states(shear_rate, max(args.states)))
        intervals = args.intervals or sorted({1, scene})
        for where, interval in [(where, interval) for interval in intervals
                                 for where in args.where]:
            reference = None
            for count in args.states:
                conducts = {"auto": None, "no": False, "yes": True}[args.conducts] \
                    if count == 1 and interval == 1 else None
                figures = measure(states(shear_rate, count), interval, args.steps,
                                  same_process=where == "here", conducts=conducts)
                reference = reference or figures["wall"]
                figures.update(shear_rate=shear_rate, interval=interval, states=count,
                               scene_interval=scene, over_one=figures["wall"] / reference,
                               lammps=where)
                rows.append(figures)
                print(f"gamma_dot {shear_rate:g}  {where:5s}  n {interval:4d}  K {count:2d}  "
                      f"wall {figures['wall']:7.1f}  dem {figures['dem']:6.1f}  contacts "
                      f"{figures['contacts']:5.1f}  solve {figures['solve']:6.1f}  ipc "
                      f"{figures['ipc']:6.1f}  outside/dem {figures['outside']:5.2f}  "
                      f"K/K=1 {figures['over_one']:4.2f}", flush=True)
        for where in args.where if args.own else ():  # each state at its own interval
            reference = None
            for count in args.states:
                cases = states(shear_rate, count)
                base, own = own_intervals(cases)
                if reference is None or base != reference[0]:  # K = 1 read as often
                    reference = (base, measure(cases[:1], base, args.steps,
                                               same_process=where == "here")["wall"])
                figures = measure(cases, base, args.steps, same_process=where == "here",
                                  state_intervals=own if count > 1 else None)
                figures.update(shear_rate=shear_rate, interval=base, states=count,
                               scene_interval=base, state_intervals=own,
                               over_one=figures["wall"] / reference[1], lammps=where)
                rows.append(figures)
                print(f"gamma_dot {shear_rate:g}  {where:5s}  n own  K {count:2d}  "
                      f"wall {figures['wall']:7.1f}  dem {figures['dem']:6.1f}  contacts "
                      f"{figures['contacts']:5.1f}  solve {figures['solve']:6.1f}  ipc "
                      f"{figures['ipc']:6.1f}  outside/dem {figures['outside']:5.2f}  "
                      f"K/K=1 {figures['over_one']:4.2f}  (read every {base}; states "
                      f"{', '.join(map(str, sorted(set(own))))})", flush=True)
    if args.json:
        write_json_atomic(args.json, rows)


if __name__ == "__main__":
    main()
