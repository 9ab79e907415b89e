"""Radial temperature profiles in the particles of any LIGGGHTS script (ParScale's coupling mode).

:class:`CoupledDeck` runs a user's LIGGGHTS script as written, every command and every ``run``,
in Debian's LIGGGHTS (in-process, :mod:`liggghts.engine`), with parscale's
:class:`~parscale.ParticleHeatSolver` holding one radial profile per atom. LIGGGHTS is the
master, as in ParScale and in the paper's Fig. 1: every ``couple_every`` DEM steps LIGGGHTS
calls the exchange from ``fix external pf/callback`` (:mod:`liggghts.callback`), which

1. maps the atoms by id (they are re-sorted and migrate); atoms that appeared since the last
   exchange get a profile (``0/heat.json`` by id if listed, else uniform at LIGGGHTS' Temp),
   atoms that left take their stored heat out of the ledger;
2. reads the heat LIGGGHTS put into each particle over the interval: contact conduction, walls
   with a temperature, anything that changes Temp, from Temp's own integration (the
   accumulator of :mod:`coupling.exchange`, with LIGGGHTS' m c_p = rmass x thermalCapacity of
   the type) plus this step's heatFlux, which LIGGGHTS adds only after the call;
3. advances every profile over the interval with the surface flux alpha (T_f - T_s) +
   Q / (4 pi R^2) (paper Eq. 8, 11 with the contact heat Q);
4. writes the surface temperature into Temp (less this step's heatFlux dt/(m c_p), which
   LIGGGHTS' final_integrate adds back, so heatFlux keeps its value for the script's dumps)
   and the per-atom properties the script declares (heatAv, TempMin).

Energy (:meth:`CoupledDeck.ledger`), to round-off:

    stored(t) - stored(0) = from_fluid + from_liggghts + from_boundary + inserted - removed
                            + reset

with from_liggghts the heat through Temp (walls; the contact heat between coupled particles sums
to zero), from_boundary the fixed heat rate of BC1 0, inserted/removed the stored heat of atoms
that came and went, reset the heat of ``heatReset``.

MPI (``comm``, an mpi4py communicator; ``python -m coupling run CASE --ranks N``): LIGGGHTS
runs on every rank and calls the exchange on every rank at the same step; each rank sends its
local atoms' fields (id, Temp, heatFlux, radius, rmass, type, x, v, the pulled properties) to
rank 0, which holds every profile and runs the same exchange as in serial on the gathered atoms
(rows by id, so re-sorting and migration between ranks only change the order in which they
arrive), then sends each rank Temp and the pushed properties for its atoms. Rank 0 writes the
output; an error in the exchange is raised on every rank.
"""
from __future__ import annotations

import ctypes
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

from coupling import kernels
from coupling.dem.liggghts import LiggghtsViews
from coupling import pascal_case as pc
from coupling.fluid_exchange import ParticleView
from coupling.options import DEFAULT_INTEGRATOR
from liggghts import callback as dem_callback
from liggghts.engine import Liggghts, LiggghtsInputError, preflight
from parscale import ParticleHeatSolver, Particles
from parscale import kernels as parscale_kernels
from parscale.grid import SCHEMES
from parscale.integrators import one_step_integrators
from pyutils.cli import describe_os_error
from pyutils.io import (FolderNotOurs, claim_folder, hold_folder, scratch_folder,
                        write_json_atomic, write_text_atomic)

#: parscale's multi-threaded step (numba threads above parscale.kernels.PARALLEL_BYTES) called
#: from inside LIGGGHTS' callback was measured 166 ms per step at 10,648 particles x 10 nodes
#: against 1.0 ms single-threaded (benchmarks/deck_overhead.py, shared 2-core machine): the
#: exchange runs parscale single-threaded (the threshold is raised for the call only)
SINGLE_THREADED = True
CALLBACK_FIX = "coupling_deck"
#: in the output folder: where the result set stands (running, failed, complete)
STATUS = "coupling_status.json"
#: in the output folder: the script command being executed (rank 0), for the CLI's supervisor
PROGRESS = ".coupling_progress.json"
#: in the output folder: what this command wrote there (so that it replaces only its own)
MANIFEST = "coupling_outputs.json"
#: the files a run writes into its output folder besides time folders
RUN_FILES = (STATUS, PROGRESS, MANIFEST, "coupling_summary.json", "log.screen", "log.liggghts",
             ".in.coupled_head", ".in.coupled_tail")


def output_in_case(output: str | os.PathLike, script: str | os.PathLike) -> bool:
    """Whether ``output`` is the ParScale case's own ``pascal/`` beside ``script`` (the user's
    folder: time folders go in beside the user's files, the lock inside it) rather than an
    output folder of the project's (claimed as every other command's, the lock beside it)."""
    return Path(output).resolve() == (Path(script).resolve().parent / pc.PASCAL).resolve()


def _time_name(name: str) -> float | None:
    try:
        value = float(name)
    except ValueError:
        return None
    return value if math.isfinite(value) and value >= 0 and name == f"{value:.12g}" else None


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


@dataclasses.dataclass
class _Boundary:
    """Where alpha, T_f (or the fixed heat rate) of atoms come from in ParScale mode."""

    code: int  # 2 convective, 0 fixed heat rate
    alpha: float
    per_id: dict  # atom id -> boundary value (T_f or heat rate) from 0/heat.json
    default: float | None  # for atoms not listed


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
                 force: bool = False, progress_every: float = 10.0):
        self.comm = comm if comm is not None and comm.Get_size() > 1 else None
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
            self.boundary = _Boundary(pascal.boundary_code, pascal.heat_transfer_coefficient,
                                      {i: v for i, (_, v) in pascal.initial.items()},
                                      pascal.default_boundary_value)
            output_step = pascal.output_step if output_step is None else output_step
        elif fluid is None:
            raise ValueError("fluid: give a fluid model (e.g. ConstantExchange(alpha, T_f)) "
                             "or use CoupledDeck.from_case for a ParScale case")
        elif not callable(getattr(fluid, "heat_transfer", None)):
            raise ValueError("fluid must provide heat_transfer(particles) -> (alpha, T_f)")
        else:
            self.boundary = None
        self.particles = particles if particles is not None else ParticleSettings()
        self.fluid = fluid
        if output_step is not None and not (isinstance(output_step, (int, float))
                                            and math.isfinite(output_step) and output_step > 0):
            raise ValueError(f"output_step = {output_step!r}: allowed a number > 0 s")
        self.output_step = output_step
        self.output = Path(output) if output is not None else \
            self.script_path.parent / "coupling_output"
        self.vtk = vtk
        self.log = log
        #: told a progress line (run, step, simulated time, exchanges, time left) at most
        #: every ``progress_every`` seconds of wall time during a coupled run (rank 0)
        self.progress = progress
        self.progress_every = float(progress_every)
        self._run_target = None  # (first step, steps, command, started) of the current run
        self._last_progress = 0.0
        #: LIGGGHTS index variables set before the script (a script's 'variable x index v'
        #: keeps the value given here): reduced sizes without editing the script
        self.variables = {str(k): str(v) for k, v in (variables or {}).items()}
        self._initial = dict(self.particles.initial or {})
        self._used_initial: set[int] = set()
        self.engine: Liggghts | None = None
        self._lock = None  # the output folder's lock (rank 0, while running)

    @classmethod
    def from_case(cls, case_dir: str | os.PathLike, script: str = pc.DEFAULT_SCRIPT, *,
                  output: str | os.PathLike | None = None, **options) -> "CoupledDeck":
        """A ParScale case folder: ``script`` with couple/pascal and ``pascal/``. Output goes
        into ``pascal/`` (time folders, as ParScale) unless ``output`` is given."""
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
        return cls(path, particles, None, pascal=settings,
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
        split = next(i for i, line in enumerate(lines)
                     if line.startswith("fix ") and " external pf/callback " in line) + 1
        fix_id = lines[split - 1].split()[1]
        started = _time.perf_counter()
        self._start_state()
        self._origin = {command.text: command for command in self.script.commands}
        cwd = os.getcwd()
        screen = self.output / "log.screen"
        self.engine = Liggghts(self.comm, screen=True, arguments=["-screen", str(screen)],
                               log=self.output / "log.liggghts" if self.log else None)
        self._atoms = _LocalAtoms(self.engine)
        try:
            os.chdir(self.script_path.parent)
            self._feed(lines[:split], "head")
            dem_callback.shim()
            self._callback = dem_callback.ExternalCallback(
                self.engine, fix_id,
                self._exchange_serial if self.comm is None else self._exchange_mpi,
                clear_force=False)
            self._head_runs = len(self.run_walls)
            self._feed(lines[split:], "tail")
            self._callback.raise_pending()
        finally:
            os.chdir(cwd)
        finished = _time.perf_counter()
        if self.comm is not None:  # rank 0 holds the profiles: it writes, all return its summary
            summary, error = None, None
            if self.rank == 0:
                try:
                    summary = self._finish(summary_path, finished - started, finished)
                except BaseException as caught:  # noqa: BLE001 - raised on every rank below
                    error = caught
            summary, error = self.comm.bcast((summary, _portable(error)), root=0)
            if error is not None:
                raise _rebuilt(error)
            return summary
        return self._finish(summary_path, finished - started, finished)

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
        coupled_wall = finished - self._first_exchange_at if self._first_exchange_at else 0.0
        if self.solver is None and not getattr(self, "_stored_gone", False):
            steps = sum(steps for steps, _ in self.run_walls[self._head_runs:])
            if self.last_step is None and steps == 0:
                raise RuntimeError("the coupling was never called: the script has no run "
                                   "after the coupling fix")
            if self.exchanges == 0 and self.last_step is not None and not self.ids.size:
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
                          f"{self.last_step}: {self.removed_count} removed with their stored "
                          f"heat; the summary holds the ledger up to then, no profiles")
        self._write_output(final=True)
        radius_json = None
        if self.pascal is not None and self.pascal.radius:
            bad = self._radius_mismatch
            radius_json = {"checked": self._radius_checked, "different": len(bad),
                           "first": [{"id": i, "file": f, "liggghts": r} for i, f, r in bad[:5]]}
            if bad:
                ident, listed, actual = bad[0]
                warnings.warn(f"{pc.PASCAL}/0/radius.json: {len(bad)} of {self._radius_checked} "
                              f"listed atoms have another radius than LIGGGHTS' (first: id "
                              f"{ident}, {listed:g} m in the file, {actual:g} m in LIGGGHTS); "
                              f"LIGGGHTS' radius is used, as ParScale's coupled mode pulls it "
                              f"from LIGGGHTS every coupling step")
        never = sorted(set(self._initial) - self._used_initial)
        if never:
            warnings.warn(f"{len(never)} id(s) in the initial profiles never appeared in "
                          f"LIGGGHTS (first: {never[:5]}); they were ignored")
        summary = {"script": str(self.script_path), "couple_every": self.couple_every,
                   "nodes": self.particles.nodes, "scheme": self.particles.scheme,
                   "integrator": self.particles.integrator, "exchanges": self.exchanges,
                   "steps": self.steps_coupled, "time": self.time,
                   "atoms_final": int(self.ids.size), "inserted": self.inserted_count,
                   "removed": self.removed_count, "ids_never_seen": never,
                   "outputs": self.outputs_written, "ledger": self.ledger(),
                   "wall_time_s": wall, "coupled_wall_time_s": coupled_wall,
                   "coupling_time_s": self.coupling_time, "solver_time_s": self.solver_time,
                   "run_walls": self.run_walls, "pushed": self.script.pushed,
                   "pulled": self.script.pulled,
                   "ranks": 1 if self.comm is None else self.comm.Get_size(),
                   "rank_changes": self.rank_changes, "radius_json": radius_json,
                   "replaced": self.replaced}
        write_json_atomic(summary_path, summary)
        return summary

    def close(self) -> None:
        if self.engine is not None:
            self.engine.close()
            self.engine = None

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

    def _feed(self, lines: list[str], part: str) -> None:
        """Commands to LIGGGHTS: one by one (an exchange error stops the script after the
        run it happened in), or as a file where the script jumps (label/jump need a file)."""
        if any(line.split()[0] in ("jump", "label") for line in lines if line.split()):
            path = self.output / f".in.coupled_{part}"
            if self.rank == 0:  # LIGGGHTS reads a file on rank 0 and broadcasts its lines
                write_text_atomic(path, "\n".join(lines) + "\n")
                self._progress(None)
            self.engine._lib.lammps_file(self.engine._handle, str(path).encode())
            return
        for line in lines:
            is_run = line.split()[0] == "run"
            if self.rank == 0:  # where LIGGGHTS was if it ends the process (its ERROR: exit)
                self._progress(line)
            if is_run:
                step, started = self.engine.timestep_number, _time.perf_counter()
                self._run_target = self._steps_of(line, step, started)
            self.engine.command(line)
            if is_run:  # (DEM steps, wall seconds) of each run command, for benchmarks
                self.run_walls.append((self.engine.timestep_number - step,
                                       _time.perf_counter() - started))
                if getattr(self, "_callback", None) is not None:
                    self._callback.raise_pending()

    def _steps_of(self, line: str, step: int, started: float):
        """(first step, steps, command, wall start) of the ``run`` in ``line``, its step count
        evaluated by LIGGGHTS itself (a ``${variable}`` too); None where it cannot be told."""
        words = line.split()
        if len(words) < 2:
            return None
        try:
            total = int(float(words[1]))
        except ValueError:
            try:
                self.engine.command(f"variable _coupling_run_steps equal {words[1]}")
                total = int(round(self.engine.variable("_coupling_run_steps")))
            except (KeyError, LiggghtsInputError, RuntimeError):
                return None
        if "upto" in words[2:]:
            total -= step
        return (step, max(total, 0), line, started)

    def _report(self, step: int) -> None:
        """One progress line, at most every ``progress_every`` seconds (rank 0)."""
        now = _time.perf_counter()
        if self.progress is None or now - self._last_progress < self.progress_every:
            return
        self._last_progress = now
        text = f"progress: t = {self.time:.6g} s, {self.exchanges} exchanges"
        target = self._run_target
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
             "exchanges": getattr(self, "exchanges", 0)}) + "\n")

    # ================================================================== state
    def _start_state(self) -> None:
        self.solver: ParticleHeatSolver | None = None
        self.ids = np.zeros(0, dtype=np.int64)  # atom id of each solver row
        self._local_ids = None
        self._local_of_row = np.zeros(0, dtype=np.int64)
        self._reference = np.zeros(0)  # Temp the rows' accumulator started from [K]
        self._capacity_rows = np.zeros(0)  # LIGGGHTS' m c_p [J/K]
        self._capacity_per_type: dict[int, float] = {}
        self.last_step: int | None = None
        self.time = 0.0
        self.steps_coupled = 0
        self.exchanges = 0
        self.inserted_count = self.removed_count = 0
        self.outputs_written = 0
        self.coupling_time = 0.0
        self.solver_time = 0.0
        self.run_walls: list[tuple[int, float]] = []
        self.rank_changes = 0  # MPI: atoms found on another rank than at the last exchange
        self._radius_checked = 0  # atoms listed in 0/radius.json, compared with LIGGGHTS'
        self._radius_mismatch: list[tuple[int, float, float]] = []
        self._rank_of_id: tuple[np.ndarray, np.ndarray] | None = None
        self._first_exchange_at = None
        self.heat = {"from_fluid": 0.0, "from_liggghts": 0.0, "from_boundary": 0.0,
                     "inserted": 0.0, "removed": 0.0, "reset": 0.0}
        self._fluid_done = 0.0
        self._stored_start = 0.0
        self._started = False
        self._timestep = None

    def ledger(self) -> dict:
        """Heat since the coupling started [J]; residual = stored change - all sources."""
        stored = float(self.solver.stored_heat.sum()) if self.solver is not None else 0.0
        fluid = self._fluid_done + (float(self.solver.fluid_heat.sum())
                                    if self.solver is not None else 0.0)
        heat = dict(self.heat, from_fluid=fluid)
        change = stored - self._stored_start
        sources = fluid + heat["from_liggghts"] + heat["from_boundary"] + heat["inserted"] \
            - heat["removed"] + heat["reset"]
        scale = sum(abs(v) for v in heat.values()) or 1.0
        return dict(heat, stored_change=change, residual=change - sources,
                    relative_residual=(change - sources) / scale)

    def _cp_of_type(self, kind: int) -> float:
        value = self._capacity_per_type.get(kind)
        if value is None:
            lib, handle = self.engine._lib, self.engine._handle
            pointer = lib.lammps_extract_fix(handle, self.script.capacity_fix.encode(), 0, 1,
                                             kind - 1, 0)
            if not pointer:
                raise RuntimeError(f"cannot read thermalCapacity of type {kind} from fix "
                                   f"{self.script.capacity_fix}")
            value = ctypes.c_double.from_address(pointer).value
            lib.lammps_free(pointer)
            self._capacity_per_type[kind] = value
        return value

    def _profile_for(self, ident: int, temperature: float) -> np.ndarray:
        nodes = self.particles.nodes
        profile = self._initial.get(int(ident))
        if profile is not None:
            self._used_initial.add(int(ident))
            profile = np.asarray(profile, dtype=float)
            if profile.shape != (nodes,):
                raise pc.CaseError(f"initial profile of atom {ident}",
                                   f"needs {nodes} node temperatures, got {profile.shape}")
            return profile
        if not (math.isfinite(temperature) and temperature > 0):
            raise pc.CaseError(f"Temp of atom {ident}", f"LIGGGHTS gives {temperature!r} K; "
                                                       f"allowed: finite and > 0")
        return np.full(nodes, float(temperature))

    def _remap(self, ids: np.ndarray, temperature: np.ndarray, step: int) -> np.ndarray:
        """Rows for this call's local atoms; new atoms get a profile, lost ones leave the
        ledger. Returns a mask of rows new in this call (their accumulator starts now)."""
        if self.pascal is not None:
            pc.check_atom_count(self.pascal, int(ids.size), step)
        order = np.argsort(ids, kind="stable")
        sorted_ids = ids[order].astype(np.int64)
        if self.solver is not None and sorted_ids.size == self._sorted_ids.size \
                and np.array_equal(sorted_ids, self._sorted_ids):
            # same atoms, maybe re-sorted: only the local order changes
            position = np.searchsorted(sorted_ids, self.ids)
            self._local_of_row = order[position]
            return np.zeros(self.ids.size, dtype=bool)
        old_ids = self.ids
        keep = np.isin(old_ids, sorted_ids)
        gone = ~keep
        state = self.solver.state if self.solver is not None else None
        if self.solver is not None and gone.any():
            self.heat["removed"] += float(self.solver.stored_heat[gone].sum())
            self.removed_count += int(gone.sum())
        new_ids = sorted_ids[~np.isin(sorted_ids, old_ids)]
        position = np.searchsorted(sorted_ids, new_ids)
        new_local = order[position]
        profiles = np.column_stack([self._profile_for(i, float(temperature[k]))
                                    for i, k in zip(new_ids, new_local)]) \
            if new_ids.size else np.zeros((1 if self.particles.scheme == "lumped"
                                           else self.particles.nodes, 0))
        if self.particles.scheme == "lumped" and profiles.shape[1]:  # one temperature: mean
            weights = pc.public._shell_volumes(self.particles.nodes)
            profiles = (weights @ profiles / weights.sum())[None, :]
        rows_ids = np.concatenate([old_ids[keep], new_ids])
        local = order[np.searchsorted(sorted_ids, rows_ids)]
        radius = np.array(self._atoms.atom("radius")[local])
        if self.pascal is not None and self.pascal.radius and new_ids.size:
            self._radius_checked += int(np.isin(new_ids, list(self.pascal.radius)).sum())
            self._radius_mismatch += pc.radius_mismatches(self.pascal, new_ids,
                                                          radius[-new_ids.size:])
        rmass = np.array(self._atoms.atom("rmass")[local])
        kinds = np.array(self._atoms.atom("type")[local])
        cp_liggghts = np.array([self._cp_of_type(int(t)) for t in kinds])
        settings = self.particles
        density = settings.density if settings.density is not None else \
            rmass / (4.0 / 3.0 * np.pi * radius ** 3)
        heat_capacity = settings.heat_capacity if settings.heat_capacity is not None \
            else cp_liggghts
        if self.solver is not None:
            self._fluid_done += float(self.solver.fluid_heat.sum())
        particles = Particles.create(int(rows_ids.size), radius=radius,
                                     conductivity=settings.conductivity, density=density,
                                     heat_capacity=heat_capacity)
        grid_of_old = self.solver.grid if self.solver is not None else None
        kept_temperature = grid_of_old.to_temperature(state[:, keep]) if state is not None \
            else np.zeros((profiles.shape[0], 0))
        solver = ParticleHeatSolver(particles, nodes=settings.nodes, scheme=settings.scheme,
                                    integrator=settings.integrator,
                                    initial_temperature=np.concatenate(
                                        [kept_temperature, profiles], axis=1))
        if state is not None:  # the kept rows continue from their exact state
            solver.state[:, :int(keep.sum())] = state[:, keep]
        fresh = np.zeros(rows_ids.size, dtype=bool)
        fresh[keep.sum():] = True
        if not self._started:
            self._stored_start = float(solver.stored_heat.sum())
            self._started = True
        else:
            self.heat["inserted"] += float(solver.stored_heat[fresh].sum())
            self.inserted_count += int(new_ids.size)
        self.solver = solver
        self.ids = rows_ids
        self._sorted_ids = sorted_ids.copy()
        self._local_of_row = local
        self._capacity_rows = rmass * cp_liggghts
        self._reference = np.concatenate([self._reference[keep],
                                          np.zeros(new_ids.size)])
        return fresh

    # ================================================================== the exchange
    def _exchange(self, step: int, nlocal: int, ids: np.ndarray) -> None:
        """Called by LIGGGHTS at post_force of every couple_every-th step (and at a run's
        set-up on such a step). See the module docstring for the sequence."""
        started = _time.perf_counter()
        first = self.last_step is None
        if self._first_exchange_at is None:
            self._first_exchange_at = started
        if not first and step == self.last_step:
            return  # a run's set-up repeating the last exchange's step
        if not first and step < self.last_step:  # reset_timestep: start counting again
            self.last_step = step
            return
        if nlocal == 0:  # no atoms (yet, or any more): wait for some
            if self.solver is not None:
                self.heat["removed"] += float(self.solver.stored_heat.sum())
                self.removed_count += int(self.ids.size)
                self._fluid_done += float(self.solver.fluid_heat.sum())
                self._stored_gone = True
            self.solver, self.ids, self._local_ids = None, np.zeros(0, np.int64), None
            self._reference = np.zeros(0)
            self.last_step = step
            return
        elapsed = 0 if first else step - self.last_step
        self.last_step = step
        if self._timestep is None:
            pointer = self.engine._lib.lammps_extract_global(self.engine._handle, b"dt")
            self._timestep = ctypes.c_double.from_address(pointer).value
        dt = self._timestep
        temperature = self._atoms.fix("Temp")
        flux = self._atoms.fix("heatFlux")
        if self._local_ids is None or self._local_ids.size != nlocal \
                or not kernels.same(self._local_ids, ids):
            fresh = self._remap(ids, temperature, step)
            self._local_ids = np.array(ids, dtype=np.int64)
            self._none_fresh = np.zeros(self.ids.size, dtype=bool)
            self._contact = np.empty(self.ids.size)
        else:
            fresh = self._none_fresh
        local = self._local_of_row
        solver = self.solver
        interval = elapsed * dt
        if interval > 0:
            contact = self._contact
            contact_sum = kernels.script_contact_heat(temperature, flux, local,
                                                      self._capacity_rows, self._reference,
                                                      fresh, dt, interval, contact)
            alpha, fluid_temperature, fixed_rate = self._surface(local, solver)
            self._reset(local)
            heat_rate = contact if fixed_rate is None else contact + fixed_rate
            new_rows = np.flatnonzero(fresh) if fresh is not self._none_fresh else ()
            kept_state = solver.state[:, new_rows].copy() if len(new_rows) else None
            stepping = _time.perf_counter()
            exchanged = getattr(self.fluid, "exchanged", None) if self.boundary is None \
                else None
            before = solver.fluid_heat.copy() if exchanged is not None else None
            with parscale_kernels.single_threaded(SINGLE_THREADED):
                solver.step(interval, heat_transfer_coefficient=alpha,
                            fluid_temperature=fluid_temperature, heat_rate=heat_rate)
            if exchanged is not None:  # two-way: the fluid receives what the particles gave
                exchanged(self._view, before - solver.fluid_heat, interval)
            self.solver_time += _time.perf_counter() - stepping
            if kept_state is not None:  # atoms new in this call start now, not an interval ago
                solver.state[:, new_rows] = kept_state
                solver.boundary_heat[new_rows] = 0.0
                solver._extra_heat[new_rows] = 0.0
            self.heat["from_liggghts"] += contact_sum * interval
            if fixed_rate is not None:
                self.heat["from_boundary"] += float(np.sum(np.broadcast_to(
                    fixed_rate, fresh.shape)[~fresh])) * interval
            self._last_surface = (alpha, fluid_temperature, heat_rate)
            self.time += interval
            self.steps_coupled += elapsed
            self.exchanges += 1
        # existing rows: less this step's heatFlux, which final_integrate adds back; new rows
        # (and the first call, maybe a run's set-up): Temp = T_s, their accumulator starts here
        kernels.script_write(solver.state[-1], temperature, flux, local, self._capacity_rows,
                             fresh, first, dt, self._reference)
        self._push(local, solver)
        if self.output_step is not None and interval > 0 \
                and pc.output_due(self.time, self.output_step, self.outputs_written):
            self._write_output()
        self._report(step)
        self.coupling_time += _time.perf_counter() - started

    def _exchange_serial(self, step: int, nlocal: int, ids: np.ndarray) -> None:
        """The exchange on this process's atoms, with LIGGGHTS' per-atom arrays viewed once
        while it reallocates none (coupling.dem.liggghts.LiggghtsViews)."""
        self._atoms.trust((self._callback.atom_capacity(), nlocal))
        try:
            self._exchange(step, nlocal, ids)
        finally:
            self._atoms.trust(None)

    def _exchange_mpi(self, step: int, nlocal: int, ids: np.ndarray) -> None:
        """The exchange on a communicator: every rank sends its atoms' fields to rank 0, rank 0
        runs :meth:`_exchange` on all of them (in rank order), and every rank writes back Temp
        and the pushed properties of its own atoms. An error on rank 0 is raised everywhere."""
        engine, comm = self.engine, self.comm
        fixes = ["Temp", "heatFlux", *self.script.pulled]
        mine = {"id": np.array(ids[:nlocal], dtype=np.int64) if nlocal else np.zeros(0, np.int64)}
        for name in ("radius", "rmass", "type", "x", "v"):
            mine[name] = np.array(engine.atom(name))
        for name in fixes + self.script.pushed:
            mine["fix:" + name] = np.array(engine.fix_vector(name)) if nlocal else np.zeros(0)
        parts = comm.gather(mine, root=0)
        payload = None
        if self.rank == 0:
            counts = [part["id"].size for part in parts]
            gathered = {key: np.concatenate([part[key] for part in parts]) for key in mine}
            self._count_rank_changes(gathered["id"], counts)
            self._atoms = _GatheredAtoms(gathered)
            error = None
            try:
                self._exchange(step, int(gathered["id"].size), gathered["id"])
            except BaseException as caught:  # noqa: BLE001 - raised on every rank below
                error = caught
            bounds = np.concatenate([[0], np.cumsum(counts)])
            back = ["Temp", *self.script.pushed]
            payload = [(_portable(error), None if error is not None else
                        {name: gathered["fix:" + name][bounds[r]:bounds[r + 1]]
                         for name in back}) for r in range(len(parts))]
            if error is not None:
                comm.scatter(payload, root=0)
                raise error
        error, values = comm.scatter(payload, root=0)
        if error is not None:
            raise _rebuilt(error)
        if nlocal:
            for name, array in values.items():
                engine.fix_vector(name)[:] = array

    def _count_rank_changes(self, ids: np.ndarray, counts: list[int]) -> None:
        """Atoms on another rank than at the last exchange (the test's proof of migration)."""
        ranks = np.repeat(np.arange(len(counts)), counts)
        order = np.argsort(ids, kind="stable")
        now = (ids[order], ranks[order])
        if self._rank_of_id is not None:
            before_ids, before_ranks = self._rank_of_id
            common, here, there = np.intersect1d(now[0], before_ids, assume_unique=True,
                                                 return_indices=True)
            self.rank_changes += int(np.count_nonzero(now[1][here] != before_ranks[there]))
        self._rank_of_id = now

    def _surface(self, local, solver):
        """alpha, T_f and (BC1 0) the fixed heat rate per row for this interval."""
        if self.boundary is None:  # a fluid model (Python API)
            view = ParticleView(self._getters(local, solver), time=self.time,
                                interval=0.0, geometry=self._geometry())
            self._view = view
            alpha, fluid_temperature = self.fluid.heat_transfer(view)
            return alpha, fluid_temperature, None
        boundary = self.boundary
        values = self._boundary_rows()
        fluid = self._pulled("heatFluid", local)
        if boundary.code == 2:
            alpha = boundary.alpha
            per_atom = self._pulled("heatTransCoeff", local)
            if per_atom is not None:
                alpha = np.where(per_atom > pc.NOT_SET, per_atom, boundary.alpha)
            fluid_temperature = values if fluid is None else np.where(fluid > pc.NOT_SET,
                                                                       fluid, values)
            return alpha, fluid_temperature, None
        return 0.0, 300.0, values  # Neumann: no fluid exchange, the listed heat rate

    def _boundary_rows(self) -> np.ndarray:
        cached = getattr(self, "_boundary_cache", None)
        if cached is not None and cached[0] is self.solver:
            return cached[1]
        boundary, values = self.boundary, np.empty(self.ids.size)
        for row, ident in enumerate(self.ids):
            value = boundary.per_id.get(int(ident), boundary.default)
            if value is None:
                if self.script.properties.get("heatFluid") is not None and boundary.code == 2:
                    value = np.nan  # must come from heatFluid (checked below)
                else:
                    raise pc.CaseError(f"{pc.PASCAL}/0/heat.json",
                                       f"atom id {ident} is not listed and the listed "
                                       f"boundary values differ, so it has no "
                                       f"{'fluid temperature' if boundary.code == 2 else 'heat rate'}; "
                                       f"list it, or give all particles one value, or define "
                                       f"fix property/atom heatFluid")
            values[row] = value
        self._boundary_cache = (self.solver, values)
        return values

    def _pulled(self, name: str, local) -> np.ndarray | None:
        if name not in self.script.properties:
            return None
        return np.array(self._atoms.fix(name)[local])

    def _reset(self, local) -> None:
        reset = self._pulled("heatReset", local)
        if reset is None:
            return
        rows = np.flatnonzero(reset > pc.NOT_SET)
        if rows.size:
            solver = self.solver
            before = float(solver.stored_heat[rows].sum())
            solver.state[:, rows] = solver.grid.from_temperature(
                np.broadcast_to(reset[rows], (solver.grid.nodes, rows.size)).copy())
            self.heat["reset"] += float(solver.stored_heat[rows].sum()) - before

    def _push(self, local, solver) -> None:
        for name in self.script.pushed:
            target = self._atoms.fix(name)
            if name == "heatAv":
                target[local] = solver.mean_temperature
            elif name == "TempMin":
                target[local] = solver.centre_temperature

    def _getters(self, local, solver) -> dict:
        atom = self._atoms.atom
        return {"ids": lambda: self.ids, "positions": lambda: np.array(atom("x")[local]),
                "velocities": lambda: np.array(atom("v")[local]),
                "radii": lambda: np.array(atom("radius")[local]),
                "surface_temperature": lambda: solver.surface_temperature,
                "mean_temperature": lambda: solver.mean_temperature,
                "region": lambda: np.zeros(self.ids.size, dtype=int)}

    def _geometry(self) -> dict:
        lib, handle = self.engine._lib, self.engine._handle
        lo = [ctypes.c_double.from_address(lib.lammps_extract_global(handle, name)).value
              for name in (b"boxxlo", b"boxylo", b"boxzlo")]
        hi = [ctypes.c_double.from_address(lib.lammps_extract_global(handle, name)).value
              for name in (b"boxxhi", b"boxyhi", b"boxzhi")]
        return {"box_lengths": tuple(h - l for h, l in zip(hi, lo)),
                "bed_limits": (lo[1], hi[1]), "region_b_bounds": (lo[1], hi[1])}

    # ================================================================== output
    def _write_output(self, final: bool = False) -> None:
        """A time folder in ParScale's layout (heat.json, heatAv.json, heatFlux.json) and a
        VTK file of the particles with their profiles; each folder complete or absent."""
        if self.solver is None or (final and self.output_step is not None):
            return
        self.outputs_written += 1
        name = self.pascal.equation if self.pascal is not None else "heat"
        solver = self.solver
        profiles = solver.temperature
        if profiles.shape[0] != self.particles.nodes:  # lumped: ParScale's layout, N nodes
            profiles = np.repeat(profiles, self.particles.nodes, axis=0)
        mean = solver.mean_temperature
        alpha, fluid_temperature, heat_rate = getattr(self, "_last_surface", (0.0, 0.0, 0.0))
        boundary = np.broadcast_to(np.asarray(
            heat_rate if (self.boundary is not None and self.boundary.code == 0)
            else fluid_temperature, dtype=float), self.ids.shape)
        rate = solver.surface_heat_rate + np.broadcast_to(np.asarray(heat_rate, dtype=float),
                                                          self.ids.shape)
        folder_name = f"{self.time:.12g}"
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

        local = self._local_of_row
        points = np.array(self._atoms.atom("x")[local])
        cells = [("vertex", np.arange(points.shape[0]).reshape(-1, 1))]
        data = {"id": self.ids.astype(np.int64),
                "radius": np.array(self._atoms.atom("radius")[local]),
                "surface_temperature": profiles[-1].copy(),
                "centre_temperature": profiles[0].copy(),
                "mean_temperature": mean.copy(),
                "profile": np.ascontiguousarray(profiles.T)}
        meshio.write_points_cells(str(path), points, cells, point_data=data)


class _LocalAtoms:
    """Per-atom fields of this rank's atoms, live views of LIGGGHTS' memory (serial); inside
    LIGGGHTS' callback (:meth:`trust`) a fix's view is built once while LIGGGHTS reallocates
    no per-atom array."""

    def __init__(self, engine: Liggghts):
        self.atom = engine.atom
        self._views = LiggghtsViews(engine)
        self.trust = self._views.trust

    def fix(self, name: str) -> np.ndarray:
        return self._views.get("fix", name)


class _GatheredAtoms:
    """Per-atom fields of every rank's atoms gathered on rank 0 (copies, in rank order); the
    exchange writes Temp and the pushed properties here and rank 0 sends them back."""

    def __init__(self, arrays: dict):
        self.arrays = arrays

    def atom(self, name: str) -> np.ndarray:
        return self.arrays[name]

    def fix(self, name: str) -> np.ndarray:
        return self.arrays["fix:" + name]


def _portable(error: BaseException | None):
    """An exception as (class, args, attributes), to be sent to the other ranks."""
    if error is None:
        return None
    return type(error), error.args, dict(getattr(error, "__dict__", {}))


def _rebuilt(portable) -> BaseException:
    """The exception :func:`_portable` described, rebuilt without calling its __init__."""
    kind, args, attributes = portable
    error = kind.__new__(kind)
    error.args = args
    error.__dict__.update(attributes)
    return error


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
