"""The one sampling pipeline (pyutils.bed_sampling) on hand-made series: steady start, batch
means, the result schema, the JSON state of a checkpoint and the upgrade of stored results."""
import json
import types

import numpy as np
import pytest

from pyutils import bed_fluxes as bf
from pyutils import bed_sampling as sampling

CASE = types.SimpleNamespace(region_b_bounds=(1.0, 14.0), box_length=6.0, box_width=6.0,
                             thermal_conductivity=1.0, heat_capacity=1.0, fluid_temperature=300.0,
                             heat_transfer_coefficient=0.0, particle_surface=np.pi,
                             particle_diameter=1.0, reference_flux=-20.0 / 13.0,
                             temperature_top=310.0, temperature_bottom=290.0, shear_rate=0.5,
                             wall_speed=4.0)


def filled(count=40, seed=2):
    """A transient (first 10 samples) then a steady series, linear profiles with noise."""
    rng = np.random.default_rng(seed)
    record = sampling.Samples()
    edges = np.linspace(1.0, 14.0, 14)
    centres = 0.5 * (edges[1:] + edges[:-1])
    for index in range(count):
        transient = 5.0 if index < 10 else 0.0
        values = {"conductive": CASE.reference_flux * (0.3 + transient + 0.01 * rng.normal()),
                  "conductive_midpoint": CASE.reference_flux * (0.4 + transient),
                  "convective": CASE.reference_flux * (0.1 + 0.01 * rng.normal()),
                  "drift": 0.0, "count": 100 + index % 3, "transferred": 1.0}
        profile = 290.0 + 20.0 * (centres - 1.0) / 13.0 + 0.1 * rng.normal(size=centres.size)
        record.add(index * 2.0, values, {"temperature": profile, "velocity": 0.5 * centres})
    return record, edges


def test_steady_average_drops_the_transient_and_has_the_one_schema():
    record, edges = filled()
    result = sampling.steady_average(CASE, record, temperature_edges=edges,
                                     velocity_edges=edges)
    assert result["steady_start_sample"] >= 10  # MSER finds the end of the transient
    assert result["conductive_flux"]["mean"] == pytest.approx(0.3, abs=0.01)
    assert result["conductive_flux_midpoint"]["mean"] == pytest.approx(0.4, abs=1e-12)
    assert result["total_flux"]["mean"] == pytest.approx(0.4, abs=0.01)
    assert 0 < result["conductive_flux"]["standard_error"] < 0.01
    assert result["contact_rule"] == "both_in_region"
    profile = result["profile"]
    assert np.allclose(np.array(profile["theta"]) + 300.0, profile["mean_temperature"])
    assert np.allclose(profile["theta"], -10.0 + 20.0 * np.array(profile["y_star"]) / 13.0,
                       atol=0.1)
    assert result["velocity"]["slope_over_shear_rate"] == pytest.approx(1.0)
    assert result["strain"][-1] == pytest.approx(39 * 2.0 * 0.5)


def test_the_state_is_json_and_resumes_to_the_same_result():
    record, edges = filled()
    half = sampling.Samples.from_state(json.loads(json.dumps(filled(20)[0].state())))
    rest = filled()[0]
    for index in range(20, 40):  # continue the restored record with the remaining samples
        half.add(rest.times[index], {k: v[index] for k, v in rest.series.items()},
                 {k: v[index] for k, v in rest.profiles.items()})
    a = sampling.steady_average(CASE, record, temperature_edges=edges)
    b = sampling.steady_average(CASE, half, temperature_edges=edges)
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_snapshot_fluxes_counts_region_b_alone():
    # three spheres in y: 0 held in C (y = 0.9 < 1.0), 1 and 2 in B, all of B at T_f
    x = np.array([[1.0, 0.9, 1.0], [1.0, 1.8, 1.0], [1.0, 2.7, 1.0]])
    T = np.array([290.0, 300.0, 300.0])
    fluxes = sampling.snapshot_fluxes(CASE, x, np.zeros((3, 3)), np.full(3, 0.5), np.ones(3),
                                      np.ones(3, bool), T, T, [6.0, 16.0, 6.0])
    assert fluxes["conductive"] == 0.0
    assert fluxes["conductive_midpoint"] < 0.0  # C's held sphere conducts into the sum
    assert fluxes["count"] == 2


def test_upgrade_labels_stored_midpoint_results_and_fills_the_profile_keys():
    stored = {"case": {"temperature_top": 400.0, "temperature_bottom": 300.0},
              "conductive_flux": {"mean": 0.2, "standard_error": 0.01},
              "profile": {"theta": [-10.0, 10.0]}}
    up = sampling.upgrade(stored)
    assert up["contact_rule"] == "midpoint"
    assert up["conductive_flux_midpoint"] == stored["conductive_flux"]
    assert up["profile"]["mean_temperature"] == [340.0, 360.0]
    assert "contact_rule" not in stored  # a copy
    coupled = sampling.upgrade({"contact_rule": "both_in_region",
                                "profile": {"mean_temperature": [340.0]}}, 350.0)
    assert coupled["profile"]["theta"] == [-10.0] and "conductive_flux_midpoint" not in coupled
    assert bf.CONTACT_RULES[0] == sampling.CONTACT_RULE


def test_the_drift_test_flags_a_trend_and_five_percent_of_white_noise():
    """pyutils.bed_sampling.window_drift (issue 21): a window whose halves differ beyond 95 %
    (Student's t on batch means) drifts. On stationary white noise of a window's length it
    flags 5 % (the first rule, 2 standard errors, flagged 9 %: its error is estimated from 4
    batches a half); a trend of a few standard deviations over the window is flagged; a window
    of fewer than 8 samples is not judged."""
    window_drift = sampling.window_drift
    rng = np.random.default_rng(7)
    flagged = np.mean([window_drift(rng.normal(size=30), 0)["drifting"] for _ in range(3000)])
    assert 0.035 < flagged < 0.065
    trend = rng.normal(size=30) + np.linspace(0.0, 3.0, 30)
    assert window_drift(trend, 0)["drifting"]
    assert not window_drift(np.r_[np.full(20, 9.0), rng.normal(size=30)], 20)["drifting"]
    short = window_drift(rng.normal(size=30), 23)
    assert not short["judged"] and not short["drifting"]


def test_a_paired_ratio_cancels_the_noise_two_states_share():
    """Two states of one trajectory see the same contacts: their q_cond series share noise.
    The ratio of their means keeps its value, and its error (delta method with the batch
    means' covariance) is far below that of two independent runs."""
    rng = np.random.default_rng(3)
    shared = rng.normal(scale=0.2, size=64)
    high = 2.0 * (1.0 + shared) + rng.normal(scale=0.01, size=64)
    low = 1.0 + shared + rng.normal(scale=0.01, size=64)
    pair = sampling.paired_ratio(high, low, 0)
    assert pair["ratio"] == pytest.approx(high.mean() / low.mean(), rel=1e-12)
    independent = pair["ratio"] * np.hypot(*(bf.batch_means(x, batches=8).standard_error
                                             / x.mean() for x in (high, low)))
    assert pair["standard_error"] < 0.2 * independent and pair["correlation"] > 0.9
    # two unrelated series: about the independent error
    other = 1.0 + rng.normal(scale=0.2, size=64)
    apart = sampling.paired_ratio(high, other, 0)
    alone = apart["ratio"] * np.hypot(*(bf.batch_means(x, batches=8).standard_error
                                        / x.mean() for x in (high, other)))
    assert 0.5 * alone < apart["standard_error"] < 2.0 * alone
