"""The compiled formatter of ParScale's per-particle JSON tables (parscale/jsonfast.py):
numbers as Python's '%.15g' (up to one unit in the 15th digit), and rows repeated from the
previous row copied, not reformatted, with the same bytes."""
import json

import numpy as np
import pytest

from parscale import jsonfast

pytestmark = pytest.mark.skipif(jsonfast.library_path() is None, reason="no C compiler")


def _document(text) -> dict:
    return json.loads("{" + bytes(text).decode() + "}")


def _values(count: int, columns: int, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    magnitudes = 10.0 ** rng.integers(-12, 12, size=(count, columns))
    values = rng.uniform(-1, 1, size=(count, columns)) * magnitudes
    values[::7, 0] = 0.0
    values[::5, 1] = 800.0  # integers without a point
    return values


def test_numbers_are_pythons_fifteen_digits():
    values = _values(400, 6)  # 2400 numbers: above COMPILED_FROM, so the C loop formats them
    prefixes = jsonfast.Prefixes([f'"{i}": [' for i in range(400)])
    compiled = _document(jsonfast.table(prefixes, values))
    for key, row in enumerate(values):
        python = [float(f"{v:.15g}") for v in row]
        np.testing.assert_allclose(compiled[str(key)], python, rtol=1e-14, atol=0)
    assert b'"35": [0, 800, ' in bytes(jsonfast.table(prefixes, values))  # no points


def test_repeated_rows_are_copied_with_the_same_bytes():
    """Identical particles (a replicated case) reuse the previous row's text: the table equals
    the one formatted row by row, byte for byte, whatever the pattern of repeats."""
    base = _values(50, 26)
    pattern = np.array([0, 0, 0, 1, 1, 2, 0, 0, 3, 3, 3, 3, 4, 0, 5, 5])
    values = base[np.tile(pattern, 25)]  # 400 rows x 26 values
    values[-1] = values[-2].copy()
    values[-1, -1] = np.nextafter(values[-1, -1], np.inf)  # one ulp apart: formatted, not copied
    keys = [f'"{i}": [' for i in range(len(values))]
    table = bytes(jsonfast.table(jsonfast.Prefixes(keys), values))
    one_by_one = ",\n".join(bytes(jsonfast.table(jsonfast.Prefixes([key] * 100),
                                                 np.repeat(row[None, :], 100, axis=0)))
                            .split(b",\n")[0].decode() for key, row in zip(keys, values))
    assert table == one_by_one.encode()
    parsed = _document(table)
    assert parsed[str(len(values) - 1)][:-1] == parsed[str(len(values) - 2)][:-1]
    np.testing.assert_allclose(np.array([parsed[str(i)] for i in range(len(values))]), values,
                               rtol=1.5e-14, atol=0)
