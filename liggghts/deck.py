"""Input decks for the sheared bed, rendered from a :class:`~liggghts.case.ShearedBedCase`.

The deck text comes from ``templates/sheared_bed.in`` (``string.Template``); the particle
positions from :func:`initial_packing`: two rough wall layers (square lattices of touching
spheres, types 2 and 3) and between them exactly ``bed_particle_count`` bed spheres (type 1),
amorphous by default (random insertion + soft-sphere energy minimisation,
:mod:`pyutils.sphere_packing`; ``start = "lattice"``: shifted square-lattice planes with random
vacancies, which stay crystalline under slow shear). The bed starts
with the linear shear velocity profile and the expected steady temperature profile
(cost_estimates.md: starting from it leaves only the fast local transients to wait for).
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from string import Template

import numpy as np

from liggghts.case import ShearedBedCase
from pyutils.bed_analytical import fin_profile
from pyutils.io import write_text_atomic
from pyutils.sphere_packing import random_packing
from pyutils.validation import choice

TYPE_BED, TYPE_WALL_BOTTOM, TYPE_WALL_TOP = 1, 2, 3
TEMPLATES = Path(__file__).resolve().parent / "templates"


@dataclasses.dataclass
class Packing:
    """Initial state, rows ordered by atom id (id = row + 1)."""

    positions: np.ndarray  # (n, 3) [m]
    velocities: np.ndarray  # (n, 3) [m s-1]
    types: np.ndarray  # (n,) 1 bed, 2 bottom wall, 3 top wall
    temperatures: np.ndarray  # (n,) [K]

    @property
    def count(self) -> int:
        return len(self.types)


def _wall_layer(case: ShearedBedCase, y: float, rng: np.random.Generator) -> np.ndarray:
    """A rough wall: square lattice (spacing <= wall_spacing_ratio d_p < d_p, so no sphere can
    pass: the widest hole in projection is (sqrt 2 - 1) x spacing) with random y offsets."""
    nx, nz = case.wall_lattice
    ix, iz = np.meshgrid(np.arange(nx), np.arange(nz), indexing="ij")
    jitter = case.wall_roughness * case.particle_diameter * rng.uniform(-1.0, 1.0, ix.size)
    return np.column_stack([(ix.ravel() + 0.5) * case.box_length / nx, y + jitter,
                            (iz.ravel() + 0.5) * case.box_width / nz])


def initial_temperature(case: ShearedBedCase, y: np.ndarray) -> np.ndarray:
    """T(y) to start from: A/C at T_top/T_bot, B linear, fin (Eq. 36) or uniform at T_f."""
    low, high = case.region_b_bounds
    y = np.asarray(y, dtype=float)
    if case.initial_profile == "uniform":
        inside = np.full(y.shape, case.fluid_temperature)
    elif case.initial_profile == "linear":
        inside = case.temperature_bottom + (case.temperature_top - case.temperature_bottom) * (
            (y - low) / (high - low))
    else:
        y_star = (np.clip(y, low, high) - low) / case.particle_diameter
        theta = fin_profile(y_star, case.biot, case.initial_morphology,
                            case.region_b_height / case.particle_diameter,
                            case.temperature_bottom - case.fluid_temperature,
                            case.temperature_top - case.fluid_temperature)
        inside = case.fluid_temperature + theta
    return np.where(y >= high, case.temperature_top,
                    np.where(y <= low, case.temperature_bottom, inside))


def _lattice_bed(case: ShearedBedCase, rng: np.random.Generator) -> np.ndarray:
    """``start = "lattice"``: stacked square-lattice planes (neighbours shifted by half a cell)
    with random vacancies. Crystalline: at gamma_dot <= 1e-2 it stays a crystal under shear
    (Q6 0.52, /work/shared/notes/bed_structure.md); kept for comparison only."""
    d = case.particle_diameter
    nx, nz = case.length_ratio, case.width_ratio
    spacing_x, spacing_z = case.box_length / nx, case.box_width / nz  # = d
    # neighbouring planes are shifted by half a cell: distance^2 = (sx/2)^2+(sz/2)^2+sy^2 >= d^2
    min_plane_gap = math.sqrt(max(d * d - 0.25 * (spacing_x ** 2 + spacing_z ** 2),
                                  0.25 * d * d)) * 1.001
    clearance = d * (1.001 + case.wall_roughness)  # no start overlap with a raised wall sphere
    first = case.bottom_wall_centre + clearance
    last = case.top_wall_centre - clearance
    planes = int(math.floor((last - first) / min_plane_gap)) + 1
    gap = (last - first) / (planes - 1)
    sites = []
    for plane in range(planes):
        shift = 0.5 if plane % 2 else 0.0
        ix, iz = np.meshgrid(np.arange(nx), np.arange(nz), indexing="ij")
        sites.append(np.column_stack([(ix.ravel() + 0.25 + shift) * spacing_x,
                                      np.full(ix.size, first + plane * gap),
                                      (iz.ravel() + 0.25 + shift) * spacing_z]))
    sites = np.concatenate(sites)
    wanted = case.bed_particle_count
    if len(sites) < wanted:
        raise ValueError(f"volume_fraction = {case.volume_fraction} needs {wanted} spheres but "
                         f"the start lattice holds {len(sites)}; allowed range [0.30, 0.64]")
    return sites[np.sort(rng.choice(len(sites), size=wanted, replace=False))]


def _amorphous_bed(case: ShearedBedCase, rng: np.random.Generator, walls: np.ndarray | None,
                   y_range: tuple[float, float]) -> np.ndarray:
    """``start = "amorphous"``: random insertion, then soft-sphere energy minimisation
    (:func:`pyutils.sphere_packing.random_packing`) in the case's own box; ``walls`` (fixed
    spheres) None means a box periodic in y too (Lees-Edwards)."""
    box = (case.box_length, case.box_height if walls is not None else y_range[1] - y_range[0],
           case.box_width)
    if walls is None:  # periodic in y: pack in [0, H), shift to the box's y range
        result = random_packing(case.bed_particle_count, box, case.particle_diameter, rng)
        positions = result.positions.copy()
        positions[:, 1] += y_range[0]
        return positions
    result = random_packing(case.bed_particle_count, box, case.particle_diameter, rng,
                            periodic=(True, False, True), y_range=y_range, fixed=walls)
    return result.positions


def initial_packing(case: ShearedBedCase, *, boundary: str = "walls") -> Packing:
    """The start state of the bed, seeded by ``case.seed`` (the same case gives the same
    packing, bit for bit).

    ``boundary = "walls"`` (LIGGGHTS, :mod:`liggghts.bed`): the two rough wall layers (types 2,
    3) and between them ``bed_particle_count`` bed spheres (type 1); ``"periodic"``
    (Lees-Edwards, :mod:`liggghts.lammps_bed`): the bed spheres alone in the box periodic in y
    too (y in the box of ``lammps_bed._box``: the wall bed's interior, height H). Bed spheres
    as ``case.start`` says: "amorphous" (default; random insertion + overlap minimisation,
    Q6 ~ 0.05) or "lattice". Velocities: the linear shear profile u_x = gamma (y - y_mid) plus
    small random ones; temperatures: :func:`initial_temperature`.
    """
    choice("boundary", boundary, ("walls", "periodic"))
    d = case.particle_diameter
    rng = np.random.default_rng(case.seed)
    wall_rng = np.random.default_rng([case.seed, 2])  # separate stream: the bed is unchanged
    if boundary == "walls":
        bottom = _wall_layer(case, case.bottom_wall_centre, wall_rng)
        top = _wall_layer(case, case.top_wall_centre, wall_rng)
        walls = np.concatenate([bottom, top])
        # centres at least d/2 inside the wall layers' centres: no sphere starts behind a wall
        y_range = (case.bottom_wall_centre + 0.5 * d, case.top_wall_centre - 0.5 * d)
    else:
        bottom = top = walls = np.zeros((0, 3))
        low = case.bottom_wall_centre + 0.5 * d  # = liggghts.lammps_bed._box(case)
        y_range = (low, low + case.bed_height)
    if case.start == "lattice":
        bed = _lattice_bed(case, rng)
    else:
        bed = _amorphous_bed(case, rng, walls if boundary == "walls" else None, y_range)
    positions = np.concatenate([bed, bottom, top])
    types = np.concatenate([np.full(len(bed), TYPE_BED), np.full(len(bottom), TYPE_WALL_BOTTOM),
                            np.full(len(top), TYPE_WALL_TOP)])
    y_mid = 0.5 * (case.bottom_wall_centre + case.top_wall_centre)
    velocities = np.zeros_like(positions)
    velocities[:, 0] = case.shear_rate * (positions[:, 1] - y_mid)
    velocities[types == TYPE_WALL_BOTTOM, 0] = -case.wall_speed
    velocities[types == TYPE_WALL_TOP, 0] = case.wall_speed
    # small random velocities (they broke the lattice's symmetry)
    velocities[types == TYPE_BED] += 0.05 * case.shear_rate * d * rng.standard_normal(
        (len(bed), 3))
    return Packing(positions, velocities, types, initial_temperature(case, positions[:, 1]))


def data_file_text(case: ShearedBedCase, packing: Packing) -> str:
    """LIGGGHTS ``read_data`` file (atom_style granular: id type diameter density x y z)."""
    d, rho = case.particle_diameter, case.particle_density
    lines = ["LIGGGHTS data file: sheared bed generated by liggghts.deck", "",
             f"{packing.count} atoms", "3 atom types", "",
             f"0 {case.box_length!r} xlo xhi", f"0 {case.box_height!r} ylo yhi",
             f"0 {case.box_width!r} zlo zhi", "", "Atoms", ""]
    for index, (position, kind) in enumerate(zip(packing.positions.tolist(),
                                                 packing.types.tolist()), start=1):
        lines.append(f"{index} {kind} {d!r} {rho!r} {position[0]!r} {position[1]!r} "
                     f"{position[2]!r}")
    lines += ["", "Velocities", ""]
    for index, velocity in enumerate(packing.velocities.tolist(), start=1):
        lines.append(f"{index} {velocity[0]!r} {velocity[1]!r} {velocity[2]!r} 0 0 0")
    return "\n".join(lines) + "\n"


def deck_text(case: ShearedBedCase, data_file: str = "atoms.data", *, heat: bool = True,
              thermo_every: int = 1000, before_heat: tuple[str, ...] = ()) -> str:
    """The LIGGGHTS input for ``case`` (no ``run``: the driver runs it); ``before_heat``:
    lines just before the heat fix (a coupling's fix that must come before it)."""
    template = Template((TEMPLATES / "sheared_bed.in").read_text())
    heat_fix = (f"fix heat all heat/gran/conduction initial_temperature "
                f"{case.fluid_temperature!r}" if heat else "# heat transfer switched off")
    heat_fix = "\n".join([*before_heat, heat_fix])
    summary = ", ".join(f"{key}={value}" for key, value in case.to_dict().items())
    return template.substitute(
        case_summary=summary, data_file=data_file, skin=repr(0.2 * case.particle_diameter),
        youngs=repr(case.youngs_modulus), poisson=repr(case.poisson_ratio),
        restitution9=" ".join([repr(case.restitution)] * 9),
        friction9=" ".join([repr(case.friction)] * 9),
        char_velocity=repr(case.characteristic_velocity), time_step=repr(case.time_step),
        conductivity=repr(case.thermal_conductivity), capacity=repr(case.heat_capacity),
        heat_fix=heat_fix, wall_speed=repr(case.wall_speed), thermo_every=int(thermo_every))


def render_deck(case: ShearedBedCase, directory: str | Path, *, heat: bool = True,
                thermo_every: int = 1000,
                before_heat: tuple[str, ...] = ()) -> tuple[Path, Packing]:
    """Write ``in.sheared_bed`` and ``atoms.data`` into ``directory``; return the deck path
    and the initial packing (whose temperatures the driver writes after ``run 0``)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    packing = initial_packing(case)
    write_text_atomic(directory / "atoms.data", data_file_text(case, packing))
    deck = write_text_atomic(directory / "in.sheared_bed",
                             deck_text(case, "atoms.data", heat=heat, thermo_every=thermo_every,
                                       before_heat=before_heat))
    return deck, packing
