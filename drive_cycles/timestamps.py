"""Time as loggers write it: seconds since a start, epoch seconds or milliseconds, ISO 8601 date-times.

    t_s, info = read_times(cells, column, lines, path, header_line)

A time column of numbers with a unit (``t_s``, ``time [ms]``) is that many seconds. One
without a unit is read by its values (`drive_cycles.columns`): ISO 8601 date-times
(``2007-08-25 11:07:21``, ``2026-03-01T08:00:00.250+01:00``, ``...Z``), or numbers: epoch
stamps (from `EPOCH_MIN_S` on; milliseconds from `EPOCH_MS_MIN`), or, in a column named as
stamps or by the user, seconds since a start (not a spreadsheet's day numbers: refused,
`SPREADSHEET_DAYS`). Absolute stamps (date-times, epoch) become
seconds from the first sample, which is kept in ``info["start_time"]`` (ISO 8601; UTC where
the stamps give a zone or are epoch numbers, as written otherwise).
"""

from __future__ import annotations

import datetime
import decimal
import math

import numpy as np

from drive_cycles.columns import Column
from drive_cycles.errors import CycleError

#: numbers from here on are absolute stamps, not seconds since a start: 1e8 s is 3.2 years
#: (no trace is that long), as an epoch stamp 1973-03-03
EPOCH_MIN_S = 1e8
#: epoch stamps from here on are milliseconds (as seconds: the year 5138)
EPOCH_MS_MIN = 1e11
#: the one name whose numbers count from the GPS epoch, not the Unix one
GPS_EPOCH = datetime.datetime(1980, 1, 6, tzinfo=datetime.timezone.utc)
_UNIX_EPOCH = datetime.datetime(1970, 1, 1, tzinfo=datetime.timezone.utc)
#: a spreadsheet's day numbers count from 1899-12-30 (Excel, LibreOffice); 20000 to 80000 are
#: the years 1954 to 2119, where a trip's stamps would lie
SPREADSHEET_EPOCH = datetime.datetime(1899, 12, 30)
SPREADSHEET_DAYS = (20000.0, 80000.0)


def file_number(text: str) -> float:
    """``float(text)`` for a number as a log writes it; `ValueError` for one written with an
    underscore (Python's float reads '1_0' as 10: a log's digits are never grouped)."""
    if "_" in text:
        raise ValueError(f"not a number: {text!r}")
    return float(text)


def _float(text: str) -> float | None:
    try:
        return file_number(text)
    except ValueError:
        return None


def _iso(when: datetime.datetime) -> str:
    return when.isoformat()


def _date_times(cells: list[str], lines: list[int], at) -> tuple[np.ndarray, str]:
    """Seconds from the first of ISO 8601 date-times, and the first as ISO 8601."""
    stamps = []
    for text, line in zip(cells, lines):
        try:
            when = datetime.datetime.fromisoformat(text.strip().replace("z", "Z"))
        except ValueError:
            raise CycleError(
                f"{at(line)}: {text.strip()!r} is not an ISO 8601 date-time (such as "
                "2007-08-25 11:07:21 or 2007-08-25T11:07:21.5+02:00) nor a number"
            ) from None
        if stamps and (when.tzinfo is None) != (stamps[0].tzinfo is None):
            raise CycleError(
                f"{at(line)}: {text.strip()!r} mixes date-times with and without a time zone "
                f"(line {lines[0]}: {cells[0].strip()!r}); write them all in one form"
            )
        stamps.append(when)
    first = stamps[0]
    seconds = np.array([(s - first).total_seconds() for s in stamps])
    start = first.astimezone(datetime.timezone.utc) if first.tzinfo is not None else first
    return seconds, _iso(start)


def _refuse_spreadsheet_days(values: np.ndarray, first: str, at, line: int) -> None:
    """`CycleError` where the numbers are a spreadsheet's day numbers (`SPREADSHEET_DAYS`)
    a whole number of seconds apart (1 s to a minute between most; repeated stamps and gaps
    allowed): read as seconds, a trip of hours would last a fraction of a second."""
    steps = np.diff(values) * 86400.0
    if not (steps.size and np.all((values >= SPREADSHEET_DAYS[0]) & (values <= SPREADSHEET_DAYS[1]))):
        return
    whole = np.round(steps)
    if not (np.all(whole >= 0) and np.all(np.abs(steps - whole) <= 0.1) and 1 <= np.median(whole) <= 60):
        return
    when = SPREADSHEET_EPOCH + datetime.timedelta(days=float(values[0]))
    raise CycleError(
        f"{at(line)}: the times look like spreadsheet day numbers (days since 1899-12-30: {first} is "
        f"{when:%Y-%m-%d %H:%M:%S}, the samples {np.median(whole):g} s apart), not seconds; convert them "
        "to seconds, e.g. t_s = (day - first day) * 86400"
    )


def read_times(cells: list[str], column: Column, lines: list[int], path, header_line: int) -> tuple[np.ndarray, dict]:
    """(t in s, info) of a time column's cells (``lines``: their file lines; ``path`` and
    ``header_line``: for the messages). ``info``: ``time_kind`` ("seconds", "epoch",
    "date-time"), ``start_time`` and ``first_stamp`` (as written) for absolute stamps, and
    ``note`` where a unit was taken from the values."""

    def at(line):
        return f"{path}: line {line}, column {column.index + 1} ({column.header!r})"

    first = cells[0].strip()
    number = _float(first)
    if column.conversion is None and number is None:
        seconds, start = _date_times(cells, lines, at)
        return seconds, {"time_kind": "date-time", "start_time": start, "first_stamp": first}
    values = np.empty(len(cells))
    for k, (text, line) in enumerate(zip(cells, lines)):
        value = _float(text.strip())
        if value is None or not math.isfinite(value):
            what = "not a number" if value is None else "not a finite number"
            raise CycleError(
                f"{at(line)}: {text.strip()!r} is {what}"
                + ("" if column.conversion is not None or k else " nor an ISO 8601 date-time")
            )
        values[k] = value
    _refuse_spreadsheet_days(values, first, at, lines[0])
    info = {"time_kind": "seconds"}
    scale = column.conversion
    if scale is not None:
        absolute = values[0] * scale >= EPOCH_MIN_S
    else:
        absolute = values[0] >= EPOCH_MIN_S or column.header.lower().replace(" ", "_").startswith(
            ("unix_time", "epoch")
        )
        scale = 1e-3 if absolute and values[0] >= EPOCH_MS_MIN else 1.0
        if scale != 1.0:
            info["note"] = f"the time column {column.header!r} holds epoch stamps in milliseconds"
        elif not absolute and not column.stamp:
            raise CycleError(
                f"{at(header_line)}: the time column has no unit in its header and its numbers are not "
                "epoch stamps; write it as t_s or time [ms], or give --time-unit s|ms"
            )
        elif not absolute:
            info["note"] = (
                f"the time column {column.header!r} states no unit: read as seconds since a start "
                "(--time-unit ms for milliseconds)"
            )
    if not absolute:
        return values * scale, info
    # GPS time counts from 1980-01-06 without the leap seconds (18 s behind UTC since 2017)
    epoch = GPS_EPOCH if column.header.lower().startswith("gps") else _UNIX_EPOCH
    try:
        start = epoch + datetime.timedelta(seconds=float(values[0]) * scale)
    except OverflowError:
        raise CycleError(
            f"{at(lines[0])}: {first!r}, read as an epoch stamp in {'ms' if scale < 1.0 else 's'} since "
            f"{epoch.date().isoformat()}, lies outside the years 1 to 9999; check the time's unit or the column"
        ) from None
    info.update(time_kind="epoch", start_time=_iso(start), first_stamp=first)
    # the differences of the stamps as written: no digits lost to the epoch's size
    first_stamp = decimal.Decimal(first)
    return np.array(
        [float((decimal.Decimal(text.strip()) - first_stamp) * decimal.Decimal(scale)) for text in cells]
    ), info
