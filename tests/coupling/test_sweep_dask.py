"""A sweep on a real Dask cluster: a ``dask scheduler`` and two ``dask worker`` processes on
127.0.0.1 run a tiny grid of the real rough-wall bed (LIGGGHTS in the workers); one worker is
SIGKILLed in the middle of a point. The sweep finishes, the killed point resumes from its
checkpoint on the other worker and equals an uninterrupted run bit for bit, no finished point
is redone, and a second sweep into the same folder is refused."""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from coupling_helpers import needs_liggghts

pytestmark = [pytest.mark.liggghts, needs_liggghts]
ROOT = Path(__file__).resolve().parents[2]
DASK = Path(sys.executable).with_name("dask")
#: 400 DEM steps a strain unit (4 x 15 x 4 d_p), a checkpoint every 2,000
GRID = """
[sweep]
name = "tiny_dask"
settle_strain = 0.0
average_strain = {average}
samples_per_strain = 1.0
engine = "walls"
checkpoint_steps = 2000

[sweep.base]
length_ratio = 4
width_ratio = 4
shear_rate_dimensionless = 0.1
peclet = 1.0

[sweep.grid]
biot = {biot}
"""
#: what differs between two runs of the same point: the clocks, and where it resumed
CLOCKS = {"wall_time_s", "cpu_s", "timings_s", "resumed_from_chunk",
          "ipc_per_coupling_step_s"}


def _environment():
    environment = dict(os.environ, OPENBLAS_NUM_THREADS="1", NUMBA_NUM_THREADS="1",
                       PYTHONPATH=str(ROOT))
    return environment


def _sweep(grid: Path, out: Path, *arguments, wait=True):
    command = [sys.executable, "-m", "coupling.sweep", str(grid), "--out", str(out),
               *arguments]
    if not wait:
        return subprocess.Popen(command, cwd=ROOT, env=_environment(), text=True,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    return subprocess.run(command, cwd=ROOT, env=_environment(), text=True,
                          capture_output=True, timeout=300)


def _same(first: dict, second: dict) -> bool:
    return {k: v for k, v in first.items() if k not in CLOCKS} == \
        {k: v for k, v in second.items() if k not in CLOCKS}


@pytest.mark.skipif(not DASK.exists(), reason="the dask command is not installed")
def test_a_killed_worker_costs_nothing_and_changes_nothing(tmp_path):
    from distributed import Client

    grid = tmp_path / "grid.toml"
    grid.write_text(GRID.format(biot="[1e-4, 2.0, 5.0]", average=40.0))
    scheduler_file = tmp_path / "scheduler.json"
    started = []
    try:
        started.append(subprocess.Popen(
            [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(scheduler_file)], cwd=tmp_path, env=_environment(),
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert scheduler_file.exists(), "the scheduler did not start"
        for _ in range(2):
            started.append(subprocess.Popen(
                [str(DASK), "worker", "--scheduler-file", str(scheduler_file), "--nthreads",
                 "1", "--nworkers", "1", "--no-nanny", "--memory-limit", "0",
                 "--no-dashboard", "--resources", "cores=1"], cwd=tmp_path,
                env=_environment(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        client = Client(scheduler_file=str(scheduler_file), timeout=30)
        client.wait_for_workers(2, timeout=60)
        out = tmp_path / "out"
        sweep = _sweep(grid, out, "--scheduler", str(scheduler_file), wait=False)
        # once a point is finished, kill the worker of a point that has a checkpoint but no
        # result yet (mid-point)
        killed_key, finished_before, deadline = None, {}, time.monotonic() + 120
        while killed_key is None and time.monotonic() < deadline:
            done = list(out.glob("points/*.json"))
            for checkpoint in sorted(out.glob("runs/*/checkpoint.npz")) if done else []:
                key = checkpoint.parent.name
                owners = [address for address, keys in client.processing().items()
                          if any(str(task).startswith(f"sweep-{key}-") for task in keys)]
                if owners and not (out / "points" / f"{key}.json").exists():
                    finished_before = {path.name: path.stat().st_mtime_ns
                                       for path in (out / "points").glob("*.json")}
                    pid = client.run(os.getpid, workers=owners)[owners[0]]
                    os.kill(pid, signal.SIGKILL)
                    killed_key = key
                    break
            time.sleep(0.1)
        assert killed_key is not None, "no point reached a checkpoint"
        # a second sweep into the same folder, meanwhile: refused
        second = _sweep(grid, out, "--workers", "1")
        assert second.returncode == 2 and "is being written by another run now" in \
            second.stderr, second.stderr[-2000:]
        output, errors = sweep.communicate(timeout=300)
        assert sweep.returncode == 0, errors[-3000:]
        assert "3/3 run" in errors
        client.close()
    finally:
        for process in reversed(started):
            process.kill()
            process.wait()
    points = {path.stem: json.loads(path.read_text()) for path in (out / "points").glob("*.json")}
    assert len(points) == 3
    assert finished_before
    for name, stamp in finished_before.items():  # never redone
        assert (out / "points" / name).stat().st_mtime_ns == stamp
    killed = points[killed_key]["result"]
    assert killed["resumed_from_chunk"] is not None  # it went on from its checkpoint
    # the uninterrupted run of the same point (its parameters, its key), serially
    biot = points[killed_key]["parameters"]["case"]["biot"]
    alone = tmp_path / "grid_alone.toml"
    alone.write_text(GRID.format(biot=f"[{biot!r}]", average=40.0))
    reference = _sweep(alone, tmp_path / "alone", "--workers", "1")
    assert reference.returncode == 0, reference.stderr[-3000:]
    uninterrupted = json.loads((tmp_path / "alone" / "points" / f"{killed_key}.json")
                               .read_text())["result"]
    assert uninterrupted["resumed_from_chunk"] is None
    print(f"killed point {killed_key} resumed after chunk {killed['resumed_from_chunk']}; "
          f"{len(finished_before)} point(s) finished before the kill")
    assert _same(killed, uninterrupted)
    assert killed["conductive_flux"]["mean"] != 0.0
    shutil.rmtree(out / "runs", ignore_errors=True)


def test_sigterm_stops_the_embedded_cluster_and_the_sweep_resumes(tmp_path):
    """Issue 24 item 7 for sweeps: SIGTERM to ``coupling.sweep`` on its embedded cluster
    (two worker processes) exits 143 and leaves no worker running; run again, it resumes
    from the checkpoints and finishes."""
    import psutil

    grid = tmp_path / "grid.toml"
    grid.write_text(GRID.format(biot="[1e-4, 2.0]", average=160.0))
    out = tmp_path / "out"
    sweep = _sweep(grid, out, "--workers", "2", wait=False)
    deadline = time.monotonic() + 120
    while not list(out.glob("runs/*/checkpoint.npz")) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert list(out.glob("runs/*/checkpoint.npz")), "no checkpoint was written"
    tree = psutil.Process(sweep.pid).children(recursive=True)
    assert len(tree) >= 2
    sweep.send_signal(signal.SIGTERM)
    _, errors = sweep.communicate(timeout=120)
    assert sweep.returncode == 143, errors[-2000:]
    assert "terminated (SIGTERM)" in errors and "Traceback" not in errors
    time.sleep(1.0)
    assert not [process for process in tree if process.is_running()
                and process.status() != psutil.STATUS_ZOMBIE]
    again = _sweep(grid, out, "--workers", "2")
    assert again.returncode == 0, again.stderr[-2000:]
    stored = [json.loads(path.read_text())["result"] for path in (out / "points").glob("*.json")]
    assert len(stored) == 2
    assert any(result["resumed_from_chunk"] for result in stored)  # went on from a checkpoint
