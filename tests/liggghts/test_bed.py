"""The sheared bed driven from Python on a small bed (4 x 15 x 4 d_p, 325 spheres)."""
import numpy as np
import pytest

from liggghts.bed import ShearedBed
from liggghts.case import ShearedBedCase
from pyutils.bed_fluxes import contact_heat_rate, find_contacts, mean_profile

from liggghts_decks import needs_liggghts

pytestmark = [pytest.mark.liggghts, needs_liggghts]

SMALL = dict(length_ratio=4, width_ratio=4, shear_rate_dimensionless=1e-1)


@pytest.fixture(scope="module")
def sheared(tmp_path_factory):
    """12 strain units of the small bed at Pe = 1, Bi = 2 (cooling on), 20 snapshots."""
    case = ShearedBedCase(peclet=1.0, biot=2.0, initial_profile="fin", **SMALL)
    bed = ShearedBed(case, tmp_path_factory.mktemp("bed")).start()
    bed.advance(2400)
    snapshots = []
    for _ in range(20):
        bed.advance(120)
        snapshots.append(bed.snapshot())
    yield case, bed, snapshots
    bed.close()


def test_energy_ledger_closes_to_round_off(sheared):
    case, bed, snapshots = sheared
    ledger = snapshots[-1].ledger
    scale = abs(ledger["clamp_top"]) + abs(ledger["clamp_bottom"]) + abs(ledger["transferred"])
    assert scale > 0
    assert abs(ledger["residual"]) < 1e-10 * scale
    # heat enters the bed from the hot layer A and leaves through the cold layer C
    assert ledger["clamp_top"] > 0 and ledger["clamp_bottom"] < 0


def test_python_contact_list_reproduces_liggghts_conduction(sheared):
    """Eq. 10 from find_contacts equals LIGGGHTS' per-atom heatFlux (temperatures before the
    step: heat/gran updates Temp after computing the flux)."""
    case, bed, _ = sheared
    engine = bed.engine
    bed._apply_thermal_conditions(book=False)
    before = engine.gather(engine.fix_vector("Temp").copy())
    engine.run(1)
    snap = bed.snapshot()
    contacts = find_contacts(snap.positions, snap.radii,
                             [case.box_length, case.box_height, case.box_width])
    heat = contact_heat_rate(contacts.area, before[contacts.first], before[contacts.second],
                             case.thermal_conductivity)
    net = np.zeros(len(before))
    np.add.at(net, contacts.first, -heat)
    np.add.at(net, contacts.second, heat)
    inner = snap.types == 1
    assert len(contacts) > 600
    assert np.max(np.abs(net - snap.heat_flux)[inner]) < 1e-10 * np.max(np.abs(snap.heat_flux))


def test_regions_a_and_c_are_held(sheared):
    case, bed, snapshots = sheared
    snap = snapshots[-1]
    low, high = case.region_b_bounds
    # one step after the clamp, A/C particles are within a small conduction change of T_set
    top = snap.positions[:, 1] >= high + 0.5
    assert np.all(np.abs(snap.temperatures[top] - case.temperature_top) < 5.0)


def test_shear_profile_is_close_to_linear(sheared):
    case, bed, snapshots = sheared
    low, high = case.region_b_bounds
    y = np.concatenate([s.positions[s.types == 1, 1] for s in snapshots])
    vx = np.concatenate([s.velocities[s.types == 1, 0] for s in snapshots])
    edges = np.linspace(low, high, 14)
    centres, mean, counts = mean_profile(y, vx, edges)
    slope, offset = np.polyfit(centres, mean, 1)
    deviation = np.sqrt(np.mean((mean - (slope * centres + offset)) ** 2))
    # measured: slope 0.8 gamma (slip at the rough walls), rms deviation ~ 0.03 gamma H
    assert 0.65 < slope / case.shear_rate < 0.95
    assert deviation / (case.shear_rate * case.bed_height) < 0.06
    assert abs(offset + slope * 0.5 * (case.bottom_wall_centre + case.top_wall_centre)) < 0.5


def test_the_amorphous_start_runs_in_liggghts_and_stays_amorphous(sheared):
    """The default start (overlaps up to ~2 % of d against the rough walls at phi = 0.64) runs
    without lost atoms, and after 12 strain units at gamma_dot = 0.1 the bed in B is still
    amorphous (Q6 ~ 0.05, the lattice start would give ~0.57 before melting)."""
    from pyutils.bed_structure import Q6_ORDERED, snapshot_structure, window_structure

    case, bed, snapshots = sheared
    assert case.start == "amorphous" and bed.engine.natoms == case.bed_particle_count + 50
    box = [case.box_length, case.box_height, case.box_width]
    samples = [snapshot_structure(s.positions[s.types == 1], s.radii[s.types == 1], box,
                                  case.region_b_bounds, velocities=s.velocities[s.types == 1])
               for s in snapshots]
    structure = window_structure(samples, case.shear_rate)
    assert max(sample.q6 for sample in samples) < 0.12 < Q6_ORDERED  # measured 0.088
    assert not structure["ordered"]  # mean 0.063
    assert 0.6 < structure["velocity_slope_over_shear_rate"] < 1.0  # 0.80: slip at the walls
    assert 0.02 < structure["overlap_mean"] < 0.08  # 0.044 (gamma_dot = 0.1)


def test_bad_case_raises_before_any_solver_starts(tmp_path):
    with pytest.raises(ValueError, match=r"biot = 30 is outside the allowed range \[0, 25\]"):
        ShearedBed(ShearedBedCase(biot=30, **SMALL), tmp_path).start()
    assert not (tmp_path / "in.sheared_bed").exists()


def test_coupling_callback_can_take_over_the_fluid_heat_source(tmp_path):
    """A callback writing -alpha S (T - T_f) into heatSource reproduces the built-in cooling
    (what the coupling layer does with an intra-particle solver), ledger included."""
    case = ShearedBedCase(peclet=1.0, biot=2.0, initial_profile="fin", **SMALL)
    conductance = case.heat_transfer_coefficient * case.particle_surface
    low, high = case.region_b_bounds

    def cooling(bed):
        y = bed.engine.atom("x")[:, 1]
        temperature = bed.engine.fix_vector("Temp")
        source = bed.engine.fix_vector("heatSource")
        centre = (y > low) & (y < high)
        source[:] = 0.0
        source[centre] = -conductance * (temperature[centre] - case.fluid_temperature)

    results = []
    for fluid_cooling in (True, False):
        with ShearedBed(case, tmp_path / str(fluid_cooling), fluid_cooling=fluid_cooling) as bed:
            bed.advance(200, callback=None if fluid_cooling else cooling)
            results.append((bed.snapshot().temperatures, bed.energy_ledger()))
    assert np.max(np.abs(results[0][0] - results[1][0])) < 1e-9
    assert results[1][1]["transferred"] == pytest.approx(results[0][1]["transferred"], rel=1e-9)
    assert abs(results[1][1]["residual"]) < 1e-9 * abs(results[1][1]["transferred"])


def test_id_map_survives_liggghts_resorting(sheared):
    """After > 1000 steps LIGGGHTS has re-sorted its atoms: local order != id order, and
    local_index/scatter_by_id/gather still address the right atoms."""
    case, bed, _ = sheared
    engine = bed.engine
    ids = engine.atom("id").copy()
    assert not np.array_equal(ids, np.sort(ids))  # re-sorted
    wanted = np.arange(1, engine.natoms + 1)
    index = engine.local_index(wanted)
    assert np.array_equal(engine.atom("id")[index], wanted)
    saved = engine.fix_vector("heatSource").copy()
    engine.scatter_by_id("heatSource", wanted[::7], wanted[::7] * 1.0)
    gathered = engine.gather(engine.fix_vector("heatSource"))
    assert np.array_equal(gathered[wanted[::7] - 1], wanted[::7] * 1.0)
    engine.fix_vector("heatSource")[:] = saved
