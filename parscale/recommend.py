"""Which particle model does a scene need? The cheapest that meets a requested error.

The scene is a sphere whose surrounding fluid temperature changes in a step (the hardest case
for a particle model: a cooling or heating transient), characterised by the paper's Biot number
(Eq. 21, Bi = alpha d_p / lambda_p) and the time span in radius-based Fourier numbers
(Fo = a t / R^2). Each candidate model is run with the exact-in-time integrator and compared
with Crank's series (:mod:`pyutils.analytical`):

    error = max over Fo in [0.01, Fo_end] with theta_exact >= 0.01 of
            max(|theta_mean - exact| / exact, |theta_surface - exact| / exact)

(theta = (T - T_f)/(T0 - T_f); instants after the particle has equilibrated to 1 % are left
out because a relative error there says nothing, and so is the first skin transient before
Fo = 0.01, which no coupled DEM step resolves). Candidates in order of cost: the lumped
model, then the 4th-order radial scheme with 3, 4, 5, ... 49 nodes. The time step for coupled
stepping with BDF2 is then chosen so that the time error stays below half the tolerance.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys

import numpy as np

from parscale.errors import InputError
from parscale.particles import Particles
from parscale.solver import ParticleHeatSolver
from pyutils.analytical import sphere_cooling_mean_theta, sphere_cooling_theta
from pyutils.validation import in_range, positive

NODE_LADDER = (3, 4, 5, 6, 8, 10, 13, 17, 25, 33, 49)


@dataclasses.dataclass(frozen=True)
class Recommendation:
    model: str  # "lumped" or "1-D"
    scheme: str
    nodes: int
    estimated_error: float  # the error defined in the module docstring
    integrator: str
    time_step_fourier: float  # suggested BDF2 step in units of R^2/a
    time_step_error: float  # its measured time-discretisation error (same definition)
    lumped_error: float  # what the lumped model would have cost in accuracy
    note: str

    def describe(self) -> str:
        if self.model == "lumped":
            head = f"lumped (uniform temperature) model: estimated error {self.estimated_error:.2g}"
        else:
            head = (f"1-D radial model, scheme {self.scheme}, {self.nodes} nodes: estimated error "
                    f"{self.estimated_error:.2g} (lumped would give {self.lumped_error:.2g})")
        return (f"{head}; integrate with {self.integrator}, time step <= "
                f"{self.time_step_fourier:.3g} R^2/a (time error {self.time_step_error:.2g}). "
                f"{self.note}")


def _default_end(biot: float) -> float:
    """The Fourier number by which the lumped estimate has decayed to 1 %."""
    return math.log(100.0) / (1.5 * biot) + 1.0


def _fourier_samples(biot: float, fourier_end: float | None) -> np.ndarray:
    if fourier_end is None:  # until the lumped estimate has decayed to 1 %
        fourier_end = _default_end(biot)
    start = min(1e-2, fourier_end / 10)
    return np.unique(np.concatenate([np.geomspace(start, fourier_end, 40), [fourier_end]]))


def _model_error(biot, fourier, scheme, nodes, integrator="exponential", time_step=None):
    particles = Particles.create(1, radius=1.0, conductivity=1.0, density=1.0, heat_capacity=1.0)
    solver = ParticleHeatSolver(particles, nodes=nodes, scheme=scheme, integrator=integrator,
                                initial_temperature=2.0)
    exact_mean = sphere_cooling_mean_theta(fourier, biot)
    exact_surface = sphere_cooling_theta(1.0, fourier, biot)
    worst = 0.0
    for index, target in enumerate(fourier):
        step = (target - solver.time) if time_step is None else time_step
        solver.advance(target - solver.time, step, heat_transfer_coefficient=biot / 2.0,
                       fluid_temperature=1.0)
        if exact_mean[index] >= 0.01:
            mean = solver.mean_temperature[0] - 1.0
            surface = solver.surface_temperature[0] - 1.0
            worst = max(worst, abs(mean - exact_mean[index]) / exact_mean[index],
                        abs(surface - exact_surface[index]) / max(exact_surface[index], 1e-300))
    return worst


def recommend(biot: float, tolerance: float = 1e-3, fourier_end: float | None = None
              ) -> Recommendation:
    """The cheapest model meeting ``tolerance`` for a scene at Biot number ``biot``.

    >>> recommend(1e-3, tolerance=5e-3).model
    'lumped'
    >>> r = recommend(2.0, tolerance=1e-3)
    >>> r.model, r.nodes
    ('1-D', 8)
    """
    in_range("biot", biot, 0.0, 1e3, low_open=True)
    in_range("tolerance", tolerance, 1e-9, 1.0, high_open=True)
    if fourier_end is not None:
        positive("fourier_end", fourier_end)
    if fourier_end is not None and fourier_end > 1e3 * _default_end(biot):
        # the error only counts theta >= 1 %, reached near the default end: beyond a thousand
        # times that there is nothing left to resolve, and the step ladder cannot cover it
        raise InputError("fourier_end", f"{fourier_end:g} is far past the cooling (theta < 1 % "
                                        f"from about Fo = {_default_end(biot):.3g} at Bi = "
                                        f"{biot:g}); allowed: (0, {1e3 * _default_end(biot):.3g}]"
                                        f" (or leave it out)")
    fourier = _fourier_samples(biot, fourier_end)
    lumped_error = _model_error(biot, fourier, "lumped", 1)
    if lumped_error <= tolerance:
        choice = ("lumped", "lumped", 1, lumped_error)
    else:
        choice = None
        for nodes in NODE_LADDER:
            error = _model_error(biot, fourier, "compact4", nodes)
            if error <= tolerance:
                choice = ("1-D", "compact4", nodes, error)
                break
        if choice is None:
            raise InputError("tolerance", f"{tolerance:g} is not reached with "
                                          f"{NODE_LADDER[-1]} nodes at Bi = {biot:g}")
    model, scheme, nodes, error = choice
    # time step: largest of a ladder (in units of the faster of conduction and exchange times)
    time_scale = min(1.0, 1.0 / (1.5 * biot))
    step_error, step = math.inf, time_scale
    for fraction in (0.3, 0.1, 0.03, 0.01, 0.003, 0.001):
        step = fraction * time_scale
        if fourier[-1] / step > 20000 and math.isfinite(step_error):
            break
        step_error = _time_only_error(biot, fourier, scheme, nodes, step)
        if step_error <= tolerance / 2:
            break
    if not step_error <= tolerance / 2:
        raise InputError("fourier_end", f"over Fo = {fourier[-1]:.3g} no step of the ladder keeps "
                                        f"the time error below {tolerance / 2:g} within 20000 "
                                        f"steps (smallest tried: {step:.3g} R^2/a, time error "
                                        f"{step_error:.2g}); allowed: a shorter span or a larger "
                                        f"tolerance")
    note = ("Bi <= 0.1: intra-particle gradients are small" if biot <= 0.1 else
            "intra-particle gradients matter: resolve them")
    return Recommendation(model, scheme, nodes, error, "bdf2", step, step_error, lumped_error,
                          note)


def _time_only_error(biot, fourier, scheme, nodes, step):
    """Difference between BDF2 with ``step`` and the exact-in-time solution, same grid."""
    runs = []
    for integrator, time_step in (("exponential", None), ("bdf2", step)):
        particles = Particles.create(1, 1.0, 1.0, 1.0, 1.0)
        solver = ParticleHeatSolver(particles, nodes=nodes, scheme=scheme, integrator=integrator,
                                    initial_temperature=2.0)
        values = []
        for target in fourier:
            duration = target - solver.time
            solver.advance(duration, duration if time_step is None else time_step,
                           heat_transfer_coefficient=biot / 2.0, fluid_temperature=1.0)
            values.append(solver.mean_temperature[0] - 1.0)
        runs.append(np.array(values))
    exact = sphere_cooling_mean_theta(fourier, biot)
    keep = exact >= 0.01
    return float(np.max(np.abs(runs[1] - runs[0])[keep] / exact[keep]))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--biot", type=float, required=True,
                        help="Biot number alpha d_p / lambda_p (paper Eq. 21)")
    parser.add_argument("--tolerance", type=float, default=1e-3,
                        help="largest acceptable relative error in mean and surface temperature")
    parser.add_argument("--fourier-end", type=float, default=None,
                        help="time span as a Fourier number a t / R^2 (default: until 1 %% left)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def main(args) -> int:
    """CLI entry: ``python -m parscale recommend --biot 2 --tolerance 1e-3``. ``args`` is an
    argparse namespace from :func:`add_arguments` or a list of command-line strings."""
    if not isinstance(args, argparse.Namespace):
        parser = argparse.ArgumentParser(allow_abbrev=False, prog="parscale recommend")
        add_arguments(parser)
        args = parser.parse_args(args)
    try:
        result = recommend(args.biot, args.tolerance, args.fourier_end)
    except InputError as error:  # a refusal is a message, exit 2
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(json.dumps(dataclasses.asdict(result), indent=1) if args.json else result.describe())
    return 0
