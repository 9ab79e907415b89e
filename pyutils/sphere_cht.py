"""Single-sphere conjugate heat transfer with OpenFOAM: generate, run, post-process.

The scene of the paper's Sect. 3.2 (Figs. 2-3, Table 3): a sphere of diameter d_p, initially at
theta = 1, cools in a uniform stream at theta = 0 entering with Reynolds number Re. The case is
an axisymmetric wedge (see openfoam_cases/sphere_cht/README.md for why that suffices, measured
against the 3-D quarter domain that ``geometry="3d"`` generates from the same templates), generated
from :class:`SphereChtParameters` by copying the templates of ``openfoam_cases/sphere_cht`` and
rewriting their dictionaries with PyFoam; ``./Allrun`` in the generated folder runs it.

Units: SI, scaled so that d_p = 1 m, U_inf = 1 m/s and rho_f = 1 kg/m^3. Then the dynamic
viscosity is mu = 1/Re, the fluid conductivity lambda_f = mu Cp_f / Pr and the particle's
lambda_p = (lambda_p/lambda_f) lambda_f; temperatures are T = 300 K + 100 K theta (positive
kelvin, as the thermophysical models need). The particle's thermal diffusivity (paper Eq. 7) is
a_p = lambda_p / (rho_p Cp_p), and the Fourier number Fo = a_p t / R^2 with R = d_p/2, the
convention of :func:`pyutils.analytical.sphere_cooling_mean_theta`.

Derived quantities follow the paper: Bi = alpha d_p / lambda_p (Eq. 21) and
Nu = alpha d_p / lambda_f, so Bi = Nu lambda_f / lambda_p.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import shutil
from pathlib import Path

import numpy as np

from pyutils.cli import main_wrapper

#: The case templates under version control.
TEMPLATE = Path(__file__).resolve().parent.parent / "openfoam_cases" / "sphere_cht"
#: The shell helpers every case sources (replace the missing RunFunctions).
CASE_TOOLS = TEMPLATE.parent / "tools"

#: Scales of the generated case (SI): d_p = 1 m, U_inf = 1 m/s, rho_f = 1 kg/m^3.
DIAMETER = 1.0
VELOCITY = 1.0
FLUID_DENSITY = 1.0
#: Fluid heat capacity [J/(kg K)]: large, so that the kinetic-energy terms of chtMultiRegionFoam's
#: energy equation are negligible (Eckert number U^2/(Cp dT) = 1e-5).
FLUID_HEAT_CAPACITY = 1000.0
#: The meshes generate_case can make.
GEOMETRIES = ("wedge", "3d")
#: theta = (T - REFERENCE_TEMPERATURE) / TEMPERATURE_SCALE.
REFERENCE_TEMPERATURE = 300.0
TEMPERATURE_SCALE = 100.0


def _default_domain(reynolds: float) -> tuple[float, float, float]:
    """(lateral radius, upstream length, downstream length) in diameters: Stokes-like flow at
    low Re disturbs the stream (and the thermal field diffuses) much further out."""
    if reynolds <= 2:
        return 16.0, 16.0, 32.0
    if reynolds <= 20:
        return 8.0, 8.0, 16.0
    return 5.0, 5.0, 12.0


@dataclasses.dataclass(frozen=True)
class SphereChtParameters:
    """Everything that defines one single-sphere conjugate heat-transfer case.

    Attributes
    ----------
    reynolds : Re = U_inf d_p / nu_f [-], 0.1 .. 300 (steady axisymmetric wake up to Re ~ 210)
    prandtl : Pr = nu_f / a_f [-], 0.1 .. 100
    conductivity_ratio : lambda_p / lambda_f [-], 0.01 .. 1e4
    heat_capacity_ratio : rho_p Cp_p / (rho_f Cp_f) [-], 1 .. 1e6. The 1-D model with a
        constant heat transfer coefficient assumes the fluid adapts quasi-steadily, i.e. fluid
        diffusion faster than solid diffusion: heat_capacity_ratio >> conductivity_ratio; gas-solid
        systems have ~1e3.
    fourier_end : end of the run in Fo = a_p t / R^2 [-], 1e-3 .. 20
    fourier_step : time step in Fo [-], 1e-5 .. 0.05
    write_fourier : interval between field writes in Fo [-] (pictures, VTK)
    mesh_level : 1, 2, 3, ... each level refines every direction by sqrt(2)
    domain_radius, upstream_length, downstream_length : domain in diameters (lateral slip wall
        radius, inlet to sphere centre, sphere centre to outlet); None picks a default for Re
    wedge_angle : opening angle of the axisymmetric wedge [degree], 1 .. 10 (wedge only)
    geometry : "wedge" (axisymmetric, one cell thick) or "3d" (a quarter of the 3-D domain,
        y >= 0 and z >= 0, with two symmetry planes: a cubed-sphere O-grid of the same
        meridional and matching azimuthal resolution, see :func:`blockmesh_entries_3d`)
    outer_correctors : chtMultiRegionFoam's region-coupling iterations per step, 1 .. 200;
        None picks :func:`default_outer_correctors` (enough for an interface heat-flux mismatch
        below :data:`COUPLING_TOLERANCE` at the estimated contraction rate). Each iteration
        cuts the fluid/solid interface-flux mismatch by a factor c that falls with refinement
        and with the conductivity ratio (measured: 3.9 / 2.9 / 2.2 at levels 1 / 2 / 3 for
        Re = 10, lambda_p/lambda_f = 7; 1.72 / 1.49 / 1.31 for Re = 100, Pr = 4.3,
        lambda_p/lambda_f = 1.37). :func:`run_generated_case` measures the mismatch and c of
        every run and reruns with more iterations when the mismatch is above the tolerance.
    """

    reynolds: float = 10.0
    prandtl: float = 0.7
    conductivity_ratio: float = 7.0
    heat_capacity_ratio: float = 1000.0
    fourier_end: float = 1.0
    fourier_step: float = 0.0025
    write_fourier: float = 0.25
    mesh_level: int = 1
    domain_radius: float | None = None
    upstream_length: float | None = None
    downstream_length: float | None = None
    wedge_angle: float = 5.0
    outer_correctors: int | None = None
    geometry: str = "wedge"

    #: field -> (lowest, highest) allowed value, checked by validate()
    RANGES = {
        "reynolds": (0.1, 300.0),
        "prandtl": (0.1, 100.0),
        "conductivity_ratio": (0.01, 1e4),
        "heat_capacity_ratio": (1.0, 1e6),
        "fourier_end": (1e-3, 20.0),
        "fourier_step": (1e-5, 0.05),
        "write_fourier": (1e-4, 20.0),
        "mesh_level": (1, 6),
        "domain_radius": (2.0, 200.0),
        "upstream_length": (2.0, 200.0),
        "downstream_length": (2.0, 400.0),
        "wedge_angle": (1.0, 10.0),
        "outer_correctors": (1, 200),
    }

    def __post_init__(self):
        self.validate()
        lateral, upstream, downstream = _default_domain(self.reynolds)
        for name, default in (("domain_radius", lateral), ("upstream_length", upstream),
                              ("downstream_length", downstream)):
            if getattr(self, name) is None:
                object.__setattr__(self, name, default)
        if self.outer_correctors is None:
            object.__setattr__(self, "outer_correctors", default_outer_correctors(self))

    def validate(self) -> None:
        """Raise ValueError naming the first field outside its allowed range."""
        if self.geometry not in GEOMETRIES:
            raise ValueError(f"geometry must be one of {GEOMETRIES}, got {self.geometry!r}")
        for name, (low, high) in self.RANGES.items():
            value = getattr(self, name)
            if value is None and name in ("domain_radius", "upstream_length", "downstream_length",
                                          "outer_correctors"):
                continue
            if name in ("mesh_level", "outer_correctors") and (isinstance(value, bool) or not isinstance(value, (int, np.integer))):
                raise ValueError(f"{name} must be an integer in [{low}, {high}], got {value!r}")
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a number in [{low}, {high}], got {value!r}") from None
            if not (math.isfinite(number) and low <= number <= high):
                raise ValueError(f"{name} must be in [{low}, {high}], got {value!r}")
        if self.fourier_step > self.fourier_end:
            raise ValueError(f"fourier_step must be <= fourier_end ({self.fourier_end}), "
                             f"got {self.fourier_step}")

    # ----- derived physical properties (SI) -------------------------------------------------
    @property
    def fluid_viscosity(self) -> float:
        """mu_f = rho_f U_inf d_p / Re [Pa s]."""
        return FLUID_DENSITY * VELOCITY * DIAMETER / self.reynolds

    @property
    def fluid_conductivity(self) -> float:
        """lambda_f = mu_f Cp_f / Pr [W/(m K)]."""
        return self.fluid_viscosity * FLUID_HEAT_CAPACITY / self.prandtl

    @property
    def particle_conductivity(self) -> float:
        """lambda_p [W/(m K)]."""
        return self.conductivity_ratio * self.fluid_conductivity

    @property
    def particle_density(self) -> float:
        """rho_p [kg/m^3] with Cp_p = Cp_f: rho_p Cp_p = heat_capacity_ratio rho_f Cp_f."""
        return self.heat_capacity_ratio * FLUID_DENSITY

    @property
    def particle_diffusivity(self) -> float:
        """a_p = lambda_p / (rho_p Cp_p) [m^2/s], paper Eq. 7."""
        return self.particle_conductivity / (self.particle_density * FLUID_HEAT_CAPACITY)

    def time_from_fourier(self, fourier):
        """t = Fo R^2 / a_p [s]."""
        return np.asarray(fourier) * (DIAMETER / 2) ** 2 / self.particle_diffusivity

    def fourier_from_time(self, time):
        """Fo = a_p t / R^2 [-]."""
        return np.asarray(time) * self.particle_diffusivity / (DIAMETER / 2) ** 2

    def biot_from_nusselt(self, nusselt):
        """Bi = alpha d_p / lambda_p = Nu lambda_f / lambda_p (paper Eq. 21)."""
        return np.asarray(nusselt) / self.conductivity_ratio

    def label(self) -> str:
        """A short folder name, e.g. ``re10_pr0.7_k7_l1``."""
        text = (f"re{self.reynolds:g}_pr{self.prandtl:g}_k{self.conductivity_ratio:g}"
                f"_l{self.mesh_level}")
        defaults = _default_domain(self.reynolds)
        if (self.domain_radius, self.upstream_length, self.downstream_length) != defaults:
            text += f"_dom{self.domain_radius:g}-{self.upstream_length:g}-{self.downstream_length:g}"
        if self.geometry != "wedge":
            text += f"_{self.geometry}"
        return text

    @property
    def sector_factor(self) -> float:
        """Full sphere / meshed part: 360 / wedge angle, or 4 for the 3-D quarter."""
        return 4.0 if self.geometry == "3d" else 360.0 / self.wedge_angle

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


# ----- fluid/solid coupling iterations -------------------------------------------------------
#: Largest accepted per-step mismatch between the interface heat rate the fluid receives and the
#: one the solid gives off, |Q_f - Q_s| / |Q_s| (it bounds the energy-balance error, whose
#: target is 0.5 %, and the bias the lagging coupling puts on Nu).
COUPLING_TOLERANCE = 1e-4


def estimated_contraction(parameters: "SphereChtParameters") -> float:
    """The factor by which one outer (region-coupling) iteration of chtMultiRegionFoam is
    expected to cut the interface heat-flux mismatch: an empirical fit of the rates measured on
    this platform (v1912, Re = 1 ... 100, Pr = 0.7 and 4.3, lambda_p/lambda_f = 7 and 1.37,
    mesh levels 1-3; the fit stays below every measured rate).

    c - 1 = max(0.7, 2.8 min(1, beta / 3.1)^0.62) f^-1.3, with beta = (lambda_p / d_s) /
    (lambda_f / d_f) the conductance ratio of the first solid and fluid cells at the interface
    and f = sqrt(2)^(level - 1) the refinement factor; times 0.7 for the 3-D geometry.
    """
    counts = mesh_counts(parameters)
    cells, grading = counts["solid_radial"], counts["solid_grading"]
    ratio = grading ** (1.0 / (cells - 1)) if cells > 1 else 1.0
    solid_first = 0.25 * (ratio - 1.0) / (ratio**cells - 1.0) if ratio > 1 else 0.25 / cells
    beta = parameters.conductivity_ratio * counts["wall_cell"] / solid_first
    factor = math.sqrt(2.0) ** (int(parameters.mesh_level) - 1)
    # the 3-D quarter's cells couple to more neighbours: measured 3.18 against the wedge's 3.9
    # (Re = 10, level 1)
    geometry = 0.7 if parameters.geometry == "3d" else 1.0
    return 1.0 + geometry * max(0.7, 2.8 * min(1.0, beta / 3.1) ** 0.62) * factor**-1.3


def default_outer_correctors(parameters: "SphereChtParameters",
                             tolerance: float = COUPLING_TOLERANCE) -> int:
    """nOuterCorrectors for an interface-flux mismatch below ``tolerance`` in every step: the
    mismatch after n iterations is at most about c^-(n - 1) (measured: the first iteration
    leaves ~0.5-1 of the step's change), so n = 1 + ceil(ln(1/tolerance) / ln c)."""
    contraction = estimated_contraction(parameters)
    count = 1 + math.ceil(math.log(1.0 / tolerance) / math.log(contraction))
    return int(min(200, max(4, count)))


_REGION_LINE = re.compile(r"^Solving for (fluid|solid) region (\S+)", re.MULTILINE)


def coupling_contraction(log_text: str, samples: int = 5) -> float | None:
    """The measured factor per outer iteration by which the solid's energy equation's initial
    residual falls within a time step (the rate the interface coupling converges at), as the
    median over a few time steps of the geometric mean of successive ratios; None when the log
    has too few outer iterations (or only round-off residuals) to tell."""
    steps = re.split(r"^Time = \S+\s*$", log_text, flags=re.MULTILINE)[1:]
    if not steps:
        return None
    chosen = sorted({0, 1, len(steps) // 4, len(steps) // 2, len(steps) - 1})[:samples]
    rates = []
    for index in chosen:
        text = steps[index]
        values = []
        for block in re.split(r"^(?=Solving for (?:fluid|solid) region)", text,
                              flags=re.MULTILINE):
            region = _REGION_LINE.match(block)
            if region and region.group(1) == "solid":
                match = re.search(r"Solving for h, Initial residual = (\S+),", block)
                if match:
                    values.append(float(match.group(1)))
        values = [value for value in values[1:] if value > 1e-9]  # the first is the step's change
        if len(values) >= 3:
            ratios = np.array(values[:-1]) / np.array(values[1:])
            rates.append(float(np.exp(np.mean(np.log(ratios)))))
    return float(np.median(rates)) if rates else None


def interface_mismatch(series: dict) -> float:
    """max over the steps of |Q_fluid - Q_solid| / |Q_solid| at the sphere surface."""
    solid = np.abs(np.asarray(series["heat_rate"]))
    fluid = np.abs(np.asarray(series["fluid_heat_rate"]))
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.abs(fluid - solid) / solid
    relative = relative[np.isfinite(relative)]
    return float(relative.max()) if relative.size else float("nan")


# ----- mesh ---------------------------------------------------------------------------------
def _graded_count(length: float, first: float, growth: float) -> tuple[int, float]:
    """Cells and blockMesh expansion ratio (last/first) for a geometric series of cells that
    starts at size ``first`` and grows by at most ``growth`` per cell over ``length``."""
    if length <= first:
        return 1, 1.0
    count = math.ceil(math.log(1.0 + length * (growth - 1.0) / first) / math.log(growth))
    # the ratio r that makes `count` cells starting at `first` fill `length` exactly
    return count, _fill_ratio(first, count, length, 1.0 + 1e-12, growth) ** (count - 1)


def _fill_ratio(first: float, count: int, length: float, low: float, high: float) -> float:
    """Cell-to-cell ratio r in [low, high] (bisection) with which ``count`` geometric cells,
    the first ``first`` long, fill ``length``: first (r^count - 1) / (r - 1) = length."""
    for _ in range(200):
        middle = 0.5 * (low + high)
        if first * (middle**count - 1.0) / (middle - 1.0) > length:
            high = middle
        else:
            low = middle
    return float(low)


def mesh_counts(parameters: SphereChtParameters) -> dict:
    """Cell counts and gradings of the O-grid, from the mesh level (refinement sqrt(2) per level)."""
    factor = math.sqrt(2.0) ** (parameters.mesh_level - 1)
    along_top = 2 * round(8 * factor)  # 90 degrees of the sphere (and the inner square's side)
    along_side = along_top // 2  # each 45 degrees at the front and the rear
    solid_radial = max(4, round(6 * factor))
    fluid_radial = round(18 * factor)
    # first fluid cell at the sphere: thin enough for the thermal boundary layer at Pe = Re Pr
    peclet = parameters.reynolds * parameters.prandtl
    wall_cell = min(0.01, 0.05 / math.sqrt(max(peclet, 1.0))) / factor
    ring = 0.5  # radial extent of the O-grid ring at the front/rear (box half width 1 - R 0.5)
    # expansion from the wall cell over `fluid_radial` cells spanning `ring`
    fluid_grading = _expansion(wall_cell, fluid_radial, ring)
    box_cell = 2.0 / along_top  # cell size along the box's edges
    growth = 1.0 + 0.12 / factor
    upstream = _graded_count(parameters.upstream_length - 1.0, box_cell, growth)
    downstream = _graded_count(parameters.downstream_length - 1.0, box_cell, growth)
    lateral = _graded_count(parameters.domain_radius - 1.0, box_cell, growth)
    return {
        "along_top": along_top, "along_side": along_side,
        "solid_radial": solid_radial, "solid_grading": 3.0,
        "fluid_radial": fluid_radial, "fluid_grading": fluid_grading, "wall_cell": wall_cell,
        "upstream": upstream, "downstream": downstream, "lateral": lateral,
    }


def blockmesh_entries(parameters: SphereChtParameters) -> dict:
    """vertices, blocks, edges and boundary of the wedge O-grid (in PyFoam's list form).

    Meridional plane (x along the flow, r >= 0); the sphere (radius 0.5) is a half disc meshed as
    an inner half square (half width 0.25) and three blocks to the arc; the fluid ring reaches a
    box of half width 1; five blocks extend it to the inlet, outlet and lateral wall. A point
    (x, r) becomes (x, r cos(phi/2), -+ r sin(phi/2)) on the back/front wedge planes; points on the
    axis are shared, giving collapsed (prism) cells there.
    """
    radius, core, box = 0.5, 0.25, 1.0
    upstream, downstream, lateral = (parameters.upstream_length, parameters.downstream_length,
                                     parameters.domain_radius)
    half = math.radians(parameters.wedge_angle) / 2.0
    cos_half, sin_half = math.cos(half), math.sin(half)
    diagonal = radius / math.sqrt(2.0)
    axis_points = {"A0": -upstream, "A1": -box, "A2": -radius, "A3": -core, "A4": core,
                   "A5": radius, "A6": box, "A7": downstream}
    plane_points = {
        "S1": (-core, core), "S2": (core, core), "P1": (-diagonal, diagonal), "P2": (diagonal, diagonal),
        "Q1": (-box, box), "Q2": (box, box), "T0": (-upstream, box), "T3": (downstream, box),
        "U0": (-upstream, lateral), "U1": (-box, lateral), "U2": (box, lateral), "U3": (downstream, lateral),
    }
    vertices, index = [], {}
    for name, x in axis_points.items():
        index[name, "b"] = index[name, "f"] = len(vertices)
        vertices.append([x, 0.0, 0.0])
    for side, sign in (("b", -1.0), ("f", 1.0)):
        for name, (x, r) in plane_points.items():
            index[name, side] = len(vertices)
            vertices.append([x, r * cos_half, sign * r * sin_half])

    def hexahedron(quad):
        return [index[name, "b"] for name in quad] + [index[name, "f"] for name in quad]

    counts = mesh_counts(parameters)
    top, side = counts["along_top"], counts["along_side"]
    solid_n, solid_g = counts["solid_radial"], counts["solid_grading"]
    fluid_n, fluid_g = counts["fluid_radial"], counts["fluid_grading"]
    (up_n, up_g), (down_n, down_g), (lat_n, lat_g) = (counts["upstream"], counts["downstream"],
                                                      counts["lateral"])
    # (quad counter-clockwise in the (x, r) plane, zone, cells, grading)
    block_list = [
        (("A3", "A4", "S2", "S1"), "solid", (top, side), (1, 1)),
        (("A2", "A3", "S1", "P1"), "solid", (solid_n, side), (solid_g, 1)),
        (("S1", "S2", "P2", "P1"), "solid", (top, solid_n), (1, 1 / solid_g)),
        (("A4", "A5", "P2", "S2"), "solid", (solid_n, side), (1 / solid_g, 1)),
        (("A1", "A2", "P1", "Q1"), "fluid", (fluid_n, side), (1 / fluid_g, 1)),
        (("P1", "P2", "Q2", "Q1"), "fluid", (top, fluid_n), (1, fluid_g)),
        (("A5", "A6", "Q2", "P2"), "fluid", (fluid_n, side), (fluid_g, 1)),
        (("A0", "A1", "Q1", "T0"), "fluid", (up_n, side), (1 / up_g, 1)),
        (("A6", "A7", "T3", "Q2"), "fluid", (down_n, side), (down_g, 1)),
        (("Q1", "Q2", "U2", "U1"), "fluid", (top, lat_n), (1, lat_g)),
        (("T0", "Q1", "U1", "U0"), "fluid", (up_n, lat_n), (1 / up_g, lat_g)),
        (("Q2", "T3", "U3", "U2"), "fluid", (down_n, lat_n), (down_g, lat_g)),
    ]
    blocks = [f"hex {_tokens(hexahedron(quad))} {zone} {_tokens([n1, n2, 1])} "
              f"simpleGrading {_tokens([g1, g2, 1])}"
              for quad, zone, (n1, n2), (g1, g2) in block_list]

    edges = []
    for start, end, angle in (("A2", "P1", 157.5), ("P1", "P2", 90.0), ("P2", "A5", 22.5)):
        x, r = radius * math.cos(math.radians(angle)), radius * math.sin(math.radians(angle))
        for side_name, sign in (("b", -1.0), ("f", 1.0)):
            edges.append(f"arc {index[start, side_name]} {index[end, side_name]} "
                         f"{_tokens([x, r * cos_half, sign * r * sin_half])}")

    def face(first, second):
        """The quad face of the segment first-second (meridional edge) spanning the wedge."""
        return _tokens([index[first, "b"], index[second, "b"], index[second, "f"], index[first, "f"]])

    def plane(quad, side_name):
        faces = [index[name, side_name] for name in quad]
        return _tokens(faces if side_name == "f" else faces[::-1])

    wedge_faces = {side_name: [plane(quad, side_name) for quad, *_ in block_list]
                   for side_name in ("b", "f")}
    boundary = [
        "inlet", {"type": "patch", "faces": [face("A0", "T0"), face("T0", "U0")]},
        "outlet", {"type": "patch", "faces": [face("A7", "T3"), face("T3", "U3")]},
        "lateral", {"type": "patch", "faces": [face("U0", "U1"), face("U1", "U2"), face("U2", "U3")]},
        "front", {"type": "wedge", "faces": wedge_faces["f"]},
        "back", {"type": "wedge", "faces": wedge_faces["b"]},
        "axis", {"type": "empty", "faces": [face(a, b) for a, b in (
            ("A0", "A1"), ("A1", "A2"), ("A2", "A3"), ("A3", "A4"), ("A4", "A5"), ("A5", "A6"),
            ("A6", "A7"))]},
    ]
    return {"vertices": [_tokens(point) for point in vertices], "blocks": blocks, "edges": edges,
            "boundary": boundary}


def _expansion(first: float, count: int, length: float) -> float:
    """blockMesh expansion ratio (last/first) of ``count`` geometric cells filling ``length``
    with the first one ``first`` long (1 when uniform cells are already finer)."""
    if count < 2 or first * count >= length:
        return 1.0
    return float(_fill_ratio(first, count, length, 1.0, 10.0) ** (count - 1))


#: half width of the solid's inner cube in the 3-D O-grid (sphere radius 0.5)
CORE_3D = 0.2


def blockmesh_entries_3d(parameters: SphereChtParameters) -> dict:
    """vertices, blocks, edges, faces, geometry and boundary of the 3-D quarter domain.

    x along the flow, y >= 0, z >= 0 with symmetry planes y = 0 and z = 0 (the flow and the
    temperature field are symmetric about both, since they are axisymmetric up to Re ~ 210).
    Solid: an inner cube of half width :data:`CORE_3D` and four shell blocks to the sphere;
    fluid: four shell blocks from the sphere to a cube of half width 1, then an upstream and a
    downstream block and two ring blocks in each of three axial segments out to a lateral
    cylinder (slip wall) of radius ``domain_radius``. The block faces on the sphere are projected
    onto it (blockMesh ``project``). Cell counts follow :func:`mesh_counts`: the sphere carries
    along_side cells per half cube face in both directions (the wedge's meridional spacing, and
    the same spacing around the axis), the first fluid cell is ``wall_cell`` thick on every
    radial edge, and the far field grows as in the wedge.
    """
    radius, core, box = 0.5, CORE_3D, 1.0
    upstream, downstream, lateral = (parameters.upstream_length, parameters.downstream_length,
                                     parameters.domain_radius)
    counts = mesh_counts(parameters)
    half = counts["along_side"]
    solid_n, solid_g = counts["solid_radial"], counts["solid_grading"]
    fluid_n, wall = counts["fluid_radial"], counts["wall_cell"]
    (up_n, up_g), (down_n, down_g), (lat_n, lat_g) = (counts["upstream"], counts["downstream"],
                                                      counts["lateral"])
    points: dict[str, tuple] = {}
    for sx, xs in (("m", -1.0), ("p", 1.0)):
        for sy in (0, 1):
            for sz in (0, 1):
                key = f"{sx}{sy}{sz}"
                direction = np.array([xs, sy, sz], float)
                points["c" + key] = tuple(core * direction)
                points["s" + key] = tuple(radius * direction / np.linalg.norm(direction))
                points["b" + key] = tuple(box * direction)
    axial = (-upstream, -box, box, downstream)
    for sy in (0, 1):
        for sz in (0, 1):
            points[f"u{sy}{sz}"] = (-upstream, box * sy, box * sz)
            points[f"d{sy}{sz}"] = (downstream, box * sy, box * sz)
    for index, x in enumerate(axial):
        for k, angle in enumerate((0.0, 45.0, 90.0)):
            a = math.radians(angle)
            points[f"r{index}{k}"] = (x, lateral * math.cos(a), lateral * math.sin(a))
    names = list(points)
    number = {name: i for i, name in enumerate(names)}

    def square(index, sy, sz):
        return (f"u{sy}{sz}", f"bm{sy}{sz}", f"bp{sy}{sz}", f"d{sy}{sz}")[index]

    blocks, zones = [], []

    def add(corner, cells, grading, zone):
        """corner(i, j, k) -> vertex name; grading(direction, a, b) -> expansion of the edge
        of that direction at the other two logical coordinates (a, b) in axis order."""
        c = {(i, j, k): np.array(points[corner(i, j, k)]) for i in (0, 1) for j in (0, 1)
             for k in (0, 1)}
        jacobian = np.dot(np.cross(c[1, 0, 0] - c[0, 0, 0], c[0, 1, 0] - c[0, 0, 0]),
                          c[0, 0, 1] - c[0, 0, 0])
        if jacobian < 0:  # left-handed: mirror the first logical direction
            corner0, grading0 = corner, grading
            corner = lambda i, j, k: corner0(1 - i, j, k)  # noqa: E731

            def grading(direction, a, b):
                if direction == 0:
                    return 1.0 / grading0(0, a, b)
                return grading0(direction, 1 - a, b)
        order = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1),
                 (0, 1, 1)]
        edges = ([grading(0, j, k) for j, k in ((0, 0), (1, 0), (1, 1), (0, 1))]
                 + [grading(1, i, k) for i, k in ((0, 0), (1, 0), (1, 1), (0, 1))]
                 + [grading(2, i, j) for i, j in ((0, 0), (1, 0), (1, 1), (0, 1))])
        blocks.append(f"hex {_tokens([number[corner(*o)] for o in order])} {zone} "
                      f"{_tokens(list(cells))} edgeGrading {_tokens([float(e) for e in edges])}")
        zones.append([corner(*o) for o in order])

    # solid: core cube
    add(lambda i, j, k: f"c{'mp'[i]}{j}{k}", (2 * half, half, half),
        lambda d, a, b: 1.0, "solid")
    # cube faces that are not on a symmetry plane: face -> (corner of face coordinates (a, b),
    # cells along a, cells along b)
    faces = {
        "xm": (lambda a, b: f"m{a}{b}", half, half),
        "xp": (lambda a, b: f"p{a}{b}", half, half),
        "y1": (lambda a, b: f"{'mp'[a]}1{b}", 2 * half, half),
        "z1": (lambda a, b: f"{'mp'[a]}{b}1", 2 * half, half),
    }
    for name, (key, n_a, n_b) in faces.items():
        # solid shell: k from the cube (0) to the sphere (1), cells finer at the sphere
        add(lambda i, j, k, key=key: ("c", "s")[k] + key(i, j), (n_a, n_b, solid_n),
            lambda d, a, b: 1.0 / solid_g if d == 2 else 1.0, "solid")

        # fluid shell: k from the sphere (0) to the box (1), first cell `wall` on every edge
        def fluid_grading(d, a, b, key=key):
            if d != 2:
                return 1.0
            length = np.linalg.norm(np.subtract(points["b" + key(a, b)], points["s" + key(a, b)]))
            return _expansion(wall, fluid_n, float(length))
        add(lambda i, j, k, key=key: ("s", "b")[k] + key(i, j), (n_a, n_b, fluid_n),
            fluid_grading, "fluid")
    # far field: i axial segment; upstream and downstream cores
    add(lambda i, j, k: square(i, j, k), (up_n, half, half),
        lambda d, a, b: 1.0 / up_g if d == 0 else 1.0, "fluid")
    add(lambda i, j, k: square(2 + i, j, k), (down_n, half, half),
        lambda d, a, b: down_g if d == 0 else 1.0, "fluid")
    # rings: j along the square's side, k from the square (0) to the cylinder (1)
    segments = ((0, up_n, 1.0 / up_g), (1, 2 * half, 1.0), (2, down_n, down_g))
    sides = (((1, 0), (1, 1), 0, 1), ((1, 1), (0, 1), 1, 2))
    for segment, n_x, g_x in segments:
        for first, second, arc0, arc1 in sides:
            def corner(i, j, k, segment=segment, first=first, second=second, arc0=arc0,
                       arc1=arc1):
                if k == 0:
                    sy, sz = (first, second)[j]
                    return square(segment + i, sy, sz)
                return f"r{segment + i}{(arc0, arc1)[j]}"
            add(corner, (n_x, half, lat_n),
                lambda d, a, b, g_x=g_x: g_x if d == 0 else (lat_g if d == 2 else 1.0), "fluid")

    # curved edges: great-circle arcs on the sphere, circular arcs on the lateral cylinder
    edges, seen = [], set()

    def arc(first, second, middle):
        pair = frozenset((first, second))
        if pair not in seen:
            seen.add(pair)
            edges.append(f"arc {number[first]} {number[second]} {_tokens([float(v) for v in middle])}")
    order = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1),
             (0, 1, 1)]
    block_edges = ((0, 1), (3, 2), (7, 6), (4, 5), (0, 3), (1, 2), (5, 6), (4, 7), (0, 4), (1, 5),
                   (2, 6), (3, 7))
    for corners in zones:
        for first, second in ((corners[a], corners[b]) for a, b in block_edges):
            if first[0] == second[0] == "s":
                middle = 0.5 * (np.array(points[first]) + np.array(points[second]))
                arc(first, second, radius * middle / np.linalg.norm(middle))
            elif first[0] == second[0] == "r" and first[1] == second[1]:
                start_point, end_point = np.array(points[first]), np.array(points[second])
                middle = 0.5 * (start_point + end_point)
                scale = lateral / math.hypot(middle[1], middle[2])
                arc(first, second, (middle[0], middle[1] * scale, middle[2] * scale))

    # the block faces on the sphere, projected onto it; boundary faces found by position
    face_order = {0: [(0, 0, 0), (0, 1, 0), (0, 1, 1), (0, 0, 1)],
                  1: [(1, 0, 0), (1, 0, 1), (1, 1, 1), (1, 1, 0)],
                  2: [(0, 0, 0), (0, 0, 1), (1, 0, 1), (1, 0, 0)],
                  3: [(0, 1, 0), (1, 1, 0), (1, 1, 1), (0, 1, 1)],
                  4: [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)],
                  5: [(0, 0, 1), (0, 1, 1), (1, 1, 1), (1, 0, 1)]}
    used: dict[frozenset, list] = {}
    for corners in zones:
        lookup = dict(zip(order, corners))
        for quad in face_order.values():
            face = [lookup[o] for o in quad]
            used.setdefault(frozenset(face), []).append(face)
    patches = {"inlet": [], "outlet": [], "lateral": [], "symmetry_y0": [], "symmetry_z0": []}
    projected = []
    for key, faces_found in used.items():
        face = faces_found[0]
        coordinates = np.array([points[name] for name in face])
        if all(name.startswith("s") for name in face):
            if frozenset(face) not in {frozenset(p) for p in projected}:
                projected.append(face)
            continue
        if len(faces_found) > 1:
            continue
        radial = np.hypot(coordinates[:, 1], coordinates[:, 2])
        if np.allclose(coordinates[:, 0], -upstream):
            patches["inlet"].append(face)
        elif np.allclose(coordinates[:, 0], downstream):
            patches["outlet"].append(face)
        elif np.allclose(coordinates[:, 1], 0.0):
            patches["symmetry_y0"].append(face)
        elif np.allclose(coordinates[:, 2], 0.0):
            patches["symmetry_z0"].append(face)
        elif np.allclose(radial, lateral):
            patches["lateral"].append(face)
        else:
            raise AssertionError(f"unclassified boundary face {face}")
    kinds = {"inlet": "patch", "outlet": "patch", "lateral": "patch",
             "symmetry_y0": "symmetryPlane", "symmetry_z0": "symmetryPlane"}
    boundary = []
    for name, found in patches.items():
        boundary += [name, {"type": kinds[name],
                            "faces": [_tokens([number[v] for v in face]) for face in found]}]
    return {"vertices": [_tokens([float(v) for v in points[name]]) for name in names],
            "blocks": blocks, "edges": edges, "boundary": boundary,
            "faces": [f"project {_tokens([number[v] for v in face])} sphere"
                      for face in projected],
            "geometry": {"sphere": {"type": "searchableSphere", "centre": "(0 0 0)",
                                    "radius": radius}}}


def _tokens(values) -> str:
    """An OpenFOAM list ``(a b c)`` with full precision (PyFoam would round to 6 digits and
    prefix long heterogeneous lists with a count that blockMesh misreads)."""
    return "(" + " ".join(f"{value:.12g}" if isinstance(value, float) else str(value)
                          for value in values) + ")"


# ----- case generation ----------------------------------------------------------------------
#: Files and folders a run makes; never copied from the template folder.
_RUN_OUTPUTS = ("0", "processor*", "postProcessing", "VTK", "log.*", "polyMesh", "cellToRegion*",
                "[1-9]*", "0.[0-9]*", "parameters.json", ".tools", "results.json")


def _set(path: Path, entries: dict) -> None:
    """Rewrite entries of one OpenFOAM dictionary with PyFoam; keys are '/'-separated paths."""
    from PyFoam.RunDictionary.ParsedParameterFile import ParsedParameterFile

    dictionary = ParsedParameterFile(str(path))
    for key, value in entries.items():
        *parents, last = key.split("/")
        node = dictionary
        for parent in parents:
            node = node[parent]
        node[last] = value
    dictionary.writeFile()


def generate_case(parameters: SphereChtParameters, directory: str | os.PathLike,
                  template: str | os.PathLike = TEMPLATE, *, force: bool = True) -> Path:
    """Write a runnable case for ``parameters`` into ``directory``.

    ``directory`` may be absent, empty, or a case this function made earlier (it carries
    :data:`pyutils.io.STAMP`), which ``force=True`` replaces; any other non-empty folder is
    refused with :class:`pyutils.io.FolderNotOurs` (a ValueError) naming it, and nothing in it
    is touched (see :func:`pyutils.io.claim_folder`).

    The template's dictionaries are copied and the parameter-dependent entries rewritten with
    PyFoam's ParsedParameterFile; ``parameters.json`` records what made the case. Run it with
    :func:`run_case` (or ``./Allrun [-np N]`` inside it).
    """
    from pyutils.io import adopt_folder, claim_folder
    from pyutils.openfoam import generated_case

    parameters.validate()
    adopt_folder(directory, generated_case)  # a case generated before the stamps
    directory = claim_folder(directory, force=force)
    shutil.copytree(template, directory, ignore=shutil.ignore_patterns(*_RUN_OUTPUTS),
                    dirs_exist_ok=True)
    (directory / ".tools").write_text(str(CASE_TOOLS) + "\n")

    blockmesh = (blockmesh_entries_3d(parameters) if parameters.geometry == "3d"
                 else blockmesh_entries(parameters))
    _set(directory / "system" / "blockMeshDict", blockmesh)
    _set(directory / "constant" / "fluid" / "thermophysicalProperties", {
        "mixture/equationOfState/rho": FLUID_DENSITY,
        "mixture/thermodynamics/Cp": FLUID_HEAT_CAPACITY,
        "mixture/transport/mu": parameters.fluid_viscosity,
        "mixture/transport/Pr": parameters.prandtl,
    })
    _set(directory / "constant" / "solid" / "thermophysicalProperties", {
        "mixture/equationOfState/rho": parameters.particle_density,
        "mixture/thermodynamics/Cp": FLUID_HEAT_CAPACITY,
        "mixture/transport/kappa": parameters.particle_conductivity,
    })
    _set(directory / "flow" / "constant" / "transportProperties",
         {"nu": parameters.fluid_viscosity / FLUID_DENSITY})
    inlet = f"uniform ({VELOCITY:.12g} 0 0)"
    for path in (directory / "flow" / "0.orig" / "U", directory / "0.orig" / "fluid" / "U"):
        _set(path, {"boundaryField/inlet/value": inlet, "internalField": inlet})
    fluid_temperature = f"uniform {REFERENCE_TEMPERATURE:.12g}"
    solid_temperature = f"uniform {REFERENCE_TEMPERATURE + TEMPERATURE_SCALE:.12g}"
    _set(directory / "0.orig" / "fluid" / "T", {
        "internalField": fluid_temperature, "boundaryField/inlet/value": fluid_temperature,
        "boundaryField/fluid_to_solid/value": fluid_temperature})
    _set(directory / "0.orig" / "solid" / "T", {
        "internalField": solid_temperature,
        "boundaryField/solid_to_fluid/value": solid_temperature})
    time_step = float(parameters.time_from_fourier(parameters.fourier_step))
    steps = round(parameters.fourier_end / parameters.fourier_step)
    requested = max(1, min(steps, round(parameters.write_fourier / parameters.fourier_step)))
    # the largest interval not above the requested one that divides the run, so that the end
    # time is always written (reconstructPar and the pictures need it)
    write_every = max(divisor for divisor in range(1, requested + 1) if steps % divisor == 0)
    _set(directory / "system" / "controlDict", {
        "deltaT": time_step,
        "endTime": steps * time_step,
        "writeControl": "timeStep",
        "writeInterval": write_every,
    })
    _set(directory / "system" / "fvSolution",
         {"PIMPLE/nOuterCorrectors": parameters.outer_correctors})
    counts = mesh_counts(parameters)
    from pyutils.io import write_json_atomic

    write_json_atomic(directory / "parameters.json", {
        "parameters": parameters.as_dict(),
        "derived": {
            "fluid_viscosity": parameters.fluid_viscosity,
            "fluid_conductivity": parameters.fluid_conductivity,
            "particle_conductivity": parameters.particle_conductivity,
            "particle_density": parameters.particle_density,
            "heat_capacity": FLUID_HEAT_CAPACITY,
            "particle_diffusivity": parameters.particle_diffusivity,
            "time_step": time_step, "steps": steps, "end_time": steps * time_step,
            "diameter": DIAMETER, "velocity": VELOCITY, "fluid_density": FLUID_DENSITY,
            "reference_temperature": REFERENCE_TEMPERATURE,
            "temperature_scale": TEMPERATURE_SCALE,
        },
        "mesh": counts,
    })
    return directory


# ----- running ------------------------------------------------------------------------------
def read_function_object(path: str | os.PathLike) -> tuple[list[str], np.ndarray]:
    """Columns and rows of an OpenFOAM function-object ``.dat`` file (header from the last
    ``#`` line); a restarted run's repeated times keep their last value."""
    path = Path(path)
    names, rows = [], []
    for line in path.read_text().splitlines():
        if line.startswith("#"):
            names = line.lstrip("#").split("\t") if "\t" in line else line.lstrip("#").split()
            names = [name.strip() for name in names if name.strip()]
            continue
        if line.strip():
            rows.append([float(value) for value in line.split()])
    data = np.array(rows, dtype=float)
    if data.size == 0:
        raise ValueError(f"{path} holds no data")
    _, last = np.unique(data[::-1, 0], return_index=True)
    data = data[::-1][last]
    return names, data[np.argsort(data[:, 0])]


def _series(case: Path, name: str, kind: str, region: str = "solid") -> np.ndarray:
    folder = case / "postProcessing" / region / name / "0"
    _, data = read_function_object(folder / kind)
    return data


def time_series(case: str | os.PathLike, parameters: SphereChtParameters) -> dict:
    """The heat stage's per-step output as dimensionless series (full sphere, not the wedge).

    Keys: time [s], fourier, theta_mean (volume-averaged solid theta), theta_surface (surface
    average), theta_surface_min/max, non_uniformity ((max - min)/mean of the surface theta),
    heat_rate [W] leaving the sphere (solid side of the interface), fluid_heat_rate [W] entering
    the fluid there, heat_flux [W/m^2] surface average, nusselt(t) =
    q d_p / (lambda_f (T_s - T_inf)) with T_s the mean surface temperature, and the solid
    volume and surface [m^3, m^2] of the faceted mesh.
    """
    case = Path(case)
    full = parameters.sector_factor
    mean = _series(case, "solidAverage", "volFieldValue.dat")
    average = _series(case, "surfaceAverage", "surfaceFieldValue.dat")
    minimum = _series(case, "surfaceMinimum", "surfaceFieldValue.dat")
    maximum = _series(case, "surfaceMaximum", "surfaceFieldValue.dat")
    rate = _series(case, "surfaceHeatRate", "surfaceFieldValue.dat")
    fluid_rate = _series(case, "fluidHeatRate", "surfaceFieldValue.dat", region="fluid")
    steps = min(len(mean), len(average), len(minimum), len(maximum), len(rate), len(fluid_rate))
    time = mean[:steps, 0]
    for other in (average, minimum, maximum, rate, fluid_rate):
        if not np.allclose(other[:steps, 0], time, rtol=1e-9, atol=1e-12):
            raise ValueError(f"function-object outputs of {case} are not on the same time steps")

    def theta(temperature):
        return (temperature - REFERENCE_TEMPERATURE) / TEMPERATURE_SCALE

    header = (case / "postProcessing" / "solid" / "solidAverage" / "0" / "volFieldValue.dat")
    volume = float(re.search(r"# Volume\s*:\s*(\S+)", header.read_text()).group(1)) * full
    surface_header = (case / "postProcessing" / "solid" / "surfaceAverage" / "0"
                      / "surfaceFieldValue.dat").read_text()
    area = float(re.search(r"# Area\s*:\s*(\S+)", surface_header).group(1)) * full
    theta_surface = theta(average[:steps, 1])
    heat_flux = -average[:steps, 2]  # wallHeatFlux is positive into the solid
    with np.errstate(divide="ignore", invalid="ignore"):
        nusselt = heat_flux * DIAMETER / (parameters.fluid_conductivity * TEMPERATURE_SCALE
                                          * theta_surface)
        non_uniformity = (theta(maximum[:steps, 1]) - theta(minimum[:steps, 1])) / theta_surface
    return {
        "time": time, "fourier": parameters.fourier_from_time(time),
        "theta_mean": theta(mean[:steps, 1]), "theta_surface": theta_surface,
        "theta_surface_min": theta(minimum[:steps, 1]),
        "theta_surface_max": theta(maximum[:steps, 1]),
        "non_uniformity": non_uniformity, "heat_rate": -rate[:steps, 1] * full,
        "fluid_heat_rate": fluid_rate[:steps, 1] * full,
        "heat_flux": heat_flux, "nusselt": nusselt, "volume": volume, "area": area,
    }


def energy_balance(series: dict, parameters: SphereChtParameters) -> dict:
    """Solid heat loss rho_p Cp_p V (T0 - T_avg(t)) against the time integral of the interface
    heat rate (backward Euler: each step's end-of-step rate times its step) as the fluid
    receives it; relative error at every step and its maximum over the run. ``solid_side_error``
    is the same with the solid's own surface flux (checks the post-processing: round-off only)."""
    time = np.concatenate([[0.0], series["time"]])
    capacity = parameters.particle_density * FLUID_HEAT_CAPACITY * series["volume"]
    loss = capacity * TEMPERATURE_SCALE * (1.0 - series["theta_mean"])
    transferred = np.cumsum(series["fluid_heat_rate"] * np.diff(time))
    solid_side = np.cumsum(series["heat_rate"] * np.diff(time))
    relative = (transferred - loss) / loss
    return {"solid_heat_loss": loss, "surface_heat_transferred": transferred,
            "relative_error": relative, "max_relative_error": float(np.max(np.abs(relative))),
            "final_relative_error": float(relative[-1]),
            "solid_side_error": float(np.max(np.abs((solid_side - loss) / loss)))}


def steady_nusselt(series: dict, window: tuple[float, float] | None = None) -> dict:
    """The late-time (quasi-steady) Nu of the cooling: mean of Nu(t) over the Fo window (default
    the last half of the run); drift = relative change over the window (how steady it is)."""
    fourier, nusselt = series["fourier"], series["nusselt"]
    if window is None:
        window = (0.5 * fourier[-1], fourier[-1])
    chosen = (fourier >= window[0]) & (fourier <= window[1])
    if chosen.sum() < 2:
        raise ValueError(f"fewer than two time steps in the Fo window {window}")
    values = nusselt[chosen]
    return {"nusselt": float(np.mean(values)), "final": float(values[-1]),
            "drift": float((values[-1] - values[0]) / np.mean(values)), "window": list(window)}


def one_d_mean_theta(fourier, biot: float) -> np.ndarray:
    """The 1-D model's volume-averaged theta at Fo for a constant Bi (exact Robin series,
    :func:`pyutils.analytical.sphere_cooling_mean_theta`)."""
    from pyutils.analytical import sphere_cooling_mean_theta

    return sphere_cooling_mean_theta(np.asarray(fourier, float), float(biot))


def max_deviation(series: dict, biot: float, fourier_max: float = 1.0) -> dict:
    """Largest |theta_1D - theta_CFD| (in units of the initial difference theta0 = 1) for
    Fo <= fourier_max, the relative one |theta_1D - theta_CFD| / theta_CFD, and the Fo of each."""
    chosen = series["fourier"] <= fourier_max * (1 + 1e-9)
    fourier = series["fourier"][chosen]
    cfd = series["theta_mean"][chosen]
    model = one_d_mean_theta(fourier, biot)
    absolute = np.abs(model - cfd)
    relative = absolute / cfd
    return {"absolute": float(absolute.max()), "fourier_absolute": float(fourier[absolute.argmax()]),
            "relative": float(relative.max()), "fourier_relative": float(fourier[relative.argmax()]),
            "biot": float(biot)}


def run_case(parameters: SphereChtParameters, directory: str | os.PathLike, nprocs: int = 1,
             timeout: float | None = 3600,
             coupling_tolerance: float | None = COUPLING_TOLERANCE, *, force: bool = True,
             progress=None) -> dict:
    """Generate, run and check one case; return (and write as results.json) its results.

    Raises :class:`pyutils.openfoam.OpenFOAMError` naming the solver and time step when a step
    fails, diverges or does not converge; then no results.json exists in ``directory``.
    """
    import time as clock

    from pyutils import openfoam
    from pyutils.io import write_json_atomic

    directory = generate_case(parameters, directory, force=force)
    return run_generated_case(parameters, directory, nprocs=nprocs, timeout=timeout,
                              coupling_tolerance=coupling_tolerance, progress=progress)


def run_generated_case(parameters: SphereChtParameters, directory: str | os.PathLike,
                       nprocs: int = 1, timeout: float | None = 3600,
                       coupling_tolerance: float | None = COUPLING_TOLERANCE,
                       coupling_attempts: int = 3, progress=None) -> dict:
    """Run and check a case that :func:`generate_case` wrote for ``parameters``; see
    :func:`run_case`. A results.json left from an earlier run is removed first.

    chtMultiRegionFoam (v1912) has no convergence control for its fluid/solid coupling loop
    (the ``energyCoupling`` loopControl tests the *first* initial residual of each time step,
    which is 1 by construction: measured, it always runs all its iterations), so the check is
    made here: when the largest per-step interface heat-flux mismatch exceeds
    ``coupling_tolerance``, the case is cleaned and rerun with nOuterCorrectors raised by what
    the measured contraction rate says is missing (at most ``coupling_attempts`` runs in all;
    then OpenFOAMError). ``coupling_tolerance=None`` accepts any mismatch (for studies of it).
    """
    import dataclasses as _dataclasses
    import subprocess

    from pyutils import openfoam

    directory = Path(directory)
    attempts = []
    while True:
        results = _run_once(parameters, directory, nprocs, timeout, progress)
        log_text = (directory / "log.chtMultiRegionFoam").read_text(errors="replace")
        contraction = coupling_contraction(log_text)
        mismatch = interface_mismatch(results["series"])
        attempts.append({"outer_correctors": parameters.outer_correctors,
                         "interface_mismatch": mismatch, "contraction": contraction,
                         "wall_time": results["wall_time"]})
        if coupling_tolerance is None or mismatch <= coupling_tolerance:
            break
        (directory / "results.json").unlink(missing_ok=True)
        if len(attempts) >= coupling_attempts or parameters.outer_correctors >= 200:
            raise openfoam.OpenFOAMError(
                "chtMultiRegionFoam", f"fluid/solid coupling not converged: interface heat-flux "
                f"mismatch {mismatch:.2e} > {coupling_tolerance:g} with "
                f"{parameters.outer_correctors} outer correctors (contraction "
                f"{contraction if contraction else float('nan'):.3f} per corrector)",
                results["series"]["time"][-1], directory / "log.chtMultiRegionFoam")
        rate = contraction if contraction and contraction > 1.0 + 1e-3 else 1.1
        extra = math.ceil(math.log(mismatch / coupling_tolerance) / math.log(rate)) + 2
        parameters = _dataclasses.replace(
            parameters, outer_correctors=min(200, parameters.outer_correctors + extra))
        _set(directory / "system" / "fvSolution",
             {"PIMPLE/nOuterCorrectors": parameters.outer_correctors})
        recorded = json.loads((directory / "parameters.json").read_text())
        recorded["parameters"] = parameters.as_dict()
        from pyutils.io import write_json_atomic

        write_json_atomic(directory / "parameters.json", recorded)
        subprocess.run(["./Allclean"], cwd=directory, env=openfoam.environment(),
                       capture_output=True, check=True)
    results["coupling"] = {"tolerance": coupling_tolerance, "interface_mismatch": mismatch,
                           "contraction": contraction,
                           "outer_correctors": parameters.outer_correctors,
                           "attempts": attempts,
                           "wall_time_all_attempts": sum(item["wall_time"] for item in attempts)}
    from pyutils.io import write_json_atomic

    write_json_atomic(directory / "results.json", results)
    return results


def _run_once(parameters: SphereChtParameters, directory: Path, nprocs: int,
              timeout: float | None, progress=None) -> dict:
    import time as clock

    from pyutils import openfoam
    from pyutils.io import write_json_atomic

    (directory / "results.json").unlink(missing_ok=True)
    started = clock.perf_counter()
    openfoam.run_allrun(directory, nprocs=nprocs, timeout=timeout, progress=progress)
    wall_time = clock.perf_counter() - started
    flow = openfoam.check_solver_log(directory / "flow" / "log.simpleFoam", "simpleFoam",
                                     steady=True, converged_fields={"Ux": 1e-6, "Uy": 1e-6})
    heat = openfoam.check_solver_log(directory / "log.chtMultiRegionFoam", "chtMultiRegionFoam")
    end_time = float(parameters.time_from_fourier(
        round(parameters.fourier_end / parameters.fourier_step) * parameters.fourier_step))
    if not math.isclose(float(heat["last_time"]), end_time, rel_tol=1e-6):
        raise openfoam.OpenFOAMError("chtMultiRegionFoam", f"stopped at t = {heat['last_time']} s "
                                     f"before endTime {end_time} s", heat["last_time"],
                                     directory / "log.chtMultiRegionFoam")
    series = time_series(directory, parameters)
    if not np.all(np.isfinite(series["theta_mean"])) or np.any(series["theta_mean"] > 1 + 1e-6) \
            or np.any(series["theta_mean"] < -1e-6):
        raise openfoam.OpenFOAMError("chtMultiRegionFoam", "solid temperature left [0, 1] in theta "
                                     "(unphysical result)", heat["last_time"],
                                     directory / "log.chtMultiRegionFoam")
    balance = energy_balance(series, parameters)
    steady = steady_nusselt(series)
    biot = float(parameters.biot_from_nusselt(steady["nusselt"]))
    deviation = max_deviation(series, biot, min(1.0, parameters.fourier_end))
    results = {
        "parameters": parameters.as_dict(), "label": parameters.label(),
        "cells": _cell_counts(directory), "wall_time": wall_time, "nprocs": nprocs,
        "solver_cpu_time": _solver_cpu_time(directory),
        "flow_iterations": flow["iterations"], "heat_steps": heat["iterations"],
        "steady_nusselt": steady, "biot": biot, "deviation_cfd_nusselt": deviation,
        "energy_balance": {key: balance[key] for key in ("max_relative_error",
                                                         "final_relative_error",
                                                         "solid_side_error")},
        "series": {key: value for key, value in series.items()},
    }
    return results


def _solver_cpu_time(case: Path) -> dict:
    """The CPU seconds (ExecutionTime, master process) simpleFoam and chtMultiRegionFoam report
    at their end: a cost measure that, unlike the wall time, other work on the machine hardly
    changes."""
    times = {}
    for name, log in (("simpleFoam", case / "flow" / "log.simpleFoam"),
                      ("chtMultiRegionFoam", case / "log.chtMultiRegionFoam")):
        found = re.findall(r"^ExecutionTime = (\S+) s", log.read_text(errors="replace"),
                           re.MULTILINE) if log.is_file() else []
        times[name] = float(found[-1]) if found else None
    return times


def _cell_counts(case: Path) -> dict:
    counts = {}
    for region in ("fluid", "solid"):
        owner = case / "constant" / region / "polyMesh" / "owner"
        match = re.search(r"nCells:\s*(\d+)", owner.read_text(errors="replace")[:2000])
        counts[region] = int(match.group(1)) if match else None
    return counts


# ----- fields: VTK, surface profile, pictures (Fig. 3) ---------------------------------------
def export_vtk(case: str | os.PathLike, time: float) -> dict:
    """foamToVTK of T in both regions at the written time nearest ``time`` [s]; returns
    {region: (internal .vtu, {patch: .vtp})} and the time exported."""
    import subprocess

    from pyutils import openfoam

    case = Path(case)
    times = sorted((float(entry.name), entry.name) for entry in case.iterdir()
                   if entry.is_dir() and re.fullmatch(r"[0-9.eE+-]+", entry.name)
                   and (entry / "solid" / "T").exists())
    if not times:
        raise ValueError(f"{case} has no written time with solid/T")
    value, name = min(times, key=lambda item: abs(item[0] - time))
    log = case / f"log.foamToVTK.{name}"
    with open(log, "w") as stream:
        status = subprocess.run(["foamToVTK", "-allRegions", "-time", name, "-fields", "(T)",
                                 "-name", f"VTK_{name}"], cwd=case, env=openfoam.environment(),
                                stdout=stream, stderr=subprocess.STDOUT).returncode
    if status != 0:
        raise openfoam.OpenFOAMError("foamToVTK", f"exited with status {status}", name, log)
    result = {"time": value}
    for region in ("fluid", "solid"):
        series = json.loads(next((case / f"VTK_{name}" / region).glob("*.vtm.series")).read_text())
        stem = Path(series["files"][-1]["name"]).with_suffix("")
        folder = case / f"VTK_{name}" / region / stem
        result[region] = (folder / "internal.vtu",
                          {path.stem: path for path in (folder / "boundary").glob("*.vtp")})
    return result


def _theta_cells(mesh):
    return (np.asarray(mesh.cell_data["T"]) - REFERENCE_TEMPERATURE) / TEMPERATURE_SCALE


def surface_profile(vtk: dict) -> dict:
    """theta on the sphere surface against the polar angle from the front stagnation point
    (0 degrees faces the oncoming flow, 180 the rear), and the solid's hottest point.

    hot_spot_axial is the axial position of the hottest solid cell over R: 0 for a spherically
    symmetric profile, > 0 when the maximum is shifted towards the rear stagnation point.
    """
    import pyvista as pv

    surface = pv.read(vtk["solid"][1]["solid_to_fluid"])
    centres = surface.cell_centers().points
    radial = np.hypot(centres[:, 1], centres[:, 2])
    angle = np.degrees(np.arctan2(radial, -centres[:, 0]))
    theta = _theta_cells(surface)
    order = np.argsort(angle)
    solid = pv.read(vtk["solid"][0])
    solid_theta = _theta_cells(solid)
    hottest = solid.cell_centers().points[np.argmax(solid_theta)]
    return {"angle": angle[order], "theta": theta[order],
            "front": float(theta[order][0]), "rear": float(theta[order][-1]),
            "hot_spot_axial": float(hottest[0] / (DIAMETER / 2)),
            "solid_max": float(solid_theta.max()), "solid_min": float(solid_theta.min())}


def _meridional(path) -> "pyvista.PolyData":
    """The wedge cut by its mid-plane z = 0, mirrored about the axis: a full (x, r) section,
    with point data theta, rotated so that the flow runs vertically downwards."""
    import pyvista as pv

    mesh = pv.read(path)
    mesh.cell_data["theta"] = _theta_cells(mesh)
    section = mesh.slice(normal=(0, 0, 1), origin=(0, 0, 0)).cell_data_to_point_data()
    mirrored = section.copy()
    mirrored.points[:, 1] *= -1.0
    both = section.merge(mirrored)
    # display: horizontal = r, vertical = -x (flow from top to bottom, as in Fig. 3)
    points = both.points.copy()
    both.points = np.column_stack([points[:, 1], -points[:, 0], np.zeros(len(points))])
    return both


def render_temperature(vtk: dict, path: str | os.PathLike, title: str, extent: float = 2.5,
                       levels: int = 12) -> Path:
    """A Fig. 3-like picture: theta in the fluid and the particle (one colour scale), white
    iso-contours in the fluid, flow vertically downwards; off-screen pyvista to PNG."""
    return _render(vtk, Path(path), title, extent, levels)


def _render(vtk: dict, path: Path, title: str, extent: float, levels: int) -> Path:
    import pyvista as pv

    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    fluid = _meridional(vtk["fluid"][0])
    solid = _meridional(vtk["solid"][0])
    box = (-extent, extent, -extent, extent, -1, 1)
    fluid = fluid.clip_box(box, invert=False)
    high = max(float(solid.point_data["theta"].max()), 1e-6)
    plotter = pv.Plotter(off_screen=True, window_size=(800, 860))
    common = dict(scalars="theta", cmap="jet", clim=(0.0, high))
    plotter.add_mesh(solid, show_scalar_bar=False, **common)
    plotter.add_mesh(fluid, scalar_bar_args=dict(title="theta", n_labels=6, vertical=True,
                                                 position_x=0.86, position_y=0.1, height=0.8),
                     **common)
    contours = fluid.contour(isosurfaces=np.linspace(0.0, high, levels + 2)[1:-1], scalars="theta")
    if contours.n_points:
        contours.clear_data()
        plotter.add_mesh(contours, color="white", line_width=2, show_scalar_bar=False)
    plotter.add_text(title, font_size=11, position="upper_left")
    plotter.view_xy()
    plotter.camera.zoom(1.0)
    temporary = path.with_name(f".{path.stem}.tmp.png")
    path.parent.mkdir(parents=True, exist_ok=True)
    plotter.screenshot(str(temporary))
    plotter.close()
    os.replace(temporary, path)
    return path


@main_wrapper("python -m pyutils.sphere_cht")
def main(argv: list[str] | None = None) -> int:
    """``python -m pyutils.sphere_cht DIR [--reynolds ...] [--run [-np N]] [--force]``: generate a
    case (and optionally run and check it, printing the steady Nu, Bi and energy balance)."""
    import argparse
    import sys

    parser = argparse.ArgumentParser(prog="python -m pyutils.sphere_cht", allow_abbrev=False,
                                     description=main.__doc__.splitlines()[0])
    parser.add_argument("directory")
    for field in dataclasses.fields(SphereChtParameters):
        kind = (int if field.name in ("mesh_level", "outer_correctors")
                else str if field.name == "geometry" else float)
        parser.add_argument("--" + field.name.replace("_", "-"), type=kind, default=None)
    parser.add_argument("--run", action="store_true", help="run and check the case")
    parser.add_argument("-np", type=int, default=1, help="processes for --run")
    parser.add_argument("--force", action="store_true",
                        help="replace DIR if it is a case generated earlier (never another folder)")
    args = parser.parse_args(argv)
    chosen = {field.name: getattr(args, field.name) for field in dataclasses.fields(SphereChtParameters)
              if getattr(args, field.name) is not None}
    parameters = SphereChtParameters(**chosen)  # ValueError: refused (exit 2)
    if not args.run:
        print(generate_case(parameters, args.directory, force=args.force))
        return 0
    results = run_case(parameters, args.directory, nprocs=args.np, force=args.force,
                       progress=lambda line: print(line, file=sys.stderr, flush=True))
    print(json.dumps({"label": results["label"], "steady_nusselt": results["steady_nusselt"],
                      "biot": results["biot"], "deviation": results["deviation_cfd_nusselt"],
                      "energy_balance": results["energy_balance"],
                      "wall_time": results["wall_time"]}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
