"""Checks of arguments at the edge (API entry points and settings dataclasses), one per kind.

Each returns the value (a number as `float` or `int`) or raises naming ``name`` and what
is accepted: `models.errors.InputTypeError` (a `TypeError`) for the wrong type,
`models.errors.ModelInputError` (a `ValueError`) for a value out of range. A NaN or an
infinity is never a number here.
"""

from __future__ import annotations

import math
import numbers

from models.errors import InputTypeError, ModelInputError


def file_number(text: str) -> float:
    """``float(text)`` for a number as a data file writes it; `ValueError` for one written with an
    underscore (Python's float reads '1_0' as 10: a file's digits are never grouped)."""
    if "_" in text:
        raise ValueError(f"not a number: {text!r}")
    return float(text)


def _shown(value) -> str:
    return f"{type(value).__name__} {value!r}"


def flag(value, name: str) -> bool:
    """A `bool` (NumPy's too): ``"no"`` or ``1`` are refused, not read as true."""
    if isinstance(value, bool) or type(value).__name__ == "bool_":
        return bool(value)
    raise InputTypeError(f"{name}: expected True or False, got {_shown(value)}")


def number(
    value,
    name: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    unit: str = "",
    integer: bool = False,
):
    """A finite real number in [low, high] (``low_open``/``high_open``: bounds excluded);
    ``integer``: a whole number (returned as `int`)."""
    kind = "a whole number" if integer else "a finite number"
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Real)
        or (integer and not isinstance(value, numbers.Integral))
    ):
        raise InputTypeError(f"{name}: expected {kind}, got {_shown(value)}")
    if not math.isfinite(value):
        raise ModelInputError(f"{name}: expected {kind}, got {value!r}")
    below = low is not None and (value <= low if low_open else value < low)
    above = high is not None and (value >= high if high_open else value > high)
    if below or above:
        unit = f" {unit}" if unit else ""
        raise ModelInputError(f"{name}: must be {range_text(low, high, low_open, high_open)}{unit}, got {value!r}")
    return int(value) if integer else float(value)


def range_text(low, high, low_open=False, high_open=False) -> str:
    """``> 0``, ``>= 0``, ``>= 0 and < 1``, ... for the messages."""
    if low is not None and high is not None:
        return f"{'>' if low_open else '>='} {low:g} and {'<' if high_open else '<='} {high:g}"
    if low is not None:
        return f"{'>' if low_open else '>='} {low:g}"
    if high is not None:
        return f"{'<' if high_open else '<='} {high:g}"
    return "a finite number"


def name(value, what: str) -> str:
    """A name (a `str`), e.g. of a layout or solver."""
    if not isinstance(value, str):
        raise InputTypeError(f"{what}: expected a name (str), got {_shown(value)}")
    return value


def instance(value, kind, what: str, expected: str):
    """``value`` if it is a ``kind``, else `InputTypeError` saying what is expected."""
    if not isinstance(value, kind):
        raise InputTypeError(f"{what}: expected {expected}, got {_shown(value)}")
    return value
