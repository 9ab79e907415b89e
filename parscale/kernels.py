"""Compiled one-pass implicit steps (numba), the fast path of :mod:`parscale.integrators`.

Why a hand-written kernel: the numpy/BLAS step (a dense n x n product per history level via
dgemm with k = n = 10, a rank-one surface correction, separate numpy passes for the surface
source, the flux integral, the heat bookkeeping and the divergence guard) streams the
nodes x particles state through memory about seven times. dgemm with an inner dimension of 10
cannot be fused with the elementwise work around it, so at 1e6 particles (80 MB of state) the
step is DRAM-bound and costs 2.5x more per particle than at 1e5. This kernel walks the
particles in cache-sized blocks and, for each block, builds the right-hand side from the state
(and BDF2's history), solves the tridiagonal system of every particle for its increment
(Thomas, with the per-particle Robin coefficient folded into the last pivot) into a block of
scratch, checks it, then writes it back, with the flux integral and the heat bookkeeping: one
read of each input array and one write of the result. Inside a block the loops run nodes
outer, particles inner (the state keeps particles contiguous), so the inner loops vectorise.

The solver's step runs in place: the result goes over the array read in the same pass (the
state for backward Euler and Crank-Nicolson, y^{k-1} for BDF2), so no write misses the cache
(a separate output costs a read-for-ownership of every written line as well: at 1e6 particles
that was a third of the memory traffic). Because a block is written back only after its
checks, a step that fails is either atomic or stops at a block boundary: a pre-pass over the
surface inputs (alpha >= 0 and finite, T_f, Q finite) comes before any write, so a bad input
changes nothing; a divergence (non-finite, or beyond the bound) is found per block, before
its write-back, and stops the step there (the blocks before it are advanced and booked; the
solver then refuses to go on until it is restored from a checkpoint). While a block is
computed, the next block's columns are prefetched row by row (a block's row is a 4 kB page,
where the hardware prefetcher stops).

One kernel serves backward Euler, Crank-Nicolson and BDF2 (a handful of runtime coefficients,
below) and both the uniform case (all particles share a/R^2: the elimination factors are
scalars, one division per particle for the last pivot) and the mixed case (per-particle
factors, computed on the fly), so there is one compiled specialisation; ``cache=True`` keeps it
on disk between processes. Set ``PARSCALE_NUMBA=0`` to use the numpy path everywhere.

Two drivers run the same block body (:func:`_block`, through :func:`_chunk`): the
single-threaded :func:`implicit_step`, and :func:`parallel_step`, which splits the blocks into
one contiguous chunk per numba thread (``prange``, each chunk with its own scratch; the input
pre-pass is split likewise). The solver's integrators take the parallel one for states above
:data:`PARALLEL_BYTES` (0.4 MB: 5,000 particles x 10 nodes), where one core cannot draw the
memory bandwidth the step needs; below, the fork/join costs more than the second core saves
(the coupled bed, 3600 x 10, stays single-threaded). Every per-block result goes to a slot of
its own (``blocks``, ``peaks``; the heat and flux per particle), reduced after the loop, so
the drivers agree bit for bit. A failing block restores itself and stops its chunk: in
parallel the other chunks' blocks are advanced (not only those before it).
"""
from __future__ import annotations

import contextlib
import os

import numpy as np

# Shared machines (issue 14 item 3): an OpenMP thread that spins while waiting for its partner
# takes the core another process needs, and a 2-thread step then waits for a descheduled
# spinner (median 24 ms per step against 2.5 ms single-threaded beside one busy process).
# Passive waiting sleeps instead; it must be set before numba's OpenMP layer starts (at the
# first parallel step), so here, on import. An explicit setting of the user's wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

try:
    if os.environ.get("PARSCALE_NUMBA", "1").strip().lower() in ("0", "false", "no", "off"):
        raise ImportError("disabled by PARSCALE_NUMBA")
    import numba
except ImportError:  # numpy fallback (parscale.integrators keeps the reference path)
    numba = None

if numba is not None and "NUMBA_THREADING_LAYER" not in os.environ \
        and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    # GNU OpenMP first: its fork/join is cheap enough that two threads pay from ~5000
    # particles x 10 nodes (TBB's only from ~1.5e4), which is what makes 1e4 ... 1e6 flat.
    # OpenMP does not survive a fork() without exec: the project's process pools use spawn
    # (coupling.sweep); set NUMBA_THREADING_LAYER=workqueue for fork-based pools.
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]

AVAILABLE = numba is not None

#: particles per block: 512 x (state, history, scratch result) x 10 rows x 8 B = 120 kB stays in
#: L2 (and a block's row is one 4 kB page).
#: Measured on the 2-core Xeon (3600 x 9, backward Euler): 256 up to 15 % slower (each block
#: has a fixed cost: row views, loop set-up), 2048 up to 25 % slower (out of L2); flat between
#: 256 and 4096 at 1e5-1e6 particles
#: (the width is the scratch array's less PAD, so PARSCALE_BLOCK only changes the default)
BLOCK = int(os.environ.get("PARSCALE_BLOCK", "512"))

#: states larger than this [bytes] are stepped by :func:`parallel_step` (the block loop on all
#: of numba's threads), smaller ones by the single-threaded :func:`implicit_step`. Read at each
#: step (a test may lower it); PARSCALE_PARALLEL_BYTES sets the default. Measured on the
#: 2-core Xeon (2 MB of L2 per core), 10 nodes, both integrators, with numba's TBB layer:
#: 2 threads lose or break even up to 5000-7000 particles, are mixed at 1e4 (0.8 MB) and win
#: from 1.5e4 (1.2 MB: 10-40 % faster); with the OpenMP layer (the default set above) they pay
#: from about 5000 particles (0.4 MB), and at 1e4 backward Euler takes 7 instead of 10 ns per
#: particle-step. The coupled bed (3600 x 10, 0.29 MB) stays serial.
PARALLEL_BYTES = int(float(os.environ.get("PARSCALE_PARALLEL_BYTES", "4e5")))


@contextlib.contextmanager
def single_threaded(enabled: bool = True):
    """Steps taken inside run on one thread (:data:`PARALLEL_BYTES` raised for the block,
    put back after): for a caller whose process shares the cores with others, where numba's
    second thread spins for a core it does not get (coupling.deck, coupling.states)."""
    global PARALLEL_BYTES
    kept = PARALLEL_BYTES
    if enabled:
        PARALLEL_BYTES = 1 << 62
    try:
        yield
    finally:
        PARALLEL_BYTES = kept


#: scratch chunks: the most threads :func:`parallel_step` splits the blocks among
#: (numba's thread count, capped by the cores this process may run on: a job pinned to one core
#: of a shared node by its scheduler steps single-threaded)
CHUNKS = min(numba.config.NUMBA_NUM_THREADS, len(os.sched_getaffinity(0))) \
    if numba is not None else 1
_threads_set = False
#: chunks of blocks the parallel step deals out to its threads, one at a time as each thread
#: becomes free (dynamic scheduling, numba.set_parallel_chunksize(1)): with 8 per thread a
#: thread that the OS deschedules on a shared machine holds up 1/8 of its share, not the step
#: (PARSCALE_CHUNKS_PER_THREAD=1: the static split into one contiguous chunk per thread)
WORK_CHUNKS = CHUNKS * max(1, int(os.environ.get("PARSCALE_CHUNKS_PER_THREAD", "8"))) \
    if CHUNKS > 1 else 1

# the coefficient vector ``parameters``
DT, THETA, LEAD, HISTORY, C1, C2, C3, CB, M_EXTRA, K_EXTRA = range(10)
PARAMETER_COUNT = 10
# ``flags``
UNIFORM = 1  # all particles share a/R^2 (kappa[0] is used)
MULTISTEP = 2  # BDF2: the history term h M (y^k - y^{k-1}) and c3 * previous flux integral
BOOK = 4  # per written block, boundary_heat += fs * flux and extra_heat += heat * dt
GUARD = 8  # check the inputs first, then each block before its write-back; stop at a failure
STORE_FLUX = 16  # write the flux integral into ``flux``
IN_PLACE = 32  # ``new`` is ``state`` (else it is ``previous`` or an array of its own)
#: scratch rows are BLOCK + PAD wide: 4 kB apart, every row's element q would fall into the
#: same L1 set and a store to one row would falsely wait for loads from another (4K aliasing)
PAD = 24
#: rows of the work arrays the caller passes (see :func:`workspace`)
FACTOR_ROWS = 12
SCRATCH_ROWS = 14
# status codes (0: accepted)
BAD_INPUT = 1  # alpha < 0 (the caller finds where); nothing written
INPUT_NOT_FINITE = 2  # alpha, T_f or Q not finite (the caller finds which); nothing written
NOT_FINITE = 4  # a block's result is not finite: stats[2] particles were advanced
BEYOND_BOUND = 5  # |T| at a block's surface or centre beyond the bound (only checked without Q)


def workspace(size: int):
    """(factors, scratch) work arrays of :func:`implicit_step` for a state of ``size`` rows
    (scratch: one chunk per thread :func:`parallel_step` may use, each with lane rows, the mixed
    case's elimination factors, a block of new values)."""
    return (np.zeros((FACTOR_ROWS, size)),
            np.zeros((WORK_CHUNKS, SCRATCH_ROWS + 2 * size, BLOCK + PAD)))


def block_slots(count: int):
    """(blocks, peaks): one slot per block of ``count`` particles (see :func:`_chunk`)."""
    total = max(1, -(-count // BLOCK))
    return np.zeros(total, dtype=np.int64), np.zeros(total)


#: choose serial or threaded steps by their measured cost (issue 14 item 3: on a loaded machine
#: the threaded step lost 2.6-4.9x against one thread). PARSCALE_ADAPTIVE_THREADS=0: always
#: threaded above PARALLEL_BYTES.
ADAPTIVE = os.environ.get("PARSCALE_ADAPTIVE_THREADS", "1").strip().lower() not in (
    "0", "false", "no", "off")
#: every this many steps the mode that is not the faster one runs once (it may have become so)
EXPLORE_EVERY = 32


class ThreadChoice:
    """Serial or threaded, whichever costs less per byte of state now.

    The cost of the mode in use is an exponential moving average (weight 1/4) of the wall
    seconds per byte of its steps, an exploring step of the other mode replaces that mode's
    cost; a mode's first step is not counted (compiling, first touch). Until both modes have
    a cost the threaded one goes first, then one serial step; then the cheaper mode runs, and
    every :data:`EXPLORE_EVERY` steps the other one once, so a change of the machine's load
    turns the choice within a few dozen steps; what that costs is at most 1 step in 32 at the
    slower mode's price. Wall time is the measure, as a user waits for it."""

    def __init__(self):
        self.cost = {True: None, False: None}
        self.warm = {True: False, False: False}
        self.steps = 0

    def choose(self) -> bool:
        self.steps += 1
        for mode in (True, False):
            if self.cost[mode] is None:
                return mode
        best = self.cost[True] <= self.cost[False]
        return (not best) if self.steps % EXPLORE_EVERY == 0 else best

    def record(self, parallel: bool, seconds: float, nbytes: int) -> None:
        if not self.warm[parallel]:
            self.warm[parallel] = True
            return
        cost, old = seconds / max(nbytes, 1), self.cost[parallel]
        other = self.cost[not parallel]
        # the mode in use averages; an exploring step of the other one counts as it is (one
        # measurement of a mode not run for 32 steps says more about now than its old average)
        explored = other is not None and old is not None and old > other
        self.cost[parallel] = cost if old is None or explored else old + 0.25 * (cost - old)


#: the process's choice (the machine's load is the process's, not one integrator's)
thread_choice = ThreadChoice()


def uses_parallel(state) -> bool:
    """Whether a step of this state runs :func:`parallel_step`: above :data:`PARALLEL_BYTES`
    of state, on more than one thread, and (with :data:`ADAPTIVE`) when
    :data:`thread_choice` finds it the cheaper mode; the caller reports the step's wall time
    to :func:`record_step`."""
    global _threads_set
    parallel = parallel_step is not None and CHUNKS > 1 and state.nbytes > PARALLEL_BYTES
    if parallel and ADAPTIVE:
        parallel = thread_choice.choose()
    if parallel:
        if not _threads_set:  # launches the threading layer: only when it is used
            numba.set_num_threads(CHUNKS)
            _threads_set = True
        numba.set_parallel_chunksize(1)  # per calling thread: dynamic scheduling of chunks
    return parallel


def record_step(parallel: bool, seconds: float, state) -> None:
    """The wall time of a step :func:`uses_parallel` chose for (adaptive threading)."""
    if ADAPTIVE and CHUNKS > 1 and state.nbytes > PARALLEL_BYTES:
        thread_choice.record(parallel, seconds, state.nbytes)


# The kernel solves for the increment d = y' - y of every particle,
#     (lead M - theta dt kappa K_Bi) d = h M (y - y^{k-1}) + dt kappa (K y + c_b e g),
# g = s - Bi y_s the surface flux at the start of the step, then writes y' = y + d: rounding then
# scales with the (small) increment, not with y. (Solving for y' directly, with a rounded
# reciprocal pivot, drifted the stored heat of a 4000-particle bed by 1e-14 relative in 200
# steps, 25 times the numpy path's round-off.)


def theta_parameters(time_step, theta, boundary_coefficient, mass_extra, stiffness_extra):
    """Coefficients of a theta method: (M - theta dt kappa K_Bi) d = dt kappa (K y + c_b e g);
    flux integral dt ((1-theta) g + theta g')."""
    values = np.zeros(PARAMETER_COUNT)
    values[[DT, THETA, LEAD, HISTORY, C1, C2, C3, CB, M_EXTRA, K_EXTRA]] = (
        time_step, theta, 1.0, 0.0, 1.0 - theta, theta, 0.0,
        boundary_coefficient, mass_extra, stiffness_extra)
    return values


def bdf2_parameters(time_step, boundary_coefficient, mass_extra, stiffness_extra):
    """1.5 y' - 2 y + 0.5 y^{k-1} = dt f(y'): (1.5 M - dt kappa K_Bi) d = 0.5 M (y - y^{k-1})
    + dt kappa (K y + c_b e g); flux integral 2/3 dt g' + 1/3 (previous flux integral)."""
    values = np.zeros(PARAMETER_COUNT)
    values[[DT, THETA, LEAD, HISTORY, C1, C2, C3, CB, M_EXTRA, K_EXTRA]] = (
        time_step, 1.0, 1.5, 0.5, 0.0, 2.0 / 3.0, 1.0 / 3.0,
        boundary_coefficient, mass_extra, stiffness_extra)
    return values


def _prefetch(array, index):
    """Hint: array[index] will be read soon (compiled: LLVM's prefetch into L2)."""


def _ahead(array, row, start, stop):
    """Prefetch array[row, start:stop], one hint per 64-byte line (the next block's row)."""
    if start < stop:
        view = array[row, start:stop]
        for q in range(0, stop - start, 8):
            _prefetch(view, q)


def _ahead1(array, start, stop):
    """Prefetch array[start:stop] of a per-particle array (nothing for a shared value)."""
    if array.shape[0] > 1 and start < stop:
        view = array[start:stop]
        for q in range(0, stop - start, 8):
            _prefetch(view, q)


def _lane_sum(values, count):
    """values[:count].sum() (compiled with reassociation only here, so that it vectorises; a
    NaN or inf still makes it non-finite)."""
    total = 0.0
    for q in range(count):
        total += values[q]
    return total


def _count_above(values, count, limit):
    """How many of values[:count] exceed limit (an integer sum: vectorises as it is)."""
    above = 0
    for q in range(count):
        if values[q] > limit:
            above += 1
    return above


def _fold_max(values, count):
    """Max of values[:count] by halving (vectorises; destroys the lanes)."""
    while count > 1:
        half = count // 2
        rest = count - half
        for q in range(half):
            values[q] = max(values[q], values[q + rest])
        count = rest
    return values[0]


def _check_inputs(alpha, fluid, heat, lanes, f_peak):
    """The pre-pass of a guarded step, over the surface inputs only (the state is not touched):
    (status, max |T_f|, whether any Q != 0). status BAD_INPUT: alpha < 0; INPUT_NOT_FINITE:
    alpha, T_f or Q not finite (the caller finds which). Integer counts (they vectorise) and
    a lane row for the peak."""
    bad = 0
    negative = 0
    for p in range(alpha.shape[0]):
        a = alpha[p]
        if not abs(a) < np.inf:  # NaN or inf
            bad += 1
        if a < 0.0:
            negative += 1
    nonzero = 0
    for p in range(heat.shape[0]):
        h = heat[p]
        if not abs(h) < np.inf:
            bad += 1
        if h != 0.0:
            nonzero += 1
    for q in range(lanes):
        f_peak[q] = 0.0
    for b0 in range(0, fluid.shape[0], lanes):
        v = fluid[b0:b0 + lanes]
        for q in range(v.shape[0]):
            f = abs(v[q])
            if not f < np.inf:
                bad += 1
            f_peak[q] = max(f_peak[q], f)
    status = 0
    if bad:
        status = INPUT_NOT_FINITE
    elif negative:
        status = BAD_INPUT
    return status, _fold_max(f_peak, lanes), nonzero > 0


def _prepare(parameters, bands, kappa, factors, m):
    """The uniform case's scalar elimination factors (rows 0 .. m-2 do not depend on the
    surface term), written into ``factors`` (no allocation in the kernel), and the scalars
    every block shares: (s_extra, r_extra, h_extra, pivot_base, delta0, shift0, propagates)."""
    dt = parameters[DT]
    theta = parameters[THETA]
    lead = parameters[LEAD]
    a2 = parameters[HISTORY]
    cb = parameters[CB]
    m_extra = parameters[M_EXTRA]
    k_extra = parameters[K_EXTRA]
    m_sub, m_diag, m_sup = bands[0], bands[1], bands[2]
    k_sub, k_diag, k_sup = bands[3], bands[4], bands[5]
    last = m - 1
    has_extra = m >= 3
    dk0 = dt * kappa[0]
    s_sub, s_diag, s_sup = factors[0], factors[1], factors[2]
    r_sub, r_diag, r_sup = factors[3], factors[4], factors[5]
    h_sub, h_diag, h_sup = factors[6], factors[7], factors[8]
    upper, inverse, lower = factors[9], factors[10], factors[11]
    for i in range(m):
        s_sub[i] = lead * m_sub[i] - theta * dk0 * k_sub[i]
        s_diag[i] = lead * m_diag[i] - theta * dk0 * k_diag[i]
        s_sup[i] = lead * m_sup[i] - theta * dk0 * k_sup[i]
        r_sub[i] = dk0 * k_sub[i]  # right-hand side dt kappa K
        r_diag[i] = dk0 * k_diag[i]
        r_sup[i] = dk0 * k_sup[i]
        h_sub[i] = a2 * m_sub[i]  # history h M
        h_diag[i] = a2 * m_diag[i]
        h_sup[i] = a2 * m_sup[i]
        upper[i] = 0.0
        inverse[i] = 0.0
        lower[i] = s_sub[i]
    s_extra = lead * m_extra - theta * dk0 * k_extra if has_extra else 0.0
    r_extra = dk0 * k_extra if has_extra else 0.0
    h_extra = a2 * m_extra if has_extra else 0.0
    if m >= 2:
        inverse[0] = 1.0 / s_diag[0]
        upper[0] = s_sup[0] * inverse[0]
        for i in range(1, last):
            inverse[i] = 1.0 / (s_diag[i] - lower[i] * upper[i - 1])
            upper[i] = s_sup[i] * inverse[i]
        if has_extra:
            lower[last] = s_sub[last] - s_extra * upper[last - 2]
        pivot_base = s_diag[last] - lower[last] * upper[last - 1]
    else:
        pivot_base = s_diag[0]
    delta0 = theta * dk0 * cb
    shift0 = dk0 * cb
    # a non-finite value in any row reaches row 0 in the back substitution when no factor
    # u_i is 0: then rows 0 and m-1 are all the finiteness check needs
    propagates = True
    for i in range(last):
        if not (upper[i] != 0.0 and np.isfinite(upper[i])):
            propagates = False
    return s_extra, r_extra, h_extra, pivot_base, delta0, shift0, propagates


def _block(b0, b1, state, previous, new, flux, previous_flux, parameters, bands, kappa, rl,
           iq, fs, alpha, fluid, heat, boundary_heat, extra_heat, factors, scratch, limit,
           check_bound, flags, s_extra, r_extra, h_extra, pivot_base, delta0, shift0,
           propagates):
    """One block of particles b0:b1 (the loop body of :func:`_implicit_step`, shared by its
    serial and parallel drivers); returns (status, peak |T| of a failing block). ``scratch``:
    this block's chunk of the workspace (its lane rows filled by :func:`_lanes`). A failing
    block puts its old values back and is neither written nor booked."""
    m, count = state.shape
    dt = parameters[DT]
    theta = parameters[THETA]
    lead = parameters[LEAD]
    a2 = parameters[HISTORY]
    c1dt = parameters[C1] * dt
    c2dt = parameters[C2] * dt
    c3 = parameters[C3]
    cb = parameters[CB]
    m_extra = parameters[M_EXTRA]
    k_extra = parameters[K_EXTRA]
    uniform = (flags & UNIFORM) != 0
    multistep = (flags & MULTISTEP) != 0
    book = (flags & BOOK) != 0
    guard = (flags & GUARD) != 0
    store_flux = (flags & STORE_FLUX) != 0
    in_place = (flags & IN_PLACE) != 0
    m_sub, m_diag, m_sup = bands[0], bands[1], bands[2]
    k_sub, k_diag, k_sup = bands[3], bands[4], bands[5]
    last = m - 1
    has_extra = m >= 3
    block = scratch.shape[1] - PAD
    bi, src, dk, piv = scratch[0], scratch[1], scratch[2], scratch[3]
    fx, n_sum, peak = scratch[4], scratch[5], scratch[6]
    c_alpha, c_fluid, c_heat, c_rl, c_iq, zero = (scratch[7], scratch[8], scratch[9],
                                                  scratch[10], scratch[11], scratch[12])
    dl = scratch[13]  # the increment of the row below, in the back substitution
    up = scratch[SCRATCH_ROWS:SCRATCH_ROWS + m]  # mixed: elimination factors per particle
    work = scratch[SCRATCH_ROWS + m:SCRATCH_ROWS + 2 * m]  # the block's new values
    s_sub, s_diag, s_sup = factors[0], factors[1], factors[2]
    r_sub, r_diag, r_sup = factors[3], factors[4], factors[5]
    h_sub, h_diag, h_sup = factors[6], factors[7], factors[8]
    upper, inverse, lower = factors[9], factors[10], factors[11]
    many_alpha = alpha.shape[0] > 1
    many_fluid = fluid.shape[0] > 1
    many_heat = heat.shape[0] > 1
    many_rl = rl.shape[0] > 1
    many_iq = iq.shape[0] > 1
    nb = b1 - b0
    # the next block's columns are prefetched row by row while this one is computed:
    # a block's row is one 4 kB page, where the hardware prefetcher stops, so without the
    # hints a large state waits for memory at every row instead of streaming
    e1 = min(b1 + block, count)
    _ahead1(alpha, b1, e1)
    _ahead1(fluid, b1, e1)
    _ahead1(heat, b1, e1)
    if book:
        _ahead1(boundary_heat, b1, e1)
    if multistep:
        _ahead1(previous_flux, b1, e1)
    if not uniform:
        _ahead1(kappa, b1, e1)
    # ---- per-particle surface data: Bi, source, last pivot
    av = alpha[b0:b1] if many_alpha else c_alpha[:nb]
    fv = fluid[b0:b1] if many_fluid else c_fluid[:nb]
    hv = heat[b0:b1] if many_heat else c_heat[:nb]
    rv = rl[b0:b1] if many_rl else c_rl[:nb]
    iv = iq[b0:b1] if many_iq else c_iq[:nb]
    for q in range(nb):
        b = av[q] * rv[q]
        bi[q] = b
        src[q] = b * fv[q] + hv[q] * iv[q]
        piv[q] = 1.0 / (pivot_base + delta0 * b)
        n_sum[q] = 0.0

    y_last = state[last, b0:b1]
    n_last = work[last, :nb]
    if uniform:
        # ---- forward sweep with scalar factors; the last pivot carries Bi per particle
        if m == 1:
            _ahead(state, 0, b1, e1)
            if multistep:
                _ahead(previous, 0, b1, e1)
            hc = previous[last, b0:b1] if multistep else zero[:nb]
            hd = h_diag[0]
            rd = r_diag[0]
            for q in range(nb):
                y = y_last[q]
                r = rd * y + hd * (y - hc[q]) + shift0 * (src[q] - bi[q] * y)
                n_last[q] = y + r * piv[q]
        else:
            ya = state[0, b0:b1]
            yb = state[1, b0:b1]
            nn = work[0, :nb]
            rd, ru, inv = r_diag[0], r_sup[0], inverse[0]
            _ahead(state, 0, b1, e1)
            if multistep:
                _ahead(previous, 0, b1, e1)
                ha = previous[0, b0:b1]
                hb = previous[1, b0:b1]
                hd, hu = h_diag[0], h_sup[0]
                for q in range(nb):
                    nn[q] = (rd * ya[q] + ru * yb[q] + hd * (ya[q] - ha[q])
                             + hu * (yb[q] - hb[q])) * inv
            else:
                for q in range(nb):
                    nn[q] = (rd * ya[q] + ru * yb[q]) * inv
            # rows 1 .. m-2 (the row views move along: two new views per row). (Two rows
            # per loop, sharing loads, was 10 % slower: with seven or more arrays in a loop
            # LLVM's runtime alias checks give up and the loop stays scalar.)
            if multistep:
                hb, hc = ha, hb
            yc = yb
            yb = ya
            for i in range(1, last):
                ya = yb
                yb = yc
                yc = state[i + 1, b0:b1]
                np_ = nn
                nn = work[i, :nb]
                rs, rd, ru = r_sub[i], r_diag[i], r_sup[i]
                lo, inv = lower[i], inverse[i]
                _ahead(state, i, b1, e1)
                if multistep:
                    _ahead(previous, i, b1, e1)
                    ha = hb
                    hb = hc
                    hc = previous[i + 1, b0:b1]
                    hs, hd, hu = h_sub[i], h_diag[i], h_sup[i]
                    for q in range(nb):
                        r = (rs * ya[q] + rd * yb[q] + ru * yc[q] + hs * (ya[q] - ha[q])
                             + hd * (yb[q] - hb[q]) + hu * (yc[q] - hc[q]))
                        nn[q] = (r - lo * np_[q]) * inv
                else:
                    for q in range(nb):
                        r = rs * ya[q] + rd * yb[q] + ru * yc[q]
                        nn[q] = (r - lo * np_[q]) * inv
            # last row: two-left entry (compact4), Robin source, per-particle pivot
            j = last - 2 if has_extra else 0  # (its coefficients are 0 without it)
            ye = state[j, b0:b1]
            ya = state[last - 1, b0:b1]
            ne = work[j, :nb]
            np_ = work[last - 1, :nb]
            rs, rd, lo = r_sub[last], r_diag[last], lower[last]
            _ahead(state, last, b1, e1)
            if multistep:
                _ahead(previous, last, b1, e1)
                ha = previous[j, b0:b1]
                hb = previous[last - 1, b0:b1]
                hc = previous[last, b0:b1]
                hs, hd = h_sub[last], h_diag[last]
                for q in range(nb):
                    y = y_last[q]
                    r = r_extra * ye[q] + rs * ya[q] + rd * y \
                        + h_extra * (ye[q] - ha[q]) + hs * (ya[q] - hb[q]) \
                        + hd * (y - hc[q]) + shift0 * (src[q] - bi[q] * y)
                    d = (r - s_extra * ne[q] - lo * np_[q]) * piv[q]
                    dl[q] = d
                    n_last[q] = y + d
            else:
                for q in range(nb):
                    y = y_last[q]
                    r = r_extra * ye[q] + rs * ya[q] + rd * y \
                        + shift0 * (src[q] - bi[q] * y)
                    d = (r - s_extra * ne[q] - lo * np_[q]) * piv[q]
                    dl[q] = d
                    n_last[q] = y + d
            # ---- back substitution of the increment (kept in a lane row), y' = y + d
            # written to new at once, the value it replaces kept in the block's scratch
            # row (to put back if the block fails its checks). In place, the store goes
            # through the view the load came from: LLVM then sees one array and still
            # vectorises (two views of one array fail its runtime overlap check).
            for i in range(last - 1, -1, -1):
                u = upper[i]
                nn = work[i, :nb]
                yv = state[i, b0:b1]
                if in_place:
                    if propagates:
                        for q in range(nb):
                            d = nn[q] - u * dl[q]
                            dl[q] = d
                            y = yv[q]
                            nn[q] = y
                            yv[q] = y + d
                    else:
                        for q in range(nb):
                            d = nn[q] - u * dl[q]
                            dl[q] = d
                            y = yv[q]
                            nn[q] = y
                            value = y + d
                            yv[q] = value
                            n_sum[q] += value
                else:
                    tv = new[i, b0:b1]
                    if propagates:
                        for q in range(nb):
                            d = nn[q] - u * dl[q]
                            dl[q] = d
                            nn[q] = tv[q]
                            tv[q] = yv[q] + d
                    else:
                        for q in range(nb):
                            d = nn[q] - u * dl[q]
                            dl[q] = d
                            nn[q] = tv[q]
                            value = yv[q] + d
                            tv[q] = value
                            n_sum[q] += value
    else:
        # ---- mixed a/R^2: factors per particle, on the fly
        kv = kappa[b0:b1]
        for q in range(nb):
            dk[q] = dt * kv[q]
        if m == 1:
            _ahead(state, 0, b1, e1)
            _ahead(previous, 0, b1, e1)
            hc = previous[last, b0:b1]
            md, kd = m_diag[0], k_diag[0]
            for q in range(nb):
                d = dk[q]
                y = y_last[q]
                r = d * kd * y + a2 * md * (y - hc[q]) + d * cb * (src[q] - bi[q] * y)
                n_last[q] = y + r / (lead * md - theta * d * kd + theta * d * cb * bi[q])
        else:
            ya = state[0, b0:b1]
            yb = state[1, b0:b1]
            ha = previous[0, b0:b1]
            hb = previous[1, b0:b1]
            nn = work[0, :nb]
            u0 = up[0]
            md, mu, kd, ku = m_diag[0], m_sup[0], k_diag[0], k_sup[0]
            _ahead(state, 0, b1, e1)
            if multistep:
                _ahead(previous, 0, b1, e1)
            for q in range(nb):
                d = dk[q]
                r = d * (kd * ya[q] + ku * yb[q]) \
                    + a2 * (md * (ya[q] - ha[q]) + mu * (yb[q] - hb[q]))
                inv = 1.0 / (lead * md - theta * d * kd)
                u0[q] = (lead * mu - theta * d * ku) * inv
                nn[q] = r * inv
            for i in range(1, last):
                ya = state[i - 1, b0:b1]
                yb = state[i, b0:b1]
                yc = state[i + 1, b0:b1]
                ha = previous[i - 1, b0:b1]
                hb = previous[i, b0:b1]
                hc = previous[i + 1, b0:b1]
                np_ = work[i - 1, :nb]
                nn = work[i, :nb]
                ua = up[i - 1]
                ub = up[i]
                ms, md, mu = m_sub[i], m_diag[i], m_sup[i]
                ks, kd, ku = k_sub[i], k_diag[i], k_sup[i]
                _ahead(state, i, b1, e1)
                if multistep:
                    _ahead(previous, i, b1, e1)
                for q in range(nb):
                    d = dk[q]
                    r = d * (ks * ya[q] + kd * yb[q] + ku * yc[q]) \
                        + a2 * (ms * (ya[q] - ha[q]) + md * (yb[q] - hb[q])
                                + mu * (yc[q] - hc[q]))
                    lo = lead * ms - theta * d * ks
                    inv = 1.0 / (lead * md - theta * d * kd - lo * ua[q])
                    ub[q] = (lead * mu - theta * d * ku) * inv
                    nn[q] = (r - lo * np_[q]) * inv
            j = last - 2 if has_extra else 0
            ye = state[j, b0:b1]
            ya = state[last - 1, b0:b1]
            he = previous[j, b0:b1]
            ha = previous[last - 1, b0:b1]
            hb = previous[last, b0:b1]
            ne = work[j, :nb]
            np_ = work[last - 1, :nb]
            ue = up[j]
            ua = up[last - 1]
            ms, md, ks, kd = m_sub[last], m_diag[last], k_sub[last], k_diag[last]
            _ahead(state, last, b1, e1)
            if multistep:
                _ahead(previous, last, b1, e1)
            me = m_extra if has_extra else 0.0
            ke = k_extra if has_extra else 0.0
            for q in range(nb):
                d = dk[q]
                y = y_last[q]
                r = d * (ke * ye[q] + ks * ya[q] + kd * y) \
                    + a2 * (me * (ye[q] - he[q]) + ms * (ya[q] - ha[q]) + md * (y - hb[q])) \
                    + d * cb * (src[q] - bi[q] * y)
                se = lead * me - theta * d * ke
                lo = lead * ms - theta * d * ks - se * ue[q]
                increment = (r - se * ne[q] - lo * np_[q]) \
                    / (lead * md - theta * d * kd + theta * d * cb * bi[q] - lo * ua[q])
                dl[q] = increment
                n_last[q] = y + increment
            for i in range(last - 1, -1, -1):  # as in the uniform case
                nn = work[i, :nb]
                yv = state[i, b0:b1]
                ub = up[i]
                if in_place:
                    for q in range(nb):
                        d = nn[q] - ub[q] * dl[q]
                        dl[q] = d
                        y = yv[q]
                        nn[q] = y
                        value = y + d
                        yv[q] = value
                        n_sum[q] += value
                else:
                    tv = new[i, b0:b1]
                    for q in range(nb):
                        d = nn[q] - ub[q] * dl[q]
                        dl[q] = d
                        nn[q] = tv[q]
                        value = yv[q] + d
                        tv[q] = value
                        n_sum[q] += value

    # ---- flux integral with the integrator's quadrature (c1 = 0 but for Crank-Nicolson,
    # c3 = 0 but for BDF2); guard values
    # (rows 0 .. m-2 are in new, their old values in work; the last row is still in work,
    # state's last row still y_s)
    before = previous_flux[b0:b1] if multistep else zero[:nb]
    n_first = new[0, b0:b1] if m > 1 else n_last
    for q in range(nb):
        b = bi[q]
        s = src[q]
        v = n_last[q]
        w = n_first[q]
        fx[q] = c1dt * (s - b * y_last[q]) + c2dt * (s - b * v) + c3 * before[q]
        n_sum[q] += v + w
        peak[q] = max(abs(w), abs(v))

    # ---- this block's checks: a failing block gets its old values back and stops the
    # step; else its last row is written (after the last read of the block's columns of
    # state, previous and previous_flux: new and flux may be those arrays) and booked
    if guard:
        status = 0
        if not np.isfinite(_lane_sum(n_sum, nb)):
            status = NOT_FINITE
        elif check_bound and _count_above(peak, nb, limit) > 0:
            status = BEYOND_BOUND
        if status != 0:
            largest = 0.0
            for q in range(nb):
                largest = max(largest, peak[q])
            for i in range(last):
                kept = work[i, :nb]
                target = new[i, b0:b1]
                for q in range(nb):
                    target[q] = kept[q]
            return status, largest
    target = new[last, b0:b1]
    for q in range(nb):
        target[q] = n_last[q]
    if store_flux:
        out = flux[b0:b1]
        for q in range(nb):
            out[q] = fx[q]
    if book:
        booked = boundary_heat[b0:b1]
        if fs.shape[0] > 1:
            fv = fs[b0:b1]
            for q in range(nb):
                booked[q] += fv[q] * fx[q]
        else:
            scale = fs[0]
            for q in range(nb):
                booked[q] += scale * fx[q]
        if many_heat:
            extra = extra_heat[b0:b1]
            for q in range(nb):
                extra[q] += hv[q] * dt
        elif heat[0] != 0.0:
            extra = extra_heat[b0:b1]
            scale = heat[0] * dt
            for q in range(nb):
                extra[q] += scale
    return 0, 0.0

def _lanes(scratch, lanes, alpha, fluid, heat, rl, iq):
    """Fill a chunk's lane rows: shared values once (arrays are read in place)."""
    c_alpha, c_fluid, c_heat, c_rl, c_iq, zero = (scratch[7], scratch[8], scratch[9],
                                                  scratch[10], scratch[11], scratch[12])
    for q in range(lanes):
        zero[q] = 0.0
        c_alpha[q] = alpha[0]
        c_fluid[q] = fluid[0]
        c_heat[q] = heat[0]
        c_rl[q] = rl[0]
        c_iq[q] = iq[0]


def _chunk(first, stop, state, previous, new, flux, previous_flux, parameters, bands, kappa,
           rl, iq, fs, alpha, fluid, heat, boundary_heat, extra_heat, factors, scratch, limit,
           check_bound, flags, blocks, peaks, s_extra, r_extra, h_extra, pivot_base, delta0,
           shift0, propagates):
    """Blocks first .. stop-1 in turn with one chunk of scratch, stopping at the first that
    fails: blocks[k] = 1 advanced, -status failed, 0 not run; peaks[k] the failing block's
    peak (each block its own slot: the parallel driver's chunks never share one)."""
    count = state.shape[1]
    block = scratch.shape[1] - PAD
    _lanes(scratch, min(block, count), alpha, fluid, heat, rl, iq)
    for k in range(first, stop):
        b0 = k * block
        status, peak = _block(b0, min(b0 + block, count), state, previous, new, flux,
                              previous_flux, parameters, bands, kappa, rl, iq, fs, alpha, fluid,
                              heat, boundary_heat, extra_heat, factors, scratch, limit,
                              check_bound, flags, s_extra, r_extra, h_extra, pivot_base, delta0,
                              shift0, propagates)
        if status != 0:
            blocks[k] = -status
            peaks[k] = peak
            return
        blocks[k] = 1


def _check_part(alpha, fluid, heat, start, stop, lanes, buffer):
    """:func:`_check_inputs` over particles start:stop (shared values: the one value)."""
    a = alpha[start:stop] if alpha.shape[0] > 1 else alpha
    f = fluid[start:stop] if fluid.shape[0] > 1 else fluid
    h = heat[start:stop] if heat.shape[0] > 1 else heat
    return _check_inputs(a, f, h, min(lanes, stop - start), buffer)


def _begin(stats, blocks, bound, flags, status, fluid_peak, heat_acts):
    """The drivers' common start, after the guard's input pre-pass (its status, max |T_f|,
    whether any Q acts): stats reset, (limit, whether the bound is checked), the block slots
    cleared."""
    stats[0] = 0.0
    stats[1] = bound
    stats[2] = 0.0
    limit = bound
    check_bound = False
    if (flags & GUARD) != 0:
        limit = max(bound, 10.0 * fluid_peak)
        check_bound = not heat_acts
        stats[1] = limit
    for k in range(blocks.shape[0]):
        blocks[k] = 0
    return limit, check_bound


def _finish(count, block, blocks, peaks, stats):
    """Reduce the block slots: the status of the first failing block (0: none), stats[0] the
    largest peak of the failing blocks, stats[2] the particles advanced."""
    status = 0
    largest = 0.0
    advanced = 0
    for k in range((count + block - 1) // block):
        if blocks[k] == 1:
            advanced += min(block, count - k * block)
        elif blocks[k] < 0:
            if status == 0:
                status = -blocks[k]
            largest = max(largest, peaks[k])
    stats[0] = largest
    stats[2] = advanced
    return status


def _implicit_step(state, previous, new, flux, previous_flux, parameters, bands,
                   kappa, rl, iq, fs, alpha, fluid, heat, boundary_heat, extra_heat, stats,
                   factors, scratch, blocks, peaks, bound, flags):
    """One implicit step of every particle; returns a status (0 accepted, else the code of the
    first failed check) and writes stats = [peak |T| of centre/surface rows, bound used,
    particles advanced].

    state, previous, new: m x P (previous is read only with MULTISTEP). ``new`` may be
    ``state`` or ``previous`` (an update in place): a block's new values are assembled in
    scratch and written back only after every read of that block's columns and its checks.
    flux (written with STORE_FLUX; may be ``previous_flux``), previous_flux: P;
    bands: rows m_sub, m_diag, m_sup, k_sub, k_diag, k_sup of M and K (m each);
    kappa: a/R^2 (P, or only kappa[0] with UNIFORM); per particle or length 1: rl = R/lambda,
    iq = 1/(4 pi R lambda), fs = 4 pi R lambda, alpha, fluid (T_f), heat (Q).
    Bi = alpha rl, source s = Bi T_f + Q iq, surface flux g = s - Bi y_s.

    With GUARD: a pre-pass over alpha, T_f and Q (alpha >= 0, all finite) before any output
    is written (a bad input changes nothing), then per block, before its write-back: the new
    values finite and, when no Q acts, within max(bound, 10 max |T_f|) at the surface and
    centre rows. A failing block stops the step: the blocks before it are written (and booked,
    with BOOK), it and the rest are not; stats[2] says how many particles were advanced.
    With BOOK, per written block: boundary_heat += fs * flux, extra_heat += Q dt.
    factors, scratch (chunks x rows x BLOCK + PAD; this driver uses chunk 0), blocks, peaks
    (one slot per block, see :func:`_chunk`): :func:`workspace`. Single-threaded; the block
    loop of :func:`parallel_step` splits the blocks among threads."""
    m, count = state.shape
    block = scratch.shape[2] - PAD
    total = (count + block - 1) // block
    status, fluid_peak, heat_acts = 0, 0.0, False
    if (flags & GUARD) != 0:
        status, fluid_peak, heat_acts = _check_part(alpha, fluid, heat, 0, count, block,
                                                    scratch[0, 0])
    limit, check_bound = _begin(stats, blocks, bound, flags, status, fluid_peak, heat_acts)
    if status != 0:
        return status
    s_extra, r_extra, h_extra, pivot_base, delta0, shift0, propagates = _prepare(
        parameters, bands, kappa, factors, m)
    _chunk(0, total, state, previous, new, flux, previous_flux, parameters, bands, kappa, rl,
           iq, fs, alpha, fluid, heat, boundary_heat, extra_heat, factors, scratch[0], limit,
           check_bound, flags, blocks, peaks, s_extra, r_extra, h_extra, pivot_base, delta0,
           shift0, propagates)
    return _finish(count, block, blocks, peaks, stats)


def _parallel_step(state, previous, new, flux, previous_flux, parameters, bands,
                   kappa, rl, iq, fs, alpha, fluid, heat, boundary_heat, extra_heat, stats,
                   factors, scratch, blocks, peaks, bound, flags):
    """:func:`_implicit_step` with the blocks split into ``scratch.shape[0]`` contiguous chunks
    (:data:`WORK_CHUNKS`, several per thread, dealt out dynamically by ``numba.prange``), each
    with its own scratch. (numba.get_num_threads() in the kernel would keep
    it from being cached on disk.) The guard's input pre-pass runs in chunks as well. A
    failing block restores itself and stops its own chunk only: the chunks that ran beside
    it stay advanced, so the advanced particles need not be a prefix (``blocks`` says which;
    stats[2] counts them)."""
    m, count = state.shape
    block = scratch.shape[2] - PAD
    total = (count + block - 1) // block
    chunks = min(scratch.shape[0], total)
    status, fluid_peak, heat_acts = 0, 0.0, False
    if (flags & GUARD) != 0:  # the pre-pass in chunks too, reduced from per-chunk slots
        codes = np.zeros(chunks, dtype=np.int64)
        fluid_peaks = np.zeros(chunks)
        acting = np.zeros(chunks, dtype=np.int64)
        for c in _range(chunks):
            code, peak, acts = _check_part(alpha, fluid, heat, c * count // chunks,
                                           (c + 1) * count // chunks, block, scratch[c, 0])
            codes[c] = code
            fluid_peaks[c] = peak
            acting[c] = 1 if acts else 0
        for c in range(chunks):  # not finite before alpha < 0, as in one pass
            if codes[c] == INPUT_NOT_FINITE or (codes[c] == BAD_INPUT and status == 0):
                status = codes[c]
            fluid_peak = max(fluid_peak, fluid_peaks[c])
            heat_acts = heat_acts or acting[c] != 0
    limit, check_bound = _begin(stats, blocks, bound, flags, status, fluid_peak, heat_acts)
    if status != 0:
        return status
    s_extra, r_extra, h_extra, pivot_base, delta0, shift0, propagates = _prepare(
        parameters, bands, kappa, factors, m)
    for c in _range(chunks):
        _chunk(c * total // chunks, (c + 1) * total // chunks, state, previous, new, flux,
               previous_flux, parameters, bands, kappa, rl, iq, fs, alpha, fluid, heat,
               boundary_heat, extra_heat, factors, scratch[c], limit, check_bound, flags,
               blocks, peaks, s_extra, r_extra, h_extra, pivot_base, delta0, shift0,
               propagates)
    return _finish(count, block, blocks, peaks, stats)


_range = range




if AVAILABLE:
    from llvmlite import ir
    from numba.core import cgutils, types
    from numba.extending import intrinsic

    @intrinsic
    def _prefetch(typingctx, array, index):  # noqa: F811 (the compiled form)
        if not isinstance(array, types.Array) or not isinstance(index, types.Integer):
            return None

        def codegen(context, builder, signature, args):
            array_type = signature.args[0]
            view = context.make_array(array_type)(context, builder, args[0])
            pointer = cgutils.get_item_pointer(context, builder, array_type, view, [args[1]],
                                               wraparound=False)
            byte_pointer = ir.IntType(8).as_pointer()
            word = ir.IntType(32)
            function = cgutils.get_or_insert_function(
                builder.module, ir.FunctionType(ir.VoidType(), [byte_pointer, word, word, word]),
                "llvm.prefetch.p0i8")
            # read, locality 2 (prefetcht1: into L2), data cache
            builder.call(function, [builder.bitcast(pointer, byte_pointer), word(0), word(2),
                                    word(1)])
            return context.get_dummy_value()

        return types.void(array, index), codegen

    # error_model="numpy": x / 0 gives inf instead of a ZeroDivisionError branch, which would
    # stop the loops from vectorising; "contract" lets a * b + c become one FMA
    _jit = numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
    _fold_max = _jit(_fold_max)
    _check_inputs = _jit(_check_inputs)
    _ahead, _ahead1 = _jit(_ahead), _jit(_ahead1)
    _count_above = _jit(_count_above)
    _lane_sum = numba.njit(cache=True, nogil=True, error_model="numpy",
                           fastmath={"contract", "reassoc"})(_lane_sum)
    _prepare, _block, _lanes = _jit(_prepare), _jit(_block), _jit(_lanes)
    _chunk, _begin, _finish = _jit(_chunk), _jit(_begin), _jit(_finish)
    _check_part = _jit(_check_part)
    implicit_step = _jit(_implicit_step)
    _range = numba.prange
    parallel_step = numba.njit(cache=True, nogil=True, parallel=True, error_model="numpy",
                               fastmath={"contract"})(_parallel_step)
else:
    implicit_step = parallel_step = None
