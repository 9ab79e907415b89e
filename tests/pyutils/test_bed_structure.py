"""Structure metrics of a bed (pyutils.bed_structure) against known structures."""
import math

import numpy as np
import pytest

from pyutils.bed_structure import (BOND_CUTOFF, Q6_ORDERED, bed_structure, snapshot_structure,
                                   window_structure)
from pyutils.sphere_packing import random_packing


def fcc(cells: int, spacing: float = 1.0):
    """FCC with nearest neighbours at ``spacing`` (cube side spacing sqrt 2), periodic box."""
    a = math.sqrt(2.0) * spacing
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    grid = np.array([[i, j, k] for i in range(cells) for j in range(cells)
                     for k in range(cells)])
    return ((grid[:, None, :] + basis[None]) * a).reshape(-1, 3), cells * a


def test_fcc_q6_layering_and_contacts():
    """FCC (Steinhardt et al. 1983: Q6 = 0.575); squeezed by 1 %: 12 contacts of 0.01 d each;
    (100) planes at d / sqrt 2 across y: layering 1."""
    positions, side = fcc(6, spacing=0.99)
    result = bed_structure(positions, 0.5, [side] * 3, (1.0, side - 1.0),
                           periodic=(True, True, True))
    assert result["q6"] == pytest.approx(0.5745, abs=5e-4)
    assert result["ordered"] and result["q6"] > Q6_ORDERED
    assert result["coordination"] == pytest.approx(12.0)
    assert result["overlap_mean"] == pytest.approx(0.01, rel=1e-9)
    assert result["overlap_max"] == pytest.approx(0.01, rel=1e-9)
    assert result["layering"] > 0.99
    assert result["layering_period_over_diameter"] == pytest.approx(0.99 / math.sqrt(2), abs=0.01)


def test_a_random_packing_and_an_ideal_gas_are_not_ordered():
    """The generator's amorphous packing: Q6 ~ 0.05 (random close packing); uniform random
    points: ~ 1/sqrt(bonds) ~ 0.02; neither layered."""
    box = [8.0, 12.0, 8.0]
    for volume_fraction in (0.55, 0.64):
        count = int(round(volume_fraction * np.prod(box) / (math.pi / 6)))
        packing = random_packing(count, box, 1.0, np.random.default_rng(5))
        result = bed_structure(packing.positions, 0.5, box, (0.0, 12.0),
                               periodic=(True, True, True))
        assert 0.01 < result["q6"] < 0.08, volume_fraction  # measured 0.02-0.07
        assert not result["ordered"]
        assert result["layering"] < 0.1
        if volume_fraction == 0.64:  # jammed: isostatic, Z ~ 6, small overlaps left
            assert 5.5 < result["coordination"] < 7.0
            assert result["overlap_max"] < 0.015
    gas = np.random.default_rng(3).uniform(0.0, 1.0, (2000, 3)) * box
    result = bed_structure(gas, 0.5, box, (1.0, 11.0))
    assert result["q6"] < 0.04  # measured 0.014
    assert 1.0 / math.sqrt(result["bonds_per_sample"]) == pytest.approx(0.016, abs=0.01)


def test_velocity_slope_and_window_combination():
    """u_x = 2 gamma y + noise gives slope / gamma = 2; Q6 of a window is the samples' mean,
    the layering pools the samples; a region with no particle gives no bonds."""
    rng = np.random.default_rng(0)
    positions, side = fcc(4)
    samples = []
    for _ in range(3):
        velocities = np.zeros_like(positions)
        velocities[:, 0] = 2.0 * 0.5 * positions[:, 1] + 0.01 * rng.standard_normal(len(positions))
        samples.append(snapshot_structure(positions, 0.5, [side] * 3, (0.5, side - 0.5),
                                          velocities=velocities, periodic=(True, True, True)))
    result = window_structure(samples, shear_rate=0.5)
    assert result["velocity_slope_over_shear_rate"] == pytest.approx(2.0, abs=0.01)
    assert result["samples"] == 3 and result["q6"] == pytest.approx(samples[0].q6)
    assert result["bond_cutoff_over_diameter"] == BOND_CUTOFF
    empty = bed_structure(positions, 0.5, [side] * 3, (-3.0, -2.0))
    assert empty["q6"] == 0.0 and empty["coordination"] == 0.0 and not empty["ordered"]
    with pytest.raises(ValueError, match="at least one sample"):
        window_structure([])


def test_a_grain_late_in_the_window_flags_it_ordered():
    """Mean Q6 under Q6_ORDERED but one snapshot past Q6_PEAK_ORDERED (a grain grown late, as
    phi 0.60 at gamma_dot 1e-3 on 6 x 6 d_p did: mean 0.141, peak 0.27) is ordered; a window
    of random packings peaking at 0.12 is not."""
    import dataclasses

    from pyutils.bed_structure import Q6_ORDERED, Q6_PEAK_ORDERED

    positions, side = fcc(3)
    base = snapshot_structure(positions, 0.5, [side] * 3, (0.5, side - 0.5),
                              periodic=(True, True, True))
    late = [dataclasses.replace(base, q6=q) for q in (0.06, 0.08, 0.1, 0.27)]
    assert np.mean([s.q6 for s in late]) < Q6_ORDERED < Q6_PEAK_ORDERED < 0.27
    assert window_structure(late)["ordered"] is True
    calm = [dataclasses.replace(base, q6=q) for q in (0.05, 0.07, 0.12, 0.09)]
    assert window_structure(calm)["ordered"] is False
