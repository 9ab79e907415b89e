"""The rough-wall DEM side: the paper's sheared bed between rough walls in Debian's LIGGGHTS.

Forgber et al. (2017), Sect. 4, Fig. 7, with Debian's LIGGGHTS 3.8 in this process
(:mod:`liggghts.engine`): the generated deck (:mod:`liggghts.deck`) moves the particles and
conducts between their surfaces itself (``heat/gran/conduction``, Eq. 10 from the temperatures
in its Temp). Unlike the Lees-Edwards side, this side *conducts*: every n-th step it hands the
loop the contact heat each bed particle received over the interval (:attr:`Reading.
contact_heat`) and the heat that held its wall layers (types 2, 3: part of A and C) at their
temperatures, and the loop writes the particles' new surface temperatures back
(:meth:`LiggghtsBedSide.write`, step 7 of Fig. 1). LIGGGHTS' own Temp update is the accumulator
of the contact heat (:func:`coupling.exchange.contact_heat_rate`) and is overwritten by the
write, so it never counts twice; heatSource stays 0 (the fluid lives in parscale). One thermal
state only: LIGGGHTS conducts between one set of surfaces.

Drivers (``CouplingOptions.driver``): ``callback``, one LIGGGHTS ``run`` per advance that calls
the exchange every n steps from ``fix external pf/callback`` (:mod:`liggghts.callback`; at
post_force, so this side integrates the step's pending heatFlux itself); ``run``, Python drives
``run n`` per coupling step.

MPI (``comm``, an mpi4py communicator): every rank advances LIGGGHTS on its atoms; rank 0 holds
the thermal state. Per coupling step the ranks send (rows, contact heat, y) to rank 0, which
calls the loop's exchange; the surface temperatures of all particles come back by broadcast and
each rank writes them into its own atoms by id. On the other ranks ``exchange`` is not called.
"""
from __future__ import annotations

import ctypes
import time
from pathlib import Path

import numpy as np

from coupling import exchange as exchange_maths
from coupling import kernels
from coupling.dem.beside import Overlap
from coupling.dem.side import Motion, Reading
from coupling.options import CouplingOptions
from liggghts import callback as dem_callback
from liggghts.case import ShearedBedCase
from liggghts.deck import TYPE_BED, TYPE_WALL_BOTTOM, TYPE_WALL_TOP, deck_text, render_deck
from liggghts.input_syntax import input_path
from liggghts.engine import Liggghts
from pyutils.io import write_atomic, write_text_atomic
from pyutils.validation import plain

CALLBACK_FIX = "coupling_exchange"
#: the fix just before the heat fix at which an exchange run beside LIGGGHTS is joined
JOIN_FIX = "coupling_join"
_NO_PAIRS = np.zeros(0, np.int64)
_NO_DISTANCES = np.zeros(0)


def restart_deck_text(case: ShearedBedCase, restart: str,
                      before_heat: tuple[str, ...] = ()) -> str:
    """The deck of :func:`liggghts.deck.deck_text` with ``read_restart`` in place of
    ``read_data`` (atom style, map, boundary and units come from the restart file; fixes keep
    their IDs, so contact history, Temp and the walls' fix move take their stored state)."""
    lines = []
    for line in deck_text(case, "unused.data", heat=True,
                          before_heat=before_heat).splitlines():
        if line.startswith(("atom_style", "atom_modify", "boundary", "units")):
            continue
        lines.append(f"read_restart {input_path(restart)}" if line.startswith("read_data")
                     else line)
    return "\n".join(lines) + "\n"


class _LocalMap:
    """This rank's atoms in LIGGGHTS' current local order, mapped to rows by id.

    ``bed``/``rows``: local indices of the bed atoms and their rows; when this rank holds
    every bed atom (serial runs), ``local_of_row[r]`` is the local index of row r, so that one
    gather reads a per-atom array in row order and one scatter writes it."""

    def __init__(self, ids: np.ndarray, table: np.ndarray, types_by_id: np.ndarray,
                 bed_count: int, heat_capacity_by_id: np.ndarray):
        self.ids = ids.copy()
        self.heat_capacity = heat_capacity_by_id[ids]  # m c_p [J/K] in local order
        rows = exchange_maths.rows_for_ids(table, ids, require=False)
        kinds = types_by_id[ids]
        self.bed = np.flatnonzero(rows >= 0)
        self.rows = rows[self.bed]
        self.wall_top = np.flatnonzero(kinds == TYPE_WALL_TOP)
        self.wall_bottom = np.flatnonzero(kinds == TYPE_WALL_BOTTOM)
        self.local_of_row = None
        if self.bed.size == bed_count:
            self.local_of_row = np.empty(bed_count, dtype=np.int64)
            self.local_of_row[self.rows] = self.bed


class LiggghtsViews:
    """Per-atom views of LIGGGHTS memory, rebuilt only when LIGGGHTS moved the array or the
    number of local atoms changed. Building a numpy view through ctypes costs ~10 us, the
    check ~2 us; per coupling step that matters (benchmarks/coupling_overhead.py). Uses the
    engine's library handle; without it every call builds a fresh view."""

    def __init__(self, engine: Liggghts):
        self.engine = engine
        self._cache: dict = {}
        self._lib = getattr(engine, "_lib", None)
        self._handle = getattr(engine, "_handle", None)
        self._token, self._trusted = None, False

    def _pointer(self, kind: str, name: str, encoded: bytes):
        if self._lib is None:
            return None
        if kind == "fix":
            return self._lib.lammps_extract_fix(self._handle, encoded, 1, 1, 0, 0)
        pointer = self._lib.lammps_extract_atom(self._handle, encoded)
        if pointer and name in ("x", "v", "omega", "f"):  # double**: the rows move too
            pointer = (pointer, ctypes.c_void_p.from_address(pointer).value)
        return pointer

    def trust(self, token) -> None:
        """Inside LIGGGHTS' callback: ``token`` = (atom->nmax, nlocal). While it is unchanged
        LIGGGHTS has reallocated no per-atom array, so cached views are returned without
        asking the library again; a new token drops them. ``None`` ends the trust."""
        if token is not None and token != self._token:
            self._cache.clear()
        self._token, self._trusted = (token if token is not None else self._token,
                                      token is not None)

    def get(self, kind: str, name: str, count: int | None = None) -> np.ndarray:
        """The view of ``kind`` ("atom" or "fix") array ``name``; ``count`` = nlocal when the
        caller knows it (the callback is told), which saves a library call."""
        key = (kind, name)
        cached = self._cache.get(key)
        if self._trusted and cached is not None:
            return cached[2]
        encoded = cached[3] if cached is not None else name.encode()
        pointer = self._pointer(kind, name, encoded)
        if count is None:
            count = self.engine.nlocal
        if pointer is not None and cached is not None and cached[0] == pointer \
                and cached[1] == count:
            return cached[2]
        view = self.engine.fix_vector(name) if kind == "fix" else self.engine.atom(name)
        self._cache[key] = (pointer, count, view, encoded)
        return view


class LiggghtsBedSide:
    """The rough-wall sheared bed of ``case`` in LIGGGHTS, run in ``directory``; a
    :class:`coupling.dem.side.DemSide` that conducts (:attr:`conducts`). ``options``: the
    coupling's :class:`~coupling.options.CouplingOptions` (interval, driver, sort_every,
    processor_grid); ``comm``: an mpi4py communicator (None: serial); ``log``: keep
    ``log.liggghts``. Rows are the bed atoms (type 1) in id order."""

    periodic_in_y = False
    #: LIGGGHTS conducts between the surfaces itself: readings carry the contact heat, and the
    #: loop writes the surface temperatures back (:meth:`write`)
    conducts = True

    def __init__(self, case: ShearedBedCase, directory: str | Path, *,
                 options: CouplingOptions, comm=None, log: bool = False,
                 overlap: bool = True):
        case.require_printed_contact_law("the rough-wall bed's LIGGGHTS")
        #: serial, callback driver: the exchange of a quiet step runs beside LIGGGHTS' next
        #: step (coupling.dem.beside), joined by a fix just before the heat fix, which
        #: writes Temp before LIGGGHTS conducts from it: the same numbers, bit for bit
        self.overlap = bool(overlap) and comm is None and options.driver == "callback"
        self.overlapped = 0
        self._overlap = Overlap()  # its join: the gated fix, once the deck is open
        self.case = case
        self.directory = Path(directory)
        self.options = options
        self.comm = comm
        self.log = log
        self.engine: Liggghts | None = None
        self.steps = 0
        self.timings = {"dem": 0.0, "exchange": 0.0, "contacts": 0.0}
        #: False: LIGGGHTS runs without calling the exchange (benchmarks: the DEM alone)
        self.coupling_enabled = True
        self.map_rebuilds = 0
        self._callback = None
        self._exchange = None
        self._motion = False

    @property
    def rank(self) -> int:
        return 0 if self.comm is None else self.comm.Get_rank()

    def _bcast(self, value):
        return value if self.comm is None else self.comm.bcast(value, root=0)

    # ------------------------------------------------------------------ start
    def start(self, restart: bytes | None = None) -> None:
        """Write and pre-flight the decks, open LIGGGHTS (from ``restart``'s bytes: serial
        only), map the atoms."""
        case, options = self.case, self.options
        if restart is not None and self.comm is not None:
            raise ValueError("resume: a checkpoint resumes a serial bed only (comm=None)")
        if self.rank == 0:
            join = (f"group {JOIN_FIX} subtract all all",
                    f"fix {JOIN_FIX} {JOIN_FIX} external pf/callback 1 1") if self.overlap \
                else ()
            if restart is not None:  # LIGGGHTS from the checkpoint's restart
                written = write_atomic(self.directory / "resume.restart",
                                       lambda path: Path(path).write_bytes(restart))
                deck = write_text_atomic(self.directory / "in.sheared_bed_resume",
                                         restart_deck_text(case, written.name, join))
            else:
                deck, _ = render_deck(case, self.directory, heat=True, before_heat=join)
            lines = ["# coupled LIGGGHTS-parscale bed (coupling.dem.liggghts): the generated "
                     "deck, then", "# the coupling's own settings"]
            if options.processor_grid:
                lines.append(f"processors {options.processor_grid}")
            lines.append(f"include {input_path(deck.name)}")
            if options.sort_every:
                lines.append(f"atom_modify sort {options.sort_every} "
                             f"{plain(case.particle_diameter)}")
            wrapper = write_text_atomic(self.directory / "in.coupled_bed", "\n".join(lines) + "\n")
        else:
            wrapper = None
        wrapper = self._bcast(wrapper)
        self.engine = Liggghts(self.comm, log=(self.directory / "log.liggghts") if self.log
                               else None)
        try:
            self._open(wrapper)
        except BaseException:
            self.close()
            raise

    def _open(self, wrapper: Path) -> None:
        case, options, engine = self.case, self.options, self.engine
        # (the child's binary has no callback for the join fix: the pre-flight drops it)
        engine.open_deck(wrapper, preflight_commands=(f"unfix {JOIN_FIX}", "run 0")
                         if self.overlap else ("run 0",))
        if self.overlap:  # the deck's join fix (no run yet: its callback in time)
            self._overlap.join = dem_callback.ExternalCallback(
                engine, JOIN_FIX, self._on_join, clear_force=False, pass_ids=False,
                gated=True)
        if options.driver == "callback":
            try:
                dem_callback.shim()  # before the fix: without its callback a run would exit()
            except dem_callback.CallbackUnavailable as missing:
                raise RuntimeError(f"{missing}; or choose CouplingOptions(driver='run')") \
                    from None
            n = options.coupling_interval
            # on an empty group the fix adds no force, so its force array needs no clearing
            engine.command(f"group {CALLBACK_FIX} subtract all all")
            engine.command(f"fix {CALLBACK_FIX} {CALLBACK_FIX} external pf/callback {n} {n}")
            self._callback = dem_callback.ExternalCallback(engine, CALLBACK_FIX, self._on_callback,
                                                           clear_force=False, pass_ids=False)
        #: the callback driver ignores calls at or before this DEM step (a run's set-up
        #: calls the fix as well)
        self._last_coupled_step = self._start_step = engine.timestep_number
        engine.run(0, setup=True)
        total = engine.natoms
        types = self._gather_by_id(engine.atom("type"), total)
        masses = self._gather_by_id(engine.atom("rmass"), total)
        positions = self._gather_by_id(engine.atom("x"), total)
        radii = self._gather_by_id(engine.atom("radius"), total)
        if self.rank == 0:
            mapped = (np.asarray(np.rint(types), dtype=int), masses * case.heat_capacity,
                      positions[:, 1].copy(), radii.copy())
        else:
            mapped = None
        types, capacity, heights, radii = self._bcast(mapped)
        self._types_by_id = np.concatenate([[0], types])
        ids_all = np.arange(1, types.size + 1)
        #: ids of the bed atoms, in row order
        self.profile_ids = ids_all[types == TYPE_BED]
        self.count = int(self.profile_ids.size)
        self._table = exchange_maths.row_lookup(self.profile_ids, types.size)
        # m c_p of every atom as LIGGGHTS integrates it (its own masses)
        self._heat_capacity_by_id = np.concatenate([[0.0], capacity])
        wall_capacity = capacity[types != TYPE_BED]
        if wall_capacity.size and np.ptp(wall_capacity) > 1e-14 * np.max(wall_capacity):
            raise ValueError("the wall layers must be equal spheres (one mass)")
        self._wall_capacity = float(wall_capacity[0]) if wall_capacity.size else 0.0
        self._capacity_rows = self._heat_capacity_by_id[self.profile_ids].copy()
        self.radius = radii[self.profile_ids - 1]
        self.heights = heights[self.profile_ids - 1]
        self._written = np.zeros(self.count)  # the surface temperatures last written
        self._contact_rows = np.zeros(self.count)
        self._height_rows = np.zeros(self.count)
        self._held_buffers = (np.empty(self.count, np.int64), np.empty(self.count, np.int64))
        self.geometry = {"box_lengths": (case.box_length, case.box_height, case.box_width),
                         "bed_limits": (case.bottom_wall_centre + case.particle_radius,
                                        case.top_wall_centre - case.particle_radius),
                         "region_b_bounds": case.region_b_bounds}
        self._map: _LocalMap | None = None
        self._views = LiggghtsViews(engine)
        #: dt while LIGGGHTS has computed this step's heatFlux but not yet added it to Temp
        #: (callback driver, at post_force); 0 after a whole run (run driver)
        self._pending_flux_step = 0.0
        self._nlocal: int | None = None  # LIGGGHTS' nlocal while inside its callback
        self._map_current = False
        engine.fix_vector("heatSource")[:] = 0.0

    # ------------------------------------------------------------------ 2. the DEM advances
    def run(self, steps: int, every: int, exchange, motion: bool) -> None:
        """``steps`` DEM steps, ``exchange(Reading)`` after every ``every``-th (which writes
        the surface temperatures back through :meth:`write`)."""
        self._exchange, self._motion = exchange, motion
        started, spent = time.perf_counter(), self.timings["exchange"]
        try:
            if self._callback is not None:  # LIGGGHTS calls _on_callback every n steps
                try:
                    self.engine.run(steps)
                finally:
                    self._settle()
                self._callback.raise_pending()
                if self._overlap.join is not None:
                    self._overlap.join.raise_pending()
            else:
                for _ in range(steps // every):
                    self.engine.run(every)
                    self.steps += every
                    if self.coupling_enabled:
                        self._hand_over()
        finally:
            if self._callback is not None:
                self.steps = self.engine.timestep_number - self._start_step
            self.timings["dem"] += time.perf_counter() - started \
                - (self.timings["exchange"] - spent)

    def _on_callback(self, step: int, nlocal: int, ids: np.ndarray) -> None:
        """Called by LIGGGHTS (callback driver) at post_force of every n-th step."""
        if step <= self._last_coupled_step:
            return
        self._last_coupled_step = step
        if not self.coupling_enabled:
            return
        self.steps = step - self._start_step
        self._pending_flux_step = self.case.time_step
        self._nlocal = nlocal
        self._views.trust((self._callback.atom_capacity(), nlocal))
        try:
            if self._overlap.join is not None \
                    and dem_callback.step_reads(self.engine)[0] == 0:
                self._beside_step()  # nothing reads Temp before the next step's heat fix
            else:
                self._hand_over()
        finally:
            self._pending_flux_step = 0.0
            self._nlocal = None
            self._map_current = False
            self._views.trust(None)

    def _hand_over(self) -> None:
        """Steps 3 and 7 of Fig. 1 around the loop's exchange (rank 0)."""
        started = time.perf_counter()
        try:
            reading = self.read()
            if self.rank == 0:
                self._exchange(reading)  # the loop writes the surfaces back (write)
            else:
                self.write(None)
        finally:
            self.timings["exchange"] += time.perf_counter() - started

    # ------------------------------------------------------------------ 4-7 beside LIGGGHTS
    def _beside_step(self) -> None:
        """Step 3 here (it clears the step's heatFlux: LIGGGHTS' final_integrate then leaves
        Temp at the last T_s), steps 4-7 in the worker; :meth:`_on_join` writes T_s."""
        started = time.perf_counter()
        try:
            reading = self.read()
            self._overlap.start(lambda: self._exchange(reading))
            self.overlapped += 1
        finally:
            self.timings["exchange"] += time.perf_counter() - started

    def _on_join(self, step: int, nlocal: int, ids) -> None:
        """The join fix's call (post_force of the next step, before the heat fix)."""
        if not self._overlap.pending:
            return
        started = time.perf_counter()
        self._nlocal = nlocal
        self._views.trust((self._overlap.join.atom_capacity(), nlocal))
        try:
            self._finish()
        finally:
            self._nlocal = None
            self._map_current = False
            self._views.trust(None)
            self.timings["exchange"] += time.perf_counter() - started

    def _finish(self) -> None:
        """Wait for the exchange beside LIGGGHTS; write its surface temperatures (its error
        goes to the coupling callback's, raised after the run)."""
        surface = self._overlap.finish(self._callback)  # (the worker's write(), kept)
        if surface is not None:
            self._write_now(surface)  # LIGGGHTS' local order looked up again (re-sorting)
            # this step's ghosts (the periodic images in x and z) got Temp before the join
            dem_callback.forward_comm(self.engine)

    def _settle(self) -> None:
        """After a run: an exchange still beside LIGGGHTS is waited for and written."""
        if self._overlap.pending:
            self._nlocal, self._map_current = self.engine.nlocal, False
            try:
                self._finish()
            finally:
                self._nlocal = None

    def _local_map(self) -> _LocalMap:
        """The id -> row map of this rank's atoms, rebuilt whenever LIGGGHTS re-sorted or
        migrated them (the local ids differ from the last coupling step's)."""
        if self._map_current:  # checked already in this callback: LIGGGHTS has not moved
            return self._map
        ids = self._views.get("atom", "id", self._nlocal)
        self._map_current = self._nlocal is not None  # valid until the callback returns
        if self._map is None or self._map.ids.shape != ids.shape \
                or not kernels.same(self._map.ids, ids):
            self._map = _LocalMap(ids, self._table, self._types_by_id, self.count,
                                  self._heat_capacity_by_id)
            self.map_rebuilds += 1
        return self._map

    def _serial(self, local: _LocalMap) -> bool:
        """The compiled serial path (coupling.kernels) applies: one rank holds every atom."""
        return self.comm is None and local.local_of_row is not None

    # ------------------------------------------------------------------ 3. read
    def read(self) -> Reading | None:
        """Contact heat rate Q [W] and height y of every bed particle (rows), the heat that
        held the wall layers over the interval [J] (rank 0; None elsewhere)."""
        local = self._local_map()
        interval = self.options.coupling_interval * self.case.time_step
        low, high = self.case.region_b_bounds
        views, count = self._views, self._nlocal
        if self._serial(local):  # one compiled pass (the same arithmetic as below)
            top, bottom = self._held_buffers
            _, _, wall_top, wall_bottom, _ = kernels.receive(
                views.get("fix", "Temp", count), views.get("fix", "heatFlux", count),
                self._pending_flux_step, views.get("atom", "x", count), local.local_of_row,
                self._written, self._capacity_rows, interval, low, high, local.wall_top,
                local.wall_bottom, self._wall_capacity, self.case.temperature_top,
                self.case.temperature_bottom, self._contact_rows, self._height_rows, top,
                bottom)
            motion = self._motion_rows(local) if self._motion else {}
            return Reading(self.steps, self._height_rows, _NO_PAIRS, _NO_PAIRS, _NO_DISTANCES,
                           motion, contact_heat=self._contact_rows,
                           held_heat=(wall_top, wall_bottom))
        if self._pending_flux_step:  # the step's heatFlux, which LIGGGHTS adds only later
            flux = views.get("fix", "heatFlux", count)
            temperature = views.get("fix", "Temp", count)
            temperature += flux * self._pending_flux_step / local.heat_capacity
            flux[:] = 0.0
        temperature = views.get("fix", "Temp", count)
        positions = views.get("atom", "x", count)
        # held walls: m c_p (T_held - Temp) is the heat that keeps them at T_held
        wall_top = -self._wall_capacity * (float(temperature[local.wall_top].sum())
                                           - local.wall_top.size * self.case.temperature_top)
        wall_bottom = -self._wall_capacity * (float(temperature[local.wall_bottom].sum())
                                              - local.wall_bottom.size
                                              * self.case.temperature_bottom)
        contact = exchange_maths.contact_heat_rate(temperature[local.bed],
                                                   self._written[local.rows],
                                                   self._capacity_rows[local.rows], interval)
        motion = {name: np.array(values[local.bed]) for name, values in
                  self._motion_local().items()} if self._motion else {}
        part = (local.rows, contact, positions[local.bed, 1].copy(), motion)
        parts = [part] if self.comm is None else self.comm.gather(part, root=0)
        if self.comm is not None:
            wall_top = self.comm.reduce(wall_top, root=0)
            wall_bottom = self.comm.reduce(wall_bottom, root=0)
        if self.rank != 0:
            return None
        contact_rows, height_rows, gathered = np.empty(self.count), np.empty(self.count), {}
        for rows, part_contact, part_height, part_motion in parts:
            contact_rows[rows] = part_contact
            height_rows[rows] = part_height
            for name, values in part_motion.items():
                if name not in gathered:
                    gathered[name] = np.empty((self.count,) + values.shape[1:])
                gathered[name][rows] = values
        return Reading(self.steps, height_rows, _NO_PAIRS, _NO_PAIRS, _NO_DISTANCES, gathered,
                       contact_heat=contact_rows, held_heat=(wall_top, wall_bottom))

    def _motion_local(self) -> dict:
        views, count = self._views, self._nlocal
        return {"positions": views.get("atom", "x", count),
                "velocities": views.get("atom", "v", count),
                "radii": views.get("atom", "radius", count)}

    def _motion_rows(self, local: _LocalMap) -> dict:
        return {name: values[local.local_of_row] for name, values in
                self._motion_local().items()}

    # ------------------------------------------------------------------ 7. write back
    def write(self, surface: np.ndarray | None, solver=None) -> None:
        """The bed particles' surface temperatures [K] by row (rank 0; None elsewhere) into
        LIGGGHTS' Temp by atom id; the walls get their held temperatures (``solver``, the
        particles' batch, is not needed here)."""
        if self._overlap.pending:  # the worker's call: written at the join
            self._overlap.keep(np.array(surface))
            return
        self._write_now(surface)

    def _write_now(self, surface: np.ndarray | None) -> None:
        if self.comm is not None:
            surface = self.comm.bcast(surface if self.rank == 0 else None, root=0)
        local = self._local_map()
        temperature = self._views.get("fix", "Temp", self._nlocal)
        case = self.case
        if self._serial(local):
            kernels.send(surface, local.local_of_row, temperature, self._written,
                         local.wall_top, local.wall_bottom, case.temperature_top,
                         case.temperature_bottom)
            return
        self._written[:] = surface
        temperature[local.bed] = surface[local.rows]
        temperature[local.wall_top] = case.temperature_top
        temperature[local.wall_bottom] = case.temperature_bottom

    # ------------------------------------------------------------------ what the side shows
    def _gather_by_id(self, values: np.ndarray, count: int):
        """Per-atom values (local order) as an array by id - 1 on rank 0 (None elsewhere)."""
        gathered = self.engine.gather(np.asarray(values).copy())
        if gathered is None:
            return None
        if len(gathered) != count:
            raise RuntimeError(f"expected {count} atoms, LIGGGHTS has {len(gathered)}")
        return gathered

    def motion(self) -> Motion | None:
        """Every atom by id (walls too) on rank 0 (None elsewhere); call on all ranks."""
        count = self._types_by_id.size - 1
        fields = {name: self._gather_by_id(self.engine.atom(name), count)
                  for name in ("x", "v", "radius", "rmass")}
        if self.rank != 0:
            return None
        return Motion(self.steps, fields["x"], fields["v"], fields["radius"], fields["rmass"],
                      types=self._types_by_id[1:].copy(), profile_ids=self.profile_ids.copy())

    # ------------------------------------------------------------------ 8. checkpoint
    def checkpoint(self) -> bytes:
        """LIGGGHTS' ``write_restart`` file (atoms, velocities, contact history, the walls'
        fix move state), between advances (serial)."""
        if self.comm is not None:
            raise RuntimeError("checkpoint_parts: a serial bed only (comm=None)")
        restart = (self.directory / ".checkpoint.restart").resolve()
        self.engine.command(f"write_restart {input_path(restart)}")
        try:
            data = restart.read_bytes()
        finally:
            restart.unlink(missing_ok=True)
        # a resumed LIGGGHTS starts with a run set-up (neighbour lists and forces rebuilt,
        # which moves the contact history on); the same set-up here keeps the two runs equal
        # (measured: without it, 0.4 % apart in q_conv one sample after the resume)
        self.engine.run(0, setup=True)
        return data

    # ------------------------------------------------------------------ 9. finish
    def close(self) -> None:
        try:
            self._overlap.close()
        finally:
            self._close_engine()

    def _close_engine(self) -> None:
        if self.engine is not None:
            self.engine.close()
            self.engine = None
