"""parscale: ParScale's job (intra-particle heat conduction, paper Sect. 2.2, Eq. 7-8) for
thousands to millions of particles at once.

>>> from parscale import Particles, ParticleHeatSolver
"""
import os as _os
import sys as _sys

if _sys.argv[:1] == ["-m"] and "numpy" not in _sys.modules:
    # ``python -m parscale``: one BLAS thread (the exponential integrator's small products gain
    # little from a second one, and spinning BLAS threads collapse on a shared machine); a
    # user's own OPENBLAS_NUM_THREADS wins. Library users keep their process's setting.
    _os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as _np  # noqa: E402  (after the BLAS thread setting above)

from parscale.case import Case, simulate  # noqa: E402
from parscale.errors import DivergenceError, InputError, StabilityError
from parscale.grid import DEFAULT_SCHEME, SCHEMES, discretisation
from parscale.integrators import DEFAULT_INTEGRATOR, INTEGRATORS
from parscale.particles import Particles
from parscale.solver import ParticleHeatSolver
from pyutils.validation import positive

__all__ = ["Case", "simulate", "DivergenceError", "InputError", "StabilityError", "DEFAULT_SCHEME", "SCHEMES",
           "discretisation", "DEFAULT_INTEGRATOR", "INTEGRATORS", "Particles",
           "ParticleHeatSolver", "cooling_curve"]


def cooling_curve(biot: float, fourier, nodes: int = 25, scheme: str = DEFAULT_SCHEME,
                  integrator: str = "exponential", steps_per_unit_fourier: int = 200):
    """Volume-averaged theta = (T - T_f)/(T0 - T_f) of one sphere cooled from theta = 1, at the
    radius-based Fourier numbers ``fourier`` (a t / R^2, increasing, >= 0), for the paper's Biot
    number ``biot`` = alpha d_p / lambda_p (Eq. 21). Dimensionless: R = 1 m, a = 1 m^2/s.

    >>> round(float(cooling_curve(1.0, [0.5])[0]), 6)
    0.504976
    """
    fourier = _np.asarray(fourier, dtype=float)
    if fourier.ndim != 1 or _np.any(_np.diff(fourier) < 0) or _np.any(fourier < 0):
        raise InputError("fourier", "must be a 1-D increasing array of values >= 0")
    positive("biot", biot, allow_zero=True)
    particles = Particles.create(1, radius=1.0, conductivity=1.0, density=1.0, heat_capacity=1.0)
    solver = ParticleHeatSolver(particles, nodes=nodes, scheme=scheme, integrator=integrator,
                                initial_temperature=2.0)
    alpha = biot / 2.0  # biot = alpha d / lambda with d = 2, lambda = 1
    mean = _np.empty_like(fourier)
    for index, target in enumerate(fourier):
        duration = target - solver.time
        if duration > 0:
            solver.advance(duration, 1.0 / steps_per_unit_fourier,
                           heat_transfer_coefficient=alpha, fluid_temperature=1.0)
        mean[index] = solver.mean_temperature[0] - 1.0
    return mean
