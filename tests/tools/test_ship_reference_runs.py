"""tools/ship_reference_runs.py: finished sweep points become reference runs with their batch's
provenance; points already shipped, and points of another version of the grid, are left alone."""
from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "coupling" / "reference_runs" / "fig13_paper"


@pytest.fixture
def tool(monkeypatch, tmp_path):
    spec = importlib.util.spec_from_file_location("ship_reference_runs",
                                                  ROOT / "tools" / "ship_reference_runs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setattr(module, "REFERENCE_RUNS", tmp_path / "reference_runs")
    return module


def test_a_batch_ships_once_with_its_provenance(tool, tmp_path):
    sweeps = tmp_path / "sweeps"
    points = sweeps / "fig13_paper" / "points"
    points.mkdir(parents=True)
    stored = sorted((SHIPPED / "points").glob("*.json"))
    for path in stored[:2]:
        shutil.copyfile(path, points / path.name)
    (points / "0000000000000000.json").write_text(stored[0].read_text())  # not of this grid
    tool.ship(sweeps, commit="abc", command="sweep it", grids=("fig13_paper",))
    target = tmp_path / "reference_runs" / "fig13_paper"
    assert sorted(p.name for p in (target / "points").glob("*.json")) == \
        sorted(p.name for p in stored[:2])
    provenance = json.loads((target / "provenance.json").read_text())
    assert provenance["points"] == 2
    assert provenance["of"] == len(stored)  # the grid's points, all shipped on main
    assert provenance["batches"] == [{"commit": "abc", "command": "sweep it",
                                      "points": sorted(p.stem for p in stored[:2])}]
    assert provenance["cpu_s"] > 0
    # a second batch with one more point: the first batch's points keep their provenance
    shutil.copyfile(stored[2], points / stored[2].name)
    (target / "points" / stored[0].name).write_text('{"result": {"cpu_s": 1.0}}')
    tool.ship(sweeps, commit="def", command="again", grids=("fig13_paper",))
    provenance = json.loads((target / "provenance.json").read_text())
    assert [b["commit"] for b in provenance["batches"]] == ["abc", "def"]
    assert provenance["batches"][1]["points"] == [stored[2].stem]
    assert (target / "points" / stored[0].name).read_text() == '{"result": {"cpu_s": 1.0}}'


def test_the_command_names_a_bad_grid(tool, tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        tool.main([str(tmp_path), "--commit", "x", "--command", "y", "--grid", "fig99"])
    assert stop.value.code == 2
    assert "--grid: no coupling/grids/<name>.toml for fig99" in capsys.readouterr().err
