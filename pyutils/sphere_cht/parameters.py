"""Sphere CHT, life stage 1: the parameters of a case.

:class:`SphereChtParameters` (the paper's Sect. 3.2 scene in scaled SI units, validated), the
scales of the generated case, and how many fluid/solid coupling iterations they need
(:func:`default_outer_correctors`).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from pyutils.sphere_cht.mesh import mesh_counts
from pyutils.validation import choice, in_range, integer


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
        """Raise ValueError (:class:`pyutils.validation.ValidationError`) naming the first
        field outside its allowed range."""
        choice("geometry", self.geometry, GEOMETRIES)
        for name, (low, high) in self.RANGES.items():
            value = getattr(self, name)
            if value is None and name in ("domain_radius", "upstream_length", "downstream_length",
                                          "outer_correctors"):
                continue
            if name in ("mesh_level", "outer_correctors"):
                integer(name, value, low, high)
            else:
                in_range(name, value, low, high)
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
