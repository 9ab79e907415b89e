"""Where a sweep's tasks run: Dask (``dask.distributed``), embedded or on a researcher's cluster.

One engine for a laptop and a cluster alike (:mod:`coupling.sweep` submits one task per point,
or per mechanics group, to it):

* **embedded** (no ``scheduler``): a ``distributed.LocalCluster`` on 127.0.0.1 with
  ``workers`` worker processes of one thread each (one task at a time per worker: LIGGGHTS
  and LAMMPS instances never share a process at once). With ``workers = 1`` Dask's
  synchronous scheduler runs the tasks one by one in this thread, unpickled (what the API's
  default and a stand-in runner of the tests see; Ctrl-C reaches LAMMPS' run as in a plain
  loop);
* **a scheduler** (``scheduler`` = its address, ``tcp://host:8786``, or a scheduler file):
  the tasks go to the workers the researcher started there (:func:`worker_command` says how;
  on Slurm or PBS, ``dask-jobqueue``: coupling/README.md).

Each task declares the cores it occupies as the worker resource ``cores`` (:data:`RESOURCE`):
the LAMMPS child and its parent are two, LAMMPS or LIGGGHTS in the worker's own process one. A
worker started with ``--resources cores=2`` therefore runs one two-core task at a time.
State lives in the shared output folder, not in Dask: a task that lost its worker runs again
elsewhere and resumes from its checkpoint (the scheduler retries it on another worker).
"""
from __future__ import annotations

import contextlib
import importlib.util
import logging
from pathlib import Path

import dask
from distributed import Client, LocalCluster, as_completed

from pyutils.machine import cores

#: the worker resource a task declares: the cores it keeps busy
RESOURCE = "cores"
#: how long to wait for a scheduler's first worker [s]
WORKER_TIMEOUT = 120.0


def default_workers(task_cores: int) -> int:
    """Workers of an embedded cluster sized to the machine: one per ``task_cores`` cores."""
    return max(cores() // max(task_cores, 1), 1)


def worker_command(scheduler: str, task_cores: int) -> str:
    """The command that starts a worker fit for tasks of ``task_cores`` cores."""
    return (f"dask worker {scheduler} --nworkers 1 --nthreads 1 --memory-limit 0 "
            f"--resources {RESOURCE}={task_cores}")


def _dashboard_address() -> str | None:
    """':0' (a free port on loopback) where bokeh can serve the dashboard, else None."""
    return ":0" if importlib.util.find_spec("bokeh") is not None else None


@contextlib.contextmanager
def client(scheduler: str | None = None, *, workers: int = 1, task_cores: int = 1):
    """A ``distributed.Client``: of an embedded LocalCluster of ``workers`` workers (each
    offering ``task_cores`` cores), or of the scheduler at ``scheduler`` (an address or a
    scheduler file), which must have a worker offering ``task_cores`` cores (ValueError
    naming ``--scheduler`` and the worker command otherwise). Closed (and the embedded
    cluster stopped) on exit."""
    if scheduler:
        arguments = {"scheduler_file": scheduler} if Path(scheduler).is_file() \
            else {"address": scheduler}
        try:
            connected = Client(timeout=10, **arguments)
        except OSError as error:
            raise ValueError(f"--scheduler {scheduler}: cannot reach it ({error})") from None
        with connected:
            try:
                connected.wait_for_workers(1, timeout=WORKER_TIMEOUT)
            except TimeoutError:
                raise ValueError(f"--scheduler {scheduler}: no worker joined in "
                                 f"{WORKER_TIMEOUT:.0f} s; start one with "
                                 f"'{worker_command(scheduler, task_cores)}'") from None
            offered = [info.get("resources", {}).get(RESOURCE, 0)
                       for info in connected.scheduler_info()["workers"].values()]
            if max(offered) < task_cores:
                raise ValueError(f"--scheduler {scheduler}: no worker offers the resource "
                                 f"{RESOURCE} >= {task_cores} a task needs (offered: "
                                 f"{sorted(set(offered))}); start workers with "
                                 f"'{worker_command(scheduler, task_cores)}'")
            yield connected
        return
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           resources={RESOURCE: task_cores}, memory_limit=0, host="127.0.0.1",
                           dashboard_address=_dashboard_address(), silence_logs=logging.ERROR)
    with cluster, Client(cluster) as connected:
        yield connected


def run_tasks(function, tasks: list, *, keys: list[str], scheduler: str | None = None,
              workers: int = 1, task_cores: int = 1, say=None):
    """``function(task)`` for every task, yielded as each finishes (an error of a task is
    raised here, and the tasks not started are cancelled): on :func:`client`'s cluster, each
    task declaring ``task_cores`` of :data:`RESOURCE`; ``keys``: one unique name per task
    (what the dashboard shows). ``say``: told the dashboard's address where one is served."""
    if scheduler is None and workers == 1:
        for task in tasks:
            yield dask.delayed(function, pure=False)(task).compute(scheduler="synchronous")
        return
    with client(scheduler, workers=workers, task_cores=task_cores) as connected:
        # the embedded cluster serves its dashboard only where bokeh is (the optional extra)
        link = dashboard(connected) if scheduler or _dashboard_address() else None
        if link and say is not None:
            say(f"sweep: Dask dashboard at {link}")
        futures = [connected.submit(function, task, key=key, pure=False,
                                    resources={RESOURCE: task_cores})
                   for task, key in zip(tasks, keys)]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            connected.cancel([future for future in futures if not future.done()])


def dashboard(connected) -> str | None:
    """The dashboard's address, where one is served (the link is a template otherwise)."""
    try:
        if "dashboard" not in connected.scheduler_info().get("services", {}):
            return None
        return connected.dashboard_link or None
    except (AttributeError, KeyError, OSError):
        return None
