"""One task at a time in a worker thread beside the caller: the coupling's exchange beside the DEM.

The DEM sides that can go on before an exchange is done (a LIGGGHTS script's quiet steps,
:mod:`coupling.dem.script`; LAMMPS in this process, :mod:`coupling.dem.lammps`) hand the
exchange of one reading to :class:`Beside` and wait for it only where its result is needed;
the two LIGGGHTS sides (the script's and the rough-wall bed's) through :class:`Overlap`,
which joins it at a gated ``fix external`` and keeps its write-back until then.
The DEM's own ctypes calls and the particle step's compiled kernel release the GIL, so on two
cores the two run at once.

Why not ``concurrent.futures.ThreadPoolExecutor(1)``: its submit costs 26 us here, against 13
us for releasing one lock, and an exchange is handed over every DEM step.
"""
from __future__ import annotations

import threading
from typing import Callable


class Beside:
    """One worker thread that runs one task at a time beside the caller: :meth:`submit` hands
    it over (one lock released: a thread pool's submit cost twice as much, 26 against 13 us
    here), :meth:`result` waits for it and re-raises its exception."""

    def __init__(self):
        self._go, self._done = threading.Lock(), threading.Lock()
        self._go.acquire()
        self._done.acquire()
        self._task, self._error, self._busy = None, None, False
        self._thread = threading.Thread(target=self._loop, name="coupling-exchange",
                                        daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while True:
            self._go.acquire()
            task, self._task = self._task, None
            if task is None:  # close()
                self._done.release()
                return
            try:
                task()
            except BaseException as error:  # noqa: BLE001 - re-raised by result()
                self._error = error
            finally:
                self._done.release()

    def submit(self, task: Callable[[], None]) -> "Beside":
        """Start ``task`` in the thread (one at a time: wait with :meth:`result` first)."""
        if self._busy:
            raise RuntimeError("Beside: a task is still running")
        self._task, self._error, self._busy = task, None, True
        self._go.release()
        return self

    def result(self) -> None:
        """Wait for the task; raise its exception, if it raised one."""
        if self._busy:
            self._done.acquire()
            self._busy = False
        error, self._error = self._error, None
        if error is not None:
            raise error

    def result_into(self, callback) -> bool:
        """:meth:`result` inside a DEM's callback, where an exception cannot be raised:
        the task's error goes to ``callback.error`` (a :class:`liggghts.callback.
        ExternalCallback`'s: raised after the run) unless one is there; False then."""
        try:
            self.result()
        except BaseException as error:  # noqa: BLE001 - raised after the run
            if callback.error is None:
                callback.error = error
            return False
        return True

    def close(self) -> None:
        """Wait for the task (its error is raised) and end the thread; once ended, nothing."""
        if not self._thread.is_alive():
            return
        try:
            self.result()
        finally:
            self._busy = True
            self._go.release()  # no task: the thread ends
            self._done.acquire()
            self._busy = False
            self._thread.join()


class Overlap:
    """An exchange run beside LIGGGHTS' next step and joined at a gated ``fix external``
    (both LIGGGHTS sides: :mod:`coupling.dem.liggghts`, :mod:`coupling.dem.script`).
    :meth:`start` hands the exchange to a :class:`Beside` worker and arms the join; while it
    is :attr:`pending`, the worker's write-back is kept (:meth:`keep`), and :meth:`finish`,
    at the join, waits for the exchange and returns what it kept. ``join``: the side's gated
    :class:`liggghts.callback.ExternalCallback`."""

    def __init__(self):
        self.join = None
        self.pending = False
        self._kept = None
        self._worker: Beside | None = None

    def start(self, task: Callable[[], None]) -> None:
        """Run ``task`` (the exchange) beside LIGGGHTS; the next step's join reaches Python."""
        if self._worker is None:
            self._worker = Beside()
        self._kept, self.pending = None, True  # before the worker can call keep()
        self._worker.submit(task)
        self.join.arm(True)

    def keep(self, value) -> None:
        """The worker's write-back, for :meth:`finish` to return at the join."""
        self._kept = value

    def finish(self, callback=None):
        """Disarm the join and wait for the exchange; return what it kept (None if it kept
        nothing or failed). Its error goes to ``callback.error`` (:meth:`Beside.
        result_into`: inside LIGGGHTS' call), or is raised where ``callback`` is None."""
        self.join.arm(False)
        done = False
        try:
            if callback is None:
                self._worker.result()
                done = True
            else:
                done = self._worker.result_into(callback)
        finally:
            kept, self._kept, self.pending = self._kept, None, False
        return kept if done else None

    def close(self) -> None:
        """End the worker (an exchange still running is waited for; its error is raised)."""
        worker, self._worker = self._worker, None
        if worker is not None:
            worker.close()
