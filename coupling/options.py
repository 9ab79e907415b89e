"""How the coupling loop runs: :class:`CouplingOptions` (one options object for every DEM side
and the thermal states), and the chunks a run of DEM steps is done in.

The integrator names come from parscale's registry (:func:`parscale.integrators.
one_step_integrators`), with one default for everything coupled (:data:`DEFAULT_INTEGRATOR`:
the beds, ``python -m coupling run`` and :class:`coupling.deck.ParticleSettings`). It is
backward Euler: L-stable, so a particle inserted into a hot fluid or reset by ``heatReset``
does not ring, as Crank-Nicolson does after a step change (stages/parscale.py, measured
there); its first-order error at a DEM step is below the spatial one. parscale run alone keeps
BDF2 (a multistep method, exact where nothing resets the particles).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from parscale.grid import SCHEMES
from parscale.integrators import one_step_integrators
from pyutils.validation import ValidationError, choice, integer, plain

#: the coupling's one integrator default (a one-step method of parscale's registry)
DEFAULT_INTEGRATOR = "backward_euler"
#: see CouplingOptions.driver
DRIVERS = ("callback", "run")
#: callback driver: DEM steps per LIGGGHTS run at most, so that an error raised inside the
#: exchange stops the run after at most this many steps (and progress can be reported)
RUN_CHUNK = 20_000


def checked_steps(steps, interval: int) -> int:
    """``steps`` after checking it is a non-negative multiple of the coupling interval
    ``interval`` (ValueError naming both otherwise): what every bed's ``advance`` takes."""
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0 \
            or steps % interval:
        raise ValueError(f"steps = {plain(steps)} must be a non-negative multiple of "
                         f"coupling_interval = {interval}")
    return int(steps)


def run_chunks(steps: int, interval: int):
    """The DEM runs ``steps`` is done in: at most RUN_CHUNK steps each, every one a multiple
    of the coupling interval."""
    chunk = max(RUN_CHUNK - RUN_CHUNK % interval, interval)
    done = 0
    while done < steps:
        block = min(steps - done, chunk)
        yield block
        done += block


@dataclasses.dataclass(frozen=True)
class CouplingOptions:
    """How the coupling runs (validated on construction; ValueError names the field).

    coupling_interval  n: DEM steps per coupling step, integer in [1, 10000]
    nodes              radial nodes of the 1-D model, integer in [3, 100] (ignored if lumped)
    scheme             parscale scheme: compact4 (default), fv, cds, lumped
    integrator         one-step parscale integrator: backward_euler (default), crank_nicolson,
                       exponential
    sort_every         LIGGGHTS atom re-sorting interval (atom_modify sort); 0 keeps the
                       default (every 1000 steps); integer in [0, 1e6]
    processor_grid     LIGGGHTS ``processors`` grid, three entries each '*' or an integer
                       >= 1, e.g. "* 1 1" (split along the flow direction x); "" = LIGGGHTS'
                       choice
    driver             who calls whom: ``callback`` (default) - one LIGGGHTS ``run`` per
                       :meth:`CoupledBed.advance`, LIGGGHTS calls the exchange every n steps
                       (``fix external pf/callback``, :mod:`liggghts.callback`); ``run`` -
                       Python drives ``run n`` per coupling step (no compiled shim needed;
                       costs a run set-up per coupling step)
    """

    coupling_interval: int = 1
    nodes: int = 10
    scheme: str = "compact4"
    integrator: str = DEFAULT_INTEGRATOR
    sort_every: int = 0
    processor_grid: str = ""
    driver: str = "callback"

    def __post_init__(self):
        for name, low, high in (("coupling_interval", 1, 10000), ("nodes", 3, 100),
                                ("sort_every", 0, 1_000_000)):
            integer(name, getattr(self, name), low, high)
        choice("scheme", self.scheme, SCHEMES)
        entries = str(self.processor_grid).split()
        if self.processor_grid and (len(entries) != 3 or not all(
                entry == "*" or (entry.isdigit() and int(entry) >= 1) for entry in entries)):
            raise ValueError(f"processor_grid = {self.processor_grid!r} must be three entries, "
                             f"each '*' or an integer >= 1 (e.g. '* 1 1')")
        choice("driver", self.driver, DRIVERS)
        # one-step integrators (parscale's registry): resetting held particles keeps their heat
        # balance exact (a multistep method such as BDF2 would carry the pre-reset state in its
        # history for one step)
        try:
            choice("integrator", self.integrator, one_step_integrators())
        except ValidationError as error:
            raise ValidationError("integrator", f"{error} (one-step methods keep the heat of "
                                                f"held particles exact)") from None

