"""Run one coupled sheared-bed point and reduce it to the paper's fluxes (Eqs. 9-15).

:func:`measure_point` runs a :class:`~coupling.bed.CoupledBed` for ``settle_strain`` strain
units, samples ``average_strain`` more, and reduces each sample with
:mod:`pyutils.bed_fluxes`:

* conductive flux q^cond (Eq. 10) from the contact list with the *surface* temperatures (what
  LIGGGHTS conducts between), over the contacts whose two particles are free particles of B
  (``conductive_flux``; the midpoint rule as ``conductive_flux_midpoint``),
* convective flux q^conv (Eqs. 9, 12-14) with the *volume-averaged* temperatures T_vol,avg,
  drift-corrected and particle-number weighted,
* transferred heat (Eq. 11) of region B from the surface temperatures,

all normalised with q_s = -lambda_p dT/dy (Eq. 15), through the one sampling pipeline of
:mod:`pyutils.bed_sampling` (its result schema). Time averages start at the MSER
steady-state estimate of the total flux; errors are batch means. A point checkpoints itself
and resumes (:mod:`coupling.checkpoint`). The energy ledger of the
whole run (parscale's stored heat against A, C and the fluid) is part of the result.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import resource
import time
from pathlib import Path
from typing import Callable

import numpy as np

from coupling import checkpoint
from coupling.bed import CoupledBed, CoupledSnapshot, CouplingOptions
from coupling.states import MultirateStates
from liggghts.case import ShearedBedCase
from pyutils import bed_fluxes as bf
from pyutils import bed_sampling as sampling
from pyutils import bed_structure
from pyutils.validation import integer, positive


def reduce_snapshot(case: ShearedBedCase, snap: CoupledSnapshot, contacts=None) -> dict:
    """Fluxes of one snapshot [W m-2, W], not normalised (:func:`pyutils.bed_sampling.
    snapshot_fluxes`: q_cond under both contact rules, q_conv, Q_trans) and the contact
    structure of B. ``contacts``: :func:`pyutils.bed_fluxes.find_contacts` of the snapshot
    if found already (the thermal states of one trajectory share them)."""
    box = [case.box_length, case.box_height, case.box_width]
    if contacts is None:
        contacts = bf.find_contacts(snap.positions, snap.radii, box)
    if case.contact_law == "area":  # G = 2 lambda_p A_co / sqrt(A_ref): Eq. 10 of A^2/A_ref
        contacts = dataclasses.replace(contacts, area=contacts.area ** 2 / bf.overlap_area(
            2.0 * case.particle_radius - case.contact_reference_overlap
            * case.particle_diameter, case.particle_radius, case.particle_radius))
    free = snap.types == 1  # bed particles (the rough-wall layers are held, in A and C)
    fluxes = sampling.snapshot_fluxes(case, snap.positions, snap.velocities, snap.radii,
                                      snap.masses, free, snap.surface_temperature,
                                      snap.mean_temperature, box, contacts=contacts)
    return {**fluxes, **contact_structure(contacts, snap.positions, snap.radii,
                                          case.region_b_bounds)}


def contact_structure(contacts, positions, radii, region) -> dict:
    """Mean overlap delta/d_p of the contacts with their midpoint in ``region`` and the
    coordination number Z (contacts per particle centred there). Why these: Eq. 10 conducts
    through sqrt(A_co) ~ sqrt(R delta), so q_cond ~ Z sqrt(delta/d_p); in the quasi-static
    regime delta/d_p does not change with the stiffness (the paper's Fig. 9b argument), in
    the inertial regime contact forces scale with rho d^2 (gamma d)^2 and delta/d_p with
    gamma_dot^2 (Eq. 16)."""
    x = np.asarray(positions, float)
    radii = np.asarray(radii, float)
    midpoint_y = x[contacts.first, 1] + 0.5 * contacts.separation[:, 1]
    inside = bf.region_mask(midpoint_y, region)
    first, second = contacts.first[inside], contacts.second[inside]
    distance = np.linalg.norm(contacts.separation[inside], axis=1)
    overlap = (radii[first] + radii[second] - distance) / (radii[first] + radii[second])
    particles = int(np.count_nonzero(bf.region_mask(x[:, 1], region)))
    return {"overlap": float(overlap.mean()) if overlap.size else 0.0,
            "coordination": 2.0 * overlap.size / particles if particles else 0.0}


def _children_cpu() -> float:
    """CPU seconds of this process's finished and waited-for children (e.g. LAMMPS)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _live_child_cpu(bed) -> float:
    """CPU seconds so far of the bed's running child (the LAMMPS child of the Lees-Edwards
    bed; 0 without one): counted at a checkpoint, since a point interrupted later never
    waits for that child, and RUSAGE_CHILDREN would miss its CPU."""
    pid = getattr(bed, "child_pid", None)
    if not pid:
        return 0.0
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


#: DEM steps between two checkpoints of a point (the first chunk end past each multiple):
#: ~8 min on 8 x 15 x 8 d_p on this project's 2-core machine, two points running
CHECKPOINT_STEPS = 1_000_000


def checkpoint_chunks(chunk_steps, every: int | None) -> set[int]:
    """The chunks (0-based) after which a point checkpoints: the first chunk end at or past
    each multiple of ``every`` DEM steps (0: after every chunk; None: never), never after the
    last. In DEM steps, not wall time: a checkpoint reloads the DEM (Lees-Edwards) or repeats
    its set-up (LIGGGHTS), so where they fall is part of a run's trajectory, and it must not
    depend on the machine's speed or on when a run was interrupted."""
    if every is None:
        return set()
    integer("checkpoint_steps", every, low=0)
    done, chosen = 0, set()
    for index, steps in enumerate(list(chunk_steps)[:-1]):
        before, done = done, done + int(steps)
        if every == 0 or done // every > before // every:
            chosen.add(index)
    return chosen


#: test hook: called with the number of chunks done after each chunk (and its checkpoint);
#: tests raise in it to interrupt a point as a kill would
_after_chunk: Callable[[int], None] | None = None


def measure_point(case: ShearedBedCase, directory: str | Path, *, settle_strain: float,
                  average_strain: float, samples_per_strain: float = 2.0,
                  options: CouplingOptions | None = None, fluid=None, bins: int = 13,
                  progress: Callable[[str], None] | None = None,
                  keep_last: bool = False, bed_type=CoupledBed,
                  velocity_edges=None, checkpoint_steps: int | None = CHECKPOINT_STEPS) -> dict:
    """Run and reduce one point (serial); returns a JSON-ready dict with its parameters.

    ``keep_last`` adds the last :class:`CoupledSnapshot` under ``"last_snapshot"`` (not JSON).
    ``bed_type``: the coupled bed, :class:`~coupling.bed.CoupledBed` (rough walls) or
    :class:`coupling.lees_edwards.LeesEdwardsCoupledBed`, anything built as
    ``bed_type(case, directory, options=, fluid=)`` with advance/snapshot/energy_ledger.
    ``velocity_edges`` [m]: also the mean u_x(y) in these bins and its slope over region B
    against gamma (homogeneous shear: 1). ``cpu_s`` counts this process and its children.

    The point runs in chunks of one sample interval (settling too). Checkpoint and resume
    (:mod:`coupling.checkpoint`), for a bed type with ``checkpoint_parts()`` and a ``resume``
    argument (both coupled beds; not with a two-way fluid model, whose own state is not
    stored): after the first chunk past every ``checkpoint_steps`` DEM steps (0: after every
    chunk; None: never; :func:`checkpoint_chunks`), the bed's DEM restart, parscale state,
    accumulators and the samples so far go to ``directory/checkpoint.npz``; a later call with
    the same parameters finds it and goes on from there (``resumed_from_chunk`` in the
    result); the file is removed when the point is done. Interrupted and resumed, a point
    gives the numbers of the uninterrupted run, bit for bit
    (tests/coupling/test_checkpoint.py).
    """
    return measure_ensemble([case], directory, settle_strain=settle_strain,
                            average_strain=average_strain,
                            samples_per_strain=samples_per_strain, options=options,
                            fluid=fluid, bins=bins, progress=progress, keep_last=keep_last,
                            bed_type=bed_type, velocity_edges=velocity_edges,
                            checkpoint_steps=checkpoint_steps)[0]


def sampling_plan(case: ShearedBedCase, settle_strain: float, average_strain: float,
                  samples_per_strain: float, interval: int) -> tuple[int, int, int]:
    """(settling steps, DEM steps between samples, samples) of a point coupled every
    ``interval`` DEM steps: each a multiple of the interval (settling rounded to one, the
    sample interval to the nearest, at least one interval; at least 4 samples)."""
    steps_per_strain = case.steps_per_strain
    every = max(int(round(steps_per_strain / samples_per_strain / interval)), 1) * interval
    samples = max(int(round(average_strain * steps_per_strain / every)), 4)
    settle = int(round(settle_strain * steps_per_strain / interval)) * interval
    return settle, every, samples


def compatible_interval(case: ShearedBedCase, settle_strain: float, average_strain: float,
                        samples_per_strain: float, base: int, largest: int) -> int:
    """The largest coupling interval, a multiple of ``base`` and at most ``largest`` DEM
    steps, whose :func:`sampling_plan` is the plan at ``base``: a state coupled so in an
    ensemble read every ``base`` steps (:class:`coupling.states.MultirateStates`) is sampled
    where it is sampled alone. ``base`` itself at worst."""
    plan = sampling_plan(case, settle_strain, average_strain, samples_per_strain, base)
    for value in range(max(largest, base) // base * base, base, -base):
        if sampling_plan(case, settle_strain, average_strain, samples_per_strain,
                         value) == plan:
            return value
    return base


def measure_ensemble(cases, directory: str | Path, *, settle_strain: float,
                     average_strain: float, samples_per_strain: float = 2.0,
                     options: CouplingOptions | None = None, fluid=None, bins: int = 13,
                     progress: Callable[[str], None] | None = None,
                     keep_last: bool = False, bed_type=CoupledBed, velocity_edges=None,
                     checkpoint_steps: int | None = CHECKPOINT_STEPS,
                     bed_arguments: dict | None = None,
                     state_intervals=None) -> list[dict]:
    """:func:`measure_point` for K thermal states on one trajectory: ``cases`` (one
    mechanics, :meth:`liggghts.case.ShearedBedCase.mechanics`) and ``fluid`` (None, or one
    model per state) in one bed of a ``bed_type`` with ``snapshots()``
    (:class:`coupling.lees_edwards.LeesEdwardsCoupledBed`); returns one result per state, each
    what :func:`measure_point` returns for it alone. The mechanics (contacts of the samples,
    structure, D*) is computed once and shared; each state's ``cpu_s`` is its share (1/K) of
    the ensemble's, ``ensemble`` says how many states shared it. ``bed_arguments``: more
    keyword arguments of ``bed_type`` that do not change the numbers (not in the
    checkpoint's fingerprint). ``state_intervals``: each state's coupling interval [DEM
    steps] (:class:`coupling.states.MultirateStates`; multiples of ``options``'
    coupling_interval, which then is how often the bed is read), each giving this
    sampling plan (:func:`sampling_plan`), so that each state's result is the one it gives
    alone at its own interval; each result's ``options`` names its state's."""
    cases = list(cases)
    if not cases:
        raise ValueError("cases must hold at least one case")
    if len(cases) > 1 and not hasattr(bed_type, "snapshots"):
        raise ValueError(f"bed_type {bed_type.__name__} carries one thermal state; "
                         f"{len(cases)} were given")
    case = cases[0]
    states = len(cases)
    fluids = list(fluid) if isinstance(fluid, (list, tuple)) else [fluid] * states
    positive("settle_strain", settle_strain, allow_zero=True, unit="strain units")
    positive("average_strain", average_strain, unit="strain units")
    positive("samples_per_strain", samples_per_strain)
    options = options or CouplingOptions()
    n = options.coupling_interval
    settle, every, samples = sampling_plan(case, settle_strain, average_strain,
                                           samples_per_strain, n)
    intervals = [n] * states if state_intervals is None else \
        MultirateStates.check(state_intervals, states, n)  # one per state, multiples of n
    for value in intervals if state_intervals is not None else ():
        own = sampling_plan(case, settle_strain, average_strain, samples_per_strain, value)
        if own != (settle, every, samples):
            raise ValueError(
                f"state_intervals: {value!r} DEM steps gives another sampling plan than the "
                f"bed's (settle, sample interval, samples: {own} against "
                f"{(settle, every, samples)}); allowed: the divisors of {every} and "
                f"{settle or every} that are multiples of {n} "
                f"(coupling.measure.compatible_interval)")
    # the chunks: settling in pieces of one sample interval, then one chunk per sample
    plan = [(every, False)] * (settle // every) + ([(settle % every, False)] if settle % every
                                                   else []) + [(every, True)] * samples
    started, cpu_started, children_started = (time.perf_counter(), time.process_time(),
                                              _children_cpu())
    edges = [np.linspace(*item.region_b_bounds, bins + 1) for item in cases]
    records = [sampling.Samples() for _ in cases]
    ledgers = [{"from_top": [], "from_bottom": [], "from_fluid": []} for _ in cases]
    # a two-way fluid model (one that is told what it received: ``exchanged``) has a state of
    # its own that a checkpoint does not hold: such points run without checkpoints
    can_checkpoint = checkpoint_steps is not None and hasattr(bed_type, "checkpoint_parts") \
        and all(getattr(model, "exchanged", None) is None for model in fluids)
    saves = checkpoint_chunks([steps for steps, _ in plan], checkpoint_steps)  # validates it
    saves = saves if can_checkpoint else set()
    path = Path(directory) / "checkpoint.npz"
    # the y period of the box for unwrapping displacements (D*): Lees-Edwards is periodic in y
    period = case.bed_height if getattr(bed_type, "periodic_in_y", False) else None
    identity = {"case": case.to_dict(), "options": dataclasses.asdict(options),
                "plan": [settle, every, samples], "bins": bins,
                "fluid": repr(fluid), "bed": bed_type.__name__,
                "velocity_edges": None if velocity_edges is None
                else np.asarray(velocity_edges, float).tolist()}
    if hasattr(bed_type, "snapshots"):  # the loop's beds (coupling.loop): contact-list heat
        identity.update(cases=[item.to_dict() for item in cases], loop=1,
                        fluid=[repr(model) for model in fluids])
        if state_intervals is not None:
            identity["state_intervals"] = intervals
    if state_intervals is not None and not hasattr(bed_type, "snapshots"):
        raise ValueError(f"state_intervals: bed_type {bed_type.__name__} carries one thermal "
                         f"state at one interval")
    fingerprint = json.dumps(identity, sort_keys=True)
    resume = checkpoint.load(path, fingerprint) if can_checkpoint else None
    done, spent = 0, {"wall": 0.0, "parent": 0.0, "children": 0.0}
    extra = dict(bed_arguments or {})
    if state_intervals is not None:
        extra["state_intervals"] = intervals
    if resume is not None:
        state = resume["sampling"]
        if "records" in state:
            records = [sampling.Samples.from_state(item) for item in state["records"]]
            ledgers = state["ledgers"]
        else:  # a one-state checkpoint
            records = [sampling.Samples.from_state(state["samples"])]
            ledgers = [state["ledger_series"]]
        done, spent = state["done"], state["spent"]
        extra["resume"] = resume
        if progress:
            progress(f"  resuming from {path} after chunk {done}/{len(plan)}")
    bed_case = cases if states > 1 or hasattr(bed_type, "snapshots") else case
    bed_fluid = fluids if states > 1 else fluid
    with bed_type(bed_case, directory, options=options, fluid=bed_fluid, **extra) as bed:
        last = None
        for index in range(done, len(plan)):
            steps, sample = plan[index]
            bed.advance(steps)
            if sample:
                snaps = _snapshots(bed)
                _record(cases, snaps, records, ledgers, edges, velocity_edges, period)
                last = snaps
                taken = len(records[0])
                if progress and (taken - 1) % max(samples // 4, 1) == 0:
                    progress(f"  sample {taken}/{samples}")
            if index in saves:
                now = {"wall": spent["wall"] + time.perf_counter() - started,
                       "parent": spent["parent"] + time.process_time() - cpu_started,
                       "children": spent["children"] + _children_cpu() - children_started
                       + _live_child_cpu(bed)}
                checkpoint.save(path, fingerprint=fingerprint, **bed.checkpoint_parts(),
                                sampling={"records": [item.state() for item in records],
                                          "ledgers": ledgers, "done": index + 1,
                                          "spent": now})
                if progress:
                    progress(f"  checkpoint after {sum(steps for steps, _ in plan[:index + 1])}"
                             f" of {sum(steps for steps, _ in plan)} DEM steps "
                             f"({now['wall']:.0f} s of wall time so far)")
            if _after_chunk is not None:
                _after_chunk(index + 1)
        if last is None:
            last = _snapshots(bed)
        final_ledgers = [bed.energy_ledger(k) if states > 1 else bed.energy_ledger()
                         for k in range(states)]
        timings = dict(bed.timings)
        steps, couplings = bed.step_count, bed.coupling_count
    path.unlink(missing_ok=True)
    wall = spent["wall"] + time.perf_counter() - started
    cpu = {"parent": spent["parent"] + time.process_time() - cpu_started,
           "children": spent["children"] + _children_cpu() - children_started}
    results = []
    for k, item in enumerate(cases):
        result = _reduce(item, records[k], ledgers[k], edges[k], velocity_edges)
        result = {
            "case": item.to_dict(), "derived": item.summary(),
            "options": {"coupling_interval": intervals[k],
                        "nodes": options.nodes, "scheme": options.scheme,
                        "integrator": options.integrator},
            "fluid": repr(fluids[k]) if fluids[k] is not None else "constant (case)",
            "settle_strain": settle_strain, "average_strain": average_strain,
            "steps": steps, "particles": int(len(last[k].ids)), "wall_time_s": wall / states,
            "cpu_s": {key: value / states for key, value in cpu.items()},
            "timings_s": timings, "resumed_from_chunk": done if resume is not None else None,
            **result, "energy_ledger": final_ledgers[k]}
        if states > 1:
            result["ensemble"] = {"states": states, "state": k, "wall_time_s": wall,
                                  "cpu_s": dict(cpu)}
        if "ipc" in timings:
            result["ipc_per_coupling_step_s"] = timings["ipc"] / max(couplings, 1)
        if keep_last:
            result["last_snapshot"] = last[k]
        results.append(result)
    return results


def _snapshots(bed) -> list:
    """One snapshot per thermal state (a bed of one state: its snapshot)."""
    return bed.snapshots() if hasattr(bed, "snapshots") else [bed.snapshot()]


def _reduce(case, record, ledger_series, edges, velocity_edges) -> dict:
    """One state's samples reduced: steady averages (MSER start, batch means), contact
    structure, steady powers of the ledger and the bed's structure over the window."""
    averaged = sampling.steady_average(case, record, temperature_edges=edges,
                                       velocity_edges=velocity_edges, batches=8)
    start = averaged["steady_start_sample"]
    times = np.asarray(record.times)
    duration = times[-1] - times[start] if len(times) > start + 1 else math.nan
    powers = {key: (values[-1] - values[start]) / duration
              for key, values in ledger_series.items()}
    result = {
        **averaged,
        # mean delta/d_p and coordination of the contacts with their midpoint in B
        "overlap": sampling.average(record.array("overlap"), start, 8),
        "coordination": sampling.average(record.array("coordination"), start, 8),
        "powers_steady": powers,
    }
    # structure of the bed spheres in B over the window (pyutils.bed_structure); an ordered
    # (crystallised) bed is not the paper's amorphous bed: never a paper point
    structure_samples = [bed_structure.StructureSample.from_state(state)
                         for state in record.structure]
    result["structure"] = bed_structure.window_structure(structure_samples[start:],
                                                         case.shear_rate)
    result["structure"]["q6_series"] = [sample.q6 for sample in structure_samples]
    result["ordered"] = result["structure"]["ordered"]
    return result


def _record(cases, snaps, records, ledgers, edges, velocity_edges, period=None) -> None:
    """One sample of every thermal state into its record: the fluxes of B, the contact
    structure, the ledger, the binned profiles (mean and surface temperature over B; u_x over
    ``velocity_edges``) and the heights of the bed spheres (their y displacements give D*;
    ``period``: the box's in y). The contacts and the structure are the trajectory's: found
    once for all states."""
    first, case = snaps[0], cases[0]
    box = [case.box_length, case.box_height, case.box_width]
    contacts = bf.find_contacts(first.positions, first.radii, box)
    inner = first.types == 1
    y = first.positions[inner, 1]
    structures = {}  # by region B (states may hold thicker A and C)
    for item in cases:
        if item.region_b_bounds not in structures:
            structures[item.region_b_bounds] = bed_structure.snapshot_structure(
                first.positions[inner], first.radii[inner], box, item.region_b_bounds,
                velocities=first.velocities[inner]).state()
    velocity = (bf.mean_profile(y, first.velocities[inner, 0], velocity_edges)[1]
                if velocity_edges is not None else None)
    for item, snap, record, ledger, edge in zip(cases, snaps, records, ledgers, edges):
        fluxes = reduce_snapshot(item, snap, contacts)
        profiles = {"temperature": bf.mean_profile(y, snap.mean_temperature[inner], edge)[1],
                    "surface_temperature": bf.mean_profile(y, snap.surface_temperature[inner],
                                                           edge)[1]}
        if velocity is not None:
            profiles["velocity"] = velocity
        record.add(snap.time, fluxes, profiles, structure=structures[item.region_b_bounds])
        record.track(snap.ids[inner], snap.positions[inner, 1], period)
        for key in ledger:
            ledger[key].append(snap.ledger[key])
