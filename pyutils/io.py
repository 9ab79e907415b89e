"""Atomic writes and folder ownership: a result is complete or absent, and the project never
deletes or overwrites a folder it did not make.

* :func:`write_atomic`, :func:`write_text_atomic`, :func:`write_json_atomic`: one file.
* :func:`atomic_folder`: a whole result set (several files) appears in one rename.
* :func:`claim_folder`: the one gate before the project writes into, empties or replaces a
  folder. Folders the project makes carry the stamp file :data:`STAMP`; a non-empty folder
  without it is the user's and is refused (:class:`FolderNotOurs`, a ValueError: exit code 2).
* :func:`hold_folder` / :func:`exclusive`: one run at a time per output folder; a second run
  into a folder another is writing is refused (:class:`FolderBusy`) before it writes anything.

Files and folders are created with the modes the umask gives (0666 / 0777 minus the umask),
as ``open`` and ``mkdir`` would, not the 0600 / 0700 of :mod:`tempfile`.
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import socket
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

#: The stamp file the project writes into every folder it creates (cases, result folders, runs).
STAMP = ".particlebed-case"


class FolderNotOurs(ValueError):
    """A folder the project may not empty or replace (not made by it, or not without force)."""


class FolderBusy(FolderNotOurs):
    """Another run is writing into the folder now (it holds the folder's lock)."""


#: the lock file of a folder (:func:`hold_folder`): beside it, or inside it with ``inside``
LOCK_SUFFIX = ".particlebed-lock"


def lock_file(folder: str | os.PathLike, *, inside: bool = False) -> Path:
    """Where :func:`hold_folder` keeps ``folder``'s lock: ``<parent>/.<name>.particlebed-lock``
    (it outlives the folder being emptied or replaced by one rename), or with ``inside``
    ``<folder>/.particlebed-lock`` (for a folder the project never removes, e.g. a user's case
    folder that receives time folders)."""
    folder = Path(folder).absolute()
    return folder / LOCK_SUFFIX if inside else folder.parent / f".{folder.name}{LOCK_SUFFIX}"


class FolderLock:
    """A held folder lock (:func:`hold_folder`); :meth:`close` releases it and removes its
    file, so a clean run leaves nothing behind (a killed one leaves an unlocked file that the
    next run takes over)."""

    def __init__(self, path: Path, stream):
        self.path, self._stream = path, stream

    def close(self) -> None:
        if self._stream is not None:
            try:
                self.path.unlink()  # still ours (held): a waiting opener re-checks the inode
            except OSError:
                pass
            self._stream.close()
            self._stream = None

    def __del__(self):  # a lock never released by hand (an error path): freed with its object
        try:
            self.close()
        except Exception:  # noqa: BLE001 - at interpreter exit the kernel frees it anyway
            pass


def hold_folder(folder: str | os.PathLike, *, inside: bool = False) -> FolderLock:
    """Take the exclusive lock of ``folder`` for this process, or refuse with
    :class:`FolderBusy` naming the run that holds it. The lock lasts until
    :meth:`FolderLock.close` or the process's end, so a killed run never leaves a stale lock
    (``fcntl.flock``: advisory, honoured by every run of the project on this machine; child
    processes started with ``subprocess`` or the ``spawn`` context do not inherit it).

    Linux ``flock`` is used rather than a library (``filelock``): it is one call of the
    standard library and releases itself when its holder dies."""
    import fcntl  # POSIX only, like the rest of the stack

    folder = Path(folder)
    path = lock_file(folder, inside=inside)
    path.parent.mkdir(parents=True, exist_ok=True)
    while True:
        stream = open(path, "a+")
        try:
            fcntl.flock(stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            stream.seek(0)
            holder = stream.read().strip() or "another process"
            stream.close()
            raise FolderBusy(f"{folder} is being written by another run now ({holder}; lock "
                             f"{path}): wait for it to finish, or choose another output "
                             f"folder") from None
        try:  # the holder we waited behind may have removed the file: lock the current one
            if os.stat(path).st_ino == os.fstat(stream.fileno()).st_ino:
                break
        except FileNotFoundError:
            pass
        stream.close()
    stream.seek(0)
    stream.truncate()
    stream.write(f"pid {os.getpid()} on {socket.gethostname()} since "
                 f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n")
    stream.flush()
    return FolderLock(path, stream)


@contextlib.contextmanager
def exclusive(folder: str | os.PathLike, *, inside: bool = False) -> Iterator[Path]:
    """``with exclusive(out): ...`` holds ``out``'s lock (:func:`hold_folder`) for the block."""
    lock = hold_folder(folder, inside=inside)
    try:
        yield Path(folder)
    finally:
        lock.close()


def _umask() -> int:
    try:  # Linux >= 4.7: read it without changing it (os.umask is process-wide)
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def resolved(path: str | os.PathLike) -> Path:
    """``path`` absolute with its symbolic links resolved (once, before any rule applies: an
    output folder linked to a scratch disk is its target; a dangling link gives its target's
    path, made where the link points)."""
    return Path(os.path.realpath(path))


def copy_template(source: str | os.PathLike, target: str | os.PathLike, *,
                  ignore=None) -> Path:
    """``shutil.copytree`` of a template into ``target`` (which may exist) with the modes the
    umask gives new files (0666, or 0777 for an executable such as ``Allrun``, less the umask)
    and folders, not the template's own modes."""
    mask = _umask()

    def copy(source_file, target_file):
        shutil.copyfile(source_file, target_file)
        executable = os.stat(source_file).st_mode & 0o111
        os.chmod(target_file, (0o777 if executable else 0o666) & ~mask)
        return target_file

    shutil.copytree(source, target, ignore=ignore, copy_function=copy, dirs_exist_ok=True)
    for folder, _, _ in os.walk(target):
        os.chmod(folder, 0o777 & ~mask)
    return Path(target)


def scratch_folder(parent: str | os.PathLike, prefix: str) -> Path:
    """A new hidden working folder in ``parent`` (``tempfile.mkdtemp``) with the mode the umask
    gives a folder (mkdtemp makes 0700), to be renamed into place when complete."""
    folder = Path(tempfile.mkdtemp(dir=parent, prefix=prefix))
    os.chmod(folder, 0o777 & ~_umask())
    return folder


def _stamp(folder: Path) -> None:
    (folder / STAMP).write_text("made by particlebed-heat; the project may replace this "
                                "folder (and only folders with this file)\n")


def is_ours(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a folder the project made (it holds :data:`STAMP`)."""
    return (Path(path) / STAMP).is_file()


def adopt_folder(path: str | os.PathLike, made_by_us: Callable[[Path], bool]) -> bool:
    """Stamp an unstamped folder that ``made_by_us(path)`` recognises as an output of an
    earlier version of the project (made before stamps existed: e.g. a sweep folder holding
    only points/, runs/ and its summaries); returns whether ``path`` is now stamped."""
    path = Path(path)
    if not path.is_dir():
        return False
    if not is_ours(path) and made_by_us(path):
        _stamp(path)
    return is_ours(path)


def claim_folder(path: str | os.PathLike, *, force: bool = False, keep: bool = False) -> Path:
    """Make ``path`` a folder the project may write into, or refuse; return it as a Path.

    * absent or empty: created (parents too) and stamped with :data:`STAMP`;
    * not a folder, or non-empty without the stamp (the user's): :class:`FolderNotOurs` naming
      it, whatever ``force`` says;
    * stamped, ``keep=True``: used as it is (resuming: a sweep's points, the stage folders);
    * stamped, ``force=True``: emptied (only the project's own folder is deleted) and stamped;
    * stamped, neither: :class:`FolderNotOurs` (an earlier result is not replaced silently;
      a CLI passes ``force`` from its ``--force``).

    Call it before any solver starts, so that a refusal costs nothing. A symbolic link (a
    scratch disk linked in) is resolved once and the rule applies to its target, which is
    emptied or made in place: the link stays.
    """
    path = resolved(path)
    if path.exists() and not path.is_dir():
        raise FolderNotOurs(f"{path} exists and is not a folder: choose another output folder")
    if path.is_dir() and any(path.iterdir()):
        if not is_ours(path):
            raise FolderNotOurs(
                f"{path} is not empty and was not made by this project (no {STAMP} file in "
                f"it): refusing to write into it or replace it; choose an empty or new folder "
                f"(if it is an earlier output of this project, add an empty file {STAMP} to "
                f"it to let the project use it)")
        if keep:
            return path
        if not force:
            raise FolderNotOurs(f"{path} holds an earlier result of this project: pass --force "
                                f"(force=True) to replace it, or choose another folder")
        shutil.rmtree(path)
    path.mkdir(parents=True, exist_ok=True)
    _stamp(path)
    return path


@contextlib.contextmanager
def atomic_folder(path: str | os.PathLike, *, force: bool = False) -> Iterator[Path]:
    """Write a result set (a folder of files) so that it appears complete or not at all.

    ``with atomic_folder(out, force=args.force) as folder: write files into folder`` writes into
    a temporary folder ``.<name>.partial-*`` beside ``out`` (same file system) and, when the
    block ends without an exception, renames it to ``out`` in one step. An exception (or a
    kill) leaves ``out`` as it was: the temporary folder is removed (after a kill it stays,
    hidden, and :func:`atomic_folder` removes such leftovers the next time). ``out`` may exist
    only as a folder :func:`claim_folder` accepts with ``force`` (checked before the block runs,
    so a refusal costs nothing, and again before the rename); the old set is renamed aside and
    deleted after the new one is in place. The folder is stamped with :data:`STAMP`.
    """
    path = resolved(path)  # a link: the set replaces its target, the link stays
    _check_replaceable(path, force)
    path.parent.mkdir(parents=True, exist_ok=True)
    for leftover in path.parent.glob(f".{path.name}.partial-*"):
        if leftover.is_dir() and is_ours(leftover):
            shutil.rmtree(leftover, ignore_errors=True)
    temporary = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.partial-"))
    try:
        os.chmod(temporary, 0o777 & ~_umask())
        _stamp(temporary)
        yield temporary
        _check_replaceable(path, force)
        aside = None
        if path.exists():
            aside = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.old-"))
            os.replace(path, aside / path.name)
        os.replace(temporary, path)
        if aside is not None:
            shutil.rmtree(aside, ignore_errors=True)
    except BaseException:
        shutil.rmtree(temporary, ignore_errors=True)
        raise


def _check_replaceable(path: Path, force: bool) -> None:
    if path.exists() and not (path.is_dir() and not any(path.iterdir())):
        if not path.is_dir() or not is_ours(path):
            raise FolderNotOurs(
                f"{path} exists and was not made by this project (no {STAMP} file in it): "
                f"refusing to replace it; choose a new folder")
        if not force:
            raise FolderNotOurs(f"{path} holds an earlier result of this project: pass --force "
                                f"(force=True) to replace it, or choose another folder")


def write_atomic(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    """Call ``write(temporary_path)`` for a file in the same folder, then rename it to
    ``path``: readers see the old file or the complete new one (any writer: meshio, numpy)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.",
                                         suffix=path.suffix)
    os.close(handle)
    try:
        os.chmod(temporary, 0o666 & ~_umask())  # mkstemp makes 0600; a result file is shared
        write(temporary)
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise
    return path


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename."""
    def write(temporary: str) -> None:
        with open(temporary, "w") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())

    return write_atomic(path, write)


def _to_json(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def write_json_atomic(path: str | os.PathLike, data: Any, indent: int | None = 1, *,
                      allow_nan: bool = True) -> Path:
    """Write ``data`` as JSON atomically (numpy arrays and scalars are converted).

    ``allow_nan=False`` refuses (ValueError) a NaN or infinity anywhere in ``data`` instead of
    writing the non-standard ``NaN`` literal (use it for results other programs read)."""
    text = json.dumps(data, indent=indent, default=_to_json, allow_nan=allow_nan)
    return write_text_atomic(path, text + "\n")


def finite_or_none(value: Any) -> Any:
    """``value`` with every non-finite float (also inside lists and dicts) replaced by None:
    JSON's ``null`` instead of the ``NaN`` literal that strict readers reject."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, dict):
        return {key: finite_or_none(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(item) for item in value]
    if isinstance(value, (float, np.floating)) and not math.isfinite(value):
        return None
    return value


def save_figure_atomic(figure, path: str | os.PathLike, **kwargs) -> Path:
    """Save a matplotlib figure atomically (the format follows the suffix)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.stem}.tmp{path.suffix}")
    figure.savefig(temporary, dpi=kwargs.pop("dpi", 120), bbox_inches="tight", **kwargs)
    os.replace(temporary, path)
    return path
