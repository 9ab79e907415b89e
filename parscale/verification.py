"""The paper's verification case (Appendix 3, Table 6): sphere cooling against Crank's series,
one implementation for the ``./Allrun parscale`` stage and the benchmark."""
from __future__ import annotations

import time

import numpy as np

from parscale.particles import Particles
from parscale.solver import ParticleHeatSolver
from pyutils.analytical import sphere_cooling_theta
from pyutils.paper_reference import paper_values

#: paper Table 6 (Appendix 3), from pyutils/data/forgber2017.toml
TABLE6 = paper_values("table6", source=False)
ERROR_DEFINITION = ("mean over all nodes and the times t = 2, 5, 8, 10 s of |T - T_exact| / "
                    "T_exact (T in K), as ParScale's average relative error")


def table6_error(nodes, scheme="compact4", integrator="exponential", time_step=None,
                 alpha=TABLE6["alpha"], count=1, **options):
    """Error (see ERROR_DEFINITION) and wall time of one run of the Table 6 case."""
    particles = Particles.create(count, TABLE6["radius"], TABLE6["conductivity"],
                                 TABLE6["density"], TABLE6["heat_capacity"])
    solver = ParticleHeatSolver(particles, nodes=nodes, scheme=scheme, integrator=integrator,
                                initial_temperature=TABLE6["initial_temperature"], **options)
    biot = 2 * alpha * TABLE6["radius"] / TABLE6["conductivity"]
    errors = []
    elapsed = 0.0
    for end in TABLE6["times"]:
        duration = end - solver.time
        step = duration if time_step is None else time_step
        begin = time.perf_counter()
        solver.advance(duration, step, heat_transfer_coefficient=alpha,
                       fluid_temperature=TABLE6["fluid_temperature"])
        elapsed += time.perf_counter() - begin
        theta = sphere_cooling_theta(solver.node_radius, particles.fourier(end)[0], biot)
        exact = TABLE6["fluid_temperature"] + (TABLE6["initial_temperature"]
                                               - TABLE6["fluid_temperature"]) * theta
        errors.append(np.abs(solver.temperature[:, 0] - exact) / exact)
    return float(np.mean(errors)), elapsed
