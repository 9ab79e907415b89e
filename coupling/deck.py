"""Radial temperature profiles in the particles of any LIGGGHTS script (ParScale's coupling mode).

:class:`CoupledDeck` runs a user's LIGGGHTS script as written, every command and every ``run``,
in Debian's LIGGGHTS (in-process), with one radial profile per atom. It is the one coupling
loop of the paper's Fig. 1 (:class:`coupling.loop.CouplingLoop`) on the DEM side of a script
(:class:`coupling.dem.script.LiggghtsScriptSide`, which *drives*: LIGGGHTS is the master, as in
ParScale, and calls the loop back every ``couple_every`` DEM steps) with the thermal state of a
changing population (:class:`coupling.population.PopulationState`: atoms inserted, deleted
and lost get and give up their profiles). The fluid is a model of :mod:`coupling.fluid_exchange`
or, for a ParScale case, the surface condition of ``pascal/`` (:class:`coupling.pascal_case.
PascalBoundary`); a two-way model gets its ``exchanged`` call from the one place that makes it.
What happens at each exchange is in those modules' docstrings; this module is the driver on
top: the script and settings checked before anything runs, the output rule, the run's status,
the progress, ParScale's time folders and VTK files, the summary.

Energy (:meth:`CoupledDeck.ledger`), to round-off:

    stored(t) - stored(0) = from_fluid + from_liggghts + from_boundary + inserted - removed
                            + reset

with from_liggghts the heat through Temp (walls; the contact heat between coupled particles sums
to zero), from_boundary the fixed heat rate of BC1 0, inserted/removed the stored heat of atoms
that came and went, reset the heat of ``heatReset``.

MPI (``comm``, an mpi4py communicator; ``python -m coupling run CASE --ranks N``): LIGGGHTS
runs on every rank; rank 0 gathers the atoms by id, holds every profile and writes the output
(:mod:`coupling.dem.script`); an error in the exchange is raised on every rank.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import tempfile
import time as _time
import warnings
from pathlib import Path
from typing import Callable

import numpy as np

from coupling import pascal_case as pc
from coupling.dem.script import LiggghtsScriptSide, portable, rebuilt
from coupling.loop import CouplingLoop
from coupling.options import DEFAULT_INTEGRATOR
from coupling.population import PopulationState
from liggghts.engine import LiggghtsInputError, preflight
from parscale.grid import SCHEMES
from parscale.integrators import one_step_integrators
from parscale.parscale_public import time_folder_name
from pyutils.cli import describe_os_error
from pyutils.io import (FolderNotOurs, claim_folder, hold_folder, scratch_folder,
                        write_json_atomic, write_text_atomic)

CALLBACK_FIX = "coupling_deck"
#: the fix before the heat fix at which an exchange run beside LIGGGHTS is joined (overlap)
JOIN_FIX = "coupling_deck_join"
#: in the output folder: where the result set stands (running, failed, complete)
STATUS = "coupling_status.json"
#: in the output folder: the script command being executed (rank 0), for the CLI's supervisor
PROGRESS = ".coupling_progress.json"
#: in the output folder: what this command wrote there (so that it replaces only its own)
MANIFEST = "coupling_outputs.json"
#: the shortest output interval whose time folders keep distinct ParScale names (%.6f)
MINIMUM_OUTPUT_STEP = 1e-6
#: the files a run writes into its output folder besides time folders
RUN_FILES = (STATUS, PROGRESS, MANIFEST, "coupling_summary.json", "log.screen", "log.liggghts",
             ".in.coupled_head", ".in.coupled_tail")


def output_in_case(output: str | os.PathLike, script: str | os.PathLike) -> bool:
    """Whether ``output`` is the ParScale case's own ``pascal/`` beside ``script`` (the user's
    folder: time folders go in beside the user's files, the lock inside it) rather than an
    output folder of the project's (claimed as every other command's, the lock beside it)."""
    return Path(output).resolve() == (Path(script).resolve().parent / pc.PASCAL).resolve()


def _time_name(name: str) -> float | None:
    """The time of a time folder's name: ParScale's (``%.6f``, what this command writes) or
    ``%.12g`` (what it wrote before it named them as ParScale does); None for other names."""
    try:
        value = float(name)
    except ValueError:
        return None
    return value if math.isfinite(value) and value >= 0 and name in (
        time_folder_name(value), f"{value:.12g}") else None


def write_status(output: Path, status: str, message: str | None = None) -> None:
    """``coupling_status.json``: running / failed (with the message) / complete."""
    record = {"status": status, "complete": status == "complete"}
    if message is not None:
        record["message"] = message
    path = Path(output) / STATUS
    try:
        write_json_atomic(path, record)
    except OSError:
        if status != "failed" or not path.is_file():
            raise
        # a full disk has no room for the atomic copy: rewrite the small file in place
        # (truncating frees its blocks first), so that the set never stays "running"
        with open(path, "w") as stream:
            stream.write(json.dumps(record) + "\n")


@dataclasses.dataclass(frozen=True)
class ParticleSettings:
    """The particles' own material and the radial model (validated; ValueError names the field).

    nodes          radial nodes, integer in [3, 100]
    conductivity   lambda_p [W/m/K] > 0
    density        rho_p [kg/m3] > 0, or None: LIGGGHTS' own (rmass over the sphere's volume)
    heat_capacity  c_p [J/kg/K] > 0, or None: LIGGGHTS' thermalCapacity of the atom's type
    scheme         parscale scheme (compact4 default)
    integrator     a one-step integrator of parscale's registry
                   (parscale.integrators.one_step_integrators): the coupling's one default
                   (coupling.options.DEFAULT_INTEGRATOR, backward_euler), crank_nicolson,
                   exponential, ...
    initial        {atom id: node temperatures (nodes values) [K]} for atoms to start from a
                   profile; others start uniform at LIGGGHTS' Temp
    """

    nodes: int = 10
    conductivity: float = 1.0
    density: float | None = None
    heat_capacity: float | None = None
    scheme: str = "compact4"
    integrator: str = DEFAULT_INTEGRATOR
    initial: dict | None = None

    def __post_init__(self):
        if isinstance(self.nodes, bool) or not isinstance(self.nodes, (int, np.integer)) \
                or not 3 <= self.nodes <= 100:
            raise ValueError(f"nodes = {self.nodes!r}: allowed an integer in [3, 100]")
        for name in ("conductivity", "density", "heat_capacity"):
            value = getattr(self, name)
            if value is None and name != "conductivity":
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0:
                raise ValueError(f"{name} = {value!r}: allowed a finite number > 0")
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme = {self.scheme!r}: allowed {', '.join(SCHEMES)}")
        allowed = one_step_integrators()  # parscale's registry: what holds a reset exactly
        if self.integrator not in allowed:
            raise ValueError(f"integrator = {self.integrator!r}: allowed "
                             f"{', '.join(allowed)}")


class CoupledDeck:
    """A LIGGGHTS script with a radial profile in every atom.

    >>> deck = CoupledDeck("in.mydeck", particles=ParticleSettings(nodes=10, conductivity=1.0),
    ...                    fluid=ConstantExchange(100.0, 300.0))   # doctest: +SKIP
    >>> summary = deck.run()                                       # doctest: +SKIP

    ``script``: a LIGGGHTS input script. With ``fix ID all couple/pascal ... couple_every n`` in
    it that line becomes the coupling; without, the coupling fix is inserted before the
    script's first ``run`` and couples every ``couple_every`` steps. ``fluid``: anything with
    ``heat_transfer(particles) -> (alpha, T_f)`` (:mod:`coupling.fluid_exchange`), or None for a
    ParScale case (:meth:`from_case`, alpha and T_f from ``pascal/``). ``output``: the folder of
    the time folders and VTK files (made if missing; results are written complete or not).
    """

    def __init__(self, script: str | os.PathLike, particles: ParticleSettings | None = None,
                 fluid=None, *, couple_every: int = 1, output: str | os.PathLike | None = None,
                 output_step: float | None = None, vtk: bool = True, log: bool = True,
                 pascal: pc.PascalSettings | None = None, variables: dict | None = None,
                 couple_before_run: int = 0,
                 progress: Callable[[str], None] | None = None, comm=None,
                 force: bool = False, progress_every: float = 10.0, overlap: bool = True):
        self.comm = comm if comm is not None and comm.Get_size() > 1 else None
        #: serial: run the exchange of a quiet step beside LIGGGHTS' next step (the same
        #: numbers; coupling.dem.script); False: every exchange inside LIGGGHTS' call
        self.overlap = bool(overlap)
        #: replace this command's own earlier output in the output folder (never the user's)
        self.force = bool(force)
        #: what an earlier run had left and this one replaced (``force``)
        self.replaced: list[str] = []
        self.rank = 0 if self.comm is None else self.comm.Get_rank()
        self.script_path = Path(script).resolve()
        self.script = pc.read_script(self.script_path)
        if self.script.couple is None:
            if isinstance(couple_every, bool) or not isinstance(couple_every, int) \
                    or couple_every < 1:
                raise ValueError(f"couple_every = {couple_every!r}: allowed an integer >= 1")
            self.couple_every = couple_every
            self.couple_before_run = couple_before_run
            if self.script.heat_fix is None:
                raise pc.CaseError(self.script_path.name, "no 'fix ID all heat/gran "
                                   "initial_temperature T' (or heat/gran/conduction): the "
                                   "coupling needs LIGGGHTS' Temp")
            if self.script.capacity_fix is None:
                raise pc.CaseError(self.script_path.name, "no 'fix ID all property/global "
                                   "thermalCapacity peratomtype ...'")
        else:
            self.couple_every = self.script.couple_every
        self.pascal = pascal
        if pascal is not None:
            particles = ParticleSettings(nodes=pascal.nodes, conductivity=pascal.conductivity,
                                         density=pascal.density,
                                         heat_capacity=pascal.heat_capacity,
                                         scheme=(particles or ParticleSettings).scheme,
                                         integrator=(particles or ParticleSettings).integrator,
                                         initial={i: p for i, (p, _) in pascal.initial.items()})
            if fluid is None:  # pascal/'s surface condition
                fluid = pc.PascalBoundary(pascal, self.script)
            elif pascal.boundary_code != 2:
                raise ValueError("fluid: a fluid model needs pascal/'s convective surface "
                                 "condition (modelEqn ... BC1 2); this case has BC1 "
                                 f"{pascal.boundary_code} (a fixed heat rate)")
            elif not callable(getattr(fluid, "heat_transfer", None)):
                raise ValueError("fluid must provide heat_transfer(particles) -> (alpha, T_f)")
            output_step = pascal.output_step if output_step is None else output_step
        elif fluid is None:
            raise ValueError("fluid: give a fluid model (e.g. ConstantExchange(alpha, T_f)) "
                             "or use CoupledDeck.from_case for a ParScale case")
        elif not callable(getattr(fluid, "heat_transfer", None)):
            raise ValueError("fluid must provide heat_transfer(particles) -> (alpha, T_f)")
        self.particles = particles if particles is not None else ParticleSettings()
        self.fluid = fluid
        if output_step is not None and not (isinstance(output_step, (int, float))
                                            and math.isfinite(output_step) and output_step > 0):
            raise ValueError(f"output_step = {output_step!r}: allowed a number > 0 s")
        if output_step is not None and output_step < MINIMUM_OUTPUT_STEP:
            raise ValueError(f"outputTimeStep {output_step:g} s: the time folders are named "
                             f"as ParScale names them, with six decimals (%.6f), so two "
                             f"output times would share one; allowed: >= 1e-6 s")
        self.output_step = output_step
        self.output = Path(output) if output is not None else \
            self.script_path.parent / "coupling_output"
        self.vtk = vtk
        self.log = log
        #: told a progress line (run, step, simulated time, exchanges, time left) at most
        #: every ``progress_every`` seconds of wall time during a coupled run (rank 0)
        self.progress = progress
        self.progress_every = float(progress_every)
        self._last_progress = 0.0
        #: LIGGGHTS index variables set before the script (a script's 'variable x index v'
        #: keeps the value given here): reduced sizes without editing the script
        self.variables = {str(k): str(v) for k, v in (variables or {}).items()}
        self.engine = None  # LIGGGHTS (liggghts.engine.Liggghts) while the script runs
        self._lock = None  # the output folder's lock (rank 0, while running)

    @classmethod
    def from_case(cls, case_dir: str | os.PathLike, script: str = pc.DEFAULT_SCRIPT, *,
                  output: str | os.PathLike | None = None, fluid=None,
                  **options) -> "CoupledDeck":
        """A ParScale case folder: ``script`` with couple/pascal and ``pascal/``. Output goes
        into ``pascal/`` (time folders, as ParScale) unless ``output`` is given. ``fluid``: a
        fluid model in place of pascal/'s alpha and T_f (``python -m coupling run --fluid``;
        pascal/ must have the convective condition, BC1 2)."""
        case_dir = Path(case_dir)
        path = case_dir / script
        parsed = pc.read_script(path)
        if parsed.couple is None:
            raise pc.CaseError(path.name, "no 'fix ID all couple/pascal ...' in the script: "
                                          "nothing to couple")
        settings = pc.read_pascal(case_dir)
        for name in parsed.pulled:
            if name == "heatTransCoeff" and settings.boundary_code != 2:
                raise pc.CaseError(f"{path.name}:{parsed.properties[name].line}",
                                   "heatTransCoeff needs the convective surface condition "
                                   "(modelEqn ... BC1 2)")
        particles = ParticleSettings(nodes=settings.nodes, conductivity=settings.conductivity,
                                     **{k: v for k, v in options.pop("particles", {}).items()})
        return cls(path, particles, fluid, pascal=settings,
                   output=output if output is not None else case_dir / pc.PASCAL, **options)

    # ================================================================== running
    def run(self) -> dict:
        """Pre-flight the script (LIGGGHTS' own parser in a child process), then run it all
        in-process with the coupling. Returns the summary (also written as
        ``coupling_summary.json``, last, so that its presence marks a complete result).

        ``coupling_status.json`` in the output folder says where the result set stands:
        ``running`` from the start (a process that LIGGGHTS ended, which calls exit() on an
        ERROR during a run, leaves it so: the CLI's supervisor then names the error and marks
        it ``failed``), ``failed`` with the message of an error raised here, ``complete``
        after the summary. The time folders of an incomplete set are not a result."""
        try:
            try:
                summary = self._run()
            except FolderNotOurs:
                raise  # another run's or the user's folder: its status is not ours to write
            except BaseException as error:
                if self.rank == 0 and self.output.is_dir():
                    text = describe_os_error(error, self.output) \
                        if isinstance(error, OSError) \
                        else f"{type(error).__name__}: {error}"
                    write_status(self.output, "failed", text)
                raise
            if self.rank == 0:
                write_status(self.output, "complete")
                (self.output / PROGRESS).unlink(missing_ok=True)  # ours; kept only on failure
            return summary
        finally:
            if self._lock is not None:  # after the status: the set is ours until then
                self._lock.close()
                self._lock = None

    def _run(self) -> dict:
        summary_path = self.output / "coupling_summary.json"
        lines = self._prefix() + (pc.translated_lines(self.script)
                                  if self.script.couple is not None
                                  else self._with_inserted_fix())
        error = None
        if self.rank == 0:
            try:
                inside = output_in_case(self.output, self.script_path)
                if inside:
                    self.output.mkdir(parents=True, exist_ok=True)
                # one run at a time writes this output (a case run twice at once: refused)
                self._lock = hold_folder(self.output, inside=inside)
                self._claim_output(inside)
                write_status(self.output, "running")
                self._preflight()
            except (LiggghtsInputError, OSError, FolderNotOurs) as caught:
                error = caught
        if self.comm is not None:
            error = self.comm.bcast(error, root=0)
        if error is not None:
            raise error
        lines, join = self._with_join(lines)
        split = next(i for i, line in enumerate(lines)
                     if line.startswith("fix ") and " external pf/callback " in line
                     and line.split()[1] != JOIN_FIX) + 1
        started = _time.perf_counter()
        self._origin = {command.text: command for command in self.script.commands}
        self.outputs_written = 0
        self._last_progress = 0.0
        self.side = LiggghtsScriptSide(
            lines[:split], lines[split:], lines[split - 1].split()[1], script=self.script,
            folder=self.script_path.parent, screen=self.output / "log.screen",
            log=self.output / "log.liggghts" if self.log else None, scratch=self.output,
            comm=self.comm, on_command=self._progress, join_fix=join,
            copied=self._copied_fields(), waits=self._writes_next)
        self.side.reads_geometry = bool(getattr(self.fluid, "needs_geometry", True))
        self.state = PopulationState(self.particles, self.fluid, pascal=self.pascal)
        self.loop = CouplingLoop(None, self.side, states=self.state,
                                 on_exchange=self._after_exchange)
        self.engine = None
        self.loop.start()
        self.engine = self.side.engine
        self.loop.drive()
        finished = _time.perf_counter()
        if self.comm is not None:  # rank 0 holds the profiles: it writes, all return its summary
            summary, error = None, None
            if self.rank == 0:
                try:
                    summary = self._finish(summary_path, finished - started, finished)
                except BaseException as caught:  # noqa: BLE001 - raised on every rank below
                    error = caught
            summary, error = self.comm.bcast((summary, portable(error)), root=0)
            if error is not None:
                raise rebuilt(error)
            return summary
        return self._finish(summary_path, finished - started, finished)

    # ------------------------------------------------------------------ what the run shows
    @property
    def solver(self):
        """The particles' parscale batch (rows: :attr:`ids`), None before any atom."""
        return self.state.solver

    @property
    def ids(self) -> np.ndarray:
        """The atom id of every row."""
        return self.state.ids

    @property
    def time(self) -> float:
        """Coupled time [s] since the first exchange."""
        return self.state.time

    @property
    def exchanges(self) -> int:
        return self.state.exchanges if hasattr(self, "state") else 0

    def ledger(self) -> dict:
        """Heat since the coupling started [J] (:meth:`coupling.population.PopulationState.
        energy_ledger`); residual = stored change - all sources."""
        return self.state.energy_ledger()

    def _after_exchange(self, reading) -> None:
        """After every exchange (the loop's): a time folder when one is due, a progress line."""
        if self.output_step is not None and reading.interval > 0 \
                and pc.output_due(self.time, self.output_step, self.outputs_written):
            self._write_output()
        self._report(reading.step)

    def _claim_output(self, inside: bool) -> None:
        """The output rule, before anything runs. A folder of the project's (``-o DIR``): new,
        empty, or an earlier output (replaced whole with ``force``). The case's ``pascal/``
        (the user's): this run's files and time folders go in beside the user's, never over
        one this command did not write (MANIFEST says what it wrote); an earlier run's are
        replaced only with ``force`` (and named in :attr:`replaced`); a time folder of the
        user's that this run would write is refused."""
        if not inside:
            claim_folder(self.output, force=self.force)
            self._entries = []
            self._record()
            return
        out = self.output
        try:
            ours = set(json.loads((out / MANIFEST).read_text())["entries"])
        except (OSError, ValueError, KeyError, TypeError):
            ours = set()
        earlier = sorted(name for name in ours if (out / name).exists()
                         and (name in RUN_FILES or _time_name(name) is not None
                              or name.endswith(".vol_avg")))
        theirs = [name for name in RUN_FILES if (out / name).exists() and name not in ours]
        if theirs:
            raise FolderNotOurs(f"{out / theirs[0]} was not written by this command (it is "
                                f"not in {MANIFEST}): refusing to replace it; move it, or "
                                f"write elsewhere with -o DIR")
        step, clashes = self.output_step, []
        for entry in out.iterdir():  # a time folder of the user's that this run would write
            time = _time_name(entry.name)
            if step is not None and time and entry.is_dir() and entry.name not in ours \
                    and abs(time / step - round(time / step)) < 1e-6:
                clashes.append(entry.name)
        clashes.sort(key=float)
        if clashes:
            raise FolderNotOurs(f"{out} holds time folder(s) {', '.join(clashes[:5])} that "
                                f"this command did not write (a ParScale run's, or yours) and "
                                f"that this run would write (outputTimeStep {step:g} s): "
                                f"move them, or write elsewhere with -o DIR")
        if earlier and not self.force:
            shown = ", ".join(earlier[:8]) + (", ..." if len(earlier) > 8 else "")
            raise FolderNotOurs(f"{out} holds an earlier run's output of this command "
                                f"({shown}): pass --force to replace it (only what "
                                f"{MANIFEST} lists), or write elsewhere with -o DIR")
        for name in earlier:  # force: this command's own, as its manifest lists them
            target = out / name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            else:
                target.unlink()
        self.replaced = earlier
        self._entries = []
        self._record()

    def _record(self, *names: str) -> None:
        """Add ``names`` to what this run wrote into the output (MANIFEST, atomically)."""
        self._entries = sorted(set(self._entries) | set(names) | set(RUN_FILES))
        write_json_atomic(self.output / MANIFEST, {
            "made_by": "python -m coupling run (coupling.deck)", "entries": self._entries})

    def _finish(self, summary_path: Path, wall: float, finished: float) -> dict:
        side, state = self.side, self.state
        first = side.first_exchange_at
        coupled_wall = finished - first if first else 0.0
        if self.solver is None and not state.all_gone:
            steps = side.coupled_steps
            if side.last_step is None and steps == 0:
                raise RuntimeError("the coupling was never called: the script has no run "
                                   "after the coupling fix")
            if self.exchanges == 0 and side.last_step is not None and not self.ids.size:
                raise RuntimeError(f"no atoms at any coupling step: the {steps} DEM steps "
                                   f"after the coupling fix never had an atom to couple")
            raise RuntimeError(f"no coupling exchange happened: the runs after the coupling "
                               f"fix made {steps} DEM steps, fewer than couple_every = "
                               f"{self.couple_every}")
        if self.exchanges == 0:
            warnings.warn(f"no coupling exchange happened (couple_every = "
                          f"{self.couple_every} DEM steps): the profiles are the start's")
        if self.solver is None:  # every atom left (lost, deleted): the ledger up to then
            warnings.warn(f"every atom left LIGGGHTS (lost or deleted) by step "
                          f"{side.last_step}: {state.removed_count} removed with their stored "
                          f"heat; the summary holds the ledger up to then, no profiles")
        self._write_output(final=True)
        radius_json = None
        if self.pascal is not None and self.pascal.radius:
            bad = state.radius_mismatch
            radius_json = {"checked": state.radius_checked, "different": len(bad),
                           "first": [{"id": i, "file": f, "liggghts": r} for i, f, r in bad[:5]]}
            if bad:
                ident, listed, actual = bad[0]
                warnings.warn(f"{pc.PASCAL}/0/radius.json: {len(bad)} of {state.radius_checked} "
                              f"listed atoms have another radius than LIGGGHTS' (first: id "
                              f"{ident}, {listed:g} m in the file, {actual:g} m in LIGGGHTS); "
                              f"LIGGGHTS' radius is used, as ParScale's coupled mode pulls it "
                              f"from LIGGGHTS every coupling step")
        never = state.never_seen
        if never:
            warnings.warn(f"{len(never)} id(s) in the initial profiles never appeared in "
                          f"LIGGGHTS (first: {never[:5]}); they were ignored")
        timings = self.loop.timings
        summary = {"script": str(self.script_path), "couple_every": self.couple_every,
                   "nodes": self.particles.nodes, "scheme": self.particles.scheme,
                   "integrator": self.particles.integrator, "exchanges": self.exchanges,
                   "steps": state.steps_coupled, "time": self.time,
                   "atoms_final": int(self.ids.size), "inserted": state.inserted_count,
                   "removed": state.removed_count, "ids_never_seen": never,
                   "outputs": self.outputs_written, "ledger": self.ledger(),
                   "wall_time_s": wall, "coupled_wall_time_s": coupled_wall,
                   "coupling_time_s": side.timings["exchange"],
                   "solver_time_s": state.solver_time,
                   "run_walls": side.run_walls, "run_exchange_s": side.run_exchange,
                   "exchanges_beside": side.overlapped, "pushed": self.script.pushed,
                   "pulled": self.script.pulled,
                   "ranks": 1 if self.comm is None else self.comm.Get_size(),
                   "rank_changes": side.rank_changes, "radius_json": radius_json,
                   "replaced": self.replaced, "loop_coupling_time_s": timings["coupling"],
                   "fluid": repr(self.fluid), "fluid_ledger": getattr(
                       self.fluid, "energy_ledger", lambda: None)()}
        write_json_atomic(summary_path, summary)
        return summary

    def close(self) -> None:
        """Close LIGGGHTS (the loop's DEM side)."""
        loop = getattr(self, "loop", None)
        if loop is not None:
            loop.close()
        self.engine = None

    def _with_join(self, lines: list[str]) -> tuple[list[str], str | None]:
        """``lines`` with the join fix of an exchange run beside LIGGGHTS before the script's
        first fix (so that LIGGGHTS calls it before any fix that reads Temp at post_force:
        a wall with a temperature, the heat fix), and its id; serial, a script without
        jumps. Else ``lines`` and None."""
        first = next((i for i, line in enumerate(lines) if line.split()[:1] == ["fix"]), None)
        if not self.overlap or self.comm is not None or first is None or any(
                line.split()[0] in ("jump", "label") for line in lines if line.split()):
            return lines, None
        return lines[:first] + [f"group {pc.EMPTY_GROUP} subtract all all",
                                f"fix {JOIN_FIX} {pc.EMPTY_GROUP} external pf/callback 1 1"] \
            + lines[first:], JOIN_FIX

    def _copied_fields(self) -> tuple[str, ...]:
        """LIGGGHTS' atom fields the fluid model reads (copied for an overlapped exchange)."""
        from coupling.states import fluid_fields
        names = {"positions": "x", "velocities": "v", "radii": "radius"}
        fields = fluid_fields([self.fluid]) if self.fluid is not None else set(names)
        return tuple(names[field] for field in sorted(fields) if field in names)

    def _writes_next(self, interval: float) -> bool:
        """Whether the exchange of ``interval`` [s] will write a time folder (its atoms'
        positions are read then: it runs inside LIGGGHTS' call)."""
        return self.output_step is not None and pc.output_due(
            self.state.time + interval, self.output_step, self.outputs_written)

    def _prefix(self) -> list[str]:
        return [f"variable {name} index {value}" for name, value in self.variables.items()]

    def _with_inserted_fix(self) -> list[str]:
        lines, placed = [], False
        runs = [c for c in self.script.commands if c.tokens[0] == "run"]
        if not runs:
            raise pc.CaseError(self.script_path.name, "no 'run' command: nothing to couple")
        try:
            target = runs[self.couple_before_run]
        except (IndexError, TypeError):
            raise ValueError(f"couple_before_run = {self.couple_before_run!r}: the script has "
                             f"{len(runs)} run commands") from None
        for command in self.script.commands:
            if not placed and command is target:
                n = self.couple_every
                lines += [f"group {pc.EMPTY_GROUP} subtract all all",
                          f"fix {CALLBACK_FIX} {pc.EMPTY_GROUP} external pf/callback {n} {n}"]
                placed = True
            lines.append(command.text)
        if not placed:
            raise pc.CaseError(self.script_path.name, "no 'run' command: nothing to couple")
        return lines

    def _preflight(self) -> None:
        """LIGGGHTS' own parser on the script (coupling fix left out, runs as run 0) in a child
        process: a LIGGGHTS ERROR becomes a LiggghtsInputError naming the script."""
        folder = self.script_path.parent
        handle, name = tempfile.mkstemp(prefix=".coupling_preflight_", suffix=".in",
                                        dir=folder)
        try:
            with os.fdopen(handle, "w") as stream:
                stream.write("\n".join(self._prefix() + pc.preflight_lines(self.script))
                             + "\n")
            try:
                preflight(name)
            except LiggghtsInputError as error:
                command = _failing_command(error.output)
                where = f" (at: {command})" if command else ""
                raise LiggghtsInputError(f"{self.script_path.name}: "
                                         f"{error.message.split(': ', 1)[-1]}{where}",
                                         error.output) from None
        finally:
            os.unlink(name)

    def _report(self, step: int) -> None:
        """One progress line, at most every ``progress_every`` seconds (rank 0)."""
        now = _time.perf_counter()
        if self.progress is None or now - self._last_progress < self.progress_every:
            return
        self._last_progress = now
        text = f"progress: t = {self.time:.6g} s, {self.exchanges} exchanges"
        target = self.side.run_target
        if target is not None and target[1] > 0:
            first, total, line, started = target
            done = min(max(step - first, 0), total)
            text += f"; {line.split()[0]} {done}/{total} steps ({100 * done / total:.0f} %)"
            if done > 0:
                left = (now - started) * (total - done) / done
                text += f", about {left:.0f} s left in this run"
        self.progress(text)

    def _progress(self, line: str | None) -> None:
        """Record the script command LIGGGHTS is about to execute (PROGRESS in the output)."""
        command = None if line is None else self._origin.get(line)
        text = "" if line is None else line
        write_text_atomic(self.output / PROGRESS, json.dumps(
            {"line": command.line if command is not None else None,
             "command": command.text if command is not None else text,
             "exchanges": self.exchanges}) + "\n")

    # ================================================================== output
    def _write_output(self, final: bool = False) -> None:
        """A time folder in ParScale's layout (heat.json, heatAv.json, heatFlux.json) and a
        VTK file of the particles with their profiles; each folder complete or absent."""
        if self.solver is None or (final and self.output_step is not None):
            return
        self.outputs_written += 1
        name = self.pascal.equation if self.pascal is not None else "heat"
        solver, state = self.solver, self.state
        profiles = solver.temperature
        if profiles.shape[0] != self.particles.nodes:  # lumped: ParScale's layout, N nodes
            profiles = np.repeat(profiles, self.particles.nodes, axis=0)
        mean = solver.mean_temperature
        alpha, fluid_temperature, heat_rate = state.last_surface
        boundary = np.broadcast_to(np.asarray(
            heat_rate if (self.pascal is not None and self.pascal.boundary_code == 0)
            else fluid_temperature, dtype=float), self.ids.shape)
        rate = solver.surface_heat_rate + np.broadcast_to(np.asarray(heat_rate, dtype=float),
                                                          self.ids.shape)
        folder_name = time_folder_name(self.time)  # ParScale's name (%.6f: 0.020000)
        final_folder = self.output / folder_name
        if final_folder.exists() or final_folder.is_symlink():  # not ours: never replaced
            raise FolderNotOurs(f"{final_folder} exists and was not written by this run: "
                                f"refusing to replace it (move it, or write elsewhere with "
                                f"-o DIR)")
        self._record(folder_name, *([f"{name}.vol_avg"] if self.pascal is not None
                                    and self.pascal.write_volume_average else []))
        scratch = scratch_folder(self.output, f".{folder_name}.")
        try:
            self._write_time_folder(scratch, name, profiles, boundary, mean, rate)
        except BaseException:  # a full disk: the partial folder would keep it full
            shutil.rmtree(scratch, ignore_errors=True)
            raise
        os.replace(scratch, final_folder)
        if self.pascal is not None and self.pascal.write_volume_average:
            with open(self.output / f"{name}.vol_avg", "a") as stream:
                stream.write(f"{self.time:g} \t {float(np.mean(mean)):g} \n")

    def _write_time_folder(self, scratch: Path, name: str, profiles, boundary, mean,
                           rate) -> None:
        keys = [str(int(i)) for i in self.ids]
        write_json_atomic(scratch / f"{name}.json", {"name": name, "data": {
            k: [*map(float, profiles[:, r]), float(boundary[r])] for r, k in enumerate(keys)}},
            indent=None)
        write_json_atomic(scratch / f"{name}Av.json", {"name": f"{name}Av", "data": {
            k: [float(mean[r])] for r, k in enumerate(keys)}}, indent=None)
        write_json_atomic(scratch / f"{name}Flux.json", {"name": f"{name}Flux", "data": {
            k: [float(rate[r])] for r, k in enumerate(keys)}}, indent=None)
        if self.vtk:
            self._write_vtk(scratch / "particles.vtu", profiles, mean)

    def _write_vtk(self, path: Path, profiles: np.ndarray, mean: np.ndarray) -> None:
        import meshio  # only when VTK output is asked for (its import costs ~0.3 s at start-up)

        points = self.side.row_field("x")
        cells = [("vertex", np.arange(points.shape[0]).reshape(-1, 1))]
        data = {"id": self.ids.astype(np.int64),
                "radius": self.side.row_field("radius"),
                "surface_temperature": profiles[-1].copy(),
                "centre_temperature": profiles[0].copy(),
                "mean_temperature": mean.copy(),
                "profile": np.ascontiguousarray(profiles.T)}
        meshio.write_points_cells(str(path), points, cells, point_data=data)


def _failing_command(output: str) -> str | None:
    """With echo on, the command before LIGGGHTS' ERROR line is the one it rejected."""
    lines = [line for line in output.splitlines() if line.strip()]
    for index, line in enumerate(lines):
        if line.startswith("ERROR") and index > 0:
            return lines[index - 1].strip()
    return None


def run_case(case_dir: str | os.PathLike, script: str = pc.DEFAULT_SCRIPT, **options) -> dict:
    """Read and run a ParScale case folder (the CLI's ``run``); returns the summary."""
    deck = CoupledDeck.from_case(case_dir, script, **options)
    try:
        return deck.run()
    finally:
        deck.close()
