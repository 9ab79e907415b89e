"""One trajectory, many thermal states: the coupling loop (coupling.loop) on the mocked DEM side
(no solver) and on the real LAMMPS Lees-Edwards bed, the thermal states (coupling.states) and
the ensemble's measurement and checkpoint (coupling.measure)."""
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from coupling import measure
from coupling.bed import CoupledBed, CouplingOptions
from coupling.dem.mock import MockSide
from coupling.dem.side import DemSide
from coupling.lees_edwards import (LeesEdwardsCoupledBed, measure_lees_edwards,
                                   measure_lees_edwards_ensemble)
from coupling.loop import CouplingLoop
from coupling.sweep import groups_of, load_grid, run_point, run_sweep
from coupling_helpers import needs_liggghts
from liggghts.case import THERMAL_FIELDS, ShearedBedCase
from liggghts.deck import initial_packing
from liggghts.lammps_bed import deck, lammps_available

ROOT = Path(__file__).resolve().parents[2]
needs_lammps = pytest.mark.skipif(not lammps_available(),
                                  reason="no LAMMPS interpreter (set LAMMPS_PYTHON)")

#: 4 x 15 x 4 d_p, 293 spheres, 400 DEM steps per strain unit
SMALL = dict(length_ratio=4, width_ratio=4, shear_rate_dimensionless=1e-1)
#: three states that differ in everything the heat sees
STATES = [dict(peclet=0.01, biot=1e-4), dict(peclet=100.0, biot=25.0, initial_profile="fin"),
          dict(peclet=1.0, biot=2.0, temperature_top=500.0, thermal_layer_ratio=2.0,
               thermal_conductivity=2.0)]


def _column(**fields):
    """A mocked column of 17 spheres across the whole bed height (1 in C, 13 in B, 3 in A)."""
    case = ShearedBedCase(**SMALL, **fields)
    return case, MockSide(17, case.particle_radius, case.bottom_wall_centre
                          + case.particle_radius, 0.01 * case.particle_diameter)


# ---------------------------------------------------------------------- the loop, no solver
def test_the_mocked_side_is_a_dem_side():
    assert isinstance(_column()[1], DemSide)


def test_a_column_of_contacts_conducts_the_chain_rule_at_steady_state():
    """Bi = 0: at steady state every contact of the column carries the same heat, the series
    conductance of its 14 contacts between T_top and T_bot (Eq. 10 with LAMMPS' contact
    radius sqrt(R_eff delta)); stored heat = heat from A + heat from C, to round-off."""
    case, side = _column(peclet=1.0, biot=0.0)
    # the chain's slowest mode relaxes in ~170 s: 2,500 s (1e6 DEM steps) is 15 of them
    with CouplingLoop(case, side, options=CouplingOptions(coupling_interval=100)) as loop:
        loop.advance(1_000_000)
        snap, ledger = loop.snapshot(), loop.energy_ledger()
    region = loop.region_rows
    assert list(region) == [-1] + [0] * 13 + [1] * 3
    radius, overlap = case.particle_radius, 0.01 * case.particle_diameter
    conductance = 2.0 * math.sqrt(2.0 * math.pi) * case.thermal_conductivity * math.sqrt(
        0.5 * radius * overlap)
    # C (row 0) and A (rows 14-16) are held; 14 contacts from row 0 to row 14 in series
    expected = conductance / 14 * (case.temperature_top - case.temperature_bottom)
    steps = np.diff(snap.surface_temperature[0:15])
    assert np.allclose(conductance * steps, expected, rtol=1e-5)
    assert abs(ledger["relative_residual"]) < 1e-12
    assert abs(ledger["contact_sum"]) < 1e-9 * abs(ledger["from_top"])
    assert ledger["from_top"] > 0 > ledger["from_bottom"]
    assert abs(ledger["from_fluid"]) < 1e-12 * ledger["from_top"]  # Bi = 0


def test_the_area_law_scales_the_conductance_by_the_square_root_of_the_overlap_ratio():
    """A state with a conductance proportional to A_co (issue 21), equal to Eq. 10 at 4 times
    the column's overlap, conducts half of Eq. 10's heat through the chain (G ~ sqrt(delta)
    under Eq. 10, ~ delta under the area law): two laws, one trajectory."""
    case, side = _column(peclet=1.0, biot=0.0)
    area = case.replace(contact_law="area", contact_reference_overlap=0.04)
    assert "contact_law" not in case.to_dict() and area.to_dict()["contact_law"] == "area"
    with CouplingLoop([case, area], side,
                      options=CouplingOptions(coupling_interval=100)) as loop:
        loop.advance(1_000_000)
        first, second = loop.snapshots()
    steps = [np.diff(snap.surface_temperature[0:15]) for snap in (first, second)]
    # the same temperature steps, the area law's contacts half as conductive: half the heat
    assert np.allclose(steps[0], steps[1], rtol=1e-3)
    assert loop.energy_ledger(1)["from_top"] == pytest.approx(
        0.5 * loop.energy_ledger(0)["from_top"], rel=0.02)


def test_a_state_in_an_ensemble_is_the_state_alone_on_the_mocked_side():
    """Three states in one loop give each state's numbers run alone (to round-off: one
    batch of per-row materials against a batch of one material); a two-way fluid model of
    one state is told what its state gave it."""
    class TwoWay:
        fields = ("surface_temperature",)

        def __init__(self):
            self.received = 0.0

        def heat_transfer(self, particles):
            return 5.0, 320.0

        def exchanged(self, particles, heat, interval):
            assert heat.shape == particles.surface_temperature.shape == (17,)
            self.received += float(heat.sum())

    cases = [_column(**fields)[0] for fields in STATES]
    alone = []
    for index, case in enumerate(cases):
        fluid = TwoWay() if index == 1 else None
        with CouplingLoop(case, _column()[1], fluid=fluid) as loop:
            loop.advance(2000)
            alone.append((loop.snapshot(), loop.energy_ledger(),
                          fluid.received if fluid else None))
    fluids = [None, TwoWay(), None]
    with CouplingLoop(cases, _column()[1], fluid=fluids) as loop:
        loop.advance(2000)
        together = [(snap, loop.energy_ledger(k)) for k, snap in enumerate(loop.snapshots())]
    for (snap, ledger, received), (joint, joint_ledger) in zip(alone, together):
        assert np.allclose(snap.surface_temperature, joint.surface_temperature, rtol=1e-11,
                           atol=0)
        assert np.allclose(snap.profiles, joint.profiles, rtol=1e-11, atol=0)
        for key in ("stored_change", "from_top", "from_bottom", "from_fluid"):
            assert joint_ledger[key] == pytest.approx(ledger[key], rel=1e-12, abs=1e-9)
    assert fluids[1].received == pytest.approx(alone[1][2], rel=1e-12) != 0.0
    assert fluids[1].received == pytest.approx(-alone[1][1]["from_fluid"], rel=1e-12)


def test_states_at_their_own_intervals_are_the_states_alone_at_those_intervals():
    """Three states read every 2 DEM steps, stepping every 2, 6 and 8 (one batch per
    interval: coupling.states.MultirateStates), give each state's numbers run alone at its
    own interval, also across a checkpoint and resume; the intervals are checked first."""
    cases = [_column(**fields)[0] for fields in STATES]
    intervals = [2, 6, 8]
    alone = []
    for case, interval in zip(cases, intervals):
        with CouplingLoop(case, _column()[1],
                          options=CouplingOptions(coupling_interval=interval)) as loop:
            loop.advance(2400)
            alone.append((loop.snapshot(), loop.energy_ledger()))
    options = CouplingOptions(coupling_interval=2)
    with CouplingLoop(cases, _column()[1], options=options, state_intervals=intervals) as loop:
        loop.advance(1200)
        parts = loop.checkpoint_parts()
        loop.advance(1200)
        together = [(snap, loop.energy_ledger(k)) for k, snap in enumerate(loop.snapshots())]
        with pytest.raises(AttributeError, match="own intervals"):
            loop.solver
    with CouplingLoop(cases, _column()[1], options=options, state_intervals=intervals,
                      resume=parts) as loop:
        loop.advance(1200)
        resumed = [(snap, loop.energy_ledger(k)) for k, snap in enumerate(loop.snapshots())]
    for (snap, ledger), (joint, joint_ledger), (again, again_ledger) in zip(alone, together,
                                                                          resumed):
        assert np.allclose(snap.profiles, joint.profiles, rtol=1e-11, atol=0)
        assert np.array_equal(joint.profiles, again.profiles)
        for key in ("stored_change", "from_top", "from_bottom", "from_fluid"):
            assert joint_ledger[key] == pytest.approx(ledger[key], rel=1e-12, abs=1e-9)
            assert again_ledger[key] == joint_ledger[key]
        assert abs(joint_ledger["relative_residual"]) < 1e-10
    # the intervals act: a state stepped every 8 steps is not the state stepped every 2
    with CouplingLoop(cases[2], _column()[1], options=options) as loop:
        loop.advance(2400)
        assert not np.allclose(loop.snapshot().profiles, together[2][0].profiles, rtol=1e-9)
    for bad, message in (([2, 6], "2 intervals for 3"), ([2, 5, 8], "not a whole multiple"),
                         ([2, 6, 8.0], "not a whole multiple"), ([0, 2, 2], "multiple")):
        with pytest.raises(ValueError, match=message):
            CouplingLoop(cases, _column()[1], options=options, state_intervals=bad)


def test_states_of_different_mechanics_or_bad_input_are_refused(tmp_path):
    case = ShearedBedCase(**SMALL)
    with pytest.raises(ValueError, match="share their mechanics; volume_fraction differ"):
        LeesEdwardsCoupledBed([case, case.replace(volume_fraction=0.6)], tmp_path)
    with pytest.raises(ValueError, match="2 models for 3 thermal states"):
        LeesEdwardsCoupledBed([case] * 3, tmp_path, fluid=[None, None])
    with pytest.raises(ValueError, match="non-empty list"):
        LeesEdwardsCoupledBed([], tmp_path)
    with pytest.raises(ValueError, match="contact_law: 'area' needs the coupling loop"):
        CoupledBed(case.replace(peclet=1.0, contact_law="area"), tmp_path)
    # the area law conducts more than Eq. 10 beyond its reference overlap: at Pe = 0.01 and
    # gamma_dot = 0.1 (overlaps ~5 %) it is refused unless the reference is that large
    with pytest.raises(ValueError, match=r"the area law, equal to Eq. 10 at "
                                         r"contact_reference_overlap = 0.01\) would be unstable"):
        case.replace(peclet=0.01, contact_law="area")
    assert case.replace(peclet=0.01, contact_law="area", contact_reference_overlap=0.05)
    assert list(tmp_path.iterdir()) == []


def test_the_thermal_fields_do_not_touch_the_mechanics():
    """What THERMAL_FIELDS names changes neither the start packing nor the DEM's mechanical
    parameters (every LAMMPS deck line but the heat's)."""
    case = ShearedBedCase(**SMALL)
    changed = case.replace(peclet=100.0, biot=25.0, thermal_conductivity=3.0,
                           temperature_top=600.0, temperature_bottom=250.0,
                           initial_profile="fin", initial_morphology=2.0,
                           thermal_layer_ratio=2.0)
    assert set(THERMAL_FIELDS) <= {field.name for field in dataclasses.fields(case)}
    assert changed.mechanics() == case.mechanics() and changed != case
    first, second = (initial_packing(item, boundary="periodic") for item in (case, changed))
    assert np.array_equal(first.positions, second.positions)
    assert np.array_equal(first.velocities, second.velocities)

    def mechanical(text):
        return [line.split(" heat ")[0] for line in text.splitlines()]

    assert mechanical(deck(case)) == mechanical(deck(changed))


# ---------------------------------------------------------------------- the real LAMMPS bed
@needs_lammps
def test_a_state_in_an_ensemble_equals_the_state_alone_on_the_real_bed(tmp_path):
    """Measured as one ensemble of three states or each alone, every state's q_cond, q_conv
    and energy ledger agree within 1e-9 relative (round-off); the mechanics is
    shared (the same structure, the CPU split three ways)."""
    cases = [ShearedBedCase(**SMALL, **fields) for fields in STATES]
    plan = dict(settle_strain=0.5, average_strain=2.0, samples_per_strain=4.0)
    together = measure_lees_edwards_ensemble(cases, tmp_path / "ensemble", **plan)
    assert len(together) == 3
    for index, case in enumerate(cases):
        alone = measure_lees_edwards(case, tmp_path / f"alone{index}", **plan)
        joint = together[index]
        for key in ("conductive", "convective", "transferred"):
            a, b = np.array(alone["series"][key]), np.array(joint["series"][key])
            assert a.size == b.size == 8
            assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(a)), key
        for key in ("conductive_flux", "convective_flux", "total_flux"):
            assert joint[key]["mean"] == pytest.approx(alone[key]["mean"], rel=1e-9)
        for key in ("from_top", "from_bottom", "from_fluid", "stored_change"):
            assert joint["energy_ledger"][key] == pytest.approx(alone["energy_ledger"][key],
                                                                rel=1e-9)
        assert abs(joint["energy_ledger"]["relative_residual"]) < 1e-10
        assert joint["structure"]["q6_series"] == alone["structure"]["q6_series"]
        assert joint["ensemble"] == {**joint["ensemble"], "states": 3, "state": index}
        assert joint["case"] == case.to_dict()
    assert together[0]["cpu_s"]["parent"] == pytest.approx(
        together[0]["ensemble"]["cpu_s"]["parent"] / 3)
    # the states are not the same numbers: Pe and Bi act
    fluxes = [result["conductive_flux"]["mean"] for result in together]
    assert len({round(value, 6) for value in fluxes}) == 3


@needs_lammps
def test_states_at_their_own_intervals_equal_the_states_alone_on_the_real_bed(tmp_path):
    """Three states on one trajectory read every DEM step, stepping every 1, 4 and 10 steps:
    the states at 4 and 10 give q_cond, q_conv and the ledger of the state measured alone
    at that interval within 1e-9 relative, and each result names its own interval; an
    interval whose sampling plan is not the bed's (7 steps: a sample every 98 steps, not
    100) is refused before anything runs."""
    cases = [ShearedBedCase(**SMALL, **fields) for fields in STATES]
    plan = dict(settle_strain=0.5, average_strain=2.0, samples_per_strain=4.0)
    assert measure.compatible_interval(cases[0], 0.5, 2.0, 4.0, 1, 12) == 10
    with pytest.raises(ValueError, match="state_intervals: 7 DEM steps gives another"):
        measure_lees_edwards_ensemble(cases, tmp_path / "bad", **plan,
                                      state_intervals=[1, 4, 7])
    assert not (tmp_path / "bad").exists()
    together = measure_lees_edwards_ensemble(cases, tmp_path / "ensemble", **plan,
                                             state_intervals=[1, 4, 10])
    assert [result["options"]["coupling_interval"] for result in together] == [1, 4, 10]
    for index, interval in ((1, 4), (2, 10)):
        alone = measure_lees_edwards(cases[index], tmp_path / f"alone{index}", **plan,
                                     options=CouplingOptions(coupling_interval=interval))
        joint = together[index]
        for key in ("conductive", "convective", "transferred"):
            a, b = np.array(alone["series"][key]), np.array(joint["series"][key])
            assert a.size == b.size == 8
            assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(a)), key
        for key in ("from_top", "from_bottom", "from_fluid", "stored_change"):
            assert joint["energy_ledger"][key] == pytest.approx(alone["energy_ledger"][key],
                                                                rel=1e-9)
        assert joint["structure"]["q6_series"] == alone["structure"]["q6_series"]


@needs_lammps
def test_lammps_conducting_one_state_gives_the_contact_list_s_numbers(tmp_path):
    """One state coupled every DEM step: LAMMPS' own heat radius conduction between the
    surface temperatures the loop writes back (``lammps_conducts=True``) gives the contact list's
    profiles within 1e-12 and its ledger within 1e-12, across a checkpoint (LAMMPS reloaded),
    on the same trajectory, with no contact list kept; it is refused where the list is
    needed (K states, an interval). (LAMMPS in this process conducting: the test below.)"""
    case = ShearedBedCase(**SMALL, peclet=1.0, biot=2.0, initial_profile="fin")
    runs = []
    for conducts in (None, True):  # the default, the list, first
        with LeesEdwardsCoupledBed(case, tmp_path / str(conducts),
                                   lammps_conducts=conducts) as bed:
            assert bed.side.conducts is bool(conducts)
            bed.advance(300)
            bed.checkpoint_parts()
            bed.advance(300)
            runs.append((bed.snapshot(), bed.energy_ledger(), bed.timings["contacts"]))
    (listed, ledger, _), (conducted, conducted_ledger, contacts) = runs
    assert np.array_equal(listed.positions, conducted.positions)
    assert np.allclose(conducted.profiles, listed.profiles, rtol=1e-12, atol=0)
    assert not np.allclose(conducted.profiles, conducted.profiles[:, :1], rtol=1e-6)
    for key in ("stored_change", "from_top", "from_bottom", "from_fluid"):
        assert conducted_ledger[key] == pytest.approx(ledger[key], rel=1e-12, abs=1e-12)
    # the contact heat only moves heat: its sum is round-off on both paths
    scale = abs(ledger["stored_change"])
    assert abs(conducted_ledger["contact_sum"]) < 1e-12 * scale > abs(ledger["contact_sum"])
    assert abs(conducted_ledger["relative_residual"]) < 1e-10 and contacts == 0.0
    for cases, options in (([case, case.replace(biot=1.0)], None),
                           ([case], CouplingOptions(coupling_interval=4))):
        with pytest.raises(ValueError, match="lammps_conducts: LAMMPS conducts for one"):
            LeesEdwardsCoupledBed(cases, tmp_path / "refused", options=options,
                                  lammps_conducts=True)


@needs_lammps
def test_the_trajectory_does_not_depend_on_the_heat_or_the_coupling_interval(tmp_path):
    """The heat never acts on the mechanics: other thermal states and another coupling
    interval leave every particle where it was, bit for bit."""
    base = ShearedBedCase(**SMALL)
    positions = []
    for index, (cases, interval) in enumerate((([base], 1), ([base.replace(peclet=100.0)], 5),
                                               ([base, base.replace(biot=25.0)], 20))):
        with LeesEdwardsCoupledBed(cases, tmp_path / str(index),
                                   options=CouplingOptions(coupling_interval=interval)) as bed:
            bed.advance(400)
            positions.append(bed.snapshot().positions)
    assert np.array_equal(positions[0], positions[1])
    assert np.array_equal(positions[0], positions[2])


class _Interrupted(Exception):
    pass


def _killed_and_resumed(cases, folder, monkeypatch, **plan):
    """(straight run, the checkpoint's arrays after a kill after chunk 5, the resumed run)."""
    monkeypatch.setattr(measure, "_after_chunk", None)
    straight = measure_lees_edwards_ensemble(cases, folder / "straight", **plan)

    def stop(chunks):
        if chunks == 5:
            raise _Interrupted

    monkeypatch.setattr(measure, "_after_chunk", stop)
    with pytest.raises(_Interrupted):
        measure_lees_edwards_ensemble(cases, folder / "resumed", **plan)
    with np.load(folder / "resumed" / "checkpoint.npz") as parts:
        stored = {key: parts[key] for key in parts.files}
    monkeypatch.setattr(measure, "_after_chunk", None)
    resumed = measure_lees_edwards_ensemble(cases, folder / "resumed", **plan)
    for first, second in zip(straight, resumed):
        assert second["resumed_from_chunk"] == 5
        for key in ("conductive", "convective", "transferred"):
            assert first["series"][key] == second["series"][key]
        assert first["energy_ledger"] == second["energy_ledger"]
    return stored


@needs_lammps
def test_an_ensemble_killed_mid_way_resumes_bit_for_bit(tmp_path, monkeypatch):
    cases = [ShearedBedCase(**SMALL, **fields) for fields in STATES[:2]]
    plan = dict(settle_strain=0.5, average_strain=2.0, samples_per_strain=4.0,
                checkpoint_steps=0)
    parts = _killed_and_resumed(cases, tmp_path / "one", monkeypatch, **plan)
    assert parts["solver.state"].shape[1] == 2 * 293  # both states in one batch
    assert len(json.loads(str(parts["sampling"]))["records"]) == 2
    # the same with the states at their own intervals (one batch each in the checkpoint)
    parts = _killed_and_resumed(cases, tmp_path / "own", monkeypatch, **plan,
                                state_intervals=[1, 4])
    assert parts["solver.g0.state"].shape[1] == parts["solver.g1.state"].shape[1] == 293


SWEEP = """
[sweep]
name = "paired"
settle_strain = 0.25
average_strain = 1.0
samples_per_strain = 4.0
engine = "lees_edwards"

[sweep.base]
length_ratio = 4
width_ratio = 4
shear_rate_dimensionless = 0.1

[sweep.grid]
peclet = [0.01, 100.0]
biot = [1e-4, 25.0]

[[sweep.points]]
peclet = 1.0
biot = 2.0
volume_fraction = 0.6
"""


@needs_lammps
def test_the_sweep_runs_points_of_one_mechanics_on_one_trajectory(tmp_path):
    """Four (Pe, Bi) points of one mechanics run as one ensemble, the fifth (another phi)
    alone; each is stored as a point of its own, equal to the point run alone, and a rerun
    redoes nothing."""
    path = tmp_path / "grid.toml"
    path.write_text(SWEEP)
    _, points = load_grid(path)
    assert [len(group) for group in groups_of(points)] == [4, 1]
    messages = []
    results = run_sweep(points, tmp_path / "out", progress=messages.append)
    assert "5 to run on 2 trajectories" in messages[0]
    assert len(results) == 5 and len(list((tmp_path / "out" / "points").glob("*.json"))) == 5
    assert [results[point.key].get("ensemble", {}).get("states") for point in points] \
        == [4, 4, 4, 4, None]
    alone = run_point(points[3], tmp_path / "alone")
    for key in ("conductive_flux", "convective_flux"):
        assert results[points[3].key][key]["mean"] == pytest.approx(alone[key]["mean"],
                                                                    rel=1e-9)
    assert isinstance(results[points[0].key]["cpu_s"], float)
    messages.clear()
    run_sweep(points, tmp_path / "out", progress=messages.append)
    assert "5 already done, 0 to run" in messages[0]


SCENE = """
[sweep]
name = "scene"
settle_strain = 0.0
average_strain = 0.25
samples_per_strain = 10.0
engine = "lees_edwards"

[sweep.options]
coupling_interval = "scene"

[sweep.base]
length_ratio = 4
width_ratio = 4
shear_rate_dimensionless = 0.01
biot = 1e-4

[sweep.grid]
peclet = [0.01, 1.0]
"""


@needs_lammps
def test_a_scene_sweep_runs_each_point_at_its_own_interval_on_one_trajectory(tmp_path, capfd):
    """coupling_interval = "scene" at gamma_dot 1e-2: Pe 0.01 couples every DEM step, Pe 1
    every 4; both ride one trajectory (read every step), and the point at 4 is the point
    run alone at 4 (its key's interval) within 1e-9."""
    path = tmp_path / "grid.toml"
    path.write_text(SCENE)
    _, points = load_grid(path)
    assert [point.options.coupling_interval for point in points] == [1, 4]
    messages = []
    results = run_sweep(points, tmp_path / "out", progress=messages.append)
    assert "2 to run on 1 trajectories" in messages[0]
    assert [results[point.key]["options"]["coupling_interval"] for point in points] == [1, 4]
    assert [results[point.key]["ensemble"]["states"] for point in points] == [2, 2]
    assert "read every 1 DEM steps, its points coupled every 1, 4" in capfd.readouterr().err
    alone = run_point(points[1], tmp_path / "alone")
    for key in ("conductive_flux", "convective_flux", "total_flux"):
        assert results[points[1].key][key]["mean"] == pytest.approx(alone[key]["mean"],
                                                                    rel=1e-9)


HERE = """
import json, sys
from coupling.lees_edwards import measure_lees_edwards_ensemble
from liggghts.case import ShearedBedCase
from liggghts.engine import Liggghts
cases = [ShearedBedCase(**{small!r}, **fields) for fields in {states!r}]
plan = dict(settle_strain=0.5, average_strain=2.0, samples_per_strain=4.0, checkpoint_steps=0)
results, alone = {{}}, {{}}
for same in (False, True):  # the child first: this process is LIGGGHTS-free until the end
    results[same] = measure_lees_edwards_ensemble(cases, sys.argv[1] + str(same),
                                                  same_process=same, **plan)
    alone[same] = measure_lees_edwards_ensemble(cases[:1], sys.argv[1] + "alone" + str(same),
                                                same_process=same, **plan)
    alone[same] += measure_lees_edwards_ensemble(cases[:1], sys.argv[1] + "lammps" + str(same),
                                                 same_process=same, lammps_conducts=True,
                                                 **plan)
try:
    Liggghts()
    refused = None
except RuntimeError as error:
    refused = str(error)
print(json.dumps({{"child": results[False] + alone[False], "here": results[True] + alone[True],
                  "refused": refused}}))
"""


@needs_lammps
def test_lammps_in_this_process_gives_the_child_s_numbers_bit_for_bit(tmp_path):
    """LAMMPS in the loop's own process (no messages, no second process) runs the child's
    trajectory and numbers bit for bit, checkpointed and reloaded after every chunk, for two
    states and for one (each reading's exchange beside LAMMPS' next steps: the child's
    pipeline, here a worker thread), and for one where LAMMPS conducts; LIGGGHTS then refuses
    to open there (the two MPIs crash in one process). In a fresh process: this one may hold
    LIGGGHTS."""
    script = HERE.format(small=SMALL, states=STATES[:2])
    # as if started by a process that ran OpenMPI (mpi4py sets these): MPICH must not see them
    environment = dict(os.environ, PMIX_RANK="0", PMIX_NAMESPACE="openmpi-job")
    done = subprocess.run([sys.executable, "-c", script, str(tmp_path / "run")],
                          capture_output=True, text=True, timeout=600, cwd=ROOT,
                          env=environment)
    assert done.returncode == 0, done.stderr[-3000:]
    found = json.loads(done.stdout.strip().splitlines()[-1])
    for child, here in zip(found["child"], found["here"]):
        for key in ("conductive", "convective", "transferred"):
            assert child["series"][key] == here["series"][key]
        assert child["energy_ledger"] == here["energy_ledger"]
        assert child["structure"]["q6_series"] == here["structure"]["q6_series"]
    assert "LIGGGHTS cannot open in this process" in found["refused"]


@pytest.mark.liggghts
@needs_liggghts
def test_lammps_is_refused_where_liggghts_runs(tmp_path):
    script = ("from liggghts.engine import Liggghts\nfrom liggghts.lammps_bed import load_here\n"
              "engine = Liggghts()\ntry:\n    load_here()\nexcept RuntimeError as error:\n"
              "    print(error)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)
    assert "LAMMPS cannot run in this process: OpenMPI or LIGGGHTS" in done.stdout, done.stderr


INTERRUPTED = """
import signal
# Ctrl-C as in a terminal: Python's own handler, and SIGINT not blocked (a parent that ignores
# or blocks it, as the suite's process may after OpenMPI, passes that on to its children)
signal.signal(signal.SIGINT, signal.default_int_handler)
signal.pthread_sigmask(signal.SIG_UNBLOCK, {{signal.SIGINT}})
from coupling.lees_edwards import LeesEdwardsCoupledBed
from liggghts.case import ShearedBedCase
case = ShearedBedCase(length_ratio=4, width_ratio=4, shear_rate_dimensionless=1e-4)
with LeesEdwardsCoupledBed(case, {folder!r}, same_process=True) as bed:
    print("started", flush=True)
    try:
        bed.advance(2_000_000)
    except KeyboardInterrupt:
        print("interrupted at", bed.step_count, flush=True)
        raise
"""


@needs_lammps
def test_ctrl_c_stops_lammps_in_this_process(tmp_path):
    """Ctrl-C during a run of LAMMPS in the loop's process stops it at the end of the step:
    an exception cannot leave LAMMPS' ctypes callback (it was printed and dropped there, and
    the run went on), so the callback stops the run and the side raises it afterwards."""
    process = subprocess.Popen([sys.executable, "-c", INTERRUPTED.format(folder=str(tmp_path))],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               cwd=ROOT)
    assert process.stdout.readline().strip() == "started"
    time.sleep(2.0)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=60)
    assert process.returncode == -signal.SIGINT or "KeyboardInterrupt" in err, err[-2000:]
    steps = int(out.split("interrupted at")[1])
    assert 0 < steps < 2_000_000
