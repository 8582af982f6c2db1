"""Read a drive cycle from a user's log, refusing anything ambiguous.

    cycle = load("trip.csv")                                           # t_s + v_kmh columns
    cycle = load("day.csv")                                            # timestamp + speed_mph (a GPS logger)
    cycle = load("obd.csv", columns={"time": "RUN_TIME ()", "speed": "SPEED ()"}, speed_unit="kmh")
    cycle = load("trip.mf4", columns={"speed": "ESP_v_Signal", "altitude": "GPS_Alt"})   # cvpst[mdf]

A CSV log (docs/cycles.md): comma-separated, one header line, one sample per line; blank
lines and lines starting with ``#`` skipped; a UTF-8 byte-order mark accepted. Which column
is which quantity, in which unit (`drive_cycles.columns`): time and speed required, grade
and altitude optional, the others ignored. The time as loggers write it
(`drive_cycles.timestamps`); then the samples are checked (`drive_cycles.checks`: repeated
stamps merged, time order, speed, grade, acceleration). An MDF4 log (`drive_cycles.mdf`)
takes its channels' names from ``columns``.

Every rejection is a `CycleError` naming the file, the line (1-based, counted from the top
of the file as a text editor shows it, header and comments included) and the column; the
notes on what reading did (samples merged, sorted, units taken) are in
``metadata["notes"]``.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

from drive_cycles.checks import ACCEL_SPAN_S, LINE_NOTE, MAX_ACCEL_M_S2, Samples, checked
from drive_cycles.columns import accepted_headers, place_columns, unit_conversion
from drive_cycles.cycle import DriveCycle
from drive_cycles.errors import CycleError
from drive_cycles.timestamps import file_number, read_times

__all__ = [
    "ACCEL_SPAN_S",
    "MAX_ACCEL_M_S2",
    "MDF_SUFFIXES",
    "accepted_headers",
    "cycle_files",
    "load",
    "load_csv",
    "load_dir",
    "load_mdf",
    "trip_names",
]

#: the suffixes of MDF logs (`load_mdf`); every other file is read as CSV
MDF_SUFFIXES = (".mf4", ".mdf")
#: the suffixes of the logs a folder's traces are (`cycle_files`)
LOG_SUFFIXES = (".csv", *MDF_SUFFIXES)
#: the suffixes of spreadsheet workbooks, refused by `load_csv` (as is a file of their signatures)
WORKBOOK_SUFFIXES = (".xlsx", ".xlsm", ".xls")
#: the first bytes of a zip archive (an .xlsx/.xlsm workbook is one) and of an OLE2 file (an .xls)
ZIP_SIGNATURE, OLE2_SIGNATURE = b"PK\x03\x04", b"\xd0\xcf\x11\xe0\xa1\xb1\x1a\xe1"


def _refuse_binary(path: Path) -> None:
    """`CycleError` for a spreadsheet workbook (by its suffix or its first bytes) or another zip
    archive given as a CSV log: read as text it would be 'not UTF-8' or a header of noise."""
    import zipfile

    with open(path, "rb") as handle:
        head = handle.read(len(OLE2_SIGNATURE))
    workbook = path.suffix.lower() in WORKBOOK_SUFFIXES or head.startswith(OLE2_SIGNATURE)
    if not workbook and head.startswith(ZIP_SIGNATURE):
        try:
            with zipfile.ZipFile(path) as archive:
                workbook = any(n.startswith("xl/") for n in archive.namelist())
        except (zipfile.BadZipFile, OSError):
            workbook = False
        if not workbook:
            raise CycleError(f"{path}: a zip archive, not a CSV: unpack it and give the CSV inside")
    if workbook:
        raise CycleError(
            f"{path}: an Excel workbook, not a CSV: export it as CSV (comma-separated, decimals with a "
            "point, one header line such as 't_s,v_kmh')"
        )


def _rows(handle):
    """(line number, fields) of the non-blank, non-comment lines."""
    reader = csv.reader(handle)
    for fields in reader:
        if not fields or not "".join(fields).strip() or fields[0].lstrip().startswith("#"):
            continue
        yield reader.line_num, fields


def _numbers(path, column, data) -> np.ndarray:
    """The column's cells as numbers; `CycleError` at the first empty, non-numeric or
    non-finite cell."""
    out = np.empty(len(data))
    for k, (line, fields) in enumerate(data):
        at = f"{path}: line {line}, column {column.index + 1} ({column.header!r})"
        text = fields[column.index].strip() if column.index < len(fields) else ""
        if text == "":
            raise CycleError(f"{at}: empty cell {LINE_NOTE}")
        try:
            value = file_number(text)
        except ValueError:
            raise CycleError(f"{at}: {text!r} is not a number {LINE_NOTE}") from None
        if not math.isfinite(value):
            raise CycleError(f"{at}: {text!r} is not a finite number {LINE_NOTE}")
        out[k] = value
    return out


def _grade_rad(values: np.ndarray, conversion) -> np.ndarray:
    return np.arctan(values / 100.0) if conversion == "%" else values * conversion


def _cycle(
    samples: Samples, notes: list[str], path: Path, name: str | None, info: dict, sort: bool, max_accel_m_s2: float
) -> DriveCycle:
    samples, more = checked(samples, str(path), sort, max_accel_m_s2)
    notes = notes + more
    info = {**info, **({"notes": notes} if notes else {})}
    if samples.lines is not None:
        info["file_lines"] = samples.lines
    return DriveCycle(name or path.stem, samples.t_s, samples.v_m_s, samples.grade_rad, info, samples.altitude_m)


def load_csv(
    path,
    *,
    name: str | None = None,
    max_accel_m_s2: float = MAX_ACCEL_M_S2,
    metadata: dict | None = None,
    columns: dict | None = None,
    speed_unit: str | None = None,
    time_unit: str | None = None,
    sort: bool = False,
) -> DriveCycle:
    """Read a drive cycle from CSV (time, speed with its unit, optional grade and altitude),
    checking every cell; `max_accel_m_s2` bounds the mean |dv/dt| over every span of at
    least `ACCEL_SPAN_S` = 1 s between samples (default 6 m/s^2; 1 Hz: between neighbours).

    ``columns``: quantity ("time", "speed", "grade", "altitude") -> the header of its column,
    where the header is not one the reader places; ``speed_unit`` ("kmh", "mph", "m_s") and
    ``time_unit`` ("s", "ms"): the unit of a column whose header states none; ``sort``: put
    rows that go back in time in order instead of refusing them.

    Any increasing sampling is accepted (1 Hz, 10 Hz, irregular, with gaps; a time of
    seconds since a start need not start at zero; date-times and epoch stamps become seconds
    from the first, kept in ``metadata["start_time"]``), and so are stops at the start and
    end: what a logged trace is like is for `drive_cycles.describe` to report, and changing
    it is left to the explicit steps of `drive_cycles.prepare`. ``metadata["file_lines"]``
    holds the file line of each sample, for later messages.

    Raises `CycleError` naming file, line and column for: a missing file, a spreadsheet
    workbook (.xlsx, .xlsm, .xls, or their signature) or other zip archive, an empty file,
    missing or duplicated columns, a column with no or an unknown unit, empty, non-numeric
    or non-finite cells, a date-time that does not parse, negative speed, time going back
    (unless ``sort``), fewer than two samples, an acceleration beyond the limit, a grade of
    90 degrees or more.
    """
    path = Path(path)
    try:
        _refuse_binary(path)
        with open(path, newline="", encoding="utf-8-sig") as handle:
            rows = list(_rows(handle))
    except OSError as exc:
        raise CycleError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise CycleError(f"{path}: not a UTF-8 text file") from None
    except csv.Error as exc:
        raise CycleError(f"{path}: not a readable CSV file ({exc})") from None
    if not rows:
        raise CycleError(f"{path}: the file is empty (expected a header such as 't_s,v_kmh')")
    header_line, header = rows[0]
    if ",".join(header).strip().lower().startswith("sep="):
        raise CycleError(
            f"{path}: line {header_line}: {','.join(header)!r} is a spreadsheet's separator line, not a header: "
            "delete it (the header, such as 't_s,v_kmh', comes first; columns separated by commas, "
            f"decimals with a point) {LINE_NOTE}"
        )
    if len(header) == 1 and any(sep in header[0] for sep in ";\t"):
        raise CycleError(
            f"{path}: line {header_line} (header): columns must be separated by commas, found {header[0]!r} {LINE_NOTE}"
        )
    placed = place_columns(f"{path}: line {header_line}", header, columns, speed_unit, time_unit)
    data = rows[1:]
    if len(data) < 2:
        what = "no data rows" if not data else f"only one data row (line {data[0][0]})"
        raise CycleError(f"{path}: {what}; a cycle needs at least two samples {LINE_NOTE}")
    for line, fields in data:
        if len(fields) > len(header):
            raise CycleError(
                f"{path}: line {line}: {len(fields)} fields but the header "
                f"(line {header_line}) has {len(header)} {LINE_NOTE}"
            )
    lines = [line for line, _ in data]
    time = placed["time"]
    cells = []
    for line, fields in data:
        text = fields[time.index].strip() if time.index < len(fields) else ""
        if text == "":
            raise CycleError(f"{path}: line {line}, column {time.index + 1} ({time.header!r}): empty cell {LINE_NOTE}")
        cells.append(text)
    t_s, time_info = read_times(cells, time, lines, path, header_line)
    speed = placed["speed"]
    v_m_s = _numbers(path, speed, data) * speed.conversion
    grade = placed.get("grade")
    grade_rad = np.zeros(len(data)) if grade is None else _grade_rad(_numbers(path, grade, data), grade.conversion)
    altitude = placed.get("altitude")
    altitude_m = None if altitude is None else _numbers(path, altitude, data) * altitude.conversion
    notes = [time_info.pop("note")] if "note" in time_info else []
    notes += [
        f"the {q} column {c.header!r} states no unit: read in {c.unit}"
        for q, c in placed.items()
        if c.unit_from == "assumed"
    ]
    headers = {q: (c.index + 1, c.header) for q, c in placed.items()}
    samples = Samples(t_s, v_m_s, grade_rad, altitude_m, lines, headers)
    info = {"file": str(path), "columns": {q: c.header for q, c in placed.items()}, **time_info, **(metadata or {})}
    return _cycle(samples, notes, path, name, info, sort, max_accel_m_s2)


def load_mdf(
    path,
    *,
    columns: dict | None = None,
    name: str | None = None,
    max_accel_m_s2: float = MAX_ACCEL_M_S2,
    speed_unit: str | None = None,
    sort: bool = False,
    metadata: dict | None = None,
) -> DriveCycle:
    """Read a drive cycle from an MDF log (`drive_cycles.mdf`, ``cvpst[mdf]``): ``columns``
    names the channels (speed required; grade, altitude, time optional), each brought onto the
    speed channel's time stamps (the span every channel covers); the units as the channels
    state them, or ``speed_unit`` where the speed's states none. Then the checks of
    `load_csv`."""
    from drive_cycles.mdf import read_mdf

    path = Path(path)
    if not columns or "speed" not in columns:
        raise CycleError(
            f"{path}: an MDF log's channels are named with --columns speed=CHANNEL[,altitude=CHANNEL,"
            "grade=CHANNEL,time=CHANNEL] (in Python: columns={'speed': ...})"
        )
    trace = read_mdf(path, dict(columns), outside="trim")
    values = {}
    for quantity, raw in trace.values.items():
        unit = trace.units.get(quantity, "")
        option = speed_unit if quantity == "speed" else None
        conversion = (
            unit_conversion(quantity, unit) if unit else (unit_conversion(quantity, option) if option else None)
        )
        if conversion is None:
            give = " (give --speed-unit)" if quantity == "speed" and not unit else ""
            raise CycleError(
                f"{path}: channel {trace.channels[quantity]!r} ({quantity}): unit {unit!r} is not one "
                f"of {accepted_headers(quantity)}{give}"
            )
        values[quantity] = _grade_rad(raw, conversion) if quantity == "grade" else raw * conversion
    notes = (
        [f"the channels' common span: {trace.trimmed_s[0]:g} s cut at the start, {trace.trimmed_s[1]:g} s at the end"]
        if any(trace.trimmed_s)
        else []
    )
    samples = Samples(trace.t_s, values["speed"], values.get("grade", np.zeros(len(trace.t_s))), values.get("altitude"))
    info = {
        "file": str(path),
        "columns": dict(trace.channels),
        "time_kind": "mdf",
        **({"start_time": trace.start_time} if trace.start_time else {}),
        **(metadata or {}),
    }
    return _cycle(samples, notes, path, name, info, sort, max_accel_m_s2)


def load(path, **options) -> DriveCycle:
    """A log of any kind: MDF (`MDF_SUFFIXES`, `load_mdf`) or CSV (`load_csv`); ``options``
    as those take them (``time_unit`` is the CSV's)."""
    if Path(path).suffix.lower() in MDF_SUFFIXES:
        options.pop("time_unit", None)
        return load_mdf(path, **options)
    return load_csv(path, **options)


def cycle_files(pattern) -> list[Path]:
    """The trace files of ``pattern``: a folder (its logs, `LOG_SUFFIXES`, in it and in its
    sub-folders at any depth, e.g. one per vehicle; sorted by path) or a glob
    (``trips/2026-*.csv``; ``**`` any depth of folders, ``trips/**/*.csv``); `CycleError`
    where it names nothing."""
    import glob

    text = str(pattern)
    path = Path(text)
    if path.is_dir():
        files = sorted(
            p
            for p in path.rglob("*")
            if p.suffix.lower() in LOG_SUFFIXES
            and p.is_file()
            and not any(part.startswith(".") for part in p.relative_to(path).parts)
        )
    else:
        files = sorted(Path(p) for p in glob.glob(text, recursive=True) if Path(p).is_file())
    if not files:
        raise CycleError(
            f"{text}: no cycle file there (a folder of logs, {', '.join(LOG_SUFFIXES)}, or a glob such "
            "as 'trips/*.csv')"
        )
    return files


def _root(pattern, files: list[Path]) -> Path:
    """The folder the files of a pattern are counted from: the folder given, else theirs in common."""
    path = Path(str(pattern))
    return path.resolve() if path.is_dir() else Path(os.path.commonpath([p.parent.resolve() for p in files]))


def trip_names(files: list[Path]) -> list[str]:
    """A name per file: its stem, or where stems repeat (trips of one name in several
    folders) its path from the files' common folder without the suffix (``a/trip``)."""
    stems = [p.stem for p in files]
    root = Path(os.path.commonpath([p.parent.resolve() for p in files])) if files else Path()
    return [p.stem if stems.count(p.stem) == 1 else str(p.resolve().relative_to(root).with_suffix("")) for p in files]


def load_dir(pattern, **options) -> tuple[list[DriveCycle], list[dict]]:
    """Every trace of ``pattern`` (`cycle_files`), read with `load` (``options``), each
    named as `trip_names` says, its folder from the pattern's (``metadata["trip_folder"]``,
    ``"."`` for the top: the vehicle where a fleet keeps one folder per vehicle); a file that
    cannot be read does not stop the rest: returns (cycles, problems), each problem
    ``{"file": path, "reason": the CycleError's message (file, line, column)}``. Every file
    matched is one or the other."""
    cycles, problems = [], []
    files = cycle_files(pattern)
    root = _root(pattern, files)
    for path, name in zip(files, trip_names(files)):
        folder = path.resolve().parent.relative_to(root).as_posix()
        try:
            cycles.append(load(path, name=name, metadata={"trip_folder": folder}, **options))
        except CycleError as exc:
            problems.append({"file": str(path), "reason": str(exc), "trip_folder": folder})
    return cycles, problems
