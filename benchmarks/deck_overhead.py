"""Coupling overhead of ParScale's coupling mode (coupling.deck) against LIGGGHTS alone.

The same LIGGGHTS script three times in this process, in turn (A B C A B C ...): a static bed
of touching spheres on a simple cubic lattice (N = n^3, contact conduction on, a hot floor),
alone, and with ``fix ... couple/pascal couple_every 1`` (radial profiles, 10 nodes, coupled
every DEM step) with the exchange inside LIGGGHTS' call (``overlap=False``) and beside
LIGGGHTS' next step (the default: coupling.dem.script). Prints the wall time per DEM step of
each, their ratios, the split of the inside exchange (parscale step vs the rest) and what the
beside one still holds LIGGGHTS' thread for.

    .venv/bin/python benchmarks/deck_overhead.py [--side 22] [--steps 300] [--repeats 2]

side 22 gives 10,648 spheres. Both scripts run 10 + 10 steps before the timed run (the
first parscale step of a new batch costs about a second: kernel set-up). Timings are wall times of one process on a shared machine:
compare only the ratio measured in one run.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's packages

SCRIPT = """\
variable side index 22
variable steps index 300
atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
read_data spheres.data
neighbor 0.0006 bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype 5.e6
fix m2 all property/global poissonsRatio peratomtype 0.45
fix m3 all property/global coefficientRestitution peratomtypepair 1 0.3
fix m4 all property/global coefficientFriction peratomtypepair 1 0.5
fix conductivity all property/global thermalConductivity peratomtype 1.0
fix capacity all property/global thermalCapacity peratomtype 10.0
pair_style gran model hertz tangential history
pair_coeff * *
timestep 1e-5
fix floor all wall/gran model hertz tangential history primitive type 1 zplane 0.0 temperature 500.
fix heat all heat/gran/conduction initial_temperature 300.
fix integrate all nve/sphere
thermo 100000
run 10
{couple}
run 10
run ${{steps}}
"""
PASCAL = {
    "in.pascal": "particle_mesh nGridPoints 10\nparticle_data number_particles {count}\n"
                 "coupling liggghts\nmodel propertiesThermo heatThermalConductivity_solid\n"
                 "model propertiesThermo heatCapacity_solid\n"
                 "model propertiesThermo heatDensity_solid\n"
                 "model propertiesThermo heatTransferCoeff\n"
                 "modelEqn 1DSpherical heat BC0 1 BC1 2\ncontrol outputTimeStep 1000\n",
    "settings/model_heatThermalConductivity_solid.json": 1.0,
    "settings/model_heatCapacity_solid.json": 10.0,
    "settings/model_heatDensity_solid.json": 1000.0,
    "settings/model_heatTransferCoeff.json": 20.0,
}


def _write_case(folder: Path, coupled: bool, side: int) -> None:
    (folder / "pascal" / "settings").mkdir(parents=True, exist_ok=True)
    (folder / "pascal" / "0").mkdir(exist_ok=True)
    couple = "fix pascal all couple/pascal couple_every 1" if coupled else ""
    (folder / "in.liggghts").write_text(SCRIPT.format(couple=couple))
    d = 0.006  # touching spheres on a simple cubic lattice, written as a data file
    rows = [f"{i * side * side + j * side + k + 1} 1 {d} 1000 {(i + 0.5) * d} {(j + 0.5) * d} "
            f"{(k + 0.5) * d}" for i in range(side) for j in range(side) for k in range(side)]
    (folder / "spheres.data").write_text(
        f"spheres\n\n{side ** 3} atoms\n1 atom types\n\n0 {side * d} xlo xhi\n"
        f"0 {side * d} ylo yhi\n0 {side * d} zlo zhi\n\nAtoms\n\n" + "\n".join(rows) + "\n")
    for name, value in PASCAL.items():
        text = value.format(count=side**3 + 1) if isinstance(value, str) else json.dumps(
            {"properties": {"model": "const", "const_value": value}})
        (folder / "pascal" / name).write_text(text)
    (folder / "pascal" / "0" / "heat.json").write_text(json.dumps(
        {"name": "heat", "data": {"1": [300.0] * 10 + [300.0]}}))


def _alone(folder: Path, variables: dict) -> float:
    from liggghts.engine import Liggghts
    import os
    engine = Liggghts(screen=True, arguments=["-screen", str(folder / "log.screen")])
    cwd = os.getcwd()
    try:
        os.chdir(folder)
        lines = [f"variable {k} index {v}" for k, v in variables.items()]
        commands = lines + [line for line in (folder / "in.liggghts").read_text().splitlines()
                            if line.strip()]
        last_run = max(i for i, line in enumerate(commands) if line.startswith("run"))
        for line in commands[:last_run]:
            engine.command(line)
        started = time.perf_counter()
        engine.command(commands[last_run])
        return time.perf_counter() - started
    finally:
        os.chdir(cwd)
        engine.close()


def _coupled(folder: Path, variables: dict, integrator: str, overlap: bool):
    """(wall s per step of the last run, the summary, the exchanges run beside LIGGGHTS)."""
    from coupling.deck import CoupledDeck
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        deck = CoupledDeck.from_case(folder, variables=variables, vtk=False, overlap=overlap,
                                     particles={"integrator": integrator})
        try:
            summary = deck.run()
            beside = deck.side.overlapped
        finally:
            deck.close()
    steps, seconds = summary["run_walls"][-1]  # the last run: after the warm-up
    return seconds / steps, summary, beside


def _paired(coupled: list, alone: list) -> float:
    """Median over the repeats of coupled / alone - 1, each repeat's runs neighbours in time
    (the machine's speed drifts by up to 1.6x between repeats here, so a best of each can
    pair a fast alone with a slow coupled run)."""
    return float(sorted(c / a for c, a in zip(coupled, alone))[len(alone) // 2]) - 1.0


def main() -> None:
    parser = argparse.ArgumentParser(allow_abbrev=False)
    parser.add_argument("--side", type=int, default=22)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--integrator", default="backward_euler")
    arguments = parser.parse_args()
    variables = {"side": arguments.side, "steps": arguments.steps}
    alone, inside, beside, split, shares = [], [], [], [], []
    with tempfile.TemporaryDirectory(prefix="deck-overhead-") as scratch:
        warm = Path(scratch) / "warm-up"  # compile the parscale kernel in this process first
        _write_case(warm, True, 3)
        _coupled(warm, {"side": 3, "steps": 5}, arguments.integrator, False)
        for repeat in range(arguments.repeats):  # A B C A B C ...
            folder = Path(scratch) / f"alone{repeat}"
            _write_case(folder, False, arguments.side)
            alone.append(_alone(folder, variables) / arguments.steps)
            folder = Path(scratch) / f"inside{repeat}"
            _write_case(folder, True, arguments.side)
            seconds, summary, _ = _coupled(folder, variables, arguments.integrator, False)
            inside.append(seconds)
            split.append((summary["solver_time_s"] / summary["steps"],
                          (summary["coupling_time_s"] - summary["solver_time_s"])
                          / summary["steps"]))
            folder = Path(scratch) / f"beside{repeat}"
            _write_case(folder, True, arguments.side)
            seconds, summary, count = _coupled(folder, variables, arguments.integrator, True)
            beside.append(seconds)
            shares.append((summary["run_exchange_s"][-1] / summary["run_walls"][-1][0],
                           count / summary["exchanges"]))
    count = arguments.side ** 3
    best_alone, best_inside, best_beside = min(alone), min(inside), min(beside)
    print(f"{count} spheres, 10 nodes, coupled every step, {arguments.steps} steps, "
          f"integrator {arguments.integrator}, best of {arguments.repeats}")

    def row(name, times):
        print(f"{name:34s} {min(times) * 1e3:8.3f} ms/step   (all: "
              f"{', '.join(f'{t * 1e3:.3f}' for t in times)})")
    row("LIGGGHTS alone", alone)
    row("coupled, exchange inside the call", inside)
    solver, rest = min(split)
    print(f"  of which parscale step {solver * 1e3:.3f} ms, rest of the exchange "
          f"{rest * 1e3:.3f} ms (over all coupled steps)")
    row("coupled, exchange beside (default)", beside)
    held, fraction = min(shares)
    print(f"  {fraction:.1%} of the exchanges beside LIGGGHTS' next step; LIGGGHTS' thread "
          f"held {held * 1e3:.3f} ms per step of the timed run (its reading, the hand-over, "
          f"the join, the write-back)")
    print(f"overhead inside (coupled / alone - 1): best {best_inside / best_alone - 1:+.1%}, "
          f"median of the repeats {_paired(inside, alone):+.1%}")
    print(f"overhead beside (coupled / alone - 1): best {best_beside / best_alone - 1:+.1%}, "
          f"median of the repeats {_paired(beside, alone):+.1%}")
    # the two shares of the inside overhead: the particles' own step inside the run (what the
    # exchange costs however thin its glue: benchmarks/parscale_kernel_floor.py for how far
    # that step is from the bare arithmetic) and everything else
    print(f"shares inside: the parscale step is {solver / best_alone:.1%} of the DEM step; "
          f"reading and writing LIGGGHTS' Temp and the rest {rest / best_alone:.1%}")


if __name__ == "__main__":
    main()
