"""coupling.dem.beside: one task at a time in a worker thread (pure logic, no solver)."""
import threading
import time

import pytest

from coupling.dem.beside import Beside, Overlap


def test_a_task_runs_in_the_worker_while_the_caller_goes_on():
    beside, seen, release = Beside(), [], threading.Event()

    def task():
        release.wait(5)
        seen.append(threading.current_thread().name)

    beside.submit(task)
    assert seen == []  # the caller goes on while the task waits
    release.set()
    beside.result()
    assert seen == ["coupling-exchange"]
    with pytest.raises(RuntimeError, match="still running"):
        beside.submit(lambda: time.sleep(0.2))
        beside.submit(lambda: None)
    beside.close()
    assert not beside._thread.is_alive()


def test_the_task_s_error_is_raised_by_result_and_close_ends_the_thread():
    beside = Beside()
    beside.submit(lambda: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        beside.result()
    beside.result()  # raised once
    beside.submit(lambda: [][1])
    with pytest.raises(IndexError):
        beside.close()
    assert not beside._thread.is_alive()
    again = threading.Thread(target=beside.close, daemon=True)  # a second close: nothing
    again.start()
    again.join(5.0)
    assert not again.is_alive()


def test_result_into_hands_the_error_to_a_callback_that_has_none():
    class Callback:
        error = None

    beside, callback = Beside(), Callback()
    beside.submit(lambda: None)
    assert beside.result_into(callback) and callback.error is None
    beside.submit(lambda: 1 / 0)
    assert not beside.result_into(callback)
    assert isinstance(callback.error, ZeroDivisionError)
    beside.submit(lambda: [][1])
    assert not beside.result_into(callback)
    assert isinstance(callback.error, ZeroDivisionError)  # the first error stays
    beside.close()


def test_an_overlap_arms_its_join_keeps_the_write_back_and_returns_it_at_the_join():
    class Join:  # the gated fix's switch (liggghts.callback.ExternalCallback.arm)
        armed = False

        def arm(self, armed):
            self.armed = armed

    class Callback:
        error = None

    overlap, callback = Overlap(), Callback()
    overlap.join = Join()
    overlap.start(lambda: overlap.keep(overlap.pending and "T_s"))  # the worker's write()
    assert overlap.join.armed and overlap.pending
    assert overlap.finish(callback) == "T_s" and callback.error is None
    assert not overlap.join.armed and not overlap.pending
    overlap.start(lambda: (overlap.keep("half"), 1 / 0))
    assert overlap.finish(callback) is None  # failed: nothing to write back
    assert isinstance(callback.error, ZeroDivisionError) and not overlap.pending
    overlap.start(lambda: [][1])
    with pytest.raises(IndexError):  # no callback to hold it: raised
        overlap.finish()
    assert not overlap.join.armed and not overlap.pending
    overlap.close()
    overlap.close()  # a second close: nothing
