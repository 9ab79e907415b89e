"""The coupled bed with the real LIGGGHTS on the small bed (4 x 15 x 4 d_p, 325 spheres)."""
import numpy as np
import pytest

from coupling_helpers import SMALL, needs_liggghts
from coupling.bed import CoupledBed, CouplingOptions
from coupling.fluid_exchange import GunnExchange
from liggghts.bed import ShearedBed
from liggghts.case import ShearedBedCase

pytestmark = [pytest.mark.liggghts, needs_liggghts]


@pytest.fixture(scope="module")
def coupled(tmp_path_factory):
    """600 DEM steps (1.5 strain units) at Pe = 1, Bi = 2, 10 nodes, coupled every step."""
    case = ShearedBedCase(peclet=1.0, biot=2.0, initial_profile="fin", **SMALL)
    bed = CoupledBed(case, tmp_path_factory.mktemp("coupled")).start()
    bed.advance(599)
    yield case, bed
    bed.close()


def test_energy_is_conserved_with_the_real_liggghts(coupled):
    """Stored heat of all particles = heat from A + heat from C + heat from the fluid."""
    case, bed = coupled
    ledger = bed.energy_ledger()
    scale = abs(ledger["from_top"]) + abs(ledger["from_bottom"]) + abs(ledger["from_fluid"])
    assert scale > 100.0  # J: the balance is not trivially zero
    assert abs(ledger["residual"]) < 1e-10 * scale  # measured ~1e-12
    assert abs(ledger["contact_sum"]) < 1e-10 * scale  # conduction only moves heat
    assert ledger["from_top"] > 0 > ledger["from_bottom"]  # hot A feeds, cold C drains
    assert ledger["from_fluid"] != 0.0


def test_contact_heat_is_liggghts_heatflux_and_temp_holds_the_surface(coupled):
    """n = 1: parscale's Q is LIGGGHTS' heatFlux (Eq. 10) by id; after the step Temp is the
    parscale surface temperature, so LIGGGHTS' own Temp update never persists."""
    case, bed = coupled
    engine, side = bed.engine, bed.side
    read, seen = side.read, {}

    def spy():  # inside LIGGGHTS' callback: this step's heatFlux before the side reads it
        flux, ids = engine.fix_vector("heatFlux").copy(), engine.atom("id").copy()
        by_id = np.zeros(ids.max() + 1)
        by_id[ids] = flux
        reading = read()
        seen.update(flux=by_id[side.profile_ids], contact=reading.contact_heat.copy())
        return reading

    side.read = spy
    try:
        bed.advance(1)
    finally:
        del side.read
    assert np.max(np.abs(seen["flux"] - seen["contact"])) < 1e-9 * np.max(np.abs(seen["flux"]))
    snap = bed.snapshot()
    temperature = engine.gather(engine.fix_vector("Temp").copy())
    assert np.array_equal(temperature, snap.surface_temperature)
    # the radial model matters at Bi = 2: surface and mean temperatures differ in region B
    low, high = case.region_b_bounds
    inside = (snap.positions[:, 1] > low + 1) & (snap.positions[:, 1] < high - 1)
    difference = np.abs(snap.surface_temperature - snap.mean_temperature)[inside]
    assert 0.05 < np.max(difference) < 5.0  # measured 0.14 K


def test_lumped_bed_at_zero_biot_is_liggghts_own_integration(tmp_path):
    """Without fluid the lumped coupled bed must reproduce issue 4's bed (LIGGGHTS integrating
    Temp itself, regions held from Python) to round-off: the accumulator is exact."""
    case = ShearedBedCase(peclet=1.0, biot=0.0, initial_profile="linear", **SMALL)
    with ShearedBed(case, tmp_path / "lumped") as reference:
        reference.advance(200)
        expected = reference.snapshot()
    with CoupledBed(case, tmp_path / "coupled", options=CouplingOptions(scheme="lumped")) as bed:
        bed.advance(200)
        snap = bed.snapshot()
        ledger = bed.energy_ledger()
    assert np.array_equal(snap.positions, expected.positions)
    # region B (A and C: issue 4's driver holds them before a step, the coupling after it)
    low, high = case.region_b_bounds
    free = (snap.positions[:, 1] > low) & (snap.positions[:, 1] < high)
    assert free.sum() > 150
    assert np.max(np.abs(snap.mean_temperature - expected.temperatures)[free]) < 1e-9
    assert abs(ledger["residual"]) < 1e-10 * abs(ledger["from_top"])  # measured 8e-11 J


def test_particles_are_tracked_by_id_through_resorting(tmp_path):
    """Re-sorting LIGGGHTS' atoms every 7 steps (instead of 1000) changes the local order
    repeatedly; mapping by id keeps every particle's profile with its atom."""
    case = ShearedBedCase(peclet=1.0, biot=2.0, initial_profile="fin", **SMALL)
    results = []
    for sort_every in (0, 7):
        options = CouplingOptions(sort_every=sort_every)
        with CoupledBed(case, tmp_path / f"sort{sort_every}", options=options) as bed:
            bed.advance(70)
            results.append((bed.snapshot(), bed.map_rebuilds))
    (plain, plain_rebuilds), (sorted_, sorted_rebuilds) = results
    assert plain_rebuilds == 1 and sorted_rebuilds >= 8
    assert np.max(np.abs(sorted_.positions - plain.positions)) < 1e-9
    assert np.max(np.abs(sorted_.surface_temperature - plain.surface_temperature)) < 1e-8
    assert np.max(np.abs(sorted_.profiles - plain.profiles)) < 1e-8


def test_a_correlation_plugs_in_without_touching_the_loop(tmp_path):
    """Gunn's Nu with the local voidage (air-like fluid) instead of a constant alpha."""
    case = ShearedBedCase(peclet=1.0, biot=2.0, initial_profile="fin", **SMALL)
    fluid = GunnExchange(fluid_conductivity=0.1, reynolds=100.0, prandtl=0.7,
                         fluid_temperature=case.fluid_temperature)
    with CoupledBed(case, tmp_path / "gunn", fluid=fluid) as bed:
        bed.advance(100)
        ledger = bed.energy_ledger()
        voidage = fluid.last_voidage
        alpha = bed.alpha_rows[bed.alpha_rows > 0]
    assert abs(ledger["residual"]) < 1e-10 * abs(ledger["from_top"])
    # slabs of the dense bed: voidage around 1 - 0.64, so Nu varies between particles
    assert 0.2 < voidage.min() < 0.45 and voidage.max() < 0.7
    assert alpha.max() > 1.05 * alpha.min()


def test_bad_input_raises_before_any_solver_starts(tmp_path):
    case = ShearedBedCase(**SMALL)
    with pytest.raises(ValueError, match="fluid must provide heat_transfer"):
        CoupledBed(case, tmp_path, fluid=object())
    with pytest.raises(ValueError, match="coupling_interval = -1"):
        CoupledBed(case, tmp_path, options=CouplingOptions(coupling_interval=-1))
    with pytest.raises(ValueError, match="case must be"):
        CoupledBed({"biot": 1}, tmp_path)
    assert not (tmp_path / "in.sheared_bed").exists()
    bed = CoupledBed(case, tmp_path, options=CouplingOptions(coupling_interval=4))
    with pytest.raises(ValueError, match="multiple of coupling_interval = 4"):
        bed.advance(6)


def test_a_fluid_model_with_the_wrong_number_of_values_is_refused(tmp_path):
    class Broken:
        fields = ()

        def heat_transfer(self, particles):
            return np.ones(3), 350.0

    case = ShearedBedCase(**SMALL)
    with CoupledBed(case, tmp_path, fluid=Broken()) as bed:
        with pytest.raises(ValueError, match=r"heat_transfer_coefficient of shape \(3,\)"):
            bed.advance(1)


def test_a_registered_integrator_runs_the_coupled_bed_without_other_edits(tmp_path):
    """A test-only one-step integrator (registered by defining it) is accepted by
    CouplingOptions and steps the real coupled bed: same numbers as the class it wraps."""
    from parscale.integrators import REGISTRY, CrankNicolson

    class PlainCrankNicolson(CrankNicolson):
        name = "test_plain_crank_nicolson"

        def __init__(self, grid):
            super().__init__(grid)
            self.compiled = False  # the numpy path

    try:
        case = ShearedBedCase(peclet=1.0, biot=2.0, initial_profile="fin", **SMALL)
        surfaces = {}
        for integrator in ("crank_nicolson", PlainCrankNicolson.name):
            options = CouplingOptions(integrator=integrator, coupling_interval=2)
            with CoupledBed(case, tmp_path / integrator, options=options) as bed:
                bed.advance(40)
                assert bed.solver.integrator.name == integrator
                surfaces[integrator] = bed.snapshot().surface_temperature
                assert abs(bed.energy_ledger()["residual"]) < 1e-10 * abs(
                    bed.energy_ledger()["from_top"])
        reference, new = surfaces.values()
        assert np.ptp(reference) > 10.0
        np.testing.assert_allclose(new, reference, rtol=0, atol=1e-9)  # compiled vs numpy
    finally:
        REGISTRY.pop(PlainCrankNicolson.name)
    with pytest.raises(ValueError, match="integrator = 'test_plain_crank_nicolson' is not one"):
        CouplingOptions(integrator=PlainCrankNicolson.name)


def test_the_exchange_beside_liggghts_is_bit_for_bit_the_exchange_inside(tmp_path):
    """The default (serial): a quiet step's exchange runs beside LIGGGHTS' next step, joined
    by a fix just before the heat fix. Against every exchange inside LIGGGHTS' call, with
    atoms re-sorted every 7 steps and LIGGGHTS' thermo every 100 steps (those steps inside),
    across a checkpoint: the same profiles, ledger and positions, bit for bit."""
    case = ShearedBedCase(peclet=1.0, biot=2.0, initial_profile="fin", **SMALL)
    results = []
    for overlap in (False, True):
        options = CouplingOptions(sort_every=7)
        with CoupledBed(case, tmp_path / str(overlap), options=options,
                        overlap=overlap) as bed:
            bed.engine.command("thermo 100")
            bed.advance(150)
            bed.checkpoint_parts()
            bed.advance(150)
            results.append((bed.snapshot(), bed.energy_ledger(), bed.side.overlapped,
                            bed.map_rebuilds))
    (inside, inside_ledger, none, _), (beside, ledger, overlapped, rebuilds) = results
    assert none == 0 and 290 <= overlapped < 300, overlapped  # thermo and last steps inside
    assert rebuilds >= 30  # re-sorted under the join too
    assert np.array_equal(beside.positions, inside.positions)
    assert np.array_equal(beside.profiles, inside.profiles)
    assert beside.profiles.std() > 1.0  # the profiles moved (hot A, cold C)
    assert ledger == inside_ledger
