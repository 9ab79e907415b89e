"""Thermal fluxes in a sheared particle bed and their time averages (pure functions, no I/O).

Forgber et al. (2017), Sect. 2.4, Eqs. 9-15. Coordinates: y is the gradient direction; a
``region`` is a (y_low, y_high) slab (region B of Fig. 7) of volume V = (y_high - y_low) L_x L_z.

* convective flux (Eq. 9) with the drift correction (Eqs. 12-13): the velocity of region B's
  centre of mass is removed, so only random particle motion carries heat, and the time average
  is weighted with the number of particles in B (Eq. 14);
* conductive flux (Eq. 10) from the contact list: Q_ij = 2 lambda_p sqrt(A_co) (T_i - T_j) for
  equal conductivities (LIGGGHTS' heat/gran/conduction uses 4 k_i k_j/(k_i + k_j) sqrt(A_co)),
  A_co the area of the overlap circle; each counted contact contributes Q_ij (x_j - x_i)/V;
* transferred flux to the fluid (Eq. 11), q_i = alpha (T_i - T_f) on each particle's surface;
* reference flux q_s = -lambda_p dT/dy (Eq. 15) for normalisation.

Region B alone (the one region rule). The paper, Sect. 2.4: "Most important, we only consider
the center region (i.e., region B in Fig. 7) to calculate the fluxes", and q^cond "is
calculated for the sum of all contacts in the domain with the volume V"; Sect. 4: "we do not
take the top and bottom layer into account during our post processing procedures, and just
analyse thermal transport in the center region, i.e., region B". So a particle belongs to B
when its centre lies in B (and, where the caller passes ``free``, it is not a held particle);
the convective flux (Eqs. 9, 12-14) and the transferred heat (Eq. 11) sum over those particles,
and the conductive flux (Eq. 10) by default over the contacts whose *two* particles belong to
B (``rule="both_in_region"``, :data:`CONTACT_RULES`). The older rule, a contact counts when its
midpoint lies in B (``rule="midpoint"``), also counts contacts between a held particle of A or
C and a free one of B; with every particle of B at T_f (no conduction inside B at all) it still
returns q_cond > 0, a floor of q_cond/q_s ~ 0.1-0.2 (measured in tests/pyutils and
tests/coupling); the measuring code reports both (``conductive_flux`` and
``conductive_flux_midpoint``).

Signs: heat flowing towards -y gives a negative flux; dividing by a negative q_s (hot top)
makes the normalised fluxes positive.

Conventions the paper leaves open (the one place they are stated; what the code does, and the
factor the other reading makes; ``benchmarks/region_b_fluxes.py`` prints the measured ones):

=========================  ============================  ==========================================
open point                 this code                     the other reading, its factor
=========================  ============================  ==========================================
contacts in q^cond         both particles free           contact midpoint in B: adds the held-free
(Eq. 10, Sect. 2.4)        particles of B (default)      contacts at B's edges; an isothermal B then
                                                         gives q_cond/q_s ~ 0.1-0.2 instead of 0
                                                         (measured, see the README of liggghts/ and
                                                         the benchmark; both are reported)
mass in Eq. 9 (m_eff,i)    particle mass m_i             m_eff = m_i m_j/(m_i + m_j) = m/2 for equal
                                                         spheres (Eq. 5's contact mass): q_conv x 0.5
                                                         exactly (q_conv is linear in the mass)
height in q_s (Eq. 15)     dT/dy = (T_top - T_bot) /     over H = 15 d_p: q_s x 13/15, every
                           B's height, 13 d_p (H less    normalised flux x 15/13 = 1.154 (exact, for
                           A and C)                      thermal_layer_ratio 1)
thickness of A and C       thermal_layer_ratio = 1 d_p   2 d_p: B is 11 d_p, q_s x 13/11 from the
(Fig. 7, not given)        each (the case field,         height alone; the change of q/q_s itself
                           [0.5, 3])                     is not measured yet (a pair of points at
                                                         thermal_layer_ratio 1 and 2)
Pi (Eq. 22)                Pi = Pe / Bi (as the text     Eq. 22 as printed, rho_p c_p d_p gamma /
                           and Fig. 13 use it)           alpha, is 4 Pe/Bi with Pe of Eq. 20 and Bi
                                                         of Eq. 21 (Pe has (d_p/2)^2): Pi x 4, Fig.
                                                         13's axis moves by log10(4) = 0.6 decades
=========================  ============================  ==========================================
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.spatial import cKDTree

from pyutils.validation import choice


# ------------------------------------------------------------------------------- contacts
@dataclasses.dataclass
class Contacts:
    """Overlapping pairs i < j: separation x_j - x_i (minimum image) and overlap area."""

    first: np.ndarray  # (c,) index i
    second: np.ndarray  # (c,) index j
    separation: np.ndarray  # (c, 3) x_j - x_i [m]
    area: np.ndarray  # (c,) contact (overlap circle) area A_co [m2]

    def __len__(self) -> int:
        return len(self.first)


def overlap_area(distance, radius_i, radius_j) -> np.ndarray:
    """Area of the circle where two spheres intersect [m2] (0 when they do not touch).

    A = pi a^2 with a^2 = r_i^2 - ((r^2 + r_i^2 - r_j^2) / (2 r))^2, i.e. LIGGGHTS'
    -pi/4 (r - r_i - r_j)(r + r_i - r_j)(r - r_i + r_j)(r + r_i + r_j) / r^2.
    """
    r = np.asarray(distance, float)
    ri, rj = np.broadcast_arrays(np.asarray(radius_i, float), np.asarray(radius_j, float))
    product = (r - ri - rj) * (r + ri - rj) * (r - ri + rj) * (r + ri + rj)
    area = -0.25 * math.pi * product / np.maximum(r * r, 1e-300)
    return np.where(r < ri + rj, np.maximum(area, 0.0), 0.0)


def find_contacts(positions, radii, box_lengths, periodic=(True, False, True)) -> Contacts:
    """All overlapping pairs (|x_i - x_j| < r_i + r_j), periodic in the flagged directions."""
    x = np.asarray(positions, float).copy()
    radii = np.asarray(radii, float)
    box = np.asarray(box_lengths, float)
    size = np.empty(3)
    for axis in range(3):
        if periodic[axis]:
            x[:, axis] = np.mod(x[:, axis], box[axis])
            size[axis] = box[axis]
        else:  # shift into [0, .) and make the "period" too long to wrap a contact
            x[:, axis] -= x[:, axis].min()
            size[axis] = 3.0 * (x[:, axis].max() + 4.0 * radii.max()) + 1.0
    tree = cKDTree(x, boxsize=size)
    pairs = tree.query_pairs(2.0 * radii.max(), output_type="ndarray")
    if len(pairs) == 0:
        empty = np.zeros(0, int)
        return Contacts(empty, empty, np.zeros((0, 3)), np.zeros(0))
    i, j = pairs[:, 0], pairs[:, 1]
    separation = x[j] - x[i]
    for axis in range(3):
        if periodic[axis]:
            separation[:, axis] -= size[axis] * np.round(separation[:, axis] / size[axis])
    distance = np.linalg.norm(separation, axis=1)
    touching = distance < radii[i] + radii[j]
    i, j, separation, distance = i[touching], j[touching], separation[touching], distance[touching]
    return Contacts(i, j, separation, overlap_area(distance, radii[i], radii[j]))


def contact_heat_rate(area, temperature_i, temperature_j, conductivity_i, conductivity_j=None):
    """Q_ij from i to j [W]: 4 k_i k_j/(k_i + k_j) sqrt(A_co) (T_i - T_j); 2 lambda_p sqrt(A_co)
    (T_i - T_j) for equal conductivities (Eq. 10)."""
    ki = np.asarray(conductivity_i, float)
    kj = ki if conductivity_j is None else np.asarray(conductivity_j, float)
    return 4.0 * ki * kj / (ki + kj) * np.sqrt(area) * (np.asarray(temperature_i)
                                                         - np.asarray(temperature_j))


# ------------------------------------------------------------------------------- fluxes
#: which contacts q^cond (Eq. 10) sums: both particles in the region (default, the paper's
#: region B alone) or the contact midpoint in the region (the older rule, kept to compare)
CONTACT_RULES = ("both_in_region", "midpoint")


def region_mask(y, region) -> np.ndarray:
    """Centres strictly inside the slab ``region`` = (y_low, y_high): the particles of B (the
    held ones of A and C lie at y >= y_high or y <= y_low, as the coupled beds hold them)."""
    low, high = region
    y = np.asarray(y)
    return (y > low) & (y < high)


def contact_mask(contacts: Contacts, positions, region, rule: str = "both_in_region",
                 free=None) -> np.ndarray:
    """Which contacts q^cond counts (a boolean per contact), by ``rule`` (:data:`CONTACT_RULES`):

    ``both_in_region``: both particles have their centre in ``region`` (and are ``free``, a
    boolean per particle, where given: e.g. not a wall or held particle), so that held
    particles of A and C never conduct into the sum; ``midpoint``: the contact midpoint
    x_i + (x_j - x_i)/2 lies in ``region`` (held-free contacts at B's edges count)."""
    choice("rule", rule, CONTACT_RULES)
    x = np.asarray(positions, float)
    if rule == "midpoint":
        midpoint_y = x[contacts.first, 1] + 0.5 * contacts.separation[:, 1]
        return region_mask(midpoint_y, region)
    member = region_mask(x[:, 1], region)
    if free is not None:
        free = np.asarray(free, bool)
        if free.shape != member.shape:
            raise ValueError(f"free must hold one flag per particle ({member.size}), got shape "
                             f"{free.shape}")
        member = member & free
    return member[contacts.first] & member[contacts.second]


def conductive_flux(contacts: Contacts, positions, temperatures, conductivity, region,
                    volume: float, *, rule: str = "both_in_region", free=None) -> np.ndarray:
    """q^cond (Eq. 10) [W m-2] of region B: (1/V) sum over the counted contacts of Q_ij
    (x_j - x_i), Q_ij the heat rate from i to j.

    The paper (Sect. 2.4): q^cond "is calculated for the sum of all contacts in the domain
    with the volume V", the fluxes being computed in region B alone. ``rule``: which contacts
    (:func:`contact_mask`): ``both_in_region`` (default; both particles free particles of
    B, so that an isothermal B gives exactly 0) or ``midpoint`` (midpoint in B)."""
    x = np.asarray(positions, float)
    T = np.asarray(temperatures, float)
    inside = contact_mask(contacts, x, region, rule, free)
    heat = contact_heat_rate(contacts.area[inside], T[contacts.first[inside]],
                             T[contacts.second[inside]], conductivity)
    return (heat[:, None] * contacts.separation[inside]).sum(axis=0) / volume


@dataclasses.dataclass
class ConvectiveFlux:
    flux: np.ndarray  # drift-corrected q^conv (Eq. 12) [W m-2]
    drift: np.ndarray  # q^drift (Eq. 13) that was removed [W m-2]
    count: int  # particles in the region (the weight of Eq. 14)


def convective_flux(masses, heat_capacity, temperatures, velocities, positions, region,
                    volume: float) -> ConvectiveFlux:
    """q^conv (Eqs. 9, 12, 13) [W m-2] of the particles in region.

    The drift velocity is the mass-weighted mean velocity of those particles; subtracting it
    (Eq. 12) removes the drift flux of Eq. 13 and makes the result independent of the
    temperature origin. Uses the particle mass (the paper writes m_eff for a single particle).
    """
    inside = region_mask(np.asarray(positions)[:, 1], region)
    m = np.asarray(masses, float)[inside]
    c = np.broadcast_to(np.asarray(heat_capacity, float), np.shape(masses))[inside]
    T = np.asarray(temperatures, float)[inside]
    v = np.asarray(velocities, float)[inside]
    if m.size == 0:
        return ConvectiveFlux(np.zeros(3), np.zeros(3), 0)
    drift_velocity = (m[:, None] * v).sum(axis=0) / m.sum()
    energy = m * c * T
    raw = (energy[:, None] * v).sum(axis=0) / volume
    drift = drift_velocity * energy.sum() / volume
    return ConvectiveFlux(raw - drift, drift, int(m.size))


def transferred_heat_rate(temperatures, fluid_temperature, heat_transfer_coefficient,
                          surfaces, positions, region) -> float:
    """Q^trans [W]: sum over particles in region of alpha S_i (T_i - T_f) (Eq. 11 x area)."""
    inside = region_mask(np.asarray(positions)[:, 1], region)
    T = np.asarray(temperatures, float)[inside]
    S = np.broadcast_to(np.asarray(surfaces, float), np.shape(temperatures))[inside]
    return float(np.sum(heat_transfer_coefficient * S * (T - fluid_temperature)))


def reference_flux(conductivity: float, gradient: float) -> float:
    """q_s = -lambda_p dT/dy [W m-2] (Eq. 15)."""
    return -conductivity * gradient


def number_weighted_mean(values, counts) -> np.ndarray:
    """Eq. 14: sum_t q_t n_t / sum_t n_t (rows of ``values`` are samples)."""
    values = np.asarray(values, float)
    counts = np.asarray(counts, float)
    return (values * counts.reshape((-1,) + (1,) * (values.ndim - 1))).sum(axis=0) / counts.sum()


def mean_profile(y, values, edges) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bin ``values`` by ``y``: (bin centres, mean per bin (nan if empty), counts)."""
    y = np.asarray(y, float)
    values = np.asarray(values, float)
    edges = np.asarray(edges, float)
    index = np.digitize(y, edges) - 1
    valid = (index >= 0) & (index < len(edges) - 1)
    counts = np.bincount(index[valid], minlength=len(edges) - 1).astype(float)
    sums = np.bincount(index[valid], weights=values[valid], minlength=len(edges) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    return 0.5 * (edges[1:] + edges[:-1]), means, counts


# ------------------------------------------------------------------------------- statistics
@dataclasses.dataclass
class Average:
    mean: float
    standard_error: float  # batch-means estimate of the standard error of the mean
    batches: int
    samples: int


def batch_means(series, batches: int = 10, weights=None) -> Average:
    """Mean and its standard error from non-overlapping batch means (for correlated series).

    With ``weights`` (e.g. particle counts, Eq. 14) the mean and batch means are weighted.
    """
    x = np.asarray(series, float)
    w = np.ones_like(x) if weights is None else np.asarray(weights, float)
    n = x.size
    if n < 2 * batches:
        batches = max(n // 2, 1)
    size = n // batches
    if size == 0:
        raise ValueError("batch_means needs at least one sample")
    x_used, w_used = x[n - batches * size:], w[n - batches * size:]
    xb = x_used.reshape(batches, size)
    wb = w_used.reshape(batches, size)
    means = (xb * wb).sum(axis=1) / wb.sum(axis=1)
    mean = float((x_used * w_used).sum() / w_used.sum())
    error = float(means.std(ddof=1) / math.sqrt(batches)) if batches > 1 else math.inf
    return Average(mean, error, batches, int(batches * size))


def steady_state_start(series, minimum_fraction: float = 0.5) -> int:
    """Index from which ``series`` is statistically steady: the MSER rule (White 1997) — the
    truncation d minimising the squared standard error of the remaining mean, var(x[d:])/(n-d),
    searched over the first (1 - minimum_fraction) of the series on batches of 5 samples."""
    x = np.asarray(series, float)
    n = x.size
    if n < 10:
        return 0
    block = 5
    m = n // block
    blocks = x[n - m * block:].reshape(m, block).mean(axis=1)
    offset = n - m * block
    best, best_value = 0, math.inf
    for d in range(int(m * (1.0 - minimum_fraction)) + 1):
        rest = blocks[d:]
        value = rest.var() / max(len(rest), 1)
        if value < best_value:
            best, best_value = d, value
    return offset + best * block


def relative_drift(series) -> float:
    """Difference of the means of the second and first half, over the pooled std (a quick
    stationarity figure: |value| < ~0.5 for a steady, noisy series)."""
    x = np.asarray(series, float)
    half = x.size // 2
    spread = x.std()
    if half == 0 or spread == 0:
        return 0.0
    return float((x[half:].mean() - x[:half].mean()) / spread)
