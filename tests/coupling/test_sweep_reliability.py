"""coupling.sweep's bookkeeping: damaged or tampered point files are recomputed (and named),
the summary is strict JSON, names stay inside --out, CLI errors are messages with exit code 2.

The runner here is a stand-in that returns a fixed result (the sweep's bookkeeping is pure
logic); test_sweep_and_outputs runs real points through LIGGGHTS."""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from coupling import sweep
from coupling.sweep import load_grid, run_sweep

ROOT = Path(__file__).resolve().parents[2]
GRID = """
[sweep]
name = "tiny"
settle_strain = 0.0
average_strain = 0.5

[sweep.base]
length_ratio = 4
width_ratio = 4
peclet = 1.0

[sweep.grid]
biot = [1e-4, 2.0, 3.0]
"""


def _result(value=0.5):
    return {"conductive_flux": {"mean": value, "standard_error": 0.01},
            "convective_flux": {"mean": 0.1, "standard_error": 0.01},
            "total_flux": {"mean": value + 0.1, "standard_error": 0.01},
            "energy_ledger": {"relative_residual": 1e-12},
            "profile": {"mean_temperature": [1.0, float("nan")]}}


class _Runner:
    def __init__(self):
        self.ran = []

    def __call__(self, point, directory):
        self.ran.append(point.key)
        return _result()


def _grid(tmp_path, text=GRID):
    path = tmp_path / "grid.toml"
    path.write_text(text)
    return load_grid(path)


def test_damaged_and_tampered_points_are_recomputed_and_named(tmp_path):
    _, points = _grid(tmp_path)
    out = tmp_path / "out"
    runner = _Runner()
    run_sweep(points, out, runner=runner, progress=lambda m: None)
    assert len(runner.ran) == 3
    stored = out / "points"
    first, second, third = (stored / f"{p.key}.json" for p in points)
    tampered = json.loads(first.read_text())
    tampered["result"] = {}
    first.write_text(json.dumps(tampered))
    nan = json.loads(second.read_text())
    nan["result"]["conductive_flux"]["mean"] = float("nan")
    second.write_text(json.dumps(nan))  # Python writes the NaN literal
    third.write_bytes(b"\x89PNG\x00\xff binary")
    messages, runner = [], _Runner()
    results = run_sweep(points, out, runner=runner, progress=messages.append)
    assert sorted(runner.ran) == sorted(p.key for p in points)
    text = "\n".join(messages)
    assert f"{first} is damaged (required field conductive_flux.mean is missing)" in text
    assert f"{second} is damaged (field conductive_flux.mean = nan is not finite)" in text
    assert f"{third} is damaged (not readable as JSON" in text
    assert all(results[p.key]["conductive_flux"]["mean"] == 0.5 for p in points)
    first.write_text("[1, 2]")
    messages, runner = [], _Runner()
    run_sweep(points, out, runner=runner, progress=messages.append)
    assert runner.ran == [points[0].key] and "holds a list, not a point" in messages[0]


def test_a_run_that_returns_nan_is_not_stored_as_done(tmp_path):
    _, points = _grid(tmp_path)
    with pytest.raises(RuntimeError,
                       match=r"biot 0.0001\): field conductive_flux.mean = nan is not finite"):
        run_sweep(points[:1], tmp_path / "out", progress=lambda m: None,
                  runner=lambda point, directory: _result(float("nan")))
    assert not list((tmp_path / "out" / "points").glob("*.json"))


def test_summary_is_strict_json(tmp_path):
    name, points = _grid(tmp_path)
    results = run_sweep(points, tmp_path / "out", runner=_Runner(), progress=lambda m: None)
    path = sweep.write_summary(tmp_path / "out" / f"{name}.json", name, points, results)
    text = path.read_text()
    assert "NaN" not in text
    data = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard {c}"))
    assert data["points"][0]["result"]["profile"]["mean_temperature"] == [1.0, None]


def test_time_left_is_never_negative(tmp_path):
    _, points = _grid(tmp_path)
    messages = []
    # costs whose float sum minus each cost in turn ends below zero (-2.2e-16)
    costs = {p.key: c for p, c in zip(points, (0.1, 0.3, 1.1))}
    assert sum(costs.values()) - 0.1 - 0.3 - 1.1 < 0
    original = sweep.Point.cost
    sweep.Point.cost = property(lambda self: costs[self.key])
    try:
        run_sweep(points, tmp_path / "out", runner=_Runner(), progress=messages.append)
    finally:
        sweep.Point.cost = original
    assert all("-0 s" not in m and "about -" not in m for m in messages), messages
    assert messages[-1].endswith("about 0 s left")


@pytest.mark.parametrize("name", ["../x", "/tmp/elsewhere", "a/b", ".."])
def test_names_that_leave_the_output_folder_are_refused(tmp_path, name):
    with pytest.raises(ValueError, match="must be a plain file name"):
        _grid(tmp_path, GRID.replace('name = "tiny"', f'name = "{name}"'))


def test_a_users_folder_is_not_used_as_sweep_output(tmp_path):
    _, points = _grid(tmp_path)
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    with pytest.raises(ValueError, match="not made by this project"):
        run_sweep(points, tmp_path / "mine", runner=_Runner(), progress=lambda m: None)
    assert sorted(p.name for p in (tmp_path / "mine").iterdir()) == ["notes.txt"]


def _cli(*arguments, cwd):
    return subprocess.run([sys.executable, "-m", "coupling.sweep", *map(str, arguments)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("grid, expected", [
    ("missing.toml", "cannot be read: No such file or directory"),
    ("bad.toml", "cannot be parsed"),
    ("unknown.toml", "unknown sweep field(s) speed"),
    ("binary.toml", "cannot be parsed"),
    ("escape.toml", "must be a plain file name"),
])
def test_cli_errors_are_messages_with_exit_code_2(tmp_path, grid, expected):
    (tmp_path / "bad.toml").write_text("[sweep\nname = ")
    (tmp_path / "unknown.toml").write_text(GRID.replace('name = "tiny"', 'name = "t"\nspeed = 2'))
    (tmp_path / "binary.toml").write_bytes(b"\xff\xfe\x00binary")
    (tmp_path / "escape.toml").write_text(GRID.replace('name = "tiny"', 'name = "../x"'))
    done = _cli(tmp_path / grid, "--out", tmp_path / "out", cwd=ROOT)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr and expected in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()  # refused before anything is made
    abbreviated = _cli(tmp_path / "bad.toml", "--ou", tmp_path / "out", cwd=ROOT)
    assert abbreviated.returncode == 2 and "--out" in abbreviated.stderr


def test_a_sweep_folder_from_before_the_stamps_is_resumed(tmp_path):
    _, points = _grid(tmp_path)
    out = tmp_path / "old"
    run_sweep(points, out, runner=_Runner(), progress=lambda m: None)
    (out / ".particlebed-case").unlink()
    (out / "tiny.json").write_text("{}")
    runner, messages = _Runner(), []
    run_sweep(points, out, runner=runner, progress=messages.append)
    assert runner.ran == [] and "3 already done" in messages[0]


def test_a_second_sweep_into_a_folder_being_written_is_refused(tmp_path):
    """No run mixes with another: while one sweep writes into ``out``, a second is refused
    before it runs or writes a point (API: FolderBusy; CLI: one line, exit code 2); the first
    one's points are untouched, and after it ends the folder resumes as usual."""
    from folder_lock import held_by_another_process

    from pyutils.io import FolderBusy

    name, points = _grid(tmp_path)
    out = tmp_path / "out"
    run_sweep(points[:1], out, runner=_Runner(), progress=lambda m: None)
    before = sorted(p.name for p in (out / "points").iterdir())
    (tmp_path / "grid_cli.toml").write_text(GRID)
    with held_by_another_process(out) as holder:
        runner = _Runner()
        with pytest.raises(FolderBusy, match=f"pid {holder.pid} "):
            run_sweep(points, out, runner=runner, progress=lambda m: None)
        assert runner.ran == []
        done = _cli(tmp_path / "grid_cli.toml", "--out", out, cwd=ROOT)
        assert done.returncode == 2 and "Traceback" not in done.stderr
        assert "is being written by another run now" in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in (out / "points").iterdir()) == before
    runner = _Runner()
    run_sweep(points, out, runner=runner, progress=lambda m: None)
    assert len(runner.ran) == len(points) - 1  # resumed: the first point was kept


def test_a_points_folder_or_a_point_file_of_the_wrong_kind_is_refused(tmp_path):
    """Issue 24 item 12: refused in one line (exit 2) before anything runs, not a traceback."""
    _, points = _grid(tmp_path)
    out = tmp_path / "out"
    run_sweep(points[:1], out, runner=_Runner(), progress=lambda m: None)
    (out / "points" / f"{points[1].key}.json").mkdir()
    runner = _Runner()
    with pytest.raises(ValueError, match="is not a file"):
        run_sweep(points, out, runner=runner, progress=lambda m: None)
    assert runner.ran == []
    other = tmp_path / "other"
    run_sweep(points[:1], other, runner=_Runner(), progress=lambda m: None)
    shutil.rmtree(other / "points")
    (other / "points").write_text("not a folder")
    with pytest.raises(ValueError, match="is a file, not the sweep's folder"):
        run_sweep(points, other, runner=_Runner(), progress=lambda m: None)


def test_a_sweep_begun_at_every_step_is_told_why_its_points_run_again(tmp_path):
    """Points stored coupled every DEM step (coupling_interval = 1) under a grid that now
    names no interval (the Lees-Edwards default: the scene's) are not reused (their key
    holds 1), and the sweep says how many and how to reuse them."""
    text = GRID.replace("length_ratio = 4", "length_ratio = 4\nshear_rate_dimensionless = 1e-4")
    _, every_step = _grid(tmp_path, text.replace("[sweep.base]", "[sweep.options]\n"
                                                 "coupling_interval = 1\n\n[sweep.base]"))
    out = tmp_path / "out"
    run_sweep(every_step, out, runner=_Runner(), progress=lambda m: None)
    _, points = _grid(tmp_path, text)
    assert all(point.options.coupling_interval > 1 for point in points)
    messages, runner = [], _Runner()
    run_sweep(points, out, runner=runner, progress=messages.append)
    assert len(runner.ran) == 3
    assert any("3 of the points to run are stored coupled every DEM step" in message
               and "coupling_interval = 1" in message for message in messages)
