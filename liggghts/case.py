"""The sheared-bed case: one validated object holding the paper's dimensionless groups.

Forgber et al. (2017), Sect. 3.1 and 4, Table 4: a bed of monodisperse spheres of height
H >= 15 d_p is sheared at the dimensionless rate gamma_dot (Eq. 16); a hot layer A (top) and a
cold layer C (bottom) are held at T_top and T_bot, the centre region B evolves freely and is
cooled by a fluid at T_f = (T_top + T_bot)/2 with the heat transfer coefficient set by the Biot
number (Eq. 21); the Peclet number (Eq. 20) sets the heat capacity.

Everything below is SI. The inputs are the dimensionless groups (volume_fraction,
shear_rate_dimensionless, peclet, biot, restitution, friction) plus a length scale
(particle_diameter), a material scale (particle_density, thermal_conductivity) and a time scale
(shear_rate). Every dimensional DEM parameter is derived here, nowhere else.
"""
from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from pathlib import Path
from typing import Any

from pyutils.paper_reference import paper_values
from pyutils.validation import ValidationError, choice, in_range, integer, plain

#: Table 5 of the paper: gamma_dot -> (Y_eff [Pa], time step [s]) for d_p = rho_p = gamma = 1
#: (pyutils/data/forgber2017.toml)
TABLE5 = {row["shear_rate_dimensionless"]: (row["youngs_modulus"], row["time_step"])
          for row in paper_values("table5")["rows"]}


#: worst-case contact structure for the conduction stability estimate: a dense bed's most
#: coordinated particles (12: close packing) at the largest mean overlap measured here
#: (gamma_dot = 0.1: delta/d_p = 0.04-0.05, coupling/lees_edwards.py comparison)
CONTACTS_BOUND = 12
OVERLAP_BOUND = 0.05

#: volume fractions each start method reaches (liggghts.deck.initial_packing). "amorphous": the
#: soft-sphere minimisation from random centres jams at phi_J ~ 0.64 (O'Hern et al. 2003);
#: measured in a 5-10 d_p periodic box at 0.64: largest overlap 0.008-0.010 d, mean 0.002 d,
#: between rough walls 0.017-0.023 d, mean 0.003-0.005 d; beyond phi_J the overlaps left grow
#: as (phi - phi_J) and no longer relax to a packing of the case's phi. "lattice": the shifted
#: square planes hold the case's range at every box size allowed
START_VOLUME_FRACTION = {"amorphous": (0.30, 0.64), "lattice": (0.30, 0.64)}

#: the fields that only the heat sees (Sect. 2.3: no thermal expansion, no temperature in the
#: contact law): cases that differ only in these share their DEM trajectory bit for bit, so
#: one trajectory carries all of them (coupling.states). Pe sets c_p (Eq. 20), Bi sets alpha
#: (Eq. 21); thermal_layer_ratio sets regions A and C, which are held thermally only.
THERMAL_FIELDS = ("peclet", "biot", "thermal_conductivity", "temperature_top",
                  "temperature_bottom", "initial_profile", "initial_morphology",
                  "thermal_layer_ratio", "contact_law", "contact_reference_overlap")
#: fields added after points were stored: left out of :meth:`ShearedBedCase.to_dict` at
#: their default, so that a stored point's parameters (and key) stay what they were
LATER_FIELDS = {"contact_law": "sqrt_area", "contact_reference_overlap": 1e-2}
#: the contact conductance laws (ShearedBedCase.contact_law)
CONTACT_LAWS = ("sqrt_area", "area")


@dataclasses.dataclass(frozen=True)
class ShearedBedCase:
    """One sheared-bed run (paper Sect. 4, Fig. 7, Table 4), validated on construction.

    Dimensionless inputs (allowed ranges are Table 4's where the paper gives one):
      volume_fraction           phi_p, [0.30, 0.64] (the range the start packing reaches)
      shear_rate_dimensionless  gamma_dot = gamma d_p^(3/2) / sqrt(k_n/rho_p) (Eq. 16), [1e-4, 1e-1]
      peclet                    Pe = (d_p/2)^2 gamma rho_p c_p / lambda_p (Eq. 20), [1e-2, 1e2]
      biot                      Bi = alpha d_p / lambda_p (Eq. 21), [0, 25]
      restitution               e, (0, 1]   (paper: 0.9)
      friction                  mu, [0, 1]  (paper: 0.1)
      height_ratio              H/d_p >= 15 (paper: 15), at most 60
      length_ratio, width_ratio L_x/d_p and L_z/d_p (periodic), [3, 60]
      thermal_layer_ratio       thickness of regions A and C in d_p, [0.5, 3]
    Scales (SI): particle_diameter [m], particle_density [kg m-3], thermal_conductivity
    [W m-1 K-1], shear_rate gamma [s-1], temperature_top > temperature_bottom > 0 [K].
    """

    volume_fraction: float = 0.64
    shear_rate_dimensionless: float = 1e-1
    peclet: float = 0.01
    biot: float = 1e-4
    restitution: float = 0.9
    friction: float = 0.1
    height_ratio: float = 15.0
    length_ratio: int = 10
    width_ratio: int = 10
    thermal_layer_ratio: float = 1.0
    particle_diameter: float = 1.0
    particle_density: float = 1.0
    thermal_conductivity: float = 1.0
    shear_rate: float = 1.0
    poisson_ratio: float = 0.45
    temperature_top: float = 400.0
    temperature_bottom: float = 300.0
    #: starting temperature field: "linear", "fin" (Eq. 36 with initial_morphology) or "uniform"
    initial_profile: str = "linear"
    #: g* used for the "fin" starting profile (Eq. 36, paper exponent convention)
    initial_morphology: float = 0.5
    #: the contact conductance law: "sqrt_area" (Eq. 10 as printed, G = 2 lambda_p sqrt(A_co))
    #: or "area" (G proportional to A_co, 2 lambda_p A_co / sqrt(A_ref), equal to Eq. 10 at
    #: the overlap contact_reference_overlap; issue 21's test of Fig. 9a's slope 2)
    contact_law: str = "sqrt_area"
    #: delta / d_p at which the "area" law equals Eq. 10
    contact_reference_overlap: float = 1e-2
    seed: int = 1
    #: start packing of the bed spheres (liggghts.deck.initial_packing): "amorphous" (random
    #: insertion + soft-sphere energy minimisation, Q6 ~ 0.05) or "lattice" (stacked square
    #: planes with vacancies: crystalline, Q6 0.52 after slow shear; for comparison only)
    start: str = "amorphous"
    #: wall layers: square lattice with this spacing in d_p (below 1: denser than the bed's
    #: start lattice, so the layers are incommensurate and cannot slide along it) ...
    wall_spacing_ratio: float = 0.8
    #: ... and each wall sphere shifted in y by a uniform random amount within +-this (d_p)
    wall_roughness: float = 0.25
    #: Table 5's time steps are exactly gamma_dot / (40 gamma), i.e. t_co / 64.3 at e = 0.9
    strain_per_step_over_rate: float = 1.0 / 40.0

    def __post_init__(self) -> None:
        choice("start", self.start, START_VOLUME_FRACTION)
        low, high = START_VOLUME_FRACTION[self.start]
        try:
            in_range("volume_fraction", self.volume_fraction, low, high)
        except ValueError as error:
            raise ValidationError("volume_fraction", f"{error} (reachable by start = "
                                                     f"{self.start!r})") from None
        in_range("shear_rate_dimensionless", self.shear_rate_dimensionless, 1e-4, 1e-1)
        in_range("peclet", self.peclet, 1e-2, 1e2)
        in_range("biot", self.biot, 0.0, 25.0)
        in_range("restitution", self.restitution, 0.0, 1.0, low_open=True)
        in_range("friction", self.friction, 0.0, 1.0)
        in_range("height_ratio", self.height_ratio, 15.0, 60.0)
        for name in ("length_ratio", "width_ratio"):
            integer(name, getattr(self, name), 3, 60)  # whole diameters (periodic box)
        in_range("thermal_layer_ratio", self.thermal_layer_ratio, 0.5, 3.0)
        for name, unit in (("particle_diameter", "m"), ("particle_density", "kg m-3"),
                           ("thermal_conductivity", "W m-1 K-1"), ("shear_rate", "s-1")):
            in_range(name, getattr(self, name), 0.0, math.inf, low_open=True,
                         high_open=True, unit=unit)
        in_range("poisson_ratio", self.poisson_ratio, 0.0, 0.5, high_open=True)
        in_range("temperature_bottom", self.temperature_bottom, 0.0, math.inf,
                     low_open=True, high_open=True, unit="K")
        in_range("temperature_top", self.temperature_top, float(self.temperature_bottom),
                     math.inf, low_open=True, high_open=True, unit="K (above temperature_bottom)")
        choice("initial_profile", self.initial_profile, ("linear", "fin", "uniform"))
        in_range("initial_morphology", self.initial_morphology, 0.0, 1e6, low_open=True)
        choice("contact_law", self.contact_law, CONTACT_LAWS)
        in_range("contact_reference_overlap", self.contact_reference_overlap, 0.0, 0.5,
                 low_open=True, unit="d_p")
        in_range("strain_per_step_over_rate", self.strain_per_step_over_rate, 1e-3, 0.1)
        in_range("wall_spacing_ratio", self.wall_spacing_ratio, 0.5, 1.0)
        in_range("wall_roughness", self.wall_roughness, 0.0, 0.4)
        integer("seed", self.seed, 1)
        number = self.contact_conduction_number
        if number >= 1.0:
            law = ("Eq. 10" if self.contact_law == "sqrt_area" else
                   f"the area law, equal to Eq. 10 at contact_reference_overlap = "
                   f"{plain(self.contact_reference_overlap)}")
            raise ValueError(
                f"strain_per_step_over_rate = {plain(self.strain_per_step_over_rate)} is outside "
                f"the allowed range for peclet = {plain(self.peclet)} and "
                f"shear_rate_dimensionless = {plain(self.shear_rate_dimensionless)}: the "
                f"explicit contact conduction ({law}) would be unstable, "
                f"dt sum G / (m c_p) = {number:.2f} >= 1 "
                f"(estimated for {CONTACTS_BOUND} contacts at {OVERLAP_BOUND:.0%} overlap); "
                f"use strain_per_step_over_rate < "
                f"{self.strain_per_step_over_rate / number:.3g} or a larger peclet"
                + ("" if self.contact_law == "sqrt_area" else
                   " or a larger contact_reference_overlap"))

    @property
    def contact_conduction_number(self) -> float:
        """dt sum_j G_ij / (m c_p) of a particle with CONTACTS_BOUND contacts at
        OVERLAP_BOUND overlap, G = 2 lambda_p sqrt(A_co), A_co = pi r delta (Eq. 10): LIGGGHTS
        integrates Temp explicitly, stable while this is below 1 (Gershgorin). With Eq. 20,
        lambda_p / (rho c_p d^2) = gamma / (4 Pe), so it is 3.2 gamma dt / Pe here."""
        radius = 0.5 * self.particle_diameter
        conductance = CONTACTS_BOUND * 2.0 * self.thermal_conductivity * math.sqrt(
            math.pi * radius * OVERLAP_BOUND * self.particle_diameter)
        heat_capacity = (self.particle_density * math.pi * self.particle_diameter ** 3 / 6.0
                         * self.heat_capacity)  # m c_p [J/K], c_p from Eq. 20
        if self.contact_law == "area":  # G grows as sqrt(delta / delta_ref) beyond Eq. 10's
            conductance *= math.sqrt(OVERLAP_BOUND / self.contact_reference_overlap)
        return self.time_step * conductance / heat_capacity

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_mapping(cls, data: dict[str, Any]) -> "ShearedBedCase":
        """Build from a dict; unknown keys raise ValueError listing the known ones."""
        known = {field.name for field in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown case field(s) {', '.join(unknown)}; "
                             f"known: {', '.join(sorted(known))}")
        return cls(**data)

    @classmethod
    def from_file(cls, path: str | Path) -> "ShearedBedCase":
        """Read a case file: TOML (``.toml``, optional ``[case]`` table) or JSON (``.json``)."""
        path = Path(path)
        text = path.read_text()
        try:
            data = json.loads(text) if path.suffix == ".json" else tomllib.loads(text)
        except (json.JSONDecodeError, tomllib.TOMLDecodeError) as error:
            raise ValueError(f"case file {path}: cannot be parsed: {error}") from None
        if not isinstance(data, dict) or not data:
            raise ValueError(f"case file {path}: empty; it needs a [case] table with the "
                             f"case's fields (an empty file would run every default unseen)")
        data = data.get("case", data)
        if not isinstance(data, dict):
            raise ValueError(f"case file {path}: [case] must be a table of the case's fields")
        try:
            return cls.from_mapping(data)
        except (ValueError, TypeError) as error:
            raise ValueError(f"case file {path}: {error}") from None

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        for name, default in LATER_FIELDS.items():
            if data[name] == default:
                del data[name]
        return data

    def require_printed_contact_law(self, where: str) -> None:
        """ValueError unless contact_law is Eq. 10 as printed: ``where`` (a bed whose DEM
        conducts by itself, LIGGGHTS or LAMMPS) knows no other law."""
        if self.contact_law != "sqrt_area":
            raise ValidationError("contact_law", f"{self.contact_law!r} needs the coupling "
                                                 f"loop's contact heat (coupling.lees_edwards); "
                                                 f"{where} conducts by Eq. 10 itself "
                                                 f"('sqrt_area')")

    def mechanics(self) -> dict[str, Any]:
        """The fields that make the DEM trajectory (all but :data:`THERMAL_FIELDS`)."""
        return {key: value for key, value in self.to_dict().items()
                if key not in THERMAL_FIELDS}

    def replace(self, **changes: Any) -> "ShearedBedCase":
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ particle scale
    @property
    def particle_radius(self) -> float:
        return 0.5 * self.particle_diameter

    @property
    def particle_volume(self) -> float:
        return math.pi * self.particle_diameter ** 3 / 6.0

    @property
    def particle_mass(self) -> float:
        return self.particle_density * self.particle_volume

    @property
    def particle_surface(self) -> float:
        return math.pi * self.particle_diameter ** 2

    @property
    def effective_mass(self) -> float:
        """m_eff = m_i m_j / (m_i + m_j) = m/2 for equal spheres [kg]."""
        return 0.5 * self.particle_mass

    @property
    def effective_radius(self) -> float:
        """r_eff = r_i r_j / (r_i + r_j) = d_p/4 for equal spheres [m]."""
        return 0.25 * self.particle_diameter

    @property
    def characteristic_velocity(self) -> float:
        """v_char = gamma d_p [m s-1]; it cancels out of k (Appendix 1), but not out of Y_eff."""
        return self.shear_rate * self.particle_diameter

    # ------------------------------------------------------------------ contact model
    @property
    def spring_stiffness(self) -> float:
        """k_n = rho_p d_p^3 (gamma / gamma_dot)^2 [N m-1], Eq. 16 solved for k_n."""
        return (self.particle_density * self.particle_diameter ** 3
                * (self.shear_rate / self.shear_rate_dimensionless) ** 2)

    @property
    def effective_youngs_modulus(self) -> float:
        """Y_eff from Eq. 40 (equivalently Eq. 39 solved for Y_eff) [Pa]."""
        k = self.spring_stiffness
        denominator = ((16.0 / 15.0) ** 0.8 * self.effective_radius ** 0.4
                       * self.effective_mass ** 0.2 * self.characteristic_velocity ** 0.4)
        return (k / denominator) ** 1.25

    @property
    def youngs_modulus(self) -> float:
        """The particle Young's modulus LIGGGHTS reads: Y = 2 (1 - nu^2) Y_eff [Pa].

        LIGGGHTS forms Y_eff = 1 / ((1-nu_i^2)/Y_i + (1-nu_j^2)/Y_j). With nu = 0.45 and
        v_char = gamma d_p this Y is the column of Table 5 (1.32e3 ... 4.18e10 at d_p = rho_p =
        gamma = 1) to three digits; Eq. 40's Y_eff itself is smaller by 2 (1 - nu^2) = 1.595.
        """
        return 2.0 * (1.0 - self.poisson_ratio ** 2) * self.effective_youngs_modulus

    def spring_stiffness_from_modulus(self) -> float:
        """k_n from Eq. 39 with Y_eff; equals :attr:`spring_stiffness` (consistency check)."""
        root_r = math.sqrt(self.effective_radius)
        y_eff = self.effective_youngs_modulus
        return (16.0 / 15.0 * root_r * y_eff * (15.0 * self.effective_mass
                * self.characteristic_velocity ** 2 / (16.0 * root_r * y_eff)) ** 0.2)

    @property
    def damping_coefficient(self) -> float:
        """eta = sqrt(4 m_eff k / (1 + (pi/ln e)^2)) [N s m-1], Eq. 41 (with the square, as in
        LIGGGHTS' hooke model; Eq. 41 as printed drops it). Infinite-free: e = 1 gives 0."""
        if self.restitution >= 1.0:
            return 0.0
        return math.sqrt(4.0 * self.effective_mass * self.spring_stiffness
                         / (1.0 + (math.pi / math.log(self.restitution)) ** 2))

    @property
    def contact_time(self) -> float:
        """t_co = pi / omega with omega^2 = k/m_eff - eta^2/(4 m_eff^2) [s], Eqs. 4-5."""
        m, k, eta = self.effective_mass, self.spring_stiffness, self.damping_coefficient
        return math.pi / math.sqrt(k / m - eta ** 2 / (4.0 * m * m))

    @property
    def time_step(self) -> float:
        """Delta t = (gamma_dot / 40) / gamma [s]: Table 5 exactly (t_co / 64.3 at e = 0.9)."""
        return self.strain_per_step_over_rate * self.shear_rate_dimensionless / self.shear_rate

    @property
    def steps_per_strain(self) -> float:
        return 1.0 / (self.shear_rate * self.time_step)

    # ------------------------------------------------------------------ thermal
    @property
    def heat_capacity(self) -> float:
        """c_p = Pe lambda_p / (rho_p (d_p/2)^2 gamma) [J kg-1 K-1], Eq. 20 solved for c_p."""
        return (self.peclet * self.thermal_conductivity
                / (self.particle_density * self.particle_radius ** 2 * self.shear_rate))

    @property
    def heat_transfer_coefficient(self) -> float:
        """alpha = Bi lambda_p / d_p [W m-2 K-1], Eq. 21."""
        return self.biot * self.thermal_conductivity / self.particle_diameter

    @property
    def pi_number(self) -> float:
        """Pi = Pe / Bi = rho_p c_p d_p gamma / alpha, Eq. 22 (inf when Bi = 0)."""
        return math.inf if self.biot == 0 else self.peclet / self.biot

    @property
    def fluid_temperature(self) -> float:
        """T_f = (T_top + T_bot) / 2 (Sect. 4) [K]."""
        return 0.5 * (self.temperature_top + self.temperature_bottom)

    @property
    def thermal_diffusivity(self) -> float:
        """a = lambda_p / (rho_p c_p) [m2 s-1], Eq. 7."""
        return self.thermal_conductivity / (self.particle_density * self.heat_capacity)

    # ------------------------------------------------------------------ geometry (Fig. 7)
    @property
    def bed_height(self) -> float:
        """H [m]: the gap between the contact surfaces of the two rough wall layers."""
        return self.height_ratio * self.particle_diameter

    @property
    def box_length(self) -> float:
        return self.length_ratio * self.particle_diameter

    @property
    def box_width(self) -> float:
        return self.width_ratio * self.particle_diameter

    @property
    def bottom_wall_centre(self) -> float:
        """y of the bottom wall layer's centres (the box spans 0 .. box_height) [m]."""
        return self.particle_diameter

    @property
    def top_wall_centre(self) -> float:
        return self.bottom_wall_centre + self.bed_height + self.particle_diameter

    @property
    def box_height(self) -> float:
        return self.top_wall_centre + self.particle_diameter

    @property
    def region_b_bounds(self) -> tuple[float, float]:
        """(y_low, y_high) of region B: the bed less a layer of thermal_layer_ratio d_p at the
        top (region A, T_top) and at the bottom (region C, T_bot), wall layers included in A/C."""
        layer = self.thermal_layer_ratio * self.particle_diameter
        low = self.bottom_wall_centre + 0.5 * self.particle_diameter + layer
        high = self.top_wall_centre - 0.5 * self.particle_diameter - layer
        return low, high

    @property
    def region_b_height(self) -> float:
        low, high = self.region_b_bounds
        return high - low

    @property
    def bed_particle_count(self) -> int:
        """Bed spheres for volume_fraction in H x L_x x L_z (wall layers not counted)."""
        volume = self.bed_height * self.box_length * self.box_width
        return int(round(self.volume_fraction * volume / self.particle_volume))

    @property
    def wall_lattice(self) -> tuple[int, int]:
        """Wall spheres per layer along x and z (spacing <= wall_spacing_ratio d_p)."""
        return (math.ceil(self.length_ratio / self.wall_spacing_ratio - 1e-9),
                math.ceil(self.width_ratio / self.wall_spacing_ratio - 1e-9))

    @property
    def wall_particle_count(self) -> int:
        """Two square layers of overlapping rough-wall spheres (see wall_spacing_ratio)."""
        nx, nz = self.wall_lattice
        return 2 * nx * nz

    @property
    def wall_speed(self) -> float:
        """Speed of each wall layer, +-gamma (y_top_wall - y_bottom_wall)/2 [m s-1]."""
        return 0.5 * self.shear_rate * (self.top_wall_centre - self.bottom_wall_centre)

    @property
    def reference_gradient(self) -> float:
        """dT/dy imposed between the inner edges of A and C [K m-1] (for q_s, Eq. 15)."""
        return (self.temperature_top - self.temperature_bottom) / self.region_b_height

    @property
    def reference_flux(self) -> float:
        """q_s = -lambda_p dT/dy [W m-2], Eq. 15 (negative: heat flows down, -y)."""
        return -self.thermal_conductivity * self.reference_gradient

    def summary(self) -> dict[str, float]:
        """The derived parameters, for logs and results files."""
        names = ("spring_stiffness", "effective_youngs_modulus", "youngs_modulus",
                 "damping_coefficient", "contact_time", "time_step", "steps_per_strain",
                 "heat_capacity", "heat_transfer_coefficient", "pi_number", "fluid_temperature",
                 "bed_particle_count", "wall_particle_count", "wall_speed", "region_b_height",
                 "reference_flux")
        return {name: getattr(self, name) for name in names}


# ---------------------------------------------------------------------- the paper's bed figures
#: case files of the paper's bed figures: ``[case]`` fields and ``[paper] figure``, the
#: paper's table of the figure in pyutils/data/forgber2017.toml (g*, its source)
CASES = Path(__file__).resolve().parent / "cases"
#: the fields of a figure's case file that the sheared_bed stage and the rate study take over
FIGURE_FIELDS = ("peclet", "biot", "initial_profile")


def figure_spec(figure: str) -> dict[str, Any]:
    """The fields :data:`FIGURE_FIELDS` of ``liggghts/cases/<figure>.toml`` plus ``paper_g``
    (the paper's g*: the ``morphology`` of the paper table its ``[paper] figure`` names).

    >>> figure_spec("fig5_low_biot")
    {'peclet': 0.01, 'biot': 0.0001, 'initial_profile': 'linear', 'paper_g': 1500.0}
    """
    path = CASES / f"{figure}.toml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in CASES.glob("*.toml")))
        raise ValueError(f"figure = {figure!r} has no case file in {CASES}; known: {known}")
    data = tomllib.loads(path.read_text())
    spec = {name: data["case"][name] for name in FIGURE_FIELDS}
    spec["paper_g"] = float(paper_values(data["paper"]["figure"])["morphology"])
    return spec
