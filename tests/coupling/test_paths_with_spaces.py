"""A case or output folder with a space in its path (``my runs/case``) works in every
LIGGGHTS- and LAMMPS-based command (issue 24 item 8): paths in input lines are quoted
(liggghts.input_syntax.input_path)."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from tests.coupling.coupling_helpers import needs_liggghts

pytestmark = needs_liggghts
ROOT = Path(__file__).resolve().parents[2]


def _run(*arguments) -> subprocess.CompletedProcess:
    environment = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    environment.setdefault("LAMMPS_PYTHON", str(ROOT / ".venv-lammps" / "bin" / "python"))
    return subprocess.run([sys.executable, "-m", *map(str, arguments)], capture_output=True,
                          text=True, cwd=ROOT, timeout=600, env=environment)


def test_coupling_run_and_liggghts_in_a_folder_with_a_space(tmp_path):
    runs = tmp_path / "my runs"
    case = runs / "case one"
    shutil.copytree(ROOT / "liggghts" / "examples" / "poured_bed_gas_cooling", case)
    done = _run("coupling", "run", case, "--no-vtk", "--var", "nParticles", 40, "--var",
                "settleSteps", 100, "--var", "coolSteps", 300)
    assert done.returncode == 0, done.stderr[-2000:]
    status = json.loads((case / "pascal" / "coupling_status.json").read_text())
    assert status["status"] == "complete"
    toml = runs / "tiny case.toml"
    toml.write_text("[case]\nlength_ratio = 4\nwidth_ratio = 4\n")
    for engine in ("liggghts", "lammps"):
        out = runs / f"out {engine}"
        done = _run("liggghts", toml, "--settle", 0.1, "--average", 0.2, "--engine", engine,
                    "--out", out)
        assert done.returncode == 0, done.stderr[-2000:]
        assert (out / "result.json").is_file()


def test_a_sweep_into_a_folder_with_a_space_checkpoints_and_finishes(tmp_path):
    grid = tmp_path / "my grid.toml"
    grid.write_text('[sweep]\nname = "spaces"\nsettle_strain = 0.0\naverage_strain = 2.0\n'
                    'samples_per_strain = 2.0\nengine = "walls"\ncheckpoint_steps = 200\n'
                    '[sweep.base]\nlength_ratio = 4\nwidth_ratio = 4\n'
                    'shear_rate_dimensionless = 0.1\n[sweep.grid]\nbiot = [1e-4]\n')
    out = tmp_path / "sweep out"
    done = _run("coupling.sweep", grid, "--out", out, "--workers", "1")
    assert done.returncode == 0, done.stderr[-2000:]
    assert len(list((out / "points").glob("*.json"))) == 1
