"""The coupled sheared bed on Lees-Edwards shear: LAMMPS (a child process) + parscale, Fig. 1.

Forgber et al. (2017), Sect. 2.3 (Fig. 1) and Sect. 4, on the homogeneous shear of the paper:
Debian's LIGGGHTS 3.8 has no Lees-Edwards boundary, so :class:`coupling.bed.CoupledBed` shears
between rough walls; here the DEM is LAMMPS' GRANULAR package in a fully periodic triclinic box
deformed by ``fix deform xy erate gamma remap v`` (:mod:`liggghts.lammps_bed`: Eqs. 1-6 with
the case's k_n and eta, Eqs. 16 and 41; contact conduction Eq. 10 through ``heat radius
lambda_p sqrt(2 pi)``). Regions A and C are the top and bottom thermal_layer_ratio d_p of the
periodic box, as lammps_bed defines them (so, through the periodic boundary, A touches C).

LAMMPS links MPICH and cannot share a process with LIGGGHTS (OpenMPI), so a child started with
the LAMMPS interpreter (``$LAMMPS_PYTHON``, :func:`liggghts.lammps_bed._interpreter`) owns
LAMMPS (:mod:`coupling.lees_edwards_child`) and this process owns parscale. One coupling step
(every n = coupling_interval DEM steps), as in :class:`~coupling.bed.CoupledBed`:

1. the child runs n DEM steps (one LAMMPS ``run`` per :meth:`~LeesEdwardsCoupledBed.advance`,
   LAMMPS calls the child back every n steps through ``fix external``);
2. :meth:`~LeesEdwardsCoupledBed.receive_from_dem`: from the shared buffer, by atom id, the
   accumulated temperature (LAMMPS' own Temp update is the contact-heat accumulator, Q = m c_p
   (T_acc - T_written) / (n dt), :func:`coupling.exchange.contact_heat_rate`) and y, which
   decides the thermal region (A, B, C, :func:`coupling.exchange.region_of`);
3. :meth:`~LeesEdwardsCoupledBed.fluid_exchange`: alpha and T_f from the
   :class:`~coupling.fluid_exchange.FluidExchange` (0 in A and C: the paper cools B only);
4. :meth:`~LeesEdwardsCoupledBed.particle_step`: parscale advances every radial profile (Eq. 8)
   with the surface flux alpha (T_f - T_s) + Q / (4 pi R^2) (Eq. 11 + contact heat);
5. :meth:`~LeesEdwardsCoupledBed.hold_regions`: A and C reset to T_top and T_bot, heat booked
   (the compiled loops of :mod:`coupling.kernels`, shared with the rough-wall bed);
6. :meth:`~LeesEdwardsCoupledBed.send_to_dem`: surface temperatures into the buffer; the child
   writes them into LAMMPS' temperature by id.

LAMMPS' ``fix add/heat`` (the lumped fluid cooling of lammps_bed) is off: the fluid exchange
lives in parscale. Energy, as for the rough-wall bed (asserted in tests/coupling):

    sum_i [H_i(t) - H_i(0)] = heat from A + heat from C + heat from the fluid   (round-off)

In the periodic box A touches C across the boundary: the heat from A and from C includes what
flows straight from A to C (measured at Pe = 1, Bi = 2: ~5x the heat A gives the rough-wall
bed), so here the heat from A is not the heat through B; use the fluxes of region B.

IPC: the per-atom arrays travel through a memory-mapped file in the run directory
(:class:`coupling.lees_edwards_child.ExchangeBuffer`), a one-line message each way per
coupling step through the child's stdin/stdout; ``timings["ipc"]`` is what that costs
(benchmarks/lees_edwards_ipc.py: ~100 us per coupling step at 660 particles on the shared
2-core machine, of which an empty round trip is 7-10 us; the rest is the child's copies and
the two processes waking up). A failure in the child raises :class:`LammpsChildError` here with
the child's message; the child ends when this process closes the bed or dies (end of stdin).

:func:`measure_lees_edwards` samples one point (fluxes Eqs. 9-15 as
:func:`coupling.measure.measure_point` does for the rough-wall bed) and :func:`stages.lees_edwards_vs_walls.compare_shear`
sets the two beds side by side (results/coupled_bed/lees_edwards_vs_walls.json and .md).
"""
from __future__ import annotations

import json
import math
import os
import select
import shutil
import subprocess
import sys
import time
import weakref
from pathlib import Path
from typing import Callable

import numpy as np

from coupling import exchange, kernels
from coupling.bed import RUN_CHUNK, CoupledSnapshot, CouplingOptions, ParticleSteps
from coupling.fluid_exchange import FluidExchange, ParticleView
from coupling.lees_edwards_child import ExchangeBuffer
from coupling.measure import measure_point
from liggghts.case import ShearedBedCase
from liggghts.deck import TYPE_BED, initial_packing
from liggghts.lammps_bed import _box, _interpreter
from parscale import ParticleHeatSolver, Particles
from pyutils import bed_fluxes as bf
from pyutils.io import write_atomic, write_json_atomic, write_text_atomic

#: how long the parent waits for one message of the child before it gives up [s]
REPLY_TIMEOUT = 900.0
#: the fluid model fields that need the particles' motion from the child every coupling step
_MOTION_FIELDS = {"positions", "velocities", "radii"}


class LammpsChildError(RuntimeError):
    """An error in the LAMMPS child, with its message (or, if it died, its log's last lines)."""


def _end_child(process: subprocess.Popen) -> None:
    """Finaliser: the child must not outlive a bed that was never closed."""
    if process.poll() is None:
        try:
            process.stdin.close()
            process.wait(timeout=5)
        except (OSError, subprocess.TimeoutExpired):
            process.kill()
            process.wait()


class LeesEdwardsCoupledBed(ParticleSteps):
    """The Lees-Edwards sheared bed of ``case`` with a radial temperature profile in every
    particle; the public API of :class:`coupling.bed.CoupledBed` (``options.driver``,
    ``processor_grid`` and ``sort_every`` do not apply and are ignored).

    >>> case = ShearedBedCase(length_ratio=4, width_ratio=4, peclet=1.0, biot=2.0)
    >>> with LeesEdwardsCoupledBed(case, "run") as bed:            # doctest: +SKIP
    ...     bed.advance(400)
    ...     print(bed.energy_ledger()["relative_residual"])
    """

    #: the box is periodic in y (coupling.measure unwraps displacements with its height)
    periodic_in_y = True

    def __init__(self, case: ShearedBedCase, directory: str | Path, *,
                 fluid: FluidExchange | None = None, options: CouplingOptions | None = None,
                 resume: dict | None = None):
        self._configure(case, fluid, options)
        #: parts of a checkpoint (coupling.checkpoint.load) to start from, or None
        self._resume = resume
        self._motion = bool(self._fluid_fields & _MOTION_FIELDS)
        self.directory = Path(directory)
        self.solver = None
        self.step_count = 0
        self.coupling_count = 0
        #: wall time [s]: DEM (the child's run less its callbacks), coupling (steps 2-6 here),
        #: ipc (the child's callbacks less the coupling: messages, buffer copies, waking up)
        self.timings = {"dem": 0.0, "coupling": 0.0, "ipc": 0.0}
        #: the child's side [s]: all time in its callbacks, of which waiting for this process
        self.child_timings = {"callback": 0.0, "wait": 0.0}
        self._process: subprocess.Popen | None = None
        self._buffer: ExchangeBuffer | None = None

    # ================================================================== lifecycle
    @property
    def interval(self) -> float:
        """Coupling interval n dt [s]."""
        return self.options.coupling_interval * self.case.time_step

    @property
    def child_pid(self) -> int | None:
        return None if self._process is None else self._process.pid

    def start(self) -> "LeesEdwardsCoupledBed":
        """Build the parscale batch from the case's packing, start the LAMMPS child on it."""
        case, options = self.case, self.options
        python, environment = _interpreter()
        if shutil.which(python) is None:
            raise LammpsChildError(f"the LAMMPS interpreter {python!r} ($LAMMPS_PYTHON) cannot "
                                   f"be started: no such executable")
        self.directory.mkdir(parents=True, exist_ok=True)
        resume = self._resume
        if resume is None:
            packing = initial_packing(case, boundary="periodic")  # no wall layers: periodic in y
            bed = packing.types == TYPE_BED
            count = int(bed.sum())
            start_temperature, heights = packing.temperatures[bed], packing.positions[bed, 1]
        else:
            count = int(resume["bed"]["surface_rows"].size)
            start_temperature, heights = np.full(count, case.fluid_temperature), None
        particles = Particles.create(count, radius=case.particle_radius,
                                     conductivity=case.thermal_conductivity,
                                     density=case.particle_density,
                                     heat_capacity=case.heat_capacity)
        self.solver = ParticleHeatSolver(particles, nodes=options.nodes, scheme=options.scheme,
                                         integrator=options.integrator,
                                         initial_temperature=start_temperature)
        # the child builds its atoms from the buffer (positions, velocities, temperatures) or
        # from the checkpoint's LAMMPS restart file
        self._buffer = ExchangeBuffer(self.directory / "exchange.buffer", count, create=True)
        restart = None
        if resume is None:
            self._buffer.position[:] = packing.positions[bed]
            self._buffer.velocity[:] = packing.velocities[bed]
            self._surface_rows = self.solver.surface_temperature  # T_written of step 2
        else:
            self.solver.restore(resume["solver"])
            self._surface_rows = np.array(resume["bed"]["surface_rows"], float)
            restart = write_atomic(self.directory / "resume.restart",
                                   lambda path: Path(path).write_bytes(resume["dem_restart"]))
        self._buffer.surface[:] = self._surface_rows
        self._start_child(python, environment, count, restart)
        if resume is None:
            self._prepare_exchange(heights)
        else:
            self._prepare_exchange(np.array(resume["bed"]["height_rows"], float))
            self._restore_accumulators(resume["bed"])
        return self

    # ================================================================== checkpoint
    def checkpoint_parts(self) -> dict:
        """What :mod:`coupling.checkpoint` stores of this bed, between advances: LAMMPS'
        restart file (``write_restart`` in the child) as bytes, parscale's state and the
        coupling's accumulators.

        The child then reopens LAMMPS from that file, as a resume does: ``write_restart``
        alone moves a continuing run off its path at round-off, which the chaotic DEM grows
        (measured on 4 x 15 x 4 d_p at gamma_dot 0.1: particles 3.3 d apart after 3,400 steps,
        checkpointed every 100 steps or never), so a run's trajectory would depend on when its
        checkpoints came; reloaded, a resumed run is the uninterrupted run, bit for bit
        (tests/coupling/test_checkpoint.py)."""
        restart = (self.directory / ".checkpoint.restart").resolve()
        self.command(f"write_restart {restart}")
        try:
            data = restart.read_bytes()
            self._send(f"reload {restart}")
            self._expect("ok")
        finally:
            restart.unlink(missing_ok=True)
        bed = {"surface_rows": self._surface_rows.copy(), "height_rows": self._height_rows.copy(),
               "hold_top": self.hold_heat["top"], "hold_bottom": self.hold_heat["bottom"],
               "contact_heat_total": self.contact_heat_total,
               "stored_start": self._stored_start, "fluid_start": self._fluid_start,
               "step_count": self.step_count, "coupling_count": self.coupling_count}
        return {"dem_restart": data, "solver": self.solver.checkpoint(), "bed": bed}

    def _restore_accumulators(self, bed: dict) -> None:
        self.hold_heat = {"top": float(bed["hold_top"]), "bottom": float(bed["hold_bottom"])}
        self.contact_heat_total = float(bed["contact_heat_total"])
        self._stored_start, self._fluid_start = float(bed["stored_start"]), \
            float(bed["fluid_start"])
        self.step_count, self.coupling_count = int(bed["step_count"]), int(bed["coupling_count"])
        # the child counts LAMMPS' steps from the restart's step number
        self._start_step -= self.step_count

    def _start_child(self, python: str, environment: dict, count: int,
                     restart: Path | None = None) -> None:
        case_file = write_text_atomic(self.directory / "case.json",
                                      json.dumps(self.case.to_dict()))
        environment.setdefault("OPENBLAS_NUM_THREADS", "1")
        self._log_path = self.directory / "lammps_child.log"
        command = [python, "-m", "coupling.lees_edwards_child", str(case_file.resolve()),
                   str(self._buffer.path.resolve()), str(self.options.coupling_interval)]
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

    def _prepare_exchange(self, heights: np.ndarray) -> None:
        """State of the exchange (steps 2-6) and its bookkeeping, after the child is up."""
        case, solver = self.case, self.solver
        count = solver.particles.count
        self._capacity_rows = self._buffer.mass * case.heat_capacity  # m c_p as LAMMPS has it
        self._stored_start = float(solver.stored_heat.sum())
        self._fluid_start = float(solver.fluid_heat.sum())
        self._contact_rows = np.zeros(count)
        self._height_rows = heights.copy()
        self._held_buffers = (np.empty(count, dtype=np.int64), np.empty(count, dtype=np.int64))
        self._held_rows = {"top": np.zeros(0, np.int64), "bottom": np.zeros(0, np.int64)}
        self._alpha_rows = np.zeros(count)
        # the compiled exchange loops of the rough-wall bed (coupling.kernels) serve here too:
        # the buffer is in row order (row = id - 1) and there are no wall layers
        self._row_order = np.arange(count, dtype=np.int64)
        self._no_atoms = np.zeros(0, dtype=np.int64)
        grid, particles = solver.grid, solver.particles
        self._unit_state = grid.from_temperature(np.ones((grid.nodes, 1)))[:, 0].copy()
        self._unit_content = float(grid.heat_weights @ self._unit_state)
        self._heat_per_content = (4.0 * math.pi * particles.density * particles.heat_capacity
                                  * particles.radius ** 3)  # stored heat per unit w . y
        self.hold_heat = {"top": 0.0, "bottom": 0.0}
        self.contact_heat_total = 0.0
        self._ids = np.arange(1, count + 1)
        y_low, y_high = _box(case)
        self._geometry = {"box_lengths": (case.box_length, case.bed_height, case.box_width),
                          "bed_limits": (y_low, y_high),
                          "region_b_bounds": case.region_b_bounds}

    def close(self) -> None:
        """Stop the child (quit, then kill after 10 s) and remove the shared buffer."""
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
            process.stdout.close()
            self._finalizer.detach()
        if self._buffer is not None:
            self._buffer.close()
            self._buffer.path.unlink(missing_ok=True)
            self._buffer = None

    # ================================================================== the child
    def _send(self, line: str) -> None:
        if self._process is None:
            raise RuntimeError("the bed is not started (call start() or use it in a with block)")
        try:
            self._process.stdin.write(line.encode() + b"\n")
        except OSError:
            raise self._died() from None

    def _died(self) -> LammpsChildError:
        code = self._process.wait(timeout=10)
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
        error raises LammpsChildError with LAMMPS' message, and the bed stays usable."""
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

    # ================================================================== the coupling loop
    def advance(self, steps: int) -> None:
        """``steps`` DEM steps (a multiple of the coupling interval n), coupling every n."""
        n = self._check_steps(steps)
        chunk = max(RUN_CHUNK - RUN_CHUNK % n, n)
        done = 0
        while done < steps:
            block = min(int(steps) - done, chunk)
            self._run(block)
            done += block

    def couple(self) -> None:
        """One coupling step: n DEM steps in LAMMPS, then steps 2-6 of Fig. 1."""
        self.advance(self.options.coupling_interval)

    def _run(self, steps: int) -> None:
        started, coupling_before = time.perf_counter(), self.timings["coupling"]
        self._send(f"advance {steps} {int(self._motion)}")
        while True:
            verb, words = self._receive()
            if verb == "exchange":
                self.step_count = int(words[0]) - self._start_step
                try:
                    self.exchange()
                except BaseException:
                    self._send("stop")
                    self._drain()
                    raise
                self._send("go")
            elif verb == "done":
                self.step_count = int(words[0]) - self._start_step
                callback = float(words[1])
                self.child_timings["callback"] += callback
                self.child_timings["wait"] += float(words[2])
                self.timings["dem"] += time.perf_counter() - started - callback
                self.timings["ipc"] += callback - (self.timings["coupling"] - coupling_before)
                return
            else:
                raise LammpsChildError(f"LAMMPS child: unexpected {verb!r} {words}")

    def _drain(self) -> None:
        """After a failure here: wait until the child has stopped its run."""
        while True:
            verb, words = self._receive()
            if verb == "stopped":
                self.step_count = int(words[0]) - self._start_step
                return
            if verb == "exchange":
                self._send("stop")

    def exchange(self) -> None:
        """Steps 2-6 of Fig. 1, after LAMMPS has advanced n steps (the child waits)."""
        started = time.perf_counter()
        self.receive_from_dem()
        alpha, fluid_temperature = self.fluid_exchange()
        self.particle_step(alpha, fluid_temperature)
        self.hold_regions()
        self.send_to_dem()
        self.coupling_count += 1
        self.timings["coupling"] += time.perf_counter() - started

    # ------------------------------------------------------------------ 2. DEM -> parscale
    def receive_from_dem(self) -> None:
        """Contact heat rate Q = m c_p (T_acc - T_written) / (n dt) (the accumulator,
        coupling.exchange.contact_heat_rate) and height y of every particle by id, and the rows
        in A and C; one compiled pass (coupling.kernels.receive)."""
        buffer = self._buffer
        low, high = self.case.region_b_bounds
        top, bottom = self._held_buffers
        tops, bottoms, _, _, total = kernels.receive(
            buffer.temperature, self._contact_rows, 0.0, buffer.position, self._row_order,
            self._surface_rows, self._capacity_rows, self.interval, low, high, self._no_atoms,
            self._no_atoms, 0.0, self.case.temperature_top, self.case.temperature_bottom,
            self._contact_rows, self._height_rows, top, bottom)
        self._held_rows = {"top": top[:tops], "bottom": bottom[:bottoms]}
        self.contact_heat_total += total * self.interval

    @property
    def region_rows(self) -> np.ndarray:
        """Thermal region of every particle at the last coupling step (+1 A, 0 B, -1 C)."""
        return exchange.region_of(self._height_rows, self.case.region_b_bounds)

    # ------------------------------------------------------------------ 3. fluid
    def particle_view(self) -> ParticleView:
        """The particles (rows = atom id - 1) as a fluid model sees them; positions,
        velocities and radii are those of the last coupling step when the model's ``fields``
        ask for them."""
        buffer, solver = self._buffer, self.solver
        getters = {"ids": lambda: self._ids,
                   "surface_temperature": lambda: self._surface_rows,
                   "mean_temperature": lambda: solver.mean_temperature,
                   "region": lambda: self.region_rows}
        if self._motion:
            getters.update(positions=lambda: buffer.position, velocities=lambda: buffer.velocity,
                           radii=lambda: buffer.radius)
        return ParticleView(getters, time=self.step_count * self.case.time_step,
                            interval=self.interval, geometry=self._geometry)

    # ------------------------------------------------------------------ 5. regions A, C
    def hold_regions(self) -> None:
        """Particles in A to T_top, in C to T_bot (whole profile); the heat it takes is booked
        as the heat from A and from C."""
        self._hold_particles()

    # ------------------------------------------------------------------ 6. parscale -> DEM
    def send_to_dem(self) -> None:
        """Surface temperatures (the last state row) into the buffer, kept as T_written for
        the next step 2; the child writes them into LAMMPS by id (coupling.kernels.send)."""
        kernels.send(self.solver.state, self._row_order, self._buffer.surface,
                     self._surface_rows, self._no_atoms, self._no_atoms,
                     self.case.temperature_top, self.case.temperature_bottom)

    # ================================================================== measurement
    def snapshot(self) -> CoupledSnapshot:
        """Every particle by atom id: LAMMPS' x (wrapped into [0, L_x)), v, radius, mass and
        parscale's surface, centre and mean temperatures and radial profiles."""
        self._send("snapshot")
        self._expect("ok")
        buffer, solver = self._buffer, self.solver
        positions = buffer.position.copy()
        positions[:, 0] = np.mod(positions[:, 0], self.case.box_length)
        profiles = solver.temperature
        return CoupledSnapshot(self.step_count, self.step_count * self.case.time_step,
                               self._ids.copy(), np.ones(self._ids.size, dtype=int), positions,
                               buffer.velocity.copy(), buffer.radius.copy(), buffer.mass.copy(),
                               solver.surface_temperature, solver.centre_temperature,
                               solver.mean_temperature, self._ids.copy(), profiles,
                               solver.node_radius.copy(), self.energy_ledger())


# ====================================================================== one measured point
def measure_lees_edwards(case: ShearedBedCase, directory: str | Path, *, settle_strain: float,
                         average_strain: float, samples_per_strain: float = 2.0,
                         options: CouplingOptions | None = None, fluid=None, bins: int = 13,
                         progress: Callable[[str], None] | None = None,
                         checkpoint_steps: int | None = None) -> dict:
    """Run and reduce one Lees-Edwards point: :func:`coupling.measure.measure_point` (the same
    sampling, reduction and keys as for the rough-wall bed: q^cond of Eq. 10 from the surface
    temperatures, q^conv of Eqs. 9, 12-14 from the mean temperatures, Q^trans of Eq. 11,
    normalised with q_s of Eq. 15, MSER start, batch-means errors) on a
    :class:`LeesEdwardsCoupledBed`, plus the mean velocity profile u_x(y) over the box and its
    slope over region B against gamma (homogeneous shear: 1), the CPU time of both processes
    and the IPC cost per coupling step."""

    result = measure_point(case, directory, settle_strain=settle_strain,
                           average_strain=average_strain, samples_per_strain=samples_per_strain,
                           options=options, fluid=fluid, bins=bins, progress=progress,
                           bed_type=LeesEdwardsCoupledBed,
                           velocity_edges=np.linspace(*_box(case), 16),
                           checkpoint_steps=checkpoint_steps)
    result["engine"] = "LAMMPS Lees-Edwards (fix deform xy erate remap v) + parscale"
    return result
