"""A result set written completely or not at all, and never mixed with an older one.

(parscale's own layouts of a result set; folder ownership and the one-run lock come from
:mod:`pyutils.io`.)

Two shapes of result:

* a **result folder** of its own (native ``--output DIR``, ParScale ``--output DIR``): the set is
  written into a staging folder beside it (``.<name>.parscale-partial``, same parent, so one
  rename moves it) and moved into place with one ``os.replace``. An older result of parscale
  there (it holds :data:`MANIFEST`) is replaced only with ``overwrite``: renamed aside first,
  then the new set renamed in, then the old one removed (a kill between the two renames leaves
  the old set aside and nothing at DIR; the next run puts it back). Any other non-empty folder,
  or a file, is refused.
* **time folders in a ParScale case folder** (ParScale's own layout: ``CASE/2.000000/``...):
  they share the case folder with ``in.file``, ``0/`` and ``settings/``, so no single rename
  can swap them. The set is staged in ``CASE/.parscale_partial/`` (the solve and every write
  happen there; the case folder is untouched until the set is complete), then a journal file
  marks it complete and the swap is a few renames: old entries of the earlier parscale run
  (listed in ``CASE/.parscale_output.json``) into ``CASE/.parscale_old/``, the new entries
  into the case folder, the new manifest last. A run killed in the swap leaves the journal;
  the next run finishes the swap before anything else. Time folders that parscale did not
  write (a ParScale C++ run, an older parscale without manifest) are never deleted: the run
  is refused with their names.

Interrupted runs keep their checkpoint inside the staging folder, so a rerun continues. One run
at a time per target: a second one is refused (its lock, :func:`pyutils.io.hold_folder`, is
taken in ``check()``), so two runs never share a staging folder.

Nothing is fsynced: a killed process never leaves a mixed set (renames are atomic), and an
fsync on ext4 would force the writeback of every staged byte (600 MB for 1e5 particles x 10
output times) before the run could end; after a power loss the file system's own ordering
decides what survives.
"""
from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

from parscale.errors import InputError
from pyutils.io import FolderBusy, hold_folder, resolved

MANIFEST = ".parscale_output.json"
STAGING_MARK = ".parscale_staging"  # inside every staging folder: parscale made it
JOURNAL = ".parscale_complete"  # inside a staging folder whose set is complete
CHECKPOINT = ".parscale_checkpoint.npz"
_TIME_NAME = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def is_time_name(name: str) -> bool:
    """A ParScale time folder name (``2.000000``, ``2``, ``1e-05``), not the input ``0``."""
    return bool(_TIME_NAME.fullmatch(name)) and name != "0"


def _read_manifest(path: Path) -> dict | None:
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
        entries = data["entries"]
        if not (isinstance(entries, list) and all(isinstance(e, str) and "/" not in e
                                                  and e not in ("", ".", "..")
                                                  for e in entries)):
            raise ValueError
    except (ValueError, KeyError, TypeError, UnicodeDecodeError):
        raise InputError(str(path), "is damaged (not a parscale output manifest); move it away "
                                    "and rerun") from None
    return data


def _listing(names) -> str:
    names = sorted(names)
    return ", ".join(names[:6]) + (f" ... ({len(names)} in all)" if len(names) > 6 else "")


class ResultSet:
    """Stage, then commit a result set at ``target``. ``in_place``: ``target`` is a ParScale
    case folder and the entries go beside its inputs; else ``target`` is a folder of its own.

    ``check()`` refuses (InputError, before anything is solved) a file at ``target``, a folder
    that is not a parscale result, or an earlier result without ``overwrite``. ``begin()``
    makes (or, with ``resume``, keeps) the staging folder; files go under :attr:`staging`;
    ``commit(entries)`` moves the set into place; ``discard()`` drops the staging folder.
    """

    def __init__(self, target: str | os.PathLike, *, in_place: bool = False,
                 overwrite: bool = False, field: str = "--output"):
        self.target = resolved(target)  # a link (a scratch disk): the rule is its target's
        self.in_place, self.overwrite, self.field = in_place, overwrite, field
        if in_place:
            self.staging = self.target / ".parscale_partial"
            self.old = self.target / ".parscale_old"
        else:
            self.staging = self.target.parent / f".{self.target.name}.parscale-partial"
            self.old = self.target.parent / f".{self.target.name}.parscale-old"
        self._lock = None

    @property
    def checkpoint(self) -> Path:
        return self.staging / CHECKPOINT

    # ------------------------------------------------------------------ checks
    def check(self) -> None:
        """Refuse a target that is not parscale's (or an earlier result without overwrite),
        and one that another run is writing now: from here until :meth:`commit` or
        :meth:`discard` (or the process's end) this run holds the target's lock."""
        if self._lock is None:
            try:  # in place: the lock inside the case folder; else beside the result folder
                self._lock = hold_folder(self.target, inside=self.in_place and
                                         self.target.is_dir())
            except FolderBusy as busy:
                raise InputError(self.field, str(busy)) from None
        self.recover()
        target = self.target
        if target.exists() and not target.is_dir():
            raise InputError(self.field, f"{target} is a file; allowed: a folder (new, empty, "
                                         f"or an earlier parscale result with --overwrite)")
        if not target.exists():
            return
        manifest = _read_manifest(target / MANIFEST)
        if self.in_place:
            ours = set(manifest["entries"]) if manifest else set()
            foreign = [child.name for child in target.iterdir()
                       if child.is_dir() and is_time_name(child.name) and child.name not in ours]
            if foreign:
                raise InputError(self.field, f"{target} holds time folders that parscale did not "
                                             f"write ({_listing(foreign)}); they are never "
                                             f"deleted: move them away, or write elsewhere with "
                                             f"--output DIR")
            present = [name for name in ours if (target / name).exists()]
            if present and not self.overwrite:
                raise InputError(self.field, f"{target} holds the results of an earlier parscale "
                                             f"run ({_listing(present)}); pass --overwrite to "
                                             f"replace them, or --output DIR")
            return
        children = [child.name for child in target.iterdir()]
        if not children:
            return
        if manifest is None:
            raise InputError(self.field, f"{target} is not empty and not a parscale result folder "
                                         f"({_listing(children)}); allowed: a new or empty folder")
        if not self.overwrite:
            raise InputError(self.field, f"{target} holds an earlier parscale result; pass "
                                         f"--overwrite to replace it")

    # ------------------------------------------------------------------ staging
    def has_checkpoint(self) -> bool:
        return self.checkpoint.is_file() and (self.staging / STAGING_MARK).is_file()

    def begin(self, resume: bool = False) -> None:
        if self.staging.exists():
            if not (self.staging / STAGING_MARK).is_file():
                raise InputError(self.field, f"{self.staging} exists and was not made by "
                                             f"parscale; move it away")
            if not resume:
                shutil.rmtree(self.staging)
        self.staging.mkdir(parents=True, exist_ok=True)
        (self.staging / STAGING_MARK).touch()

    def discard(self) -> None:
        if (self.staging / STAGING_MARK).is_file():
            shutil.rmtree(self.staging)
        self.release()

    def release(self) -> None:
        """Give up the target's lock (commit and discard do; so does the process's end)."""
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    # ------------------------------------------------------------------ commit
    def commit(self, entries: list[str], manifest: dict | None = None) -> None:
        """Write the manifest (listing ``entries``, the names under :attr:`staging` that make
        the set) and move the set into place."""
        (self.staging / CHECKPOINT).unlink(missing_ok=True)
        document = dict(manifest or {}, entries=sorted(entries))
        with open(self.staging / MANIFEST, "w") as stream:
            json.dump(document, stream, indent=1)
        os.replace(self.staging / MANIFEST, self.staging / JOURNAL)  # the set is complete
        self._finish()
        self.release()

    def recover(self) -> None:
        """Finish a commit that a kill interrupted (a complete staged set), or put an old
        result folder that was set aside back where no new one arrived."""
        if (self.staging / JOURNAL).is_file():
            self._finish()
        elif not self.in_place and self.old.is_dir() and not self.target.exists() \
                and (self.old / MANIFEST).is_file():
            os.replace(self.old, self.target)

    def _finish(self) -> None:
        journal = self.staging / JOURNAL
        entries = _read_manifest(journal)["entries"]
        if not self.in_place:
            if self.target.exists() and any(self.target.iterdir()):
                if self.old.exists():
                    shutil.rmtree(self.old)
                os.replace(self.target, self.old)
            os.replace(journal, self.staging / MANIFEST)
            (self.staging / STAGING_MARK).unlink(missing_ok=True)
            os.replace(self.staging, self.target)
            if self.old.exists():
                shutil.rmtree(self.old)
            return
        previous = _read_manifest(self.target / MANIFEST)
        self.old.mkdir(exist_ok=True)
        for name in (previous["entries"] if previous else []):
            if (self.target / name).exists() or (self.target / name).is_symlink():
                os.replace(self.target / name, self.old / name)
        for name in entries:
            if (self.staging / name).exists():
                if (self.target / name).exists():  # only possible for our own entries
                    os.replace(self.target / name, self.old / name)
                os.replace(self.staging / name, self.target / name)
        os.replace(journal, self.target / MANIFEST)
        shutil.rmtree(self.old)
        shutil.rmtree(self.staging)
