"""Structure of a particle bed: is it the paper's amorphous bed? (pure numpy/scipy, no I/O)

Forgber et al. (2017) shear a random (amorphous) packing; a bed that crystallised conducts
differently (q_cond / q_s 0.085 crystal vs 0.32 amorphous at phi 0.64, gamma_dot 1e-2,
/work/shared/notes/bed_structure.md), so every bed result records these metrics, measured over
a region (region B: the slab y_low < y < y_high) and averaged over the sampled window:

* ``q6``: Steinhardt's global bond-order parameter (Steinhardt, Nelson & Ronchetti, Phys. Rev.
  B 28, 784, 1983), Q6 = sqrt(4 pi / 13 sum_m |<Y_6m(r_ij)>|^2), the average over all bonds
  i-j with both centres in the region and |r_ij| < BOND_CUTOFF (r_i + r_j) (1.2 d: the first
  shell of a dense packing, not the second at sqrt(2) d); minimum image in the periodic axes.
  FCC 0.575, HCP 0.485, random close packing ~0.05, an ideal gas ~ 1 / sqrt(bonds). Per
  snapshot, then averaged (and its largest value kept) over the window;
* ``layering``: the strongest density wave of the centres across y, max_k |sum_j w_j exp(i k
  y_j)| / sum_j w_j over periods 2 pi / k from 0.65 to 1.25 d (the layer spacings of close
  packed planes, 0.71-0.82 d, and of wall-induced layers, ~0.9 d), with a Hann window w over the
  region (no leakage from its edges) and the sums pooled over the window's snapshots: 1 for
  planes at a fixed spacing, ~ 1/sqrt(particles x snapshots) for a uniform density;
* ``coordination`` Z: contacts (r_ij < r_i + r_j) per particle centred in the region;
* ``overlap_mean`` / ``overlap_max``: delta / (r_i + r_j) over the contacts of those particles;
* ``velocity_slope_over_shear_rate``: least-squares slope of u_x(y) over the particles centred
  in the region (pooled over the window), over gamma: 1 for homogeneous shear.

``ordered`` is q6 > Q6_ORDERED (the window's mean) or q6_max > Q6_PEAK_ORDERED (a grain that
formed within the window).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.spatial import cKDTree
from scipy.special import sph_harm_y

#: bonds shorter than this times (r_i + r_j) count for Q6
BOND_CUTOFF = 1.2
#: a window whose mean Q6 exceeds this is ordered. Measured: random packings of
#: pyutils.sphere_packing 0.03-0.07 (phi 0.30-0.64, 5 x 15 x 5 to 10 x 15 x 10 d_p, region B),
#: amorphous sheared beds 0.04-0.06, an ideal gas ~0.02-0.04; crystals: FCC 0.575, the sheared
#: lattice start at gamma_dot = 1e-2 0.52-0.54. 0.15 is three times the random value and a
#: quarter of the crystal's: a bed about a quarter crystalline (one grain) is flagged.
Q6_ORDERED = 0.15
#: a window whose largest Q6 exceeds this is ordered too: a crystal grain that grew late in the
#: window leaves its mean under Q6_ORDERED. Measured on the paper-bed points: amorphous windows
#: peak at 0.047-0.116; phi 0.60, gamma_dot 1e-3 on 6 x 6 d_p peaked at 0.27 (mean 0.141) with
#: coordination 1.1 instead of 2.1-2.3 and q_cond 2.5x below an amorphous realisation.
Q6_PEAK_ORDERED = 0.2
#: layer periods searched for the layering amplitude, in d
LAYER_PERIODS = (0.65, 1.25)
_WAVENUMBERS = 2.0 * math.pi / np.linspace(LAYER_PERIODS[0], LAYER_PERIODS[1], 241)


@dataclasses.dataclass
class StructureSample:
    """One snapshot's sums; :func:`window_structure` combines samples."""

    q6: float
    bonds: int
    particles: int  # centred in the region
    contact_ends: int  # contact ends on particles centred in the region
    overlap_sum: float
    overlap_count: int
    overlap_max: float
    layering_sum: np.ndarray  # complex, per wavenumber of _WAVENUMBERS
    layering_weight: float
    velocity_sums: np.ndarray | None  # n, sum y, sum u, sum y^2, sum y u

    def state(self) -> dict:
        """JSON-ready (a checkpoint's sampling state); :meth:`from_state` inverts it exactly."""
        state = {field.name: getattr(self, field.name) for field in dataclasses.fields(self)}
        state["layering_sum"] = [[float(z.real), float(z.imag)] for z in self.layering_sum]
        if self.velocity_sums is not None:
            state["velocity_sums"] = [float(v) for v in self.velocity_sums]
        return {key: (value.item() if hasattr(value, "item") else value)
                for key, value in state.items()}

    @classmethod
    def from_state(cls, state: dict) -> "StructureSample":
        values = dict(state)
        values["layering_sum"] = np.array([complex(re, im) for re, im in state["layering_sum"]])
        if state["velocity_sums"] is not None:
            values["velocity_sums"] = np.asarray(state["velocity_sums"], float)
        return cls(**values)


def _pairs(positions, cutoff, box_lengths, periodic):
    """Pairs i < j closer than ``cutoff`` [m], separations x_j - x_i (minimum image)."""
    x = np.asarray(positions, float).copy()
    box = np.asarray(box_lengths, float)
    periodic = np.asarray(periodic, bool)
    size = np.where(periodic, box, 0.0)
    for axis in range(3):
        if periodic[axis]:
            x[:, axis] = np.mod(x[:, axis], box[axis])
            x[:, axis] = np.minimum(x[:, axis], np.nextafter(box[axis], 0))
        else:
            x[:, axis] -= x[:, axis].min()
            size[axis] = 3.0 * (x[:, axis].max() + cutoff) + 1.0
    pairs = cKDTree(x, boxsize=size).query_pairs(cutoff, output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros(0, int), np.zeros(0, int), np.zeros((0, 3))
    i, j = pairs[:, 0], pairs[:, 1]
    separation = x[j] - x[i]
    separation -= np.where(periodic, box * np.round(separation / np.where(periodic, box, 1.0)),
                           0.0)
    return i, j, separation


def bond_order_q6(separations) -> float:
    """Global Q6 of bond vectors (n, 3): sqrt(4 pi / 13 sum_m |mean Y_6m|^2) (0 if none)."""
    bonds = np.asarray(separations, float)
    if len(bonds) == 0:
        return 0.0
    length = np.linalg.norm(bonds, axis=1)
    polar = np.arccos(np.clip(bonds[:, 2] / length, -1.0, 1.0))
    azimuth = np.arctan2(bonds[:, 1], bonds[:, 0])
    total = 0.0
    for m in range(-6, 7):
        total += abs(np.mean(sph_harm_y(6, m, polar, azimuth))) ** 2
    return float(math.sqrt(4.0 * math.pi / 13.0 * total))


def snapshot_structure(positions, radii, box_lengths, region, *, velocities=None,
                       periodic=(True, False, True),
                       bond_cutoff: float = BOND_CUTOFF) -> StructureSample:
    """The structure sums of one snapshot. ``positions`` (n, 3) [m], ``radii`` (n,) [m],
    ``box_lengths`` [m] (used on the ``periodic`` axes), ``region`` (y_low, y_high) [m];
    ``velocities`` (n, 3) [m s-1] for the velocity slope (optional)."""
    x = np.asarray(positions, float)
    radii = np.broadcast_to(np.asarray(radii, float), (len(x),))
    low, high = region
    inside = (x[:, 1] > low) & (x[:, 1] < high)
    i, j, separation = _pairs(x, 2.0 * bond_cutoff * radii.max(), box_lengths, periodic)
    distance = np.linalg.norm(separation, axis=1)
    reach = radii[i] + radii[j]
    bond = (distance < bond_cutoff * reach) & inside[i] & inside[j]
    touching = distance < reach
    ends = inside[i].astype(int) + inside[j].astype(int)
    contact = touching & (ends > 0)
    overlap = (reach - distance)[contact] / reach[contact]
    y = x[inside, 1]
    weight = np.sin(math.pi * (y - low) / (high - low)) ** 2  # Hann window over the region
    layering = (weight[None, :] * np.exp(1j * np.outer(_WAVENUMBERS / (2.0 * radii.max()),
                                                        y - low))).sum(axis=1)
    sums = None
    if velocities is not None:
        u = np.asarray(velocities, float)[inside, 0]
        sums = np.array([len(y), y.sum(), u.sum(), (y * y).sum(), (y * u).sum()])
    return StructureSample(bond_order_q6(separation[bond]), int(bond.sum()), int(inside.sum()),
                           int(ends[touching].sum()), float(overlap.sum()), int(overlap.size),
                           float(overlap.max()) if overlap.size else 0.0, layering,
                           float(weight.sum()), sums)


def window_structure(samples, shear_rate: float | None = None, *,
                     threshold: float = Q6_ORDERED) -> dict:
    """Combine the samples of an averaging window into the JSON-ready metrics (module
    docstring) and the flag ``ordered`` (mean Q6 > ``threshold`` or largest Q6 >
    :data:`Q6_PEAK_ORDERED`)."""
    samples = list(samples)
    if not samples:
        raise ValueError("window_structure needs at least one sample")
    q6 = np.array([sample.q6 for sample in samples])
    particles = sum(sample.particles for sample in samples)
    layering = np.abs(sum(sample.layering_sum for sample in samples)) / max(
        sum(sample.layering_weight for sample in samples), 1e-300)
    strongest = int(np.argmax(layering))
    overlaps = sum(sample.overlap_count for sample in samples)
    slope = math.nan
    if shear_rate and all(sample.velocity_sums is not None for sample in samples):
        n, sy, su, syy, syu = sum(sample.velocity_sums for sample in samples)
        variance = n * syy - sy * sy
        if variance > 0:
            slope = float((n * syu - sy * su) / variance / shear_rate)
    return {
        "q6": float(q6.mean()), "q6_max": float(q6.max()), "q6_min": float(q6.min()),
        "bond_cutoff_over_diameter": BOND_CUTOFF,
        "bonds_per_sample": float(np.mean([sample.bonds for sample in samples])),
        "layering": float(layering[strongest]),
        "layering_period_over_diameter": float(2.0 * math.pi / _WAVENUMBERS[strongest]),
        "coordination": sum(sample.contact_ends for sample in samples) / max(particles, 1),
        "overlap_mean": sum(sample.overlap_sum for sample in samples) / max(overlaps, 1),
        "overlap_max": max(sample.overlap_max for sample in samples),
        "velocity_slope_over_shear_rate": slope,
        "samples": len(samples), "particles_per_sample": particles / len(samples),
        "q6_ordered_threshold": threshold, "q6_peak_threshold": Q6_PEAK_ORDERED,
        "ordered": bool(q6.mean() > threshold or q6.max() > Q6_PEAK_ORDERED),
    }


def bed_structure(positions, radii, box_lengths, region, *, velocities=None,
                  shear_rate: float | None = None, periodic=(True, False, True)) -> dict:
    """:func:`window_structure` of one snapshot (a start packing, a test structure)."""
    return window_structure([snapshot_structure(positions, radii, box_lengths, region,
                                                velocities=velocities, periodic=periodic)],
                            shear_rate)
