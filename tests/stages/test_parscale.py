"""The parscale Allrun stage: its fast sections run and write the numbers they claim."""
import json
from pathlib import Path

import pytest

from stages import parscale as stage
from stages.allrun import StageContext


@pytest.fixture
def context(tmp_path):
    directory = tmp_path / "parscale"
    directory.mkdir()
    return StageContext("parscale", directory, tmp_path, full=False)


def test_verification_section(context):
    text, at25 = stage.verification(context)
    data = json.loads(Path(context.directory / "verification_nodes.json").read_text())
    assert at25["compact4"] < 1e-6 < at25["cds"] < 1e-5 < at25["fv"]
    assert data["observed_order"]["compact4"] == pytest.approx(4, abs=0.3)
    assert (context.directory / "verification_nodes.png").stat().st_size > 10_000
    assert "parscale/verification_nodes.png" in text


def test_stability_section_measures_the_theoretical_limit(context):
    stage.stability(context)
    data = json.loads(Path(context.directory / "stability.json").read_text())
    for row in data["explicit"]:
        assert row["measured_time_step"] == pytest.approx(row["theory_time_step"], rel=0.01)
    ringing = {(r["integrator"], r["multiple_of_explicit_limit"]): r["max_overshoot_theta"]
               for r in data["implicit_at_large_steps"]}
    assert ringing[("crank_nicolson", 1000)] > 0.05  # CN rings after a step change
    assert ringing[("backward_euler", 1000)] < 1e-12  # BE is monotone


def test_benchmark_matches_accuracy_before_timing():
    from parscale import benchmark

    tolerance, bdf2_error, cvode_error = benchmark.matched_tolerance(10)
    assert cvode_error <= 1.05 * bdf2_error
    assert 1e-9 <= tolerance <= 1e-4
    rows = benchmark.run(counts=(200,), node_counts=(10,), progress=lambda message: None)
    assert rows[0]["cvode_per_particle_step_s"] > 0 and rows[0]["bdf2_step_s"] > 0
