"""`cvpst cycles`: the shipped drive cycles, or a user's file, with their wheel energies.

One row per cycle: duration, distance (trapezoidal integral of the trace), top and mean
speed (distance / duration), idle fraction (share of time with interval mean speed
below `drive_cycles.IDLE_SPEED_M_S` = 0.1 m/s), and the traction and braking energy at
the wheels of the chosen vehicle (quasi-static step, `models.vehicle.wheel_demand`).
With `--file`, the trace report (`drive_cycles.describe`) of the file as read follows
the table, then what was done to it (`--resample`, `--smooth`, `--gaps`, ...);
`--json` writes that report as JSON.
"""

from __future__ import annotations

import json
import sys

import pandas as pd

import drive_cycles
from cvpst.commands.common import output_file
from cvpst.commands.trace_options import (
    add_trace_options,
    apply_trace_options,
    describe_preprocessing,
    input_path,
    read_trace,
)
from drive_cycles.checks import ACCEL_SPAN_S, MAX_ACCEL_M_S2
from models.vehicle import wheel_demand

HELP = "list the drive cycles (or check a CSV file) with distance, speeds and wheel energies"

#: Decimals shown in the table (the CSV keeps 6 significant digits).
_DECIMALS = {
    "duration_s": 1,
    "distance_km": 3,
    "max_speed_kmh": 1,
    "mean_speed_kmh": 1,
    "idle_fraction": 3,
    "max_accel_m_s2": 2,
    "traction_energy_kJ": 0,
    "braking_energy_kJ": 0,
    "max_wheel_power_kW": 1,
}


def add_arguments(parser) -> None:
    from cvpst.commands.common import add_vehicle_argument

    add_vehicle_argument(parser, " for the wheel energies")
    parser.add_argument("--csv", metavar="PATH|-", help="write the table as CSV to PATH, '-' for stdout")
    parser.add_argument(
        "--file",
        metavar="PATH",
        type=input_path,
        help="check this cycle file (t_s + v_kmh columns, see docs/cycles.md) "
        "and report it instead of the shipped cycles",
    )
    parser.add_argument(
        "--json", metavar="PATH|-", help="with --file: write the trace report as JSON to PATH, '-' for stdout"
    )
    parser.add_argument(
        "--dt-s",
        type=float,
        metavar="STEP",
        help="resample every cycle to this time step first (s); it must divide "
        "the duration (--resample does not ask that)",
    )
    parser.add_argument(
        "--max-accel-m-s2",
        type=float,
        default=MAX_ACCEL_M_S2,
        metavar="A",
        help=f"with --file: reject a mean |dv/dt| above A over any span of at least "
        f"{ACCEL_SPAN_S:g} s (default {MAX_ACCEL_M_S2:g} m/s^2)",
    )
    add_trace_options(parser)


def summary_row(cycle, vehicle) -> dict:
    """The report row of one cycle, in report units (km, km/h, kJ, kW)."""
    demand = wheel_demand(cycle, vehicle)
    return {
        "name": cycle.name,
        "duration_s": cycle.duration_s,
        "distance_km": cycle.distance_m / 1e3,
        "max_speed_kmh": cycle.max_speed_m_s * 3.6,
        "mean_speed_kmh": cycle.mean_speed_m_s * 3.6,
        "idle_fraction": cycle.idle_fraction(),
        "max_accel_m_s2": float(max(abs(cycle.acceleration_m_s2))),
        "traction_energy_kJ": demand.traction_energy_J / 1e3,
        "braking_energy_kJ": demand.braking_energy_J / 1e3,
        "max_wheel_power_kW": float(max(demand.wheel_power_W)) / 1e3,
    }


def _usage_error(message: str) -> int:
    print(f"cvpst cycles: error: {message}", file=sys.stderr)
    return 2


def _write(target: str, text: str) -> None:
    if target == "-":
        sys.stdout.write(text)
    else:
        with output_file(target, "--json") as path, open(path, "w", encoding="utf-8") as handle:
            handle.write(text)


def run(args) -> int:
    if args.dt_s is not None and args.resample is not None:
        return _usage_error("give --dt-s or --resample, not both")
    if args.json is not None and not args.file:
        return _usage_error("--json writes the trace report of a --file")
    if args.json == "-" and args.csv == "-":
        return _usage_error("--csv - and --json - cannot both write to stdout")
    from cvpst.commands.common import noise_notes, vehicle_from_args

    vehicle = vehicle_from_args(args).vehicle
    if args.file:
        loaded = [read_trace(args, args.file, max_accel_m_s2=args.max_accel_m_s2)]
    else:
        loaded = [drive_cycles.get(name) for name in drive_cycles.names(extra=True)]
    cycles = [piece for cycle in loaded for piece in apply_trace_options(args, cycle, logged=bool(args.file))]
    if args.dt_s is not None:
        cycles = [cycle.resample(args.dt_s) for cycle in cycles]
    table = pd.DataFrame([summary_row(cycle, vehicle) for cycle in cycles])
    # stdout carries one machine-readable output when one goes there; the words go to stderr then
    words = sys.stderr if "-" in (args.csv, args.json) else sys.stdout

    if args.csv is None:
        print(table.round(_DECIMALS).to_string(index=False), file=words)
    else:
        with output_file(args.csv) as path:  # PATH replaced whole, or an error naming it (exit 1)
            table.to_csv(sys.stdout if path == "-" else path, index=False, float_format="%.6g")
    if args.file:
        report = drive_cycles.describe(loaded[0], args.max_gap_s or drive_cycles.DEFAULT_MAX_GAP_S)
        print("\n" + report.to_text() + "\n" + describe_preprocessing(cycles), file=words)
        noise_notes(cycles, file=words)
        if args.json is not None:
            prepared = [
                {
                    "name": c.name,
                    "preprocessing": c.metadata.get("preprocessing", []),
                    **dict(zip(("climb_m", "descent_m"), drive_cycles.climb_descent_m(c.t_s, c.v_m_s, c.grade_rad))),
                }
                for c in cycles
            ]
            _write(args.json, json.dumps({**report.to_dict(), "prepared": prepared}, indent=2) + "\n")
    return 0
