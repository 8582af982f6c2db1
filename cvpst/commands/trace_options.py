"""Command-line options for logged traces, shared by the commands that read a cycle.

    add_trace_options(parser)                  # --resample, --smooth, --max-gap-s, --gaps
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

import drive_cycles
from drive_cycles.logged import GAP_POLICIES

#: A duration: a number, optionally followed by ``s`` or ``ms`` (``1``, ``1s``, ``0.1s``, ``100ms``).
_DURATION = re.compile(r"^\s*(?P<number>[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)\s*(?P<unit>s|ms)?\s*$")


def seconds(text: str) -> float:
    """A positive duration in seconds from ``1``, ``1s``, ``0.1s`` or ``100ms``; for argparse
    (`argparse.ArgumentTypeError`, which argparse reports with the option's name)."""
    match = _DURATION.match(text)
    value = float(match["number"]) / (1000.0 if match["unit"] == "ms" else 1.0) if match else math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(
            f"expected a positive duration in seconds such as 1, 1s, 0.1s or 100ms, got {text!r}")
    return value


def add_trace_options(parser) -> None:
    """Add --resample, --smooth, --max-gap-s and --gaps to an argparse parser."""
    group = parser.add_argument_group("logged traces (applied in this order: gaps, smooth, resample; "
                                      "see docs/cycles.md)")
    group.add_argument("--max-gap-s", type=seconds, metavar="SECONDS",
                       help="a step longer than this is a time gap, handled as --gaps says "
                            f"(default {drive_cycles.DEFAULT_MAX_GAP_S:g} s once --gaps is given)")
    group.add_argument("--gaps", choices=GAP_POLICIES,
                       help="refuse a trace with time gaps (exit 2 naming them), or split it into "
                            "pieces NAME#1, NAME#2, ... (default: refuse once --max-gap-s is given; "
                            "without either, gaps are not handled)")
    group.add_argument("--smooth", type=seconds, metavar="SECONDS",
                       help="low-pass the speed: local-linear fit over a centred window of this "
                            "length (stops stay at zero)")
    group.add_argument("--resample", type=seconds, metavar="SECONDS",
                       help="interpolate linearly onto a uniform step (1, 1s, 0.1s, 100ms); the last "
                            "sample is kept as a shorter final step where the duration is not a multiple")


def apply_trace_options(args, cycle) -> list:
    """`cycle` prepared as the options in `args` say (`drive_cycles.prepare`): a list of
    cycles, one unless split at gaps."""
    handle_gaps = args.gaps is not None or args.max_gap_s is not None
    max_gap_s = (args.max_gap_s or drive_cycles.DEFAULT_MAX_GAP_S) if handle_gaps else None
    return drive_cycles.prepare(cycle, resample_s=args.resample, smooth_s=args.smooth,
                                max_gap_s=max_gap_s, gaps=args.gaps or "refuse")


def describe_preprocessing(cycles) -> str:
    """One line per prepared cycle naming what was done to it, ``none`` if nothing."""
    lines = []
    for cycle in cycles:
        records = cycle.metadata.get("preprocessing", [])
        done = "; ".join(
            record["op"] + "(" + ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                                           for k, v in record.items() if k != "op") + ")"
            for record in records)
        lines.append(f"  {cycle.name}: {done or 'none (used as read)'}")
    return "preprocessing, in order:\n" + "\n".join(lines)
