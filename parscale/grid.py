"""Radial discretisations of Eq. 8 on the nodes r = 0, h, ..., R (h = R/(N-1)), like ParScale.

Every scheme is written in the same dimensionless form, per particle,

    M dy/dt = (a/R^2) [ K y + c_b e_last (Bi_R (T_f - T_s) + Q / (4 pi R lambda_p)) ]     (*)

with r* = r/R, the state y (one column per particle), a constant mass matrix M, a constant
stiffness K, the surface temperature T_s = y[-1] and the surface heat flux density into the
particle q = alpha (T_f - T_s) + Q/(4 pi R^2) entering through the last row only. Because M, K
and c_b do not depend on the particle, a batch of particles shares them; radius, material,
alpha, T_f and Q enter through the two per-particle scalars a/R^2 and Bi_R = alpha R/lambda_p.

Schemes
-------
``cds``
    ParScale's second-order central differences, Eqs. 42-43, on T; symmetry at the centre
    (dT/dt = 6 a (T_1 - T_0)/h^2 by l'Hopital) and the Robin condition through a ghost node.
    State: T_0 ... T_{N-1}. It conserves a discrete heat whose effective surface is
    4 pi R^2 (1 - h^2), so its heat balance is off by O(h^2) (see :attr:`surface_factor`).
``fv``
    Vertex-centred finite volumes: control volumes [r_{i-1/2}, r_{i+1/2}], exact spherical
    volumes and face areas. Exactly conservative; second order; about 3.5x the error of ``cds``
    per node in the Table 6 case (measured in ``stages.parscale``).
``lumped``
    One uniform temperature per particle (valid for small Bi): (1/3) dT/dt = (a/R^2) g, i.e.
    m c_p dT/dt = 4 pi R^2 q. Always one node; any integrator applies.
``compact4`` (default)
    Fourth-order compact (Numerov) differences on u = r T, for which Eq. 8 becomes
    u_t = a u_rr with u(0) = 0; the Robin row is closed to third order with a mass row that does
    not depend on alpha, so M stays constant. State: u_1 ... u_{N-1}. Exactly conservative for
    the trapezoidal heat content (weights below). The Table 6 error is 5e-8 at 25 nodes,
    100x below ``cds``. Written here because no library offers a batched radial sphere solver.
"""
from __future__ import annotations

import dataclasses
import functools

import numpy as np

from parscale.errors import InputError
from pyutils.validation import integer

SCHEMES = ("compact4", "cds", "fv", "lumped")
DEFAULT_SCHEME = "compact4"


@dataclasses.dataclass(frozen=True)
class Discretisation:
    """Matrices of (*) for one scheme and node count; dimensionless (R = 1, a = 1)."""

    scheme: str
    nodes: int  # N, radial nodes including r = 0 and r = R
    mass: np.ndarray  # M (m x m), m = state length
    stiffness: np.ndarray  # K (m x m)
    boundary_coefficient: float  # c_b
    node_radius: np.ndarray  # r*/R of the N nodes
    #: w such that the dimensionless heat content  int_0^1 r*^2 T dr* = w @ y (per particle);
    #: stored heat = 4 pi rho c_p R^3 w @ y, and d/dt (w @ y) = (a/R^2) * surface_factor * g
    heat_weights: np.ndarray
    #: 1 for conservative schemes; for cds, 1 - h^2 (the discrete surface of its heat balance)
    surface_factor: float

    @property
    def state_size(self) -> int:
        return self.mass.shape[0]

    @property
    def spacing(self) -> float:
        return 1.0 / (self.nodes - 1)

    def to_temperature(self, state: np.ndarray) -> np.ndarray:
        """Node temperatures (N x P) from the state (m x P), a new array."""
        if self.scheme != "compact4":
            return state.copy()
        inner = state / self.node_radius[1:, None]
        return np.concatenate([self.centre_temperature(state)[None, :], inner], axis=0)

    def centre_temperature(self, state: np.ndarray) -> np.ndarray:
        """Temperature at r = 0 per particle (compact4: T is even in r, so T0 + c2 r^2 + c4 r^4
        is fitted through nodes 1..3, or T0 + c2 r^2 through nodes 1..2 with 3 nodes)."""
        if self.scheme != "compact4":
            return state[0].copy()
        first = state[0] / self.node_radius[1]
        second = state[1] / self.node_radius[2]
        if self.nodes >= 4:
            return 1.5 * first - 0.6 * second + 0.1 * state[2] / self.node_radius[3]
        return (4.0 * first - second) / 3.0

    def from_temperature(self, temperature: np.ndarray) -> np.ndarray:
        """State (m x P) from node temperatures (N x P); compact4 drops the centre node."""
        if self.scheme != "compact4":
            return np.array(temperature, dtype=float, copy=True)
        return temperature[1:] * self.node_radius[1:, None]

    def mean_temperature(self, state: np.ndarray) -> np.ndarray:
        """Volume-averaged temperature per particle: heat content over that of a uniform T = 1.

        For ``fv`` and ``compact4`` the uniform content is exactly 1/3 (= int r*^2 dr*);
        for ``cds`` it is 1/3 + O(h^2), the scheme's own quadrature.
        """
        return (self.heat_weights @ state) / self.uniform_content

    @functools.cached_property
    def uniform_content(self) -> float:
        """Heat content w @ y of a uniform unit temperature."""
        return float(self.heat_weights @ self.from_temperature(np.ones((self.nodes, 1)))[:, 0])


def _cds(nodes: int) -> Discretisation:
    n = nodes - 1
    h = 1.0 / n
    mass = np.eye(nodes)
    stiffness = np.zeros((nodes, nodes))
    stiffness[0, 0], stiffness[0, 1] = -6.0, 6.0
    for i in range(1, n):
        stiffness[i, i - 1] = 1.0 - 1.0 / i
        stiffness[i, i] = -2.0
        stiffness[i, i + 1] = 1.0 + 1.0 / i
    # ghost node T_{N} = T_{N-2} + 2 h g, g = dT/dr* at the surface
    stiffness[n, n - 1] = 2.0
    stiffness[n, n] = -2.0
    stiffness /= h**2
    boundary = (1.0 + 1.0 / n) * 2.0 / h
    radius = np.arange(nodes) * h
    # discrete heat conserved by the scheme: weights r_i^2 h, centre 0, surface R (R-h) h / 2
    weights = radius**2 * h
    weights[0] = 0.0
    weights[n] = (1.0 - h) * h / 2.0
    # w @ (K y + c_b e g) = w_n c_b g = (1 - h^2) g
    return Discretisation("cds", nodes, mass, stiffness, boundary, radius, weights,
                          surface_factor=float(weights[n] * boundary))


def _fv(nodes: int) -> Discretisation:
    n = nodes - 1
    h = 1.0 / n
    radius = np.arange(nodes) * h
    faces = np.concatenate([[0.0], (radius[:-1] + radius[1:]) / 2.0, [1.0]])
    volume = (faces[1:] ** 3 - faces[:-1] ** 3) / 3.0
    stiffness = np.zeros((nodes, nodes))
    for i in range(n):
        conductance = faces[i + 1] ** 2 / h
        stiffness[i, i] -= conductance
        stiffness[i, i + 1] += conductance
        stiffness[i + 1, i + 1] -= conductance
        stiffness[i + 1, i] += conductance
    return Discretisation("fv", nodes, np.diag(volume), stiffness, 1.0, radius,
                          volume, surface_factor=1.0)


def _compact4(nodes: int) -> Discretisation:
    n = nodes - 1  # unknowns u_1 .. u_n
    h = 1.0 / n
    mass = np.zeros((n, n))
    stiffness = np.zeros((n, n))
    for i in range(n - 1):  # Numerov: (u''_{i-1} + 10 u''_i + u''_{i+1})/12 = delta^2 u / h^2
        mass[i, i] = 10.0 / 12.0
        mass[i, i + 1] = 1.0 / 12.0
        stiffness[i, i] = -2.0
        stiffness[i, i + 1] = 1.0
        if i > 0:
            mass[i, i - 1] = 1.0 / 12.0
            stiffness[i, i - 1] = 1.0
    # surface row from Taylor series with u'(1) = u(1) + g:
    # 2 (u_{n-1} - u_n + h u'_n)/h^2 = 7/12 u''_n + 1/2 u''_{n-1} - 1/12 u''_{n-2} + O(h^3)
    last = n - 1
    mass[last, last] = 7.0 / 12.0
    if n >= 2:
        mass[last, last - 1] = 0.5
        stiffness[last, last - 1] = 2.0
    if n >= 3:
        mass[last, last - 2] = -1.0 / 12.0
    stiffness[last, last] = -2.0 + 2.0 * h
    stiffness /= h**2
    boundary = 2.0 / h
    # trapezoidal weights for int r u dr: w_i = r_i h, w_n = h/2; then w @ (K u + c_b e g) = g
    # exactly (summation by parts), so the conserved heat content is (w @ M) u.
    trapezoid = np.arange(1, n + 1) * h * h
    trapezoid[-1] = h / 2.0
    weights = trapezoid @ mass
    radius = np.arange(nodes) * h
    return Discretisation("compact4", nodes, mass, stiffness, boundary, radius, weights,
                          surface_factor=float(trapezoid[-1] * boundary))


def _lumped(nodes: int) -> Discretisation:
    return Discretisation("lumped", 1, np.array([[1.0 / 3.0]]), np.zeros((1, 1)), 1.0,
                          np.array([1.0]), np.array([1.0 / 3.0]), surface_factor=1.0)


@functools.lru_cache(maxsize=128)
def discretisation(scheme: str = DEFAULT_SCHEME, nodes: int = 10) -> Discretisation:
    """The matrices of a scheme (``compact4``, ``cds``, ``fv``) on ``nodes`` radial nodes, or of
    the ``lumped`` model (``nodes`` ignored)."""
    if scheme not in SCHEMES:
        raise InputError("scheme", f"unknown scheme {scheme!r}; allowed: {', '.join(SCHEMES)}")
    if scheme == "lumped":
        nodes = 1
        built = _lumped(1)
        for array in (built.mass, built.stiffness, built.node_radius, built.heat_weights):
            array.setflags(write=False)
        return built
    integer("nodes", nodes, 3)
    built = {"cds": _cds, "fv": _fv, "compact4": _compact4}[scheme](int(nodes))
    for array in (built.mass, built.stiffness, built.node_radius, built.heat_weights):
        array.setflags(write=False)
    return built
