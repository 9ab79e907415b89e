"""A LIGGGHTS + ParScale case folder (ParScale's coupling mode), read and translated.

ParScale couples to a LIGGGHTS simulation through ``fix ID all couple/pascal ...`` in the user's
LIGGGHTS script and a ``pascal/`` folder beside it::

    CASE/in.liggghts                      the LIGGGHTS script (or the one named with --input)
    CASE/pascal/in.pascal                 particle_mesh, particle_data, coupling liggghts,
                                          model propertiesThermo ..., modelEqn 1DSpherical heat,
                                          control outputTimeStep/timeStep (no 'control run')
    CASE/pascal/settings/model_*.json     {"properties": {"model": "const", "const_value": x}}
    CASE/pascal/settings/coupling_liggghts.json   optional; pullEvery must be 1 (as ParScale)
    CASE/pascal/0/heat.json               {"data": {"<atom id>": [T_0 .. T_{N-1}, BC value]}}

Debian's LIGGGHTS 3.8 has neither ``couple/pascal`` nor ParScale. :func:`read_script` finds the
coupling fix and everything the exchange needs in the script; :func:`translate` writes the
script with each ``couple/pascal`` line replaced by the project's callback coupling (``fix ID
<empty group> external pf/callback n n``, :mod:`liggghts.callback`), every other command as
written. :func:`read_pascal` reads ``pascal/`` with the stand-alone reader's helpers
(:mod:`parscale.parscale_public`), in coupled mode.

What is exchanged (ParScale's names, ``coupling_model_liggghts.cpp``):

* from LIGGGHTS: the heat rate into each particle through its surface from LIGGGHTS (contact
  conduction of ``heat/gran/conduction``, walls with a ``temperature``, anything else that
  changes ``Temp``), from the ``Temp`` integration of the interval; per-atom properties the
  script declares with ``fix property/atom``: :data:`PULLED`;
* to LIGGGHTS: ``Temp`` = the surface temperature, and the per-atom properties :data:`PUSHED`.

A ``fix property/atom`` whose name ParScale would fill or read (it starts with ``heat`` or
``Temp``) but which is not in either list is refused, naming the script line.
"""
from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np

from parscale.errors import InputError
from parscale import parscale_public as public

#: LIGGGHTS-owned per-atom fields of heat/gran (never declared by the user for ParScale)
LIGGGHTS_OWNED = ("Temp", "heatFlux", "heatSource")
#: parscale -> LIGGGHTS, after each coupling step (name -> meaning)
PUSHED = {"heatAv": "volume-averaged temperature [K] (ParScale's heatAv)",
          "TempMin": "centre temperature, r = 0 [K] (ParScale pushes the first grid point)"}
#: LIGGGHTS -> parscale, read at each coupling step; values <= -1e6 mean 'not set' (ParScale)
PULLED = {"heatFluid": "fluid temperature T_f [K] of the particle (ParScale's <eq>Fluid)",
          "heatReset": "reset the whole profile to this temperature [K] (ParScale's <eq>Reset)",
          "heatTransCoeff": "heat transfer coefficient alpha [W/m2/K] of the particle (this "
                            "project's extension; ParScale reads alpha from "
                            "model_heatTransferCoeff.json only)"}
NOT_SET = -1.0e6
EMPTY_GROUP = "coupling_pascal_none"
DEFAULT_SCRIPT = "in.liggghts"
PASCAL = "pascal"
IN_PASCAL = "in.pascal"


class CaseError(InputError):
    """A bad coupled case: ``field`` names the file, line or key (exit 2 in the CLI)."""


@dataclasses.dataclass(frozen=True)
class Command:
    line: int  # first physical line of the command (1-based)
    text: str  # the command as written (continuations joined), comment stripped
    tokens: tuple[str, ...]


@dataclasses.dataclass
class DeckScript:
    """What the coupling needs to know about a LIGGGHTS script."""

    path: Path
    commands: list[Command]
    couple: Command | None  # the couple/pascal fix (one allowed)
    couple_every: int
    fix_id: str
    properties: dict[str, Command]  # property/atom name -> its declaring command
    heat_fix: Command | None  # heat/gran or heat/gran/conduction
    capacity_fix: str | None  # fix id of property/global thermalCapacity
    conductivity_fix: str | None
    timestep: float | None  # from a literal 'timestep' command, if any

    @property
    def pushed(self) -> list[str]:
        return [name for name in self.properties if name in PUSHED]

    @property
    def pulled(self) -> list[str]:
        return [name for name in self.properties if name in PULLED]


def _strip_comment(line: str) -> str:
    """LIGGGHTS' rule: '#' outside quotes starts a comment."""
    quote = None
    for index, char in enumerate(line):
        if char in "\"'":
            quote = None if quote == char else (char if quote is None else quote)
        elif char == "#" and quote is None:
            return line[:index]
    return line


def parse_commands(text: str) -> list[Command]:
    """The script's commands: comments stripped, '&' continuation lines joined."""
    commands, pending, first = [], "", 0
    for number, raw in enumerate(text.splitlines(), start=1):
        line = _strip_comment(raw).rstrip()
        if not pending:
            first = number
        if line.endswith("&"):
            pending += line[:-1] + " "
            continue
        line = (pending + line).strip()
        pending = ""
        if line:
            commands.append(Command(first, line, tuple(line.split())))
    if pending.strip():
        commands.append(Command(first, pending.strip(), tuple(pending.split())))
    return commands


def read_script(path: str | Path) -> DeckScript:
    """Find the coupling fix, the per-atom properties and the heat fixes of a script.

    Raises :class:`CaseError` naming ``script:line`` for a second couple/pascal fix, a
    couple/pascal option this project does not know, a group other than ``all``, a missing
    ``heat/gran`` fix (ParScale needs LIGGGHTS' ``Temp``) or an unsupported per-atom property.
    """
    path = Path(path)
    if not path.is_file():
        raise CaseError(str(path), "the LIGGGHTS script does not exist")
    commands = parse_commands(path.read_text(errors="replace"))
    name = path.name
    couple, every, fix_id = None, 1, ""
    properties: dict[str, Command] = {}
    heat_fix = capacity = conductivity = None
    timestep = None
    for command in commands:
        tokens = command.tokens
        where = f"{name}:{command.line}"
        if tokens[0] == "timestep" and len(tokens) >= 2:
            try:
                timestep = float(tokens[1])
            except ValueError:
                timestep = None
        if tokens[0] != "fix" or len(tokens) < 4:
            continue
        style = tokens[3]
        if style == "couple/pascal":
            if couple is not None:
                raise CaseError(where, f"a second couple/pascal fix (the first is at line "
                                       f"{couple.line}); allowed: one, as in ParScale")
            if tokens[2] != "all":
                raise CaseError(f"{where}:group", f"couple/pascal on group {tokens[2]!r}: "
                                                  f"ParScale couples every atom; allowed: all")
            every = _couple_options(tokens[4:], where)
            couple, fix_id = command, tokens[1]
        elif style in ("heat/gran", "heat/gran/conduction", "heat/gran/conduction/fast"):
            heat_fix = command
        elif style == "property/global" and len(tokens) >= 5:
            if tokens[4] == "thermalCapacity":
                capacity = tokens[1]
            elif tokens[4] == "thermalConductivity":
                conductivity = tokens[1]
        elif style == "property/atom" and len(tokens) >= 5:
            prop = tokens[4]
            if prop in PUSHED or prop in PULLED:
                if tokens[1] != prop:
                    raise CaseError(f"{where}:fix id", f"the fix of property {prop!r} must "
                                                       f"have the id {prop!r} (as ParScale "
                                                       f"finds it), got {tokens[1]!r}")
                if len(tokens) < 6 or tokens[5] != "scalar":
                    raise CaseError(f"{where}:{prop}", "must be a scalar property/atom")
                properties[prop] = command
            elif prop.startswith(("heat", "Temp")) and prop not in LIGGGHTS_OWNED:
                raise CaseError(f"{where}:{prop}", f"per-atom property {prop!r} is not "
                                                   f"supported by this coupling; supported: "
                                                   f"{', '.join([*PUSHED, *PULLED])} "
                                                   f"(and LIGGGHTS' own Temp, heatFlux)")
    if couple is not None and heat_fix is None:
        raise CaseError(f"{name}:{couple.line}", "couple/pascal needs LIGGGHTS' particle "
                                                 "temperature: add 'fix ID all heat/gran "
                                                 "initial_temperature T' (or "
                                                 "heat/gran/conduction) before it")
    if couple is not None and heat_fix.line > couple.line:
        raise CaseError(f"{name}:{heat_fix.line}", f"the heat/gran fix must come before "
                                                   f"couple/pascal (line {couple.line}), so "
                                                   f"that its contact heat is ready when "
                                                   f"the particles are coupled")
    if couple is not None and capacity is None:
        raise CaseError(name, "no 'fix ID all property/global thermalCapacity peratomtype "
                              "...': heat/gran needs it (and the coupling reads it)")
    return DeckScript(path, commands, couple, every, fix_id, properties, heat_fix, capacity,
                      conductivity, timestep)


def _couple_options(args, where: str) -> int:
    every, index = 1, 0
    while index < len(args):
        key = args[index]
        if key in ("couple_every", "reneighbor_at_least_every"):
            if index + 1 >= len(args):
                raise CaseError(f"{where}:{key}", "needs an integer")
            token = args[index + 1]
            if not re.fullmatch(r"\d+", token) or int(token) < 1:
                raise CaseError(f"{where}:{key}", f"must be an integer >= 1 written as a "
                                                  f"number (not a variable), got {token!r}")
            if key == "couple_every":
                every = int(token)
            index += 2
        elif key == "verbose":
            index += 1
        else:
            raise CaseError(f"{where}:{key}", "unknown couple/pascal option; allowed: "
                                              "couple_every N, reneighbor_at_least_every N "
                                              "(accepted, not needed: atoms are mapped by id), "
                                              "verbose")
    return every


def translated_lines(script: DeckScript, fix_id_callback: str | None = None) -> list[str]:
    """The script's commands with the couple/pascal fix replaced by the callback fix (two
    lines: the empty group, on which ``fix external`` adds no force, and the fix)."""
    lines = []
    for command in script.commands:
        if command is script.couple:
            n = script.couple_every
            lines.append(f"group {EMPTY_GROUP} subtract all all")
            lines.append(f"fix {fix_id_callback or script.fix_id} {EMPTY_GROUP} external "
                         f"pf/callback {n} {n}")
        else:
            lines.append(command.text)
    return lines


def preflight_lines(script: DeckScript) -> list[str]:
    """The script for LIGGGHTS' own syntax check in a child process: the coupling fix left
    out (the binary has no callback) and every run as 'run 0' (no stepping). After a run that
    follows an insertion fix (``fix ... insert/pack``, ``insert/stream``, ...) the check stops:
    with 'run 0' no atom is inserted, and a later command that needs the atoms (``velocity all
    set``, ``group ... region``) would be refused although the script is sound; errors there
    are named by the running deck's supervisor (``python -m coupling run``) instead."""
    lines, inserting = [], False
    for command in script.commands:
        if command is script.couple:
            continue
        tokens = command.tokens
        if tokens[0] == "fix" and len(tokens) > 3 and tokens[3].startswith("insert/"):
            inserting = True
        if tokens[0] == "run":
            lines.append("run 0")
            if inserting:
                break
            continue
        lines.append(command.text)
    return lines


# ---------------------------------------------------------------------- pascal/
@dataclasses.dataclass
class PascalSettings:
    """ParScale's side of a coupled case (pascal/), coupled mode."""

    folder: Path
    nodes: int
    number_particles: int
    number_particles_field: str
    equation: str
    boundary_code: int  # BC1: 2 convective, 0 Neumann (fixed heat rate)
    conductivity: float
    density: float
    heat_capacity: float
    heat_transfer_coefficient: float  # 0 for BC1 0
    output_step: float
    time_step: float | None
    write_volume_average: bool
    #: 0/heat.json: atom id -> (node temperatures, boundary value)
    initial: dict[int, tuple[np.ndarray, float]]
    #: 0/radius.json (optional): atom id -> radius [m], checked against LIGGGHTS' radius
    #: (:func:`radius_mismatches`); the radius used is LIGGGHTS'
    radius: dict[int, float] = dataclasses.field(default_factory=dict)

    @property
    def default_boundary_value(self) -> float | None:
        """The boundary value (T_f or heat rate) for atoms not in 0/heat.json: the common
        value of all listed particles, None when they differ."""
        values = {value for _, value in self.initial.values()}
        return values.pop() if len(values) == 1 else None


def read_pascal(case_dir: str | Path) -> PascalSettings:
    """Read CASE/pascal/ in coupled mode; every problem a :class:`CaseError` naming the file."""
    folder = Path(case_dir) / PASCAL
    if not folder.is_dir():
        raise CaseError(str(folder), "the LIGGGHTS script has couple/pascal but there is no "
                                     "pascal/ folder beside it (ParScale's case: in.pascal, "
                                     "settings/, 0/)")
    in_file = folder / IN_PASCAL
    if not in_file.is_file():
        raise CaseError(f"{PASCAL}/{IN_PASCAL}", "file is missing")
    found = _parse_in_pascal(in_file)
    declared, equation = found["models"], found["equation"]
    try:
        properties = {quantity: public._read_model(folder, f"{equation}{stem}_solid", declared)
                      for quantity, stem in (("conductivity", "ThermalConductivity"),
                                             ("density", "Density"),
                                             ("heat_capacity", "Capacity"))}
        alpha = 0.0
        if found["bc1"] == 2:
            alpha = public._read_model(folder, f"{equation}TransferCoeff", declared,
                                       minimum=0.0)
        for phase in ("gas", "liquid"):
            if (folder / "0" / f"{phase}PhaseFraction.json").is_file():
                raise CaseError(f"{PASCAL}/0/{phase}PhaseFraction.json",
                                "porous particles (phase fractions) are not supported in "
                                "coupled mode; remove the file for solid particles")
        coupling = public._read_json(folder, "settings/coupling_liggghts.json", required=False)
        if coupling is not None:
            every = (coupling.get("properties", {}) if isinstance(coupling, dict) else {}
                     ).get("pullEvery", 1)
            if every != 1:
                raise CaseError(f"{PASCAL}/settings/coupling_liggghts.json:properties.pullEvery",
                                f"got {every!r}; allowed: 1 (as ParScale; the coupling "
                                f"interval is couple_every of the LIGGGHTS fix)")
        initial = _read_initial(folder, equation, found["nodes"])
        radius = _read_radius(folder)
    except InputError as error:
        if isinstance(error, CaseError) or str(error.field).startswith(PASCAL):
            raise
        raise CaseError(f"{PASCAL}/{error.field}", str(error).split(": ", 1)[-1]) from None
    return PascalSettings(folder, found["nodes"], found["count"], found["count_field"],
                          equation, found["bc1"], properties["conductivity"],
                          properties["density"], properties["heat_capacity"], alpha,
                          found["output_step"], found.get("time_step"),
                          found["write_volume_average"], initial, radius)


def _parse_in_pascal(path: Path) -> dict:
    """in.pascal through parscale's one reader of ParScale's command file, in coupled mode."""
    try:
        return public._parse_in_file(path, coupling="liggghts", name=f"{PASCAL}/{IN_PASCAL}")
    except CaseError:
        raise
    except InputError as error:
        raise CaseError(error.field, str(error).split(": ", 1)[-1]) from None


def _read_initial(folder: Path, equation: str, nodes: int) -> dict:
    relative = f"0/{equation}.json"
    data = public._data_table(public._read_json(folder, relative), relative, equation)
    table = {}
    for key in public._particle_order(data, relative):
        values = public._values(data[key], f"{relative}:data.{key}", nodes + 1)
        ident = int(key)
        if ident < 0:
            raise CaseError(f"{PASCAL}/{relative}:data.{key}", "atom ids must be >= 0")
        if ident == 0:  # ParScale's unused slot 0 (LIGGGHTS atom ids start at 1)
            continue
        if np.any(values[:nodes] <= 0):
            raise CaseError(f"{PASCAL}/{relative}:data.{key}", "temperatures must be > 0 K")
        table[ident] = (values[:nodes].copy(), float(values[nodes]))
    return table


def _read_radius(folder: Path) -> dict[int, float]:
    """0/radius.json, as ParScale reads it ({"data": {"<id>": [R]}}, R > 0 m), if present.

    In coupled mode ParScale reads this file and then overwrites every radius with LIGGGHTS'
    at each coupling step (its radius container is "coupling_pull_push", "read_yes":
    ParScale-PUBLIC src/particle_data.cpp), so the radius of the intra-particle grid is
    LIGGGHTS' and the file's values have no effect there; ParScale's own tutorial
    (heatTransferBed_paScal) lists 1 m for every id beside 8 mm spheres. The file is therefore
    validated, and values that differ from LIGGGHTS' are reported (a warning and the summary's
    ``radius_json``), not refused: refusing would refuse ParScale's own cases.
    """
    relative = "0/radius.json"
    if not (folder / relative).is_file():
        return {}
    data = public._data_table(public._read_json(folder, relative), relative, "radius")
    table = {}
    for key in public._particle_order(data, relative):
        value = float(public._values(data[key], f"{relative}:data.{key}", 1)[0])
        ident = int(key)
        if ident < 0:
            raise CaseError(f"{PASCAL}/{relative}:data.{key}", "atom ids must be >= 0")
        if value <= 0:
            raise CaseError(f"{PASCAL}/{relative}:data.{key}", f"radius must be > 0 m, got "
                                                               f"{value!r}")
        if ident:  # slot 0: ParScale's unused slot, as in 0/heat.json
            table[ident] = value
    return table


#: relative difference above which 0/radius.json and LIGGGHTS' radius count as different
RADIUS_TOLERANCE = 1e-6


def radius_mismatches(settings: PascalSettings, ids: np.ndarray, radius: np.ndarray
                      ) -> list[tuple[int, float, float]]:
    """(id, radius in 0/radius.json, LIGGGHTS' radius) for the atoms ``ids`` whose listed
    radius differs from LIGGGHTS' ``radius`` by more than :data:`RADIUS_TOLERANCE`."""
    found = []
    for ident, actual in zip(np.asarray(ids).tolist(), np.asarray(radius).tolist()):
        listed = settings.radius.get(int(ident))
        if listed is not None and abs(listed - actual) > RADIUS_TOLERANCE * actual:
            found.append((int(ident), listed, float(actual)))
    return found


def check_atom_count(settings: PascalSettings, atoms: int, step: int) -> None:
    """ParScale holds number_particles slots. Its own tutorials give either the particle count
    or one more (LIGGGHTS ids start at 1, slot 0 is unused): both are accepted here, i.e. any
    number_particles >= the atoms present."""
    if atoms > settings.number_particles:
        raise CaseError(settings.number_particles_field,
                        f"= {settings.number_particles}, but LIGGGHTS has {atoms} atoms at step "
                        f"{step}; allowed: number_particles >= the largest number of atoms in "
                        f"the run (ParScale's cases give the particle count + 1, which is "
                        f"accepted too)")


def output_due(time: float, output_step: float, written: int) -> bool:
    """The next output (number ``written`` + 1) is due at ``time``."""
    return time >= (written + 1) * output_step * (1 - 1e-9)


def finite(value) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


class PascalBoundary:
    """The surface condition of ``pascal/`` (``modelEqn ... BC1``) as a fluid model of the
    coupling loop (:class:`coupling.fluid_exchange.FluidExchange`), for the atoms of a LIGGGHTS
    ``script``:

    * BC1 2 (convective): alpha from model_heatTransferCoeff.json (or the atom's
      ``heatTransCoeff`` where the script declares it and sets it), T_f from 0/heat.json's
      boundary value by id (or the atom's ``heatFluid``, set);
    * BC1 0 (Neumann): no exchange with a fluid; :meth:`heat_rate` gives the listed heat rate
      [W] of each atom, which the particle step adds to its surface.

    Atoms not listed in 0/heat.json take the value all listed ones share; where those differ
    an unlisted atom is refused (:class:`CaseError` naming the id), unless heatFluid gives it."""

    fields = ("ids",)
    #: the box is not needed (the coupling loop skips reading it)
    needs_geometry = False

    def __init__(self, settings: PascalSettings, script: DeckScript):
        self.code = settings.boundary_code
        self.alpha = settings.heat_transfer_coefficient
        self.per_id = {i: v for i, (_, v) in settings.initial.items()}
        self.default = settings.default_boundary_value
        self._fluid_declared = script.properties.get("heatFluid") is not None
        self._cache: tuple[np.ndarray, np.ndarray] | None = None

    def values(self, ids: np.ndarray) -> np.ndarray:
        """The boundary value (T_f [K] or heat rate [W]) of every row of ``ids``."""
        cached = self._cache
        if cached is not None and (cached[0] is ids or (
                cached[0].size == ids.size and np.array_equal(cached[0], ids))):
            return cached[1]
        values = np.empty(ids.size)
        for row, ident in enumerate(ids.tolist()):
            value = self.per_id.get(int(ident), self.default)
            if value is None:
                if self._fluid_declared and self.code == 2:
                    value = np.nan  # must come from heatFluid
                else:
                    raise CaseError(f"{PASCAL}/0/heat.json",
                                    f"atom id {ident} is not listed and the listed "
                                    f"boundary values differ, so it has no "
                                    f"{'fluid temperature' if self.code == 2 else 'heat rate'}"
                                    f"; list it, or give all particles one value, or define "
                                    f"fix property/atom heatFluid")
            values[row] = value
        self._cache = (ids if not ids.flags.writeable else np.array(ids), values)
        return values

    def __repr__(self) -> str:
        return (f"PascalBoundary(BC1 {self.code}, heat_transfer_coefficient={self.alpha!r}, "
                f"{len(self.per_id)} atoms listed)")

    def heat_transfer(self, particles):
        """(alpha, T_f) per row; (0, 300 K) under BC1 0, whose heat is :meth:`heat_rate`."""
        if self.code != 2:
            return 0.0, 300.0
        values = self.values(particles.ids)
        alpha, per_atom = self.alpha, particles.property("heatTransCoeff")
        if per_atom is not None:
            alpha = np.where(per_atom > NOT_SET, per_atom, self.alpha)
        fluid = particles.property("heatFluid")
        return alpha, values if fluid is None else np.where(fluid > NOT_SET, fluid, values)

    def heat_rate(self, particles) -> np.ndarray | None:
        """The fixed heat rate [W] per row under BC1 0 (None under BC1 2)."""
        return None if self.code == 2 else self.values(particles.ids)
