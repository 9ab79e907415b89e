"""The DEM side of any LIGGGHTS script: the script drives, LIGGGHTS calls the coupling loop back.

ParScale's coupling mode (``python -m coupling run``, :mod:`coupling.deck`): a user's LIGGGHTS
script runs as written, every command and every ``run``, in Debian's LIGGGHTS in this process
(:mod:`liggghts.engine`). Unlike the sheared beds, the *script* drives the runs: this side
:attr:`drives`, and the loop hands it its exchange once (:meth:`LiggghtsScriptSide.drive`);
every ``couple_every`` DEM steps LIGGGHTS calls it back from ``fix external pf/callback``
(:mod:`liggghts.callback`, at post_force), and the side gives the loop a :class:`ScriptReading`:

* the rows: atoms by id, kept rows in their order, new atoms appended; where the atoms changed
  (inserted, deleted, lost) its :class:`Population` says which rows stay and what the new
  ones are (radius, mass, LIGGGHTS' c_p of their type, Temp), so the states can give them a
  profile and book the heat that came and went;
* the heat LIGGGHTS put into each row over the interval (contact conduction, walls with a
  temperature, anything that changes Temp), from Temp's own integration (the accumulator of
  :mod:`coupling.exchange`, LIGGGHTS' m c_p = rmass x thermalCapacity of the type) plus the
  step's heatFlux, which LIGGGHTS adds only after the call; 0 for rows new in this call;
* per row on demand: the atoms' fields and the per-atom properties the script pulls
  (:data:`coupling.pascal_case.PULLED`).

Like the rough-wall bed this side *conducts*: the loop writes the surface temperatures back
(:meth:`LiggghtsScriptSide.write`: Temp = T_s, less the step's heatFlux dt/(m c_p), which
LIGGGHTS' final_integrate adds back, so heatFlux keeps its value for the script's dumps) with
the properties the script pushes (:data:`coupling.pascal_case.PUSHED`: heatAv, TempMin).

Beside LIGGGHTS (serial, the default of :class:`coupling.deck.CoupledDeck`, ``overlap``):
LIGGGHTS needs an exchange's T_s only at the next step's first fix that reads Temp. On a quiet
step (no output, no end_of_step fix due, not the run's last step, no time folder of the
driver's, the same atoms: :func:`liggghts.callback.step_reads`) the call copies Temp, heatFlux
and what the fluid model reads and hands the exchange to a worker thread
(:class:`coupling.dem.beside.Overlap`); LIGGGHTS computes the next step meanwhile, and a
``join_fix`` (``fix external``, defined before the script's first fix, its calls gated in C so
that only the step after such an exchange reaches Python) waits for it and writes Temp = T_s
before any fix reads it, re-mapped by id where LIGGGHTS re-sorted or inserted atoms. The
numbers are the synchronous path's, dumps byte for byte (tests/coupling/test_deck_overlap.py).
What it cannot see: a fix of the script's that reads Temp before post_force (at
initial_integrate or pre_force; none of LIGGGHTS' heat fixes does) would get the last step's
values; such a script runs with ``python -m coupling run --inside``.

MPI (``comm``): LIGGGHTS runs on every rank and calls back on every rank at the same step; each
rank sends its atoms' fields to rank 0, the loop's exchange runs there on the gathered atoms
(rows by id, so re-sorting and migration only change the order in which they arrive), and each
rank gets Temp and the pushed properties of its own atoms back. An error on rank 0 is raised on
every rank.
"""
from __future__ import annotations

import ctypes
import dataclasses
import os
import time
from pathlib import Path
from typing import Callable

import numpy as np

from coupling import kernels
from coupling import pascal_case as pc
from coupling.dem.beside import Overlap
from coupling.dem.liggghts import LiggghtsViews
from coupling.dem.side import Reading
from liggghts import callback as dem_callback
from liggghts.engine import Liggghts, LiggghtsInputError
from pyutils.io import write_text_atomic

_NO_ROWS = np.zeros(0, np.int64)
_NO_VALUES = np.zeros(0)


@dataclasses.dataclass
class Population:
    """The rows after LIGGGHTS' atoms changed: ``ids`` (atom ids, kept rows first in their old
    order, then the new atoms by id), ``kept`` (mask over the previous rows), ``new_ids``,
    ``new_temperature`` (LIGGGHTS' Temp of the new atoms [K]), and per row ``radius`` [m],
    ``mass`` (rmass [kg]) and ``heat_capacity`` (LIGGGHTS' thermalCapacity of the type
    [J kg-1 K-1]); ``step``: the DEM step. No rows: every atom left."""

    step: int
    ids: np.ndarray
    kept: np.ndarray
    new_ids: np.ndarray
    new_temperature: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    heat_capacity: np.ndarray

    @property
    def fresh(self) -> np.ndarray:
        """Mask of the rows new in this call."""
        fresh = np.zeros(self.ids.size, dtype=bool)
        fresh[self.ids.size - self.new_ids.size:] = True
        return fresh


@dataclasses.dataclass
class ScriptReading(Reading):
    """A :class:`~coupling.dem.side.Reading` of a script's atoms (no regions, no pairs: the
    side conducts). ``interval`` [s]: the DEM time since the last exchange (0 at the first,
    which only maps the atoms); ``elapsed``: its DEM steps; ``population``: None while the
    atoms are the same; ``fresh``: rows new in this call; ``contact_sum``: sum of
    ``contact_heat`` [W]; ``rows(kind, name)``: a per-row copy of LIGGGHTS' atom (``"atom"``)
    or fix (``"fix"``) array, None for a fix the script does not declare; ``geometry()``: the
    box (valid inside the call only)."""

    interval: float = 0.0
    elapsed: int = 0
    population: Population | None = None
    fresh: np.ndarray | None = None
    contact_sum: float = 0.0
    rows: Callable | None = None
    geometry: Callable | None = None


class LiggghtsScriptSide:
    """The DEM side of a LIGGGHTS script (:mod:`coupling.pascal_case`'s ``DeckScript``):
    ``lines`` (the script with the coupling's ``fix external`` in it, split after that fix into
    ``head`` and ``tail``), run in ``folder`` (the script's, for its relative paths), LIGGGHTS'
    screen into ``screen``, its log into ``log`` (None: none); ``scratch``: a folder of the
    project's for a script part that jumps (label/jump need a file); ``on_command(line)``:
    told each command before LIGGGHTS executes it (rank 0; where LIGGGHTS was when it ends the
    process on an ERROR). ``pushed`` and ``pulled``: the script's per-atom properties."""

    #: the script drives the runs: the loop calls :meth:`drive` once
    drives = True
    #: LIGGGHTS conducts between the surfaces itself; the loop writes them back (:meth:`write`)
    conducts = True
    periodic_in_y = False
    count = 0

    def __init__(self, head: list[str], tail: list[str], fix_id: str, *, script: pc.DeckScript,
                 folder: Path, screen: Path, log: Path | None, scratch: Path, comm=None,
                 on_command: Callable[[str | None], None] | None = None,
                 join_fix: str | None = None, copied: tuple[str, ...] = ("x", "v", "radius"),
                 waits: Callable[[float], bool] | None = None):
        self.head, self.tail, self.fix_id = head, tail, fix_id
        #: overlap (serial): the id of a ``fix external`` defined before the script's first
        #: fix, at whose post_force (the next step's, before any fix reads Temp) an exchange
        #: run beside LIGGGHTS is joined and written back; None: every exchange in the call
        self.join_fix = join_fix if comm is None else None
        #: the atom fields an overlapped exchange may read (copied in the call)
        self.copied = tuple(copied)
        #: ``waits(interval)``: True where the driver's writer reads this exchange's atoms
        #: (a time folder due): that exchange runs inside the call
        self.waits = waits
        #: exchanges run beside LIGGGHTS' next step, and inside the call
        self.overlapped = self.inline = 0
        #: joins that found LIGGGHTS' atoms re-sorted, inserted or deleted (rows by id)
        self.joined_by_id = 0
        #: the exchange beside LIGGGHTS (its join: the gated fix, once the script made it);
        #: what it keeps to write back at the join: (surface, {name: values})
        self._overlap = Overlap()
        self._builds = self._pending_builds = -1  # LIGGGHTS' neighbour builds at the call
        #: the fluid model reads the box (ScriptReading.geometry)
        self.reads_geometry = True
        self.script = script
        self.pushed, self.pulled = list(script.pushed), list(script.pulled)
        self.folder, self.screen, self.log, self.scratch = folder, screen, log, scratch
        self.comm = comm
        self.rank = 0 if comm is None else comm.Get_rank()
        self.on_command = on_command
        self.engine: Liggghts | None = None
        self.steps = 0
        self.timings = {"dem": 0.0, "exchange": 0.0, "contacts": 0.0}
        #: (DEM steps, wall seconds) of each run command; runs before the coupling fix first
        self.run_walls: list[tuple[int, float]] = []
        #: wall seconds of each run command that LIGGGHTS' thread spent in the exchange
        self.run_exchange: list[float] = []
        self.head_runs = 0
        #: (first step, steps, command, wall start) of the run LIGGGHTS is in (progress)
        self.run_target = None
        self.rank_changes = 0  # MPI: atoms found on another rank than at the last exchange
        self.last_step: int | None = None
        self.first_exchange_at: float | None = None
        self.row_ids = _NO_ROWS  # atom id of each row
        self._sorted_ids: np.ndarray | None = None
        self._local_ids: np.ndarray | None = None
        self._local_of_row = _NO_ROWS
        self._reference = _NO_VALUES  # Temp the rows' accumulator started from [K]
        self._capacity_rows = _NO_VALUES  # LIGGGHTS' m c_p [J/K]
        self._capacity_per_type: dict[int, float] = {}
        self._rank_of_id: tuple[np.ndarray, np.ndarray] | None = None
        self._timestep: float | None = None
        self._callback = None
        self._exchange = None
        self._atoms = None

    # ------------------------------------------------------------------ 1. start
    def start(self, restart: bytes | None = None) -> None:
        """Open LIGGGHTS (a script does not resume from a restart of the loop's)."""
        if restart is not None:
            raise ValueError("resume: a LIGGGHTS script restarts itself (read_restart in the "
                             "script), not from a checkpoint of the coupling loop")
        self.engine = Liggghts(self.comm, screen=True, arguments=["-screen", str(self.screen)],
                               log=self.log)
        dem_callback.line_buffered(self.engine)  # error->one's ERROR line reaches log.screen
        self._atoms = _LocalAtoms(self.engine)

    # ------------------------------------------------------------------ 2. the script drives
    def run(self, steps, every, exchange, motion) -> None:
        raise RuntimeError("a LIGGGHTS script runs its own 'run' commands: drive() it")

    def drive(self, exchange: Callable[[ScriptReading], None]) -> None:
        """The whole script: its head, the coupling's callback, its tail (every ``run``
        calling ``exchange`` every couple_every DEM steps)."""
        self._exchange = exchange
        cwd = os.getcwd()
        started = time.perf_counter()
        spent = self.timings["exchange"]
        try:
            os.chdir(self.folder)
            self._feed(self.head, "head")
            dem_callback.shim()
            self._callback = dem_callback.ExternalCallback(
                self.engine, self.fix_id,
                self._on_callback if self.comm is None else self._on_callback_mpi,
                clear_force=False)
            self.head_runs = len(self.run_walls)
            self._feed(self.tail, "tail")
            self._callback.raise_pending()
        finally:
            self._settle()
            os.chdir(cwd)
            self.timings["dem"] += time.perf_counter() - started \
                - (self.timings["exchange"] - spent)

    def _feed(self, lines: list[str], part: str) -> None:
        """Commands to LIGGGHTS: one by one (an exchange error stops the script after the
        run it happened in), or as a file where the script jumps (label/jump need a file)."""
        if any(line.split()[0] in ("jump", "label") for line in lines if line.split()):
            path = self.scratch / f".in.coupled_{part}"
            if self.rank == 0:  # LIGGGHTS reads a file on rank 0 and broadcasts its lines
                write_text_atomic(path, "\n".join(lines) + "\n")
                self._told(None)
            self.engine._lib.lammps_file(self.engine._handle, str(path).encode())
            return
        for line in lines:
            is_run = line.split()[0] == "run"
            if self.rank == 0:
                self._told(line)
            if is_run:
                step, started = self.engine.timestep_number, time.perf_counter()
                held = self.timings["exchange"]
                self.run_target = self._steps_of(line, step, started)
            self.engine.command(line)
            if self.join_fix is not None and self._overlap.join is None \
                    and line.split()[:2] == ["fix", self.join_fix]:
                self._overlap.join = dem_callback.ExternalCallback(
                    self.engine, self.join_fix, self._on_join, clear_force=False, gated=True)
            if is_run:  # (DEM steps, wall seconds) of each run command, for benchmarks
                self._settle()
                self.run_walls.append((self.engine.timestep_number - step,
                                       time.perf_counter() - started))
                self.run_exchange.append(self.timings["exchange"] - held)
                if self._callback is not None:
                    self._callback.raise_pending()
                if self._overlap.join is not None:
                    self._overlap.join.raise_pending()

    def _told(self, line: str | None) -> None:
        if self.on_command is not None:
            self.on_command(line)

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

    @property
    def coupled_steps(self) -> int:
        """DEM steps of the runs after the coupling fix."""
        return sum(steps for steps, _ in self.run_walls[self.head_runs:])

    # ------------------------------------------------------------------ 3. read
    def _on_callback(self, step: int, nlocal: int, ids: np.ndarray) -> None:
        """LIGGGHTS' call at post_force of every couple_every-th step (serial), with its
        per-atom arrays viewed once while it reallocates none (LiggghtsViews)."""
        self._atoms.trust((self._callback.atom_capacity(), nlocal))
        try:
            self._hand_over(step, nlocal, ids)
        finally:
            self._atoms.trust(None)

    def _hand_over(self, step: int, nlocal: int, ids: np.ndarray) -> None:
        """Steps 3 and 7 of Fig. 1 around the loop's exchange (rank 0)."""
        started = time.perf_counter()
        if self.first_exchange_at is None:
            self.first_exchange_at = started
        first = self.last_step is None
        if not first and step == self.last_step:
            return  # a run's set-up repeating the last exchange's step
        if not first and step < self.last_step:  # reset_timestep: start counting again
            self.last_step = step
            return
        try:
            if nlocal == 0:  # no atoms (yet, or any more): the rows leave, wait for some
                if self.row_ids.size:
                    self._exchange(self._reading(step, 0, self._emptied(step), None, 0.0))
                self.row_ids, self._sorted_ids, self._local_ids = _NO_ROWS, None, None
                self._reference = _NO_VALUES
                self.last_step = step
                return
            elapsed = 0 if first else step - self.last_step
            self.last_step = step
            self.steps = step
            if self._timestep is None:
                pointer = self.engine._lib.lammps_extract_global(self.engine._handle, b"dt")
                self._timestep = ctypes.c_double.from_address(pointer).value
            dt = self._timestep
            atoms = self._atoms
            temperature, flux = atoms.fix("Temp"), atoms.fix("heatFlux")
            population = None
            reads, builds = dem_callback.step_reads(self.engine) if self.comm is None \
                else (-1, -1)
            # the local order can have changed only where LIGGGHTS built its neighbour lists
            unmoved = builds == self._builds and builds >= 0
            self._builds = builds
            if self._local_ids is None or self._local_ids.size != nlocal \
                    or not (unmoved or kernels.same(self._local_ids, ids)):
                population = self._remap(ids, temperature, step)
                self._local_ids = np.array(ids, dtype=np.int64)
                self._none_fresh = np.zeros(self.row_ids.size, dtype=bool)
                self._fresh = population.fresh if population is not None \
                    else self._none_fresh
                self._contact = np.empty(self.row_ids.size)
            else:
                self._fresh = self._none_fresh
            interval = elapsed * dt
            self._first = first
            if not first and population is None and interval > 0 and reads == 0 \
                    and self._overlap.join is not None \
                    and (self.waits is None or not self.waits(interval)):
                self._hand_beside(step, elapsed, interval, temperature, flux)
                return
            contact_sum = 0.0
            if interval > 0:
                contact_sum = kernels.script_contact_heat(
                    temperature, flux, self._local_of_row, self._capacity_rows,
                    self._reference, self._fresh, dt, interval, self._contact)
            self.inline += 1
            self._exchange(self._reading(step, elapsed, population, self._contact,
                                         contact_sum, interval))
        finally:
            self.timings["exchange"] += time.perf_counter() - started

    # ------------------------------------------------------------------ 4-7 beside LIGGGHTS
    # The exchange needs the step's heatFlux; LIGGGHTS needs its result only at the next
    # step's first fix that reads Temp (a wall with a temperature, the heat fix). Before it
    # LIGGGHTS integrates, re-neighbours and computes the forces without reading Temp. So on
    # a quiet step (nothing reads Temp before that: no output, no end_of_step fix, not the
    # run's last step, no time folder of the driver's) the exchange runs in a worker thread
    # on copies of what it reads (the particle step releases the GIL), LIGGGHTS goes on with
    # the next step on this thread, and the join fix, LIGGGHTS' first, waits for it and
    # writes Temp = T_s. The numbers are the synchronous path's (LIGGGHTS conducts from the
    # same T_s; tests/coupling/test_deck_overlap.py), what the script's dumps and fixes see
    # is too.
    def _hand_beside(self, step: int, elapsed: int, interval: float, temperature: np.ndarray,
                    flux: np.ndarray) -> None:
        """Hand the exchange to the worker with copies of what it reads: Temp and heatFlux
        (its contact heat is computed there), the atom fields of ``copied``, the script's
        per-atom properties, the box."""
        local = self._local_of_row
        temperature, flux = np.array(temperature), np.array(flux)
        copies = {("atom", name): np.array(self._atoms.atom(name)[local])
                  for name in self.copied}
        for name in self.script.properties:
            copies[("fix", name)] = np.array(self._atoms.fix(name)[local])
        geometry = self._geometry() if self.reads_geometry else None

        def exchange():
            contact_sum = kernels.script_contact_heat(
                temperature, flux, local, self._capacity_rows, self._reference, self._fresh,
                self._timestep, interval, self._contact)
            reading = self._reading(step, elapsed, None, self._contact, contact_sum, interval)
            reading.rows = lambda kind, name: copies.get((kind, name))
            reading.geometry = lambda: geometry
            self._exchange(reading)

        self._overlap.start(exchange)
        self._pending_builds = self._builds
        self.overlapped += 1

    def _on_join(self, step: int, nlocal: int, ids: np.ndarray) -> None:
        """The join fix's call (post_force, before the heat fix): the overlapped exchange's
        surface temperatures into Temp before LIGGGHTS conducts from them."""
        if not self._overlap.pending:
            return
        started = time.perf_counter()
        self._atoms.trust((self._overlap.join.atom_capacity(), nlocal))
        try:
            _, builds = dem_callback.step_reads(self.engine)
            self._finish(ids[:nlocal] if nlocal else _NO_ROWS, builds == self._pending_builds)
        finally:
            self._atoms.trust(None)
            self.timings["exchange"] += time.perf_counter() - started

    def _finish(self, ids, unmoved: bool = False) -> None:
        """Wait for the overlapped exchange and write its result back (its error goes to
        the coupling callback's, raised after the run)."""
        deferred = self._overlap.finish(self._callback)  # (the worker's write(), kept)
        if deferred is None or not self.row_ids.size:
            return
        surface, pushed = deferred
        if ids.size == self._local_ids.size and (unmoved or kernels.same(self._local_ids, ids)):
            kernels.script_write_beside(surface, self._atoms.fix("Temp"), self._local_of_row,
                                        self._reference)
            for name, values in pushed.items():
                self._atoms.fix(name)[self._local_of_row] = values
            self._ghosts()
            return
        # LIGGGHTS re-sorted, inserted or deleted atoms since the call: rows by id
        self.joined_by_id += 1
        order = np.argsort(ids, kind="stable")
        at = np.minimum(np.searchsorted(ids[order], self.row_ids), ids.size - 1)
        rows = np.flatnonzero(ids[order][at] == self.row_ids) if ids.size else _NO_ROWS
        local = order[at[rows]]
        self._reference[rows] = surface[rows]  # (rows gone: their reference is not read)
        self._atoms.fix("Temp")[local] = surface[rows]
        for name, values in pushed.items():
            self._atoms.fix(name)[local] = values[rows]
        self._ghosts()

    def _ghosts(self) -> None:
        """Ghost atoms (periodic images) got this step's Temp before the join: send them
        the new values (in a box without periodic images a few microseconds of nothing)."""
        dem_callback.forward_comm(self.engine)

    def _settle(self) -> None:
        """After a run (or on the way out): an exchange still running is waited for and its
        T_s written (LIGGGHTS has added its last heatFlux: Temp = T_s)."""
        if self._overlap.pending:
            if self.engine is None:  # nothing to write into: its error is raised
                self._overlap.finish()
            else:
                self._finish(np.array(self.engine.atom("id"), dtype=np.int64))

    def _reading(self, step, elapsed, population, contact, contact_sum, interval=0.0):
        local = self._local_of_row

        def rows(kind: str, name: str):
            if kind == "fix" and name not in self.script.properties and name not in (
                    "Temp", "heatFlux"):
                return None
            source = self._atoms.fix(name) if kind == "fix" else self._atoms.atom(name)
            return np.array(source[local])

        return ScriptReading(step, _NO_VALUES, _NO_ROWS, _NO_ROWS, _NO_VALUES,
                             contact_heat=contact, interval=interval, elapsed=elapsed,
                             population=population, fresh=getattr(self, "_fresh", None),
                             contact_sum=contact_sum, rows=rows, geometry=self._geometry)

    def _emptied(self, step: int) -> Population:
        return Population(step, _NO_ROWS, np.zeros(self.row_ids.size, dtype=bool), _NO_ROWS,
                          _NO_VALUES, _NO_VALUES, _NO_VALUES, _NO_VALUES)

    def _remap(self, ids: np.ndarray, temperature: np.ndarray, step: int):
        """Rows for this call's local atoms (re-sorted or migrated: only the local order
        changes, None); where atoms came or went, the :class:`Population`."""
        order = np.argsort(ids, kind="stable")
        sorted_ids = ids[order].astype(np.int64)
        if self._sorted_ids is not None and sorted_ids.size == self._sorted_ids.size \
                and np.array_equal(sorted_ids, self._sorted_ids):
            self._local_of_row = order[np.searchsorted(sorted_ids, self.row_ids)]
            return None
        old_ids = self.row_ids
        keep = np.isin(old_ids, sorted_ids)
        new_ids = sorted_ids[~np.isin(sorted_ids, old_ids)]
        new_local = order[np.searchsorted(sorted_ids, new_ids)]
        rows_ids = np.concatenate([old_ids[keep], new_ids])
        local = order[np.searchsorted(sorted_ids, rows_ids)]
        atom = self._atoms.atom
        radius = np.array(atom("radius")[local])
        mass = np.array(atom("rmass")[local])
        kinds = np.array(atom("type")[local])
        heat_capacity = np.array([self._cp_of_type(int(t)) for t in kinds])
        self.row_ids = rows_ids
        self.count = int(rows_ids.size)
        self._sorted_ids = sorted_ids.copy()
        self._local_of_row = local
        self._capacity_rows = mass * heat_capacity
        self._reference = np.concatenate([self._reference[keep], np.zeros(new_ids.size)])
        return Population(step, rows_ids, keep, new_ids,
                          np.array(temperature[new_local], dtype=float), radius, mass,
                          heat_capacity)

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

    def _geometry(self) -> dict:
        lib, handle = self.engine._lib, self.engine._handle
        # Domain's boxlo[3] and boxhi[3]: three doubles each from boxxlo and boxxhi
        lo, hi = (np.ctypeslib.as_array(ctypes.cast(lib.lammps_extract_global(handle, name),
                                                    ctypes.POINTER(ctypes.c_double)),
                                        shape=(3,)).tolist() for name in (b"boxxlo", b"boxxhi"))
        return {"box_lengths": tuple(h - l for h, l in zip(hi, lo)),
                "bed_limits": (lo[1], hi[1]), "region_b_bounds": (lo[1], hi[1])}

    # ------------------------------------------------------------------ 7. write back
    def write(self, surface: np.ndarray | None, solver=None) -> None:
        """Temp = the rows' surface temperatures [K] (less the step's heatFlux dt/(m c_p),
        which LIGGGHTS adds back; rows new in this call and the first call: Temp = T_s), and
        the properties the script pushes from ``solver`` (mean, centre temperature)."""
        if surface is None or not self.row_ids.size:
            return
        if self._overlap.pending:  # overlapped (the worker's call): written at the join
            self._overlap.keep((np.array(surface), {name: np.array(values) for name, values
                                                    in self._pushed(solver).items()}))
            return
        atoms, local = self._atoms, self._local_of_row
        kernels.script_write(surface, atoms.fix("Temp"), atoms.fix("heatFlux"), local,
                             self._capacity_rows, self._fresh, self._first, self._timestep,
                             self._reference)
        for name, values in self._pushed(solver).items():
            atoms.fix(name)[local] = values

    def _pushed(self, solver) -> dict:
        """The properties the script pushes, by row, from ``solver`` (pascal_case.PUSHED:
        heatAv the mean temperature, TempMin the centre temperature)."""
        fields = {"heatAv": "mean_temperature", "TempMin": "centre_temperature"}
        return {name: getattr(solver, fields[name]) for name in self.pushed}

    # ------------------------------------------------------------------ MPI
    def _on_callback_mpi(self, step: int, nlocal: int, ids: np.ndarray) -> None:
        """Every rank sends its atoms' fields to rank 0, rank 0 runs the serial hand-over on
        all of them (in rank order), and every rank writes back Temp and the pushed properties
        of its own atoms. An error on rank 0 is raised everywhere."""
        engine, comm = self.engine, self.comm
        fixes = ["Temp", "heatFlux", *self.pulled]
        mine = {"id": np.array(ids[:nlocal], dtype=np.int64) if nlocal else np.zeros(0, np.int64)}
        for name in ("radius", "rmass", "type", "x", "v"):
            mine[name] = np.array(engine.atom(name))
        for name in fixes + self.pushed:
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
                self._hand_over(step, int(gathered["id"].size), gathered["id"])
            except BaseException as caught:  # noqa: BLE001 - raised on every rank below
                error = caught
            bounds = np.concatenate([[0], np.cumsum(counts)])
            back = ["Temp", *self.pushed]
            payload = [(portable(error), None if error is not None else
                        {name: gathered["fix:" + name][bounds[r]:bounds[r + 1]]
                         for name in back}) for r in range(len(parts))]
            if error is not None:
                comm.scatter(payload, root=0)
                raise error
        error, values = comm.scatter(payload, root=0)
        if error is not None:
            raise rebuilt(error)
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

    # ------------------------------------------------------------------ what the side shows
    def row_field(self, name: str) -> np.ndarray:
        """A per-row copy of LIGGGHTS' atom array ``name`` (``x``, ``radius``: output)."""
        return np.array(self._atoms.atom(name)[self._local_of_row])

    def motion(self):
        raise NotImplementedError("a script's atoms: row_field()")

    def checkpoint(self) -> bytes:
        raise RuntimeError("a LIGGGHTS script writes its own restart files (write_restart)")

    # ------------------------------------------------------------------ 9. finish
    def close(self) -> None:
        try:
            self._overlap.close()
        finally:
            if self.engine is not None:
                self.engine.close()
                self.engine = None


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

    def trust(self, token) -> None:
        pass


def portable(error: BaseException | None):
    """An exception as (class, args, attributes), to be sent to the other ranks."""
    if error is None:
        return None
    return type(error), error.args, dict(getattr(error, "__dict__", {}))


def rebuilt(portable) -> BaseException:
    """The exception :func:`portable` described, rebuilt without calling its __init__."""
    kind, args, attributes = portable
    error = kind.__new__(kind)
    error.args = args
    error.__dict__.update(attributes)
    return error
