"""A helper for tests: another process holding a folder's lock (pyutils.io.hold_folder), as a
second run of the project would."""
import contextlib
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_HOLDER = """
import sys
from pyutils.io import hold_folder
lock = hold_folder(sys.argv[1], inside=sys.argv[2] == "inside")
print("held", flush=True)
sys.stdin.read()  # until the test closes our stdin
"""


@contextlib.contextmanager
def held_by_another_process(folder, *, inside: bool = False):
    """``with held_by_another_process(out) as holder:`` a child process holds ``out``'s lock;
    yields the child (``holder.pid``)."""
    child = subprocess.Popen([sys.executable, "-c", _HOLDER, str(folder),
                              "inside" if inside else "beside"], cwd=ROOT,
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "held"
        yield child
    finally:
        child.stdin.close()
        child.wait(timeout=30)
