"""The exit-code convention of every command line of the project, in one place.

    0    done
    1    a solver failed (diverged, stopped, crashed: RuntimeError and its kind, e.g.
         OpenFOAMError, LammpsChildError, parscale's StabilityError / DivergenceError)
    2    refused input (a ValueError: a field outside its range, a folder that is not the
         project's, a missing or unreadable input file; argparse's usage errors are 2 too)
    130  interrupted (Ctrl-C): one line on stderr, what was finished (checkpoints, finished
         sweep points) is kept

Use::

    @main_wrapper("python -m coupling.sweep")
    def main(argv=None) -> int: ...

The wrapped ``main`` returns the exit code instead of raising; a failure prints one line
``PROG: error: ...`` (no traceback). Any other exception is a bug and keeps its traceback.
``PARTICLEBED_TRACEBACK=1`` in the environment re-raises everything (for debugging).
"""
from __future__ import annotations

import functools
import os
import sys
from typing import Callable

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_REFUSED = 2
EXIT_INTERRUPTED = 130


def exit_code(error: BaseException) -> int | None:
    """The convention's code for ``error`` (None: not covered, a bug)."""
    if isinstance(error, KeyboardInterrupt):
        return EXIT_INTERRUPTED
    if isinstance(error, ValueError):
        return EXIT_REFUSED
    if isinstance(error, RuntimeError):
        return EXIT_FAILED
    return None


def main_wrapper(prog: str) -> Callable[[Callable[..., int | None]], Callable[..., int]]:
    """Decorator: ``main(argv)`` returns the exit code of the convention (see module doc)."""
    def decorate(main: Callable[..., int | None]) -> Callable[..., int]:
        @functools.wraps(main)
        def wrapped(*args, **kwargs) -> int:
            try:
                return int(main(*args, **kwargs) or 0)
            except SystemExit as exit_:  # argparse (2 on usage errors, 0 on --help)
                code = exit_.code
                return code if isinstance(code, int) else (0 if code is None else EXIT_FAILED)
            except BaseException as error:
                code = exit_code(error)
                if code is None or os.environ.get("PARTICLEBED_TRACEBACK"):
                    raise
                if code == EXIT_INTERRUPTED:
                    print(f"{prog}: interrupted (Ctrl-C); finished results are kept",
                          file=sys.stderr, flush=True)
                else:
                    print(f"{prog}: error: {error}", file=sys.stderr, flush=True)
                return code
        return wrapped
    return decorate


