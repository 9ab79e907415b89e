"""LIGGGHTS calls Python inside one ``run``: ``fix external pf/callback`` with a Python callback.

Why: driving LIGGGHTS one ``run 1`` at a time costs a run set-up per DEM step (~130 us, 6 % of
a 4000-particle step, benchmarks/coupling_overhead.py). Debian's LIGGGHTS 3.8 has ``fix
external`` and ``FixExternal::set_callback``, but no C entry point to register a callback (LAMMPS
added ``lammps_set_fix_external_callback`` in 2020), so a 20-line C++ shim
(``liggghts/native/fix_external_callback.cpp``) provides it. It is compiled against Debian's
``libliggghts-dev`` headers on first use (about 1 s, g++ and libopenmpi-dev's ``mpi.h``), into
``liggghts/native/build/`` keyed by a hash of its source, atomically; ``tools/setup.sh``
builds it too.

LIGGGHTS then calls the callback at ``post_force`` of every ``Ncall``-th step, after the fixes
defined before it (contact conduction has filled heatFlux, final_integrate has not yet added it
to Temp): ``callback(step, nlocal, ids, x)``.

An exception raised in the callback cannot cross LIGGGHTS' C++ frames: it is stored, later
calls are skipped, and :meth:`ExternalCallback.raise_pending` re-raises it after the run.
"""
from __future__ import annotations

import ctypes
import glob
from pathlib import Path
from typing import Callable

import numpy as np

from liggghts.engine import _library
from pyutils.native import NativeBuildError, built_library

SOURCE = Path(__file__).with_name("native") / "fix_external_callback.cpp"
INCLUDE = "/usr/include/liggghts"
#: OpenMPI's C++ bindings would need libmpi_cxx; the shim uses none of them
FLAGS = ("-O2", "-shared", "-fPIC", "-DOMPI_SKIP_MPICXX", "-DMPICH_SKIP_MPICXX")

#: void (*)(void *caller, bigint step, int nlocal, int *ids, double **x, double **f); the
#: pointers arrive as plain addresses (c_void_p: no ctypes objects built per call)
CALLBACK_TYPE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int64, ctypes.c_int,
                                 ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p)

_shim: ctypes.CDLL | None = None


class _Gate(ctypes.Structure):
    """The shim's CouplingGate: LIGGGHTS' call reaches ``target`` only while ``armed``."""
    _fields_ = [("target", CALLBACK_TYPE), ("armed", ctypes.c_int)]


class CallbackUnavailable(RuntimeError):
    """The shim cannot be built here (no g++, no LIGGGHTS or MPI headers)."""


def _mpi_include() -> str:
    found = sorted(glob.glob("/usr/lib/*/openmpi/include/mpi.h")) \
        + sorted(glob.glob("/usr/include/*/openmpi/mpi.h"))  # noqa: keep Debian's layouts
    if not found:
        raise CallbackUnavailable("mpi.h of OpenMPI not found: install Debian's libopenmpi-dev "
                                  "(tools/setup.sh does)")
    return str(Path(found[0]).parent)


def library_path() -> Path:
    """Where the compiled shim for this source lives (built if missing)."""
    if not Path(INCLUDE, "fix_external.h").is_file():
        raise CallbackUnavailable(f"{INCLUDE}/fix_external.h not found: install Debian's "
                                  f"libliggghts-dev (tools/setup.sh does)")
    try:
        return built_library(SOURCE, FLAGS, ("g++", "c++"),
                             before=(f"-I{INCLUDE}", f"-I{_mpi_include()}"),
                             after=("-lliggghts",))
    except NativeBuildError as error:
        raise CallbackUnavailable(f"{error}: install Debian's g++ (tools/setup.sh does)"
                                  if "no compiler" in str(error) else str(error)) from None


def shim() -> ctypes.CDLL:
    """The loaded shim (after LIGGGHTS itself: it resolves against the loaded library)."""
    global _shim
    if _shim is None:
        _library()
        lib = ctypes.CDLL(str(library_path()), mode=ctypes.RTLD_LOCAL)
        lib.coupling_set_fix_external_callback.argtypes = [
            ctypes.c_void_p, ctypes.c_char_p, CALLBACK_TYPE, ctypes.c_void_p]
        lib.coupling_set_fix_external_callback.restype = ctypes.c_int
        lib.coupling_atom_nmax.argtypes = [ctypes.c_void_p]
        lib.coupling_atom_nmax.restype = ctypes.c_int
        lib.coupling_line_buffered.argtypes = [ctypes.c_void_p]
        lib.coupling_line_buffered.restype = ctypes.c_int
        lib.coupling_set_gated_callback.argtypes = [ctypes.c_void_p, ctypes.c_char_p,
                                                    ctypes.c_void_p]
        lib.coupling_set_gated_callback.restype = ctypes.c_int
        lib.coupling_forward_comm.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
        lib.coupling_forward_comm.restype = ctypes.c_int
        lib.coupling_step_reads.argtypes = [ctypes.c_void_p]
        lib.coupling_step_reads.restype = ctypes.c_longlong
        _shim = lib
    return _shim


def line_buffered(engine) -> None:
    """Make ``engine``'s screen and log files line-buffered: error->one prints its ERROR line
    and calls MPI_Abort, which does not flush stdio, so into a ``-screen FILE`` the reason was
    lost (tests/coupling/test_deck_errors.py: a seed that is not a prime above 10,000 after
    the coupled run)."""
    shim().coupling_line_buffered(engine._handle)


#: :func:`step_reads` bits: output at this step, the run's last step, an end_of_step fix due
READS_OUTPUT, READS_LAST_STEP, READS_END_OF_STEP = 1, 2, 4


def step_reads(engine) -> tuple[int, int]:
    """At post_force (inside a callback): (what could read the atoms' fields after this step's
    callback and before the next step's forces, as :data:`READS_OUTPUT` | ... bits, 0 for
    nothing; the number of neighbour list builds so far, which changes whenever LIGGGHTS
    may have moved, added or deleted atoms in its arrays)."""
    value = _step_reads(engine._handle)
    return value & 7, value >> 3


def _step_reads(handle) -> int:
    return shim().coupling_step_reads(handle)


def forward_comm(engine, fix_id: str = "Temp") -> None:
    """Send the owned atoms' values of the per-atom property ``fix_id`` to their ghost atoms
    (periodic images, other ranks): after a write at post_force, before a fix reads them."""
    status = shim().coupling_forward_comm(engine._handle, fix_id.encode())
    if status != 0:
        raise RuntimeError(f"forward communication of {fix_id!r} failed ({status})")


def available() -> bool:
    """True if the shim builds and loads here."""
    try:
        shim()
    except (CallbackUnavailable, OSError):
        return False
    return True


def _view(address: int, count: int, ctype) -> np.ndarray:
    """A numpy view of ``count`` C values at ``address`` (empty for none)."""
    if not count or not address:
        return np.empty(0, dtype=np.int32 if ctype is ctypes.c_int else np.float64)
    return np.ctypeslib.as_array(ctypes.cast(address, ctypes.POINTER(ctype)), shape=(count,))


class ExternalCallback:
    """``function(step, nlocal, ids)`` called by LIGGGHTS from ``fix external pf/callback``.

    ``fix_id`` must name a fix of style external in ``engine``; register before the run that
    initialises it (a ``run`` with set-up). ``ids`` is a numpy view of LIGGGHTS' atom ids
    (int32, local order, valid during the call). ``fexternal`` (the force the fix adds to the
    atoms of its group) is kept at zero; ``clear_force=False`` skips that for a fix whose group
    is empty (``group ID subtract all all``), which adds no force at all; ``pass_ids=False``
    passes None instead of the ids view (a caller with its own id map saves the check);
    ``gated=True``: LIGGGHTS' calls reach ``function`` only while :meth:`arm` says so (the
    others cost no Python).
    """

    def __init__(self, engine, fix_id: str, function: Callable[[int, int, np.ndarray], None],
                 *, clear_force: bool = True, pass_ids: bool = True, gated: bool = False):
        self.function = function
        self.clear_force = clear_force
        self.pass_ids = pass_ids
        self.error: BaseException | None = None
        self.calls = 0
        self._ids = (0, 0, None)  # (address, n, view)
        self._force = (0, 0, None)
        self._c_function = CALLBACK_TYPE(self._call)  # kept alive: LIGGGHTS holds the pointer
        self._handle = engine._handle
        self._nmax = shim().coupling_atom_nmax
        self._gate = None
        if gated:  # called by LIGGGHTS every Ncall-th step, reaching Python only when armed
            self._gate = _Gate(self._c_function, 0)
            status = shim().coupling_set_gated_callback(engine._handle, fix_id.encode(),
                                                        ctypes.addressof(self._gate))
        else:
            status = shim().coupling_set_fix_external_callback(engine._handle,
                                                               fix_id.encode(),
                                                               self._c_function, None)
        if status != 0:
            reason = {-1: "no LIGGGHTS instance", -2: f"no fix with id {fix_id!r}",
                      -3: f"fix {fix_id!r} is not of style external"}.get(status, str(status))
            raise ValueError(f"cannot register the callback: {reason}")

    def _call(self, caller, step, nlocal, ids, x, force):
        if self.error is not None:
            return
        try:
            # numpy views over LIGGGHTS memory, rebuilt only when it moved (a view built
            # through ctypes costs ~10 us, the address check well under 1 us)
            view = None
            if self.pass_ids:
                if self._ids[0] != ids or self._ids[1] != nlocal:
                    self._ids = (ids, nlocal, _view(ids, nlocal, ctypes.c_int))
                view = self._ids[2]
            if self.clear_force:
                row = ctypes.c_void_p.from_address(force).value if nlocal else 0
                if self._force[0] != row or self._force[1] != nlocal:
                    self._force = (row, nlocal, _view(row, nlocal * 3, ctypes.c_double))
                # the force the fix adds after the callback: kept zero (LIGGGHTS does not
                # initialise it); its rows are one contiguous block (memory->create)
                self._force[2][:] = 0.0
            self.calls += 1
            self.function(int(step), int(nlocal), view)
        except BaseException as caught:  # noqa: BLE001 - re-raised by raise_pending
            self.error = caught

    def arm(self, armed: bool) -> None:
        """A gated callback (``gated=True``): whether LIGGGHTS' next calls reach Python."""
        self._gate.armed = int(armed)

    def atom_capacity(self) -> int:
        """LIGGGHTS' atom->nmax: per-atom arrays (x, v, the fixes' Temp, heatFlux ...) are
        reallocated only when it grows, so views taken at the same value are still valid."""
        return self._nmax(self._handle)

    def raise_pending(self) -> None:
        """Re-raise (once) an exception the callback caught during the last run."""
        if self.error is not None:
            error, self.error = self.error, None
            raise error


if __name__ == "__main__":  # tools/setup.sh: build the shim now
    print(library_path())
