"""Case folders: the generator never deletes a folder it did not make, and a failing manual
``./Allrun`` leaves none of the previous run's results (real OpenFOAM: blockMesh fails)."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from pyutils import openfoam, sphere_cht
from pyutils.io import STAMP

ROOT = Path(__file__).resolve().parents[2]
needs_openfoam = pytest.mark.skipif(not openfoam.available(), reason="OpenFOAM not installed")


def _cli(*arguments, cwd=ROOT):
    import os

    env = dict(os.environ, PYTHONPATH=str(ROOT))  # this checkout's code from any folder
    return subprocess.run([sys.executable, "-m", "pyutils.sphere_cht", *map(str, arguments)],
                          cwd=cwd, capture_output=True, text=True, timeout=120, env=env)


def test_generator_refuses_a_folder_it_did_not_make(tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    (work / "notes.txt").write_text("a year of notes")
    for extra in ([], ["--force"]):
        done = _cli(work, "--reynolds", "10", *extra)
        assert done.returncode == 2 and "Traceback" not in done.stderr
        assert f"{work} is not empty and was not made by this project" in done.stderr
    assert [p.name for p in work.iterdir()] == ["notes.txt"]
    done = _cli(".", "--reynolds", "10", cwd=work)  # the current folder is not emptied
    assert done.returncode == 2 and (work / "notes.txt").read_text() == "a year of notes"
    with pytest.raises(ValueError, match="not made by this project"):
        sphere_cht.generate_case(sphere_cht.SphereChtParameters(), work)


def test_generator_replaces_only_its_own_case_and_only_with_force(tmp_path):
    case = tmp_path / "re10"
    assert _cli(case, "--reynolds", "10").returncode == 0
    assert (case / STAMP).is_file() and (case / "parameters.json").is_file()
    (case / "stale.txt").write_text("from the first run")
    again = _cli(case, "--reynolds", "20")
    assert again.returncode == 2 and "--force" in again.stderr
    assert json.loads((case / "parameters.json").read_text())["parameters"]["reynolds"] == 10
    assert _cli(case, "--reynolds", "20", "--force").returncode == 0
    assert json.loads((case / "parameters.json").read_text())["parameters"]["reynolds"] == 20
    assert not (case / "stale.txt").exists()
    bad = _cli(tmp_path / "x", "--reynolds", "1e4")
    assert bad.returncode == 2 and "reynolds = 10000 is outside the allowed range [0.1, 300]" in bad.stderr
    assert _cli(tmp_path / "x", "--reyn", "10").returncode == 2  # no abbreviations
    assert not (tmp_path / "x").exists()


@needs_openfoam
def test_a_failing_manual_allrun_leaves_no_earlier_results(tmp_path):
    case = sphere_cht.generate_case(sphere_cht.SphereChtParameters(), tmp_path / "case")
    (case / "results.json").write_text('{"steady_nusselt": {"nusselt": 3.3}}')
    for folder in (case / "0.25" / "solid", case / "flow" / "57"):
        folder.mkdir(parents=True)
        (folder / "T").write_text("old field")
    (case / "log.chtMultiRegionFoam").write_text("Time = 0.25\nEnd\n")
    (case / "system" / "blockMeshDict").write_text("FoamFile { version 2.0; }\nvertices (;\n")
    done = subprocess.run(["./Allrun"], cwd=case, env=openfoam.environment(),
                          capture_output=True, text=True, timeout=120)
    assert done.returncode != 0 and "step failed: blockMesh" in done.stderr
    assert not (case / "results.json").exists()
    assert not (case / "0.25").exists() and not (case / "flow" / "57").exists()
    assert not (case / "log.chtMultiRegionFoam").exists()
    assert (case / "log.blockMesh").exists()  # the failing run's own log stays


@needs_openfoam
def test_a_failing_manual_allrun_of_the_fluid_column_leaves_no_earlier_results(tmp_path):
    import numpy as np

    from coupling.fluid import FluidColumn
    from coupling.openfoam_fluid import write_case

    column = FluidColumn(bottom=0.0, top=6.0, cells=6, cross_section=9.0, particle_diameter=1.0,
                         initial_temperature=300.0, boundary="adiabatic", voidage=0.4,
                         density=1.0, heat_capacity=0.01, conductivity=0.05, viscosity=3.5)
    case = write_case(column, np.zeros(6), np.zeros(6), tmp_path / "column", time_step=0.01,
                      intervals=2)
    assert (case / STAMP).is_file()
    assert subprocess.run(["./Allrun"], cwd=case, env=openfoam.environment(),
                          capture_output=True).returncode == 0
    assert (case / "0.02" / "T").is_file()
    (case / "system" / "blockMeshDict").write_text("FoamFile { version 2.0; }\nvertices (;\n")
    done = subprocess.run(["./Allrun"], cwd=case, env=openfoam.environment(),
                          capture_output=True, text=True, timeout=120)
    assert done.returncode != 0 and "step failed: blockMesh" in done.stderr
    assert not (case / "0.02").exists() and not (case / "log.scalarTransportFoam").exists()


@needs_openfoam
def test_run_allrun_reports_progress_while_the_case_runs(tmp_path):
    """What ``sphere_cht --run`` prints during its long phase (every 15 s there; here every
    0.05 s on the short fluid-column case)."""
    import numpy as np

    from coupling.fluid import FluidColumn
    from coupling.openfoam_fluid import write_case

    column = FluidColumn(bottom=0.0, top=6.0, cells=6, cross_section=9.0, particle_diameter=1.0,
                         initial_temperature=300.0, boundary="adiabatic", voidage=0.4,
                         density=1.0, heat_capacity=0.01, conductivity=0.05, viscosity=3.5)
    case = write_case(column, np.zeros(6), np.zeros(6), tmp_path / "column", time_step=0.01,
                      intervals=50)
    lines = []
    openfoam.run_allrun(case, progress=lines.append, progress_interval=0.05)
    assert lines and all(line.startswith("column: ") for line in lines)
    assert any(step in line for line in lines for step in ("blockMesh", "topoSet",
                                                           "scalarTransportFoam"))
    assert any((folder / "T").is_file() for folder in case.glob("0.5*"))  # (0.50000000000000022)


def test_a_case_generated_before_the_stamps_is_still_replaced(tmp_path):
    case = sphere_cht.generate_case(sphere_cht.SphereChtParameters(), tmp_path / "old")
    (case / STAMP).unlink()  # as generated by earlier versions (.tools and parameters.json)
    sphere_cht.generate_case(sphere_cht.SphereChtParameters(reynolds=20), case)
    assert json.loads((case / "parameters.json").read_text())["parameters"]["reynolds"] == 20


def test_a_bad_process_count_is_refused_by_its_own_name_before_anything_is_written(tmp_path):
    """Issue 24 item 13: ``--run -np 0`` wrote the case first and named the field nprocs."""
    done = _cli(tmp_path / "case", "--run", "-np", "0")
    assert done.returncode == 2 and "-np = 0 is outside the allowed range" in done.stderr
    assert "nprocs" not in done.stderr and not (tmp_path / "case").exists()


def test_a_generated_case_takes_the_umasks_modes(tmp_path):
    """Issue 24 item 11: under umask 077 the template's 644/755 modes must not leak out."""
    import os
    import stat

    done = subprocess.run([sys.executable, "-c", "import os, sys; os.umask(0o077); "
                           "from pyutils.sphere_cht.cli import main; "
                           f"sys.exit(main([{str(tmp_path / 'case')!r}]))"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    modes = {path.relative_to(tmp_path).as_posix(): stat.S_IMODE(path.stat().st_mode)
             for path in (tmp_path / "case").rglob("*")}
    assert modes and all(mode & 0o077 == 0 for mode in modes.values()), modes
    assert stat.S_IMODE(os.stat(tmp_path / "case" / "Allrun").st_mode) == 0o700
