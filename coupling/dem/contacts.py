"""The contact list of a periodic, sheared (triclinic) box, kept as a Verlet list.

Every coupling step the loop needs the overlapping pairs (Eq. 10 conducts through them).
Finding them from scratch costs a cell list over the whole box (~0.5 ms at 1,100 spheres,
as much as a DEM step); instead :class:`ContactList` keeps the candidates closer than
R_a + R_b + ``skin`` and rebuilds them only when a pair may have crossed the skin: twice the
largest displacement since the build relative to the box's affine shear (in fractional
coordinates, :func:`coupling.kernels.largest_displacement`), plus what the change of tilt
moves a candidate pair (|d xy| (2 R + skin) / L_y), exceeds the skin: LAMMPS' rule for its
own neighbour lists (``neigh_modify check yes``) in the frame that shears with the box, so a
list lasts for what the spheres do, not for where the flow takes them.
"""
from __future__ import annotations

import numpy as np

from coupling import kernels


class ContactList:
    """Overlapping pairs of spheres of ``radius`` [m] (one per row), ``skin`` [m] beyond
    contact for the candidates."""

    def __init__(self, radius: np.ndarray, skin: float):
        self.radius = np.ascontiguousarray(radius, dtype=float)
        self.skin = float(skin)
        count = self.radius.size
        self._candidates = (np.empty(8 * count, np.int64), np.empty(8 * count, np.int64))
        self._size = 0
        self._reference = None
        self._tilt = 0.0
        self.first = np.empty(4 * count, np.int64)
        self.second = np.empty(4 * count, np.int64)
        self.distance = np.empty(4 * count)
        self.rebuilds = 0

    def reset(self) -> None:
        """Rebuild the candidates at the next :meth:`find` (a checkpoint does this, so that
        a resumed run, which starts with a fresh list, sums its contacts in the same order
        as the uninterrupted run)."""
        self._reference = None

    def _rebuild(self, positions: np.ndarray, origin: np.ndarray, box: np.ndarray) -> None:
        while True:
            found = kernels.box_pairs(positions, self.radius, origin, box, self.skin,
                                      *self._candidates)
            if found >= 0:
                break
            room = 2 * self._candidates[0].size
            self._candidates = (np.empty(room, np.int64), np.empty(room, np.int64))
        self._size = found
        if self._reference is None:
            self._reference = np.empty_like(positions)
        kernels.fractional(positions, origin, box, self._reference)
        self._tilt = float(box[3])
        self.rebuilds += 1
        if self.first.size < found:
            self.first, self.second = np.empty(found, np.int64), np.empty(found, np.int64)
            self.distance = np.empty(found)

    def find(self, positions: np.ndarray, box: np.ndarray) -> int:
        """The overlapping pairs now into ``first``, ``second`` (rows) and ``distance`` [m];
        returns their number. ``box``: origin (3), then L_x, L_y, L_z, xy, xz, yz."""
        origin, tilted = box[:3], box[3:]
        if self._reference is None:
            self._rebuild(positions, origin, tilted)
        else:
            moved = kernels.largest_displacement(positions, self._reference, origin, tilted)
            sheared = abs(float(tilted[3]) - self._tilt) * (2.0 * float(self.radius.max())
                                                          + self.skin) / float(tilted[1])
            if 2.0 * moved + sheared > self.skin:
                self._rebuild(positions, origin, tilted)
        return kernels.overlapping_pairs(positions, self.radius, origin, tilted,
                                         self._candidates[0], self._candidates[1], self._size,
                                         self.first, self.second, self.distance)
