"""Checkpoint and resume of a coupled point (coupling.checkpoint, coupling.measure), with the real
LAMMPS (Lees-Edwards child) or LIGGGHTS (rough walls) and parscale: a point interrupted mid-way
and resumed gives the numbers of an uninterrupted run; and the region-B flux rule on the real
bed."""
import json

import numpy as np
import pytest

from coupling import checkpoint, measure
from coupling.bed import CoupledBed
from coupling.lees_edwards import LeesEdwardsCoupledBed
from coupling_helpers import needs_liggghts
from liggghts.case import ShearedBedCase
from liggghts.lammps_bed import lammps_available
from pyutils import bed_fluxes as bf

needs_lammps = pytest.mark.skipif(not lammps_available(),
                                  reason="no LAMMPS interpreter (set LAMMPS_PYTHON)")

#: 4 x 15 x 4 d_p, 293 spheres, 400 DEM steps per strain unit; 2 settling chunks of 100 steps
#: and 8 samples every 100 steps: 1000 DEM steps, coupled every step
CASE = dict(length_ratio=4, width_ratio=4, shear_rate_dimensionless=1e-1, peclet=1.0, biot=2.0,
            initial_profile="fin")
PLAN = dict(settle_strain=0.5, average_strain=2.0, samples_per_strain=4.0, checkpoint_steps=0)
#: largest difference of a resumed series over the series' size: none, in both engines. The
#: uninterrupted run's checkpoint repeats what a resumed run starts with: LAMMPS reopens from
#: its restart file (coupling.lees_edwards.LeesEdwardsCoupledBed.checkpoint_parts; before,
#: its series were 3e-13 apart 500 steps after the resume, and the chaotic DEM grows that),
#: LIGGGHTS repeats the run set-up (coupling.bed.CoupledBed.checkpoint_parts)
BEDS = [pytest.param(LeesEdwardsCoupledBed, 0.0, marks=needs_lammps, id="lees_edwards"),
        pytest.param(CoupledBed, 0.0, marks=[needs_liggghts, pytest.mark.liggghts],
                     id="rough_walls")]


class Interrupted(Exception):
    pass


@pytest.mark.parametrize("bed_type, tolerance", BEDS)
def test_a_point_killed_mid_way_resumes_to_the_numbers_of_an_uninterrupted_run(
        tmp_path, monkeypatch, bed_type, tolerance):
    case = ShearedBedCase(**CASE)
    straight = measure.measure_point(case, tmp_path / "straight", bed_type=bed_type, **PLAN)
    assert straight["resumed_from_chunk"] is None
    assert not (tmp_path / "straight" / "checkpoint.npz").exists()  # removed when done

    def stop_after_five(chunks):  # after the 5th chunk (3 samples) and its checkpoint
        if chunks == 5:
            raise Interrupted

    monkeypatch.setattr(measure, "_after_chunk", stop_after_five)
    with pytest.raises(Interrupted):
        measure.measure_point(case, tmp_path / "resumed", bed_type=bed_type, **PLAN)
    stored = tmp_path / "resumed" / "checkpoint.npz"
    assert stored.is_file()
    with np.load(stored) as parts:  # the format of coupling.checkpoint
        assert parts["dem_restart"].size > 10_000 and "solver.state" in parts.files
        assert json.loads(str(parts["sampling"]))["done"] == 5
        if bed_type is LeesEdwardsCoupledBed:  # the running LAMMPS child's CPU is counted
            assert json.loads(str(parts["sampling"]))["spent"]["children"] > 0.1
    monkeypatch.setattr(measure, "_after_chunk", None)
    # the checkpoint alone, in a fresh run folder (as stages.paper_bed ships a point that
    # outlived a session), resumes the same
    moved = tmp_path / "moved" / "checkpoint.npz"
    moved.parent.mkdir()
    moved.write_bytes(stored.read_bytes())
    elsewhere = measure.measure_point(case, tmp_path / "moved", bed_type=bed_type, **PLAN)
    assert elsewhere["resumed_from_chunk"] == 5
    for key in ("conductive", "convective"):
        a, b = np.array(straight["series"][key]), np.array(elsewhere["series"][key])
        assert np.max(np.abs(a - b)) <= tolerance * np.max(np.abs(a)), key
    # a different plan does not take the checkpoint (it would start afresh)
    assert checkpoint.load(stored, "another fingerprint") is None
    resumed = measure.measure_point(case, tmp_path / "resumed", bed_type=bed_type, **PLAN)
    assert resumed["resumed_from_chunk"] == 5
    # the same numbers: the DEM restart (atoms, box tilt or the walls' motion, contact
    # history) and parscale's state continue the run (to ``tolerance``)
    for key in ("conductive", "conductive_midpoint", "convective", "transferred"):
        a, b = np.array(straight["series"][key]), np.array(resumed["series"][key])
        assert a.size == b.size == 8
        assert np.array_equal(a[:3], b[:3])  # the samples before the kill come from the file
        assert np.max(np.abs(a - b)) <= tolerance * np.max(np.abs(a)), key
    for key in ("conductive_flux", "conductive_flux_midpoint", "convective_flux", "total_flux"):
        assert resumed[key]["mean"] == pytest.approx(straight[key]["mean"], rel=tolerance,
                                                     abs=1e-12 if tolerance else 0.0)
    ledger = resumed["energy_ledger"]
    assert abs(ledger["relative_residual"]) < 1e-9  # measured ~6e-14 across the resume
    for key in ("from_top", "from_bottom", "from_fluid", "stored_change"):
        assert ledger[key] == pytest.approx(straight["energy_ledger"][key], rel=1e-9)
    assert resumed["energy_ledger"]["residual"] == pytest.approx(
        straight["energy_ledger"]["residual"], abs=1e-9 * abs(ledger["from_top"]))
    assert resumed["steps"] == straight["steps"] == 1000


@needs_lammps
def test_an_isothermal_b_conducts_nothing_on_the_real_lees_edwards_bed(tmp_path):
    """The region-B floor (issue 10 item 2) on a real LAMMPS contact network: A and C held at
    T_top and T_bot, every particle of B set to T_f. Both-in-B: q_cond = 0 exactly; the
    midpoint rule: q_cond/q_s > 0.05 (the held-free contacts at B's edges)."""
    case = ShearedBedCase(**CASE)
    with LeesEdwardsCoupledBed(case, tmp_path) as bed:
        bed.advance(400)
        snap = bed.snapshot()
    low, high = case.region_b_bounds
    y = snap.positions[:, 1]
    T = np.full(y.size, case.fluid_temperature)
    T[y >= high], T[y <= low] = case.temperature_top, case.temperature_bottom
    box = [case.box_length, case.box_height, case.box_width]
    contacts = bf.find_contacts(snap.positions, snap.radii, box)
    volume = (high - low) * case.box_length * case.box_width
    both = bf.conductive_flux(contacts, snap.positions, T, case.thermal_conductivity,
                              (low, high), volume, free=snap.types == 1)
    midpoint = bf.conductive_flux(contacts, snap.positions, T, case.thermal_conductivity,
                                  (low, high), volume, rule="midpoint")
    assert len(contacts) > 300
    assert np.array_equal(both, np.zeros(3))
    assert midpoint[1] / case.reference_flux > 0.05


def test_checkpoints_fall_on_dem_steps_not_wall_time():
    """The first chunk end past each multiple of checkpoint_steps, never the last chunk: the
    same chunks on any machine (a checkpoint is part of the trajectory), and a bad value is
    refused by name before any engine starts."""
    chunks = [100] * 10  # ends at 100, 200, ..., 1000
    assert measure.checkpoint_chunks(chunks, 250) == {2, 4, 7}  # 300, 500, 800 (1000: last)
    assert measure.checkpoint_chunks(chunks, 0) == set(range(9))
    assert measure.checkpoint_chunks(chunks, None) == set()
    assert measure.checkpoint_chunks([2_000_000, 10], measure.CHECKPOINT_STEPS) == {0}
    for bad in (-1, 2.5):
        with pytest.raises(ValueError, match="checkpoint_steps"):
            measure.checkpoint_chunks(chunks, bad)


def test_a_checkpoint_with_nan_temperatures_is_named_damaged(tmp_path):
    """Issue 24 item 12: not 'integrator unstable' later, but the file named as damaged."""
    from coupling import checkpoint as stored

    path = tmp_path / "checkpoint.npz"
    state = np.full((10, 4), 300.0)
    state[3, 2] = np.nan
    stored.save(path, fingerprint="f", dem_restart=b"r", solver={"state": state},
                bed={"step_count": 5}, sampling={"done": 1})
    with pytest.raises(ValueError, match="is damaged: solver.state holds non-finite"):
        stored.load(path, "f")
    assert stored.load(path, "another") is None  # another point's: ignored as before
