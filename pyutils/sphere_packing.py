"""Amorphous packings of equal spheres: random insertion, then soft-sphere energy minimisation.

The "infinite-temperature quench" of O'Hern, Silbert, Liu & Nagel (Phys. Rev. E 68, 011306,
2003): centres drawn uniformly at random in the box (an ideal gas, no order at all), then the
harmonic overlap energy

    U = sum over pairs with r_ij < d of (1 - r_ij / d)^2 / 2

minimised with scipy's L-BFGS-B (neighbour pairs from scipy.spatial.cKDTree at every
evaluation; fixed spheres, e.g. rough wall layers, take part but do not move). A minimum of U is
reached by the shortest path from the random start, so no crystal has time to nucleate: the
result is as disordered as a random close packing (bond order Q6 ~ 0.05, FCC 0.575). Below
jamming (phi_J ~ 0.64 for a periodic box) U reaches 0 and no overlap remains; near phi_J the
minimisation leaves overlaps of order (phi - phi_J) d, which the DEM engine then relaxes with
its own contact law.

Pure numpy/scipy, no I/O: the same packing serves LIGGGHTS (rough walls) and LAMMPS
(Lees-Edwards), and costs seconds (cheaper than a compression run in either engine).
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import minimize
from scipy.spatial import cKDTree

#: the packing is returned once the largest overlap is below this (in d)
OVERLAP_TARGET = 1e-4
#: ... or once U fell by less than this fraction over the last JAMMED_WINDOW iterations (a jammed
#: packing: phi 0.64 in a periodic box gets there after ~1500 iterations, max overlap 0.009 d,
#: mean 0.0022 d, against 0.0077 / 0.0016 after 4000; a sheared bed there has mean 0.01-0.014)
JAMMED_DECREASE = 0.1
JAMMED_WINDOW = 300
#: at most this many L-BFGS-B iterations
MAX_ITERATIONS = 20000


@dataclasses.dataclass(frozen=True)
class PackingResult:
    positions: np.ndarray  # (n, 3) [m]
    max_overlap: float  # largest overlap delta / d (mobile-mobile and mobile-fixed pairs)
    mean_overlap: float  # mean delta / d over the overlapping pairs (0 if none)
    iterations: int
    evaluations: int


class _Energy:
    """U(x) and its gradient for ``count`` mobile spheres of unit diameter plus fixed ones."""

    def __init__(self, count, fixed, box, periodic):
        self.count = count
        self.fixed = np.zeros((0, 3)) if fixed is None else np.asarray(fixed, float)
        self.box = np.asarray(box, float)
        self.periodic = np.asarray(periodic, bool)
        # cKDTree wraps every axis: a free axis gets a period (1e9 d) no pair can span, and its
        # coordinates are moved to the middle of it
        self.size = np.where(self.periodic, self.box, 1e9)
        self.offset = np.where(self.periodic, 0.0, 5e8)
        self.evaluations = 0

    def pairs(self, x):
        """Overlapping pairs (i < j, at least one mobile), separation x_j - x_i, distance."""
        points = np.concatenate([x, self.fixed])
        wrapped = np.where(self.periodic, np.mod(points, self.size), points + self.offset)
        wrapped = np.where(self.periodic, np.minimum(wrapped, np.nextafter(self.size, 0)),
                           wrapped)
        pairs = cKDTree(wrapped, boxsize=self.size).query_pairs(1.0, output_type="ndarray")
        if len(pairs) == 0:
            return np.zeros(0, int), np.zeros(0, int), np.zeros((0, 3)), np.zeros(0)
        i, j = pairs[:, 0], pairs[:, 1]
        keep = (i < self.count) | (j < self.count)
        i, j = i[keep], j[keep]
        separation = points[j] - points[i]
        separation -= np.where(self.periodic, self.box * np.round(separation / self.box), 0.0)
        distance = np.linalg.norm(separation, axis=1)
        touching = distance < 1.0
        return i[touching], j[touching], separation[touching], distance[touching]

    def __call__(self, flat):
        self.evaluations += 1
        x = flat.reshape(self.count, 3)
        i, j, separation, distance = self.pairs(x)
        overlap = 1.0 - distance
        energy = 0.5 * float(np.dot(overlap, overlap))
        # dU/dx_j = -(1 - r) (x_j - x_i)/r = -dU/dx_i
        push = (overlap / np.maximum(distance, 1e-12))[:, None] * separation
        total = self.count + len(self.fixed)
        gradient = np.column_stack([np.bincount(i, push[:, axis], total)
                                    - np.bincount(j, push[:, axis], total)
                                    for axis in range(3)])
        return energy, gradient[:self.count].ravel()

    def overlaps(self, x):
        return 1.0 - self.pairs(x)[3]


def random_packing(count: int, box_lengths, diameter: float, rng: np.random.Generator, *,
                   periodic=(True, True, True), y_range=None, fixed=None,
                   overlap_target: float = OVERLAP_TARGET,
                   max_iterations: int = MAX_ITERATIONS) -> PackingResult:
    """``count`` sphere centres of diameter ``diameter`` in the box [0, L_x) x [0, L_y) x
    [0, L_z) (``box_lengths`` [m]), amorphous, seeded by ``rng``.

    ``periodic``: per axis. ``y_range`` = (low, high) [m]: the centres are inserted in and held
    to this slab (e.g. between two wall layers; default the whole box). ``fixed`` (m, 3) [m]:
    spheres that repel but do not move (rough wall layers). The minimisation stops when the
    largest overlap is below ``overlap_target`` d (or U stops falling: a jammed packing); the
    result reports the largest and mean overlap left.
    """
    box = np.asarray(box_lengths, float) / diameter
    low, high = (0.0, box[1]) if y_range is None else (y_range[0] / diameter,
                                                        y_range[1] / diameter)
    start = rng.uniform(0.0, 1.0, (count, 3)) * box
    start[:, 1] = low + rng.uniform(0.0, 1.0, count) * (high - low)
    energy = _Energy(count, None if fixed is None else np.asarray(fixed, float) / diameter,
                     box, periodic)
    bounds = None
    if y_range is not None or not periodic[1]:
        bounds = [(None, None), (low, high), (None, None)] * count

    iterations, history = [0], []

    def stop_when_relaxed(x):
        """Relaxed (largest overlap below the target) or jammed (U fell by less than
        JAMMED_DECREASE over the last JAMMED_WINDOW iterations): stop."""
        iterations[0] += 1
        if iterations[0] % 10:
            return
        overlaps = energy.overlaps(x.reshape(count, 3))
        if overlaps.size == 0 or overlaps.max() < overlap_target:
            raise StopIteration
        history.append(0.5 * float(np.dot(overlaps, overlaps)))
        back = JAMMED_WINDOW // 10
        if len(history) > back and history[-1] > (1.0 - JAMMED_DECREASE) * history[-1 - back]:
            raise StopIteration

    result = minimize(energy, start.ravel(), jac=True, method="L-BFGS-B", bounds=bounds,
                      callback=stop_when_relaxed,
                      options={"maxiter": max_iterations, "maxfun": 4 * max_iterations,
                               "ftol": 1e-16, "gtol": 1e-12, "maxcor": 20})
    x = result.x.reshape(count, 3)
    x = np.where(energy.periodic, np.mod(x, box), x)
    overlaps = energy.overlaps(x)
    return PackingResult(x * diameter, float(overlaps.max()) if overlaps.size else 0.0,
                         float(overlaps.mean()) if overlaps.size else 0.0, int(result.nit),
                         energy.evaluations)
