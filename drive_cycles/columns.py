"""Which column of a log is which quantity, in which unit: the header, or the user's names.

A header names each column and its unit, as a suffix (``v_kmh``) or in brackets
(``speed [km/h]``, ``speed (km/h)``), case-insensitive (`accepted_headers`). A time column
of date-times or epoch stamps needs no unit (``timestamp``, ``datetime``, ``gps_time``,
...: `drive_cycles.timestamps` reads its values). Where the header is not one of these,
the user names the columns (``columns={"time": "RUN_TIME ()", "speed": "SPEED ()"}``,
``--columns time=RUN_TIME (),speed=SPEED ()``) and gives the units the header lacks
(``speed_unit``, ``time_unit``).
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass

from drive_cycles.errors import CycleError

#: the quantities of a trace; time and speed required
QUANTITIES = ("time", "speed", "grade", "altitude")

#: quantity -> names accepted in a header (case-insensitive). The time's second group
#: names stamps (date-times or epoch numbers), read by their values.
NAMES = {
    "time": ("t", "time"),
    "speed": ("v", "speed", "velocity"),
    "grade": ("grade", "slope"),
    "altitude": ("altitude", "alt", "elevation"),
}
STAMP_NAMES = ("timestamp", "time_stamp", "datetime", "date_time", "gps_time", "unix_time", "epoch")

#: quantity -> unit as a suffix (``v_kmh``) -> conversion to SI. Grade "%" (rise over run
#: x 100) is converted with atan(%/100), marked "%".
SUFFIX_UNITS = {
    "time": {"s": 1.0, "ms": 1e-3},
    "speed": {"kmh": 1 / 3.6, "m_s": 1.0, "mph": 0.44704},
    "grade": {"pct": "%", "rad": 1.0},
    "altitude": {"m": 1.0, "ft": 0.3048},
}
#: the same units as written in brackets or parentheses (``speed [km/h]``, ``grade (%)``),
#: and as MDF channels state them
BRACKET_UNITS = {
    "time": {"s": 1.0, "ms": 1e-3},
    "speed": {"km/h": 1 / 3.6, "m/s": 1.0, "mph": 0.44704},
    "grade": {"%": "%", "rad": 1.0},
    "altitude": {"m": 1.0, "ft": 0.3048},
}
#: the units the options ``speed_unit`` (--speed-unit) and ``time_unit`` (--time-unit) take
OPTION_UNITS = {"speed": ("kmh", "mph", "m_s"), "time": ("s", "ms")}
#: a named column without a unit in its header, where no option gives one: the unit taken (a
#: note says so); speed has none (it must be given)
ASSUMED_UNITS = {"time": "s", "grade": "pct", "altitude": "m"}


def _key(text: str) -> str:
    """Header normalised for lookup: lower case, no spaces, parentheses as brackets."""
    return re.sub(r"\s+", "", text.lower()).replace("(", "[").replace(")", "]")


#: every name (normalised), longest first, -> its quantity
_ALL_NAMES = sorted(
    [(n, q) for q, names in NAMES.items() for n in names] + [(n, "time") for n in STAMP_NAMES],
    key=lambda item: -len(item[0]),
)


def accepted_headers(quantity: str) -> str:
    """The header spellings accepted for `quantity`, for messages."""
    suffix = ", ".join(f"{NAMES[quantity][0]}_{u}" for u in SUFFIX_UNITS[quantity])
    bracket = ", ".join(f"{quantity} [{u}]" for u in BRACKET_UNITS[quantity])
    stamps = f"; or date-times / epoch stamps as {', '.join(STAMP_NAMES)}" if quantity == "time" else ""
    return (
        f"{suffix}, {bracket} (name any of {', '.join(NAMES[quantity])}; "
        f"unit as _suffix, [unit] or (unit); case-insensitive){stamps}"
    )


def unit_conversion(quantity: str, unit: str):
    """The conversion to SI of a unit as written (suffix, bracket or option spelling), or None."""
    unit = unit.strip().lower().replace(" ", "")
    return SUFFIX_UNITS[quantity].get(unit, BRACKET_UNITS[quantity].get(unit))


def parse_header(text: str) -> tuple[str | None, str | None, bool]:
    """(quantity, the unit as written or None, whether the name is a stamp name) of a
    header; (None, None, False) for a column we do not use."""
    key = _key(text)
    for name, quantity in _ALL_NAMES:
        stamp = name in STAMP_NAMES
        if key == name:
            return quantity, None, stamp
        if key.startswith(name + "_"):
            return quantity, key[len(name) + 1 :], stamp
        if key.startswith(name + "[") and key.endswith("]"):
            return quantity, key[len(name) + 1 : -1], stamp
    return None, None, False


@dataclass(frozen=True)
class Column:
    """A column of the file: its 0-based index, header text, and the unit's conversion to SI
    (None for a time read by its values: date-times, epoch stamps); `stamp` where a time
    column's numbers may be seconds since a start without a unit (a stamp name, or a
    column the user named); `unit_from` says where the unit came from (header, option,
    assumed, values, named)."""

    index: int
    header: str
    conversion: object
    stamp: bool = False
    unit_from: str = "header"
    unit: str = ""


def _nearest(name: str, headers: list[str]) -> str:
    close = difflib.get_close_matches(name, headers, n=3, cutoff=0.4)
    return f" (nearest: {', '.join(repr(c) for c in close)})" if close else ""


def _named_index(where: str, quantity: str, name: str, headers: list[str]) -> int:
    """The index of the header the user named: exactly, else the one equal once case and
    spaces are ignored."""
    stripped = [h.strip() for h in headers]
    if name.strip() in stripped:
        return stripped.index(name.strip())
    loose = [k for k, h in enumerate(headers) if _key(h) == _key(name)]
    if len(loose) == 1:
        return loose[0]
    found = ", ".join(repr(h) for h in stripped)
    raise CycleError(
        f"{where}: no column {name!r} (named for the {quantity} by --columns){_nearest(name, stripped)}; "
        f"the header has {found}"
    )


def _named_column(where: str, quantity: str, index: int, header: str, options: dict) -> Column:
    """A column the user named: the unit from its header, else the option, else assumed."""
    _, written, stamp = parse_header(header)
    from_header = unit_conversion(quantity, written) if written else None
    option = options.get(f"{quantity}_unit")
    if option is not None and from_header is not None and unit_conversion(quantity, option) != from_header:
        raise CycleError(
            f"{where}: the {quantity} column {header.strip()!r} states its unit ({written}) and "
            f"--{quantity}-unit says {option}; drop the option or correct the header"
        )
    if from_header is not None:
        return Column(index, header.strip(), from_header, stamp, "header", written)
    if option is not None:
        return Column(index, header.strip(), unit_conversion(quantity, option), stamp, "option", option)
    if quantity == "speed":
        raise CycleError(
            f"{where}: the speed column {header.strip()!r} states no unit; give it with --speed-unit "
            f"{'|'.join(OPTION_UNITS['speed'])} (in Python: speed_unit=...)"
        )
    if quantity == "time":  # read by its values: date-times, epoch stamps, else seconds since a start
        return Column(index, header.strip(), None, True, "named", "")
    unit = ASSUMED_UNITS[quantity]
    return Column(index, header.strip(), unit_conversion(quantity, unit), stamp, "assumed", unit)


def place_columns(
    where: str,
    headers: list[str],
    columns: dict | None = None,
    speed_unit: str | None = None,
    time_unit: str | None = None,
) -> dict[str, Column]:
    """quantity -> `Column` from the header line (``where``: the file and line, for the
    messages). ``columns``: quantity -> header the user named (the others found by their
    headers); ``speed_unit``/``time_unit``: the unit of a column whose header states none.
    `CycleError` for: a named column not there, a column with an unknown unit, two columns
    of one quantity, no time or speed column, a unit given twice differently."""
    options = {"speed_unit": speed_unit, "time_unit": time_unit}
    for quantity, unit in (("speed", speed_unit), ("time", time_unit)):
        if unit is not None and unit not in OPTION_UNITS[quantity]:
            raise CycleError(
                f"{where}: --{quantity}-unit {unit!r}: expected one of {', '.join(OPTION_UNITS[quantity])}"
            )
    columns = dict(columns or {})
    for quantity, name in columns.items():
        if quantity not in QUANTITIES:
            raise CycleError(f"{where}: --columns names {quantity!r}: expected {', '.join(QUANTITIES)}")
        if not isinstance(name, str) or not name.strip():
            raise CycleError(f"{where}: --columns {quantity}=: give the column's name")
    indices = {q: _named_index(where, q, name, headers) for q, name in columns.items()}
    for q, k in indices.items():
        first = next(p for p, j in indices.items() if j == k)
        if first != q:
            raise CycleError(
                f"{where}: --columns names column {k + 1} ({headers[k].strip()!r}) for both the {first} and the {q}"
            )
    found = {q: _named_column(where, q, k, headers[k], options) for q, k in indices.items()}
    named = {c.index for c in found.values()}
    for index, text in enumerate(headers):
        quantity, written, stamp = parse_header(text)
        if quantity is None or quantity in columns or index in named:
            continue
        at = f"{where}, column {index + 1} ({text.strip()!r})"
        if quantity in found:
            raise CycleError(
                f"{at}: a second {quantity} column (the first is column {found[quantity].index + 1}, "
                f"{found[quantity].header!r}); name the one to use with --columns {quantity}=NAME"
            )
        if written is None:
            option = options.get(f"{quantity}_unit")
            if option is not None:
                found[quantity] = Column(
                    index, text.strip(), unit_conversion(quantity, option), stamp, "option", option
                )
            elif quantity == "time":  # date-times or epoch stamps; numbers since a start need a unit
                found[quantity] = Column(index, text.strip(), None, stamp, "values", "")
            elif quantity == "altitude":  # GPS altitude is in metres (NMEA, GPX)
                found[quantity] = Column(index, text.strip(), 1.0, False, "assumed", "m")
            else:
                raise CycleError(
                    f"{at}: the {quantity} column has no unit in its header; accepted headers: "
                    f"{accepted_headers(quantity)}"
                    + (f"; or give --{quantity}-unit" if quantity in OPTION_UNITS else "")
                )
            continue
        conversion = unit_conversion(quantity, written)
        if conversion is None:
            raise CycleError(
                f"{at}: the {quantity} column has an unknown unit in its header; accepted headers: "
                f"{accepted_headers(quantity)}"
            )
        found[quantity] = Column(index, text.strip(), conversion, stamp, "header", written)
    for quantity in ("time", "speed"):
        if quantity not in found:
            seen = ", ".join(repr(h.strip()) for h in headers)
            raise CycleError(
                f"{where} (header): no {quantity} column among {seen}; accepted headers: "
                f"{accepted_headers(quantity)}; or name the columns with --columns time=NAME,speed=NAME "
                f"and give --speed-unit {'|'.join(OPTION_UNITS['speed'])}"
            )
    return found
