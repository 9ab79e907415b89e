"""Time integrators for the semi-discrete system (*) of :mod:`parscale.grid`, batched over particles.

Every integrator advances all particles over one step with the boundary data (alpha, T_f, Q)
frozen over the step, and returns the new state and the step's integral of the dimensionless
surface flux g = Bi_R (T_f - T_s) + Q/(4 pi R lambda_p) with the integrator's own quadrature,
so that the heat balance closes to round-off for the conservative schemes.

Per-particle inputs (arrays of length P): ``kappa`` = a/R^2 [1/s], ``biot_radius`` = alpha R /
lambda_p, ``source`` = Bi_R T_f + Q/(4 pi R lambda_p) [K], so that g = source - Bi_R T_s.

=====================  =====  ===========================================================
name                   order  notes
=====================  =====  ===========================================================
``backward_euler``     1      L-stable; one tridiagonal solve
``crank_nicolson``     2      A-stable, rings for large grid Fourier numbers
``bdf2``               2      L-stable multistep (started with one backward Euler step)
``exponential``        exact  exact in time for piecewise-constant boundary data
``explicit_euler``     1      conditionally stable: dt <= 2 / |lambda_min| (checked)
``cvode_per_particle`` var.   SUNDIALS CVODE BDF, one small system per particle (ParScale)
``cvode_banded``       var.   SUNDIALS CVODE BDF, all particles as one banded system
=====================  =====  ===========================================================

Each class registers itself by defining ``name`` (:class:`Integrator`, :data:`REGISTRY`): the
solver, the case file, the CLI (:data:`INTEGRATORS`), the coupled bed (``one_step``) and the
speed/accuracy chart (``marker``) read the registry, so adding an integrator is one class and its
tests (tests/parscale/test_integrator_registry.py registers one).

Fast path: when all particles share a/R^2 (same radius and material) the implicit operator is
inverted once per time step size and reused: the per-particle surface condition changes only
the last diagonal entry, which a Sherman-Morrison (rank-one) correction applies, so a step costs
one small dense product plus a rank-one update. Otherwise a batched Thomas solve is used.

Compiled path: where numba imports, backward Euler, Crank-Nicolson and BDF2 run the one-pass
kernel of :mod:`parscale.kernels` instead (the numpy code above stays as the reference and the
fallback; ``integrator.compiled = False`` selects it for one integrator). Both agree to
round-off (tests/parscale/test_kernels.py). The solver calls :meth:`_Implicit.surface_step`,
which also assembles the surface source from alpha, T_f and Q, books the boundary heat and
checks inputs and result inside the same pass, and updates in place (backward Euler,
Crank-Nicolson: the state array; BDF2: the buffer of y^{k-1}, so its two buffers take turns).
:meth:`Integrator.step` leaves its input alone and returns a ring buffer on both paths.
"""
from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from parscale._lazy import lazy_module
from parscale.errors import InputError, StabilityError
from parscale.grid import Discretisation

DEFAULT_INTEGRATOR = "bdf2"

#: name -> integrator class, filled by :class:`Integrator` subclasses as they are defined
REGISTRY: dict[str, type] = {}


class _Names(Sequence):
    """The registered integrator names, the default first, then in the order defined: a live
    view, so an integrator registered later (a plug-in, a test) is listed everywhere."""

    def _names(self) -> tuple[str, ...]:
        names = tuple(REGISTRY)
        return tuple(sorted(names, key=lambda name: name != DEFAULT_INTEGRATOR))

    def __getitem__(self, index):
        return self._names()[index]

    def __len__(self) -> int:
        return len(REGISTRY)

    def __contains__(self, name) -> bool:
        return name in REGISTRY

    def __eq__(self, other) -> bool:
        return tuple(self) == tuple(other) if isinstance(other, (tuple, list, _Names)) \
            else NotImplemented

    __hash__ = None

    def __repr__(self) -> str:
        return repr(self._names())


#: the registered integrator names (``bdf2``, ``backward_euler``, ...), a live sequence
INTEGRATORS = _Names()


def integrator_class(name: str) -> type:
    """The class registered as ``name`` (InputError naming the registered ones)."""
    if name not in REGISTRY:
        raise InputError("integrator", f"unknown integrator {name!r}; allowed: "
                                       f"{', '.join(INTEGRATORS)}")
    return REGISTRY[name]


def one_step_integrators() -> tuple[str, ...]:
    """Names of the integrators marked ``one_step`` (what :class:`coupling.bed.CoupledBed`
    accepts), in the order defined."""
    return tuple(name for name, cls in REGISTRY.items() if cls.one_step)


def chart_markers() -> dict[str, str]:
    """name -> matplotlib marker of each integrator's series in the speed/accuracy chart."""
    return {name: cls.marker for name, cls in REGISTRY.items()}
kernels = lazy_module("parscale.kernels")  # numba: loaded by the first compiled step


def dgemm(*args, **options):
    """scipy's BLAS dgemm, imported on first use (scipy.linalg costs ~0.3 s to import)."""
    from scipy.linalg.blas import dgemm as blas_dgemm  # why: scipy.linalg at start-up: ~0.3 s
    return blas_dgemm(*args, **options)


# Pade-13 scaling and squaring (Higham 2005, SIAM J. Matrix Anal. Appl. 26, 1179), in numpy so
# that the exponential integrator does not pull in scipy.linalg
_PADE13 = (64764752532480000., 32382376266240000., 7771770303897600., 1187353796428800.,
           129060195264000., 10559470521600., 670442572800., 33522128640., 1323241920.,
           40840800., 960960., 16380., 182., 1.)
_THETA13 = 5.371920351148152


def expm(matrix: np.ndarray) -> np.ndarray:
    """Matrix exponential (agrees with scipy.linalg.expm to round-off, tests/parscale)."""
    a = np.asarray(matrix, dtype=float)
    norm = float(np.max(np.sum(np.abs(a), axis=0))) if a.size else 0.0
    squarings = max(0, int(np.ceil(np.log2(norm / _THETA13)))) if norm > _THETA13 else 0
    a = a / 2.0**squarings
    b, identity = _PADE13, np.eye(a.shape[0])
    a2 = a @ a
    a4 = a2 @ a2
    a6 = a2 @ a4
    u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2)
             + b[7] * a6 + b[5] * a4 + b[3] * a2 + b[1] * identity)
    v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 \
        + b[0] * identity
    result = np.linalg.solve(v - u, v + u)
    for _ in range(squarings):
        result = result @ result
    return result


def _uniform(values: np.ndarray) -> bool:
    return values.size == 1 or float(np.ptp(values)) <= 1e-13 * float(np.max(np.abs(values)))


class _Workspace:
    """Reused n x P buffers: fresh multi-megabyte arrays every step cost page faults, so
    :meth:`Integrator.step` writes into a small ring of preallocated arrays (a result stays valid for two
    further steps, which BDF2's history needs)."""

    def __init__(self, ring: int = 3):
        self.ring = ring
        self._buffers: list[np.ndarray] = []
        self._pairs: list[tuple[np.ndarray, np.ndarray]] = []
        self._shape = None
        self._next = 0

    def result(self, shape) -> np.ndarray:
        return self.pair(shape)[0]

    def pair(self, shape) -> tuple[np.ndarray, np.ndarray]:
        """The next (n x P state, P flux integral) buffers."""
        if self._shape != shape:
            self._pairs = [(np.empty(shape), np.empty(shape[1])) for _ in range(self.ring)]
            self._shape = shape
        buffers = self._pairs[self._next]
        self._next = (self._next + 1) % self.ring
        return buffers

    def release(self) -> None:
        """Give the last result buffer back (its step was rejected), so that the ring still
        never hands out a buffer that holds the current state or the history."""
        self._next = (self._next - 1) % self.ring


_ONE = np.ones(1)
_ZERO = np.zeros(1)
_NOTHING = np.zeros(0)


def _kernel_state(state: np.ndarray) -> np.ndarray:
    """The state as the kernel takes it (float64, C-contiguous, writeable): itself or a copy."""
    layout = state.flags
    if not (layout.c_contiguous and layout.writeable) or state.dtype != np.float64:
        state = np.array(state, dtype=float, order="C")
    return state


def _vector(values, count: int, name: str) -> np.ndarray:
    """A per-particle input of the integrator API as the kernel takes it: float64, C-contiguous,
    writeable (one compiled specialisation), of length 1 (shared) or ``count``."""
    array = values if type(values) is np.ndarray else np.asarray(values, dtype=float)
    if array.dtype != np.float64 or not array.flags.c_contiguous or not array.flags.writeable:
        array = np.array(array, dtype=float, order="C")
    if array.ndim == 0:
        array = array.reshape(1)
    if array.ndim != 1 or array.shape[0] not in (1, count):
        raise InputError(name, f"needs one value or {count} values, got shape {array.shape}")
    return array


class Integrator:
    """Base: holds the discretisation and its derived matrices.

    A subclass that sets ``name`` in its body registers itself (:data:`REGISTRY`): it is then
    offered by :class:`parscale.ParticleHeatSolver`, the case file, the CLI and, if
    ``one_step``, by :class:`coupling.bed.CoupledBed`; adding an integrator is one class (and
    its tests). Class attributes: ``name``, ``order`` (of accuracy in time), ``one_step`` (True:
    the step starts from the current state alone and is unconditionally stable, so resetting
    held particles keeps their heat balance exact at any coupling interval: what the coupled
    bed needs; multistep methods (BDF2), the conditionally stable explicit Euler and the
    adaptive CVODE runs are not offered there) and ``marker`` (its series in the
    speed/accuracy chart).
    """

    name = "base"
    order = 0
    one_step = False
    marker = "."

    def __init_subclass__(cls, **options):
        super().__init_subclass__(**options)
        if "name" not in cls.__dict__:  # an abstract family (_Implicit, _Cvode, ...)
            return
        if cls.name in REGISTRY:
            raise ValueError(f"integrator {cls.name!r} is already registered "
                             f"({REGISTRY[cls.name].__qualname__})")
        REGISTRY[cls.name] = cls

    def __init__(self, grid: Discretisation):
        self.grid = grid
        self.mass = np.ascontiguousarray(grid.mass)
        self.stiffness = np.ascontiguousarray(grid.stiffness)
        self.size = grid.state_size
        self.last = np.zeros(self.size)
        self.last[-1] = 1.0
        mass_inverse = np.linalg.inv(self.mass)
        self.operator = mass_inverse @ self.stiffness  # M^-1 K
        self.boundary_vector = mass_inverse[:, -1] * grid.boundary_coefficient  # M^-1 c_b e

    def reset(self) -> None:
        """Forget any step history (a multistep method restarts)."""

    def history(self) -> dict:
        """Step history a restart needs to continue identically (arrays and numbers)."""
        return {}

    def restore_history(self, history: dict) -> None:
        """Take back what :meth:`history` gave."""

    def step(self, state, time_step, kappa, biot_radius, source):
        raise NotImplementedError

    def eigenvalue_min(self, biot_radius_max: float) -> float:
        """Most negative eigenvalue of M^-1 (K - c_b Bi_R e e^T) (dimensionless, times a/R^2)."""
        matrix = self.operator - biot_radius_max * np.outer(self.boundary_vector, self.last)
        return float(np.min(np.linalg.eigvals(matrix).real))


class _Implicit(Integrator):
    """(c0 M - theta dt kappa K_Bi) y_new = rhs, with K_Bi = K - c_b Bi_R e e^T."""

    theta = 1.0
    leading = 1.0  # c0

    def __init__(self, grid: Discretisation):
        super().__init__(grid)
        self._dense_key = None
        self._bands = _bands(self.mass), _bands(self.stiffness)
        self._workspace = _Workspace()
        self._uniform_for = (None, False)
        self._factor_dt_kappa = None  # dt a/R^2 the cached Thomas factors belong to
        (m_sub, m_diag, m_sup, m_extra), (k_sub, k_diag, k_sup, k_extra) = self._bands
        self._kernel_bands = np.ascontiguousarray([m_sub, m_diag, m_sup, k_sub, k_diag, k_sup])
        self._extras = (float(m_extra), float(k_extra))
        self._parameter_key = None
        self._parameters = None
        #: of the last kernel step: [peak |T| of the centre and surface rows, bound it was held
        #: to, particles advanced]
        self.kernel_stats = np.zeros(3)
        self._factors, self._scratch = kernels.workspace(self.size)
        #: of the last kernel step, per block of :data:`parscale.kernels.BLOCK` particles:
        #: 1 advanced, < 0 failed (minus its status), 0 not run
        self.kernel_blocks, self._kernel_peaks = kernels.block_slots(1)
        self.compiled = kernels.AVAILABLE

    def _kernel_parameters(self, time_step: float) -> np.ndarray:
        """The kernel's coefficient vector for this method and step (cached per step size)."""
        raise NotImplementedError

    def _parameters_for(self, time_step: float) -> np.ndarray:
        if self._parameter_key != time_step:
            self._parameters = self._kernel_parameters(time_step)
            self._parameter_key = time_step
        return self._parameters

    def _run_kernel(self, state, previous, previous_flux, new, flux, time_step, kappa, rl, iq,
                    fs, alpha, fluid, heat, boundary_heat, extra_heat, bound, flags):
        """One pass of :func:`parscale.kernels.implicit_step` into ``new`` (which may be
        ``state`` or ``previous``: the kernel writes a block back after its last read) and
        ``flux`` (None: not stored); returns the status."""
        flags |= kernels.UNIFORM if self._is_uniform(kappa) else 0
        if previous is not None:
            flags |= kernels.MULTISTEP
        if flux is not None:
            flags |= kernels.STORE_FLUX
        if new is state:
            flags |= kernels.IN_PLACE
        count = state.shape[1]
        if self.kernel_blocks.shape[0] * kernels.BLOCK < count:
            self.kernel_blocks, self._kernel_peaks = kernels.block_slots(count)
        # a state beyond the caches: the block loop on all threads (DRAM bandwidth one core
        # cannot draw); below, single-threaded (the fork/join would cost more than it saves)
        parallel = kernels.uses_parallel(state)
        kernel = kernels.parallel_step if parallel else kernels.implicit_step
        started = time.perf_counter()
        status = kernel(
            state, state if previous is None else previous, new,
            _NOTHING if flux is None else flux,
            _NOTHING if previous_flux is None else previous_flux,
            self._parameters_for(time_step), self._kernel_bands, kappa, rl, iq, fs, alpha, fluid,
            heat, boundary_heat, extra_heat, self.kernel_stats, self._factors, self._scratch,
            self.kernel_blocks, self._kernel_peaks, bound, flags)
        kernels.record_step(parallel, time.perf_counter() - started, state)
        return status

    def advanced_blocks(self, count: int):
        """(start, stop) particle ranges the last kernel step advanced (ascending, merged)."""
        ranges = []
        block = kernels.BLOCK
        for k in np.flatnonzero(self.kernel_blocks[:-(-count // block)] == 1):
            start, stop = int(k) * block, min(int(k + 1) * block, count)
            if ranges and ranges[-1][1] == start:
                ranges[-1] = (ranges[-1][0], stop)
            else:
                ranges.append((start, stop))
        return ranges

    def _compiled_step(self, state, time_step, kappa, biot_radius, source, previous=None,
                       previous_flux=None):
        """:meth:`step` through the kernel: Bi = biot_radius, source as given; the result goes
        into a ring buffer (``state`` is left as it is), no checks (as on the numpy path)."""
        count = state.shape[1]
        kappa = _vector(kappa, count, "kappa")
        if kappa.shape[0] != count and not self._is_uniform(kappa):
            raise InputError("kappa", f"needs {count} values")
        state = _kernel_state(state)
        new, flux = self._workspace.pair(state.shape)
        self._run_kernel(state, previous, previous_flux, new, flux, time_step, kappa, _ONE, _ONE,
                         _ONE, _vector(biot_radius, count, "biot_radius"), _ZERO,
                         _vector(source, count, "source"), _NOTHING, _NOTHING, np.inf, 0)
        return new, flux

    def surface_step(self, state, time_step, kappa, rl, iq, fs, alpha, fluid, heat,
                     boundary_heat, extra_heat, bound):
        """The solver's fused step (compiled integrators only), in place: Bi = alpha rl, source
        Bi T_f + Q iq, all per particle or length 1 (float64, contiguous; length-1 inputs
        already validated). Returns (new state, status); the new state is ``state`` itself
        (backward Euler, Crank-Nicolson) or BDF2's y^{k-1} buffer, each particle's values
        written over the ones read in the same pass. Status 0: the step is taken and
        boundary_heat += fs * flux integral, extra_heat += Q dt. Otherwise (status:
        :mod:`parscale.kernels` codes, :attr:`kernel_stats` the guard's values and in [2] the
        number of particles advanced, :attr:`kernel_blocks` which blocks): a bad input changes
        nothing; a divergence is found per block of :data:`parscale.kernels.BLOCK` particles
        before its write-back: that block keeps its old values and its thread's later blocks
        are not run; the blocks that completed are advanced and booked (single-threaded: the
        blocks before the first failing one; above :data:`parscale.kernels.PARALLEL_BYTES`,
        also blocks of other threads after it). The returned state then holds both."""
        state = _kernel_state(state)
        status = self._run_kernel(state, None, None, state, None, time_step, kappa, rl, iq, fs,
                                  alpha, fluid, heat, boundary_heat, extra_heat, bound,
                                  kernels.GUARD | kernels.BOOK)
        return state, status

    def _is_uniform(self, kappa: np.ndarray) -> bool:
        """Whether all particles share a/R^2; cached for the solver's (fixed) kappa array."""
        if self._uniform_for[0] is not kappa:
            self._uniform_for = (kappa, _uniform(kappa))
        return self._uniform_for[1]

    def _dense_step(self, pairs, w, shift, delta, shape):
        """sum_k G_k y_k + w (shift - delta z_n / (1 + delta w_n)), z = sum_k G_k y_k + w shift:
        the implicit step with the per-particle surface row applied by Sherman-Morrison.

        Fused BLAS calls (scipy's dgemm on the transposed, Fortran-ordered views of the C-ordered
        nodes x particles arrays): the surface row first, then the rank-one term written into
        the result and the products accumulated onto it, about three passes over the state."""
        surface = w[-1] * shift
        for matrix, state in pairs:
            surface += dgemm(1.0, state.T, matrix[-1][:, None])[:, 0]
        correction = shift - delta * surface / (1.0 + delta * w[-1])
        new = self._workspace.result(shape)
        np.multiply.outer(w, correction, out=new)
        for matrix, state in pairs:
            result = dgemm(1.0, state.T, matrix.T, beta=1.0, c=new.T, overwrite_c=1)
            if not np.shares_memory(result, new):  # non-contiguous input: BLAS made a copy
                new[...] = result.T
        return new

    def _rhs_matrix(self, dt_kappa):
        """The matrix applied to y^k in the right-hand side (for the dense path)."""
        raise NotImplementedError

    def _dense(self, dt_kappa: float):
        key = float(dt_kappa)
        if self._dense_key != key:
            system = self.leading * self.mass - self.theta * dt_kappa * self.stiffness
            inverse = np.linalg.inv(system)
            self._inverse = inverse
            self._update = np.ascontiguousarray(inverse @ self._rhs_matrix(dt_kappa))
            self._w = np.ascontiguousarray(inverse[:, -1])
            self._dense_key = key
        return self._update, self._w

    def _solve_general(self, rhs, dt_kappa, delta):
        """Solve (c0 M - theta dt kappa K + delta e e^T) y = rhs for particles with different
        a/R^2: the tridiagonal part depends only on dt kappa, so its Thomas factors and
        w = S0^-1 e are computed once per step size (per particle) and reused; the
        per-particle surface term delta is applied by Sherman-Morrison."""
        cached = self._factor_dt_kappa
        if cached is None or cached.shape != dt_kappa.shape \
                or not np.array_equal(cached, dt_kappa):
            (m_sub, m_diag, m_sup, m_extra), (k_sub, k_diag, k_sup, _) = self._bands
            lead, theta = self.leading, self.theta
            sub = lead * m_sub[:, None] - theta * k_sub[:, None] * dt_kappa
            diag = lead * m_diag[:, None] - theta * k_diag[:, None] * dt_kappa
            sup = lead * m_sup[:, None] - theta * k_sup[:, None] * dt_kappa
            self._factors = _thomas_factor(sub, diag, sup, lead * m_extra)
            unit = np.zeros_like(diag)
            unit[-1] = 1.0
            self._factor_w = _thomas_solve(self._factors, unit)
            self._factor_dt_kappa = dt_kappa.copy()
        solution = _thomas_solve(self._factors, rhs)
        w = self._factor_w
        solution -= w * (delta * solution[-1] / (1.0 + delta * w[-1]))
        return solution


class _ThetaMethod(_Implicit):
    def _rhs_matrix(self, dt_kappa):
        return self.mass + (1.0 - self.theta) * dt_kappa * self.stiffness

    def _kernel_parameters(self, time_step):
        return kernels.theta_parameters(time_step, self.theta, self.grid.boundary_coefficient,
                                        *self._extras)

    def step(self, state, time_step, kappa, biot_radius, source):
        if self.compiled:
            return self._compiled_step(state, time_step, kappa, biot_radius, source)
        return self._numpy_step(state, time_step, kappa, biot_radius, source)

    def _numpy_step(self, state, time_step, kappa, biot_radius, source):
        c_b = self.grid.boundary_coefficient
        theta = self.theta
        surface_old = state[-1]
        dt_kappa = time_step * kappa
        delta = theta * dt_kappa * c_b * biot_radius
        shift = dt_kappa * c_b * (source - (1.0 - theta) * biot_radius * surface_old)
        if self._is_uniform(kappa):
            update, w = self._dense(dt_kappa.flat[0])
            new = self._dense_step([(update, state)], w, shift, delta, state.shape)
        else:
            rhs = self.mass @ state + (1.0 - theta) * dt_kappa * (self.stiffness @ state)
            rhs[-1] += shift
            new = self._solve_general(rhs, dt_kappa, delta)
        flux_old = source - biot_radius * surface_old
        flux_new = source - biot_radius * new[-1]
        return new, time_step * ((1.0 - theta) * flux_old + theta * flux_new)


class BackwardEuler(_ThetaMethod):
    name, order, theta = "backward_euler", 1, 1.0
    one_step, marker = True, "v"


class CrankNicolson(_ThetaMethod):
    name, order, theta = "crank_nicolson", 2, 0.5
    one_step, marker = True, "s"


class BDF2(_Implicit):
    """1.5 y^{k+1} - 2 y^k + 0.5 y^{k-1} = dt f(y^{k+1}); restarts with backward Euler whenever
    the step size changes. Its heat balance telescopes with the quadrature
    dQ_k = 2/3 dt g^{k+1} + 1/3 dQ_{k-1}, which it returns."""

    name, order, theta, leading = "bdf2", 2, 1.0, 1.5
    marker = "o"

    def __init__(self, grid):
        super().__init__(grid)
        self._starter = BackwardEuler(grid)
        self._starter._workspace = self._workspace
        self.reset()

    def reset(self):
        self._previous = None
        self._previous_step = None
        self._previous_flux_integral = None
        self._owned = False  # whether the history buffers may take the next result

    def _rhs_matrix(self, dt_kappa):
        return 2.0 * self.mass

    def history(self):
        if self._previous is None:
            return {}
        return dict(previous=self._previous.copy(), previous_step=self._previous_step,
                    previous_flux_integral=self._previous_flux_integral.copy())

    def restore_history(self, history):
        self.reset()
        if "previous" in history:
            self._previous = np.array(history["previous"], dtype=float, order="C")
            self._previous_step = float(history["previous_step"])
            self._previous_flux_integral = np.array(history["previous_flux_integral"],
                                                    dtype=float)
            self._owned = True

    def _kernel_parameters(self, time_step):
        return kernels.bdf2_parameters(time_step, self.grid.boundary_coefficient, *self._extras)

    def _restarts(self, state, time_step) -> bool:
        return self._previous is None or self._previous_step != time_step \
            or self._previous.shape != state.shape \
            or self._previous_flux_integral.shape != (state.shape[1],)

    def _remember(self, state, time_step, flux_integral, owned=False):
        self._previous = state
        self._previous_step = time_step
        self._previous_flux_integral = flux_integral
        self._owned = owned

    def _targets(self, state):
        """Buffers for y^{k+1} and its flux integral in the solver's step: those of y^{k-1}
        and its flux integral, which this pass reads and then no longer needs (so every write
        goes to a line just read), when they are this integrator's own; else new ones (the
        first step, or a history given by :meth:`step`'s caller)."""
        count = state.shape[1]
        previous, flux = self._previous, self._previous_flux_integral
        if self._owned and previous is not None and previous.shape == state.shape \
                and not np.may_share_memory(previous, state):
            if flux is None or flux.shape != (count,) or not flux.flags.c_contiguous:
                flux = np.empty(count)
            return previous, flux
        return np.empty_like(state, order="C"), np.empty(count)

    def surface_step(self, state, time_step, kappa, rl, iq, fs, alpha, fluid, heat,
                     boundary_heat, extra_heat, bound):
        """As :meth:`_Implicit.surface_step`; y^{k+1} goes into the buffer of y^{k-1} (two
        buffers take turns: the new state and the history), and the state passed in becomes
        the history. A restart (first step, new step size) runs backward Euler into it."""
        state = _kernel_state(state)
        restart = self._restarts(state, time_step)
        integrator = self._starter if restart else self
        new, flux = self._targets(state)
        status = integrator._run_kernel(
            state, None if restart else self._previous,
            None if restart else self._previous_flux_integral, new, flux, time_step, kappa, rl,
            iq, fs, alpha, fluid, heat, boundary_heat, extra_heat, bound,
            kernels.GUARD | kernels.BOOK)
        if status == 0:
            self._remember(state, time_step, flux, owned=True)
            return new, 0
        if integrator is not self:
            self.kernel_stats[:] = integrator.kernel_stats
            self.kernel_blocks = integrator.kernel_blocks
        advanced = int(self.kernel_stats[2])
        if advanced == 0:
            return state, status  # nothing written
        # partly advanced: the advanced blocks' particles in new, the others as they were
        block = kernels.BLOCK
        count = state.shape[1]
        for k in np.flatnonzero(self.kernel_blocks[:-(-count // block)] != 1):
            columns = slice(int(k) * block, min(int(k + 1) * block, count))
            new[:, columns] = state[:, columns]
        self.reset()  # the history buffer now holds parts of y^{k+1}
        return new, status

    def step(self, state, time_step, kappa, biot_radius, source):
        if self.compiled:
            if state.dtype != np.float64 or not state.flags.c_contiguous \
                    or not state.flags.writeable:
                state = np.array(state, dtype=float, order="C")  # kept as history
            restart = self._restarts(state, time_step)
            integrator = self._starter if restart else self
            new, flux_integral = integrator._compiled_step(
                state, time_step, kappa, biot_radius, source,
                None if restart else self._previous,
                None if restart else self._previous_flux_integral)
            self._remember(state, time_step, flux_integral)
            return new, flux_integral
        return self._numpy_step(state, time_step, kappa, biot_radius, source)

    def _numpy_step(self, state, time_step, kappa, biot_radius, source):
        if self._restarts(state, time_step):
            new, flux_integral = self._starter._numpy_step(state, time_step, kappa, biot_radius,
                                                           source)
        else:
            c_b = self.grid.boundary_coefficient
            dt_kappa = time_step * kappa
            delta = dt_kappa * c_b * biot_radius
            shift = dt_kappa * c_b * source
            if self._is_uniform(kappa):
                update, w = self._dense(dt_kappa.flat[0])
                new = self._dense_step([(update, state), (self._half_mass, self._previous)],
                                       w, shift, delta, state.shape)
            else:
                rhs = self.mass @ (2.0 * state - 0.5 * self._previous)
                rhs[-1] += shift
                new = self._solve_general(rhs, dt_kappa, delta)
            flux_new = source - biot_radius * new[-1]
            flux_integral = (2.0 / 3.0) * time_step * flux_new \
                + (1.0 / 3.0) * self._previous_flux_integral
        self._remember(state, time_step, flux_integral)
        return new, flux_integral

    def _dense(self, dt_kappa):
        key = float(dt_kappa)
        if self._dense_key != key:
            super()._dense(dt_kappa)
            self._half_mass = np.ascontiguousarray(self._inverse @ (-0.5 * self.mass))
        return self._update, self._w


class ExplicitEuler(Integrator):
    """Forward Euler, kept to show where it fails: stable for dt <= 2 / (kappa |lambda_min|),
    lambda_min the most negative eigenvalue of M^-1 (K - c_b Bi_R e e^T). The limit is checked
    before every step (StabilityError names it); ``check_stability=False`` lets it blow up, which
    the solver's divergence guard then stops."""

    name, order = "explicit_euler", 1
    marker = "x"

    def __init__(self, grid, check_stability: bool = True):
        super().__init__(grid)
        self.check_stability = check_stability
        self._limit_cache = {}

    def stable_time_step(self, kappa_max: float, biot_radius_max: float) -> float:
        key = round(float(biot_radius_max), 14)
        if key not in self._limit_cache:
            self._limit_cache[key] = 2.0 / abs(self.eigenvalue_min(biot_radius_max))
        return self._limit_cache[key] / kappa_max

    def step(self, state, time_step, kappa, biot_radius, source):
        if self.check_stability:
            limit = self.stable_time_step(float(np.max(kappa)), float(np.max(biot_radius)))
            if time_step > limit * (1.0 + 1e-12):
                raise StabilityError(
                    f"explicit_euler: time step {time_step:.6g} s exceeds its stability limit "
                    f"{limit:.6g} s = 2/(|lambda_min| a/R^2) for this grid and Biot number; "
                    f"use a smaller step or an implicit integrator (bdf2)")
        flux = source - biot_radius * state[-1]
        new = state + time_step * kappa * (self.operator @ state
                                           + self.boundary_vector[:, None] * flux)
        return new, time_step * flux


class Exponential(Integrator):
    """Exact in time for boundary data constant over the step: y(t+dt) from the matrix
    exponential of the augmented system [y, s, int T_s dt]. One exponential per distinct
    (dt a/R^2, Bi_R) pair, cached; meant for batches with few distinct pairs."""

    name, order = "exponential", np.inf
    one_step, marker = True, "*"
    max_groups = 256

    def __init__(self, grid):
        super().__init__(grid)
        self._cache = {}

    def _propagator(self, dt_kappa: float, biot_radius: float) -> np.ndarray:
        key = (dt_kappa, biot_radius)
        if key not in self._cache:
            m = self.size
            augmented = np.zeros((m + 2, m + 2))
            augmented[:m, :m] = self.operator - biot_radius * np.outer(self.boundary_vector,
                                                                       self.last)
            augmented[:m, m] = self.boundary_vector
            augmented[:m, :m + 1] *= dt_kappa
            augmented[m + 1, m - 1] = dt_kappa  # d/d(kappa t) of the integral of T_s
            if len(self._cache) > 4 * self.max_groups:
                self._cache.clear()
            self._cache[key] = expm(augmented)
        return self._cache[key]

    def _groups(self, time_step, kappa, biot_radius):
        """(unique (dt a/R^2, Bi_R) pairs, particle index arrays per pair or None for all).
        All particles in one group is found by min/max; otherwise the grouping is kept and
        reused while kappa and Bi_R stay equal to the last step's (no per-step np.unique:
        87 ms at 1e5 particles)."""
        kappa = np.broadcast_to(kappa, biot_radius.shape)
        if _uniform(kappa) and _uniform(biot_radius):
            return np.array([[time_step * float(kappa.flat[0])], [float(biot_radius.flat[0])]]), \
                [None]
        last = getattr(self, "_last_groups", None)
        if last is not None and last[0] == time_step and np.array_equal(last[1], kappa) \
                and np.array_equal(last[2], biot_radius):
            return last[3], last[4]
        unique, inverse = np.unique(np.stack([time_step * kappa, biot_radius]), axis=1,
                                    return_inverse=True)
        if unique.shape[1] > self.max_groups:
            raise InputError("integrator", f"exponential needs at most {self.max_groups} distinct "
                                           f"(dt a/R^2, Bi) pairs per step, got {unique.shape[1]};"
                                           f" use bdf2 for such batches")
        inverse = inverse.ravel()
        order = np.argsort(inverse, kind="stable")
        bounds = np.searchsorted(inverse[order], np.arange(unique.shape[1] + 1))
        members = [order[bounds[g]:bounds[g + 1]] for g in range(unique.shape[1])]
        self._last_groups = (time_step, kappa.copy(), biot_radius.copy(), unique, members)
        return unique, members

    def step(self, state, time_step, kappa, biot_radius, source):
        unique, members = self._groups(time_step, kappa, biot_radius)
        m = self.size
        new = np.empty_like(state)
        flux_integral = np.empty(state.shape[1])
        for group, columns in enumerate(members):
            propagator = self._propagator(float(unique[0, group]), float(unique[1, group]))
            if columns is None:  # all particles: no gather/scatter copies
                np.matmul(propagator[:m, :m], state, out=new)
                new += propagator[:m, m][:, None] * source
                surface_integral = (propagator[m + 1, :m] @ state
                                    + propagator[m + 1, m] * source) / kappa
                flux_integral[:] = time_step * source - biot_radius * surface_integral
                continue
            block = state[:, columns]
            advanced = propagator[:m, :m] @ block + propagator[:m, m][:, None] * source[columns]
            surface_integral = (propagator[m + 1, :m] @ block
                                + propagator[m + 1, m] * source[columns]) / kappa[columns]
            new[:, columns] = advanced
            flux_integral[columns] = time_step * source[columns] \
                - biot_radius[columns] * surface_integral
        return new, flux_integral


class _Cvode(Integrator):
    """SUNDIALS CVODE (BDF, variable order and step) through scikit-sundae."""

    def __init__(self, grid, rtol: float = 1e-8, atol: float = 1e-8, max_order: int = 5):
        super().__init__(grid)
        self.rtol, self.atol, self.max_order = rtol, atol, max_order
        self.statistics = {"steps": 0, "rhs_evaluations": 0}

    def _flux_integral(self, state, new, time_step, kappa):
        # CVODE gives no flux quadrature: the boundary heat is taken from the stored heat
        change = self.grid.heat_weights @ (new - state)
        return change / (kappa * self.grid.surface_factor)


class CvodePerParticle(_Cvode):
    """One CVODE system of N unknowns per particle, re-initialised every step: the way
    ParScale integrates (the performance baseline)."""

    name, order = "cvode_per_particle", 5
    marker = "P"

    def step(self, state, time_step, kappa, biot_radius, source):
        from sksundae.cvode import CVODE  # why: scikit-sundae is heavy; CVODE runs only

        operator, boundary = self.operator, self.boundary_vector
        parameters = [0.0, 0.0, 0.0]  # kappa, Bi_R, source of the particle being integrated

        def rhs(_t, y, yp, data):
            yp[:] = data[0] * (operator @ y + boundary * (data[2] - data[1] * y[-1]))

        def jacobian(_t, _y, _yp, jj, data):
            jj[:, :] = data[0] * operator
            jj[:, -1] -= data[0] * data[1] * boundary

        solver = CVODE(rhs, userdata=parameters, method="BDF", rtol=self.rtol, atol=self.atol,
                       linsolver="dense", jacfn=jacobian, max_order=self.max_order,
                       max_num_steps=100000)
        new = np.empty_like(state)
        for particle in range(state.shape[1]):
            parameters[:] = (float(kappa[particle]), float(biot_radius[particle]),
                             float(source[particle]))
            solver.init_step(0.0, state[:, particle])
            result = solver.step(time_step)
            if not result.success:
                raise RuntimeError(f"cvode_per_particle: CVODE failed on particle {particle}: "
                                   f"{result.message}")
            new[:, particle] = result.y
        return new, self._flux_integral(state, new, time_step, kappa)


class CvodeBanded(_Cvode):
    """All particles as one CVODE system (particle-major unknowns), banded Jacobian."""

    name, order = "cvode_banded", 5
    marker = "D"

    def step(self, state, time_step, kappa, biot_radius, source):
        from sksundae.cvode import CVODE  # why: scikit-sundae is heavy; CVODE runs only

        m, count = state.shape
        operator_t = np.ascontiguousarray(self.operator.T)
        boundary = self.boundary_vector
        band = 1 if self.grid.scheme in ("cds", "fv", "lumped") else m - 1
        kappa_column = kappa[:, None]

        def rhs(_t, y, yp):
            blocks = y.reshape(count, m)
            flux = source - biot_radius * blocks[:, -1]
            yp[:] = (kappa_column * (blocks @ operator_t + flux[:, None] * boundary)).ravel()

        solver = CVODE(rhs, method="BDF", rtol=self.rtol, atol=self.atol, linsolver="band",
                       lband=band, uband=band, max_order=self.max_order, max_num_steps=100000)
        result = solver.solve(np.array([0.0, time_step]), state.T.ravel())
        if not result.success:
            raise RuntimeError(f"cvode_banded: CVODE failed: {result.message}")
        new = np.ascontiguousarray(result.y[-1].reshape(count, m).T)
        return new, self._flux_integral(state, new, time_step, kappa)


def make_integrator(name: str, grid: Discretisation, **options) -> Integrator:
    """An instance of the integrator registered as ``name`` on ``grid``."""
    return integrator_class(name)(grid, **options)


def _bands(matrix: np.ndarray):
    """(sub, diag, sup, extra) of a tridiagonal matrix whose last row may also hold an entry
    two left of the diagonal (compact4's mass matrix)."""
    size = matrix.shape[0]
    sub = np.zeros(size)
    sup = np.zeros(size)
    sub[1:] = np.diagonal(matrix, -1)
    sup[:-1] = np.diagonal(matrix, 1)
    extra = matrix[-1, -3] if size >= 3 else 0.0
    check = np.diag(np.diagonal(matrix)) + np.diag(sub[1:], -1) + np.diag(sup[:-1], 1)
    if size >= 3:
        check[-1, -3] = extra
    if not np.allclose(check, matrix, rtol=0, atol=1e-300):
        raise AssertionError("matrix is not tridiagonal plus a last-row entry")
    return sub, np.diagonal(matrix).copy(), sup, extra


def _thomas_factor(sub, diag, sup, extra):
    """Forward-elimination factors of tridiagonal systems (one per column) whose last row may
    hold ``extra`` two left of the diagonal (eliminated with the row above it). Written here:
    scipy's banded solvers take one matrix at a time, not one per column."""
    size = diag.shape[0]
    upper = np.empty_like(diag)  # c'_i
    inverse = np.empty_like(diag)  # 1 / pivot_i
    lower = np.array(sub, dtype=float, copy=True)
    inverse[0] = 1.0 / diag[0]
    upper[0] = sup[0] * inverse[0]
    for i in range(1, size):
        if i == size - 1 and size >= 3 and extra != 0.0:
            lower[i] = lower[i] - extra * upper[i - 2]
        inverse[i] = 1.0 / (diag[i] - lower[i] * upper[i - 1])
        upper[i] = sup[i] * inverse[i]
    return lower, upper, inverse, extra


def _thomas_solve(factors, rhs):
    lower, upper, inverse, extra = factors
    size = rhs.shape[0]
    forward = np.empty_like(rhs)
    forward[0] = rhs[0] * inverse[0]
    for i in range(1, size):
        right = rhs[i]
        if i == size - 1 and size >= 3 and extra != 0.0:
            right = right - extra * forward[i - 2]
        forward[i] = (right - lower[i] * forward[i - 1]) * inverse[i]
    for i in range(size - 2, -1, -1):
        forward[i] -= upper[i] * forward[i + 1]
    return forward
