"""ParScale-PUBLIC case folders (https://github.com/CFDEMproject/ParScale-PUBLIC) for the
``1DSpherical heat`` equation: read into a :class:`~parscale.case.Case`, write results in
ParScale's layout.

Input, as ParScale reads it::

    CASE/in.file                      commands, one per line, '#' starts a comment
    CASE/settings/model_<property>.json   {"properties": {"model": "const", "const_value": x}}
    CASE/0/radius.json                {"name": "radius", "data": {"<id>": [R]}}
    CASE/0/heat.json                  {"name": "heat", "data": {"<id>": [T_0 ... T_{N-1}, BC]}}
    CASE/0/gasPhaseFraction.json      optional, per node (N values, or N + 1 like heat.json)
    CASE/0/liquidPhaseFraction.json   optional, same shape

``in.file`` commands understood (anything else is an error naming the line):

* ``particle_mesh nGridPoints N [xmax X]`` - N nodes r = 0 ... R (dx = R/(N-1)); xmax unused
  (the radius comes from ``0/radius.json``).
* ``particle_data number_particles P [verbose v]``.
* ``coupling none [name]`` - the only coupling a stand-alone run can have.
* ``model propertiesThermo <name>`` - declares ``settings/model_<name>.json``. The heat equation
  ``heat`` needs ``heatThermalConductivity_solid``, ``heatCapacity_solid``,
  ``heatDensity_solid``, with BC1 2 also ``heatTransferCoeff``, and where a gas (liquid) phase
  fraction file has a non-zero value also the ``_gas`` (``_liquid``) variants. Declared models
  the heat equation does not use (species properties, ``heatglobal_properties``) are ignored.
* ``modelEqn 1DSpherical heat BC0 b0 BC1 b1 [options]`` - exactly one active heat equation.
  BC codes: 0 Neumann (fixed heat rate), 1 Dirichlet (fixed value), 2 convective. As in
  ParScale (``model_eqn_1D_spherical.cpp`` and ``doc/14_ModelEquation_1_1DSpherical.md``), BC0
  is the centre and BC1 the surface; BC0 is overwritten by the symmetry condition, so any valid
  code is accepted there and ignored. BC1 1 (Dirichlet) is rejected: the solver's surface
  condition is a Robin condition and cannot hold a fixed surface temperature. Options
  ``writeVolAvgProp``, ``writeDebugContainers``, ``verbose``, ``phaseFractionMinimum x``,
  ``phaseFractionMinimumConvection x``, ``convectionBoundMinStefanFactor x`` are accepted (the
  first makes us write ``heat.vol_avg``; the others do not change a heat-only run); options that
  change the physics (``solveConvectiveFlux``, ``updatePhaseFraction`` ...) are rejected.
  Equations marked ``inactive`` are ignored whatever they are; an active equation other than
  the heat equation (species, other model types) is rejected.
* ``control outputTimeStep dt_out``, ``control timeStep dt``, ``control run t_end [init yes|no]``
  (one run). Output times are dt_out, 2 dt_out, ... <= t_end.
* ``modelchemistry ...`` / phase-change models are rejected (they add heat sources).

The last value of each ``heat.json`` array is the boundary value: the fluid temperature T_f for
BC1 2, the heat rate into the particle in W for BC1 0 (positive heats; ParScale divides it by
the surface 4 pi R^2 in its Neumann ghost node, so it is a rate in W, not a flux density).

Phase fractions. ParScale weights each property by the phase volume fractions,
lambda = lambda_s phi_s + lambda_g phi_g + lambda_l phi_l and the same for rho and c_p, each on
its own (so rho c_p is the product of the two weighted values), with phi_s = 1 - phi_g - phi_l.
ParScale does this per node; the solver here has one set of properties per particle, so the
fractions are first volume-averaged over the particle with ParScale's own shell volumes
(``computeParticleAverages``: shells [i - 1/2, i + 1/2] dx clipped to [0, R]). For fractions that
are uniform within a particle (the usual case) this is exactly ParScale's model; for fractions
that vary by node it is a constant-property approximation. Where ParScale weights the liquid
density with the liquid *heat capacity* (a slip in ``updateProperties``), the liquid density is
used here.

Output, in ParScale's layout: one folder per output time named as ParScale names them
(``%.6f``: ``2.000000``, ``0.500000``), holding ``heat.json`` in the input's shape (N node temperatures then
the boundary value, unchanged, per particle id), plus ``heatAv.json`` (volume-averaged
temperature) and ``heatFlux.json`` (heat rate into the particle through its surface, W), each
``{"name": ..., "data": {"<id>": [value]}}`` as in ParScale's 0/ folder; where a species
equation (active or ``inactive``) names the gas or liquid phase, that phase's
``gasPhaseFraction.json`` / ``liquidPhaseFraction.json`` as read from 0/ (ParScale writes its
phase fraction fields with every output); ``heat.vol_avg`` (time,
mean over particles of the volume-averaged temperature) where ``writeVolAvgProp`` is set; and
``parscale_case.json``, the native case the folder was mapped onto.
"""
from __future__ import annotations

import dataclasses
import json
import math
import time as _time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from parscale import jsonfast
from parscale.case import Case, Result, _check_memory, simulate
from parscale.errors import InputError
from parscale.integrators import DEFAULT_INTEGRATOR
from parscale.output import ResultSet
from parscale.particles import Particles
from parscale.solver import ParticleHeatSolver
from pyutils.io import write_json_atomic, write_text_atomic

IN_FILE = "in.file"
BC_CODES = {0: "Neumann (fixed heat rate)", 1: "Dirichlet (fixed value)", 2: "convective"}
PHASES = ("solid", "gas", "liquid")
_COMMANDS = ("particle_mesh", "particle_data", "coupling", "model", "modelEqn", "control")
_HARMLESS_FLAGS = ("writeVolAvgProp", "writeDebugContainers", "verbose")
_HARMLESS_VALUED = ("phaseFractionMinimum", "phaseFractionMinimumConvection",
                    "convectionBoundMinStefanFactor")
_PHYSICS_OPTIONS = ("solveConvectiveFlux", "updatePhaseFraction", "averagePhaseFraction",
                    "normalizeDuringGrowth", "isoThermal", "IsoThermal")
#: the exponential integrator handles at most this many distinct (radius, material, alpha) groups
EXPONENTIAL_GROUPS = 256


def input_file(path: str | Path, name: str | None = None) -> Path | None:
    """The ParScale input of ``path`` (None: not a ParScale case). ParScale reads its input
    from stdin, so the file may have any name (its own verification case calls it
    ``in.file_convective``): ``path`` itself when it is a file ``in.*`` beside ``0/`` or
    ``settings/`` (or named ``in.file``); in a folder, ``name`` if given, else ``in.file``,
    else its one ``in.*`` file when the folder has ParScale's ``0/`` or ``settings/``."""
    path = Path(path)
    if path.is_file():
        layout = (path.parent / "0").is_dir() or (path.parent / "settings").is_dir()
        named = path.name == IN_FILE or (path.name.startswith("in.") and layout
                                         and path.suffix not in (".toml", ".json"))
        return path if named else None
    if not path.is_dir():
        return None
    if name is not None:
        return path / name if (path / name).is_file() else None
    if (path / IN_FILE).is_file():
        return path / IN_FILE
    if (path / "0").is_dir() or (path / "settings").is_dir():
        found = sorted(child for child in path.glob("in.*") if child.is_file())
        if len(found) == 1:
            return found[0]
    return None


def is_parscale_case(path: str | Path, name: str | None = None) -> bool:
    """True for a ParScale case: a folder with its input file, or the file (:func:`input_file`)."""
    return input_file(path, name) is not None


@dataclasses.dataclass(frozen=True, eq=False)
class ParScaleCase:
    """A ParScale folder mapped onto a :class:`Case`, with what is needed to write it back."""

    folder: Path
    case: Case
    equation: str  # the heat equation's name, e.g. "heat" (also the data file's stem)
    particle_ids: tuple[str, ...]  # the ids of 0/heat.json, in particle order
    boundary_values: np.ndarray  # the last heat.json value of each particle (T_f or Q)
    boundary_code: int  # BC1
    write_volume_average: bool
    output_step: float
    #: solid/gas/liquid volume fractions (volume-averaged per particle) and the properties of
    #: each phase; the effective values are case.conductivity, case.density, case.heat_capacity
    phase_fractions: dict[str, np.ndarray]
    phase_properties: dict[str, dict[str, float]]
    write_json: bool = True  # settings/parscale.json input.writeJSON
    write_debug: bool = False  # modelEqn ... writeDebugContainers: also <eq>Flux.json
    #: the phase fraction tables ParScale writes into every time folder (as read from
    #: 0/<phase>PhaseFraction.json, N or N + 1 values per particle), keyed "gasPhaseFraction" /
    #: "liquidPhaseFraction": ParScale keeps a phase's fraction field, and writes it with each
    #: output, where a species equation (active or not) lives in that phase
    written_fractions: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    #: settings read but without a meaning here, each with the reason (the CLI prints them)
    notes: tuple[str, ...] = ()


# ---------------------------------------------------------------------- reading
def load(folder: str | Path, *, integrator: str | None = None, scheme: str | None = None,
         input_name: str | None = None) -> ParScaleCase:
    """Read a ParScale-PUBLIC case folder; every problem raises :class:`InputError` naming the
    file (and line or key) before anything runs.

    Integrator: ParScale integrates each ``timeStep`` with CVODE under error control, so its
    accuracy does not depend on ``timeStep``; the matching choice here is ``exponential`` (exact
    in time for the constant surface data of a ``coupling none`` run), used where the particles
    fall into at most :data:`EXPONENTIAL_GROUPS` distinct groups, else ``bdf2`` at ``timeStep``.
    ``integrator`` / ``scheme`` override the choice (the scheme defaults to ``compact4``).
    """
    source = input_file(folder, input_name)
    if source is None:
        wanted = input_name or f"{IN_FILE} (or one in.* file beside 0/ and settings/)"
        raise InputError("case", f"{folder} is not a ParScale case folder (no {wanted})")
    folder, in_file = source.parent, source.name
    commands = _parse_in_file(source, name=in_file)
    nodes, count = commands["nodes"], commands["count"]
    try:  # before 0/*.json is read into memory
        _check_memory(count, nodes, 0)
    except InputError as error:
        raise InputError(f"{in_file}:particle_data number_particles",
                         str(error).split(": ", 1)[1]) from None
    equation = commands["equation"]
    ids, radius = _read_radius(folder, count)
    profile, boundary = _read_field(folder, equation, ids, nodes)
    tables = {phase: _read_fraction(folder, phase, ids, nodes) for phase in ("gas", "liquid")}
    fractions = {phase: None if table is None else table[:, :nodes]
                 for phase, table in tables.items()}
    written = {f"{phase}PhaseFraction": tables[phase] for phase in commands["species_phases"]
               if tables[phase] is not None}
    present = {phase: fractions[phase] is not None and bool(np.any(fractions[phase] > 0))
               for phase in fractions}
    gas = fractions["gas"] if fractions["gas"] is not None else np.zeros((count, nodes))
    liquid = fractions["liquid"] if fractions["liquid"] is not None else np.zeros((count, nodes))
    solid = 1.0 - gas - liquid
    if np.any(solid < -1e-12):
        particle = int(np.argmax(np.any(solid < -1e-12, axis=1)))
        raise InputError("0/gasPhaseFraction.json + 0/liquidPhaseFraction.json",
                         f"gas + liquid fraction exceeds 1 for particle id {ids[particle]}; "
                         f"allowed: 0 <= gas + liquid <= 1")
    weights = _shell_volumes(nodes)
    average = {phase: (values @ weights) / weights.sum()
               for phase, values in (("solid", solid), ("gas", gas), ("liquid", liquid))}
    average["solid"] = np.clip(average["solid"], 0.0, 1.0)

    declared = commands["models"]
    properties: dict[str, dict[str, float]] = {}
    for phase in PHASES:
        if phase != "solid" and not present[phase]:
            continue
        properties[phase] = {
            quantity: _read_model(folder, f"{equation}{stem}_{phase}", declared)
            for quantity, stem in (("conductivity", "ThermalConductivity"),
                                   ("density", "Density"), ("heat_capacity", "Capacity"))}
    effective = {quantity: sum(average[phase] * properties[phase][quantity]
                               for phase in properties)
                 for quantity in ("conductivity", "density", "heat_capacity")}

    code = commands["bc1"]
    if code == 2:
        surface = {"boundary": "convective",
                   "heat_transfer_coefficient": _read_model(folder, f"{equation}TransferCoeff",
                                                            declared, minimum=0.0),
                   "fluid_temperature": boundary}
        bc_field = f"0/{equation}.json (last value = fluid temperature)"
    else:  # code == 0, Dirichlet was rejected while parsing
        surface = {"boundary": "neumann", "heat_rate": boundary}
        bc_field = f"0/{equation}.json (last value = heat rate)"

    end_time, output_step = commands["run"], commands["output_step"]
    times = output_times(output_step, end_time)
    if not times:
        raise InputError(commands["output_field"], f"outputTimeStep {output_step:g} is longer "
                                                   f"than the run ({end_time:g} s): nothing would "
                                                   f"be written")
    names = [time_folder_name(t) for t in times]
    if len(set(names)) < len(names):
        raise InputError(commands["output_field"], f"outputTimeStep {output_step:g} s: ParScale "
                                                   f"names its time folders with six decimals "
                                                   f"(%.6f), two output times would share one; "
                                                   f"allowed: >= 1e-6 s")
    if integrator is None:
        columns = [radius, effective["conductivity"], effective["density"],
                   effective["heat_capacity"]]
        uniform = all(float(np.ptp(np.atleast_1d(c))) == 0.0 for c in columns)
        groups = 1 if uniform else np.unique(np.stack([radius, effective["conductivity"], effective["density"],
                                     effective["heat_capacity"],
                                     np.broadcast_to(surface.get("heat_transfer_coefficient", 0.0),
                                                     radius.shape)]), axis=1).shape[1]
        integrator = "exponential" if groups <= EXPONENTIAL_GROUPS else DEFAULT_INTEGRATOR
    sources = {"particles.count": f"{in_file}:particle_data number_particles",
               "particles.radius": "0/radius.json",
               "particles.conductivity": f"settings/model_{equation}ThermalConductivity_*.json",
               "particles.density": f"settings/model_{equation}Density_*.json",
               "particles.heat_capacity": f"settings/model_{equation}Capacity_*.json",
               "grid.nodes": f"{in_file}:particle_mesh nGridPoints",
               "integrator.time_step": f"{in_file}:control timeStep",
               "initial_temperature": f"0/{equation}.json",
               "surface.heat_transfer_coefficient": f"settings/model_{equation}TransferCoeff.json",
               "surface.fluid_temperature": bc_field, "surface.heat_rate": bc_field,
               "end_time": f"{in_file}:control run",
               "output_times": f"{in_file}:control outputTimeStep"}
    # the lumped model holds one temperature per particle: the volume average of the profile
    initial = profile @ weights / weights.sum() if scheme == "lumped" else profile.T
    try:
        case = Case(count=count, nodes=nodes, time_step=commands["time_step"],
                    initial_temperature=initial, end_time=end_time, output_times=times,
                    scheme=scheme or "compact4", integrator=integrator,
                    title=f"ParScale case {folder.name}", **{q: effective[q] for q in effective},
                    radius=radius, **surface)
    except InputError as error:  # name the ParScale file the bad value came from
        source = sources.get(error.field)
        if source is None:
            raise
        field = f"{source} ({error.field})"  # the message starts with error.field
        raise InputError(field, field + str(error)[len(error.field):]) from None
    write_json, notes = _read_settings(folder, integrator, equation, boundary, code)
    if commands["late_models"]:  # read here in any order; ParScale itself does not
        notes.append(f"{in_file}: model propertiesThermo {', '.join(commands['late_models'])} "
                     f"after the modelEqn line: ParScale itself binds only the property models "
                     f"listed before it (it stops with a segmentation fault in its first step); "
                     f"put the 'model' lines first")
    return ParScaleCase(folder=folder, case=case, equation=equation, particle_ids=ids,
                        boundary_values=boundary, boundary_code=code,
                        write_volume_average=commands["write_volume_average"],
                        output_step=output_step, phase_fractions=average,
                        phase_properties=properties, write_json=write_json,
                        write_debug=commands["write_debug"], written_fractions=written,
                        notes=tuple(notes))


def _read_settings(folder: Path, integrator: str, equation: str, boundary: np.ndarray,
                   code: int) -> tuple[bool, list[str]]:
    """settings/parscale.json (writeJSON honoured), settings/integrator.json and
    settings/coupling_none.json (checked, reported as ignored where they mean nothing here).
    ParScale itself aborts without the three files; here they are optional."""
    notes = []
    write_json = True
    relative = "settings/parscale.json"
    document = _read_json(folder, relative, required=False)
    if document is not None:
        settings = document.get("input") if isinstance(document, dict) else None
        if not isinstance(settings, dict):
            raise InputError(relative, 'must be {"input": {"writeJSON": true|false, ...}}')
        value = settings.get("writeJSON", True)
        if not isinstance(value, bool):
            raise InputError(f"{relative}:input.writeJSON", f"must be true or false, got "
                                                            f"{value!r}")
        write_json = value
        if settings.get("writeHDF5") is True:
            notes.append(f"{relative}: writeHDF5 ignored (no HDF5 output here; ParScale's "
                         f"noHDF5 build ignores it too)")
    relative = "settings/integrator.json"
    document = _read_json(folder, relative, required=False)
    if document is not None:
        if not isinstance(document, dict):
            raise InputError(relative, "must be a JSON object")
        given = sorted(set((document.get("parameters") or {}))
                       | {f"integrator.{k}" for k in (document.get("integrator") or {})})
        if given:
            why = ("the exponential integrator is exact in time for the constant surface data "
                   "of a 'coupling none' run: only the nodes set the error"
                   if integrator == "exponential" else
                   f"{integrator} steps at control timeStep with a fixed order; its error is "
                   f"set by timeStep and nodes")
            notes.append(f"{relative}: {', '.join(given)} ignored (CVODE settings; {why})")
    relative = "settings/coupling_none.json"
    document = _read_json(folder, relative, required=False)
    if isinstance(document, dict) and document.get("setBCs"):
        notes.append(f"{relative}: setBCs ignored (ParScale applies setBCs only with 'coupling "
                     f"json'; with 'coupling none' the boundary values of 0/{equation}.json hold)")
    return write_json, notes


def output_times(output_step: float, end_time: float) -> list[float]:
    """ParScale's output times: k * outputTimeStep for k = 1, 2, ... while <= the run's end."""
    count = math.floor(end_time / output_step * (1 + 1e-12))
    # 12 significant digits, the precision of the folder names (3 x 0.1 -> 0.3)
    times = [float(f"{k * output_step:.12g}") for k in range(1, count + 1)]
    return [min(time, end_time) for time in times if time <= end_time * (1 + 1e-12)]


def _shell_volumes(nodes: int) -> np.ndarray:
    """ParScale's volume weights of the nodes (shells [i-1/2, i+1/2] dx clipped to [0, R])."""
    index = np.arange(nodes, dtype=float)
    outer = np.minimum(index + 0.5, nodes - 1.0)
    inner = np.maximum(index - 0.5, 0.0)
    return outer**3 - inner**3


def _strip(line: str) -> str:
    return line.split("#", 1)[0].strip()


#: the couplings :func:`_parse_in_file` reads a case for: a stand-alone run, or ParScale's
#: coupling mode with a LIGGGHTS script (coupling.pascal_case, ``pascal/in.pascal``)
COUPLINGS = ("none", "liggghts")


def _parse_in_file(path: Path, *, coupling: str = "none", name: str = IN_FILE
                   ) -> dict[str, Any]:
    """ParScale's command file, the one reader of it. ``coupling="none"``: a stand-alone case
    (``coupling none``, ``control run`` and ``control timeStep`` required); ``"liggghts"``: the
    ``pascal/`` folder of a coupled LIGGGHTS case (``coupling liggghts`` required, no ``control
    run``: LIGGGHTS' run commands set the time). ``name``: how errors name the file."""
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling = {coupling!r}: allowed {', '.join(COUPLINGS)}")
    found: dict[str, Any] = {"models": set(), "write_volume_average": False,
                             "late_models": [], "species_phases": []}
    heat = None
    try:
        lines = path.read_text().splitlines()
    except UnicodeDecodeError as error:
        raise InputError(name, f"not a text file: {error}") from None
    for number, raw in enumerate(lines, start=1):
        tokens = _strip(raw).split()
        if not tokens:
            continue
        command, args = tokens[0], tokens[1:]
        where = f"{name}:{number}:{command}"
        if command == "particle_mesh":
            options = _pairs(args, where, {"nGridPoints", "xmax"})
            if "nGridPoints" not in options:
                raise InputError(f"{where}.nGridPoints", "is required (missing)")
            found["nodes"] = _int_token(options["nGridPoints"], f"{where}.nGridPoints", 3)
            if "xmax" in options:
                _float_token(options["xmax"], f"{where}.xmax", 0.0)
        elif command == "particle_data":
            options = _pairs(args, where, {"number_particles", "verbose"})
            if "number_particles" not in options:
                raise InputError(f"{where}.number_particles", "is required (missing)")
            found["count"] = _int_token(options["number_particles"],
                                        f"{where}.number_particles", 1)
            found["count_field"] = f"{where}.number_particles"
        elif command == "coupling" and coupling == "liggghts":
            if not args or args[0] != "liggghts":
                raise InputError(where, f"got {' '.join(args) or 'nothing'!r}; a case with a "
                                        f"LIGGGHTS script needs 'coupling liggghts' (for "
                                        f"'coupling none' run pascal/ alone: python -m "
                                        f"parscale run)")
        elif command == "coupling":
            if args and args[0] == "liggghts":  # ParScale's coupling mode: coupling.deck
                raise InputError(where, "'coupling liggghts' couples to a LIGGGHTS script: run "
                                        "the folder that holds the script and pascal/ with "
                                        "'python -m coupling run CASE_DIR' (coupling.deck); "
                                        "allowed: 'none' for a stand-alone run")
            if not args or args[0] != "none" or len(args) > 2:
                raise InputError(where, f"got {' '.join(args) or 'nothing'!r}; allowed: 'none' "
                                        f"(optionally followed by a name): a stand-alone run has "
                                        f"no LIGGGHTS/JSON coupling")
        elif command == "model":
            if len(args) != 2 or args[0] != "propertiesThermo":
                raise InputError(where, "expected 'model propertiesThermo <propertyName>'")
            found["models"].add(args[1])
            if heat is not None:
                found["late_models"].append(args[1])
        elif command == "modelEqn":
            equation = _parse_model_eqn(args, where)
            if len(args) >= 2 and "heat" not in args[1]:  # ParScale: a species equation
                for phase in ("gas", "liquid"):  # its phase, a word among its options
                    if phase in args[2:] and phase not in found["species_phases"]:
                        found["species_phases"].append(phase)
            if equation is not None:
                if heat is not None:
                    raise InputError(where, f"a second active heat equation "
                                            f"({equation['name']!r}, first at line "
                                            f"{heat['line']}); allowed: one")
                heat = dict(equation, line=number)
        elif command == "control":
            if coupling == "liggghts" and args and args[0] == "run":
                raise InputError(f"{where}.run", "no 'control run' in coupled mode (as "
                                                 "ParScale: LIGGGHTS' run commands set the "
                                                 "time); remove the line")
            _parse_control(args, where, found)
        elif command in ("modelchemistry", "modelPhaseChange", "modelphasechange"):
            raise InputError(where, "chemistry and phase change are not supported (they add heat "
                                    "sources); comment the line out for a heat-only run")
        else:
            raise InputError(where, f"unknown command; allowed: {', '.join(_COMMANDS)}")
    required = (("nodes", "particle_mesh nGridPoints N"),
                ("count", "particle_data number_particles P"),
                ("output_step", "control outputTimeStep dt"))
    if coupling == "none":
        required += (("time_step", "control timeStep dt"), ("run", "control run t_end"))
    for key, what in required:
        if key not in found:
            raise InputError(f"{name}:{what.split()[0]} {what.split()[1]}",
                             f"is required (missing); add a line '{what}'")
    if heat is None:
        raise InputError(f"{name}:modelEqn", "no active 'modelEqn 1DSpherical heat ...' line; "
                                             "allowed: one active 1DSpherical heat equation")
    found.update(equation=heat["name"], bc1=heat["bc1"])
    found["write_volume_average"] = heat["write_volume_average"]
    found["write_debug"] = heat["write_debug"]
    return found


def _pairs(args: list[str], where: str, allowed: set[str]) -> dict[str, str]:
    if len(args) % 2:
        raise InputError(where, f"expected '<key> <value>' pairs, got {' '.join(args)!r}")
    pairs = dict(zip(args[::2], args[1::2]))
    for key in pairs:
        if key not in allowed:
            raise InputError(f"{where}.{key}",
                             f"unknown key; allowed: {', '.join(sorted(allowed))}")
    return pairs


def _float_token(token: str, field: str, minimum: float | None = None,
                 strict: bool = True) -> float:
    try:
        value = float(token)
    except ValueError:
        raise InputError(field, f"must be a number, got {token!r}") from None
    if not math.isfinite(value):
        raise InputError(field, f"must be finite, got {token!r}")
    if minimum is not None and (value <= minimum if strict else value < minimum):
        raise InputError(field, f"must be {'>' if strict else '>='} {minimum:g}, got {token}")
    return value


def _int_token(token: str, field: str, minimum: int) -> int:
    try:
        value = int(token)
    except ValueError:
        raise InputError(field, f"must be an integer >= {minimum}, got {token!r}") from None
    if value < minimum:
        raise InputError(field, f"must be an integer >= {minimum}, got {value}")
    return value


def _parse_model_eqn(args: list[str], where: str) -> dict | None:
    """The active heat equation of a ``modelEqn`` line, or None for an inactive one."""
    if "inactive" in args:
        return None
    if len(args) < 2:
        raise InputError(where, "expected 'modelEqn 1DSpherical <name> BC0 b BC1 b [options]'")
    kind, name, rest = args[0], args[1], args[2:]
    if kind != "1DSpherical":
        raise InputError(where, f"model {kind!r} is not supported; allowed: 1DSpherical (or mark "
                                f"the equation 'inactive')")
    if not name.startswith("heat"):
        raise InputError(where, f"active equation {name!r}: only the heat equation is solved; "
                                f"mark species equations 'inactive'")
    codes: dict[str, int] = {}
    write_volume_average = write_debug = False
    index = 0
    while index < len(rest):
        token = rest[index]
        if token in ("BC0", "BC1"):
            if index + 1 >= len(rest):
                raise InputError(f"{where}.{token}", f"needs a code; allowed: "
                                                     f"{_allowed_codes()}")
            codes[token] = _bc_code(rest[index + 1], f"{where}.{token}")
            index += 2
        elif token in _HARMLESS_FLAGS:
            write_volume_average |= token == "writeVolAvgProp"
            write_debug |= token == "writeDebugContainers"
            index += 1
        elif token in _HARMLESS_VALUED:
            if index + 1 >= len(rest):
                raise InputError(f"{where}.{token}", "needs a value")
            _float_token(rest[index + 1], f"{where}.{token}")
            index += 2
        elif token in _PHYSICS_OPTIONS:
            raise InputError(f"{where}.{token}", "is not supported for a heat-only run "
                                                 "(it changes the physics)")
        else:
            raise InputError(f"{where}.{token}", f"unknown option; allowed: BC0 <code>, BC1 "
                                                 f"<code>, {', '.join(_HARMLESS_FLAGS)}, "
                                                 f"{', '.join(_HARMLESS_VALUED)} <value>")
    if "BC1" not in codes:
        raise InputError(f"{where}.BC1", f"the surface condition is required; allowed: "
                                         f"{_allowed_codes()}")
    if codes["BC1"] == 1:
        raise InputError(f"{where}.BC1", "1 (Dirichlet, fixed surface temperature) is not "
                                         "supported: the solver's surface condition is a Robin "
                                         "condition; allowed here: 0 (Neumann, fixed heat rate), "
                                         "2 (convective)")
    return {"name": name, "bc1": codes["BC1"], "write_volume_average": write_volume_average,
            "write_debug": write_debug}


def _allowed_codes() -> str:
    return ", ".join(f"{code} ({meaning})" for code, meaning in BC_CODES.items())


def _bc_code(token: str, field: str) -> int:
    try:
        code = int(token)
    except ValueError:
        code = None
    if code not in BC_CODES:
        raise InputError(field, f"unknown boundary condition code {token!r}; allowed: "
                                f"{_allowed_codes()}")
    return code


def _parse_control(args: list[str], where: str, found: dict) -> None:
    if not args:
        raise InputError(where, "expected 'control outputTimeStep|timeStep|run <value>'")
    key = args[0]
    if key in ("outputTimeStep", "timeStep"):
        if len(args) != 2:
            raise InputError(f"{where}.{key}", "expected one value")
        value = _float_token(args[1], f"{where}.{key}", 0.0)
        found["output_step" if key == "outputTimeStep" else "time_step"] = value
        if key == "outputTimeStep":
            found["output_field"] = f"{where}.outputTimeStep"
    elif key == "run":
        if len(args) not in (2, 4) or (len(args) == 4 and (args[2] != "init"
                                                            or args[3] not in ("yes", "no"))):
            raise InputError(f"{where}.run", "expected 'control run <end time> [init yes|no]'")
        if "run" in found:
            raise InputError(f"{where}.run", "a second 'control run'; allowed: one run")
        found["run"] = _float_token(args[1], f"{where}.run", 0.0)
    else:
        raise InputError(f"{where}.{key}", "unknown control key; allowed: outputTimeStep, "
                                           "timeStep, run")


def _read_json(folder: Path, relative: str, required: bool = True):
    path = folder / relative
    if not path.is_file():
        if required:
            raise InputError(relative, "file is missing")
        return None

    def constant(name):
        raise InputError(relative, f"JSON constant {name} is not allowed (values must be finite)")

    try:
        text = path.read_text()
        document = json.loads(text, parse_constant=constant)
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise InputError(relative, f"is not valid JSON: {error}") from None
    if isinstance(document, dict) and isinstance(document.get("data"), dict):
        # booleans would pass np.array(..., float) as 1.0/0.0: such tables take the slow path
        _LITERALS[id(document["data"])] = "true" in text or "false" in text
    return document


#: id(data table) -> whether its file holds a JSON true/false (see _rows)
_LITERALS: dict[int, bool] = {}


def _rows(data: dict, ids: tuple[str, ...], field: str, length: int | tuple[int, ...]
          ) -> np.ndarray:
    """The tables' rows as one float array (particles x length), checked in one pass; any
    problem falls back to the per-value checks of :func:`_values`, which name the particle."""
    lengths = (length,) if isinstance(length, int) else length
    if not _LITERALS.pop(id(data), True):
        try:
            table = np.array([data[key] for key in ids])
        except ValueError:  # ragged rows
            table = None
        if table is not None and table.ndim == 2 and table.dtype.kind in "fi" \
                and table.shape[1] in lengths:
            table = table.astype(float, copy=False)
            if np.all(np.isfinite(table)):
                return table
    return np.array([_values(data[key], f"{field}.{key}", length) for key in ids])


def _data_table(document, relative: str, name: str) -> dict:
    if not isinstance(document, dict):
        raise InputError(relative, "must be an object {\"name\": ..., \"data\": {...}}")
    for key in document:
        if key not in ("name", "data"):
            raise InputError(f"{relative}:{key}", "unknown key; allowed: name, data")
    if "data" not in document:
        raise InputError(f"{relative}:data", "is required (missing)")
    if "name" in document and document["name"] != name:
        raise InputError(f"{relative}:name", f"expected {name!r}, got {document['name']!r}")
    data = document["data"]
    if not isinstance(data, dict) or not data:
        raise InputError(f"{relative}:data", "must be a non-empty object {\"<id>\": [values]}")
    return data


def _values(values, field: str, length: int | tuple[int, ...]) -> np.ndarray:
    lengths = (length,) if isinstance(length, int) else length
    if not isinstance(values, list) or len(values) not in lengths:
        shown = len(values) if isinstance(values, list) else type(values).__name__
        raise InputError(field, f"needs {' or '.join(map(str, lengths))} values, got {shown}")
    for value in values:
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            raise InputError(field, f"values must be finite numbers, got {value!r}")
    return np.asarray(values, dtype=float)


def _particle_order(data: dict, relative: str) -> tuple[str, ...]:
    try:
        return tuple(sorted(data, key=lambda key: (int(key), key)))
    except ValueError:
        bad = next(key for key in data if not key.lstrip("-").isdigit())
        raise InputError(f"{relative}:data.{bad}", "particle ids must be integers") from None


def _read_radius(folder: Path, count: int) -> tuple[tuple[str, ...], np.ndarray]:
    relative = "0/radius.json"
    data = _data_table(_read_json(folder, relative), relative, "radius")
    ids = _particle_order(data, relative)
    if len(ids) != count:
        raise InputError(f"{relative}:data", f"has {len(ids)} particles, in.file particle_data "
                                             f"number_particles says {count}")
    radius = _rows(data, ids, f"{relative}:data", 1)[:, 0]
    bad = np.flatnonzero(radius <= 0)
    if bad.size:
        raise InputError(f"{relative}:data.{ids[bad[0]]}", f"radius must be > 0 m, got "
                                                           f"{float(radius[bad[0]])!r}")
    return ids, radius


def _read_field(folder: Path, equation: str, ids: tuple[str, ...], nodes: int):
    relative = f"0/{equation}.json"
    data = _data_table(_read_json(folder, relative), relative, equation)
    _same_ids(data, ids, relative)
    table = _rows(data, ids, f"{relative}:data", nodes + 1)
    return table[:, :nodes], table[:, nodes].copy()


def _read_fraction(folder: Path, phase: str, ids: tuple[str, ...], nodes: int):
    name = f"{phase}PhaseFraction"
    relative = f"0/{name}.json"
    document = _read_json(folder, relative, required=False)
    if document is None:
        return None
    data = _data_table(document, relative, name)
    _same_ids(data, ids, relative)
    table = _rows(data, ids, f"{relative}:data", (nodes, nodes + 1))
    bad = np.flatnonzero(np.any((table < 0) | (table > 1), axis=1))
    if bad.size:
        raise InputError(f"{relative}:data.{ids[bad[0]]}", "phase fractions must lie in [0, 1]")
    return table


def _same_ids(data: dict, ids: tuple[str, ...], relative: str) -> None:
    if set(data) != set(ids):
        missing = sorted(set(ids) - set(data))
        extra = sorted(set(data) - set(ids))
        raise InputError(f"{relative}:data", f"particle ids differ from 0/radius.json (missing: "
                                             f"{missing or 'none'}, extra: {extra or 'none'})")


def _read_model(folder: Path, name: str, declared: set[str], minimum: float = 0.0) -> float:
    """The constant of ``settings/model_<name>.json``; the model must also be declared."""
    relative = f"settings/model_{name}.json"
    if name not in declared:
        raise InputError(f"{IN_FILE}:model propertiesThermo {name}",
                         f"property {name} is required (missing); add 'model propertiesThermo "
                         f"{name}' and {relative}")
    document = _read_json(folder, relative)
    if not isinstance(document, dict) or set(document) != {"properties"} \
            or not isinstance(document["properties"], dict):
        raise InputError(relative, "must be {\"properties\": {\"model\": \"const\", "
                                   "\"const_value\": <number>}}")
    properties = document["properties"]
    for key in properties:
        if key not in ("model", "const_value"):
            raise InputError(f"{relative}:properties.{key}", "unknown key; allowed: model, "
                                                             "const_value")
    if properties.get("model") != "const":
        raise InputError(f"{relative}:properties.model", f"got {properties.get('model')!r}; "
                                                         f"allowed: const")
    if "const_value" not in properties:
        raise InputError(f"{relative}:properties.const_value", "is required (missing)")
    value = properties["const_value"]
    field = f"{relative}:properties.const_value"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(field, f"must be a finite number, got {value!r}")
    strict = not name.endswith("TransferCoeff")
    if (value <= minimum) if strict else (value < minimum):
        raise InputError(field, f"must be {'>' if strict else '>='} {minimum:g}, got {value!r}")
    return float(value)


# ---------------------------------------------------------------------- writing
def time_folder_name(time: float) -> str:
    """ParScale's name of an output folder: ``sprintf("%.6f", time)`` (``2.000000``), at the
    exact output time (ParScale's own names drift, e.g. ``3.010000``, from summing its step)."""
    return f"{time:.6f}"


def time_value(time: float) -> str:
    """ParScale's ``"time"`` key: ``QString::setNum(time, 'g', 5)`` (a string, ``"2"``)."""
    return f"{time:.5g}"


class ParScaleWriter:
    """ParScale's layout, streamed: one time folder per output time, written as the solve
    reaches it, holding what ParScale writes there (``id.json``, ``<eq>.json`` = N node
    temperatures then the boundary value, ``<eq>Av.json``; ``<eq>Flux.json`` too with
    ``writeDebugContainers`` or ``extras``), each ``{"name", "time", "data": {"<id>": [...]}}``;
    ``<eq>.vol_avg`` where ``writeVolAvgProp`` is set; with ``extras`` also
    ``parscale_case.json`` (the native case the folder was mapped onto). Memory does not grow
    with the number of output times. With ``writeJSON: false`` no time folders are written (as
    in ParScale). The set is complete or absent (:class:`parscale.output.ResultSet`)."""

    def __init__(self, parscale_case: "ParScaleCase", output: str | Path | None = None, *,
                 overwrite: bool = False, extras: bool = False):
        self.case = parscale_case
        target = Path(output) if output is not None else parscale_case.folder
        in_place = target.resolve() == parscale_case.folder.resolve() \
            or is_parscale_case(target)
        self.result_set = ResultSet(target, in_place=in_place, overwrite=overwrite)
        self.extras = extras
        self.entries: list[str] = []
        self._prefixes = None  # jsonfast.Prefixes of the particle ids, made at the first write
        self._id_text = None
        self._fractions = None  # the phase fraction files' data, formatted at the first write
        self._weights = _shell_volumes(parscale_case.case.nodes)
        self._weights = self._weights / self._weights.sum()
        self.seconds = 0.0  # spent writing time folders during the solve

    @property
    def target(self) -> Path:
        return self.result_set.target

    def check(self) -> None:
        self.result_set.check()

    def begin(self, resume: bool = False) -> None:
        self.result_set.begin(resume=resume)
        if resume:
            self.entries = sorted(child.name for child in self.result_set.staging.iterdir()
                                  if child.is_dir() and child.name != "0")

    @staticmethod
    def _write_document(path: Path, name: str, time: float, table) -> None:
        with open(path, "wb") as stream:
            stream.write(f'{{\n"name": "{name}",\n"time": "{time_value(time)}",\n"data": {{\n'
                         .encode())
            stream.write(table)
            stream.write(b"\n}\n}\n")

    def _fraction_text(self) -> dict[str, bytes]:
        """The data of each written phase fraction file, formatted once: the fractions do not
        change in a heat-only run (``updatePhaseFraction`` is refused)."""
        if self._fractions is None:
            self._fractions = {stem: bytes(jsonfast.table(self._prefixes, table))
                               for stem, table in self.case.written_fractions.items()}
        return self._fractions

    def write(self, index: int, time: float, solver) -> None:
        """The output folder of ``time`` (called by :func:`parscale.case.simulate`)."""
        case, name = self.case, self.case.equation
        if not case.write_json:
            return
        begin = _time.perf_counter()
        folder_name = time_folder_name(time)
        temperature = solver.temperature  # nodes (or 1: lumped) x particles
        if temperature.shape[0] != case.case.nodes:
            temperature = np.repeat(temperature, case.case.nodes, axis=0)
        mean = solver.mean_temperature
        folder = self.result_set.staging / folder_name
        folder.mkdir(exist_ok=True)
        if self._prefixes is None:
            self._prefixes = jsonfast.Prefixes([f'"{key}": [' for key in case.particle_ids])
        if self._id_text is None:
            ids = np.array([[int(key)] for key in case.particle_ids], dtype=float)
            self._id_text = bytes(jsonfast.table(self._prefixes, ids))
        table = np.empty((case.case.count, case.case.nodes + 1))
        table[:, :-1] = temperature.T
        table[:, -1] = case.boundary_values
        write = lambda stem, text: self._write_document(  # noqa: E731
            folder / f"{stem}.json", stem, time, text)  # right away: buffers are reused
        write("id", self._id_text)
        write(name, jsonfast.table(self._prefixes, table))
        write(f"{name}Av", jsonfast.table(self._prefixes, mean[:, None]))
        for stem, text in self._fraction_text().items():
            write(stem, text)
        if case.write_debug or self.extras:
            rate = solver.surface_heat_rate + np.asarray(case.case.surface_data()["heat_rate"])
            write(f"{name}Flux", jsonfast.table(
                self._prefixes, np.broadcast_to(rate, (case.case.count,))[:, None]))
        if folder_name not in self.entries:
            self.entries.append(folder_name)
        self.seconds += _time.perf_counter() - begin

    def finish(self, result: Result) -> list[Path]:
        """Write the run-level files and move the set into place; returns the entries."""
        case, name = self.case, self.case.equation
        staging = self.result_set.staging
        entries = list(self.entries)
        if case.write_volume_average:
            # ParScale's "%g \t %g" lines: time, mean over the particles of the volume average,
            # every timeStep
            # (a run that stepped output to output recomputes them exactly, up to 1e5 lines)
            series = volume_average_series(case) \
                if result.steps < _steps(case.case) <= 100_000 else (result.series_time, np.mean(result.mean_temperature, axis=1))
            lines = [f"{t:g} \t {float(m):g} \n" for t, m in zip(*series)]
            (staging / f"{name}.vol_avg").write_text("".join(lines))
            entries.append(f"{name}.vol_avg")
        if self.extras:
            (staging / "parscale_case.json").write_text(json.dumps({
                "source": str(case.folder), "equation": name,
                "boundary_code": case.boundary_code, "particle_ids": list(case.particle_ids),
                "phase_fractions": {k: v.tolist() for k, v in case.phase_fractions.items()},
                "phase_properties": case.phase_properties,
                "case": case.case.to_dict(), "steps": result.steps,
                "wall_time_s": result.wall_time}, default=_plain, indent=1))
            entries.append("parscale_case.json")
        self.result_set.commit(entries, {"source": str(case.folder), "writer": "parscale",
                                         "layout": "ParScale-PUBLIC time folders"})
        return [self.target / entry for entry in sorted(entries)]


def _steps(case: Case) -> int:
    return max(1, math.ceil(case.end_time / case.time_step - 1e-9))


def volume_average_series(parscale_case: "ParScaleCase") -> tuple[np.ndarray, np.ndarray]:
    """(times k timeStep from 0 to the end, mean over the particles of the volume-averaged
    temperature) without the per-particle solve: the equations are linear and particles with
    the same radius, material and alpha share one operator, so each group's mean profile
    evolves as one particle with the group's mean initial profile and mean surface data. One
    representative per group, stepped at timeStep with the exponential integrator's exact
    propagator (the only integrator a run that stepped output to output has)."""
    case = parscale_case.case
    surface = case.surface_data()
    count = case.count
    alpha = np.broadcast_to(np.asarray(surface["heat_transfer_coefficient"], float), (count,))
    fluid = np.broadcast_to(np.asarray(surface["fluid_temperature"], float), (count,))
    heat = np.broadcast_to(np.asarray(surface["heat_rate"], float), (count,))
    keys = np.stack([case.radius, case.conductivity, case.density, case.heat_capacity, alpha])
    if all(float(np.ptp(row)) == 0.0 for row in keys):
        inverse = np.zeros(count, dtype=np.int64)
        unique = keys[:, :1]
    else:
        unique, inverse = np.unique(keys, axis=1, return_inverse=True)
        inverse = inverse.ravel()
    groups = unique.shape[1]
    weights = np.bincount(inverse, minlength=groups).astype(float)
    initial = np.asarray(case.initial_temperature, float)
    if initial.ndim == 1:
        initial = np.broadcast_to(initial, (case.nodes, count)) if case.scheme != "lumped" \
            else initial[None, :]
    means = np.stack([np.bincount(inverse, row, groups) for row in initial]) / weights
    particles = Particles.create(groups, *unique[:4])
    solver = ParticleHeatSolver(particles, nodes=case.nodes, scheme=case.scheme,
                                integrator=case.integrator,
                                initial_temperature=means if case.scheme != "lumped"
                                else means[0])
    group_surface = dict(heat_transfer_coefficient=unique[4],
                         fluid_temperature=np.bincount(inverse, fluid, groups) / weights,
                         heat_rate=np.bincount(inverse, heat, groups) / weights)
    steps = _steps(case)
    step = case.end_time / steps
    biot = group_surface["heat_transfer_coefficient"] * solver._radius_over_conductivity
    source = biot * group_surface["fluid_temperature"] \
        + group_surface["heat_rate"] * solver._inverse_flux_scale
    grid, integrator = solver.grid, solver.integrator
    mean_row = grid.heat_weights / grid.uniform_content  # mean = mean_row @ state (linear)
    values = np.zeros(steps + 1)
    m = grid.state_size
    for group in range(groups):
        # y_{k+1} = E y_k + e s with the exact step propagator of the group (exponential)
        propagator = integrator._propagator(float(step * solver._kappa[group]),
                                            float(biot[group]))
        matrix, offset = propagator[:m, :m], propagator[:m, m] * source[group]
        state = solver.state[:, group].copy()
        column = np.empty(steps + 1)
        column[0] = mean_row @ state
        for index in range(1, steps + 1):
            state = matrix @ state + offset
            column[index] = mean_row @ state
        values += weights[group] / count * column
    return case.end_time * np.arange(steps + 1) / steps, values


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(type(value).__name__)


def write_results(parscale_case: ParScaleCase, result: Result, output: str | Path, *,
                  overwrite: bool = True, extras: bool = False) -> list[Path]:
    """Write a finished ``result`` (with its profiles) in ParScale's layout under ``output``
    (non-streaming form of :class:`ParScaleWriter`, for results already in memory)."""
    writer = ParScaleWriter(parscale_case, output, overwrite=overwrite, extras=extras)
    writer.check()
    writer.begin()
    for index, time in enumerate(result.output_times):
        writer.write(index, float(time), _Snapshot(result, index, parscale_case))
    return writer.finish(result)


class _Snapshot:
    """What :meth:`ParScaleWriter.write` reads from a solver, taken from a stored result."""

    def __init__(self, result: Result, index: int, parscale_case: ParScaleCase):
        self.temperature = result.profiles[index]
        time = float(result.output_times[index])
        self.mean_temperature = result.mean_temperature[
            int(np.argmin(np.abs(result.series_time - time)))]
        self.surface_heat_rate = result.surface_heat_rate[index] - np.asarray(
            parscale_case.case.surface_data()["heat_rate"])


def run(folder: str | Path, output: str | Path | None = None,
        progress: Callable[[float, float, float], None] | None = None, *,
        overwrite: bool = False, extras: bool = False, **overrides
        ) -> tuple[ParScaleCase, Result, list[Path]]:
    """Read, run and write a ParScale folder (results go into the folder itself by default,
    as ParScale does; ``0/`` is never touched), streaming the output times."""
    parscale_case = load(folder, **overrides)
    writer = ParScaleWriter(parscale_case, output, overwrite=overwrite, extras=extras)
    writer.check()
    writer.begin()
    try:
        result = simulate(parscale_case.case, progress=progress, step_to_outputs=True,
                          on_output=writer.write, keep_profiles=False)
    except BaseException:
        writer.result_set.discard()
        raise
    return parscale_case, result, writer.finish(result)
