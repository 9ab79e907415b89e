"""Pure exchange and id-mapping functions of the coupling (no solver; fakes allowed here)."""
import math

import numpy as np
import pytest

from coupling import exchange
from coupling.bed import CouplingOptions
from coupling.dem.liggghts import _LocalMap
from coupling.fluid_exchange import (ConstantExchange, CorrelationExchange, GunnExchange,
                                     ParticleView, slab_voidage)
from pyutils.correlations import Nu_packed_bed_Gunn, Nu_sphere_Ranz_Marshall


def test_row_lookup_and_rows_for_ids_follow_ids_not_positions():
    table = exchange.row_lookup(np.array([5, 2, 9]), 10)
    assert table.tolist() == [-1, -1, 1, -1, -1, 0, -1, -1, -1, 2, -1]
    # any local order (re-sorted, migrated) maps to the same solver rows
    assert exchange.rows_for_ids(table, np.array([9, 5, 2])).tolist() == [2, 0, 1]
    assert exchange.rows_for_ids(table, np.array([3, 9]), require=False).tolist() == [-1, 2]
    with pytest.raises(ValueError, match="atom id 3 is not coupled"):
        exchange.rows_for_ids(table, np.array([3, 9]))
    with pytest.raises(ValueError, match="atom id 11 is outside"):
        exchange.rows_for_ids(table, np.array([11]))
    with pytest.raises(ValueError, match="unique"):
        exchange.row_lookup(np.array([1, 1]))
    with pytest.raises(ValueError, match=">= 1"):
        exchange.row_lookup(np.array([0, 1]))


def test_local_map_survives_a_permutation_of_the_local_order():
    """A fake LIGGGHTS local order: bed ids 1..6, walls 7 (bottom, type 2) and 8 (top, 3)."""
    types_by_id = np.array([0, 1, 1, 1, 1, 1, 1, 2, 3])
    table = exchange.row_lookup(np.arange(1, 7), 8)
    rng = np.random.default_rng(3)
    values_by_id = rng.standard_normal(9)
    capacity_by_id = np.arange(9) * 0.5
    for _ in range(5):
        ids = rng.permutation(np.arange(1, 9)).astype(np.int32)
        local = _LocalMap(ids, table, types_by_id, 6, capacity_by_id)
        local_values = values_by_id[ids]  # what LIGGGHTS holds, in its local order
        assert np.array_equal(local.heat_capacity, ids * 0.5)  # m c_p follows its atom
        # gather into solver order: row r is atom id r + 1
        assert np.array_equal(local_values[local.local_of_row], values_by_id[1:7])
        assert ids[local.wall_bottom].tolist() == [7] and ids[local.wall_top].tolist() == [8]
        # scatter back: every atom gets its own row's value
        written = np.zeros(8)
        written[local.local_of_row] = np.arange(6) * 10.0
        assert np.array_equal(written[local.bed], (ids[local.bed] - 1) * 10.0)
    # a rank holding only part of the bed (MPI) has no complete row map
    part = _LocalMap(np.array([4, 2, 8], dtype=np.int32), table, types_by_id, 6, capacity_by_id)
    assert part.local_of_row is None and part.rows.tolist() == [3, 1]


def test_contact_heat_rate_inverts_liggghts_explicit_update():
    """LIGGGHTS: Temp += heatFlux dt / (m c_p) per step; over n steps Q_mean = m c_p dT / (n dt)."""
    heat_capacity_total = np.array([2.0, 0.5])
    flux = np.array([[3.0, -1.0], [1.0, 2.0], [-0.5, 0.25]])  # three steps
    dt = 1e-3
    written = np.array([350.0, 320.0])
    temperature = written.copy()
    for step_flux in flux:
        temperature = temperature + step_flux * dt / heat_capacity_total
    rate = exchange.contact_heat_rate(temperature, written, heat_capacity_total, 3 * dt)
    assert rate == pytest.approx(flux.mean(axis=0), rel=1e-9)
    with pytest.raises(ValueError, match=r"interval = 0 is outside the allowed range \(0, inf\) s"):
        exchange.contact_heat_rate(temperature, written, heat_capacity_total, 0.0)


def test_regions_hold_heat_and_uniform_state():
    assert exchange.region_of([0.0, 1.0, 1.5, 0.5], (0.5, 1.5)).tolist() == [-1, 0, 1, -1]
    with pytest.raises(ValueError, match="y_low < y_high"):
        exchange.region_of([0.0], (1.0, 1.0))
    alpha = exchange.held_heat_transfer_coefficient(4.0, np.array([1, 0, -1]))
    assert alpha.tolist() == [0.0, 4.0, 0.0]
    assert exchange.hold_heat([10.0, 20.0], [12.0, 19.0]) == pytest.approx(1.0)
    state = exchange.uniform_state(np.array([0.5, 1.0]), [300.0, 400.0])
    assert state.tolist() == [[150.0, 200.0], [300.0, 400.0]]
    assert exchange.energy_residual(5.0, 4.0, -1.0, 2.0) == pytest.approx(0.0)


def test_options_reject_bad_input_naming_the_field():
    with pytest.raises(ValueError, match=r"coupling_interval = 0 is outside .*\[1, 10000\]"):
        CouplingOptions(coupling_interval=0)
    with pytest.raises(ValueError, match=r"nodes = 2 is outside"):
        CouplingOptions(nodes=2)
    with pytest.raises(ValueError, match="integrator = 'bdf2' is not one of"):
        CouplingOptions(integrator="bdf2")
    with pytest.raises(ValueError, match="scheme = 'spectral'"):
        CouplingOptions(scheme="spectral")


def test_slab_voidage_is_exact_for_spheres_cut_by_slabs():
    # a sphere of radius 1 centred on the boundary between two slabs of height 2 and area 10:
    # each half (2/3 pi) in its slab
    voidage = slab_voidage([1.0], [1.0], [-1.0, 1.0, 3.0], 10.0)
    assert voidage == pytest.approx([1 - 2 * math.pi / 3 / 20] * 2, rel=1e-12)
    with pytest.raises(ValueError, match="increasing"):
        slab_voidage([0.0], [1.0], [1.0, 0.0], 1.0)


def _view(y, radii, box=(4.0, 10.0, 4.0)):
    return ParticleView({"positions": lambda: np.column_stack([np.zeros_like(y), y,
                                                               np.zeros_like(y)]),
                         "radii": lambda: radii}, time=0.0, interval=1.0,
                        geometry={"box_lengths": box, "bed_limits": (0.0, 8.0),
                                  "region_b_bounds": (1.0, 7.0)})


def test_gunn_exchange_uses_the_local_voidage():
    """Dense bottom half, empty top half: alpha follows Gunn at each slab's voidage."""
    y = np.concatenate([np.full(20, 1.0), np.full(2, 7.0)])
    radii = np.full(y.size, 0.5)
    model = GunnExchange(fluid_conductivity=0.026, reynolds=50.0, prandtl=0.7,
                         fluid_temperature=350.0, slab_diameters=2.0)
    alpha, fluid_temperature = model.heat_transfer(_view(y, radii))
    voidage = model.last_voidage
    assert voidage[0] == pytest.approx(1 - 20 * math.pi / 6 / 32, rel=1e-12)
    expected = Nu_packed_bed_Gunn(50.0, 0.7, voidage[0]) * 0.026 / 1.0
    assert alpha[0] == pytest.approx(expected, rel=1e-12)
    assert alpha[-1] == pytest.approx(Nu_packed_bed_Gunn(50.0, 0.7, voidage[3]) * 0.026)
    assert alpha[0] > alpha[-1] and fluid_temperature == 350.0
    with pytest.raises(ValueError, match=r"lowest_voidage = 0.2 is outside"):
        GunnExchange(0.026, 50.0, 0.7, 350.0, lowest_voidage=0.2)
    with pytest.raises(ValueError, match="Re"):
        GunnExchange(0.026, 1e7, 0.7, 350.0)


def test_correlation_exchange_takes_any_registered_correlation():
    y = np.concatenate([np.full(20, 1.0), np.full(2, 7.0)])
    radii = np.full(y.size, 0.5)
    gunn = GunnExchange(0.026, 50.0, 0.7, 350.0)
    generic = CorrelationExchange(0.026, 50.0, 0.7, 350.0, correlation="gunn")
    assert isinstance(gunn, CorrelationExchange) and generic.lowest_voidage == 0.35
    np.testing.assert_array_equal(gunn.heat_transfer(_view(y, radii))[0],
                                  generic.heat_transfer(_view(y, radii))[0])
    # a single-sphere correlation ignores the slab voidage: one alpha for all
    sphere = CorrelationExchange(0.026, 50.0, 0.7, 350.0, correlation="ranz_marshall")
    alpha, _ = sphere.heat_transfer(_view(y, radii))
    assert alpha == pytest.approx(np.full(y.size, Nu_sphere_Ranz_Marshall(50.0, 0.7) * 0.026),
                                  rel=1e-14)
    with pytest.raises(ValueError, match="correlation = 'wakao' is not one of the allowed "
                                         "values 'gunn'"):
        CorrelationExchange(0.026, 50.0, 0.7, 350.0, correlation="wakao")
    with pytest.raises(ValueError, match=r"Re = 500 is outside the correlation's range"):
        CorrelationExchange(0.026, 500.0, 0.7, 350.0, correlation="ranz_marshall")
    with pytest.raises(ValueError, match="fluid_conductivity = '0.026' is not a number"):
        CorrelationExchange("0.026", 50.0, 0.7, 350.0)


def test_constant_exchange_and_lazy_view():
    calls = []
    view = ParticleView({"radii": lambda: calls.append(1) or np.ones(3)}, time=0.0,
                        interval=1.0, geometry={})
    model = ConstantExchange(2.0, 300.0)
    assert model.heat_transfer(view) == (2.0, 300.0)
    assert calls == []  # a constant model reads nothing
    assert view.radii.tolist() == [1.0, 1.0, 1.0] and view.radii is view.radii
    assert calls == [1]
    with pytest.raises(AttributeError, match="not provided"):
        view.positions
    with pytest.raises(ValueError, match="fluid_temperature = -1"):
        ConstantExchange(1.0, -1.0)
    with pytest.raises(ValueError, match="heat_transfer_coefficient"):
        ConstantExchange(float("nan"), 300.0)
