"""Input validation with one wording: every check names the field, the value it got and the
allowed range, before any solver starts (the project's rule for bad input).

    >>> positive("conductivity", -0.005, unit="W m-1 K-1")
    Traceback (most recent call last):
    ...
    pyutils.validation.ValidationError: conductivity = -0.005 is outside the allowed range (0, inf) W m-1 K-1
    >>> real("conductivity", "1.0")
    Traceback (most recent call last):
    ...
    pyutils.validation.ValidationError: conductivity = '1.0' is not a number (a string)
    >>> in_range("voidage", 0.4, 0.0, 1.0, low_open=True)
    0.4

The wordings (``{field}``, the value printed as a plain number, ``{range}`` the interval with
``(``/``[`` for open/closed ends, then the unit):

* ``{field} = {value} is outside the allowed range {range} {unit}``
* ``{field} = {value} is not finite: the allowed range is {range} {unit}`` (NaN, inf)
* ``{field} = {value!r} is not a number (a string)`` (strings, booleans, None, lists where a
  number is expected: ``conductivity = "1.0"`` is refused, not converted)
* ``{field} = {value} is not an integer: the allowed range is an integer in {range}``
* ``{field} = {value!r} is not one of the allowed values 'a', 'b'``
* ``{field} needs one value or {n} values (one per particle), got shape (m,)``; per-element
  problems add the element, ``{field} = {value} (particle 5) is outside ...``

Every check raises :class:`ValidationError`, a ValueError carrying the field in ``.field``;
:class:`parscale.errors.InputError` is a subclass, so parscale's callers catch these too.
Numbers print plainly (``-0.005``, ``30``, ``1e-05``), never as ``np.float64(-0.005)``.
"""
from __future__ import annotations

import math
from numbers import Integral, Real
from typing import Any, Iterable

import numpy as np

__all__ = ["ValidationError", "real", "positive", "in_range", "integer", "choice",
           "per_particle", "plain", "interval"]

inf = math.inf


class ValidationError(ValueError):
    """Bad input: ``field`` names it; the message names the field, the value and the allowed
    range. A message that does not start with the field gets it as a prefix (``field: ...``)."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(message if message.startswith(field) else f"{field}: {message}")


# ---------------------------------------------------------------------------- wording
def plain(value: Any) -> str:
    """A number as a reader writes it: integral floats without ".0", others as Python's
    shortest repr (``-0.005``, ``1e-05``, ``nan``, ``inf``); numpy scalars alike; anything else
    as its repr (arrays as lists).

    >>> plain(np.float64(-0.005)), plain(30.0), plain(1e-5), plain(np.int64(7)), plain("a")
    ('-0.005', '30', '1e-05', '7', "'a'")
    """
    if isinstance(value, np.ndarray):
        return repr(value.tolist())
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (Real, np.number)):
        return repr(value)
    if isinstance(value, (Integral, np.integer)):
        return str(int(value))
    number = float(value)
    if math.isfinite(number) and number.is_integer() and abs(number) < 1e16:
        return str(int(number))
    return repr(number)


def interval(low: float = -inf, high: float = inf, *, low_open: bool = False,
             high_open: bool = False) -> str:
    """``[low, high]`` with ``(`` / ``)`` for open ends; infinite ends are always open.

    >>> interval(0.0, inf, low_open=True), interval(0.35, 1.0)
    ('(0, inf)', '[0.35, 1]')
    """
    left = "(" if low_open or low == -inf else "["
    right = ")" if high_open or high == inf else "]"
    return f"{left}{plain(low)}, {plain(high)}{right}"


def _suffix(unit: str) -> str:
    return f" {unit}" if unit else ""


def _allowed(low: float, high: float, low_open: bool, high_open: bool, unit: str) -> str:
    return interval(low, high, low_open=low_open, high_open=high_open) + _suffix(unit)


def _not_a_number(field: str, value: Any) -> ValidationError:
    kind = ("a boolean" if isinstance(value, (bool, np.bool_)) else
            "a string" if isinstance(value, (str, bytes)) else type(value).__name__)
    return ValidationError(field, f"{field} = {_preview(value)} is not a number ({kind})")


def _preview(value: Any, limit: int = 60) -> str:
    text = plain(value)
    return text if len(text) <= limit else text[:limit] + "..."


# ---------------------------------------------------------------------------- scalars
def _scalar(field: str, value: Any) -> float:
    """``value`` as a float: real numbers (Python or numpy, 0-d arrays) only."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "fiu":
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (Real, np.number)) \
            or isinstance(value, np.complexfloating):
        raise _not_a_number(field, value)
    return float(value)


def real(field: str, value: Any, *, unit: str = "") -> float:
    """A finite real number (any sign) as a float.

    >>> real("through_flow_velocity", -0.25)
    -0.25
    """
    return in_range(field, value, -inf, inf, unit=unit)


def in_range(field: str, value: Any, low: float = -inf, high: float = inf, *,
             low_open: bool = False, high_open: bool = False, unit: str = "") -> float:
    """A finite real number in [low, high] (``low_open``/``high_open``: open ends) as a float."""
    number = _scalar(field, value)
    if not math.isfinite(number):
        raise ValidationError(field, f"{field} = {plain(number)} is not finite: the allowed "
                                     f"range is {_allowed(low, high, low_open, high_open, unit)}")
    if (number <= low if low_open else number < low) or \
            (number >= high if high_open else number > high):
        raise ValidationError(field, f"{field} = {plain(number)} is outside the allowed range "
                                     f"{_allowed(low, high, low_open, high_open, unit)}")
    return number


def positive(field: str, value: Any, *, allow_zero: bool = False, unit: str = "") -> float:
    """A finite number > 0 (``allow_zero``: >= 0) as a float."""
    return in_range(field, value, 0.0, inf, low_open=not allow_zero, unit=unit)


def integer(field: str, value: Any, low: float = -inf, high: float = inf) -> int:
    """A Python or numpy integer (not a bool, not a float such as 4.0) in [low, high]."""
    allowed = f"an integer in {interval(low, high)}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (Integral, np.integer)):
        shown = repr(float(value)) if isinstance(value, (float, np.floating)) else \
            _preview(value)  # 4.0, not 4: the point is that it is not an integer
        raise ValidationError(field, f"{field} = {shown} is not an integer: the allowed range "
                                     f"is {allowed}")
    if not low <= value <= high:
        raise ValidationError(field, f"{field} = {int(value)} is outside the allowed range: "
                                     f"{allowed}")
    return int(value)


def choice(field: str, value: Any, allowed: Iterable[str]) -> str:
    """One of ``allowed`` (compared as given; strings only)."""
    allowed = tuple(allowed)
    if not isinstance(value, str) or value not in allowed:
        raise ValidationError(field, f"{field} = {_preview(value)} is not one of the allowed "
                                     f"values {', '.join(map(repr, allowed))}")
    return value


# ---------------------------------------------------------------------------- arrays
def per_particle(field: str, value: Any, count: int, low: float = 0.0, high: float = inf, *,
                 low_open: bool = True, high_open: bool = False, unit: str = "",
                 item: str = "particle") -> np.ndarray:
    """``value`` (one number, or ``count`` numbers: one per ``item``) as a float array of
    length ``count``, each finite and in [low, high] (default (0, inf)).

    Arrays are checked in one or two passes without temporaries (a sum for NaN/inf, a minimum
    and a maximum for the range): this runs on every coupling step for every particle. The
    message names the first offending element.

    >>> per_particle("radius", [1e-3, 2e-3], 2).tolist()
    [0.001, 0.002]
    >>> per_particle("voidage", [0.5, 1.2], 2, 0.0, 1.0, item="cell")
    Traceback (most recent call last):
    ...
    pyutils.validation.ValidationError: voidage = 1.2 (cell 1) is outside the allowed range (0, 1]
    """
    if type(value) is float or type(value) is int:  # the common scalar: no array until the end
        number = float(value)
        if not (number > low if low_open else number >= low) or \
                not (number < high if high_open else number <= high) or \
                not math.isfinite(number):
            in_range(field, number, low, high, low_open=low_open, high_open=high_open,
                     unit=unit)  # raises, with the message
        return np.full(count, number)
    if type(value) is np.ndarray and value.dtype == np.float64:
        array = value
    elif isinstance(value, np.ndarray):
        array = value
        if array.dtype.kind not in "fiu":
            raise ValidationError(field, f"{field} must be numbers, got an array of "
                                         f"{array.dtype} values")
        array = array.astype(float)
    elif isinstance(value, (Real, np.number)) and not isinstance(value, (bool, np.bool_)):
        array = np.asarray(float(value))
    else:
        if value is None or isinstance(value, (str, bytes, bool, np.bool_)):
            raise _not_a_number(field, value)
        array = np.asarray(value)
        if array.dtype.kind not in "fiu":
            raise ValidationError(field, f"{field} must be one number or a list of numbers, got "
                                         f"{_preview(value)}")
        array = array.astype(float)
    if array.ndim == 0:
        in_range(field, float(array), low, high, low_open=low_open, high_open=high_open,
                 unit=unit)
        return np.full(count, float(array))
    if array.shape != (count,):
        raise ValidationError(field, f"{field} needs one value or {count} values (one per "
                                     f"{item}), got shape {array.shape}")
    if count == 0:
        return array
    if not math.isfinite(float(np.add.reduce(array))) and not np.all(np.isfinite(array)):
        k = int(np.argmin(np.isfinite(array)))
        raise ValidationError(field, f"{field} = {plain(array[k])} ({item} {k}) is not finite: "
                                     f"the allowed range is "
                                     f"{_allowed(low, high, low_open, high_open, unit)}")
    if low != -inf:
        lowest = float(array.min())
        if lowest < low or (low_open and lowest == low):
            k = int(np.argmin(array))
            raise ValidationError(field, f"{field} = {plain(lowest)} ({item} {k}) is outside "
                                         f"the allowed range "
                                         f"{_allowed(low, high, low_open, high_open, unit)}")
    if high != inf:
        highest = float(array.max())
        if highest > high or (high_open and highest == high):
            k = int(np.argmax(array))
            raise ValidationError(field, f"{field} = {plain(highest)} ({item} {k}) is outside "
                                         f"the allowed range "
                                         f"{_allowed(low, high, low_open, high_open, unit)}")
    return array
