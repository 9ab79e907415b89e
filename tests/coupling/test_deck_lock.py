"""No run mixes with another: a coupled case run while another run writes its output folder is
refused before LIGGGHTS starts (one line, exit code 2), and the other run's status is left as
it is. Nothing of LIGGGHTS runs here (the refusal comes first)."""
import json
import shutil
import subprocess
import sys
from pathlib import Path

from folder_lock import held_by_another_process

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "liggghts" / "examples" / "poured_bed_gas_cooling"


def test_a_case_being_run_is_refused_and_its_status_kept(tmp_path):
    case = tmp_path / "case"
    shutil.copytree(EXAMPLE, case)
    output = case / "pascal"
    status = output / "coupling_status.json"
    status.write_text(json.dumps({"status": "running", "complete": False}))
    with held_by_another_process(output, inside=True) as holder:
        done = subprocess.run([sys.executable, "-m", "coupling", "run", str(case), "--no-vtk"],
                              capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 2, done.stderr
    assert "is being written by another run now" in done.stderr
    assert f"pid {holder.pid} " in done.stderr and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert json.loads(status.read_text())["status"] == "running"  # the other run's, untouched
    assert not (output / "log.screen").exists()  # LIGGGHTS never started
