"""The exit-code convention of every command line of the project, in one place.

    0    done
    1    a solver failed (diverged, stopped, crashed: RuntimeError and its kind, e.g.
         OpenFOAMError, LammpsChildError, parscale's StabilityError / DivergenceError)
    2    refused input (a ValueError: a field outside its range, a folder that is not the
         project's, a missing or unreadable input file; argparse's usage errors are 2 too)
    130  interrupted (Ctrl-C): one line on stderr, what was finished (checkpoints, finished
         sweep points) is kept
    143  terminated (SIGTERM, a batch system's or a user's kill): as Ctrl-C, with the same
         clean-up (:class:`Terminated` is raised where the program is, so ``with`` blocks close
         their clusters, children and locks)

The machine rather than the input at fault (a full disk, a read-only or forbidden folder: an
``OSError``) is a failed run (1), told in one line naming the path and the cause
(:func:`describe_os_error`).

Use::

    @main_wrapper("python -m coupling.sweep")
    def main(argv=None) -> int: ...

The wrapped ``main`` returns the exit code instead of raising; a failure prints one line
``PROG: error: ...`` (no traceback). Any other exception is a bug and keeps its traceback.
``PARTICLEBED_TRACEBACK=1`` in the environment re-raises everything (for debugging).
"""
from __future__ import annotations

import errno
import functools
import os
import signal
import sys
import threading
from typing import Callable

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_REFUSED = 2
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C's KeyboardInterrupt (so every clean-up path runs)."""


def _terminate(signum, frame):
    raise Terminated()


#: what the user can do about the machine's refusals
_OS_HINTS = {errno.ENOSPC: "the disk is full: free space or write elsewhere",
             errno.EDQUOT: "the disk quota is used up: free space or write elsewhere",
             errno.EROFS: "the file system is read-only: write elsewhere",
             errno.EACCES: "no permission to write there: write elsewhere",
             errno.EPERM: "not permitted: write elsewhere"}


def describe_os_error(error: OSError, where=None) -> str:
    """One line for an ``OSError``: the path(s) (``where``, the folder being written, when
    the error names none: a failed ``write`` does not), the system's cause and what to do."""
    paths = " -> ".join(str(name) for name in (error.filename, error.filename2)
                        if name is not None) or (str(where) if where is not None else "")
    cause = error.strerror or str(error)
    hint = _OS_HINTS.get(error.errno)
    return f"{paths + ': ' if paths else ''}{cause}" + (f" ({hint})" if hint else "")


def exit_code(error: BaseException) -> int | None:
    """The convention's code for ``error`` (None: not covered, a bug)."""
    if isinstance(error, Terminated):
        return EXIT_TERMINATED
    if isinstance(error, KeyboardInterrupt):
        return EXIT_INTERRUPTED
    if isinstance(error, ValueError):
        return EXIT_REFUSED
    if isinstance(error, (RuntimeError, OSError)):
        return EXIT_FAILED
    return None


def main_wrapper(prog: str) -> Callable[[Callable[..., int | None]], Callable[..., int]]:
    """Decorator: ``main(argv)`` returns the exit code of the convention (see module doc)."""
    def decorate(main: Callable[..., int | None]) -> Callable[..., int]:
        @functools.wraps(main)
        def wrapped(*args, **kwargs) -> int:
            if threading.current_thread() is threading.main_thread() \
                    and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
                signal.signal(signal.SIGTERM, _terminate)  # SIGTERM cleans up as Ctrl-C does
            try:
                return int(main(*args, **kwargs) or 0)
            except SystemExit as exit_:  # argparse (2 on usage errors, 0 on --help)
                code = exit_.code
                return code if isinstance(code, int) else (0 if code is None else EXIT_FAILED)
            except BaseException as error:
                code = exit_code(error)
                if code is None or os.environ.get("PARTICLEBED_TRACEBACK"):
                    raise
                if code in (EXIT_INTERRUPTED, EXIT_TERMINATED):
                    how = "terminated (SIGTERM)" if code == EXIT_TERMINATED \
                        else "interrupted (Ctrl-C)"
                    print(f"{prog}: {how}; finished results are kept", file=sys.stderr,
                          flush=True)
                else:
                    text = describe_os_error(error) if isinstance(error, OSError) else error
                    print(f"{prog}: error: {text}", file=sys.stderr, flush=True)
                return code
        return wrapped
    return decorate


