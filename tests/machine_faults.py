"""Helpers for the tests of what every command does when the machine is at fault: a small,
nearly full disk (a real tmpfs) and a read-only folder (a real read-only bind mount). Both
need root (CAP_SYS_ADMIN); without it the tests that use them are skipped."""
import contextlib
import os
import subprocess
from pathlib import Path

import pytest


def _mount(*arguments) -> None:
    done = subprocess.run(["mount", *map(str, arguments)], capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"mount {' '.join(map(str, arguments))}: {done.stderr.strip()} "
                    f"(needs root)")


@contextlib.contextmanager
def full_disk(folder: Path, *, size: str = "2m", leave: int = 16 * 1024):
    """``folder`` a tmpfs of ``size`` with only ``leave`` bytes free (a filler file)."""
    folder.mkdir(parents=True, exist_ok=True)
    _mount("-t", "tmpfs", "-o", f"size={size}", "tmpfs", folder)
    try:
        free = os.statvfs(folder).f_bavail * os.statvfs(folder).f_frsize
        with open(folder / ".filler", "wb") as stream:
            stream.write(b"\0" * max(free - leave, 0))
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True)


def free_bytes(folder: Path) -> int:
    return os.statvfs(folder).f_bavail * os.statvfs(folder).f_frsize


@contextlib.contextmanager
def read_only(folder: Path):
    """``folder`` (made if missing) as a read-only bind mount of itself."""
    folder.mkdir(parents=True, exist_ok=True)
    _mount("--bind", folder, folder)
    try:
        _mount("-o", "remount,bind,ro", folder)
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True)
