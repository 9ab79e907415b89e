"""The ./Allrun sheared_bed stage end to end on a tiny plan (charts, JSON, Markdown)."""
import json

import pytest

from liggghts import stage
from pyutils.allrun import StageContext

from liggghts_decks import needs_liggghts

pytestmark = [pytest.mark.liggghts, needs_liggghts]


def test_stage_writes_results_charts_and_a_section(tmp_path, monkeypatch):
    monkeypatch.setattr(stage, "_plan", lambda full: (4, [
        ("fig5_low_biot", "liggghts", 1e-1, 1.0, 5.0),
        ("fig6_high_biot", "liggghts", 1e-1, 1.0, 5.0)]))
    monkeypatch.setattr(stage, "lammps_available", lambda: False)
    context = StageContext("sheared_bed", tmp_path / "sheared_bed", tmp_path, False)
    context.directory.mkdir()
    section = stage.run(context)
    assert "| fig5_low_biot_liggghts_gd0.1 | 343 | 0.1 |" in section
    assert "![fig6_high_biot](sheared_bed/fig6_high_biot_profile.png)" in section
    for name in ("fig5_low_biot_profile.png", "fig6_high_biot_profile.png",
                 "velocity_profiles.png"):
        assert (context.directory / name).stat().st_size > 10_000
    result = json.loads((context.directory / "fig5_low_biot_liggghts_gd0.1.json").read_text())
    assert result["case"]["peclet"] == 0.01 and result["samples"] == 10
    assert result["energy_balance_b"]["closed"]
    # low Bi: the bed conducts, and the volume-averaged flux matches the ledger's to 25 %
    assert result["total_flux"]["mean"] == pytest.approx(result["boundary_flux"], rel=0.25)
    # reuse: a second call with SHEARED_BED_REUSE=1 does not run LIGGGHTS again
    monkeypatch.setenv("SHEARED_BED_REUSE", "1")
    monkeypatch.setattr(stage, "measure_point", lambda *a, **k: pytest.fail("re-ran"))
    assert stage.run(context).count("| fig") >= 4
