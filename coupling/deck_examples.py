"""The project's coupled example scenes (liggghts/examples/), run and reduced to a result dict.

* ``poured_bed_gas_cooling``: spheres poured into a box, then cooled by a gas at fixed alpha and
  T_f; no contact conduction (ParScale's tutorial situation);
* ``hot_wall_bed``: the same bed heated through a hot floor (LIGGGHTS' ``wall/gran ...
  temperature`` with ``heat/gran/conduction``: Debian's LIGGGHTS 3.8 has wall heat transfer),
  contact conduction on, a gas around.

:func:`run_example` runs a scene three ways on the same script: coupled with radial profiles
(the case's 10 nodes), coupled with lumped particles (one temperature each, the same loop), and
LIGGGHTS alone (the coupling fix left out, same runs) for the time per step; it returns the
numbers a stage reports (no charts, nothing printed). ``reduced=True`` is the CI size: 40
spheres, short runs.
"""
from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import numpy as np

from coupling import pascal_case as pc
from coupling.deck import CoupledDeck
from liggghts.engine import Liggghts
from parscale.recommend import recommend

EXAMPLES = Path(__file__).resolve().parents[1] / "liggghts" / "examples"
SCENES = {"poured_bed_gas_cooling": "coolSteps", "hot_wall_bed": "heatSteps"}
MARKER = ".coupling_example"


def sizes(name: str, reduced: bool) -> dict:
    """The LIGGGHTS index variables of a scene's size (None: the script's own, full size)."""
    if not reduced:
        return {}
    return {"nParticles": 40, "settleSteps": 15000, SCENES[name]: 4000, "dumpEvery": 100000}


def _work_copy(name: str, work_dir: Path, label: str) -> Path:
    target = work_dir / f"{name}_{label}"
    if target.exists():
        if not (target / MARKER).is_file():
            raise FileExistsError(f"{target} exists and was not made by run_example: "
                                  f"not touching it")
        shutil.rmtree(target)
    shutil.copytree(EXAMPLES / name, target)
    (target / MARKER).write_text("made by coupling.deck_examples.run_example\n")
    return target


def _uncoupled_seconds(case: Path, variables: dict) -> tuple[float, int]:
    """LIGGGHTS alone on the scene's script without the coupling fix: wall seconds of the
    runs after the coupling would start, and their DEM steps."""
    script = pc.read_script(case / pc.DEFAULT_SCRIPT)
    lines = [f"variable {k} index {v}" for k, v in variables.items()]
    before, after = [], []
    for command in script.commands:
        if command is script.couple:
            before, lines = lines, []
            continue
        lines.append(command.text)
    after = lines
    engine = Liggghts(screen=True, arguments=["-screen", str(case / "log.uncoupled")])
    try:
        cwd = os.getcwd()
        os.chdir(case)
        try:
            for line in before:
                engine.command(line)
            start_step = engine.timestep_number
            started = time.perf_counter()
            for line in after:
                engine.command(line)
            return time.perf_counter() - started, engine.timestep_number - start_step
        finally:
            os.chdir(cwd)
    finally:
        engine.close()


def run_example(name: str, work_dir: str | Path, *, reduced: bool = True,
                lumped: bool = True, uncoupled: bool = True) -> dict:
    """Run scene ``name`` in copies under ``work_dir``; returns a dict of its results:
    ``summary`` (the coupled run's, with the heat ``ledger``), the final mean / surface / centre
    temperature over the particles, ``lumped_mean_temperature`` and the relative difference of
    the heat exchanged (1-D vs lumped), ``seconds_per_step`` coupled and alone, the Biot number
    (alpha d / lambda of the case) and parscale's ``recommend`` for it."""
    if name not in SCENES:
        raise ValueError(f"unknown example {name!r}; known: {', '.join(SCENES)}")
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    variables = sizes(name, reduced)
    result: dict = {"scene": name, "reduced": reduced, "variables": variables}
    case = _work_copy(name, work_dir, "profiles")
    deck = CoupledDeck.from_case(case, variables=variables, vtk=not reduced)
    try:
        summary = deck.run()
        solver = deck.solver
        result.update(mean_temperature=float(np.mean(solver.mean_temperature)),
                      surface_temperature=float(np.mean(solver.surface_temperature)),
                      centre_temperature=float(np.mean(solver.centre_temperature)),
                      largest_centre_surface_difference=float(np.max(np.abs(
                          solver.centre_temperature - solver.surface_temperature))))
        settings = deck.pascal
    finally:
        deck.close()
    result["summary"] = summary
    result["seconds_per_step_coupled"] = summary["coupled_wall_time_s"] / max(summary["steps"], 1)
    radius = 3e-3  # the scenes' spheres (in.liggghts: variable radius)
    biot = settings.heat_transfer_coefficient * 2 * radius / settings.conductivity
    result["biot"] = biot
    if biot > 0:
        advice = recommend(biot)
        result["recommend"] = {"model": advice.model, "nodes": advice.nodes,
                               "estimated_error": advice.estimated_error,
                               "lumped_error": advice.lumped_error}
    if lumped:
        case_lumped = _work_copy(name, work_dir, "lumped")
        deck = CoupledDeck.from_case(case_lumped, variables=variables, vtk=False,
                                     particles={"scheme": "lumped"})
        try:
            lumped_summary = deck.run()
            result["lumped_mean_temperature"] = float(np.mean(deck.solver.mean_temperature))
        finally:
            deck.close()
        full = summary["ledger"]["stored_change"]
        result["lumped_ledger"] = lumped_summary["ledger"]
        result["lumped_relative_heat_difference"] = \
            (lumped_summary["ledger"]["stored_change"] - full) / full if full else 0.0
    if uncoupled:
        seconds, steps = _uncoupled_seconds(_work_copy(name, work_dir, "alone"), variables)
        result["seconds_per_step_alone"] = seconds / max(steps, 1)
        result["coupled_over_alone"] = result["seconds_per_step_coupled"] \
            / result["seconds_per_step_alone"]
    return result
