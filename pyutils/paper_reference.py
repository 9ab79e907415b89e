"""The values the paper (Forgber et al. 2017) states, read from one data file.

``pyutils/data/forgber2017.toml`` holds every paper value the code compares with or runs
(Table 6, the Fig. 15 rescaling, the g* of Figs. 5 and 6, the sphere-CHT captions of Figs. 2
and 3), one table per statement, each with its source (table, figure, equation, quoted
sentence). This module is the one loader; the tables come back as plain dicts, keys in the
file's order.

>>> paper_values("table6")["times"]
[2.0, 5.0, 8.0, 10.0]
>>> rescaling = paper_values("fig15_rescaling")
>>> rescaling["critical_volume_fraction"], rescaling["exponent_a"] == 1 / 3, rescaling["exponent_b"]
(0.613, True, 1.4)
"""
from __future__ import annotations

import functools
import tomllib
from pathlib import Path

#: the data file of the paper's values
PAPER_FILE = Path(__file__).resolve().parent / "data" / "forgber2017.toml"


@functools.lru_cache(maxsize=1)
def _tables() -> dict:
    with open(PAPER_FILE, "rb") as stream:
        return tomllib.load(stream)


def paper_values(section: str, *, source: bool = True) -> dict:
    """A fresh copy of the table ``section`` of :data:`PAPER_FILE`; without its ``source``
    entry if ``source`` is False (the numbers alone, as a solver takes them).

    >>> paper_values("fig5", source=False)
    {'peclet': 0.01, 'biot': 0.0001, 'shear_rate_dimensionless': 0.001, 'volume_fraction': 0.64, 'morphology': 1500.0}
    >>> paper_values("fig7")
    Traceback (most recent call last):
    ...
    ValueError: paper section 'fig7' is not in forgber2017.toml; known: checks, fig10, fig11, fig12, fig15_rescaling, fig5, fig6, fig9, rognon, sphere_cht, table5, table6
    """
    tables = _tables()
    if section not in tables:
        raise ValueError(f"paper section {section!r} is not in {PAPER_FILE.name}; known: "
                         f"{', '.join(sorted(tables))}")
    table = _copy(tables[section])
    if not source:
        table.pop("source", None)
    return table


def _copy(value):
    if isinstance(value, dict):
        return {key: _copy(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_copy(item) for item in value]
    return value
