"""The coupled bed on 1 and 2 MPI ranks: atoms migrate between ranks, profiles follow by id."""
import os
import shutil

import numpy as np
import pytest
from mpi_launch import run_mpi_script

from coupling_helpers import HERE, needs_liggghts

pytestmark = [pytest.mark.liggghts, needs_liggghts,
              pytest.mark.skipif(shutil.which("mpirun") is None, reason="no mpirun")]


STEPS = int(os.environ.get('MPI_STEPS', 100))


def _run(ranks, folder, steps):
    return run_mpi_script(ranks, HERE / "mpi_coupled.py", folder, steps)


def test_two_ranks_give_the_one_rank_profiles(tmp_path):
    """60 steps: the trajectories have not diverged yet, so the surface temperatures and radial
    profiles by id must agree to round-off when atoms live on, and move between, two ranks."""
    one = _run(1, tmp_path / "one", STEPS)
    two = _run(2, tmp_path / "two", STEPS)
    assert len(two["local_counts"]) == 2 and min(two["local_counts"]) > 50
    assert min(two["map_rebuilds"]) >= 10  # atoms crossed between the ranks (measured 17)
    for name in ("positions", "surface", "profiles"):
        first = np.load(tmp_path / "one" / f"{name}.npy")
        second = np.load(tmp_path / "two" / f"{name}.npy")
        assert np.max(np.abs(first - second)) < 1e-9, name
    for ledger in (one["ledger"], two["ledger"]):
        assert abs(ledger["residual"]) < 1e-10 * abs(ledger["from_top"])
    assert two["ledger"]["from_fluid"] == pytest.approx(one["ledger"]["from_fluid"], rel=1e-10)
