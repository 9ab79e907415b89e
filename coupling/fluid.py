"""A fluid that warms and cools: the 1-D fluid temperature of the sheared periodic box, with
heat transfer coefficients per particle from a registered Nusselt correlation (Gunn by
default) and a stable particle-fluid heat exchange (issue 6; the fluid model the paper names
as future work, Sect. 2, 3.3, 5).

Why one dimension is enough here
--------------------------------
The paper's box (Sect. 4, Fig. 7) is periodic in the flow direction x and the spanwise
direction z and is driven by a homogeneous simple shear: every statistical quantity (particle
volume fraction phi_p, temperature, velocity fluctuations) depends on the gradient direction y
only, and so do the particle heat sources that the fluid receives once they are averaged over
a plane y = const. The plane-averaged fluid energy equation therefore keeps only its y terms;
what the x-z averaging drops are correlations of fluctuations (dispersion), small for the
inertial particles of the paper, which do not move the gas. A 3-D fluid field would carry the
same mean at far higher cost; scenes that are not homogeneous in x and z need OpenFOAM (see
``openfoam_cases/fluid_column``).

The model (finite volumes in y, backward Euler in time)
------------------------------------------------------
Fluid-phase energy of the two-fluid model (Kuipers et al. 1992, the paper's Ref. [24]) on N
equal cells of height dy spanning [bottom, top], cross-section A_xz = L_x L_z::

    d/dt(eps rho_f c_f T_f) + d/dy(rho_f c_f F T_f / A_xz) = d/dy(eps lambda_f dT_f/dy)
        + s_p + rho_f c_f eps k_r (T_r - T_f)                                          (F1)

    s_p = (1/V_cell) sum_i w_ik alpha_i S_i (T_s,i - T_f,i)     (Eq. 11 summed over a cell) (F2)

with eps the voidage of each cell (1 - the particle volume in it / V_cell, each sphere split
exactly between the cells it spans: spherical caps), F the volume flux of gas through a face:
the optional through-flow u_s A_xz (superficial velocity u_s along y) plus the displacement
flux that keeps the gas volume of every cell consistent with eps when particles move, and
k_r an optional renewal rate (gas exchanged with a supply at T_r, e.g. a cross-flow along x
with residence time L_x/u_x; the paper's fixed T_f is the limit k_r -> inf). The surface
weights w_ik are the fractions of particle i's surface in cell k: a spherical zone has area
2 pi R h (Archimedes), so w_ik is the fraction of the diameter inside cell k. The same weights
interpolate the fluid temperature seen by a particle, T_f,i = sum_k w_ik T_f,k, and spread its
heat over the cells: what one particle gives, the cells receive, exactly.

Heat transfer coefficient (paper Eq. 21 with Nu from pyutils.correlations)::

    alpha_i = Nu_i lambda_f / d_p,i,  Nu_i = Nu_Gunn(Re_i, Pr, eps_i) (default)
                                        or any correlation registered in
                                        pyutils.correlations (Ranz-Marshall, Whitaker, ...)
                                        (or a fixed alpha: correlation = "constant")
    Re_i = eps_i rho_f |v_i - u_f,i| d_p,i / mu_f                                        (F3)

(superficial slip velocity, as CFDEM's heatTransferGunn uses it), with u_f,i the local fluid
velocity: the volume-weighted mean velocity of the particles in the cells the particle spans
(for inertial particles the gas follows the mean shear, so the slip is the particle's velocity
fluctuation) plus the interstitial through-flow u_s/eps along y.

The exchange (issue 6, item 3)
------------------------------
One coupling interval dt runs in the Fig. 1 order, extended by the fluid:

1. :meth:`FluidColumn.surface_conditions` bins the particles (voidage, local mean velocity),
   evaluates alpha_i and returns alpha_i and T_f,i for the particle solver;
   * ``exchange="semi_implicit"`` (default): T_f,i comes from a predictor solve of (F1) with the
     exchange implicit in the fluid temperature and explicit in the particle surface
     temperature, sum_i G_i (T_s,i^n - T_f,i^(n+1)), G_i = alpha_i S_i (CFDEM's implicit heat
     transfer: Sp = -G, Su = G T_s);
   * ``exchange="explicit"``: T_f,i is the fluid at the start of the interval.
2. The particle solver (parscale) advances with alpha_i, T_f,i and reports the heat each
   particle took from the fluid.
3. :meth:`FluidColumn.exchange` advances (F1) with exactly that heat as the source (the
   corrector), so fluid + particles conserve energy to round-off with either scheme.

Stability, lumped particles (x = dt alpha S / (m c_p), r = fluid-to-solid heat capacity per
particle, eps rho_f c_f V_cell / sum m c_p; the difference D = T_p - T_f is multiplied by g
per interval):

    explicit, explicit-Euler particle:   g = 1 - x (1 + 1/r)          stable iff x <= 2 r/(1 + r)
    explicit, implicit particle (parscale backward Euler/BDF2):
                                         g = 1 - x (1 + 1/r)/(1 + x)  stable iff r >= 1 or
                                                                      x <= 2 r/(1 - r)
    semi-implicit, implicit particle:    g = 1 - x (1 + 1/r)/((1 + x)(1 + x/r)),
                                         0 < g < 1 for all x, r: unconditionally stable and
                                         free of oscillations.

So the explicit exchange fails for gas-like ratios r << 1 once dt alpha S exceeds about twice
the fluid's heat capacity, while the semi-implicit one holds (chart:
``results/fluid_bed/exchange_stability.png``, :func:`amplification_factor`).

Bad input (issue 6, item 6): every field is checked when the column is built and a ValueError
names the field and its allowed range. The grid rule: at least
:data:`MINIMUM_CELLS_ACROSS_BED` = 3 cells across the bed height H = top - bottom (a coarser
grid cannot hold a profile between the hot layer A, the centre B and the cold layer C), and no
cell thinner than the particle diameter (unresolved CFD-DEM: a cell's voidage is an average
over at least one particle; it also lets each sphere span at most two cells). Particles larger
than a cell are refused when they arrive.

Energy ledger: :meth:`FluidColumn.energy_ledger` books the fluid's stored heat
sum_k eps_k rho_f c_f V_k T_k (relative to 0 K, as parscale's stored_heat) against the heat from
the particles, boundary conduction, advected enthalpy and renewal; its residual is round-off.

Plugging in: a FluidColumn implements the coupling loop's alpha/T_f interface
(:class:`coupling.fluid_exchange.FluidExchange`: ``heat_transfer(particles)``, ``exchanged``,
``fields``), so ``coupling.bed.CoupledBed(case, directory, fluid=FluidColumn.for_sheared_bed(
case, ...))`` runs the fluid-coupled bed. Without that loop, call, per coupling interval,
``alpha, T_f = fluid.surface_conditions(positions, velocities, radii, surface_temperature=T_s,
time_step=dt)``, steps parscale with them, then ``fluid.exchange(heat_to_fluid, dt)`` with
``heat_to_fluid = -(fluid_heat_after - fluid_heat_before)`` from parscale, per particle, in
the same order.
"""
from __future__ import annotations

import inspect
import math
import tomllib
from pathlib import Path

import numpy as np
from scipy.linalg import solve_banded

from coupling.fluid_exchange import ConstantExchange
from pyutils import correlations
from pyutils.validation import (ValidationError, choice, in_range, integer, per_particle,
                                positive, real)

__all__ = ["FluidColumn", "MINIMUM_CELLS_ACROSS_BED", "EXCHANGES", "BOUNDARIES",
           "amplification_factor", "explicit_stability_limit", "sphere_split"]

#: the grid rule: no fewer cells across the bed height
MINIMUM_CELLS_ACROSS_BED = 3
#: a computed cell voidage below this means overlapping particle data, not a bed
MINIMUM_VOIDAGE = 0.05
#: besides the registered correlations (pyutils.correlations.names()): a fixed alpha
CONSTANT = "constant"
EXCHANGES = ("semi_implicit", "explicit")
BOUNDARIES = ("adiabatic", "fixed", "periodic")


# ---------------------------------------------------------------------------- pure parts
def sphere_split(centre_y: np.ndarray, radii: np.ndarray, bottom: float, cell_size: float,
                 cells: int, periodic: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split spheres between the (at most two) cells they span.

    Returns ``(index, surface_weight, volume)``, each (n, 2): the lower and upper cell of each
    sphere, the fractions of its surface in them (a spherical zone of height h has area
    2 pi R h, so the fraction is h / 2R) and the sphere volume in them (caps, pi h^2 (3R - h)/3).
    Requires 2R <= cell_size. Outside a non-periodic domain, volume is dropped and the surface
    weights are renormalised over the inside; a sphere wholly outside goes to the nearest cell
    with weight 1 and no volume. Periodic domains wrap positions and indices.

    >>> index, weight, volume = sphere_split(np.array([1.0]), np.array([0.5]), 0.0, 1.0, 3,
    ...                                      False)
    >>> index.tolist(), weight.tolist(), np.round(volume, 6).tolist()
    ([[0, 1]], [[0.5, 0.5]], [[0.261799, 0.261799]])
    """
    height = cells * cell_size
    relative = np.asarray(centre_y, dtype=float) - bottom
    if periodic:
        relative = np.mod(relative, height)
    radii = np.asarray(radii, dtype=float)
    lower = np.floor((relative - radii) / cell_size).astype(np.int64)
    face = (lower + 1) * cell_size
    below = np.clip(face - relative + radii, 0.0, 2.0 * radii)  # cap height h below the face
    fraction_below = below / (2.0 * radii)
    volume_below = math.pi * below**2 * (3.0 * radii - below) / 3.0
    volume_sphere = 4.0 / 3.0 * math.pi * radii**3
    index = np.stack([lower, lower + 1], axis=1)
    weight = np.stack([fraction_below, 1.0 - fraction_below], axis=1)
    volume = np.stack([volume_below, volume_sphere - volume_below], axis=1)
    if periodic:
        return np.mod(index, cells), weight, volume
    inside = (index >= 0) & (index < cells)
    volume = np.where(inside, volume, 0.0)
    weight = np.where(inside, weight, 0.0)
    total = weight.sum(axis=1)
    outside = total <= 0.0
    total[outside] = 1.0
    weight = weight / total[:, None]
    if np.any(outside):
        nearest = np.clip(lower[outside], 0, cells - 1)
        index[outside, 0] = nearest
        weight[outside] = (1.0, 0.0)
    return np.clip(index, 0, cells - 1), weight, volume


def amplification_factor(scheme: str, dimensionless_time_step, capacity_ratio,
                         particle: str = "implicit"):
    """Per-interval factor g on D = T_p - T_f of one lumped particle and its fluid.

    ``dimensionless_time_step`` x = dt alpha S / (m c_p), ``capacity_ratio`` r = C_fluid / (m c_p)
    (both > 0, broadcast). ``scheme`` "explicit" (fluid lagged) or "semi_implicit" (predictor
    implicit in T_f, conservative corrector); ``particle`` "implicit" (backward Euler, what
    parscale's implicit integrators do for a lumped particle) or "explicit" (explicit Euler).
    |g| > 1 is unstable, g < 0 oscillates. See the module docstring for the derivation.

    >>> float(amplification_factor("explicit", 3.0, 1.0, particle="explicit"))
    -5.0
    >>> 0 < float(amplification_factor("semi_implicit", 1e3, 1e-3)) < 1
    True
    """
    x = np.asarray(dimensionless_time_step, dtype=float)
    r = np.asarray(capacity_ratio, dtype=float)
    if choice("particle", particle, ("implicit", "explicit")) == "explicit":
        particle_response = x  # particle change per unit (T_f - T_p) seen
    else:
        particle_response = x / (1.0 + x)
    if choice("scheme", scheme, EXCHANGES) == "explicit":
        seen = 1.0  # (T_f seen - T_p^n) / (T_f^n - T_p^n)
    else:
        seen = 1.0 / (1.0 + x / r)
    return 1.0 - particle_response * seen * (1.0 + 1.0 / r)


def explicit_stability_limit(capacity_ratio, particle: str = "implicit"):
    """Largest stable x = dt alpha S/(m c_p) of the explicit exchange at heat capacity ratio r
    (inf where it is unconditionally stable): 2r/(1 + r) with an explicit-Euler particle,
    2r/(1 - r) for r < 1 with an implicit particle.

    >>> round(float(explicit_stability_limit(1e-3, "explicit")), 9)
    0.001998002
    >>> float(explicit_stability_limit(2.0))
    inf
    """
    r = np.asarray(capacity_ratio, dtype=float)
    if choice("particle", particle, ("implicit", "explicit")) == "explicit":
        return 2.0 * r / (1.0 + r)
    with np.errstate(divide="ignore"):
        return np.where(r < 1.0, 2.0 * r / np.maximum(1.0 - r, 1e-300), np.inf)


# ---------------------------------------------------------------------------- the model
def couple_interval(fluid, solver, positions, velocities, radii, time_step: float) -> None:
    """One coupling interval between a fluid and a parscale solver outside a DEM: surface
    conditions from the fluid, the particles' step, then the heat they gave back to the fluid
    (parscale's -(change of fluid_heat))."""
    alpha, fluid_temperature = fluid.surface_conditions(
        positions, velocities, radii, surface_temperature=solver.surface_temperature,
        time_step=time_step)
    before = solver.fluid_heat
    solver.step(time_step, heat_transfer_coefficient=alpha, fluid_temperature=fluid_temperature)
    fluid.exchange(-(solver.fluid_heat - before), time_step)


class FluidColumn:
    """The 1-D fluid temperature of a bed homogeneous in x and z (see the module docstring).

    Parameters (SI; every one validated here, before anything runs)
    ----------
    bottom, top : float
        Extent of the fluid domain along y [m] (the bed height H = top - bottom).
    cells : int
        Number of finite-volume cells; H / cells must lie in [particle_diameter, H / 3].
    cross_section : float
        A_xz = L_x L_z [m2], > 0.
    particle_diameter : float
        Largest particle diameter d_p [m] (for the grid rule).
    density, heat_capacity, conductivity, viscosity : float
        Fluid rho_f [kg m-3], c_f [J kg-1 K-1], lambda_f [W m-1 K-1] (>= 0), mu_f [Pa s];
        the others > 0.
    initial_temperature : float or array (cells,)
        Starting fluid temperature [K], > 0.
    boundary : "adiabatic" | "fixed" | "periodic"
        Walls without conduction, walls held at ``bottom_temperature``/``top_temperature``, or a
        periodic column.
    through_flow_velocity : float
        Superficial gas velocity u_s along +y [m s-1] (any sign; 0 = none). It enters through the
        upstream face at the wall temperature ("fixed") or ``inlet_temperature``.
    renewal_rate, renewal_temperature : float
        k_r [s-1] >= 0 and T_r [K] of (F1)'s renewal term (cross-flow supply).
    voidage : None, float or array (cells,)
        Imposed voidage in (0, 1] (frozen bed); None (default): computed from the particles.
    fixed_solid_volume : float or array (cells,)
        Volume of solids that do not exchange and do not move in y (e.g. the rough wall
        layers' halves inside the domain) [m3], in [0, cell volume); counted in the voidage.
    correlation : "gunn" | "ranz_marshall" | "whitaker" | ... | "constant"
        A correlation registered in pyutils.correlations (``names()``), or "constant": the
        paper's fixed alpha
        (``heat_transfer_coefficient`` [W m-2 K-1] >= 0) with a fluid that warms.
    extrapolate : bool
        Passed to the correlation: allow Re and voidage outside its fitted range.
    exchange : "semi_implicit" | "explicit"
    """

    def __init__(self, *, bottom: float, top: float, cells: int, cross_section: float,
                 particle_diameter: float, density: float, heat_capacity: float,
                 conductivity: float, viscosity: float, initial_temperature=293.15,
                 boundary: str = "adiabatic", bottom_temperature: float | None = None,
                 top_temperature: float | None = None, through_flow_velocity: float = 0.0,
                 inlet_temperature: float | None = None, renewal_rate: float = 0.0,
                 renewal_temperature: float | None = None, voidage=None,
                 fixed_solid_volume=0.0,
                 correlation: str = "gunn", extrapolate: bool = False,
                 exchange: str = "semi_implicit", heat_transfer_coefficient=None):
        self.bottom = real("bottom", bottom, unit="m")
        self.top = in_range("top", top, self.bottom, low_open=True, unit="m (above bottom)")
        self.height = self.top - self.bottom
        self.particle_diameter = positive("particle_diameter", particle_diameter, unit="m")
        if isinstance(cells, bool) or not isinstance(cells, (int, np.integer)):
            integer("cells", cells, MINIMUM_CELLS_ACROSS_BED,
                    max(int(self.height // self.particle_diameter + 1e-9),
                        MINIMUM_CELLS_ACROSS_BED))  # raises: not an integer
        if cells < MINIMUM_CELLS_ACROSS_BED:
            raise ValidationError("cells",
                f"cells = {cells} is outside the allowed range [{MINIMUM_CELLS_ACROSS_BED}, "
                f"{int(self.height // self.particle_diameter)}]: the fluid grid is coarser than "
                f"the bed (cell size {self.height / max(cells, 1):g} m > H/"
                f"{MINIMUM_CELLS_ACROSS_BED} = {self.height / MINIMUM_CELLS_ACROSS_BED:g} m; at "
                f"least {MINIMUM_CELLS_ACROSS_BED} cells across the bed height H = "
                f"{self.height:g} m are needed)")
        self.cells = int(cells)
        self.cell_size = self.height / self.cells
        if self.cell_size < self.particle_diameter * (1.0 - 1e-12):
            raise ValidationError("cells",
                f"cells = {cells} is outside the allowed range [{MINIMUM_CELLS_ACROSS_BED}, "
                f"{int(self.height // self.particle_diameter + 1e-9)}]: cell size "
                f"{self.cell_size:g} m is finer than the particle diameter "
                f"{self.particle_diameter:g} m (unresolved cells must hold at least one "
                f"particle diameter)")
        self.cross_section = positive("cross_section", cross_section, unit="m2")
        self.density = positive("density (fluid rho_f)", density, unit="kg m-3")
        self.heat_capacity = positive("heat_capacity (fluid c_f)", heat_capacity,
                                      unit="J kg-1 K-1")
        self.conductivity = positive("conductivity (fluid lambda_f)", conductivity,
                                     allow_zero=True, unit="W m-1 K-1")
        self.viscosity = positive("viscosity (fluid mu_f)", viscosity, unit="Pa s")
        self.boundary = choice("boundary", boundary, BOUNDARIES)
        self.correlation = choice("correlation", correlation,
                                  (*correlations.names(), CONSTANT))
        self.exchange_scheme = choice("exchange", exchange, EXCHANGES)
        self.extrapolate = bool(extrapolate)
        if self.correlation == CONSTANT:
            if heat_transfer_coefficient is None:
                raise ValidationError("heat_transfer_coefficient",
                                      "correlation = 'constant' needs heat_transfer_coefficient "
                                      "in [0, inf) W m-2 K-1")
            self.heat_transfer_coefficient = positive("heat_transfer_coefficient",
                                                      heat_transfer_coefficient,
                                                      allow_zero=True, unit="W m-2 K-1")
        elif heat_transfer_coefficient is not None:
            raise ValidationError("heat_transfer_coefficient",
                                  f"heat_transfer_coefficient is only used with correlation = "
                                  f"'constant' (got correlation = {self.correlation!r})")
        else:
            self.heat_transfer_coefficient = None
        initial = per_particle("initial_temperature", initial_temperature, self.cells,
                               unit="K", item="cell")
        self.temperature = initial.copy()
        if self.boundary == "fixed":
            if bottom_temperature is None or top_temperature is None:
                raise ValidationError("bottom_temperature",
                                      "boundary = 'fixed' needs bottom_temperature and "
                                      "top_temperature, each in (0, inf) K")
            self.bottom_temperature = positive("bottom_temperature", bottom_temperature,
                                               unit="K")
            self.top_temperature = positive("top_temperature", top_temperature, unit="K")
        else:
            self.bottom_temperature = self.top_temperature = None
        self.through_flow_velocity = real("through_flow_velocity", through_flow_velocity,
                                          unit="m s-1")
        default_inlet = float(np.mean(initial))
        self.inlet_temperature = positive("inlet_temperature", default_inlet
                                          if inlet_temperature is None else inlet_temperature,
                                          unit="K")
        self.renewal_rate = positive("renewal_rate", renewal_rate, allow_zero=True, unit="s-1")
        self.renewal_temperature = positive("renewal_temperature", default_inlet
                                            if renewal_temperature is None
                                            else renewal_temperature, unit="K")
        self.imposed_voidage = (None if voidage is None else
                                per_particle("voidage", voidage, self.cells, 0.0, 1.0,
                                             item="cell"))
        self.fixed_solid_volume = per_particle(
            "fixed_solid_volume", fixed_solid_volume, self.cells, 0.0,
            self.cell_size * self.cross_section, low_open=False, high_open=True,
            unit="m3 (below the cell volume)", item="cell")
        self.prandtl = self.heat_capacity * self.viscosity / max(self.conductivity, 1e-300)
        if self.correlation != CONSTANT:
            self._check_prandtl()
        # state
        self.cell_volume = self.cell_size * self.cross_section
        self.cell_centres = self.bottom + (np.arange(self.cells) + 0.5) * self.cell_size
        self.voidage = (np.ones(self.cells) if self.imposed_voidage is None
                        else self.imposed_voidage.copy())
        self.time = 0.0
        self.steps = 0
        self._previous_voidage: np.ndarray | None = None
        self._pending: dict | None = None
        self.last_reynolds = np.zeros(0)
        self.last_nusselt = np.zeros(0)
        self.last_predicted = None  # predicted cell temperatures of the last interval
        self._book = {"particles": 0.0, "boundary_conduction": 0.0, "advection": 0.0,
                      "renewal": 0.0}
        self._energy_start: float | None = None

    def _check_prandtl(self) -> None:
        if self.conductivity <= 0:
            raise ValueError("conductivity (fluid lambda_f) = 0 gives no heat transfer "
                             "coefficient (alpha = Nu lambda_f / d_p): use > 0 W m-1 K-1")
        correlations.correlation(self.correlation).check_prandtl(self.prandtl, self.extrapolate)

    # ------------------------------------------------------------------ construction helpers
    @classmethod
    def for_sheared_bed(cls, case, *, cells: int | None = None, **fluid) -> "FluidColumn":
        """A column over the gas of a :class:`liggghts.case.ShearedBedCase`: between the centre
        planes of the two rough wall layers (adiabatic walls: no gas crosses them, and no bed
        particle can, so the solid volume inside is constant), cross-section L_x L_z; the wall
        spheres' inner halves are ``fixed_solid_volume`` of the first and last cell. Default
        ``cells``: one per particle diameter. Starts at the case's T_f; ``fluid`` gives the
        fluid properties and options."""
        low, high = case.bottom_wall_centre, case.top_wall_centre
        if cells is None:
            cells = max(MINIMUM_CELLS_ACROSS_BED, int((high - low) // case.particle_diameter
                                                      + 1e-9))
        fixed = np.zeros(int(cells)) if isinstance(cells, (int, np.integer)) else 0.0
        if isinstance(fixed, np.ndarray) and fixed.size >= 2:
            half_sphere = case.particle_volume / 2.0
            per_layer = case.wall_particle_count // 2
            fixed[0] = fixed[-1] = per_layer * half_sphere
        fluid.setdefault("initial_temperature", case.fluid_temperature)
        fluid.setdefault("fixed_solid_volume", fixed)
        return cls(bottom=low, top=high, cells=cells,
                   cross_section=case.box_length * case.box_width,
                   particle_diameter=case.particle_diameter, **fluid)

    # ------------------------------------------------------------------ the interface
    @property
    def periodic(self) -> bool:
        return self.boundary == "periodic"

    @property
    def heat_capacity_per_cell(self) -> np.ndarray:
        """eps_k rho_f c_f V_k [J K-1]."""
        return self.voidage * self.density * self.heat_capacity * self.cell_volume

    def stored_heat(self) -> float:
        """Fluid heat content relative to 0 K, sum_k eps_k rho_f c_f V_k T_k [J]."""
        return float(self.heat_capacity_per_cell @ self.temperature)

    def surface_conditions(self, positions, velocities, radii, surface_temperature=None,
                           time_step: float | None = None, axis: int = 1, exchanging=None):
        """alpha_i [W m-2 K-1] and T_f,i [K] per particle for the coming interval.

        ``positions``, ``velocities``: (n, 3) [m], [m s-1]; ``radii`` (n,) [m]. The
        semi-implicit exchange also needs ``surface_temperature`` (n,) [K] at the start of the
        interval and ``time_step`` dt [s] (the coupling interval). ``exchanging`` (n,) bool,
        optional: particles that exchange heat with the fluid (default all); the others get
        alpha = 0 (e.g. the held regions A and C) but still displace fluid. Call
        :meth:`exchange` with the particles' heat, in the same order, to complete the interval.
        """
        positions = np.asarray(positions, dtype=float)
        velocities = np.asarray(velocities, dtype=float)
        count = positions.shape[0] if positions.ndim == 2 else -1
        if positions.ndim != 2 or velocities.shape != positions.shape:
            raise ValueError(f"positions and velocities must be (n, 3) arrays of the same "
                             f"shape, got {positions.shape} and {velocities.shape}")
        radii = np.broadcast_to(np.asarray(radii, dtype=float), (count,))
        if not np.all(np.isfinite(radii) & (radii > 0)):
            raise ValueError("radii must be finite and > 0 m")
        if np.any(2.0 * radii > self.cell_size * (1.0 + 1e-12)):
            raise ValueError(f"particle diameter {2 * radii.max():g} m is larger than the fluid "
                             f"cell size {self.cell_size:g} m (the grid rule)")
        if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(velocities))):
            raise ValueError("positions and velocities must be finite")
        if self._pending is not None:
            raise RuntimeError("surface_conditions called twice without exchange() between")
        if self.exchange_scheme == "semi_implicit":
            if surface_temperature is None or time_step is None:
                raise ValueError("the semi-implicit exchange needs surface_temperature (n,) [K] "
                                 "and time_step [s] in surface_conditions")
            dt = positive("time_step", time_step, unit="s")
            surface = np.broadcast_to(np.asarray(surface_temperature, dtype=float), (count,))
            if not np.all(np.isfinite(surface)):
                raise ValueError("surface_temperature must be finite")
        index, weight, volume = sphere_split(positions[:, axis], radii, self.bottom,
                                             self.cell_size, self.cells, self.periodic)
        flat = index.ravel()
        # voidage (F1) and the local mean particle velocity per cell
        if self.imposed_voidage is None:
            solid = np.bincount(flat, weights=volume.ravel(), minlength=self.cells)
            voidage = 1.0 - (solid + self.fixed_solid_volume) / self.cell_volume
            if np.any(voidage < MINIMUM_VOIDAGE):
                k = int(np.argmin(voidage))
                raise ValueError(f"voidage computed from particle volumes = {voidage[k]:.4g} in "
                                 f"cell {k} is below {MINIMUM_VOIDAGE} (overlapping or "
                                 f"misplaced particles; use coarser cells)")
        else:
            voidage = self.imposed_voidage
        solid_weight = np.bincount(flat, weights=volume.ravel(), minlength=self.cells)
        mean_velocity = np.zeros((self.cells, velocities.shape[1]))
        for component in range(velocities.shape[1]):
            moment = np.bincount(flat, weights=(volume * velocities[:, component, None]).ravel(),
                                 minlength=self.cells)
            mean_velocity[:, component] = np.divide(moment, solid_weight,
                                                    out=np.zeros(self.cells),
                                                    where=solid_weight > 0)
        particle_voidage = np.sum(weight * voidage[index], axis=1)
        fluid_velocity = np.einsum("ij,ijk->ik", weight, mean_velocity[index])
        fluid_velocity[:, axis] += np.sum(weight * (self.through_flow_velocity
                                                    / voidage[index]), axis=1)
        slip = np.linalg.norm(velocities - fluid_velocity, axis=1)
        diameter = 2.0 * radii
        reynolds = particle_voidage * self.density * slip * diameter / self.viscosity
        if exchanging is None:
            nusselt = self._nusselt(reynolds, particle_voidage)
        else:
            exchanging = np.broadcast_to(np.asarray(exchanging, dtype=bool), (count,))
            nusselt = np.zeros(count)
            nusselt[exchanging] = self._nusselt(reynolds[exchanging],
                                                particle_voidage[exchanging])
        alpha = nusselt * self.conductivity / diameter
        if self.correlation == CONSTANT:
            alpha = np.full(count, self.heat_transfer_coefficient)
            if exchanging is not None:
                alpha[~exchanging] = 0.0
        conductance = alpha * 4.0 * math.pi * radii**2  # G_i = alpha_i S_i [W K-1]
        if self._previous_voidage is None:
            self._previous_voidage = voidage.copy()
            self.voidage = voidage.copy()
            self._energy_start = self.stored_heat()
        self.voidage = voidage.copy()
        self.last_reynolds, self.last_nusselt = reynolds, nusselt
        if self.exchange_scheme == "semi_implicit":
            predicted = self._solve(dt, implicit=(index, weight, conductance, surface))
            self.last_predicted = predicted
            fluid_temperature = np.sum(weight * predicted[index], axis=1)
        else:
            fluid_temperature = np.sum(weight * self.temperature[index], axis=1)
        self._pending = {"index": index, "weight": weight, "count": count}
        return alpha, fluid_temperature

    def _cell_sources(self, particle_heat_to_fluid, time_step: float):
        """(dt, heat per particle, heat per cell) for :meth:`exchange`: the interval checked,
        the particles' heat [J] binned onto the cells with the weights of the last
        :meth:`surface_conditions`."""
        if self._pending is None:
            raise RuntimeError("exchange() needs surface_conditions() first (it bins the "
                               "particles)")
        dt = positive("time_step", time_step, unit="s")
        pending = self._pending
        heat = np.broadcast_to(np.asarray(particle_heat_to_fluid, dtype=float),
                               (pending["count"],))
        if not np.all(np.isfinite(heat)):
            raise ValueError("particle_heat_to_fluid must be finite")
        source = np.bincount(pending["index"].ravel(),
                             weights=(pending["weight"] * heat[:, None]).ravel(),
                             minlength=self.cells)
        return dt, heat, source

    def exchange(self, particle_heat_to_fluid, time_step: float) -> None:
        """Advance the fluid over the interval ``time_step`` [s] with the heat [J] each particle
        gave the fluid in it (n,), any sign: parscale's -(change of fluid_heat)."""
        dt, heat, source = self._cell_sources(particle_heat_to_fluid, time_step)
        self.temperature = self._solve(dt, source=source, book=True)
        self._book["particles"] += float(heat.sum())
        self._previous_voidage = self.voidage.copy()
        self._pending = None
        self.time += dt
        self.steps += 1
        if not np.all(np.isfinite(self.temperature)) or np.any(self.temperature <= 0):
            raise FloatingPointError(
                f"fluid temperature left (0, inf) K after interval {self.steps} (min "
                f"{self.temperature.min():.4g} K): the {self.exchange_scheme} exchange is "
                f"unstable at this interval (see explicit_stability_limit)")

    def advance_with_cell_sources(self, time_step: float, constant, coefficient, *,
                                  implicit: bool = True) -> None:
        """One backward-Euler interval of (F1) with given, linearised heat rates per cell,
        S_k = constant_k + coefficient_k T_k [W] (coefficient <= 0), in place of the particles:
        e.g. frozen particles, constant_k = sum_i w_ik G_i T_s,i and coefficient_k =
        -sum_i w_ik G_i (the exchange implicit in the cell temperature). The voidage stays as
        it is. This is the form OpenFOAM's scalarSemiImplicitSource takes (Su + Sp T), which
        :mod:`coupling.openfoam_fluid` compares against; ``implicit=False`` evaluates the
        sources at the start of the interval (what OpenFOAM v1912 does with Sp < 0). Booked as
        "particles"."""
        dt = positive("time_step", time_step, unit="s")
        constant = np.broadcast_to(np.asarray(constant, dtype=float), (self.cells,))
        coefficient = np.broadcast_to(np.asarray(coefficient, dtype=float), (self.cells,))
        if not (np.all(np.isfinite(constant)) and np.all(np.isfinite(coefficient))
                and np.all(coefficient <= 0)):
            raise ValueError("constant must be finite and coefficient finite and <= 0 W K-1")
        if self._previous_voidage is None:
            self._previous_voidage = self.voidage.copy()
            self._energy_start = self.stored_heat()
        if not implicit:
            heat = (constant + coefficient * self.temperature) * dt
            self.temperature = self._solve(dt, source=heat, book=True)
            self._book["particles"] += float(heat.sum())
            self._previous_voidage = self.voidage.copy()
            self.time += dt
            self.steps += 1
            return
        index = np.stack([np.arange(self.cells), np.arange(self.cells)], axis=1)
        weight = np.tile([1.0, 0.0], (self.cells, 1))
        # the implicit predictor's machinery with one "particle" per cell: G = -coefficient,
        # G T_s = constant
        conductance = -coefficient
        surface = np.divide(constant, conductance, out=np.zeros(self.cells),
                            where=conductance > 0)
        explicit = np.where(conductance > 0, 0.0, constant) * dt
        new = self._solve(dt, source=explicit, implicit=(index, weight, conductance, surface),
                          book=True)
        self._book["particles"] += float(np.sum(constant + coefficient * new) * dt)
        self.temperature = new
        self._previous_voidage = self.voidage.copy()
        self.time += dt
        self.steps += 1

    # ------------------------------------------------------------------ coupling protocol
    #: particle fields the coupling loop must provide (coupling.fluid_exchange.ParticleView)
    fields = ("positions", "velocities", "radii", "surface_temperature", "region")

    def heat_transfer(self, particles):
        """The :class:`coupling.fluid_exchange.FluidExchange` protocol: (alpha, T_f) per
        particle row of ``particles`` (a ParticleView); the held regions A and C (region != 0)
        get alpha = 0, as the coupling loop applies anyway, so the predictor agrees with it."""
        return self.surface_conditions(particles.positions, particles.velocities,
                                       particles.radii,
                                       surface_temperature=particles.surface_temperature,
                                       time_step=particles.interval,
                                       exchanging=np.asarray(particles.region) == 0)

    def exchanged(self, particles, heat_to_fluid, interval: float) -> None:
        """The protocol's two-way companion: the heat [J] each particle row gave the fluid."""
        self.exchange(heat_to_fluid, interval)

    def energy_ledger(self) -> dict:
        """{stored, change, particles, boundary_conduction, advection, renewal, residual} [J]
        since the first interval; residual = change - (sum of the booked terms)."""
        stored = self.stored_heat()
        start = stored if self._energy_start is None else self._energy_start
        ledger = {"stored": stored, "change": stored - start, **self._book}
        ledger["residual"] = ledger["change"] - sum(self._book.values())
        return ledger

    # ------------------------------------------------------------------ internals
    def _nusselt(self, reynolds: np.ndarray, voidage: np.ndarray) -> np.ndarray:
        """Nu per particle from the registered correlation (evaluated on the arrays at once)."""
        if self.correlation == CONSTANT:  # alpha is set directly; Nu reported for reference
            return np.full(reynolds.size, math.nan)
        nusselt = correlations.correlation(self.correlation).nusselt(
            reynolds, self.prandtl, voidage, extrapolate=self.extrapolate)
        return np.broadcast_to(nusselt, reynolds.shape).astype(float)

    def _face_fluxes(self, dt: float) -> np.ndarray:
        """Gas volume flux through the faces [m3 s-1], (cells + 1,) bottom to top (periodic:
        face 0 is face N): through-flow plus the displacement that balances the voidage change."""
        change = (self.voidage - self._previous_voidage) * self.cell_volume / dt
        flux = np.empty(self.cells + 1)
        flux[0] = self.through_flow_velocity * self.cross_section
        flux[1:] = flux[0] - np.cumsum(change)
        if self.periodic:  # gauge: mean face flux = through-flow; face N is face 0
            flux[:-1] += self.through_flow_velocity * self.cross_section - flux[:-1].mean()
            flux[-1] = flux[0]
        return flux

    def _solve(self, dt: float, source: np.ndarray | None = None, implicit=None,
               book: bool = False) -> np.ndarray:
        """One backward-Euler step of (F1) from the current state; returns the new cell
        temperatures. ``source``: heat [J] into each cell over dt (the corrector);
        ``implicit`` = (index, weight, G, T_s): the exchange implicit in T_f (the predictor)."""
        n = self.cells
        rho_c = self.density * self.heat_capacity
        capacity_new = self.voidage * rho_c * self.cell_volume
        capacity_old = self._previous_voidage * rho_c * self.cell_volume
        diag = capacity_new / dt
        lower = np.zeros(n)  # row k: coefficient of T_(k-1) (periodic: row 0 -> T_(n-1))
        upper = np.zeros(n)  # row k: coefficient of T_(k+1) (periodic: row n-1 -> T_0)
        rhs = capacity_old * self.temperature / dt
        boundary_rate_new = []  # (row, coefficient a, constant b): heat rate in = a T_row + b
        # conduction: face conductance eps_face lambda_f A / dy
        if self.conductivity > 0:
            eps_face = 0.5 * (self.voidage + np.roll(self.voidage, -1))  # face k+1/2
            conductance = eps_face * self.conductivity * self.cross_section / self.cell_size
            faces = n if self.periodic else n - 1  # face k+1/2 joins cells k and (k+1) % n
            g = conductance[:faces]
            right = (np.arange(faces) + 1) % n  # distinct indices: plain fancy indexing adds
            diag[:faces] += g
            diag[right] += g
            upper[:faces] -= g
            lower[right] -= g
            if self.boundary == "fixed":
                for row, wall in ((0, self.bottom_temperature), (n - 1, self.top_temperature)):
                    g = 2.0 * self.voidage[row] * self.conductivity * self.cross_section \
                        / self.cell_size
                    diag[row] += g
                    rhs[row] += g * wall
                    boundary_rate_new.append(("boundary_conduction", row, -g, g * wall))
        # advection, first-order upwind
        flux = self._face_fluxes(dt) * rho_c  # [W K-1]
        faces = n if self.periodic else n - 1
        f = flux[1:faces + 1]  # face k+1/2, positive from k to (k+1) % n
        left, right = np.arange(faces), (np.arange(faces) + 1) % n
        forward, backward = np.maximum(f, 0.0), np.minimum(f, 0.0)
        diag[left] += forward
        lower[right] -= forward
        diag[right] -= backward
        upper[:faces] += backward
        if not self.periodic:
            for row, f, inflow_sign in ((0, flux[0], 1.0), (n - 1, flux[-1], -1.0)):
                inflow = inflow_sign * f  # > 0: gas enters through this boundary face
                if inflow > 0:
                    if self.boundary == "fixed":
                        wall = self.bottom_temperature if row == 0 else self.top_temperature
                    elif (self.through_flow_velocity * inflow_sign) > 0:
                        wall = self.inlet_temperature
                    else:
                        wall = None  # displacement inflow carries the cell's own temperature
                    if wall is None:
                        boundary_rate_new.append(("advection", row, inflow, 0.0))
                        diag[row] -= inflow
                    else:
                        rhs[row] += inflow * wall
                        boundary_rate_new.append(("advection", row, 0.0, inflow * wall))
                elif inflow < 0:
                    diag[row] -= inflow
                    boundary_rate_new.append(("advection", row, inflow, 0.0))
        # renewal (cross-flow supply)
        renewal = None
        if self.renewal_rate > 0:
            g = capacity_new * self.renewal_rate
            diag += g
            rhs += g * self.renewal_temperature
            renewal = (-g, g * self.renewal_temperature)  # heat rate in = a T + b, per cell
        # particles
        if source is not None:
            rhs += source / dt
        if implicit is not None:
            index, weight, conductance, surface = implicit
            lo, hi = index[:, 0], index[:, 1]
            wl, wh = weight[:, 0], weight[:, 1]
            diag += np.bincount(lo, weights=conductance * wl * wl, minlength=n)
            diag += np.bincount(hi, weights=conductance * wh * wh, minlength=n)
            cross = conductance * wl * wh
            nonzero = cross != 0
            # lower cell lo couples to hi = lo + 1 (mod n when periodic)
            upper += np.bincount(lo[nonzero], weights=cross[nonzero], minlength=n)
            lower += np.bincount(hi[nonzero], weights=cross[nonzero], minlength=n)
            rhs += np.bincount(index.ravel(), weights=(weight * (conductance * surface)[:, None])
                               .ravel(), minlength=n)
        new = self._linear_solve(diag, lower, upper, rhs)
        if book:
            for name, row, a, b in boundary_rate_new:
                self._book[name] += dt * (a * new[row] + b)
            if renewal is not None:
                self._book["renewal"] += dt * float(renewal[0] @ new + renewal[1].sum())
        return new

    def _linear_solve(self, diag, lower, upper, rhs) -> np.ndarray:
        n = self.cells
        if not self.periodic:
            banded = np.zeros((3, n))
            banded[0, 1:] = upper[:-1]
            banded[1] = diag
            banded[2, :-1] = lower[1:]
            return solve_banded((1, 1), banded, rhs)
        matrix = np.diag(diag)
        rows = np.arange(n)
        np.add.at(matrix, (rows, (rows - 1) % n), lower)
        np.add.at(matrix, (rows, (rows + 1) % n), upper)
        return np.linalg.solve(matrix, rhs)


# ---------------------------------------------------------------------------- from a file
class BoxColumn:
    """A :class:`FluidColumn` over the box a DEM side reports, built at the first exchange
    (a LIGGGHTS script's box is known only once it runs): bottom and top from the view's
    ``geometry["bed_limits"]``, the cross-section L_x L_z from its ``box_lengths``, d_p the
    largest particle's diameter. ``fluid``: the column's other arguments (cells, the fluid's
    properties, boundary, correlation, ...), checked here on a stand-in box before anything
    runs; the geometry's own limits (cells within [3, H/d_p]) are checked when it is built."""

    fields = FluidColumn.fields

    def __init__(self, **fluid):
        for name in ("bottom", "top", "cross_section", "particle_diameter"):
            if name in fluid:
                raise ValidationError(name, f"{name}: set by the script's box (omit it)")
        allowed = [name for name in inspect.signature(FluidColumn).parameters
                   if name not in ("bottom", "top", "cross_section", "particle_diameter")]
        unknown = sorted(set(fluid) - set(allowed))
        if unknown:
            raise ValidationError("fluid", f"[fluid] key(s) {unknown}: not an argument of the "
                                           f"fluid column; allowed: {', '.join(allowed)}")
        # the fluid's own fields, validated now (names the field and its range)
        FluidColumn(bottom=0.0, top=float(MINIMUM_CELLS_ACROSS_BED), cross_section=1.0,
                    particle_diameter=1.0, **{**fluid, "cells": MINIMUM_CELLS_ACROSS_BED})
        if "cells" in fluid:
            integer("cells", fluid["cells"], MINIMUM_CELLS_ACROSS_BED, 10 ** 6)
        self.options = dict(fluid)
        self.column: FluidColumn | None = None

    def _built(self, particles) -> FluidColumn:
        if self.column is None:
            geometry = particles.geometry
            bottom, top = geometry["bed_limits"]
            lengths = geometry["box_lengths"]
            options = dict(self.options)
            diameter = 2.0 * float(np.max(particles.radii))
            options.setdefault("cells", max(MINIMUM_CELLS_ACROSS_BED,
                                            int((top - bottom) // diameter + 1e-9)))
            self.column = FluidColumn(bottom=bottom, top=top,
                                      cross_section=lengths[0] * lengths[2],
                                      particle_diameter=diameter, **options)
        return self.column

    def heat_transfer(self, particles):
        return self._built(particles).heat_transfer(particles)

    def exchanged(self, particles, heat_to_fluid, interval: float) -> None:
        self._built(particles).exchanged(particles, heat_to_fluid, interval)

    def energy_ledger(self) -> dict | None:
        return None if self.column is None else self.column.energy_ledger()

    def __repr__(self) -> str:
        return f"BoxColumn({', '.join(f'{k}={v!r}' for k, v in self.options.items())})"


#: the fluid models a file can name (:func:`read_fluid`)
FLUID_FILE_MODELS = ("constant", "column")


def read_fluid(path):
    """The fluid model of a TOML file's ``[fluid]`` table (``python -m coupling run --fluid``):

    * ``model = "constant"``: ``heat_transfer_coefficient`` [W m-2 K-1], ``fluid_temperature``
      [K] (:class:`coupling.fluid_exchange.ConstantExchange`: a gas that never warms);
    * ``model = "column"``: a :class:`BoxColumn` (the 1-D fluid of this module over the
      script's box, two-way: it warms with what the particles give it), every other key one
      of :class:`FluidColumn`'s arguments (``cells``, ``density``, ``heat_capacity``,
      ``conductivity``, ``viscosity``, ``initial_temperature``, ``boundary``, ``correlation``,
      ...).

    A bad file raises :class:`~pyutils.validation.ValidationError` naming the field."""
    path = Path(path)
    try:
        table = tomllib.loads(path.read_text()).get("fluid")
    except tomllib.TOMLDecodeError as error:
        raise ValidationError("fluid", f"{path}: not TOML ({error})") from None
    if not isinstance(table, dict):
        raise ValidationError("fluid", f"{path}: no [fluid] table")
    table = dict(table)
    model = choice("model", table.pop("model", None), FLUID_FILE_MODELS)
    if model == "constant":
        unknown = set(table) - {"heat_transfer_coefficient", "fluid_temperature"}
        if unknown:
            raise ValidationError("fluid", f"{path}: unknown key(s) {sorted(unknown)} for "
                                           f"model = \"constant\" (heat_transfer_coefficient, "
                                           f"fluid_temperature)")
        try:
            return ConstantExchange(table["heat_transfer_coefficient"],
                                    table["fluid_temperature"])
        except KeyError as missing:
            raise ValidationError(str(missing.args[0]), f"{path}: {missing.args[0]} is "
                                                        f"missing") from None
    return BoxColumn(**table)
