"""Compiled one-pass loops for the per-step exchange of the coupled bed (serial fast path).

Why hand-written (numba) and not numpy: every coupling step moves a few thousand values each
way, and the numpy form of steps 2, 5 and 6 of Fig. 1 is about 25 small array operations
(fancy-index gathers, masks, flatnonzero, outer products), each a separate pass plus a few us
of call overhead; at 4000 particles that alone was ~250 us, more than the 10 % of a DEM step
the coupling may cost (benchmarks/coupling_overhead.py). One loop per direction reads each
value once. The numpy code in :mod:`coupling.bed` stays for the MPI path and as the
reference; tests/coupling/test_kernels.py asserts both agree.
"""
from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def receive(temperature, heat_flux, flux_time_step, positions, local_of_row, written,
            heat_capacity_rows, interval, low, high, wall_top, wall_bottom, wall_capacity,
            temperature_top, temperature_bottom, contact_out, height_out, top_out, bottom_out):
    """Step 2 (DEM -> parscale) for a rank holding every bed atom.

    Per solver row r (atom at local index ``local_of_row[r]``): the contact heat rate of the
    interval, Q = (m c_p (Temp - T_written) + heatFlux dt_f) / interval (coupling.exchange.
    contact_heat_rate plus the step's pending heatFlux when LIGGGHTS has not yet integrated
    it: ``flux_time_step`` = dt for the callback driver, 0 after a full run), the height y,
    and the rows of regions A (y >= high) and C (y <= low). The wall layers' holding heat,
    -m c_p (Temp - T_held) - heatFlux dt_f summed over each layer. heatFlux is cleared when
    ``flux_time_step`` > 0 (the caller writes Temp afterwards).

    Returns (rows in A, rows in C, holding heat of the top wall, of the bottom wall, sum Q).
    """
    count = local_of_row.size
    tops = 0
    bottoms = 0
    total = 0.0
    inverse_interval = 1.0 / interval
    for row in range(count):
        atom = local_of_row[row]
        heat = (temperature[atom] - written[row]) * heat_capacity_rows[row]
        if flux_time_step > 0.0:
            heat += heat_flux[atom] * flux_time_step
            heat_flux[atom] = 0.0
        rate = heat * inverse_interval
        contact_out[row] = rate
        total += rate
        y = positions[atom, 1]
        height_out[row] = y
        if y >= high:
            top_out[tops] = row
            tops += 1
        elif y <= low:
            bottom_out[bottoms] = row
            bottoms += 1
    wall_heat = np.zeros(2)
    for side in range(2):
        atoms = wall_top if side == 0 else wall_bottom
        held = temperature_top if side == 0 else temperature_bottom
        heat = 0.0
        for k in range(atoms.size):
            atom = atoms[k]
            heat -= wall_capacity * (temperature[atom] - held)
            if flux_time_step > 0.0:
                heat -= heat_flux[atom] * flux_time_step
                heat_flux[atom] = 0.0
        wall_heat[side] = heat
    return tops, bottoms, wall_heat[0], wall_heat[1], total


@numba.njit(cache=True)
def alpha_rows(alpha, region_top, tops, region_bottom, bottoms, out):
    """Step 3's bookkeeping: alpha per row (a one-element array broadcasts), 0 for the held
    rows of A and C (the paper cools region B only)."""
    if alpha.size == 1:
        out[:] = alpha[0]
    else:
        out[:] = alpha
    for k in range(tops):
        out[region_top[k]] = 0.0
    for k in range(bottoms):
        out[region_bottom[k]] = 0.0


@numba.njit(cache=True)
def hold(state, rows, count, held_temperature, weights, unit_state, unit_content,
         heat_per_content):
    """Step 5 for ``rows[:count]``: reset each held particle's profile to the uniform
    ``held_temperature`` and return the heat this takes, sum over the rows of
    H (unit_content T_held - w . y) (``heat_per_content``: one value, or one per row)."""
    nodes = state.shape[0]
    needed = 0.0
    uniform = heat_per_content.size == 1
    for k in range(count):
        row = rows[k]
        content = 0.0
        for node in range(nodes):
            content += weights[node] * state[node, row]
            state[node, row] = unit_state[node] * held_temperature
        scale = heat_per_content[0] if uniform else heat_per_content[row]
        needed += scale * (unit_content * held_temperature - content)
    return needed


@numba.njit(cache=True)
def send(state, local_of_row, temperature, written, wall_top, wall_bottom, temperature_top,
         temperature_bottom):
    """Step 6 for a rank holding every bed atom: surface temperatures (the last state row)
    into LIGGGHTS' Temp by row, kept in ``written`` for the next step 2; walls held."""
    surface = state.shape[0] - 1
    for row in range(local_of_row.size):
        value = state[surface, row]
        written[row] = value
        temperature[local_of_row[row]] = value
    for k in range(wall_top.size):
        temperature[wall_top[k]] = temperature_top
    for k in range(wall_bottom.size):
        temperature[wall_bottom[k]] = temperature_bottom


@numba.njit(cache=True)
def same(first, second):
    """True if two equally long integer arrays are equal (the atom-order check of every
    coupling step; np.array_equal allocates a boolean temporary)."""
    for k in range(first.size):
        if first[k] != second[k]:
            return False
    return True
