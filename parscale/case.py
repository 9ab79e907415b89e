"""The native case file of ``python -m parscale run``: one schema (TOML or JSON), validated in
one place (:class:`Case`), plus :func:`simulate`, which runs a validated case.

Schema (TOML; the JSON form has the same keys and nesting)::

    title = "optional free text"
    initial_temperature = 800.0      # K: scalar, one per particle, or nodes x particles
    end_time = 10.0                  # s, > 0
    output_times = [2, 5, 8, 10]     # s, increasing, each in (0, end_time]

    [particles]
    count = 1                        # integer >= 1
    radius = 5e-3                    # m, > 0          (each property: scalar or `count` values)
    conductivity = 1.0               # W/m/K, > 0
    density = 1000.0                 # kg/m^3, > 0
    heat_capacity = 300.0            # J/kg/K, > 0

    [grid]
    nodes = 25                       # radial nodes r = 0 ... R, integer >= 3
    scheme = "compact4"              # optional; one of parscale.SCHEMES

    [integrator]
    name = "bdf2"                    # optional; one of parscale.INTEGRATORS
    time_step = 0.005                # s, > 0

    [surface]
    boundary = "convective"          # optional: "convective" (default) or "neumann"
    heat_transfer_coefficient = 100  # W/m^2/K, >= 0   (convective: required; neumann: not allowed)
    fluid_temperature = 300          # K, > 0          (convective: required; neumann: not allowed)
    heat_rate = 0.0                  # W into the particle (convective: optional, default 0;
                                     #                      neumann: required)

Boundary types. ``convective`` is the solver's Robin condition q = alpha (T_f - T_s) + Q/(4 pi
R^2). ``neumann`` is a fixed heat rate Q through the surface, i.e. alpha = 0. A ``dirichlet``
surface (fixed temperature) is rejected: the solver has no exact fixed-temperature surface, and a
large alpha only approximates it (the surface stays off T_f by about 1/Bi_R of the driving
temperature difference, Bi_R = alpha R / lambda_p); write that approximation as an explicit
``convective`` case if it is what you want.

Every bad input raises :class:`~parscale.errors.InputError` naming the field as a dotted path
(``particles.radius``) and the allowed values, before anything is solved or written.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import threading
import time as _time
import tomllib
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from parscale.errors import InputError
from parscale.grid import DEFAULT_SCHEME, SCHEMES
from parscale.integrators import DEFAULT_INTEGRATOR, INTEGRATORS
from parscale.particles import Particles, per_particle
from parscale.solver import ParticleHeatSolver
from pyutils.machine import available_memory
from pyutils.validation import choice, integer, positive, real

BOUNDARIES = ("convective", "neumann")
PROPERTIES = ("radius", "conductivity", "density", "heat_capacity")
_UNSUPPORTED_BOUNDARIES = {
    "dirichlet": "a fixed surface temperature is not supported: the solver's surface condition "
                 "is a Robin condition (alpha, T_f, Q); approximate it explicitly with boundary = "
                 "'convective' and a large heat_transfer_coefficient (the surface then stays off "
                 "T_f by about 1/Bi_R of the driving difference, Bi_R = alpha R / lambda_p)",
}

# section -> (required keys, optional keys); None marks a top-level scalar entry
_SCHEMA: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "particles": (("count",) + PROPERTIES, ()),
    "grid": (("nodes",), ("scheme",)),
    "integrator": (("time_step",), ("name",)),
    "surface": ((), ("boundary", "heat_transfer_coefficient", "fluid_temperature", "heat_rate")),
}
_TOP_REQUIRED = ("particles", "grid", "integrator", "surface", "initial_temperature", "end_time",
                 "output_times")
_TOP_OPTIONAL = ("title",)


# ---------------------------------------------------------------------- value helpers
def _reject_non_numbers(value, field: str) -> None:
    """Booleans and strings, also inside (nested) lists, are not numbers (``"1.0"`` is refused,
    not converted)."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        real(field, value)  # raises: not a number
    if isinstance(value, (list, tuple)):
        for item in value:
            _reject_non_numbers(item, field)
    elif isinstance(value, np.ndarray) and value.dtype.kind not in "fiu":
        raise InputError(field, f"must be numbers, got an array of {value.dtype} values")


def _given(value, field: str):
    if value is None:
        raise InputError(field, "is required (got nothing)")
    return value


def _float_array(value, field: str) -> np.ndarray:
    """``value`` as a float array; strings, ragged lists, booleans and None are InputErrors."""
    _reject_non_numbers(_given(value, field), field)
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, f"must be a number or a (nested) list of numbers, got "
                                f"{_preview(value)}") from None
    return array


def _per_particle(value, field: str, count: int, **limits) -> np.ndarray:
    array = per_particle(field, _float_array(value, field), count, **limits)
    array.setflags(write=False)
    return array


def _preview(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "..."


def _compact(array: np.ndarray | None):
    """JSON/TOML form of a validated array: a scalar where all values are equal."""
    if array is None:
        return None
    if array.size and np.all(array == array.flat[0]):
        return float(array.flat[0])
    return array.tolist()


#: more steps than this are refused (a time step of 1e-300 s would never finish)
MAX_STEPS = 1e9


def memory_estimate(count: int, nodes: int, outputs: int = 0) -> float:
    """Bytes a run of ``count`` particles x ``nodes`` needs, about: the state and the
    integrators' buffers (~8 arrays of nodes x particles), the per-particle constants, the
    capped series (3 x SERIES_VALUES) and ``outputs`` profiles kept in memory (none for the
    CLI, whose writers stream them; :func:`simulate` keeps them unless ``keep_profiles`` is
    False), and the grid's dense nodes x nodes operators (mass, stiffness and their factors:
    ~6 matrices, one grid for all particles)."""
    return 8.0 * count * (nodes * (8 + outputs) + 24) + 3 * 8.0 * SERIES_VALUES \
        + _grid_bytes(nodes)


def _grid_bytes(nodes: int) -> float:
    """The grid's dense nodes x nodes operators: ~6 matrices, one grid for all particles."""
    return 6 * 8.0 * nodes ** 2


def _check_memory(count: int, nodes: int, outputs: int) -> None:
    need, have = memory_estimate(count, nodes, outputs), available_memory()
    if need > have:
        kept = f" x {outputs} output times" if outputs else ""
        # the field to change: the nodes where the grid's operators (nodes^2) dominate
        field = "grid.nodes" if _grid_bytes(nodes) > 8.0 * count * nodes * (8 + outputs) \
            else "particles.count"
        raise InputError(field, f"{count} particles x {nodes} nodes{kept} need "
                                            f"about {need / 2**30:.3g} GiB, "
                                            f"{have / 2**30:.3g} GiB are available; allowed: "
                                            f"fewer particles or nodes")


# ---------------------------------------------------------------------- the case
@dataclasses.dataclass(frozen=True, eq=False)
class Case:
    """A validated run: particles, grid, integrator, initial and surface data, output times.

    Construct it from a file (:meth:`load`), a dict in the file's schema (:meth:`from_dict`),
    or directly with keyword arguments (as :mod:`parscale.parscale_public` does); all three end
    in the same checks of :meth:`__post_init__`. Arrays are stored read-only, one value per
    particle (``initial_temperature`` also as nodes x particles).
    """

    count: int
    radius: Any
    conductivity: Any
    density: Any
    heat_capacity: Any
    nodes: int
    time_step: float
    initial_temperature: Any
    end_time: float
    output_times: Any
    scheme: str = DEFAULT_SCHEME
    integrator: str = DEFAULT_INTEGRATOR
    boundary: str = "convective"
    heat_transfer_coefficient: Any = None
    fluid_temperature: Any = None
    heat_rate: Any = None
    title: str = ""

    def __post_init__(self):
        put = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        count = integer("particles.count", self.count, 1)
        put("count", count)
        nodes = integer("grid.nodes", self.nodes, 3)
        _check_memory(count, nodes, 0)  # the CLI's writers stream the profiles
        put("radius", _per_particle(self.radius, "particles.radius", count))
        put("conductivity", _per_particle(self.conductivity, "particles.conductivity", count))
        put("density", _per_particle(self.density, "particles.density", count))
        put("heat_capacity", _per_particle(self.heat_capacity, "particles.heat_capacity", count))
        put("nodes", nodes)
        put("scheme", choice("grid.scheme", self.scheme, SCHEMES))
        put("integrator", choice("integrator.name", self.integrator, INTEGRATORS))
        put("time_step", positive("integrator.time_step", _given(self.time_step,
                                                                 "integrator.time_step"),
                                  unit="s"))
        if not isinstance(self.title, str):
            raise InputError("title", f"must be a string, got {_preview(self.title)}")
        self._check_initial_temperature()
        self._check_surface()
        end_time = positive("end_time", _given(self.end_time, "end_time"), unit="s")
        put("end_time", end_time)
        steps = end_time / self.time_step
        if steps > MAX_STEPS:
            raise InputError("integrator.time_step", f"{self.time_step:g} s would take {steps:.3g} "
                                                     f"steps to end_time = {end_time:g} s; "
                                                     f"allowed: >= end_time / {MAX_STEPS:.0e} = "
                                                     f"{end_time / MAX_STEPS:.3g} s")
        times = _float_array(self.output_times, "output_times")
        if times.ndim != 1 or times.size == 0:
            raise InputError("output_times", "needs a non-empty list of times in (0, end_time]")
        if not np.all(np.isfinite(times)):
            raise InputError("output_times", "must be finite (found NaN or inf)")
        outside = (times <= 0) | (times > end_time * (1 + 1e-12))
        if np.any(outside):
            raise InputError("output_times", f"each time must lie in (0, end_time = {end_time:g}"
                                             f"], got {float(times[np.argmax(outside)])!r}")
        if np.any(np.diff(times) <= 0):
            raise InputError("output_times", "must be strictly increasing")
        times = np.minimum(times, end_time)
        times.setflags(write=False)
        put("output_times", times)

    def _check_initial_temperature(self) -> None:
        field = "initial_temperature"
        initial = _float_array(self.initial_temperature, field)
        if initial.ndim <= 1:
            initial = per_particle(field, initial, self.count, positive=True)
        elif initial.ndim == 2:
            if self.scheme == "lumped":
                raise InputError(field, "a nodes x particles profile needs a radial scheme ("
                                        + ", ".join(s for s in SCHEMES if s != "lumped")
                                        + "); the lumped model takes one value per particle")
            if initial.shape != (self.nodes, self.count):
                raise InputError(field, f"a profile must be nodes x particles = {self.nodes} x "
                                        f"{self.count}, got shape {initial.shape}")
            if not np.all(np.isfinite(initial)):
                raise InputError(field, "must be finite (found NaN or inf)")
            if np.any(initial <= 0):
                raise InputError(field, "must be > 0 K everywhere")
        else:
            raise InputError(field, f"needs a scalar, {self.count} values or a {self.nodes} x "
                                    f"{self.count} array, got {initial.ndim} dimensions")
        initial = np.array(initial, dtype=float)
        initial.setflags(write=False)
        object.__setattr__(self, "initial_temperature", initial)

    def _check_surface(self) -> None:
        put = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        if isinstance(self.boundary, str) and self.boundary.lower() in _UNSUPPORTED_BOUNDARIES:
            raise InputError("surface.boundary", f"{self.boundary!r}: "
                                                 f"{_UNSUPPORTED_BOUNDARIES[self.boundary.lower()]}"
                                                 f"; allowed values "
                                                 f"{', '.join(map(repr, BOUNDARIES))}")
        boundary = choice("surface.boundary", self.boundary, BOUNDARIES)
        count = self.count
        if boundary == "convective":
            for name in ("heat_transfer_coefficient", "fluid_temperature"):
                if getattr(self, name) is None:
                    raise InputError(f"surface.{name}", "is required for boundary = 'convective'")
            put("heat_transfer_coefficient",
                _per_particle(self.heat_transfer_coefficient, "surface.heat_transfer_coefficient",
                              count, allow_zero=True))
            put("fluid_temperature", _per_particle(self.fluid_temperature,
                                                   "surface.fluid_temperature", count))
            put("heat_rate", _per_particle(0.0 if self.heat_rate is None else self.heat_rate,
                                           "surface.heat_rate", count, positive=False))
        else:
            for name in ("heat_transfer_coefficient", "fluid_temperature"):
                if getattr(self, name) is not None:
                    raise InputError(f"surface.{name}", "is not used with boundary = 'neumann' "
                                                        "(fixed heat rate, alpha = 0); remove it "
                                                        "or use boundary = 'convective'")
            if self.heat_rate is None:
                raise InputError("surface.heat_rate", "is required for boundary = 'neumann' "
                                                      "(W into the particle, any sign)")
            put("heat_rate", _per_particle(self.heat_rate, "surface.heat_rate", count,
                                           positive=False))
        put("boundary", boundary)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Case":
        """A case from a dict in the file schema (see the module docstring)."""
        if not isinstance(data, Mapping):
            raise InputError("case", f"must be a table/object, got {type(data).__name__}")
        _check_keys(data, "", _TOP_REQUIRED, _TOP_OPTIONAL)
        sections = {}
        for name, (required, optional) in _SCHEMA.items():
            table = data[name]
            if not isinstance(table, Mapping):
                raise InputError(name, f"must be a table of {', '.join(required + optional)}")
            _check_keys(table, name + ".", required, optional)
            sections[name] = table
        particles, grid = sections["particles"], sections["grid"]
        integrator, surface = sections["integrator"], sections["surface"]
        return cls(count=particles["count"], radius=particles["radius"],
                   conductivity=particles["conductivity"], density=particles["density"],
                   heat_capacity=particles["heat_capacity"], nodes=grid["nodes"],
                   scheme=grid.get("scheme", DEFAULT_SCHEME),
                   integrator=integrator.get("name", DEFAULT_INTEGRATOR),
                   time_step=integrator["time_step"],
                   initial_temperature=data["initial_temperature"],
                   boundary=surface.get("boundary", "convective"),
                   heat_transfer_coefficient=surface.get("heat_transfer_coefficient"),
                   fluid_temperature=surface.get("fluid_temperature"),
                   heat_rate=surface.get("heat_rate"), end_time=data["end_time"],
                   output_times=data["output_times"], title=data.get("title", ""))

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Case":
        """A case from a ``.toml`` or ``.json`` file."""
        path = Path(path)
        if not path.is_file():
            raise InputError("case", f"no such case file: {path}")
        suffix = path.suffix.lower()
        try:
            if suffix == ".toml":
                with path.open("rb") as stream:
                    data = tomllib.load(stream)
            elif suffix == ".json":
                with path.open() as stream:
                    data = json.load(stream, parse_constant=_json_constant)
            else:
                raise InputError("case", f"unknown case file type {path.suffix!r} ({path}); "
                                         f"allowed: .toml, .json, or a ParScale folder with "
                                         f"in.file")
        except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as error:
            raise InputError("case", f"{path} is not valid {suffix[1:].upper()}: {error}") from None
        return cls.from_dict(data)

    def replace(self, **changes) -> "Case":
        """A copy with some fields changed, validated again."""
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ views
    def to_dict(self) -> dict:
        """The case in the file schema (round-trips through :meth:`from_dict`)."""
        surface: dict[str, Any] = {"boundary": self.boundary}
        if self.boundary == "convective":
            surface["heat_transfer_coefficient"] = _compact(self.heat_transfer_coefficient)
            surface["fluid_temperature"] = _compact(self.fluid_temperature)
        surface["heat_rate"] = _compact(self.heat_rate)
        data = {
            "particles": {"count": self.count, **{name: _compact(getattr(self, name))
                                                  for name in PROPERTIES}},
            "grid": {"nodes": self.nodes, "scheme": self.scheme},
            "integrator": {"name": self.integrator, "time_step": self.time_step},
            "initial_temperature": _compact(self.initial_temperature),
            "surface": surface,
            "end_time": self.end_time,
            "output_times": self.output_times.tolist(),
        }
        if self.title:
            data["title"] = self.title
        return data

    def particles(self) -> Particles:
        return Particles.create(self.count, self.radius, self.conductivity, self.density,
                                self.heat_capacity)

    def surface_data(self) -> dict:
        """Keyword arguments of :meth:`ParticleHeatSolver.step` for this case's surface."""
        if self.boundary == "convective":
            return {"heat_transfer_coefficient": self.heat_transfer_coefficient,
                    "fluid_temperature": self.fluid_temperature, "heat_rate": self.heat_rate}
        # alpha = 0: T_f does not enter the physics; it only bounds the divergence guard
        return {"heat_transfer_coefficient": 0.0,
                "fluid_temperature": float(np.max(self.initial_temperature)),
                "heat_rate": self.heat_rate}

    def solver(self):
        return ParticleHeatSolver(self.particles(), nodes=self.nodes, scheme=self.scheme,
                                  integrator=self.integrator,
                                  initial_temperature=self.initial_temperature)


def _json_constant(name: str):
    raise InputError("case", f"JSON constant {name} is not allowed (values must be finite)")


def _check_keys(table: Mapping, prefix: str, required: tuple[str, ...],
                optional: tuple[str, ...]) -> None:
    allowed = required + optional
    for key in table:
        if key not in allowed:
            raise InputError(f"{prefix}{key}", f"unknown key; allowed in "
                                               f"{prefix[:-1] or 'the top level'}: "
                                               f"{', '.join(allowed)}")
    for key in required:
        if key not in table:
            raise InputError(f"{prefix}{key}", "is required (missing)")


# ---------------------------------------------------------------------- running a case
@dataclasses.dataclass
class Result:
    """What :func:`simulate` returns: profiles at the output times and a time series."""

    case: Case
    node_radius: np.ndarray  # r/R of the profile nodes (nodes,)
    output_times: np.ndarray  # (k,)
    profiles: np.ndarray  # k x nodes x particles [K]
    series_time: np.ndarray  # (s,)
    mean_temperature: np.ndarray  # s x particles [K], volume-averaged
    surface_temperature: np.ndarray  # s x particles [K]
    centre_temperature: np.ndarray  # s x particles [K]
    surface_heat_rate: np.ndarray  # k x particles [W] into the particle at the output times
    stored_heat_change: np.ndarray  # particles [J], end minus start
    boundary_heat: np.ndarray  # particles [J], integrated surface heat
    steps: int
    wall_time: float


#: at most this many series samples (times) and series values (times x particles)
SERIES_SAMPLES = 1000
SERIES_VALUES = 1_000_000


def simulate(case: Case, progress: Callable[[float, float, float], None] | None = None,
             progress_fraction: float = 0.1, checkpoint: str | os.PathLike | None = None,
             checkpoint_seconds: float = 60.0, *, step_to_outputs: bool = False,
             on_output: Callable[[int, float, Any], None] | None = None,
             keep_profiles: bool = True) -> Result:
    """Run ``case``: step from 0 to ``end_time`` with steps no longer than ``time_step``,
    landing exactly on every output time; record the profiles there and a series of the mean,
    surface and centre temperatures (every step, or every k-th step so that at most
    :data:`SERIES_SAMPLES` times and :data:`SERIES_VALUES` values are kept, plus the output
    times while that keeps within twice those limits). ``progress(time, end_time,
    wall_seconds)`` is called each time another
    ``progress_fraction`` of the end time is done. Surface data are constant in time.

    Each interval between output times is cut into equal steps no longer than ``time_step``;
    where an output time is not a multiple of ``time_step`` the step size changes there, and
    ``bdf2`` restarts with one backward-Euler step (first order locally, still stable).

    With ``checkpoint`` (a file path), the run's whole state is written there atomically at
    every output time and every ``checkpoint_seconds`` of wall time; a later call with the same
    case and path continues from it and gives the same result as an uninterrupted run. A
    checkpoint of a different case is ignored (and replaced).

    ``step_to_outputs``: where the integrator is exact in time (``exponential``: the surface
    data are constant), step from output time to output time in one step each instead of
    ``time_step`` (same result to round-off; the series then holds the output times only).
    ``on_output(index, time, solver)`` is called at each output time (a streaming writer);
    with ``keep_profiles=False`` the profiles and heat rates are not kept in the result (memory
    independent of the number of output times; ``Result.profiles`` is then empty).
    """
    started = _time.perf_counter()
    solver = case.solver()
    surface = case.surface_data()
    stops = np.unique(np.concatenate([case.output_times, [case.end_time]]))
    intervals, previous = [], 0.0
    exact = step_to_outputs and not math.isfinite(getattr(solver.integrator, "order", 1))
    for stop in stops:
        steps = 1 if exact else max(1, math.ceil((stop - previous) / case.time_step - 1e-9))
        intervals.append((previous, float(stop), steps))
        previous = float(stop)
    total_steps = sum(steps for _, _, steps in intervals)
    max_samples = max(1, min(SERIES_SAMPLES, SERIES_VALUES // case.count))
    stride = max(1, math.ceil(total_steps / max_samples))
    is_output = set(case.output_times.tolist())

    series_time, means, surfaces, centres = [], [], [], []
    profiles, heat_rates = [], []

    def record_series(now: float) -> None:
        temperature = solver.temperature
        series_time.append(now)
        means.append(solver.mean_temperature)
        surfaces.append(temperature[-1].copy())
        centres.append(temperature[0].copy())

    fingerprint = json.dumps(case.to_dict(), sort_keys=True, default=str)
    position = (0, 1)  # (interval, first step index) to run next
    initial_heat = solver.stored_heat.copy()
    done = 0
    resumed = _load_checkpoint(checkpoint, fingerprint)
    if resumed is None:
        record_series(0.0)
    else:
        solver.restore(resumed["solver"])
        position, done = tuple(resumed["position"]), int(resumed["done"])
        initial_heat = resumed["initial_heat"]
        series_time, means = list(resumed["series_time"]), list(resumed["means"])
        surfaces, centres = list(resumed["surfaces"]), list(resumed["centres"])
        profiles, heat_rates = list(resumed["profiles"]), list(resumed["heat_rates"])

    def save(next_position) -> None:
        if checkpoint is not None:
            outputs_done = sum(1 for _, stop, _ in intervals[:next_position[0]]
                               if stop in is_output)
            _save_checkpoint(checkpoint, dict(
                fingerprint=fingerprint, position=next_position, done=done,
                output_count=outputs_done,
                initial_heat=initial_heat, solver=solver.checkpoint(),
                series_time=series_time, means=means, surfaces=surfaces, centres=centres,
                profiles=profiles, heat_rates=heat_rates))

    next_report = progress_fraction * case.end_time * (1 + math.floor(
        solver.time / (progress_fraction * case.end_time) + 1e-9))
    last_save = _time.perf_counter()
    interrupted = _catch_interrupt(checkpoint is not None)
    try:
        for interval, (start, stop, steps) in enumerate(intervals):
            if interval < position[0]:
                continue
            step = (stop - start) / steps
            first = position[1] if interval == position[0] else 1
            for index in range(first, steps + 1):
                solver.step(step, **surface)
                done += 1
                now = stop if index == steps else start + index * step
                if done % stride == 0 or (index == steps and stop in is_output
                                          and len(series_time) < 2 * max_samples):
                    record_series(now)
                while progress is not None and now >= next_report * (1 - 1e-12) \
                        and next_report <= case.end_time * (1 + 1e-12):
                    progress(now, case.end_time, _time.perf_counter() - started)
                    next_report += progress_fraction * case.end_time
                if checkpoint is not None and index < steps and (
                        interrupted or _time.perf_counter() - last_save > checkpoint_seconds):
                    save((interval, index + 1))
                    last_save = _time.perf_counter()
                    if interrupted:  # Ctrl-C between two steps: the checkpoint is current
                        raise KeyboardInterrupt
            if stop in is_output:
                if keep_profiles:
                    profiles.append(solver.temperature.copy())
                    heat_rates.append(solver.surface_heat_rate
                                      + np.asarray(surface["heat_rate"]))
                if on_output is not None:
                    on_output(case.output_times.tolist().index(stop), stop, solver)
            # at an output time: a checkpoint unless one was written within the last second
            # (runs stepping output to output would spend more on checkpoints than on solving)
            if interrupted or _time.perf_counter() - last_save >= min(1.0, checkpoint_seconds):
                save((interval + 1, 1))
                last_save = _time.perf_counter()
                if interrupted:
                    raise KeyboardInterrupt
    finally:
        interrupted.restore()
    return Result(case=case, node_radius=np.array(solver.node_radius),
                  output_times=np.array(case.output_times), profiles=np.asarray(profiles),
                  series_time=np.asarray(series_time), mean_temperature=np.asarray(means),
                  surface_temperature=np.asarray(surfaces), centre_temperature=np.asarray(centres),
                  surface_heat_rate=np.asarray(heat_rates),
                  stored_heat_change=solver.stored_heat - initial_heat,
                  boundary_heat=solver.boundary_heat.copy(), steps=total_steps,
                  wall_time=_time.perf_counter() - started)


class _catch_interrupt:
    """While a run with a checkpoint steps, Ctrl-C (SIGINT) only sets a flag, so that the loop
    saves a checkpoint between two steps and then raises KeyboardInterrupt (a signal in the
    middle of a step could leave a half-updated state). Truthy once interrupted."""

    def __init__(self, active: bool):
        self.flag, self.previous = False, None
        if active and threading.current_thread() is threading.main_thread() \
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self.previous = signal.signal(signal.SIGINT, self._handle)

    def _handle(self, signum, frame) -> None:
        self.flag = True

    def __bool__(self) -> bool:
        return self.flag

    def restore(self) -> None:
        if self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)
            self.previous = None


def _save_checkpoint(path, data: dict) -> None:
    """Pickle-free, atomic: numpy's npz of flat keys, written to a temporary file and renamed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    flat = {"fingerprint": np.array(data["fingerprint"]),
            "position": np.array(data["position"]), "done": np.array(data["done"]),
            "initial_heat": data["initial_heat"],
            "output_count": np.array(data.get("output_count", 0))}
    for key, value in data["solver"].items():
        flat[f"solver.{key}"] = np.asarray(value)
    for key in ("series_time", "means", "surfaces", "centres", "profiles", "heat_rates"):
        flat[f"series.{key}"] = np.asarray(data[key])
    temporary = path.with_name(f".{path.name}.tmp.npz")
    np.savez(temporary, **flat)
    os.replace(temporary, path)


def _load_checkpoint(path, fingerprint: str) -> dict | None:
    if path is None or not Path(path).exists():
        return None
    try:
        return _read_checkpoint(path, fingerprint)
    except Exception as error:  # noqa: BLE001 - any damage: zip, npz keys, shapes, pickles
        raise InputError("checkpoint", f"{path} is damaged ({type(error).__name__}: "
                                       f"{str(error)[:120]}); delete it (or rerun with "
                                       f"--restart) to start the run over") from None


def _read_checkpoint(path, fingerprint: str) -> dict | None:
    with np.load(path, allow_pickle=False) as stored:
        if str(stored["fingerprint"]) != fingerprint:
            return None
        data = {"position": stored["position"].tolist(), "done": int(stored["done"]),
                "initial_heat": stored["initial_heat"],
                "solver": {key[len("solver."):]: (stored[key] if stored[key].ndim else
                                                  stored[key].item())
                           for key in stored.files if key.startswith("solver.")}}
        for key in ("series_time", "means", "surfaces", "centres", "profiles", "heat_rates"):
            array = stored[f"series.{key}"]
            data[key] = list(array) if array.size else []
    return data
