"""A scripted DEM side for the coupling loop's unit tests: no solver, known contacts.

Particles stand in a column along y, one d_p apart, each touching the next with a fixed
overlap; the column's rows are fixed, so A (top) and C (bottom) are known. At steady state
the heat through every contact is the same, which tests can compute by hand.
"""
from __future__ import annotations

import numpy as np

from coupling.dem.side import Motion, Reading


class MockSide:
    """``count`` spheres of ``radius`` [m] stacked in y from ``bottom`` [m], neighbours
    overlapping by ``overlap`` [m]; a :class:`coupling.dem.side.DemSide`."""

    periodic_in_y = False

    def __init__(self, count: int, radius: float, bottom: float, overlap: float):
        self.count = int(count)
        self.radius = np.full(self.count, float(radius))
        spacing = 2.0 * radius - overlap
        self.heights = bottom + radius + spacing * np.arange(self.count)
        self.first = np.arange(self.count - 1, dtype=np.int64)
        self.second = self.first + 1
        self.distance = np.full(self.count - 1, spacing)
        self.geometry = {"box_lengths": (2 * radius, float(self.heights[-1] + radius - bottom),
                                         2 * radius),
                         "bed_limits": (bottom, float(self.heights[-1] + radius)),
                         "region_b_bounds": None}
        self.timings = {"dem": 0.0, "exchange": 0.0, "contacts": 0.0}
        self.steps = 0
        self.started = False

    def start(self, restart: bytes | None = None) -> None:
        self.steps = 0
        self.started = True

    def run(self, steps: int, every: int, exchange, motion: bool) -> None:
        for _ in range(steps // every):
            self.steps += every
            extra = {"positions": self._positions(), "radii": self.radius.copy(),
                     "velocities": np.zeros((self.count, 3))} if motion else {}
            exchange(Reading(self.steps, self.heights.copy(), self.first, self.second,
                             self.distance, extra))
        
    def _positions(self) -> np.ndarray:
        positions = np.zeros((self.count, 3))
        positions[:, 1] = self.heights
        return positions

    def motion(self) -> Motion:
        return Motion(self.steps, self._positions(), np.zeros((self.count, 3)),
                      self.radius.copy(), np.ones(self.count))

    def checkpoint(self) -> bytes:
        return b"mock"

    def close(self) -> None:
        self.started = False
