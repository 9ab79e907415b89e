"""The Lees-Edwards DEM side: LAMMPS in a child process (:mod:`coupling.lees_edwards_child`).

Debian's LIGGGHTS 3.8 has no Lees-Edwards boundary, so the paper's homogeneous shear (Sect. 4)
runs in LAMMPS' GRANULAR package: a fully periodic triclinic box deformed by ``fix deform xy
erate gamma remap v`` (:mod:`liggghts.lammps_bed`: Eqs. 1-6 with the case's k_n and eta, Eqs.
16 and 41). LAMMPS links MPICH and cannot share a process with LIGGGHTS (OpenMPI), so a child
started with the LAMMPS interpreter (``$LAMMPS_PYTHON``, :func:`liggghts.lammps_bed.
_interpreter`) owns LAMMPS and this process owns the heat.

Per coupling step (LAMMPS calls the child back every n steps through ``fix external`` inside
one ``run``) the child writes the positions and the tilted box into a memory-mapped buffer by
atom id and tells this process ``exchange STEP``; here the contact list is found
(:func:`coupling.kernels.box_contacts`: every overlapping pair, through periodic and sheared
images, as LAMMPS' own ``heat radius`` conduction sees them, tested against LAMMPS' heatflow)
and the loop steps every thermal state on it. LAMMPS' own temperature is uniform and unused
(the heat does not act on the mechanics), so the run is pipelined: this process copies the
buffer and answers ``go`` at once, the child computes its next DEM steps while the exchange
runs here on the copy, and waits only before it writes its next reading, until this one is
copied. Where LAMMPS conducts (one state coupled every step, :class:`LammpsSide`
``conducts``, on request) the child waits for the surface temperatures instead: ``go``
comes after the exchange.

IPC: the buffer, plus a one-line message each way per coupling step through the child's
stdin/stdout. A failure of the exchange here stops the child at its next reading's answer: a
pipelined run's DEM is then two steps past the failed reading. A failure in the child raises
:class:`LammpsChildError` here with the child's message; the child ends when this process
closes the side or dies (end of stdin).
"""
from __future__ import annotations

import json
import os
import select
import shutil
import signal
import subprocess
import threading
import time
import weakref
from pathlib import Path

import numpy as np

from coupling.dem.beside import Beside
from coupling.dem.contacts import ContactList
from coupling.dem.side import Motion, Reading
from coupling.lees_edwards_child import ExchangeBuffer
from liggghts.case import ShearedBedCase
from liggghts.deck import TYPE_BED, initial_packing
from liggghts.input_syntax import input_path
from liggghts.lammps_bed import _box, _interpreter, load_here, remove_shared_memory
from pyutils.io import write_atomic, write_text_atomic

#: skin of the contact list's candidates in d_p (LAMMPS' ``neighbor 0.2 d_p bin``)
SKIN_RATIO = 0.2
#: how long this process waits for one message of the child before it gives up [s]
REPLY_TIMEOUT = 900.0
_NO_PAIRS = np.zeros(0, dtype=np.int64)
_NO_DISTANCES = np.zeros(0)


class LammpsChildError(RuntimeError):
    """An error in the LAMMPS child, with its message (or, if it died, its log's last lines)."""


def _end_child(process: subprocess.Popen) -> None:
    """Finaliser: the child must not outlive a side that was never closed."""
    if process.poll() is None:
        try:
            process.stdin.close()
            process.wait(timeout=5)
        except (OSError, subprocess.TimeoutExpired):
            process.kill()
            process.wait()
    remove_shared_memory(process.pid)  # a killed child's MPICH file


class LammpsSide:
    """The Lees-Edwards bed of ``case`` (its mechanics) in a LAMMPS child, run in
    ``directory``; a :class:`coupling.dem.side.DemSide`.

    ``conducts``: LAMMPS conducts between the surface temperatures the loop writes back
    (one thermal state, coupled every DEM step): its pair style's ``heat radius`` conduction
    is Eq. 10 on the same pairs (to round-off, ~1e-14), so the reading carries LAMMPS' heat
    of the step instead of a contact list, and no list is kept here (what the list and the
    contact heat cost: ~60-110 us a step at 1,100 spheres, benchmarks/ensemble_cost.py)."""

    #: the box is periodic in y (coupling.measure unwraps displacements with its height)
    periodic_in_y = True

    def __init__(self, case: ShearedBedCase, directory: str | Path, *, conducts: bool = False):
        self.case = case
        self.conducts = bool(conducts)
        self.directory = Path(directory)
        self._process: subprocess.Popen | None = None
        self._buffer: ExchangeBuffer | None = None
        self.steps = 0
        #: wall time [s]: the DEM (the child's run less its callbacks), the exchange (the
        #: child's callbacks: the loop's step, messages, buffer copies, waking up) and, of
        #: that, finding the contacts here
        self.timings = {"dem": 0.0, "exchange": 0.0, "contacts": 0.0}
        #: the child's side [s]: all time in its callbacks, of which waiting for this process
        self.child_timings = {"callback": 0.0, "wait": 0.0}
        y_low, y_high = _box(case)
        self.geometry = {"box_lengths": (case.box_length, case.bed_height, case.box_width),
                         "bed_limits": (y_low, y_high), "region_b_bounds": case.region_b_bounds}

    @property
    def child_pid(self) -> int | None:
        return None if self._process is None else self._process.pid

    # ================================================================== start and stop
    def start(self, restart: bytes | None = None) -> None:
        """The case's amorphous start packing (or the restart file's atoms) in LAMMPS."""
        case = self.case
        self._check()
        self.directory.mkdir(parents=True, exist_ok=True)
        if restart is None:
            packing = initial_packing(case, boundary="periodic")  # no wall layers: periodic in y
            bed = packing.types == TYPE_BED
            count = int(bed.sum())
            self.heights = packing.positions[bed, 1].copy()
        else:
            count = int(np.frombuffer(restart[-8:], dtype=np.int64)[0])
            self.heights = None
        self.count = count
        self._buffer = ExchangeBuffer(self.directory / "exchange.buffer", count, create=True)
        restart_file = None
        if restart is None:
            self._buffer.position[:] = packing.positions[bed]
            self._buffer.velocity[:] = packing.velocities[bed]
        else:
            restart_file = write_atomic(self.directory / "resume.restart",
                                        lambda path: Path(path).write_bytes(restart[:-8]))
        self._open(count, restart_file)
        if self.heights is None:
            self.motion()
            self.heights = self._buffer.position[:, 1].copy()
        self.radius = self._buffer.radius.copy()
        #: the overlapping pairs, a Verlet list with LAMMPS' own skin (liggghts.lammps_bed)
        self.contacts = ContactList(self.radius, SKIN_RATIO * case.particle_diameter)
        self.steps = 0

    def _check(self) -> None:
        """Before anything is made: can LAMMPS start?"""
        python, _ = _interpreter()
        if shutil.which(python) is None:
            raise LammpsChildError(f"the LAMMPS interpreter {python!r} ($LAMMPS_PYTHON) cannot "
                                   f"be started: no such executable")

    def _open(self, count: int, restart: Path | None) -> None:
        """Start the child on the buffer (or the restart file); its step number."""
        python, environment = _interpreter()
        case_file = write_text_atomic(self.directory / "case.json",
                                      json.dumps(self.case.to_dict()))
        environment.setdefault("OPENBLAS_NUM_THREADS", "1")
        self._log_path = self.directory / "lammps_child.log"
        command = [python, "-m", "coupling.lees_edwards_child", str(case_file.resolve()),
                   str(self._buffer.path.resolve())]
        if restart is not None:
            command.append(str(Path(restart).resolve()))
        with open(self._log_path, "wb") as log:
            try:
                self._process = subprocess.Popen(command, stdin=subprocess.PIPE,
                                                 stdout=subprocess.PIPE, stderr=log,
                                                 env=environment, cwd=self.directory, bufsize=0)
            except OSError as error:
                self.close()
                raise LammpsChildError(f"the LAMMPS interpreter {python!r} ($LAMMPS_PYTHON) "
                                       f"cannot be started: {error}") from None
        self._finalizer = weakref.finalize(self, _end_child, self._process)
        self._pending = bytearray()
        try:
            words = self._expect("ready")
            if int(words[0]) != count:
                raise LammpsChildError(f"the child holds {words[0]} atoms, expected {count}")
        except LammpsChildError as error:
            self.close()
            raise LammpsChildError(f"{error} (LAMMPS interpreter {python}: $LAMMPS_PYTHON, "
                                   f"e.g. .venv-lammps/bin/python from tools/setup.sh)") from None
        except BaseException:
            self.close()
            raise
        self._start_step = int(words[1])

    def close(self) -> None:
        """Stop LAMMPS and remove the shared buffer."""
        self._close_dem()
        if self._buffer is not None:
            self._buffer.close()
            self._buffer.path.unlink(missing_ok=True)
            self._buffer = None

    def _close_dem(self) -> None:
        """Stop the child (quit, then kill after 10 s)."""
        process, self._process = self._process, None
        if process is not None:
            try:
                process.stdin.write(b"quit\n")
                process.stdin.close()
            except OSError:
                pass
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            remove_shared_memory(process.pid)  # a killed child's MPICH file
            process.stdout.close()
            self._finalizer.detach()

    # ================================================================== the child's protocol
    def _send(self, line: str) -> None:
        if self._process is None:
            raise RuntimeError("the bed is not started (call start() or use it in a with block)")
        try:
            self._process.stdin.write(line.encode() + b"\n")
        except OSError:
            raise self._died() from None

    def _died(self) -> LammpsChildError:
        code = self._process.wait(timeout=10)
        remove_shared_memory(self._process.pid)  # a killed child's MPICH file
        tail = self._log_path.read_text(errors="replace").strip().splitlines()[-15:]
        return LammpsChildError(f"the LAMMPS child (pid {self._process.pid}) ended with exit "
                                f"code {code}; " + (f"last lines of {self._log_path}:\n"
                                                    + "\n".join(tail) if tail else
                                                    f"{self._log_path} is empty"))

    def _receive(self) -> tuple[str, list[str]]:
        """The next message of the child; its ``error`` raises LammpsChildError."""
        stream = self._process.stdout.fileno()
        while b"\n" not in self._pending:
            ready, _, _ = select.select([stream], [], [], REPLY_TIMEOUT)
            if not ready:
                self._process.kill()
                raise LammpsChildError(f"the LAMMPS child sent nothing for {REPLY_TIMEOUT:g} s "
                                       f"and was killed (log: {self._log_path})")
            chunk = os.read(stream, 65536)
            if not chunk:
                raise self._died()
            self._pending += chunk
        line, _, rest = bytes(self._pending).partition(b"\n")
        self._pending = bytearray(rest)
        verb, _, words = line.decode().partition(" ")
        if verb == "error":
            raise LammpsChildError(f"LAMMPS child: {json.loads(words)}")
        return verb, words.split()

    def _expect(self, verb: str) -> list[str]:
        got, words = self._receive()
        if got != verb:
            raise LammpsChildError(f"LAMMPS child: expected {verb!r}, got {got!r} {words}")
        return words

    def command(self, text: str) -> None:
        """Run one LAMMPS command in the child between runs (e.g. ``thermo 100``); a LAMMPS
        error raises LammpsChildError with LAMMPS' message, and the side stays usable."""
        if "\n" in text:
            raise ValueError("command must be one line")
        self._send(f"command {text}")
        self._expect("ok")

    def ping(self) -> float:
        """One empty round trip to the child [s] (the message part of the IPC cost)."""
        started = time.perf_counter()
        self._send("ping")
        self._expect("pong")
        return time.perf_counter() - started

    # ================================================================== the DEM advances
    #: the child goes on after each reading while this process exchanges on a copy of it
    #: (where LAMMPS does not conduct: nothing of the exchange goes back to LAMMPS)
    pipelined = True

    def run(self, steps: int, every: int, exchange, motion: bool) -> None:
        """``steps`` DEM steps in one LAMMPS run; ``exchange(Reading)`` every ``every``.

        Pipelined (not where LAMMPS conducts): at each reading this process copies the
        buffer, answers ``go`` at once and exchanges on the copy while the child computes
        the next DEM steps; the child waits only before it writes the next reading, until
        the copy is made (coupling.lees_edwards_child). The numbers are the same: the
        exchange reads nothing else from LAMMPS and writes nothing back."""
        started = time.perf_counter()
        self._check_every(every)
        pipelined = self.pipelined and not self.conducts
        self._send(f"advance {int(steps)} {int(every)} {int(motion)} {int(self.conducts)} "
                   f"{int(pipelined)}")
        while True:
            verb, words = self._receive()
            if verb == "exchange":
                self.steps = int(words[0]) - self._start_step
                try:
                    exchange(self._copied(motion) if pipelined else self._reading(motion))
                except BaseException:
                    if not pipelined:
                        self._send("stop")
                    self._drain()
                    raise
                if not pipelined:
                    self._send("go")
            elif verb == "done":
                self.steps = int(words[0]) - self._start_step
                callback = float(words[1])
                self.child_timings["callback"] += callback
                self.child_timings["wait"] += float(words[2])
                self.timings["dem"] += time.perf_counter() - started - callback
                self.timings["exchange"] += callback
                return
            else:
                raise LammpsChildError(f"LAMMPS child: unexpected {verb!r} {words}")

    def _copied(self, motion: bool) -> Reading:
        """A pipelined reading: the buffer copied, ``go`` answered (the child may write the
        next reading), then the contact list found on the copy."""
        buffer = self._buffer
        if motion:
            positions = buffer.position.copy()
        else:  # the child's local order (coupling.lees_edwards_child: LammpsBed._local_reading)
            positions = np.empty_like(buffer.position)
            positions[buffer.order.astype(np.int64) - 1] = buffer.local_position
        box = buffer.box.copy()
        extra = ({"positions": positions, "velocities": buffer.velocity.copy(),
                  "radii": buffer.radius.copy()} if motion else {})
        self._send("go")
        return self._contact_reading(self.steps, positions, box, extra)

    def _contact_reading(self, steps: int, positions: np.ndarray, box: np.ndarray,
                         extra: dict) -> Reading:
        """Step 3 on the contact list: the overlapping pairs of ``positions`` in ``box``
        found here (timed as "contacts"), the heights, and ``extra`` (motion, when asked)."""
        contacts, found = self.contacts, time.perf_counter()
        pairs = contacts.find(positions, box)
        self.timings["contacts"] += time.perf_counter() - found
        return Reading(steps, positions[:, 1], contacts.first[:pairs],
                       contacts.second[:pairs], contacts.distance[:pairs], extra)

    def _check_every(self, every: int) -> None:
        if self.conducts and every != 1:
            raise ValueError(f"coupling_interval: LAMMPS conducts for a loop coupled every "
                             f"DEM step, not every {every}")

    def _reading(self, motion: bool) -> Reading:
        """Step 3 of Fig. 1 from the buffer the DEM has just written: heights, the contact
        list (found here; or, where LAMMPS conducts, its heat of the step) and, when asked,
        positions, velocities and radii."""
        buffer = self._buffer
        extra = ({"positions": buffer.position, "velocities": buffer.velocity,
                  "radii": buffer.radius} if motion else {})
        if self.conducts:
            return Reading(self.steps, buffer.position[:, 1], _NO_PAIRS, _NO_PAIRS,
                           _NO_DISTANCES, extra, contact_heat=buffer.heatflow)
        return self._contact_reading(self.steps, buffer.position, buffer.box, extra)

    def write(self, surface: np.ndarray, solver=None) -> None:
        """The surface temperatures [K] by row, which LAMMPS conducts between next (where it
        conducts)."""
        self._buffer.temperature[:] = surface

    def _drain(self) -> None:
        """After a failure here: wait until the child has stopped its run (each reading it
        still sends is answered ``stop``; a pipelined run may also have ended first)."""
        while True:
            verb, words = self._receive()
            if verb in ("stopped", "done"):
                self.steps = int(words[0]) - self._start_step
                return
            if verb == "exchange":
                self._send("stop")


    def _snapshot(self) -> None:
        self._send("snapshot")
        self._expect("ok")

    def _reload(self, restart: Path) -> None:
        self._send(f"reload {restart}")
        self._expect("ok")

    # ================================================================== snapshot, checkpoint
    def motion(self) -> Motion:
        """Every particle by row: LAMMPS' x (wrapped into [0, L_x)), v, radius, mass."""
        self._snapshot()
        buffer = self._buffer
        positions = buffer.position.copy()
        positions[:, 0] = np.mod(positions[:, 0], self.case.box_length)
        return Motion(self.steps, positions, buffer.velocity.copy(), buffer.radius.copy(),
                      buffer.mass.copy())

    def checkpoint(self) -> bytes:
        """LAMMPS' restart file (``write_restart`` in the child) as bytes, the atom count
        after it (8 bytes). The child then reopens LAMMPS from that file, as a resume does:
        ``write_restart`` alone moves a continuing run off its path at round-off, which the
        chaotic DEM grows (4 x 15 x 4 d_p at gamma_dot 0.1: particles 3.3 d apart after 3,400
        steps, checkpointed every 100 steps or never), so a run's trajectory would depend on
        when its checkpoints came; reloaded, a resumed run is the uninterrupted run, bit for
        bit (tests/coupling/test_checkpoint.py)."""
        restart = (self.directory / ".checkpoint.restart").resolve()
        self.command(f"write_restart {input_path(restart)}")
        try:
            data = restart.read_bytes()
            self._reload(restart)
        finally:
            restart.unlink(missing_ok=True)
        self.contacts.reset()  # a resume starts with a fresh list too
        return data + np.int64(self.count).tobytes()


class LammpsHereSide(LammpsSide):
    """:class:`LammpsSide` with LAMMPS in this process (:func:`liggghts.lammps_bed.load_here`:
    only where OpenMPI and LIGGGHTS are not, and LIGGGHTS refuses to open after it): LAMMPS
    calls the loop straight from its ``fix external`` callback, with no messages and no
    second process to wake (what the child costs: ~100 us an exchange,
    benchmarks/ensemble_cost.py). The same trajectory and numbers as the child, bit for bit
    (tests/coupling/test_ensemble.py)."""

    #: where LAMMPS does not conduct, the exchange of one reading runs in a worker thread
    #: (coupling.dem.beside.Beside) on a copy of it while LAMMPS computes the next DEM steps
    #: on this thread (its ctypes calls release the GIL; the particle step does too)
    pipelined = True

    def _check(self) -> None:
        load_here()

    def _open(self, count: int, restart: Path | None) -> None:
        # why: lammps (MPICH) is importable only after load_here; never with LIGGGHTS
        from coupling.lees_edwards_child import LammpsBed

        side = self

        class Here(LammpsBed):
            def hand_over(self, step: int) -> bool:
                side.steps = step - side._start_step
                if not side._pipelined:
                    side._exchange(side._reading(side._motion))
                    return True
                side._beside.result()  # the last reading's exchange (its error: raised)
                side._beside.submit(side._exchange_copy(side._motion))
                return True

            def failed(self, error: BaseException) -> None:
                side._failure = error

        self._failure = None
        self._engine = Here(self.case, self._buffer,
                            None if restart is None else str(Path(restart).resolve()))
        self._start_step = self._engine.step

    def _exchange_copy(self, motion: bool):
        """The exchange of the reading in the buffer now, on a copy of it (for the worker)."""
        buffer = self._buffer
        positions, box = buffer.position.copy(), buffer.box.copy()
        extra = ({"positions": positions, "velocities": buffer.velocity.copy(),
                  "radii": buffer.radius.copy()} if motion else {})
        steps, exchange = self.steps, self._exchange
        return lambda: exchange(self._contact_reading(steps, positions, box, extra))

    def run(self, steps: int, every: int, exchange, motion: bool) -> None:
        self._check_every(every)
        self._exchange, self._motion, self._failure = exchange, motion, None
        self._pipelined = self.pipelined and not self.conducts
        if self._pipelined and getattr(self, "_beside", None) is None:
            self._beside = Beside()
        started = time.perf_counter()
        engine = self._engine
        # Ctrl-C during the run: a flag for the callback (an exception raised in LAMMPS'
        # ctypes callback is dropped), raised here once LAMMPS has stopped
        handler = None
        if threading.current_thread() is threading.main_thread() \
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            def note(signum, frame):
                engine.interrupted = True
            handler = signal.signal(signal.SIGINT, note)
        try:
            outcome = engine.run(steps, every, motion, self.conducts)
            if self._pipelined:  # the last reading's exchange
                try:
                    self._beside.result()
                except BaseException as error:  # noqa: BLE001 - raised as the run's failure
                    if outcome != "failed":
                        outcome, self._failure = "failed", error
        finally:
            if handler is not None:
                signal.signal(signal.SIGINT, handler)
        if engine.interrupted:
            self.steps = engine.step - self._start_step
            raise KeyboardInterrupt
        self.steps = engine.step - self._start_step
        self.child_timings["callback"] += engine.callback_time
        self.child_timings["wait"] += engine.wait_time
        self.timings["dem"] += time.perf_counter() - started - engine.callback_time
        self.timings["exchange"] += engine.callback_time
        if outcome == "failed":
            failure, self._failure = self._failure, None
            raise failure

    def command(self, text: str) -> None:
        if "\n" in text:
            raise ValueError("command must be one line")
        try:
            self._engine.lmp.command(text)
        except Exception as error:  # noqa: BLE001 - LAMMPS' own message, as from the child
            raise LammpsChildError(f"LAMMPS: {error}") from None

    def ping(self) -> float:
        return 0.0

    @property
    def child_pid(self) -> int | None:
        return None

    def _snapshot(self) -> None:
        self._engine.snapshot()

    def _reload(self, restart: Path) -> None:
        self._engine.reload(str(restart))

    def _close_dem(self) -> None:
        beside, self._beside = getattr(self, "_beside", None), None
        if beside is not None:
            try:
                beside.close()
            except BaseException:  # noqa: BLE001 - its error was raised by the run already
                pass
        engine, self._engine = getattr(self, "_engine", None), None
        if engine is not None:
            engine.close()
