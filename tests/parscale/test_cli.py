"""``python -m parscale run``: the ParScale example through a real subprocess, the native
outputs, and bad input (non-zero exit, the field named, nothing written)."""
import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import parscale
from parscale import cli
from parscale.case import Case
from pyutils.analytical import sphere_cooling_theta

EXAMPLES = Path(parscale.__file__).parent / "examples"
PARSCALE_EXAMPLE = EXAMPLES / "parscale_public_sphere"
NATIVE_EXAMPLE = EXAMPLES / "sphere_cooling.toml"
REPOSITORY = Path(parscale.__file__).parent.parent
NODES = 25


def crank_surface(time):
    """Crank's series for the Table 6 case, surface temperature [K]."""
    radius, conductivity, density, heat_capacity, alpha = 5e-3, 1.0, 1000.0, 300.0, 100.0
    fourier = conductivity / (density * heat_capacity) * time / radius**2
    return 300.0 + 500.0 * float(sphere_cooling_theta(1.0, fourier, 2 * alpha * radius))


def run_module(*arguments, cwd=None):
    return subprocess.run([sys.executable, "-m", "parscale", *map(str, arguments)],
                          capture_output=True, text=True, timeout=120, cwd=cwd or REPOSITORY)


def files_under(path):
    return sorted(p.relative_to(path).as_posix() for p in Path(path).rglob("*") if p.is_file())


def test_parscale_example_runs_via_the_module_and_matches_crank(tmp_path):
    output = tmp_path / "out"
    completed = run_module("run", PARSCALE_EXAMPLE, "--output", output)
    assert completed.returncode == 0, completed.stderr
    assert "progress:  50 %" in completed.stdout
    surface = json.loads((output / "2.000000" / "heat.json").read_text())["data"]["1"][NODES - 1]
    assert abs(crank_surface(2.0) - 614.053) < 5e-4
    assert abs(surface - crank_surface(2.0)) < 0.01  # Crank series 614.053 K
    assert abs(surface - 614.053) < 0.01
    # ParScale's layout (src/input.cpp): one folder per output time named "%.6f", at the exact
    # times, holding id.json, heat.json (the shape of the input's 0/heat.json) and heatAv.json,
    # each with "name", "time" (QString::setNum(t, 'g', 5)) and "data"; nothing else
    folders = sorted((p.name for p in output.iterdir() if p.is_dir()), key=float)
    assert folders == [f"{k}.000000" for k in range(1, 11)]
    source = json.loads((PARSCALE_EXAMPLE / "0" / "heat.json").read_text())
    for name in folders:
        assert sorted(p.name for p in (output / name).iterdir()) == ["heat.json", "heatAv.json",
                                                                    "id.json"]
        written = json.loads((output / name / "heat.json").read_text())
        assert set(written) == {"name", "time", "data"} and written["name"] == source["name"]
        assert written["time"] == f"{float(name):g}"
        assert json.loads((output / name / "id.json").read_text())["data"] == {"1": [1]}
        assert written["data"].keys() == source["data"].keys()
        for key in source["data"]:
            assert len(written["data"][key]) == len(source["data"][key])
            assert written["data"][key][-1] == source["data"][key][-1]
    # the paper's other times, surface vs Crank
    for time in (5, 8, 10):
        value = json.loads((output / f"{time:.6f}" / "heat.json").read_text())["data"]["1"][-2]
        assert abs(value - crank_surface(time)) < 0.01
    assert (output / "heat.vol_avg").is_file() and not (output / "parscale_case.json").exists()
    assert sorted(p.name for p in output.iterdir() if not p.is_dir()) == [
        ".parscale_output.json", "heat.vol_avg"]


def test_parscale_output_goes_into_the_case_folder_by_default(tmp_path):
    folder = tmp_path / "case"
    shutil.copytree(PARSCALE_EXAMPLE, folder)
    before = {name: (folder / "0" / name).read_bytes() for name in ("heat.json", "radius.json")}
    assert cli.main(["run", str(folder), "--quiet"]) == 0
    assert (folder / "2.000000" / "heat.json").is_file()
    assert (folder / "10.000000" / "heat.json").is_file()
    assert {name: (folder / "0" / name).read_bytes() for name in before} == before
    # the in.file path itself is accepted too
    assert cli.main(["run", str(folder / "in.file"), "-q", "-o", str(tmp_path / "again")]) == 0


def test_a_parscale_input_file_by_any_name(tmp_path, capsys):
    """Issue 24 item 14: ParScale reads its input from stdin, so its own verification case
    names it in.file_convective: DIR/in.ANYTHING, the folder with its one in.* file, and
    --input NAME all run it, with the same profiles as in.file."""
    reference = tmp_path / "reference"
    shutil.copytree(PARSCALE_EXAMPLE, reference)
    assert cli.main(["run", str(reference), "-q"]) == 0
    folder = tmp_path / "case"
    shutil.copytree(PARSCALE_EXAMPLE, folder)
    (folder / "in.file").rename(folder / "in.file_convective")
    assert cli.main(["run", str(folder / "in.file_convective"), "-q"]) == 0
    assert (folder / "10.000000" / "heat.json").read_bytes() == \
        (reference / "10.000000" / "heat.json").read_bytes()
    assert cli.main(["run", str(folder), "-q", "--overwrite"]) == 0  # its one in.* file
    assert cli.main(["run", str(folder), "-q", "--overwrite", "--input",
                     "in.file_convective"]) == 0
    capsys.readouterr()
    assert cli.main(["run", str(folder), "-q", "--input", "in.other"]) == 2
    assert "--input" in capsys.readouterr().err


def test_native_example_writes_csv_and_json_with_the_case_echoed(tmp_path, capsys):
    output = tmp_path / "native"
    assert cli.main(["run", str(NATIVE_EXAMPLE), "--output", str(output)]) == 0
    printed = capsys.readouterr().out
    assert printed.count("progress:") == 10 and "done: 2000 steps" in printed
    assert files_under(output) == [".parscale_output.json", "profiles.csv", "profiles.npy",
                                   "result.json", "series.csv", "surface.csv", "surface.npy"]
    profiles = np.load(output / "profiles.npy")
    assert profiles.shape == (4, NODES, 1)
    assert abs(profiles[0, -1, 0] - crank_surface(2.0)) < 1e-3
    assert np.load(output / "surface.npy").shape == (4, 1)
    document = json.loads((output / "result.json").read_text())
    assert document["case"] == Case.load(NATIVE_EXAMPLE).to_dict()
    assert document["profiles"]["times"] == [2.0, 5.0, 8.0, 10.0]
    assert document["profiles"]["file"] == "profiles.npy"
    assert document["profiles"]["csv"] == "profiles.csv"
    assert document["heat_balance"]["max_abs_difference"] < 1e-9
    with (output / "profiles.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == 4 * NODES
    surface_row = [r for r in rows if float(r["time_s"]) == 2.0 and r["node"] == str(NODES - 1)][0]
    assert float(surface_row["radius_m"]) == pytest.approx(5e-3)
    assert float(surface_row["temperature_K"]) == pytest.approx(profiles[0, -1, 0], rel=1e-14)
    with (output / "surface.csv").open() as stream:
        surface = list(csv.DictReader(stream))
    assert [float(r["time_s"]) for r in surface] == [2.0, 5.0, 8.0, 10.0]
    assert all(float(r["surface_heat_rate_W"]) < 0 for r in surface)  # cooling
    with (output / "series.csv").open() as stream:
        series = list(csv.DictReader(stream))
    assert float(series[0]["time_s"]) == 0.0 and float(series[0]["mean_temperature_K"]) == \
        pytest.approx(800.0)
    assert float(series[-1]["time_s"]) == 10.0
    assert len(series) == len(document["series"]["times"])
    assert document["series"]["mean_temperature"][0] == [pytest.approx(800.0)]


def test_native_default_output_folder_and_json_case(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    case = Case.load(NATIVE_EXAMPLE).replace(integrator="exponential", time_step=0.5)
    path = tmp_path / "cooling.json"
    path.write_text(json.dumps(case.to_dict()))
    assert cli.main(["run", str(path), "-q"]) == 0
    assert files_under(tmp_path / "cooling_output") == [
        ".parscale_output.json", "profiles.csv", "profiles.npy", "result.json", "series.csv",
        "surface.csv", "surface.npy"]


# ---------------------------------------------------------------------- bad input
NATIVE_BAD = [  # (TOML text replaced, replacement, field named)
    ("radius = 5e-3", "radius = 0.0", "particles.radius"),
    ("radius = 5e-3", "radius = -5e-3", "particles.radius"),
    ("nodes = 25", "nodes = 2", "grid.nodes"),
    ("density = 1000.0", "", "particles.density"),
    ("conductivity = 1.0", "conductivity = nan", "particles.conductivity"),
    ("radius = 5e-3", "radius = [5e-3, 4e-3]", "particles.radius"),  # 2 values, 1 particle
    ('scheme = "compact4"', 'scheme = "weno"', "grid.scheme"),
    ('name = "bdf2"', 'name = "rk45"', "integrator.name"),
    ('boundary = "convective"', 'boundary = "dirichlet"', "surface.boundary"),
    ('boundary = "convective"', 'boundary = "periodic"', "surface.boundary"),
    ("end_time = 10.0", "end_time = 10.0\ncolour = 'red'", "colour"),
    ("output_times = [2.0, 5.0, 8.0, 10.0]", "output_times = [2.0, 12.0]", "output_times"),
    ("heat_transfer_coefficient = 100.0", "heat_transfer_coefficient = -100.0",
     "surface.heat_transfer_coefficient"),
]


@pytest.mark.parametrize("old, new, field", NATIVE_BAD, ids=[n[:30] for _, n, _ in NATIVE_BAD])
def test_bad_native_case_exits_2_names_the_field_and_writes_nothing(tmp_path, capsys, old,
                                                                    new, field):
    text = NATIVE_EXAMPLE.read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    output = tmp_path / "out"
    assert cli.main(["run", str(path), "--output", str(output)]) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith(f"error: {field}"), captured.err
    assert "progress" not in captured.out
    assert not output.exists()


PARSCALE_BAD = [  # (file, text replaced, replacement, field fragment)
    ("in.file", "nGridPoints 25", "nGridPoints 2", "nGridPoints"),
    ("in.file", "BC1 2", "BC1 5", "BC1"),
    ("in.file", "BC1 2", "BC1 1", "BC1"),
    ("in.file", "model propertiesThermo heatCapacity_solid", "", "heatCapacity_solid"),
    ("in.file", "control run 10", "control run 10\nunknown_command 3", "unknown_command"),
    ("0/radius.json", "5e-3", "0", "0/radius.json"),
    ("0/radius.json", "5e-3", "-5e-3", "0/radius.json"),
    ("0/heat.json", "[800,", "[", "0/heat.json"),
    ("0/heat.json", "[800,", "[NaN,", "0/heat.json"),
    ("settings/model_heatDensity_solid.json", '"const"', '"table"', "model_heatDensity_solid"),
]


@pytest.mark.parametrize("relative, old, new, field", PARSCALE_BAD,
                         ids=[f"{r}:{n}"[:40] for r, _, n, _ in PARSCALE_BAD])
def test_bad_parscale_case_exits_2_names_the_field_and_writes_nothing(tmp_path, capsys, relative,
                                                                      old, new, field):
    folder = tmp_path / "case"
    shutil.copytree(PARSCALE_EXAMPLE, folder)
    path = folder / relative
    assert old in path.read_text()
    path.write_text(path.read_text().replace(old, new, 1))
    before = files_under(folder)
    assert cli.main(["run", str(folder)]) == 2
    error = capsys.readouterr().err
    assert error.startswith("error: ") and field in error.splitlines()[0], error
    assert files_under(folder) == before  # nothing written into the case folder


def test_bad_parscale_case_through_the_module(tmp_path):
    folder = tmp_path / "case"
    shutil.copytree(PARSCALE_EXAMPLE, folder)
    path = folder / "in.file"
    path.write_text(path.read_text().replace("BC1 2", "BC1 9"))
    completed = run_module("run", folder, "--output", tmp_path / "out")
    assert completed.returncode == 2
    assert completed.stderr.startswith("error: in.file:") and "BC1" in completed.stderr
    assert "allowed" in completed.stderr
    assert not (tmp_path / "out").exists()


def test_unstable_integrator_stops_with_its_limit_and_writes_nothing(tmp_path, capsys):
    text = NATIVE_EXAMPLE.read_text().replace('name = "bdf2"', 'name = "explicit_euler"')
    path = tmp_path / "unstable.toml"
    path.write_text(text.replace("time_step = 0.005", "time_step = 0.5"))
    assert cli.main(["run", str(path), "-o", str(tmp_path / "out")]) == 1
    assert "stability limit" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("make, words", [
    (lambda tmp: tmp / "missing.toml", "no such case file"),
    (lambda tmp: tmp, "not a ParScale case"),
    (lambda tmp: (tmp / "case.yaml").write_text("a: 1") and tmp / "case.yaml",
     "allowed: .toml, .json"),
])
def test_unusable_case_paths(tmp_path, capsys, make, words):
    assert cli.main(["run", str(make(tmp_path))]) == 2
    assert words in capsys.readouterr().err


def test_usage_errors_and_the_recommend_stub(capsys, monkeypatch):
    assert cli.main([]) == 2
    assert cli.main(["run"]) == 2
    assert cli.main(["run", str(NATIVE_EXAMPLE), "--integrator", "rk4"]) == 2
    real_find_spec = cli.importlib.util.find_spec
    monkeypatch.setattr(cli.importlib.util, "find_spec",
                        lambda name, *a: None if name == "parscale.recommend"
                        else real_find_spec(name, *a))
    capsys.readouterr()
    assert cli.main(["recommend", "--biot", "1"]) == 1
    assert "not available" in capsys.readouterr().err
    monkeypatch.undo()
    if real_find_spec("parscale.recommend") is not None:  # handed over, options unparsed
        assert cli.main(["recommend", "--help"]) == 0
        assert "--biot" in capsys.readouterr().out


def test_a_grid_too_large_for_memory_is_refused_by_its_field(tmp_path, capsys):
    """Issue 24 item 6: nodes = 1e8 allocated a nodes^2 matrix (MemoryError traceback): the
    estimate counts the grid's operators and names grid.nodes, before anything is written."""
    case = tmp_path / "big.toml"
    case.write_text(NATIVE_EXAMPLE.read_text().replace("nodes = 25", "nodes = 100000000"))
    assert cli.main(["run", str(case), "-q", "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "grid.nodes" in err and "GiB are available" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
