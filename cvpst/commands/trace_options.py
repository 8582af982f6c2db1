"""Command-line options for logged traces, shared by the commands that read a cycle.

    add_trace_options(parser)                  # --columns, --speed-unit, --time-unit, --sort (reading);
                                               # --gaps, --max-gap-s, --grade-from, --smooth, --resample
    cycle = read_trace(args, path)             # drive_cycles.load with the reading options, notes said
    cycles = apply_trace_options(args, cycle)  # -> list[DriveCycle], via drive_cycles.prepare

Gaps are handled only when asked (``--gaps`` or ``--max-gap-s`` given): then a step
longer than ``--max-gap-s`` (default `drive_cycles.DEFAULT_MAX_GAP_S`) is refused, or the
trace split there with ``--gaps split``. Without them the trace is used as read
(`cvpst cycles --file` reports its gaps). Order and meaning: docs/cycles.md.
"""

from __future__ import annotations

import argparse
import math
import re
import sys

import drive_cycles
import drive_cycles.columns
from drive_cycles.prepare import GAP_POLICIES, GRADE_SOURCES

#: A duration: a number, optionally followed by ``s`` or ``ms`` (``1``, ``1s``, ``0.1s``, ``100ms``).
_DURATION = re.compile(r"^\s*(?P<number>[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)\s*(?P<unit>s|ms)?\s*$")


def seconds(text: str) -> float:
    """A positive duration in seconds from ``1``, ``1s``, ``0.1s`` or ``100ms``; for argparse
    (`argparse.ArgumentTypeError`, which argparse reports with the option's name)."""
    match = _DURATION.match(text)
    value = float(match["number"]) / (1000.0 if match["unit"] == "ms" else 1.0) if match else math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(
            f"expected a positive duration in seconds such as 1, 1s, 0.1s or 100ms, got {text!r}"
        )
    return value


def input_path(text: str) -> str:
    """A path to read, for argparse: an empty one (an unset shell variable) refused, never read as
    the working directory nor as the option left out."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a path, got {text!r} (an unset shell variable?)")
    return text


def column_names(text: str) -> dict[str, str]:
    """``time=NAME,speed=NAME[,grade=NAME][,altitude=NAME]`` as {quantity: name}; for argparse."""
    names = {}
    for item in text.split(","):
        quantity, sep, name = item.partition("=")
        quantity = quantity.strip().lower()
        if not sep or not name.strip() or quantity not in drive_cycles.columns.QUANTITIES:
            raise argparse.ArgumentTypeError(
                f"{item.strip()!r}: expected QUANTITY=NAME, QUANTITY one of {', '.join(drive_cycles.columns.QUANTITIES)}"
                " (e.g. time=RUN_TIME,speed=SPEED)"
            )
        if quantity in names:
            raise argparse.ArgumentTypeError(f"{quantity} named twice in {text!r}")
        names[quantity] = name.strip()
    return names


def add_trace_options(parser) -> None:
    """Add the reading options (--columns, --speed-unit, --time-unit, --sort) and the
    preparing ones (--max-gap-s, --gaps, --grade-from, --grade-window-m, --smooth,
    --resample) to an argparse parser."""
    read = parser.add_argument_group("reading logs (docs/cycles.md)")
    read.add_argument(
        "--columns",
        type=column_names,
        metavar="time=NAME,speed=NAME[,grade=NAME][,altitude=NAME]",
        help="the columns (MDF: the channels) of the quantities where the header is not one the reader "
        "places, e.g. 'time=RUN_TIME (),speed=SPEED ()'",
    )
    read.add_argument(
        "--speed-unit",
        choices=drive_cycles.columns.OPTION_UNITS["speed"],
        help="the unit of a speed column whose header states none",
    )
    read.add_argument(
        "--time-unit",
        choices=drive_cycles.columns.OPTION_UNITS["time"],
        help="the unit of a time column of numbers whose header states none",
    )
    read.add_argument(
        "--sort",
        action="store_true",
        help="put rows that go back in time in order (default: refuse them, naming the line)",
    )
    group = parser.add_argument_group(
        "logged traces (applied in this order: gaps, grade, smooth, resample; see docs/cycles.md)"
    )
    group.add_argument(
        "--max-gap-s",
        type=seconds,
        metavar="SECONDS",
        help="a step longer than this is a time gap, handled as --gaps says "
        f"(default {drive_cycles.DEFAULT_MAX_GAP_S:g} s once --gaps is given)",
    )
    group.add_argument(
        "--gaps",
        choices=GAP_POLICIES,
        help="refuse a trace with time gaps (exit 2 naming them), or split it into "
        "pieces NAME#1, NAME#2, ... (default: refuse once --max-gap-s is given; "
        "without either, gaps are not handled)",
    )
    group.add_argument(
        "--grade-from",
        choices=GRADE_SOURCES,
        default="column",
        help="the road grade: as read (a grade column, else a flat road; default), or derived from "
        "the log's altitude over distance (a GPS log)",
    )
    group.add_argument(
        "--grade-window-m",
        type=float,
        metavar="M",
        help="with --grade-from altitude: the distance the altitude is smoothed over (default "
        f"{drive_cycles.GRADE_WINDOW_M:g} m, docs/cycles.md)",
    )
    group.add_argument(
        "--smooth",
        type=seconds,
        metavar="SECONDS",
        help="low-pass the speed: local-linear fit over a centred window of this length (stops stay at zero)",
    )
    group.add_argument(
        "--resample",
        type=seconds,
        metavar="SECONDS",
        help="interpolate linearly onto a uniform step (1, 1s, 0.1s, 100ms); the last "
        "sample is kept as a shorter final step where the duration is not a multiple",
    )


def read_options(args) -> dict:
    """The keyword arguments of `drive_cycles.load` the reading options give."""
    return {"columns": args.columns, "speed_unit": args.speed_unit, "time_unit": args.time_unit, "sort": args.sort}


def read_trace(args, path, **more):
    """The log at ``path`` read with the reading options (`drive_cycles.load`); its notes
    (samples merged, sorted, units taken) on stderr."""
    cycle = drive_cycles.load(path, **read_options(args), **more)
    for note in cycle.metadata.get("notes", []):
        print(f"cvpst: note: {path}: {note}", file=sys.stderr)
    return cycle


def check_grade_options(args, name: str, logged: bool = True) -> None:
    """`CycleError` where the grade options would be ignored: ``--grade-window-m`` without
    ``--grade-from altitude``, or ``--grade-from altitude`` on the shipped cycle ``name``."""
    if args.grade_window_m is not None and args.grade_from != "altitude":
        raise drive_cycles.CycleError("--grade-window-m goes with --grade-from altitude (it smooths the altitude)")
    if args.grade_from == "altitude" and not logged:
        raise drive_cycles.CycleError(
            f"--grade-from altitude: {name} is a shipped cycle, with no altitude (its grade is its own); "
            "the option goes with a logged trace (--cycle-file, --cycle-dir, cycles --file)"
        )


def apply_trace_options(args, cycle, logged: bool = True) -> list:
    """`cycle` prepared as the options in `args` say (`drive_cycles.prepare`): a list of
    cycles, one unless split at gaps. A shipped cycle (not ``logged``) keeps its grade."""
    check_grade_options(args, cycle.name, logged)
    handle_gaps = args.gaps is not None or args.max_gap_s is not None
    max_gap_s = (args.max_gap_s or drive_cycles.DEFAULT_MAX_GAP_S) if handle_gaps else None
    return drive_cycles.prepare(
        cycle,
        resample_s=args.resample,
        smooth_s=args.smooth,
        max_gap_s=max_gap_s,
        gaps=args.gaps or "refuse",
        grade_from=args.grade_from if logged else "column",
        grade_window_m=drive_cycles.GRADE_WINDOW_M if args.grade_window_m is None else args.grade_window_m,
    )


def describe_preprocessing(cycles) -> str:
    """One line per prepared cycle naming what was done to it, ``none`` if nothing."""
    lines = []
    for cycle in cycles:
        records = cycle.metadata.get("preprocessing", [])
        done = "; ".join(
            record["op"]
            + "("
            + ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in record.items() if k != "op")
            + ")"
            for record in records
        )
        climb = drive_cycles.climb_descent_m(cycle.t_s, cycle.v_m_s, cycle.grade_rad)
        grade = f"; grade: {climb[0]:.1f} m of climb, {climb[1]:.1f} m of descent" if any(climb) else ""
        lines.append(f"  {cycle.name}: {done or 'none (used as read)'}{grade}")
    return "preprocessing, in order:\n" + "\n".join(lines)
