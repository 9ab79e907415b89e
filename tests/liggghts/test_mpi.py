"""1 and 2 MPI ranks (mpi4py communicator passed to lammps_open) run the same bed."""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from liggghts_decks import needs_liggghts

pytestmark = [pytest.mark.liggghts, needs_liggghts,
              pytest.mark.skipif(shutil.which("mpirun") is None, reason="no mpirun")]

HERE = Path(__file__).parent


def _run(ranks: int, folder: Path, steps: int) -> dict:
    command = ["mpirun", "--oversubscribe", "-np", str(ranks), sys.executable,
               str(HERE / "mpi_steps.py"), str(folder), str(steps)]
    import os
    if os.geteuid() == 0:
        command.insert(1, "--allow-run-as-root")
    # a parent that already initialised MPI (another test in this process) leaves OMPI_/PMIX_
    # variables that make the child mpirun think it runs inside that job: drop them
    environment = {key: value for key, value in os.environ.items()
                   if not key.startswith(("OMPI_", "PMIX_", "PMI_", "OPAL_", "PRTE_"))}
    done = subprocess.run(["timeout", "180"] + command, capture_output=True, text=True,
                          env=environment)
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    assert done.returncode == 0 and lines, done.stdout[-2000:] + done.stderr[-2000:]
    return json.loads(lines[0][7:])


def test_two_ranks_reproduce_one_rank_step_by_step(tmp_path):
    """Over 40 steps the trajectories have not diverged yet: heat, clamps, cooling and the id
    mapping must give the same temperatures to round-off when atoms live on two ranks."""
    one = _run(1, tmp_path / "one", 40)
    two = _run(2, tmp_path / "two", 40)
    assert len(two["local_counts"]) == 2 and min(two["local_counts"]) > 50
    t1 = np.load(tmp_path / "one" / "temperatures.npy")
    t2 = np.load(tmp_path / "two" / "temperatures.npy")
    x1 = np.load(tmp_path / "one" / "positions.npy")
    x2 = np.load(tmp_path / "two" / "positions.npy")
    assert np.max(np.abs(x1 - x2)) < 1e-9
    assert np.max(np.abs(t1 - t2)) < 1e-9
    for ledger in (one["ledger"], two["ledger"]):
        assert abs(ledger["residual"]) < 1e-9 * abs(ledger["transferred"])
    assert two["ledger"]["transferred"] == pytest.approx(one["ledger"]["transferred"], rel=1e-10)
