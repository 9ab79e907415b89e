"""The LAMMPS side of :mod:`coupling.dem.lammps`: a child process that owns LAMMPS.

Runs in the LAMMPS interpreter (``$LAMMPS_PYTHON``, MPICH: it cannot share a process with
LIGGGHTS' OpenMPI) and imports only numpy, lammps and the deck of :mod:`liggghts.lammps_bed`
(the Lees-Edwards box: triclinic, ``fix deform xy erate gamma remap v``). The heat of every
thermal state lives in the parent, which computes the contact heat (Eq. 10) from the contact
list sent here; LAMMPS' own temperature is uniform and unused, except where LAMMPS conducts
(below: one state coupled every step).

Per coupling step (``fix external pf/callback n``, post_force of every n-th DEM step, inside one
``run``) the child writes by atom id into the shared :class:`ExchangeBuffer` the positions
(velocities and radii when asked) and the box (its tilt moves every step), tells the parent
``exchange STEP`` and waits for ``go``; the parent finds the contacts
(:func:`coupling.kernels.box_contacts`).

Protocol: one line per message, commands on stdin, replies on the original stdout (anything
else that writes to stdout is sent to stderr, the run directory's log):

=========================  =====================================================================
``advance N EVERY MOTION    run N steps; every EVERY-th ``exchange STEP`` -> ``go`` |
CONDUCTS``                 ``stop``; ends with ``done STEP CALLBACK_S WAIT_S`` or ``stopped STEP``;
                           CONDUCTS 1 (EVERY 1): LAMMPS conducts (below)
``snapshot``               x, v, radius, mass by id into the buffer; ``ok STEP``
``command TEXT``           one LAMMPS command between runs; ``ok STEP``
``reload RESTART``         close LAMMPS and open it again from its ``write_restart`` file, as a
                           resume does; ``ok STEP``
``ping``                   ``pong`` (IPC latency)
``quit``                   close LAMMPS and exit
=========================  =====================================================================

Where LAMMPS conducts (one thermal state coupled every step: :class:`coupling.dem.lammps.
LammpsSide` ``conducts``), its pair style's own ``heat radius`` conduction is Eq. 10 (the same
pairs and heat as the parent's contact list to round-off, ~1e-14: tests/coupling/
test_ensemble.py): at each exchange the child sends LAMMPS' heatflow of the step (and zeroes
it, so heat/flow's final_integrate leaves the temperature alone) and, after ``go``, writes the
parent's surface temperatures into LAMMPS' temperature, between which the next step conducts;
a run's set-up writes them too (the set-up's own heatflow is dropped).

Any failure answers ``error "MESSAGE"`` (a JSON string) and the child waits for the next
command; end of stdin (the parent closed or died) ends the child, also in the middle of a run.

Usage: ``python -m coupling.lees_edwards_child CASE.json BUFFER [RESTART]`` (the parent starts
it; with RESTART, a LAMMPS ``write_restart`` file, LAMMPS resumes from it, :func:`open_restart`).
"""
from __future__ import annotations

import ctypes
import json
import mmap
import os
import sys
import time
from pathlib import Path

import numpy as np

from liggghts.case import ShearedBedCase
from liggghts.input_syntax import input_path
from liggghts.lammps_bed import deck, finalize_mpi, open_lammps, opened  # lammps: in there

#: the shared per-atom arrays, rows by atom id - 1: name -> columns (float64)
FIELDS = (("position", 3), ("velocity", 3), ("radius", 1), ("mass", 1), ("temperature", 1),
          ("heatflow", 1), ("local_position", 3), ("order", 1))
#: and the box: origin (xlo, ylo, zlo), then L_x, L_y, L_z, xy, xz, yz (the tilted prism)
BOX_VALUES = 9


def buffer_size(count: int) -> int:
    """Bytes of the buffer of ``count`` atoms."""
    return 8 * (count * sum(columns for _, columns in FIELDS) + BOX_VALUES)


class ExchangeBuffer:
    """Per-atom float64 arrays by atom id in one memory-mapped file both processes map.

    ``position`` (n x 3), ``velocity`` (n x 3), ``radius``, ``mass``, ``heatflow`` and
    ``box`` (origin, edge lengths, tilts: :data:`BOX_VALUES`): the child writes; a
    pipelined reading without motion writes ``local_position`` (n x 3, LAMMPS' local order)
    and ``order`` (the atom id of each of those rows) instead of ``position``;
    ``temperature``: the parent writes (where LAMMPS conducts)."""

    def __init__(self, path: str | Path, count: int, *, create: bool = False):
        self.path = Path(path)
        self.count = int(count)
        size = buffer_size(self.count)
        if create:
            with open(self.path, "wb") as stream:
                stream.truncate(size)
        with open(self.path, "r+b") as stream:
            if os.fstat(stream.fileno()).st_size != size:
                raise ValueError(f"exchange buffer {self.path} does not hold {self.count} atoms")
            self._map = mmap.mmap(stream.fileno(), size)
        flat = np.frombuffer(self._map, dtype=np.float64)
        offset = 0
        for name, columns in FIELDS:
            block = flat[offset:offset + columns * self.count]
            setattr(self, name, block if columns == 1 else block.reshape(self.count, columns))
            offset += columns * self.count
        self.box = flat[offset:offset + BOX_VALUES]

    def close(self) -> None:
        for name in [name for name, _ in FIELDS] + ["box"]:
            setattr(self, name, None)
        try:
            self._map.close()
        except BufferError:  # a caller still holds a view; the mapping goes with the process
            pass


class LammpsBed:
    """LAMMPS with the Lees-Edwards bed of :func:`liggghts.lammps_bed.open_lammps`, atoms from
    ``buffer`` (positions, velocities) or from a restart file. Every n-th DEM step of
    :meth:`run` it writes the positions and the box into the buffer and calls
    :meth:`hand_over` (the coupling loop's turn: in the parent process through the protocol,
    :class:`_Child`, or in this process, coupling.dem.lammps)."""

    FIX = "coupling_exchange"

    def __init__(self, case: ShearedBedCase, buffer: "ExchangeBuffer",
                 restart: str | None = None):
        self.case = case
        self.interval = 1
        self.count = buffer.count
        self.buffer = buffer
        self._open(restart)

    def hand_over(self, step: int) -> bool:
        """The loop's turn after DEM step ``step`` (buffer written); False stops the run."""
        raise NotImplementedError

    #: pipelined runs (:meth:`run`): a reading announced and not yet acknowledged
    pipelined = False
    outstanding = False

    def announce(self, step: int) -> None:
        """A pipelined run's reading of step ``step`` is in the buffer (no answer awaited)."""
        raise NotImplementedError

    def settle(self) -> bool:
        """A pipelined run: wait until the parent has copied the last reading; False if it
        said stop (True where none is outstanding)."""
        return True

    def failed(self, error: BaseException) -> None:
        """An error during a run's callback (the run stops at the end of this step)."""
        raise NotImplementedError

    #: set by a Ctrl-C handler during :meth:`run` (coupling.dem.lammps.LammpsHereSide): an
    #: exception raised inside LAMMPS' ctypes callback is printed and dropped, even one that
    #: lands on its first line, so Ctrl-C is a flag the callback reads
    interrupted = False

    def _open(self, restart: str | None) -> None:
        """LAMMPS from the buffer's atoms or from a restart file, with the exchange's fix and
        the contact computes: the start, a resume and a ``reload`` run this same set-up, so a
        run reloaded from its checkpoint is the run a resume would give."""
        case = self.case
        self.lmp = lmp = (open_lammps(case, self.buffer.position, self.buffer.velocity)
                          if restart is None else open_restart(case, restart))
        # a bare ctypes callback: lammps.set_fix_external_callback would wrap tag, x and f in
        # three new numpy arrays per call (~30 us); the views below are cached instead
        self._callback = lmp.FIX_EXTERNAL_CALLBACK_FUNC(self._on_step)
        self._fixed = False
        self._fix(self.interval)
        self.last_coupled = self.step  # the set-up below is no coupling step
        self.aborted = False
        self.motion = False
        self.conducts = False
        self._order = None  # (ids, rows, flat x/y/z indices) of LAMMPS' local order
        self._order_key = None  # the ids last written to the buffer's ``order``
        self.callback_time = self.wait_time = 0.0
        self._views: dict = {}
        # our own prototype of lammps_extract_atom (the wrapper changes its restype per call)
        self._extract = ctypes.CDLL(lmp.lib._name).lammps_extract_atom
        self._extract.argtypes, self._extract.restype = [ctypes.c_void_p, ctypes.c_char_p], \
            ctypes.c_void_p
        # ... and of lammps_extract_global (write_box)
        self._global = ctypes.CDLL(lmp.lib._name).lammps_extract_global
        self._global.argtypes, self._global.restype = [ctypes.c_void_p, ctypes.c_char_p], \
            ctypes.c_void_p
        self._box_views = None
        if restart is None:  # a restart holds the atoms already; a run 0 there would also
            lmp.command("run 0")  # advance the contact history once more than a straight run
        local = self._local()
        ids = self.view("id")[:local]
        # LAMMPS' own conduction idles: a uniform temperature conducts nothing
        self.view("temperature")[:local] = case.fluid_temperature
        self.view("heatflow")[:local] = 0.0
        self.buffer.mass[ids - 1] = self.view("rmass")[:local]
        self.buffer.radius[ids - 1] = self.view("radius")[:local]

    def _fix(self, interval: int) -> None:
        """The exchange's ``fix external``, calling back every ``interval`` steps."""
        lmp = self.lmp
        if getattr(self, "_fixed", False):
            lmp.command(f"unfix {self.FIX}")
        lmp.command(f"fix {self.FIX} all external pf/callback {int(interval)} 1")
        lmp.lib.lammps_set_fix_external_callback(lmp.lmp, self.FIX.encode(), self._callback,
                                                 None)
        self._fixed, self.interval = True, int(interval)

    # ------------------------------------------------------------------ LAMMPS access
    @property
    def step(self) -> int:
        return int(self.lmp.extract_global("ntimestep"))

    def _local(self) -> int:
        return int(self.lmp.extract_global("nlocal"))

    def view(self, name: str) -> np.ndarray:
        """numpy view of a per-atom array (local + ghost rows), rebuilt only when LAMMPS moved
        it (an address check, ~1 us, instead of a new view, ~10 us)."""
        address = self._extract(self.lmp.lmp, name.encode())
        if name in ("x", "v"):  # double**: the row block can move on its own
            address = (address, ctypes.cast(address, ctypes.POINTER(ctypes.c_void_p))[0])
        cached = self._views.get(name)
        if cached is None or cached[0] != address:
            cached = (address, self.lmp.numpy.extract_atom(name))
            self._views[name] = cached
        return cached[1]

    def write_box(self) -> None:
        """The box now into the buffer: origin, L_x, L_y, L_z, xy, xz, yz (views of the
        Domain's boxlo, boxhi, xy, xz, yz, rebuilt only when boxlo moved: an address check,
        ~1 us, where lmp.extract_box builds lists and tuples, ~8-13 us)."""
        address = self._global(self.lmp.lmp, b"boxlo")
        if self._box_views is None or self._box_views[0] != address:
            where = self._global
            handle = self.lmp.lmp
            self._box_views = (address, np.ctypeslib.as_array(
                (ctypes.c_double * 3).from_address(address)), np.ctypeslib.as_array(
                (ctypes.c_double * 3).from_address(where(handle, b"boxhi"))),
                [np.ctypeslib.as_array((ctypes.c_double * 1).from_address(where(handle, name)))
                 for name in (b"xy", b"xz", b"yz")])
        _, low, high, (xy, xz, yz) = self._box_views
        box = self.buffer.box
        box[:3] = low
        box[3:6] = high - low
        box[6], box[7], box[8] = xy[0], xz[0], yz[0]

    # ------------------------------------------------------------------ the coupling step
    def _on_step(self, caller, step, nlocal, tag_pointer, x_pointer, force_pointer) -> None:
        """post_force of every n-th step (and of a run's set-up, which is not a coupling
        step): heights and the contact list into the buffer, exchange with the parent."""
        if step <= self.last_coupled or self.aborted:
            if self.conducts and not self.aborted:  # a run's set-up: T_s for its first step
                self._temperatures(self._rows(nlocal)[0], nlocal)
            return
        if self.interrupted:  # Ctrl-C noted by run()'s handler: stop at the end of this step
            self._abort()
            return
        started = time.perf_counter()
        try:
            self.last_coupled = step
            if nlocal != self.count:
                raise RuntimeError(f"LAMMPS holds {nlocal} of {self.count} atoms at step "
                                   f"{step}: atoms were lost")
            if self.pipelined and not self.settle():  # the parent said stop
                self._abort()
                self.callback_time += time.perf_counter() - started
                return
            if self.pipelined and not self.motion:  # positions in LAMMPS' order, the order
                self._local_reading(nlocal)         # written only when it changed
                self.announce(step)
                self.callback_time += time.perf_counter() - started
                return
            rows, flat = self._rows(nlocal)
            buffer = self.buffer
            buffer.position.reshape(-1)[flat] = self.view("x")[:nlocal].reshape(-1)
            if self.motion:
                buffer.velocity.reshape(-1)[flat] = self.view("v")[:nlocal].reshape(-1)
                buffer.radius[rows] = self.view("radius")[:nlocal]
            self.write_box()
            if self.conducts:  # the step's contact heat (Eq. 10: LAMMPS' heat radius)
                flow = self.view("heatflow")
                buffer.heatflow[rows] = flow[:nlocal]
            if self.pipelined:  # LAMMPS goes on; the parent acknowledges its copy
                self.announce(step)
                self.callback_time += time.perf_counter() - started
                return
            waited = time.perf_counter()
            go = self.hand_over(step)
            self.wait_time += time.perf_counter() - waited
            if not go:  # the loop failed in its part of the step
                self._abort()
            elif self.conducts:  # the surface temperatures the next step conducts between
                self._temperatures(rows, nlocal)
        except BaseException as error:  # noqa: BLE001 - every failure goes to the loop's
            # side, Ctrl-C too: an exception cannot leave a ctypes callback (it would be
            # printed and dropped, and LAMMPS would run on)
            self.failed(error)
            self._abort(reported=True)
        self.callback_time += time.perf_counter() - started

    def _local_reading(self, nlocal: int) -> None:
        """A pipelined reading without motion: ``local_position`` in LAMMPS' local order (one
        contiguous copy) and ``order`` (the atom ids of those rows), which the parent
        scatters by id on its own time; against a gather by id here, ~11 us less of the
        child's step."""
        buffer = self.buffer
        ids = self.view("id")[:nlocal]
        key = ids.tobytes()
        if key != self._order_key:
            buffer.order[:nlocal] = ids
            self._order_key = key
        buffer.local_position[:nlocal] = self.view("x")[:nlocal]
        self.write_box()

    def _rows(self, nlocal: int) -> tuple[np.ndarray, np.ndarray]:
        """The buffer rows (atom id - 1) of LAMMPS' local atoms and the flat indices of their
        x, y, z there, kept while LAMMPS keeps its order (it sorts every 1,000 steps): one
        gather of n x 3 values by flat index costs ~5 us, a row-indexed one ~12-19 us."""
        ids = self.view("id")[:nlocal]
        cached = self._order
        if cached is None or cached[0].size != nlocal or not np.array_equal(cached[0], ids):
            rows = ids - 1
            cached = self._order = (ids.copy(), rows,
                                    (3 * rows[:, None] + np.arange(3)).reshape(-1))
        return cached[1], cached[2]

    def _temperatures(self, rows: np.ndarray, nlocal: int) -> None:
        """LAMMPS' temperature = the parent's surface temperatures (buffer ``rows``: those of
        the local atoms, :meth:`_rows`); heatflow 0, so that heat/flow's final_integrate of
        this step changes nothing."""
        self.view("temperature")[:nlocal] = self.buffer.temperature[rows]
        self.view("heatflow")[:nlocal] = 0.0

    def _abort(self, reported: bool = False) -> None:
        self.aborted = "reported" if reported else "stopped"
        self.lmp.force_timeout()  # a soft stop at the end of this step

    # ------------------------------------------------------------------ commands
    def run(self, steps: int, every: int, motion: bool, conducts: bool = False,
            pipelined: bool = False) -> str:
        """``steps`` DEM steps, the loop's turn every ``every``: "done", "stopped" (the loop
        said stop) or "failed" (an error went to :meth:`failed`). ``conducts``: LAMMPS
        conducts between the parent's surface temperatures (every step only).
        ``pipelined`` (not with ``conducts``: the heat does not act on the mechanics):
        LAMMPS goes on after it has written a reading, and waits only before it writes the
        next, until the parent has copied this one (:meth:`settle`), so that the parent's
        exchange of one reading runs while LAMMPS computes the next."""
        if conducts and every != 1:
            raise ValueError(f"LAMMPS conducts for a loop coupled every DEM step, not every "
                             f"{every}")
        if every != self.interval:
            self._fix(every)
        self.motion, self.aborted, self.interrupted = motion, False, False
        self.conducts = bool(conducts)
        self.pipelined = bool(pipelined) and not self.conducts
        self.callback_time = self.wait_time = 0.0
        self.last_coupled = self.step
        try:
            self.lmp.command(f"run {int(steps)}")
        finally:
            if self.pipelined and not self.settle() and not self.aborted:
                self.aborted = "stopped"  # the parent said stop to the last reading
            if self.aborted:
                self.lmp.command("timer timeout off")  # force_timeout would stop later runs
        if self.aborted:
            return "failed" if self.aborted == "reported" else "stopped"
        natoms = int(self.lmp.get_natoms())
        if natoms != self.count:
            raise RuntimeError(f"LAMMPS holds {natoms} of {self.count} atoms after step "
                               f"{self.step}: atoms were lost")
        return "done"

    def snapshot(self) -> None:
        """x, v, radius and mass by id and the box into the buffer."""
        local = self._local()
        rows = self.view("id")[:local] - 1
        buffer = self.buffer
        buffer.position[rows] = self.view("x")[:local]
        buffer.velocity[rows] = self.view("v")[:local]
        buffer.radius[rows] = self.view("radius")[:local]
        buffer.mass[rows] = self.view("rmass")[:local]
        self.write_box()

    def reload(self, restart: str) -> None:
        """Close LAMMPS and open it again from its ``write_restart`` file, as a resume does."""
        self.lmp.close()
        self._open(restart)

    def close(self) -> None:
        self.lmp.close()


class _Child(LammpsBed):
    """The LAMMPS side of the protocol (module docstring): the loop's turn is a message to the
    parent and its answer."""

    def __init__(self, case_file: str, buffer_file: str, protocol, commands,
                 restart: str | None = None):
        self.protocol, self.commands = protocol, commands
        case = ShearedBedCase.from_mapping(json.loads(Path(case_file).read_text()))
        count = (os.path.getsize(buffer_file) - buffer_size(0)) // (buffer_size(1)
                                                                   - buffer_size(0))
        super().__init__(case, ExchangeBuffer(buffer_file, count), restart)

    def reply(self, *words) -> None:
        self.protocol.write((" ".join(str(word) for word in words) + "\n").encode())

    def error(self, error: BaseException) -> None:
        message = f"{type(error).__name__}: {error}".strip()
        self.reply("error", json.dumps(message))

    def read(self) -> str:
        line = self.commands.readline()
        if not line:  # the parent closed our stdin or died: nothing left to do
            finalize_mpi()  # MPICH's /dev/shm file (liggghts.lammps_bed)
            os._exit(0)
        return line.decode().strip()

    def hand_over(self, step: int) -> bool:
        self.reply("exchange", step)
        return self.read() == "go"  # else "stop": the parent failed in its part of the step

    def announce(self, step: int) -> None:
        self.reply("exchange", step)
        self.outstanding = True

    def settle(self) -> bool:
        if not self.outstanding:
            return True
        waited = time.perf_counter()
        self.outstanding = False
        answer = self.read()  # the parent answers every reading: "go" once it has copied it
        self.wait_time += time.perf_counter() - waited
        return answer == "go"

    def failed(self, error: BaseException) -> None:
        self.error(error)

    def advance(self, steps: int, every: int, motion: bool, conducts: bool,
                pipelined: bool = False) -> None:
        outcome = self.run(steps, every, motion, conducts, pipelined)
        if outcome == "stopped":
            self.reply("stopped", self.step)
        elif outcome == "done":
            self.reply("done", self.step, repr(self.callback_time), repr(self.wait_time))

    def serve(self) -> None:
        while True:
            line = self.read()
            verb, _, rest = line.partition(" ")
            try:
                if verb == "advance":
                    steps, every, motion, conducts, *pipelined = rest.split()
                    self.advance(int(steps), int(every), motion == "1", conducts == "1",
                                 pipelined == ["1"])
                elif verb == "snapshot":
                    self.snapshot()
                    self.reply("ok", self.step)
                elif verb == "command":
                    self.lmp.command(rest)
                    self.reply("ok", self.step)
                elif verb == "reload":
                    self.reload(rest)
                    self.reply("ok", self.step)
                elif verb == "ping":
                    self.reply("pong")
                elif verb == "quit":
                    self.close()
                    self.buffer.close()
                    return
                else:
                    raise ValueError(f"unknown command {line!r}")
            except Exception as error:  # noqa: BLE001 - answered, the child stays usable
                self.error(error)


def open_restart(case, restart: str):
    """LAMMPS resumed from its ``write_restart`` file: the deck of
    :func:`liggghts.lammps_bed.open_lammps` with ``read_restart`` in place of the box and the
    atoms (the restart holds atoms, velocities, angular velocities, the tilted box and the
    step number, and the per-atom temperature of fix property/atom; fixes are re-specified
    with the same IDs, so that they take their stored per-atom data)."""
    from lammps import lammps  # why: LAMMPS (MPICH) only in this child, never with LIGGGHTS

    lines = []
    for line in deck(case).splitlines():
        if line.startswith(("units", "atom_style", "atom_modify", "boundary", "region")):
            continue  # in the restart file ("newton off" is not: without it the contact
            # history of pair granular, restored from the file, is read as newton on)
        lines.append(f"read_restart {input_path(restart)}" if line.startswith("create_box")
                     else line)
    lmp = opened(lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"]))
    lmp.commands_string("\n".join(lines))
    lmp.commands_string(f"""
fix integrate all nve/sphere
fix heat all heat/flow constant {case.heat_capacity!r}
fix deform all deform 1 xy erate {case.shear_rate!r} remap v flip yes
""")
    return lmp


def main(argv: list[str]) -> int:
    # the protocol keeps the original stdout; everything else printing to fd 1 goes to stderr
    protocol = os.fdopen(os.dup(1), "wb", buffering=0)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    commands = sys.stdin.buffer
    try:
        case_file, buffer_file, *restart = argv
        child = _Child(case_file, buffer_file, protocol, commands,
                       restart[0] if restart else None)
    except Exception as error:  # noqa: BLE001 - the parent raises it with this message
        message = f"{type(error).__name__}: {error}".strip()
        protocol.write(f"error {json.dumps(message)}\n".encode())
        return 1
    child.reply("ready", child.count, child.step)
    child.serve()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
