"""The field exchange of one coupling step, as pure functions (no solver, no I/O).

Forgber et al. (2017), Sect. 2.3 and Fig. 1: LIGGGHTS (the master) moves the particles and
computes the contact conduction of Eq. 10 from the particles' *surface* temperatures; parscale
advances the radial profiles (Eq. 8) with the surface flux q = alpha (T_f - T_s) + Q/(4 pi R^2)
(Eq. 11 plus the contact heat); the new surface temperature goes back to LIGGGHTS.

How the contact heat gets from LIGGGHTS to parscale without being counted twice
---------------------------------------------------------------------------------
``fix heat/gran/conduction`` resets heatFlux at the start of every DEM step, adds the Eq. 10
contact rates in post_force, and then integrates Temp += (heatFlux + heatSource) dt / (m c_p)
(measured: with ``thermalCapacity`` 0, or below 1e-6, LIGGGHTS leaves Temp alone but still
computes heatFlux). The coupling keeps LIGGGHTS' integration switched on and uses it as an
*accumulator*: it writes the surface temperature T_w into Temp, sets heatSource = 0, lets
LIGGGHTS run n steps, and reads Temp back. Then

    m c_p (Temp - T_w) = sum over the n steps of heatFlux dt          (exactly, explicit Euler)

is the contact heat of the interval (:func:`contact_heat_rate`), which parscale receives as Q.
Temp is then *overwritten* with parscale's new surface temperature, so LIGGGHTS' own update
never persists: the energy is counted once, in parscale. The accumulator travels with the atom
through re-sorting and MPI migration, so nothing is lost when atoms move between ranks. With
n = 1 this is the same as reading heatFlux; with n > 1, between two coupling steps the contact
partners see a surface temperature that drifts by the lumped contact heating (no fluid
exchange), which is the coupling-interval error charted by the stage.

Identification
--------------
Every array that crosses the interface is indexed by atom id, never by LIGGGHTS' local order
(which changes with re-sorting, region changes and migration): :func:`rows_for_ids` maps ids to
solver rows through a lookup table built once.
"""
from __future__ import annotations

import numpy as np

from pyutils.validation import positive


def row_lookup(ids_in_solver_order: np.ndarray, largest_id: int | None = None) -> np.ndarray:
    """Lookup table ``table[id] = solver row`` (-1 for ids the solver does not hold).

    ``ids_in_solver_order[r]`` is the atom id of solver row r; ids must be positive, unique
    integers.

    >>> row_lookup(np.array([3, 1]), 4).tolist()
    [-1, 1, -1, 0, -1]
    """
    ids = np.asarray(ids_in_solver_order)
    if ids.ndim != 1 or not np.issubdtype(ids.dtype, np.integer):
        raise ValueError("ids_in_solver_order must be a 1-D integer array of atom ids")
    if ids.size and ids.min() < 1:
        raise ValueError(f"atom ids must be >= 1, got {int(ids.min())}")
    if np.unique(ids).size != ids.size:
        raise ValueError("atom ids must be unique")
    top = int(ids.max()) if ids.size else 0
    largest_id = top if largest_id is None else int(largest_id)
    if largest_id < top:
        raise ValueError(f"largest_id = {largest_id} is below the largest atom id {top}")
    table = np.full(largest_id + 1, -1, dtype=np.int64)
    table[ids] = np.arange(ids.size)
    return table


def rows_for_ids(table: np.ndarray, ids: np.ndarray, *, require: bool = True) -> np.ndarray:
    """Solver rows of the atoms ``ids`` (in the order given, e.g. LIGGGHTS' local order).

    With ``require`` every id must be known to the table (ValueError naming the first unknown
    one); otherwise unknown ids give -1.

    >>> table = row_lookup(np.array([3, 1]), 4)
    >>> rows_for_ids(table, np.array([1, 3])).tolist()
    [1, 0]
    """
    ids = np.asarray(ids)
    if ids.size and (ids.min() < 0 or ids.max() >= table.size):
        bad = ids[(ids < 0) | (ids >= table.size)][0]
        raise ValueError(f"atom id {int(bad)} is outside the coupled ids 1..{table.size - 1}")
    rows = table[ids]
    if require and rows.size and rows.min() < 0:
        raise ValueError(f"atom id {int(ids[np.argmin(rows)])} is not coupled")
    return rows


def contact_heat_rate(accumulated_temperature, written_temperature, heat_capacity_total,
                      interval: float) -> np.ndarray:
    """Mean contact heat rate Q [W] into each particle over a coupling interval.

    Q = m c_p (T_acc - T_w) / interval: LIGGGHTS' explicit update Temp += heatFlux dt/(m c_p)
    (Eq. 10 summed over contacts) turned back into the heat it integrated; ``written`` is the
    surface temperature written at the start of the interval. Arguments are per particle in the
    same order; ``interval`` = n dt [s] > 0.

    >>> contact_heat_rate(np.array([301.0]), np.array([300.0]), np.array([2.0]), 0.5).tolist()
    [4.0]
    """
    positive("interval", interval, unit="s")
    return (np.asarray(accumulated_temperature, float) - written_temperature) * (
        np.asarray(heat_capacity_total, float) / interval)


def region_of(y, bounds) -> np.ndarray:
    """Thermal region of each particle (Fig. 7): +1 in A (y >= y_high, held at T_top), -1 in C
    (y <= y_low, held at T_bot), 0 in B (free). ``bounds`` = (y_low, y_high).

    >>> region_of(np.array([0.0, 1.0, 2.0]), (0.5, 1.5)).tolist()
    [-1, 0, 1]
    """
    low, high = bounds
    if not low < high:
        raise ValueError(f"region bounds must satisfy y_low < y_high, got {bounds!r}")
    y = np.asarray(y, float)
    return (y >= high).astype(np.int8) - (y <= low).astype(np.int8)


def held_heat_transfer_coefficient(heat_transfer_coefficient, region) -> np.ndarray:
    """alpha per particle with the held particles (regions A and C) excluded from the fluid
    exchange: they are reset to T_top/T_bot anyway, and the paper cools region B only."""
    alpha = np.broadcast_to(np.asarray(heat_transfer_coefficient, float), np.shape(region))
    return np.where(np.asarray(region) == 0, alpha, 0.0)


def hold_heat(stored_before, stored_held) -> float:
    """Heat [J] the holding needs: sum of (stored heat at the held temperature - stored heat
    before), i.e. what region A (or C) injects to keep its particles at T_top (or T_bot)."""
    return float(np.sum(np.asarray(stored_held, float) - np.asarray(stored_before, float)))


def uniform_state(unit_state: np.ndarray, temperatures) -> np.ndarray:
    """Solver states (m x k) of k particles at uniform ``temperatures``; ``unit_state`` is the
    state of a uniform 1 K particle (linear in T for every parscale scheme)."""
    return np.multiply.outer(np.asarray(unit_state, float), np.asarray(temperatures, float))


def energy_residual(stored_change: float, hold_top: float, hold_bottom: float,
                    fluid_exchange: float) -> float:
    """change of stored heat - (heat from A + heat from C + heat from the fluid) [J]: zero to
    round-off when contact conduction conserves energy (its sum over all particles is 0)."""
    return stored_change - (hold_top + hold_bottom + fluid_exchange)
