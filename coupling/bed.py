"""The coupled LIGGGHTS-parscale sheared bed: one coupling step is the sequence of Fig. 1.

Forgber et al. (2017), Sect. 2.3, Fig. 1 (LIGGGHTS is the master), on the bed of Sect. 4,
Fig. 7. :meth:`CoupledBed.couple` runs, in this order:

1. :meth:`~CoupledBed.dem_step`: LIGGGHTS advances n DEM steps (motion, Eqs. 1-6, and contact
   conduction, Eq. 10, from the surface temperatures held in Temp);
2. :meth:`~CoupledBed.receive_from_dem`: per particle, by atom id, the contact heat rate of the
   interval (:func:`coupling.exchange.contact_heat_rate`) and the thermal region (A, B, C);
3. :meth:`~CoupledBed.fluid_exchange`: alpha and T_f per particle from the
   :class:`~coupling.fluid_exchange.FluidExchange` (constant, a correlation, or a fluid model);
4. :meth:`~CoupledBed.particle_step`: parscale advances every radial profile (Eq. 8) over the
   interval with the surface flux alpha (T_f - T_s) + Q/(4 pi R^2) (Eq. 11 + contact heat);
5. :meth:`~CoupledBed.hold_regions`: particles in A and C are reset to T_top and T_bot, and the
   heat this needs is booked (the heat "from regions A and C");
6. :meth:`~CoupledBed.send_to_dem`: the surface temperatures go back into LIGGGHTS' Temp, so
   that the next contacts conduct between surfaces. Centre and mean temperatures stay in
   parscale for output (:meth:`~CoupledBed.snapshot`).

LIGGGHTS' own Temp update is used as the accumulator of the contact heat and is overwritten in
step 6, so it never counts twice (see :mod:`coupling.exchange`); heatSource stays 0 because
the fluid exchange lives in parscale. The rough-wall layers (types 2, 3) belong to A and C
and are held as LIGGGHTS particles without a radial model; their contact heat is part of the
holding heat.

Energy (asserted in tests/coupling with the real LIGGGHTS):

    sum_i [H_i(t) - H_i(0)] = heat from A + heat from C + heat from the fluid

with H_i parscale's stored heat; the residual is the sum of all contact heat, zero to
round-off because conduction only moves heat between particles.

MPI: every rank advances LIGGGHTS on its atoms; rank 0 holds the parscale batch; per coupling
step the ranks send (id, contact heat, y) to rank 0 and receive the surface temperatures of
all particles, which each writes into its own atoms by id.
"""
from __future__ import annotations

import ctypes
import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from coupling import exchange, kernels
from coupling.fluid_exchange import ConstantExchange, FluidExchange, ParticleView
from liggghts.case import ShearedBedCase
from liggghts.deck import (TYPE_BED, TYPE_WALL_BOTTOM, TYPE_WALL_TOP, Packing, deck_text,
                           render_deck)
from liggghts import callback as dem_callback
from liggghts.engine import Liggghts
from parscale import ParticleHeatSolver, Particles
from parscale.grid import SCHEMES
from parscale.integrators import one_step_integrators
from pyutils.io import write_atomic, write_text_atomic
from pyutils.validation import ValidationError, choice, integer, plain

#: see CouplingOptions.driver
DRIVERS = ("callback", "run")
#: callback driver: DEM steps per LIGGGHTS run at most, so that an error raised inside the
#: exchange stops the run after at most this many steps (and progress can be reported)
RUN_CHUNK = 20_000
CALLBACK_FIX = "coupling_exchange"


def checked_steps(steps, interval: int) -> int:
    """``steps`` after checking it is a non-negative multiple of the coupling interval
    ``interval`` (ValueError naming both otherwise): what every bed's ``advance`` takes."""
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0 \
            or steps % interval:
        raise ValueError(f"steps = {plain(steps)} must be a non-negative multiple of "
                         f"coupling_interval = {interval}")
    return int(steps)


def run_chunks(steps: int, interval: int):
    """The DEM runs ``steps`` is done in: at most RUN_CHUNK steps each, every one a multiple
    of the coupling interval."""
    chunk = max(RUN_CHUNK - RUN_CHUNK % interval, interval)
    done = 0
    while done < steps:
        block = min(steps - done, chunk)
        yield block
        done += block


@dataclasses.dataclass(frozen=True)
class CouplingOptions:
    """How the coupling runs (validated on construction; ValueError names the field).

    coupling_interval  n: DEM steps per coupling step, integer in [1, 10000]
    nodes              radial nodes of the 1-D model, integer in [3, 100] (ignored if lumped)
    scheme             parscale scheme: compact4 (default), fv, cds, lumped
    integrator         one-step parscale integrator: backward_euler (default), crank_nicolson,
                       exponential
    sort_every         LIGGGHTS atom re-sorting interval (atom_modify sort); 0 keeps the
                       default (every 1000 steps); integer in [0, 1e6]
    processor_grid     LIGGGHTS ``processors`` grid, three entries each '*' or an integer
                       >= 1, e.g. "* 1 1" (split along the flow direction x); "" = LIGGGHTS'
                       choice
    driver             who calls whom: ``callback`` (default) - one LIGGGHTS ``run`` per
                       :meth:`CoupledBed.advance`, LIGGGHTS calls the exchange every n steps
                       (``fix external pf/callback``, :mod:`liggghts.callback`); ``run`` -
                       Python drives ``run n`` per coupling step (no compiled shim needed;
                       costs a run set-up per coupling step)
    """

    coupling_interval: int = 1
    nodes: int = 10
    scheme: str = "compact4"
    integrator: str = "backward_euler"
    sort_every: int = 0
    processor_grid: str = ""
    driver: str = "callback"

    def __post_init__(self):
        for name, low, high in (("coupling_interval", 1, 10000), ("nodes", 3, 100),
                                ("sort_every", 0, 1_000_000)):
            integer(name, getattr(self, name), low, high)
        choice("scheme", self.scheme, SCHEMES)
        entries = str(self.processor_grid).split()
        if self.processor_grid and (len(entries) != 3 or not all(
                entry == "*" or (entry.isdigit() and int(entry) >= 1) for entry in entries)):
            raise ValueError(f"processor_grid = {self.processor_grid!r} must be three entries, "
                             f"each '*' or an integer >= 1 (e.g. '* 1 1')")
        choice("driver", self.driver, DRIVERS)
        # one-step integrators (parscale's registry): resetting held particles keeps their heat
        # balance exact (a multistep method such as BDF2 would carry the pre-reset state in its
        # history for one step)
        try:
            choice("integrator", self.integrator, one_step_integrators())
        except ValidationError as error:
            raise ValidationError("integrator", f"{error} (one-step methods keep the heat of "
                                                f"held particles exact)") from None


def restart_deck_text(case: ShearedBedCase, restart: str) -> str:
    """The deck of :func:`liggghts.deck.deck_text` with ``read_restart`` in place of
    ``read_data`` (atom style, map, boundary and units come from the restart file; fixes keep
    their IDs, so contact history, Temp and the walls' fix move take their stored state)."""
    lines = []
    for line in deck_text(case, "unused.data", heat=True).splitlines():
        if line.startswith(("atom_style", "atom_modify", "boundary", "units")):
            continue
        lines.append(f"read_restart {restart}" if line.startswith("read_data") else line)
    return "\n".join(lines) + "\n"


@dataclasses.dataclass
class CoupledSnapshot:
    """All particles at one time, rows sorted by atom id (rank 0). Walls (types 2, 3) have
    surface = centre = mean = their held temperature; ``profiles`` only for bed particles."""

    step: int
    time: float
    ids: np.ndarray
    types: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    radii: np.ndarray
    masses: np.ndarray
    surface_temperature: np.ndarray
    centre_temperature: np.ndarray
    mean_temperature: np.ndarray
    profile_ids: np.ndarray  # ids of the bed particles, order of the profile columns
    profiles: np.ndarray  # (nodes, bed particles) node temperatures [K]
    node_radius: np.ndarray  # r/R of the profile nodes
    ledger: dict


class _LocalMap:
    """This rank's atoms in LIGGGHTS' current local order, mapped to solver rows by id.

    ``bed``/``rows``: local indices of the bed atoms and their solver rows; when this rank
    holds every bed atom (serial runs), ``local_of_row[r]`` is the local index of solver row r,
    so that one gather reads a per-atom array in solver order and one scatter writes it."""

    def __init__(self, ids: np.ndarray, table: np.ndarray, types_by_id: np.ndarray,
                 bed_count: int, heat_capacity_by_id: np.ndarray):
        self.ids = ids.copy()
        self.heat_capacity = heat_capacity_by_id[ids]  # m c_p [J/K] in local order
        rows = exchange.rows_for_ids(table, ids, require=False)
        kinds = types_by_id[ids]
        self.bed = np.flatnonzero(rows >= 0)
        self.rows = rows[self.bed]
        self.wall_top = np.flatnonzero(kinds == TYPE_WALL_TOP)
        self.wall_bottom = np.flatnonzero(kinds == TYPE_WALL_BOTTOM)
        self.local_of_row = None
        if self.bed.size == bed_count:
            self.local_of_row = np.empty(bed_count, dtype=np.int64)
            self.local_of_row[self.rows] = self.bed


class _Views:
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


class ParticleSteps:
    """Steps 3-5 of Fig. 1 and the energy ledger of the rough-wall bed (the Lees-Edwards bed
    has them in coupling.loop and coupling.states): they see only the parscale rows. Needs
    ``fluid``, ``solver``, ``interval``, ``case``, ``hold_heat``, ``contact_heat_total``, the
    row arrays ``_alpha_rows``, ``_contact_rows``, ``_held_rows`` {"top", "bottom"},
    ``_unit_state``, ``_unit_content``, ``_heat_per_content``, ``_stored_start``,
    ``_fluid_start``, ``_exchanged``, ``particle_view()`` and start()/close() (a context
    manager: ``with Bed(...) as bed`` starts and closes it)."""

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def _configure(self, case, fluid, options) -> None:
        """Validate and keep the case, the fluid model and the options (ValueError names
        the argument)."""
        self._alpha_one = np.zeros(1)
        if not isinstance(case, ShearedBedCase):
            raise ValueError(f"case must be a liggghts.case.ShearedBedCase, got {type(case)}")
        case.require_printed_contact_law("the rough-wall bed's LIGGGHTS")
        self.case = case
        self.options = options if options is not None else CouplingOptions()
        if not isinstance(self.options, CouplingOptions):
            raise ValueError("options must be a coupling.bed.CouplingOptions")
        self.fluid = fluid if fluid is not None else ConstantExchange.from_case(case)
        if not callable(getattr(self.fluid, "heat_transfer", None)):
            raise ValueError("fluid must provide heat_transfer(particles) -> (alpha, T_f) "
                             "(see coupling.fluid_exchange.FluidExchange)")
        self._exchanged = getattr(self.fluid, "exchanged", None)
        self._fluid_fields = set(getattr(self.fluid, "fields", ParticleView.FIELDS))

    # ------------------------------------------------------------------ 3. fluid
    def fluid_exchange(self):
        """alpha and T_f per particle (Eq. 11) from the fluid model; alpha = 0 for the held
        particles of A and C (the paper cools region B only)."""
        self._view = self.particle_view()
        alpha, fluid_temperature = self.fluid.heat_transfer(self._view)
        for name, value in (("heat_transfer_coefficient", alpha),
                            ("fluid_temperature", fluid_temperature)):
            if type(value) is not float and np.ndim(value) \
                    and np.shape(value) != self._alpha_rows.shape:
                raise ValueError(f"the fluid model returned {name} of shape {np.shape(value)}; "
                                 f"expected a scalar or {self._alpha_rows.size} values (one "
                                 f"per coupled particle)")
        if type(alpha) is float:  # a constant model: no array built per step
            self._alpha_one[0] = alpha
            alpha = self._alpha_one
        top, bottom = self._held_rows["top"], self._held_rows["bottom"]
        kernels.alpha_rows(np.atleast_1d(np.asarray(alpha, dtype=float)), top, top.size, bottom,
                           bottom.size, self._alpha_rows)
        return self._alpha_rows, fluid_temperature

    # ------------------------------------------------------------------ 4. parscale
    def particle_step(self, alpha, fluid_temperature) -> None:
        """Every radial profile over n dt: surface flux alpha (T_f - T_s) + Q / (4 pi R^2)."""
        before = self.solver.fluid_heat.copy() if self._exchanged is not None else None
        self.solver.step(self.interval, heat_transfer_coefficient=alpha,
                         fluid_temperature=fluid_temperature, heat_rate=self._contact_rows)
        if self._exchanged is not None:  # two-way: the fluid receives what the particles gave
            self._exchanged(self._view, before - self.solver.fluid_heat, self.interval)

    # ------------------------------------------------------------------ 5. regions A, C
    def _hold_particles(self) -> None:
        """Reset the rows of A to T_top and of C to T_bot (whole profile) and book the heat:
        stored heat at the held temperature minus stored heat before (kernels.hold)."""
        state, weights = self.solver.state, self.solver.grid.heat_weights
        for side, held in (("top", self.case.temperature_top),
                           ("bottom", self.case.temperature_bottom)):
            rows = self._held_rows[side]
            if rows.size:
                self.hold_heat[side] += kernels.hold(state, rows, rows.size, held, weights,
                                                     self._unit_state, self._unit_content,
                                                     self._heat_per_content)

    def energy_ledger(self) -> dict:
        """Heat since start [J] (rank 0; None elsewhere): stored change, from A (top), from C
        (bottom), from the fluid, the sum of all contact heat, and the residual
        stored - (top + bottom + fluid), which is round-off."""
        if getattr(self, "rank", 0) != 0:
            return None
        stored = float(self.solver.stored_heat.sum()) - self._stored_start
        fluid = float(self.solver.fluid_heat.sum()) - self._fluid_start
        top, bottom = self.hold_heat["top"], self.hold_heat["bottom"]
        scale = abs(top) + abs(bottom) + abs(fluid)
        residual = exchange.energy_residual(stored, top, bottom, fluid)
        return {"stored_change": stored, "from_top": top, "from_bottom": bottom,
                "from_fluid": fluid, "contact_sum": self.contact_heat_total,
                "residual": residual,
                "relative_residual": residual / scale if scale > 0 else 0.0}


class CoupledBed(ParticleSteps):
    """The sheared bed of ``case`` with a radial temperature profile in every bed particle.

    >>> import tempfile
    >>> folder = tempfile.TemporaryDirectory()
    >>> bed = CoupledBed(ShearedBedCase(length_ratio=4, width_ratio=4), folder.name)
    >>> with bed:
    ...     bed.advance(400)             # 400 DEM steps, coupled every options.coupling_interval
    ...     ledger = bed.energy_ledger()
    >>> abs(ledger["relative_residual"]) < 1e-10   # stored heat = from A + from C + from fluid
    True
    >>> folder.cleanup()
    """

    def __init__(self, case: ShearedBedCase, directory: str | Path, *,
                 fluid: FluidExchange | None = None, options: CouplingOptions | None = None,
                 comm=None, log: bool = False, resume: dict | None = None):
        self._configure(case, fluid, options)
        if resume is not None and comm is not None:
            raise ValueError("resume: a checkpoint resumes a serial bed only (comm=None)")
        #: parts of a checkpoint (coupling.checkpoint.load) to start from, or None
        self._resume = resume
        self.directory = Path(directory)
        self.comm = comm
        self.log = log
        self.engine: Liggghts | None = None
        self.solver: ParticleHeatSolver | None = None
        self.step_count = 0
        self.coupling_count = 0
        self.timings = {"dem": 0.0, "coupling": 0.0}

    # ================================================================== lifecycle
    @property
    def rank(self) -> int:
        return 0 if self.comm is None else self.comm.Get_rank()

    @property
    def interval(self) -> float:
        """Coupling interval n dt [s]."""
        return self.options.coupling_interval * self.case.time_step

    def start(self) -> "CoupledBed":
        """Write and pre-flight the decks, open LIGGGHTS, build the parscale batch."""
        case, options, resume = self.case, self.options, self._resume
        if self.rank == 0 and resume is not None:  # LIGGGHTS from the checkpoint's restart
            restart = write_atomic(self.directory / "resume.restart",
                                   lambda path: Path(path).write_bytes(resume["dem_restart"]))
            deck = write_text_atomic(self.directory / "in.sheared_bed_resume",
                                     restart_deck_text(case, restart.name))
            types = np.asarray(resume["bed"]["types"], dtype=int)
            packing = Packing(np.zeros((types.size, 3)), np.zeros((types.size, 3)), types,
                              np.full(types.size, case.fluid_temperature))
        elif self.rank == 0:
            deck, packing = render_deck(case, self.directory, heat=True)
        if self.rank == 0:
            lines = ["# coupled LIGGGHTS-parscale bed (coupling.bed): the generated deck, then",
                     "# the coupling's own settings"]
            if options.processor_grid:
                lines.append(f"processors {options.processor_grid}")
            lines.append(f"include {deck.name}")
            if options.sort_every:
                lines.append(f"atom_modify sort {options.sort_every} "
                             f"{plain(case.particle_diameter)}")
            wrapper = write_text_atomic(self.directory / "in.coupled_bed", "\n".join(lines) + "\n")
            start = (wrapper, packing.types.copy(), packing.temperatures.copy())
        else:
            start = None
        if self.comm is not None:
            start = self.comm.bcast(start, root=0)
        wrapper, types, temperatures = start
        self.engine = Liggghts(self.comm, log=(self.directory / "log.liggghts") if self.log
                               else None)
        self.engine.open_deck(wrapper)
        self._callback = None
        if options.driver == "callback":
            try:
                dem_callback.shim()  # before the fix: without its callback a run would exit()
            except dem_callback.CallbackUnavailable as missing:
                self.close()
                raise RuntimeError(f"{missing}; or choose CouplingOptions(driver='run')") \
                    from None
            n = options.coupling_interval
            # on an empty group the fix adds no force, so its force array needs no clearing
            self.engine.command(f"group {CALLBACK_FIX} subtract all all")
            self.engine.command(f"fix {CALLBACK_FIX} {CALLBACK_FIX} external pf/callback {n} {n}")
            self._callback = dem_callback.ExternalCallback(self.engine, CALLBACK_FIX,
                                                           self._on_dem_callback,
                                                           clear_force=False, pass_ids=False)
        #: the callback driver ignores calls at or before this DEM step (a run's set-up
        #: calls the fix as well)
        self._last_coupled_step = self._start_step = self.engine.timestep_number
        self.coupling_enabled = True
        self.engine.run(0, setup=True)
        ids_all = np.arange(1, types.size + 1)
        self._types_by_id = np.concatenate([[0], types])
        self._held_temperature_by_id = np.zeros(types.size + 1)
        self._held_temperature_by_id[1:][types == TYPE_WALL_TOP] = case.temperature_top
        self._held_temperature_by_id[1:][types == TYPE_WALL_BOTTOM] = case.temperature_bottom
        self._bed_ids = ids_all[types == TYPE_BED]
        self._table = exchange.row_lookup(self._bed_ids, types.size)
        count = self._bed_ids.size
        # m c_p of every atom as LIGGGHTS integrates it (its own masses)
        masses = self._gather_by_id(self.engine.atom("rmass"), types.size)
        if self.rank == 0:
            self._heat_capacity_by_id = np.concatenate([[0.0], masses * case.heat_capacity])
        self._heat_capacity_by_id = self._bcast(self._heat_capacity_by_id if self.rank == 0
                                                else None)
        wall_capacity = self._heat_capacity_by_id[1:][types != TYPE_BED]
        if wall_capacity.size and np.ptp(wall_capacity) > 1e-14 * np.max(wall_capacity):
            raise ValueError("the wall layers must be equal spheres (one mass)")
        self._wall_capacity = float(wall_capacity[0]) if wall_capacity.size else 0.0
        bed_capacity = self._heat_capacity_by_id[self._bed_ids]
        uniform = np.ptp(bed_capacity) <= 1e-14 * np.max(bed_capacity)
        self._heat_capacity_rows = float(bed_capacity[0]) if uniform else bed_capacity
        if self.rank == 0:
            particles = Particles.create(count, radius=case.particle_radius,
                                         conductivity=case.thermal_conductivity,
                                         density=case.particle_density,
                                         heat_capacity=case.heat_capacity)
            self.solver = ParticleHeatSolver(particles, nodes=options.nodes,
                                             scheme=options.scheme,
                                             integrator=options.integrator,
                                             initial_temperature=temperatures[self._bed_ids - 1])
            grid = self.solver.grid
            self._unit_state = grid.from_temperature(np.ones((grid.nodes, 1)))[:, 0]
            self._unit_content = float(grid.heat_weights @ self._unit_state)
            heat_per_content = (4.0 * math.pi * particles.density * particles.heat_capacity
                                * particles.radius ** 3)
            uniform = np.ptp(heat_per_content) <= 1e-14 * np.max(heat_per_content)
            #: H per unit heat content (kernels.hold): one value, or one per row
            self._heat_per_content = heat_per_content[:1].copy() if uniform else heat_per_content
            self._stored_start = float(self.solver.stored_heat.sum())
            self._fluid_start = 0.0
            self._contact_rows = np.zeros(count)
            self._height_rows = np.zeros(count)
            self._held_rows = {"top": np.zeros(0, np.int64), "bottom": np.zeros(0, np.int64)}
            self._held_buffers = (np.empty(count, np.int64), np.empty(count, np.int64))
            self._capacity_rows = np.broadcast_to(self._heat_capacity_rows, (count,)).copy()
            self._alpha_rows = np.zeros(count)
            self._fluid_temperature = None
            self.hold_heat = {"top": 0.0, "bottom": 0.0}
            self.contact_heat_total = 0.0
            self._surface_rows = self.solver.surface_temperature
        else:
            self._surface_rows = None
        self._surface_rows = self._bcast(self._surface_rows)
        self._map: _LocalMap | None = None
        self._views = _Views(self.engine)
        #: dt while LIGGGHTS has computed this step's heatFlux but not yet added it to Temp
        #: (callback driver, at post_force); 0 after a whole run (run driver)
        self._pending_flux_step = 0.0
        self._nlocal: int | None = None  # LIGGGHTS' nlocal while inside its callback
        self._serial_getters: dict | None = None
        self._map_current = False
        self._view = None
        self.map_rebuilds = 0
        self._geometry = {"box_lengths": (case.box_length, case.box_height, case.box_width),
                          "bed_limits": (case.bottom_wall_centre + case.particle_radius,
                                         case.top_wall_centre - case.particle_radius),
                          "region_b_bounds": case.region_b_bounds}
        if resume is not None:
            self._restore(resume)
        self.engine.fix_vector("heatSource")[:] = 0.0
        self.send_to_dem()
        return self

    # ================================================================== checkpoint
    def checkpoint_parts(self) -> dict:
        """What :mod:`coupling.checkpoint` stores of this bed, between advances (serial):
        LIGGGHTS' ``write_restart`` file as bytes (atoms, velocities, contact history, the
        walls' fix move state), parscale's state and the coupling's accumulators."""
        if self.comm is not None:
            raise RuntimeError("checkpoint_parts: a serial bed only (comm=None)")
        restart = (self.directory / ".checkpoint.restart").resolve()
        self.engine.command(f"write_restart {restart}")
        try:
            data = restart.read_bytes()
        finally:
            restart.unlink(missing_ok=True)
        # a resumed LIGGGHTS starts with a run set-up (neighbour lists and forces rebuilt,
        # which moves the contact history on); the same set-up here keeps the two runs equal
        # (measured: without it, 0.4 % apart in q_conv one sample after the resume)
        self.engine.run(0, setup=True)
        bed = {"types": self._types_by_id[1:].copy(), "surface_rows": self._surface_rows.copy(),
               "height_rows": self._height_rows.copy(), "hold_top": self.hold_heat["top"],
               "hold_bottom": self.hold_heat["bottom"],
               "contact_heat_total": self.contact_heat_total,
               "stored_start": self._stored_start, "fluid_start": self._fluid_start,
               "step_count": self.step_count, "coupling_count": self.coupling_count}
        return {"dem_restart": data, "solver": self.solver.checkpoint(), "bed": bed}

    def _restore(self, resume: dict) -> None:
        bed = resume["bed"]
        self.solver.restore(resume["solver"])
        self._surface_rows = np.array(bed["surface_rows"], float)
        self._height_rows = np.array(bed["height_rows"], float)
        self.hold_heat = {"top": float(bed["hold_top"]), "bottom": float(bed["hold_bottom"])}
        self.contact_heat_total = float(bed["contact_heat_total"])
        self._stored_start, self._fluid_start = float(bed["stored_start"]), \
            float(bed["fluid_start"])
        self.step_count, self.coupling_count = int(bed["step_count"]), int(bed["coupling_count"])
        self._start_step -= self.step_count  # LIGGGHTS counts on from the restart's step

    def close(self) -> None:
        if self.engine is not None:
            self.engine.close()
            self.engine = None

    # ================================================================== the coupling loop
    def advance(self, steps: int) -> None:
        """``steps`` DEM steps (a multiple of the coupling interval n), coupling every n."""
        n = self.options.coupling_interval
        steps = checked_steps(steps, n)
        if self._callback is None:
            for _ in range(steps // n):
                self.couple()
            return
        # callback driver: LIGGGHTS runs, and calls _on_dem_callback (steps 2-6) every n
        for block in run_chunks(steps, n):
            started, coupling_before = time.perf_counter(), self.timings["coupling"]
            self.dem_step(block)
            self._callback.raise_pending()
            self.timings["dem"] += time.perf_counter() - started \
                - (self.timings["coupling"] - coupling_before)

    def couple(self) -> None:
        """One coupling step: the sequence of the paper's Fig. 1."""
        if self._callback is not None:
            self.advance(self.options.coupling_interval)  # LIGGGHTS calls exchange()
            return
        started = time.perf_counter()
        self.dem_step()
        dem_done = time.perf_counter()
        self.exchange()
        self.timings["dem"] += dem_done - started
        self.timings["coupling"] += time.perf_counter() - dem_done

    def exchange(self) -> None:
        """Steps 2-6 of Fig. 1, after the DEM has advanced n steps."""
        self.receive_from_dem()
        if self.rank == 0:
            alpha, fluid_temperature = self.fluid_exchange()
            self.particle_step(alpha, fluid_temperature)
            self.hold_regions()
        self.send_to_dem()
        self.coupling_count += 1

    def _on_dem_callback(self, step: int, nlocal: int, ids: np.ndarray) -> None:
        """Called by LIGGGHTS (callback driver) at post_force of every n-th step."""
        if step <= self._last_coupled_step:
            return
        self._last_coupled_step = step
        if not self.coupling_enabled:  # benchmarks: the DEM alone
            return
        started = time.perf_counter()
        self.step_count = step - self._start_step
        self._pending_flux_step = self.case.time_step
        self._nlocal = nlocal
        self._views.trust((self._callback.atom_capacity(), nlocal))
        try:
            self.exchange()
        finally:
            self._pending_flux_step = 0.0
            self._nlocal = None
            self._map_current = False
            self._views.trust(None)
        self.timings["coupling"] += time.perf_counter() - started

    def _complete_heat_step(self, local: "_LocalMap") -> None:
        """Callback driver: the call comes at post_force, after contact conduction filled
        heatFlux but before LIGGGHTS' final_integrate adds it to Temp. Do that update here
        (Temp += heatFlux dt / (m c_p), as LIGGGHTS would) and clear heatFlux, so that Temp
        holds the interval's accumulated contact heat exactly as after ``run n`` and the
        surface temperature written in step 6 is not changed by final_integrate. (The
        serial fast path, kernels.receive, folds the same update into its one pass.)"""
        flux = self._views.get("fix", "heatFlux", self._nlocal)
        temperature = self._views.get("fix", "Temp", self._nlocal)
        temperature += flux * self.case.time_step / local.heat_capacity
        flux[:] = 0.0

    # ------------------------------------------------------------------ 1. DEM
    def dem_step(self, steps: int | None = None) -> None:
        """LIGGGHTS advances n steps (or ``steps``): motion and contact conduction from the
        surface temperatures in Temp (which it also integrates: the contact-heat
        accumulator). With the callback driver LIGGGHTS itself calls steps 2-6 every n."""
        steps = self.options.coupling_interval if steps is None else steps
        self.engine.run(steps)
        if self._callback is None:
            self.step_count += steps

    # ------------------------------------------------------------------ 2. DEM -> parscale
    def _local_map(self) -> _LocalMap:
        """The id -> row map of this rank's atoms, rebuilt whenever LIGGGHTS re-sorted or
        migrated them (the local ids differ from the last coupling step's)."""
        if self._map_current:  # checked already in this callback: LIGGGHTS has not moved
            return self._map
        ids = self._views.get("atom", "id", self._nlocal)
        self._map_current = self._nlocal is not None  # valid until the callback returns
        if self._map is None or self._map.ids.shape != ids.shape \
                or not kernels.same(self._map.ids, ids):
            self._map = _LocalMap(ids, self._table, self._types_by_id, self._bed_ids.size,
                                  self._heat_capacity_by_id)
            self.map_rebuilds += 1
        return self._map

    def _serial(self, local: "_LocalMap | None") -> bool:
        """The compiled serial path (coupling.kernels) applies: one rank holds every atom."""
        return self.comm is None and local is not None and local.local_of_row is not None

    def receive_from_dem(self) -> None:
        """Contact heat rate Q and height y of every bed particle, by atom id (solver rows),
        and the holding heat of the wall layers (their contact heat, booked to A and C)."""
        local = self._local_map()
        if self._serial(local):
            self._receive_serial(local)
            return
        if self._pending_flux_step:
            self._complete_heat_step(local)
        temperature = self._views.get("fix", "Temp", self._nlocal)
        positions = self._views.get("atom", "x", self._nlocal)
        interval = self.interval
        # held walls: m c_p (T_held - Temp) is the heat that keeps them at T_held
        wall_top = -self._wall_capacity * (float(temperature[local.wall_top].sum())
                                           - local.wall_top.size * self.case.temperature_top)
        wall_bottom = -self._wall_capacity * (float(temperature[local.wall_bottom].sum())
                                              - local.wall_bottom.size
                                              * self.case.temperature_bottom)
        ids = local.ids[local.bed]
        contact = exchange.contact_heat_rate(temperature[local.bed],
                                             self._surface_rows[local.rows],
                                             self._heat_capacity_by_id[ids], interval)
        motion = {name: np.array(self.engine.atom(atom)[local.bed])
                  for name, atom in (("positions", "x"), ("velocities", "v"),
                                     ("radii", "radius")) if name in self._fluid_fields}
        part = (local.rows, contact, positions[local.bed, 1], motion)
        parts = [part] if self.comm is None else self.comm.gather(part, root=0)
        if self.comm is not None:
            wall_top = self.comm.reduce(wall_top, root=0)
            wall_bottom = self.comm.reduce(wall_bottom, root=0)
        if self.rank == 0:
            self._contact_rows = np.empty(self._bed_ids.size)
            self._height_rows = np.empty(self._bed_ids.size)
            self._gathered = {}
            for rows, part_contact, part_height, part_motion in parts:
                self._contact_rows[rows] = part_contact
                self._height_rows[rows] = part_height
                for name, values in part_motion.items():
                    if name not in self._gathered:
                        self._gathered[name] = np.empty((self._bed_ids.size,)
                                                        + values.shape[1:])
                    self._gathered[name][rows] = values
            low, high = self.case.region_b_bounds
            self._held_rows = {"top": np.flatnonzero(self._height_rows >= high),
                               "bottom": np.flatnonzero(self._height_rows <= low)}
            self._book_receive(wall_top, wall_bottom, float(self._contact_rows.sum()))

    def _receive_serial(self, local: "_LocalMap") -> None:
        """receive_from_dem when this one rank holds every atom: one compiled pass
        (coupling.kernels.receive, the same arithmetic as the MPI path)."""
        low, high = self.case.region_b_bounds
        top, bottom = self._held_buffers
        views, count = self._views, self._nlocal
        tops, bottoms, wall_top, wall_bottom, total = kernels.receive(
            views.get("fix", "Temp", count), views.get("fix", "heatFlux", count),
            self._pending_flux_step, views.get("atom", "x", count), local.local_of_row,
            self._surface_rows, self._capacity_rows, self.interval, low, high, local.wall_top,
            local.wall_bottom, self._wall_capacity, self.case.temperature_top,
            self.case.temperature_bottom, self._contact_rows, self._height_rows, top, bottom)
        self._held_rows = {"top": top[:tops], "bottom": bottom[:bottoms]}
        self._book_receive(wall_top, wall_bottom, total)

    def _book_receive(self, wall_top: float, wall_bottom: float, contact_sum: float) -> None:
        self.hold_heat["top"] += wall_top
        self.hold_heat["bottom"] += wall_bottom
        self.contact_heat_total += contact_sum * self.interval - wall_top - wall_bottom

    @property
    def region_rows(self) -> np.ndarray:
        """Thermal region of every solver row at the last coupling step (+1 A, 0 B, -1 C)."""
        return exchange.region_of(self._height_rows, self.case.region_b_bounds)

    # ------------------------------------------------------------------ 3. fluid
    def particle_view(self) -> ParticleView:
        """The coupled particles (solver rows) as a fluid model sees them (rank 0; under MPI
        positions, velocities and radii are those gathered for the model's ``fields``)."""
        getters = self._serial_getters if self.comm is None else None
        if getters is None:
            getters = self._view_getters()
            if self.comm is None:  # the getters read the live state: built once
                self._serial_getters = getters
        return ParticleView(getters, time=self.step_count * self.case.time_step,
                            interval=self.interval, geometry=self._geometry,
                            checked=getters is self._serial_getters and self.coupling_count > 0)

    def _view_getters(self) -> dict:
        solver = self.solver

        def by_row(name, columns=None):
            local = self._map
            values = self._views.get("atom", name, self._nlocal)
            shape = (self._bed_ids.size,) if columns is None else (self._bed_ids.size, columns)
            out = np.empty(shape)
            out[local.rows] = values[local.bed]
            return out

        getters = {"ids": lambda: self._bed_ids,
                   "surface_temperature": lambda: self._surface_rows,
                   "mean_temperature": lambda: solver.mean_temperature,
                   "region": lambda: self.region_rows}
        if self.comm is None:
            getters.update(positions=lambda: by_row("x", 3), velocities=lambda: by_row("v", 3),
                           radii=lambda: by_row("radius"))
        else:
            for name, values in getattr(self, "_gathered", {}).items():
                getters[name] = (lambda v: (lambda: v))(values)
        return getters

    # ------------------------------------------------------------------ 5. regions A, C
    def hold_regions(self) -> None:
        """Reset the particles of A to T_top and of C to T_bot (whole profile); book the heat
        this takes: stored heat at the held temperature minus stored heat before."""
        self._hold_particles()
        if not self._serial(self._map):
            self._surface_rows = self.solver.surface_temperature  # (serial: send writes it)

    # ------------------------------------------------------------------ 6. parscale -> DEM
    def send_to_dem(self) -> None:
        """Surface temperatures into LIGGGHTS' Temp by atom id (walls: their held value)."""
        if self.comm is not None:
            self._surface_rows = self.comm.bcast(self._surface_rows if self.rank == 0 else None,
                                                 root=0)
        local = self._local_map()
        temperature = self._views.get("fix", "Temp", self._nlocal)
        if self._serial(local):
            kernels.send(self.solver.state, local.local_of_row, temperature, self._surface_rows,
                         local.wall_top, local.wall_bottom, self.case.temperature_top,
                         self.case.temperature_bottom)
            return
        if local.local_of_row is not None:
            temperature[local.local_of_row] = self._surface_rows
        else:
            temperature[local.bed] = self._surface_rows[local.rows]
        temperature[local.wall_top] = self.case.temperature_top
        temperature[local.wall_bottom] = self.case.temperature_bottom

    # ================================================================== measurement
    def _bcast(self, value):
        return value if self.comm is None else self.comm.bcast(value, root=0)

    def _gather_by_id(self, values: np.ndarray, count: int):
        """Per-atom values (local order) as an array by id - 1 on rank 0 (None elsewhere)."""
        gathered = self.engine.gather(np.asarray(values).copy())
        if gathered is None:
            return None
        if len(gathered) != count:
            raise RuntimeError(f"expected {count} atoms, LIGGGHTS has {len(gathered)}")
        return gathered

    def snapshot(self) -> CoupledSnapshot | None:
        """Everything by atom id on rank 0 (None elsewhere); call on all ranks."""
        engine = self.engine
        count = self._types_by_id.size - 1
        fields = {name: self._gather_by_id(engine.atom(name), count)
                  for name in ("x", "v", "radius", "rmass")}
        if self.rank != 0:
            return None
        ids = np.arange(1, count + 1)
        types = self._types_by_id[1:].copy()
        solver = self.solver
        surface = self._held_temperature_by_id[1:].copy()
        centre, mean = surface.copy(), surface.copy()
        rows = self._bed_ids - 1
        surface[rows] = solver.surface_temperature
        profiles = solver.temperature  # nodes x particles, r = 0 first
        centre[rows] = profiles[0]  # r = 0 node (parscale 0.1 centre_temperature: compact4 bug)
        mean[rows] = solver.mean_temperature
        return CoupledSnapshot(self.step_count, self.step_count * self.case.time_step, ids, types,
                               fields["x"], fields["v"], fields["radius"], fields["rmass"],
                               surface, centre, mean, self._bed_ids.copy(), profiles,
                               solver.node_radius.copy(), self.energy_ledger())
