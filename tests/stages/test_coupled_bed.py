"""The coupled_bed stage's parts on tiny runs (the real LIGGGHTS; pictures in a child process)."""
import json

import pytest

from coupling_helpers import needs_liggghts
from coupling.recommend import coupling_interval
from liggghts.case import ShearedBedCase
from stages import coupled_bed as stage
from stages.allrun import STAGES, StageContext

pytestmark = [pytest.mark.liggghts, needs_liggghts]


@pytest.fixture
def context(tmp_path):
    directory = tmp_path / "coupled_bed"
    directory.mkdir()
    return StageContext("coupled_bed", directory, tmp_path, False)


def test_stage_is_registered():
    assert STAGES["coupled_bed"] == "stages.coupled_bed"


def test_figure8_pictures_and_vtk(context, monkeypatch):
    monkeypatch.setattr(stage, "FIGURE8_POINTS", ((100.0, 25.0),))
    lines, data = stage.figure8(context, lateral=4, strain=2.0)
    key = "fig8_Pe100_Bi25"
    assert (context.directory / f"{key}.png").stat().st_size > 20_000
    assert (context.directory / f"{key}.vtu").exists()
    assert data[key]["max_abs_surface_minus_mean_K"] > 1.0  # gradients at Pe = 100, Bi = 25
    assert abs(data[key]["ledger"]["relative_residual"]) < 1e-9
    assert any(line.startswith("| 100 | 25 |") for line in lines)


def test_coupling_interval_error_grows_with_n_on_the_same_trajectory(context, monkeypatch):
    monkeypatch.setattr(stage, "COUPLING_INTERVALS", (1, 5, 25))
    lines, table = stage.coupling_interval_error(context, strain=0.5)
    assert all(row["trajectory_max_difference_dp"] == 0.0 for row in table.values())
    assert table[1]["rms_mean_temperature_error"] == 0.0
    assert 0 < table[5]["rms_mean_temperature_error"] < table[25]["rms_mean_temperature_error"]
    assert table[25]["rms_mean_temperature_error"] < 1e-2
    stored = json.loads((context.directory / "coupling_interval.json").read_text())
    assert set(stored["by_interval"]) == {"1", "5", "25"}


def test_lumped_and_radial_particles_differ_only_at_high_pe_and_bi(context):
    lines, rows = stage.lumped_versus_radial(context, points=[(0.01, 25.0), (100.0, 25.0)],
                                             strain=4.0)
    low, high = rows
    assert abs(low["conductive_difference"]) < 1e-3
    assert abs(high["conductive_difference"]) > 0.05


def test_the_lees_edwards_interval_chart_marks_where_the_rule_fails(context):
    """The measured rows (coupling/lees_edwards_interval_reference.json) drawn per gamma_dot,
    the rule's interval per state judged against 1e-3: it holds at Pe >= 1 and low Bi, fails
    at Pe = 0.01 with Bi >= 1 at gamma_dot = 1e-4."""
    lines, data = stage.lees_edwards_interval(context)
    assert (context.directory / "coupling_interval_lees_edwards.png").stat().st_size > 20_000
    judged = {(row["shear_rate"], row["peclet"], row["biot"]): row["passes"]
              for row in data["rows"]}
    assert judged[(1e-2, 100.0, 1e-4)] and judged[(1e-4, 0.01, 1e-4)]
    assert not judged[(1e-4, 0.01, 25.0)] and not judged[(1e-4, 0.01, 5.0)]
    assert 0 < data["failed"] < len(data["rows"])
    assert any("| 0.0001 | 0.01 | 25 | 12 |" in line and "**no**" in line for line in lines)
    # the rule with its exchange-time limit, on 10 states of scenes it was not read from
    checked = data["validation"]
    assert len(checked) == 10 and {row["shear_rate"] for row in checked} == {1e-3, 1e-4}
    assert all(row["mean_error"] <= 1e-3 for row in checked)  # measured <= 2.3e-4
    assert any("it holds for 10 of 10 states" in line for line in lines)
    for row in checked:  # the stored n is the rule's (lowered to a divisor of 1,200 steps)
        case = ShearedBedCase(length_ratio=8, width_ratio=8, peclet=row["peclet"],
                              biot=row["biot"], volume_fraction=row["volume_fraction"],
                              shear_rate_dimensionless=row["shear_rate"])
        assert row["interval"] <= coupling_interval(case) < 1.1 * row["interval"] + 1
