"""Fast writing of ParScale's per-particle JSON tables, ``{"<id>": [v, v, ...], ...}``.

A ParScale output folder of 1e5 particles x 25 nodes holds 2.6e6 numbers; json.dumps spends
~1.5 us on each (4 s per output time). Here the numbers are formatted by a small C loop
(``parscale/native/jsonfast.c``, compiled on first use into ``parscale/native/build/`` keyed by
a hash of its source, loaded with ctypes: no numba start-up) at 15 significant digits,
trailing zeros dropped (``800``, ``614.053912345678``, ``1e-05``: relative rounding <= 5e-15,
far below any solver error): the text of Python's ``'%.15g'`` up to one unit in the 15th digit
(the scaling by a power of ten rounds). ``'%.15g'`` in Python is the fallback (no C compiler)
and the path for small tables.
"""
from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from pyutils.native import NativeBuildError, built_library

#: tables with fewer values are formatted in Python (no library load for 1 particle)
COMPILED_FROM = 2_000
SOURCE = Path(__file__).with_name("native") / "jsonfast.c"
FLAGS = ("-O2", "-shared", "-fPIC")

_library = None


def _python_table(prefixes: list[str], values: np.ndarray) -> bytes:
    lines = [prefix + ", ".join(f"{v:.15g}" for v in row) + "]"
             for prefix, row in zip(prefixes, values.tolist())]
    return ",\n".join(lines).encode()


def library_path() -> Path | None:
    """The compiled formatter (built if missing), or None where no C compiler works."""
    try:
        return built_library(SOURCE, FLAGS, ("cc", "gcc"), after=("-lm",))
    except (NativeBuildError, OSError):
        return None


def _load():
    global _library
    if _library is None:
        path = library_path()
        if path is None:
            _library = False
        else:
            library = ctypes.CDLL(str(path))
            library.format_table.restype = ctypes.c_int64
            library.format_table.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                                             ctypes.c_int64, ctypes.c_int64, ctypes.c_void_p]
            library.format_csv.restype = ctypes.c_int64
            library.format_csv.argtypes = [ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64,
                                           ctypes.c_void_p]
            _library = library
    return _library


class Prefixes:
    """The encoded row prefixes (``"<id>": [``) of a table, made once per run."""

    def __init__(self, prefixes: list[str]):
        self.text = prefixes
        encoded = [prefix.encode() for prefix in prefixes]
        self.offsets = np.zeros(len(encoded) + 1, dtype=np.int64)
        np.cumsum([len(item) for item in encoded], out=self.offsets[1:])
        self.joined = np.frombuffer(b"".join(encoded), dtype=np.uint8)
        self.buffers: dict[int, np.ndarray] = {}  # reused output buffers (no page faults)


def table(prefixes: "list[str] | Prefixes", values: np.ndarray) -> bytes | memoryview:
    """``prefix_p + v_p0, v_p1, ... + ]`` per row p, rows joined by ``,\\n``. ``values`` is
    particles x k, finite."""
    values = np.ascontiguousarray(values, dtype=float)
    library = _load() if values.size >= COMPILED_FROM else False
    if not library:
        return _python_table(prefixes.text if isinstance(prefixes, Prefixes) else prefixes,
                             values)
    if not isinstance(prefixes, Prefixes):
        prefixes = Prefixes(prefixes)
    rows, columns = values.shape
    size = int(prefixes.offsets[-1]) + values.size * 24 + rows * 3 + 16
    buffer = prefixes.buffers.get(columns)
    if buffer is None or buffer.size < size:
        buffer = prefixes.buffers[columns] = np.empty(size, dtype=np.uint8)
    used = library.format_table(prefixes.joined.ctypes.data, prefixes.offsets.ctypes.data,
                                values.ctypes.data, rows, columns, buffer.ctypes.data)
    return memoryview(buffer[:used])  # bytes-like, no copy: valid until the next call


_csv_buffer = np.empty(0, dtype=np.uint8)


def csv_rows(values: np.ndarray) -> bytes | memoryview:
    """CSV text of a 2-D float array, ``'%.15g'`` numbers (integers without a point), one
    line per row; valid until the next call (the output buffer is reused)."""
    global _csv_buffer
    values = np.ascontiguousarray(values, dtype=float)
    library = _load() if values.size >= COMPILED_FROM else False
    if not library:
        return "".join(",".join(f"{v:.15g}" for v in row) + "\n"
                       for row in values.tolist()).encode()
    rows, columns = values.shape
    size = values.size * 24 + rows + 16
    if _csv_buffer.size < size:
        _csv_buffer = np.empty(size, dtype=np.uint8)
    used = library.format_csv(values.ctypes.data, rows, columns, _csv_buffer.ctypes.data)
    return memoryview(_csv_buffer[:used])
