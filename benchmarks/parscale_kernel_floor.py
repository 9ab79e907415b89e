"""How far parscale's compiled implicit step is from the bare arithmetic of one.

parscale's backward-Euler step (``ParticleHeatSolver.step``: compact4, 10 nodes, alpha, T_f and
Q per particle, its input and result checks and its heat bookkeeping) against the least a step
of that structure must do: the right-hand side M y (M tridiagonal) plus the surface source,
then a forward and a back substitution with factors computed once (all particles sharing
them), particles innermost so the compiler vectorises, no checks, no bookkeeping. Both on the
same batch, single-threaded, median of ``--steps`` steps after a warm-up, and one read and
write of every node (the memory traffic no step avoids); prints microseconds per step and ns
per node. The parscale step's share of a DEM step is what benchmarks/deck_overhead.py prints.

    .venv/bin/python benchmarks/parscale_kernel_floor.py [--particles 10648] [--nodes 10]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's packages


@numba.njit(fastmath=True, cache=False)
def bare_step(y, sub, diag, sup, lower, inverse, upper, source, time_step, work):
    """y <- (A^-1)(M y + dt s e_m) with A's factors (lower, inverse pivots, upper) given; the
    node rows' cases outside the particle loops, so that they vectorise."""
    m, n = y.shape
    for p in range(n):
        work[0, p] = (diag[0] * y[0, p] + sup[0] * y[1, p]) * inverse[0]
    for i in range(1, m - 1):
        for p in range(n):
            work[i, p] = (sub[i] * y[i - 1, p] + diag[i] * y[i, p] + sup[i] * y[i + 1, p]
                          - lower[i] * work[i - 1, p]) * inverse[i]
    last = m - 1
    for p in range(n):
        y[last, p] = (sub[last] * y[last - 1, p] + diag[last] * y[last, p]
                      + time_step * source[p] - lower[last] * work[last - 1, p]) \
            * inverse[last]
    for i in range(m - 2, -1, -1):
        for p in range(n):
            y[i, p] = work[i, p] - upper[i] * y[i + 1, p]


@numba.njit(fastmath=True, cache=False)
def one_pass(y, factor):
    """One read and write of every node: the memory traffic a step cannot avoid."""
    m, n = y.shape
    for i in range(m):
        for p in range(n):
            y[i, p] = y[i, p] * factor + 1e-3


def _median(step, repeats: int) -> float:
    for _ in range(10):
        step()
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        step()
        times.append(time.perf_counter() - started)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--particles", type=int, default=10648)
    parser.add_argument("--nodes", type=int, default=10)
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    from parscale import ParticleHeatSolver, Particles
    from parscale import kernels

    n, m = args.particles, args.nodes
    particles = Particles.create(n, radius=np.full(n, 0.003), conductivity=1.0,
                                 density=1000.0, heat_capacity=10.0)
    solver = ParticleHeatSolver(particles, nodes=m, scheme="compact4",
                                integrator="backward_euler",
                                initial_temperature=np.full((m, n), 300.0))
    alpha, fluid = np.full(n, 20.0), np.full(n, 300.0)
    heat = np.random.default_rng(1).random(n) * 1e-3
    with kernels.single_threaded(True):
        ours = _median(lambda: solver.step(1e-5, heat_transfer_coefficient=alpha,
                                           fluid_temperature=fluid, heat_rate=heat),
                       args.steps)
    rng = np.random.default_rng(2)
    y = 300.0 + rng.random((m, n))
    # a mass matrix M with rows summing to 1 and A = M + c (a diffusion stencil): the step
    # keeps y near 300 K (shrinking values would reach subnormal numbers and slow it down)
    sub, sup = np.full(m, 0.1), np.full(m, 0.1)
    sub[0] = sup[-1] = 0.0
    diag = 1.0 - sub - sup
    c = 0.01
    a_sub, a_sup = sub - c * (sub > 0), sup - c * (sup > 0)
    a_diag = diag + c * ((sub > 0).astype(float) + (sup > 0))
    lower, inverse, upper = a_sub.copy(), np.empty(m), np.empty(m)
    previous = 0.0
    for i in range(m):  # Thomas' factors of A, once
        pivot = a_diag[i] - a_sub[i] * previous
        inverse[i] = 1.0 / pivot
        upper[i] = previous = a_sup[i] / pivot
    bands = [sub, diag, sup, lower, inverse, upper]
    work = np.empty((m, n))
    bare = _median(lambda: bare_step(y, *bands, heat, 1e-5, work), args.steps)
    print(f"{n} particles x {m} nodes, one thread, median of {args.steps} steps")
    print(f"parscale step (checks, bookkeeping)  {ours * 1e6:8.1f} us  "
          f"({ours / (n * m) * 1e9:.2f} ns a node)")
    print(f"bare substitution (no checks)        {bare * 1e6:8.1f} us  "
          f"({bare / (n * m) * 1e9:.2f} ns a node)")
    stream = _median(lambda: one_pass(y, 0.999999), args.steps)
    print(f"one read + write of the nodes        {stream * 1e6:8.1f} us  "
          f"({stream / (n * m) * 1e9:.2f} ns a node)")
    print(f"parscale / bare: {ours / bare:.2f}; parscale / one pass: {ours / stream:.1f}")


if __name__ == "__main__":
    main()
