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


@numba.njit(cache=True, nogil=True)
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
        height_out[row] = positions[atom, 1]
    tops, bottoms = held_rows(height_out, low, high, top_out, bottom_out)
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


@numba.njit(cache=True, nogil=True)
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


@numba.njit(cache=True, nogil=True)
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


@numba.njit(cache=True, nogil=True)
def send(surface, local_of_row, temperature, written, wall_top, wall_bottom, temperature_top,
         temperature_bottom):
    """Step 7 for a rank holding every bed atom: the surface temperatures by row into
    LIGGGHTS' Temp, kept in ``written`` for the next reading; walls held."""
    for row in range(local_of_row.size):
        value = surface[row]
        written[row] = value
        temperature[local_of_row[row]] = value
    for k in range(wall_top.size):
        temperature[wall_top[k]] = temperature_top
    for k in range(wall_bottom.size):
        temperature[wall_bottom[k]] = temperature_bottom


@numba.njit(cache=True, nogil=True)
def same(first, second):
    """True if two equally long integer arrays are equal (the atom-order check of every
    coupling step; np.array_equal allocates a boolean temporary)."""
    for k in range(first.size):
        if first[k] != second[k]:
            return False
    return True


# ---------------------------------------------------------------------- any LIGGGHTS script
@numba.njit(cache=True, nogil=True)
def script_contact_heat(temperature, heat_flux, local_of_row, heat_capacity_rows, reference,
                        fresh, time_step, interval, out):
    """coupling.deck's reading: per row (atom ``local_of_row[r]``) the heat rate LIGGGHTS put
    into it over the interval, Q = (m c_p (Temp - T_ref) + heatFlux dt) / interval (Temp's
    accumulator plus this step's heatFlux, which LIGGGHTS adds only after the callback); 0
    for rows ``fresh`` in this call (their accumulator starts now). Returns sum Q."""
    total = 0.0
    inverse_interval = 1.0 / interval
    for row in range(local_of_row.size):
        if fresh[row]:
            out[row] = 0.0
            continue
        atom = local_of_row[row]
        rate = (heat_capacity_rows[row] * (temperature[atom] - reference[row])
                + heat_flux[atom] * time_step) * inverse_interval
        out[row] = rate
        total += rate
    return total


@numba.njit(cache=True, nogil=True)
def script_write(surface, temperature, heat_flux, local_of_row, heat_capacity_rows, fresh,
                 first, time_step, reference):
    """coupling.deck's write-back: Temp = T_s less this step's heatFlux dt / (m c_p), which
    LIGGGHTS' final_integrate adds back (rows ``fresh`` and the ``first`` call: Temp = T_s);
    ``reference`` keeps T_s, where the next interval's accumulator starts."""
    for row in range(local_of_row.size):
        value = surface[row]
        reference[row] = value
        atom = local_of_row[row]
        if first or fresh[row]:
            temperature[atom] = value
        else:
            temperature[atom] = value - heat_flux[atom] * time_step / heat_capacity_rows[row]


@numba.njit(cache=True, nogil=True)
def script_write_beside(surface, temperature, local_of_row, reference):
    """The write-back of an exchange run beside LIGGGHTS (coupling.dem.script), before the
    next step's contact conduction: Temp = T_s (LIGGGHTS has added the last heatFlux
    already); ``reference`` keeps T_s."""
    for row in range(local_of_row.size):
        reference[row] = surface[row]
        temperature[local_of_row[row]] = surface[row]


# ---------------------------------------------------------------------- thermal ensembles
# (coupling.states: K thermal states of one trajectory, rows k * count + i of one batch)

@numba.njit(cache=True, nogil=True)
def contact_conductance(first, second, distance, pairs, radius, out):
    """Eq. 10's geometric part per contact, g = 2 sqrt(2 pi) sqrt(R_eff delta) [m]: the
    conductance is lambda_p g, as LAMMPS' ``heat radius lambda_p sqrt(2 pi)`` conducts
    (liggghts.lammps_bed: the Hertzian contact radius sqrt(R_eff delta); R_eff = R_i R_j /
    (R_i + R_j), delta = R_i + R_j - distance). Pairs that no longer overlap conduct 0."""
    scale = 2.0 * np.sqrt(2.0 * np.pi)
    for p in range(pairs):
        ri = radius[first[p]]
        rj = radius[second[p]]
        overlap = ri + rj - distance[p]
        out[p] = scale * np.sqrt(ri * rj / (ri + rj) * overlap) if overlap > 0.0 else 0.0


@numba.njit(cache=True, nogil=True)
def area_law(first, second, distance, pairs, radius, reference_overlap, conductance, out):
    """The conductance of a law proportional to the contact area, equal to Eq. 10's at the
    overlap ``reference_overlap`` [m]: g sqrt(delta / delta_ref) (Eq. 10 goes as sqrt(A_co),
    A_co as delta)."""
    for p in range(pairs):
        overlap = radius[first[p]] + radius[second[p]] - distance[p]
        out[p] = conductance[p] * np.sqrt(overlap / reference_overlap) if overlap > 0.0 \
            else 0.0


@numba.njit(cache=True, nogil=True)
def contact_heat_states(first, second, conductances, law, pairs, surface, count,
                        conductivity, out, totals):
    """Contact heat rate Q [W] of every row of K = conductivity.size states on one contact
    list (Eq. 10 between surface temperatures): out[k count + i] = sum_j lambda_k g_ij
    (T_j - T_i), g from row law[k] of ``conductances`` (one row per contact law). Each pair
    adds to one row what it takes from the other, so the heat only moves (totals[k], the sum
    over state k's rows, is round-off)."""
    out[:] = 0.0
    for k in range(conductivity.size):
        offset = k * count
        scale = conductivity[k]
        conductance = conductances[law[k]]
        for p in range(pairs):
            i = first[p] + offset
            j = second[p] + offset
            heat = scale * conductance[p] * (surface[j] - surface[i])
            out[i] += heat
            out[j] -= heat
        total = 0.0
        for i in range(offset, offset + count):
            total += out[i]
        totals[k] = total


@numba.njit(cache=True, nogil=True)
def held_rows(heights, low, high, top_out, bottom_out):
    """The rows of region A (y >= high) and C (y <= low); returns their numbers."""
    tops = 0
    bottoms = 0
    for row in range(heights.size):
        y = heights[row]
        if y >= high:
            top_out[tops] = row
            tops += 1
        elif y <= low:
            bottom_out[bottoms] = row
            bottoms += 1
    return tops, bottoms


@numba.njit(cache=True, nogil=True)
def offset_rows(rows, count, offset, out):
    """rows[:count] + offset into out (one state's rows of an ensemble batch)."""
    for k in range(count):
        out[k] = rows[k] + offset


@numba.njit(cache=True, nogil=True)
def _inverse_box(tilt_box):
    """h^-1 of the upper-triangular h = [[L_x, xy, xz], [0, L_y, yz], [0, 0, L_z]]."""
    lx, ly, lz, xy, xz, yz = tilt_box[0], tilt_box[1], tilt_box[2], tilt_box[3], \
        tilt_box[4], tilt_box[5]
    return (1.0 / lx, -xy / (lx * ly), (xy * yz - xz * ly) / (lx * ly * lz), 1.0 / ly,
            -yz / (ly * lz), 1.0 / lz)


@numba.njit(cache=True, nogil=True)
def _image(positions, a, b, origin, tilt_box, inverse):
    """The shortest vector from sphere a to b (min image in fractional coordinates)."""
    i00, i01, i02, i11, i12, i22 = inverse
    dx = positions[b, 0] - positions[a, 0]
    dy = positions[b, 1] - positions[a, 1]
    dz = positions[b, 2] - positions[a, 2]
    s0 = i00 * dx + i01 * dy + i02 * dz
    s1 = i11 * dy + i12 * dz
    s2 = i22 * dz
    s0 -= np.floor(s0 + 0.5)
    s1 -= np.floor(s1 + 0.5)
    s2 -= np.floor(s2 + 0.5)
    return (tilt_box[0] * s0 + tilt_box[3] * s1 + tilt_box[4] * s2,
            tilt_box[1] * s1 + tilt_box[5] * s2, tilt_box[2] * s2)


@numba.njit(cache=True, nogil=True)
def box_pairs(positions, radius, origin, tilt_box, skin, first, second):
    """Every pair of spheres closer than R_a + R_b + ``skin`` in a periodic triclinic box
    (LAMMPS' ``prism``: edge vectors (L_x, 0, 0), (xy, L_y, 0), (xz, yz, L_z) in
    ``tilt_box`` = (L_x, L_y, L_z, xy, xz, yz), corner ``origin``), each pair once, through
    periodic and sheared images: the candidates of the Lees-Edwards contact list
    (coupling.dem.contacts).

    Why hand-written: LAMMPS' own ``compute property/local`` builds an occasional neighbour
    list per call (~165 us at 1,100 spheres, half a DEM step; measured), scipy's cKDTree
    knows only orthogonal boxes. A cell list in fractional coordinates s = h^-1 (x - origin):
    a pair closer than the cut-off differs by at most one cell in each direction when every
    cell is at least that wide (the widths are 1 / |row of h^-1|), and its shortest image is
    h (ds - round(ds)) while the box is thicker than twice the cut-off in every direction.
    Fewer than three cells in a direction: one cell there (each pair still once).

    Writes rows a < b into ``first``, ``second`` and returns the number of pairs (-1 when
    more than their size: call again with more room)."""
    count = positions.shape[0]
    inverse = _inverse_box(tilt_box)
    i00, i01, i02, i11, i12, i22 = inverse
    cutoff = 2.0 * radius.max() + skin
    widths = (1.0 / np.sqrt(i00 * i00 + i01 * i01 + i02 * i02),
              1.0 / np.sqrt(i11 * i11 + i12 * i12), 1.0 / i22)
    cells = np.empty(3, np.int64)
    span = np.empty(3, np.int64)
    for d in range(3):
        cells[d] = int(widths[d] / cutoff)
        if cells[d] < 3:
            cells[d] = 1
        span[d] = 1 if cells[d] >= 3 else 0
    cell_of = np.empty(count, np.int64)
    head = np.full(cells[0] * cells[1] * cells[2], -1, np.int64)
    chain = np.empty(count, np.int64)
    for a in range(count):
        dx = positions[a, 0] - origin[0]
        dy = positions[a, 1] - origin[1]
        dz = positions[a, 2] - origin[2]
        index = 0
        for d in range(3):
            value = (i00 * dx + i01 * dy + i02 * dz) if d == 0 else (
                (i11 * dy + i12 * dz) if d == 1 else i22 * dz)
            value -= np.floor(value)
            c = min(int(value * cells[d]), cells[d] - 1)
            index = index * cells[d] + c
        cell_of[a] = index
        chain[a] = head[index]
        head[index] = a
    pairs = 0
    for a in range(count):
        home = cell_of[a]
        ca = home // (cells[1] * cells[2])
        cb = (home // cells[2]) % cells[1]
        cc = home % cells[2]
        for oa in range(-span[0], span[0] + 1):
            for ob in range(-span[1], span[1] + 1):
                for oc in range(-span[2], span[2] + 1):
                    b = head[(((ca + oa) % cells[0]) * cells[1] + (cb + ob) % cells[1])
                             * cells[2] + (cc + oc) % cells[2]]
                    while b >= 0:
                        if b > a:
                            ex, ey, ez = _image(positions, a, b, origin, tilt_box, inverse)
                            reach = radius[a] + radius[b] + skin
                            if ex * ex + ey * ey + ez * ez < reach * reach:
                                if pairs >= first.size:
                                    return -1
                                first[pairs] = a
                                second[pairs] = b
                                pairs += 1
                        b = chain[b]
    return pairs


@numba.njit(cache=True, nogil=True)
def overlapping_pairs(positions, radius, origin, tilt_box, candidates_first,
                      candidates_second, candidates, first, second, distance):
    """The overlapping pairs among the first ``candidates`` of :func:`box_pairs`' list, now:
    rows into ``first``, ``second``, centre distances into ``distance``; returns their
    number."""
    inverse = _inverse_box(tilt_box)
    pairs = 0
    for k in range(candidates):
        a = candidates_first[k]
        b = candidates_second[k]
        ex, ey, ez = _image(positions, a, b, origin, tilt_box, inverse)
        reach = radius[a] + radius[b]
        squared = ex * ex + ey * ey + ez * ez
        if squared < reach * reach:
            first[pairs] = a
            second[pairs] = b
            distance[pairs] = np.sqrt(squared)
            pairs += 1
    return pairs


@numba.njit(cache=True, nogil=True)
def fractional(positions, origin, tilt_box, out):
    """s = h^-1 (x - origin) of every sphere into ``out`` (n x 3): coordinates that move
    with the box, so the affine shear of the Lees-Edwards box leaves them unchanged."""
    i00, i01, i02, i11, i12, i22 = _inverse_box(tilt_box)
    for a in range(positions.shape[0]):
        dx = positions[a, 0] - origin[0]
        dy = positions[a, 1] - origin[1]
        dz = positions[a, 2] - origin[2]
        out[a, 0] = i00 * dx + i01 * dy + i02 * dz
        out[a, 1] = i11 * dy + i12 * dz
        out[a, 2] = i22 * dz


@numba.njit(cache=True, nogil=True)
def _fractional_step(positions, reference, origin, inverse, a):
    """s - s_ref of sphere ``a``, shortest image."""
    i00, i01, i02, i11, i12, i22 = inverse
    dx = positions[a, 0] - origin[0]
    dy = positions[a, 1] - origin[1]
    dz = positions[a, 2] - origin[2]
    s0 = i00 * dx + i01 * dy + i02 * dz - reference[a, 0]
    s1 = i11 * dy + i12 * dz - reference[a, 1]
    s2 = i22 * dz - reference[a, 2]
    return s0 - np.floor(s0 + 0.5), s1 - np.floor(s1 + 0.5), s2 - np.floor(s2 + 0.5)


@numba.njit(cache=True, nogil=True)
def largest_displacement(positions, reference, origin, tilt_box):
    """The largest displacement [m] of a sphere relative to the box's affine motion and to
    the spheres' mean translation since their fractional coordinates were ``reference``
    (:func:`fractional`): |h (ds - mean ds)|, shortest image. Neither the streaming u_x =
    gamma y of a sheared box nor a uniform drift (LAMMPS' ``remap v`` streams about the
    box's middle, the fractional frame about its bottom: ds_x drifts by d xy / 2) moves two
    neighbours apart, so the contact list is rebuilt for what the spheres do, not for where
    the flow takes them."""
    inverse = _inverse_box(tilt_box)
    count = positions.shape[0]
    mean0 = 0.0
    mean1 = 0.0
    mean2 = 0.0
    for a in range(count):
        s0, s1, s2 = _fractional_step(positions, reference, origin, inverse, a)
        mean0 += s0
        mean1 += s1
        mean2 += s2
    mean0 /= count
    mean1 /= count
    mean2 /= count
    largest = 0.0
    for a in range(count):
        s0, s1, s2 = _fractional_step(positions, reference, origin, inverse, a)
        s0 -= mean0
        s1 -= mean1
        s2 -= mean2
        ex = tilt_box[0] * s0 + tilt_box[3] * s1 + tilt_box[4] * s2
        ey = tilt_box[1] * s1 + tilt_box[5] * s2
        ez = tilt_box[2] * s2
        squared = ex * ex + ey * ey + ez * ez
        if squared > largest:
            largest = squared
    return np.sqrt(largest)


@numba.njit(cache=True, nogil=True)
def alpha_states(alpha_state, count, top, tops, bottom, bottoms, out):
    """Step 4's alpha for K states that share their regions: alpha_state[k] on state k's rows,
    0 on the held rows of A and C in every state (one pass for the batch)."""
    for k in range(alpha_state.size):
        offset = k * count
        value = alpha_state[k]
        for i in range(offset, offset + count):
            out[i] = value
        for j in range(tops):
            out[top[j] + offset] = 0.0
        for j in range(bottoms):
            out[bottom[j] + offset] = 0.0


@numba.njit(cache=True, nogil=True)
def hold_states(state, top, tops, bottom, bottoms, count, temperature_top, temperature_bottom,
                weights, unit_state, unit_content, heat_per_content, out):
    """Step 6 for K states that share their regions: :func:`hold` of A (to
    temperature_top[k]) and C (temperature_bottom[k]) in every state k, its heat added to
    out[k, 0] and out[k, 1] (the same sums, in the same order, as one call per state and
    side)."""
    rows = np.empty(max(tops, bottoms, 1), np.int64)
    for k in range(temperature_top.size):
        offset = k * count
        for side in range(2):
            held = top if side == 0 else bottom
            size = tops if side == 0 else bottoms
            if size == 0:
                continue
            for j in range(size):
                rows[j] = held[j] + offset
            temperature = temperature_top[k] if side == 0 else temperature_bottom[k]
            out[k, side] += hold(state, rows, size, temperature, weights, unit_state,
                                 unit_content, heat_per_content)
