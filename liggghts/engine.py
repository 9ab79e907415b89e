"""A small ctypes binding to Debian's LIGGGHTS 3.8 library (libliggghts.so.3).

No Python wrapper ships with LIGGGHTS; this one covers what the coupling layer needs every DEM
step: run, step, per-atom views of x, v, omega, radius, id, type and the heat fields that
``fix heat/gran/conduction`` owns (Temp, heatFlux, heatSource, reached through
``lammps_extract_fix``; ``extract_atom("Temp")`` returns NULL), and a map from atom id to local
index that survives re-sorting and migration.

LIGGGHTS calls exit() on an input error, which would end the calling Python process without an
exception. :func:`preflight` therefore runs a deck in a child process first (the ``liggghts``
binary, same parser, with ``run 0``) and raises :class:`LiggghtsInputError` carrying LIGGGHTS'
own ``ERROR:`` line; :meth:`Liggghts.open_deck` always pre-flights before it reads a deck
in-process.

Views returned by :meth:`Liggghts.atom` and :meth:`Liggghts.fix_vector` alias LIGGGHTS memory:
they are valid until the next ``run`` (LIGGGHTS may reallocate, re-sort or migrate atoms), so
fetch them again after each run. Writes to Temp/heatSource are seen by the next step.
"""
from __future__ import annotations

import contextlib
import ctypes
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from liggghts.input_syntax import input_path

LIBRARY = "libliggghts.so.3"
MPI_LIBRARY = "libmpi.so.40"  # OpenMPI 4.1, which Debian's LIGGGHTS was built against
BINARY = "liggghts"


def lammps_loaded_here() -> bool:
    """Whether LAMMPS' MPICH is in this process (liggghts.lammps_bed.load_here): LIGGGHTS'
    OpenMPI must not join it."""
    return "libmpi.so.12" in Path("/proc/self/maps").read_text()


class LiggghtsInputError(RuntimeError):
    """A deck or command that LIGGGHTS rejects; ``message`` is LIGGGHTS' ERROR line."""

    def __init__(self, message: str, output: str = ""):
        super().__init__(message)
        self.message = message
        self.output = output


_MPI_ENVIRONMENT = ("OMPI_", "PMIX_", "PMI_", "HYDRA_", "OPAL_", "PRTE_")
_ERROR_LINE = re.compile(r"^(ERROR[^\n]*)$", re.MULTILINE)


def preflight(deck: str | os.PathLike, *, timeout: float = 120.0, ranks: int = 1,
              extra_commands: Sequence[str] = ("run 0",)) -> str:
    """Run ``deck`` in a child ``liggghts`` process followed by ``run 0``; return its output.

    Raises :class:`LiggghtsInputError` with LIGGGHTS' ERROR line if the child fails, times out
    or prints an ERROR. The deck runs in its own folder (relative paths such as ``read_data``
    resolve as they will in-process); nothing is written there except a log in a temp folder.
    """
    deck = Path(deck).resolve()
    if not deck.is_file():
        raise LiggghtsInputError(f"deck {deck} does not exist")
    if shutil.which(BINARY) is None:
        raise LiggghtsInputError(f"the '{BINARY}' binary is not on PATH (Debian package liggghts)")
    with tempfile.TemporaryDirectory(prefix="liggghts-preflight-") as scratch:
        wrapper = Path(scratch) / "preflight.in"
        wrapper.write_text(f"log {input_path(Path(scratch) / 'log.preflight')}\n"
                           f"include {input_path(deck)}\n"
                           + "".join(f"{line}\n" for line in extra_commands))
        command = [BINARY, "-in", str(wrapper), "-echo", "screen"]
        # LIGGGHTS' stdout on a pipe is block-buffered and error->one ends in MPI_Abort, which
        # discards the buffer, ERROR line included: line-buffered (coreutils' stdbuf) it
        # reaches us (a seed that is not a prime > 10000 was "exited with status 1")
        if shutil.which("stdbuf") is not None:
            command = ["stdbuf", "-oL", "-eL"] + command
        if ranks > 1:
            command = ["mpirun", "--oversubscribe", "-np", str(ranks)] + command
            if os.geteuid() == 0:
                command.insert(1, "--allow-run-as-root")
        # a child of an MPI rank must not think it belongs to the parent's MPI job
        environment = {key: value for key, value in os.environ.items()
                       if not key.startswith(_MPI_ENVIRONMENT)}
        try:
            done = subprocess.run(command, cwd=deck.parent, capture_output=True, text=True,
                                  timeout=timeout, errors="replace", env=environment)
        except subprocess.TimeoutExpired as expired:
            output = (expired.stdout or "") if isinstance(expired.stdout, str) else ""
            raise LiggghtsInputError(f"pre-flight of {deck.name} did not finish in {timeout:g} s",
                                     output) from None
    output = done.stdout + done.stderr
    errors = _ERROR_LINE.findall(output)
    if errors or done.returncode != 0:
        message = errors[0] if errors else f"liggghts exited with status {done.returncode}"
        # the line after the ERROR usually shows the offending command when echo is on
        raise LiggghtsInputError(f"{deck.name}: {message}", output[-4000:])
    return output


_loaded: ctypes.CDLL | None = None
_instances = 0


@contextlib.contextmanager
def _quiet_c_output(enabled: bool = True):
    """Send file descriptors 1 and 2 to /dev/null for the duration (C-level writes too)."""
    if not enabled:
        yield
        return
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved + [null]:
            os.close(fd)


def _library() -> ctypes.CDLL:
    """Load libmpi (RTLD_GLOBAL, so MPI plug-ins resolve) and libliggghts (local), once."""
    global _loaded
    if _loaded is None:
        ctypes.CDLL(MPI_LIBRARY, mode=ctypes.RTLD_GLOBAL)
        # RTLD_LOCAL: exported LIGGGHTS (LAMMPS_NS) symbols made global crash a later VTK
        # (pyvista) import in the same process (measured: segfault in vtkCommonDataModel)
        lib = ctypes.CDLL(LIBRARY, mode=ctypes.RTLD_LOCAL)
        handle_p = ctypes.POINTER(ctypes.c_void_p)
        lib.lammps_open.argtypes = [ctypes.c_int, ctypes.POINTER(ctypes.c_char_p),
                                    ctypes.c_void_p, handle_p]
        lib.lammps_open.restype = None
        lib.lammps_open_no_mpi.argtypes = [ctypes.c_int, ctypes.POINTER(ctypes.c_char_p),
                                           handle_p]
        lib.lammps_open_no_mpi.restype = None
        lib.lammps_close.argtypes = [ctypes.c_void_p]
        lib.lammps_close.restype = None
        lib.lammps_file.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
        lib.lammps_file.restype = None
        lib.lammps_command.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
        lib.lammps_command.restype = ctypes.c_char_p
        lib.lammps_extract_global.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
        lib.lammps_extract_global.restype = ctypes.c_void_p
        lib.lammps_extract_atom.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
        lib.lammps_extract_atom.restype = ctypes.c_void_p
        lib.lammps_extract_fix.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int,
                                           ctypes.c_int, ctypes.c_int, ctypes.c_int]
        lib.lammps_extract_fix.restype = ctypes.c_void_p
        lib.lammps_extract_compute.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int,
                                               ctypes.c_int]
        lib.lammps_extract_compute.restype = ctypes.c_void_p
        lib.lammps_extract_variable.argtypes = [ctypes.c_void_p, ctypes.c_char_p,
                                                ctypes.c_char_p]
        lib.lammps_extract_variable.restype = ctypes.c_void_p
        lib.lammps_free.argtypes = [ctypes.c_void_p]
        lib.lammps_free.restype = None
        lib.lammps_get_natoms.argtypes = [ctypes.c_void_p]
        lib.lammps_get_natoms.restype = ctypes.c_int
        _loaded = lib
    return _loaded


#: per-atom arrays: name -> (C type, columns); columns 0 means a plain vector
_ATOM_ARRAYS = {"x": (ctypes.c_double, 3), "v": (ctypes.c_double, 3),
                "omega": (ctypes.c_double, 3), "f": (ctypes.c_double, 3),
                "radius": (ctypes.c_double, 0), "rmass": (ctypes.c_double, 0),
                "density": (ctypes.c_double, 0), "id": (ctypes.c_int, 0),
                "type": (ctypes.c_int, 0), "mask": (ctypes.c_int, 0)}


class Liggghts:
    """One in-process LIGGGHTS instance, serial or on an mpi4py communicator.

    >>> import tempfile
    >>> from liggghts.case import ShearedBedCase
    >>> from liggghts.deck import render_deck
    >>> folder = tempfile.TemporaryDirectory()
    >>> deck, packing = render_deck(ShearedBedCase(length_ratio=4, width_ratio=4), folder.name)
    >>> engine = Liggghts()
    >>> engine.open_deck(deck)               # pre-flighted in a child first
    >>> engine.run(100, setup=True)          # the first run after new commands sets up
    >>> T = engine.fix_vector("Temp")        # writable view over local atoms
    >>> T.size == engine.atom("id").size
    True
    >>> engine.close()
    >>> folder.cleanup()
    """

    def __init__(self, comm=None, *, log: str | os.PathLike | None = None,
                 screen: bool = False, arguments: Iterable[str] = ()):
        if lammps_loaded_here():  # its MPICH and LIGGGHTS' OpenMPI crash in one process
            raise RuntimeError("LIGGGHTS cannot open in this process: LAMMPS (MPICH) runs "
                               "here (liggghts.lammps_bed.load_here)")
        self._lib = _library()
        args = ["liggghts", "-echo", "none", "-log", str(log) if log else "none"]
        if not screen:
            args += ["-screen", "none"]
        args += list(arguments)
        argv = (ctypes.c_char_p * len(args))(*[a.encode() for a in args])
        handle = ctypes.c_void_p()
        self.comm = comm
        global _instances
        # a second instance in one process re-registers LIGGGHTS' styles and prints hundreds of
        # harmless "Style collision detected" lines on the C stdout/stderr: silence them
        with _quiet_c_output(enabled=_instances > 0):
            if comm is None:
                self._lib.lammps_open_no_mpi(len(args), argv, ctypes.byref(handle))
            else:
                from mpi4py import MPI  # why: mpi4py initialises MPI; only for a given comm
                comm_pointer = ctypes.c_void_p.from_address(MPI._addressof(comm))
                self._lib.lammps_open(len(args), argv, comm_pointer, ctypes.byref(handle))
        _instances += 1
        if not handle.value:
            raise RuntimeError("lammps_open returned no instance")
        self._handle = handle
        self._id_cache: tuple[np.ndarray, np.ndarray] | None = None
        #: name -> (data address, count, view): building a view costs more than the call
        self._views: dict[str, tuple[int, int, np.ndarray]] = {}

    # ---------------------------------------------------------------- lifecycle
    def close(self) -> None:
        if self._handle is not None and self._handle.value:
            self._lib.lammps_close(self._handle)
        self._handle = None

    def __enter__(self) -> "Liggghts":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---------------------------------------------------------------- input
    def command(self, line: str) -> None:
        """Execute one command in-process (NOT guarded: a bad command exits the process;
        pre-flight decks with :func:`preflight` and keep per-step commands to run/set)."""
        self._lib.lammps_command(self._handle, line.encode())

    def commands(self, lines: Iterable[str]) -> None:
        for line in lines:
            line = line.split("#", 1)[0].strip()
            if line:
                self.command(line)

    def open_deck(self, deck: str | os.PathLike, *, preflight_timeout: float = 120.0,
                  ranks: int | None = None,
                  preflight_commands: Sequence[str] = ("run 0",)) -> None:
        """Pre-flight ``deck`` in a child process (followed by ``preflight_commands``), then
        read it in-process from its folder.

        Raises :class:`LiggghtsInputError` (this process survives) if LIGGGHTS rejects it.
        Under MPI only rank 0 pre-flights, and every rank raises the same error.
        """
        deck = Path(deck).resolve()
        error: LiggghtsInputError | None = None
        if self.rank == 0:
            try:
                preflight(deck, timeout=preflight_timeout, ranks=1,
                          extra_commands=preflight_commands)
            except LiggghtsInputError as caught:
                error = caught
        if self.comm is not None:
            error = self.comm.bcast(error, root=0)
        if error is not None:
            raise error
        cwd = os.getcwd()
        try:
            os.chdir(deck.parent)
            self._lib.lammps_file(self._handle, str(deck).encode())
        finally:
            os.chdir(cwd)

    def run(self, steps: int, *, setup: bool = False) -> None:
        """Advance ``steps`` DEM steps. Without ``setup`` this is ``run N pre no post no``
        (no neighbour-list rebuild on entry, no timing summary): the per-step cost of the
        binary. The first run after new commands must use ``setup=True``."""
        if setup:
            self.command(f"run {int(steps)}")
        else:
            self.command(f"run {int(steps)} pre no post no")
        self._id_cache = None

    # ---------------------------------------------------------------- scalars
    @property
    def rank(self) -> int:
        return 0 if self.comm is None else self.comm.Get_rank()

    def _global_int(self, name: str) -> int:
        pointer = self._lib.lammps_extract_global(self._handle, name.encode())
        if not pointer:
            raise KeyError(f"extract_global({name!r}) is not available")
        return ctypes.c_int.from_address(pointer).value

    @property
    def nlocal(self) -> int:
        return self._global_int("nlocal")

    @property
    def natoms(self) -> int:
        return self._lib.lammps_get_natoms(self._handle)

    @property
    def timestep_number(self) -> int:
        pointer = self._lib.lammps_extract_global(self._handle, b"ntimestep")
        return ctypes.c_int64.from_address(pointer).value if pointer else -1

    def variable(self, name: str) -> float:
        """An equal-style variable's value (evaluated now)."""
        pointer = self._lib.lammps_extract_variable(self._handle, name.encode(), None)
        if not pointer:
            raise KeyError(f"no equal-style variable {name!r}")
        value = ctypes.c_double.from_address(pointer).value
        self._lib.lammps_free(pointer)
        return value

    # ---------------------------------------------------------------- per-atom views
    def atom(self, name: str) -> np.ndarray:
        """A view of a per-atom array over local atoms: x, v, omega, f (n x 3); radius, rmass,
        density (n); id, type, mask (n, int32). Valid until the next run."""
        if name not in _ATOM_ARRAYS:
            raise KeyError(f"unknown atom array {name!r}; known: {', '.join(_ATOM_ARRAYS)}")
        ctype, columns = _ATOM_ARRAYS[name]
        pointer = self._lib.lammps_extract_atom(self._handle, name.encode())
        n = self.nlocal
        if not pointer:
            raise KeyError(f"extract_atom({name!r}) returned NULL")
        if n == 0:
            dtype = np.float64 if ctype is ctypes.c_double else np.int32
            return np.empty((0, columns) if columns else (0,), dtype=dtype)
        if columns:
            pointer = ctypes.c_void_p.from_address(pointer).value  # x[0]: contiguous n x 3
        return self._view(name, pointer, n, ctype, columns)

    def _view(self, name: str, address: int, n: int, ctype, columns: int) -> np.ndarray:
        cached = self._views.get(name)
        if cached is not None and cached[0] == address and cached[1] == n:
            return cached[2]
        shape = (n, columns) if columns else (n,)
        view = np.ctypeslib.as_array(ctypes.cast(address, ctypes.POINTER(ctype)), shape=shape)
        self._views[name] = (address, n, view)
        return view

    def fix_vector(self, fix_id: str) -> np.ndarray:
        """The per-atom vector of a ``fix property/atom`` (e.g. Temp, heatFlux, heatSource of
        ``heat/gran/conduction``) as a writable view over local atoms; valid until next run."""
        pointer = self._lib.lammps_extract_fix(self._handle, fix_id.encode(), 1, 1, 0, 0)
        if not pointer:
            raise KeyError(f"extract_fix({fix_id!r}, per-atom vector) returned NULL")
        n = self.nlocal
        if n == 0:
            return np.empty(0)
        return self._view("fix:" + fix_id, pointer, n, ctypes.c_double, 0)

    # ---------------------------------------------------------------- id mapping
    def local_order(self) -> tuple[np.ndarray, np.ndarray]:
        """(sorted ids, local indices in that order) of this rank's atoms, cached until the
        next run: ``values[order]`` is ``values`` sorted by atom id."""
        if self._id_cache is None:
            ids = self.atom("id")
            order = np.argsort(ids, kind="stable")
            self._id_cache = (ids[order].copy(), order)
        return self._id_cache

    def local_index(self, ids: np.ndarray) -> np.ndarray:
        """Local index of each of ``ids`` on this rank, -1 where the atom lives elsewhere."""
        sorted_ids, order = self.local_order()
        ids = np.asarray(ids)
        if len(sorted_ids) == 0:
            return np.full(ids.shape, -1)
        position = np.clip(np.searchsorted(sorted_ids, ids), 0, len(sorted_ids) - 1)
        return np.where(sorted_ids[position] == ids, order[position], -1)

    def gather(self, values: np.ndarray, root: int = 0) -> np.ndarray | None:
        """Per-atom ``values`` (local order) gathered over ranks and sorted by atom id (the
        row for id k is k's value). Serial: returns the sorted copy. MPI: on ``root`` only."""
        ids = self.atom("id")
        if self.comm is None:
            return np.asarray(values)[np.argsort(ids, kind="stable")].copy()
        parts = self.comm.gather((ids.copy(), np.asarray(values).copy()), root=root)
        if self.comm.Get_rank() != root:
            return None
        all_ids = np.concatenate([p[0] for p in parts])
        all_values = np.concatenate([p[1] for p in parts])
        return all_values[np.argsort(all_ids, kind="stable")]

    def scatter_by_id(self, fix_or_atom: str, ids: np.ndarray, values: np.ndarray) -> int:
        """Write ``values`` for atoms ``ids`` into a fix vector (Temp, heatSource ...) on the
        ranks that own them; returns how many this rank wrote. Call on every rank."""
        target = self.fix_vector(fix_or_atom)
        index = self.local_index(ids)
        mine = index >= 0
        target[index[mine]] = np.asarray(values)[mine]
        return int(mine.sum())
