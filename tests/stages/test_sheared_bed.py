"""The ./Allrun sheared_bed stage end to end on a tiny plan (charts, JSON, Markdown)."""
import json

import pytest

from stages import sheared_bed as stage
from stages.allrun import StageContext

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
    monkeypatch.setattr(stage, "measure_lumped_point", lambda *a, **k: pytest.fail("re-ran"))
    assert stage.run(context).count("| fig") >= 4


def test_rate_study_starts_from_a_stored_profile_and_reports(tmp_path):
    """liggghts.rate_study: region B starts from a stored mean profile (here a made-up cubic
    one), the run is sampled from the start, and the stage's gamma_dot section compares
    the stored runs in quick mode without running anything."""
    import numpy as np

    from liggghts.case import ShearedBedCase
    from liggghts.rate_study import run_from_profile, window_profiles

    case = ShearedBedCase(length_ratio=4, width_ratio=4, peclet=1.0, biot=1e-4)  # slow relaxation
    y_star = np.linspace(0.5, 12.5, 13)
    start = {"case": case.to_dict(),
             "profile": {"y_star": y_star.tolist(),
                         "theta": (40.0 * ((y_star - 6.5) / 6.5) ** 3).tolist()}}
    folder = tmp_path / "sheared_bed" / "rate_study"
    out = run_from_profile(case, tmp_path / "run", start, strain=5.0, wall_budget=60.0,
                           out_json=folder / "fig5_low_biot_liggghts_gd0.1.json")
    assert len(out["profile_series"]) == 10 and out["samples"] == 10
    # after half a strain unit the bed still carries the cubic start, not the linear default
    first = np.array(out["profile_series"][0])
    assert abs(first[3] - 40.0 * (-3 / 6.5) ** 3) < 4.0
    assert len(window_profiles(out, 2)) == 2
    other = json.loads(json.dumps(out))
    other["case"]["shear_rate_dimensionless"] = 0.01
    (folder / "fig5_low_biot_liggghts_gd0.01.json").write_text(json.dumps(other))
    context = StageContext("sheared_bed", tmp_path / "sheared_bed", tmp_path, False)
    lines = "\n".join(stage._rate_report(context, stage._rate_study(context, {})))
    assert "| fig5_low_biot | 0.1 vs 0.01 |" in lines and "settling at 1e-3" not in lines
    assert (context.directory / "rate_study_profiles.png").stat().st_size > 10_000
    # a run continued from its end profile (*_cont.json) is read as one run on one strain axis
    (folder / "fig5_low_biot_liggghts_gd0.1_cont.json").write_text(json.dumps(out))
    merged = stage._rate_study(context, {})["fig5_low_biot"][0.1]
    assert len(merged["profile_series"]) == 20 and merged["steps"] == 2 * out["steps"]
    strain = np.asarray(merged["strain_all"])
    assert np.all(np.diff(strain) > 0) and strain[-1] == 2 * out["strain_all"][-1]
    assert "[" in "\n".join(stage._rate_report(context, {"fig5_low_biot": {0.1: merged}}))


def test_full_mode_runs_the_rate_study_from_the_softer_profile(tmp_path, monkeypatch):
    """Full mode: the 1e-3 run is started from this run's 1e-2 result and all three gamma_dots
    land in rate_study/ (the 1e-3 run itself is replaced by a stand-in here: 2.4e6 steps)."""
    monkeypatch.setattr(stage, "_plan", lambda full: (4, [
        ("fig5_low_biot", "liggghts", 1e-1, 1.0, 4.0),
        ("fig5_low_biot", "liggghts", 1e-2, 0.5, 4.0)]))
    monkeypatch.setattr(stage, "lammps_available", lambda: False)
    calls = []

    def stand_in(case, directory, start, *, strain, wall_budget, out_json, extra):
        calls.append((case.shear_rate_dimensionless, start["case"]["shear_rate_dimensionless"]))
        result = json.loads(json.dumps(start))
        result["case"] = case.to_dict()
        result.update(extra)
        out_json.write_text(json.dumps(result))
        return result

    monkeypatch.setattr(stage, "run_from_profile", stand_in)  # the stage's name for it
    context = StageContext("sheared_bed", tmp_path / "sheared_bed", tmp_path, True)
    context.directory.mkdir()
    section = stage.run(context)
    assert calls == [(1e-3, 1e-2)]
    assert sorted(p.name for p in (context.directory / "rate_study").glob("*.json")) == [
        "fig5_low_biot_liggghts_gd0.001.json", "fig5_low_biot_liggghts_gd0.01.json",
        "fig5_low_biot_liggghts_gd0.1.json"]
    assert "| fig5_low_biot | 0.01 vs 0.001 | 0.00 | +0.00 | 0.0 | 0.0 |" in section
    assert not (context.directory / "fig6_high_biot_profile.png").exists()  # no run, no picture
    assert "fig6_high_biot_profile" not in section
