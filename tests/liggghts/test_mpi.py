"""1 and 2 MPI ranks (mpi4py communicator passed to lammps_open) run the same bed."""
import shutil
from pathlib import Path

import numpy as np
import pytest
from mpi_launch import run_mpi_script

from liggghts_decks import needs_liggghts

pytestmark = [pytest.mark.liggghts, needs_liggghts,
              pytest.mark.skipif(shutil.which("mpirun") is None, reason="no mpirun")]

HERE = Path(__file__).parent


def _run(ranks: int, folder: Path, steps: int) -> dict:
    return run_mpi_script(ranks, HERE / "mpi_steps.py", folder, steps)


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


def _ensemble(ranks: int, folder: Path, seeds, settle: float, average: float) -> list[dict]:
    result = run_mpi_script(ranks, HERE / "mpi_ensemble.py", folder, settle, average, *seeds,
                            timeout=120)
    assert result["ranks"] == ranks and len(result["runs"]) == len(seeds)
    return result["runs"]


#: observables of mpi_ensemble.py compared between 1 and 2 ranks
OBSERVABLES = ("flux_top", "flux_bottom", "transferred", "theta_top", "theta_bottom")


def test_one_and_two_ranks_give_the_same_averages_within_statistical_error(tmp_path):
    """Statistical equality needs independent samples (measured, liggghts/README.md):
    - the same seed at 1 and 2 ranks stays identical to round-off for several strain units
      (after 6: relative differences 1e-10; after 12: 0 to 4 % seed by seed), then diverges
      chaotically, so a same-seed pair is neither identical nor independent and no error bar
      fits it (a t statistic of round-off differences is arbitrary: -2.9 was seen);
    - the batch-means error of one short run (8 batches) underestimates the spread of its
      time average: over 8 seeds the seed-to-seed standard deviation of the averages was
      1.4-1.8 x the mean batch-means error (correlated batches, and the seed also draws the
      rough walls, a quenched disorder a time average cannot see).
    So: independent seeds per rank count (1-6 serial, 7-12 on two ranks), the same protocol,
    and Welch's t of the two ensemble means with the error from the seed-to-seed spread.
    The runs are deterministic, so the test is too (no flaky threshold crossings)."""
    settle, average = 2.0, 4.0
    one = _ensemble(1, tmp_path / "one", range(1, 7), settle, average)
    two = _ensemble(2, tmp_path / "two", range(7, 13), settle, average)
    assert all(len(run["local_counts"]) == 2 and min(run["local_counts"]) > 50 for run in two)
    report = []
    for name in OBSERVABLES:
        a = np.array([run[name] for run in one])
        b = np.array([run[name] for run in two])
        error = np.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size)
        assert error > 0
        t = (a.mean() - b.mean()) / error
        within = np.mean([run["within_error"].get(name, np.nan) for run in one]) \
            if name in one[0]["within_error"] else float("nan")
        report.append(f"{name}: 1 rank {a.mean():.3f} +- {a.std(ddof=1) / np.sqrt(a.size):.3f}, "
                      f"2 ranks {b.mean():.3f} +- {b.std(ddof=1) / np.sqrt(b.size):.3f}, "
                      f"t = {t:+.2f}; seed sd {a.std(ddof=1):.3f}, batch-means error "
                      f"{within:.3f}")
        print(report[-1])
        assert abs(t) < 3.5, "\n".join(report)
    # the driver's heat accounting holds at both rank counts
    assert np.mean([run["flux_top"] for run in one + two]) > 1.0
