"""`cvpst compare`: every layout optimised over every cycle, saved pair by pair, and the study report."""

from __future__ import annotations

import os
from pathlib import Path
import sys

from cvpst.commands.trace_options import input_path

HELP = "optimise every (layout, cycle) pair and write comparison.csv, report.md/html and figures"
#: after an interrupt (exit status 130)
RESUME = "the finished pairs are kept: rerun the same command to resume"
#: the API's names -> the options that set them (for the messages)
OPTIONS = {
    "compare: out_dir": "--out",
    "compare: workers": "--workers",
    "final drive": "--final-drive",
    "compare: min_top_speed_kmh": "--min-top-speed-kmh",
    "compare: start_temperature_C": "--start-temperature-C",
}


def add_arguments(p):
    from cvpst.commands.common import add_start_temperature_argument, add_study_arguments

    add_study_arguments(p, "all", "all", ", the shaft_cvt baseline included")
    _add_pair_arguments(p)
    _add_display_arguments(p)
    _add_trip_arguments(p)
    _add_final_drive_arguments(p)
    p.add_argument(
        "--group-by",
        choices=["none", "folder"],
        default=None,
        help="fleet.csv per folder of --cycle-dir's trips (one folder per vehicle) beside the fleet's total "
        "(folder), or one table (none; default: as the study was last asked)",
    )
    add_start_temperature_argument(p)


def _add_pair_arguments(p) -> None:
    """How each pair is solved and where: the model variants, the solver, the vehicle, the
    study directory, the workers and scheduler, trace misses and retries."""
    from cvpst.commands.common import add_vehicle_argument
    from models.parameters import VARIANTS
    from ocp import SOLVERS

    p.add_argument(
        "--model",
        metavar="LIST",
        default="default",
        help=f"transmission model variant(s), comma-separated or 'all' ({', '.join(VARIANTS)}; default: "
        f"default). Pairs of other variants join the same study.",
    )
    p.add_argument(
        "--solver",
        default="dp",
        choices=list(SOLVERS),
        help="dp: dynamic programming (default); nlp: one IPOPT problem per pair",
    )
    add_vehicle_argument(p, " of every pair")
    p.add_argument(
        "--out",
        metavar="DIR",
        default="out/compare",
        help="study directory (default out/compare); finished pairs in it are reused",
    )
    p.add_argument(
        "--workers",
        "--jobs",
        dest="workers",
        type=int,
        default=os.cpu_count() or 1,
        metavar="N",
        help="worker processes of the local Dask cluster (default: the machine's CPU count, here "
        f"{os.cpu_count() or 1}; 1: in this process); --jobs is its older name",
    )
    p.add_argument(
        "--scheduler",
        default="local",
        metavar="local|serial|ADDRESS",
        help="where the pairs run: a local Dask cluster (default), this process (serial), or a running "
        "Dask scheduler's address, e.g. tcp://host:8786 (workers started with `dask worker`; the "
        "study folder on a file system they share)",
    )
    p.add_argument(
        "--allow-trace-miss",
        action="store_true",
        help="follow every cycle as closely as the car can (default: only us06; a miss elsewhere fails the pair)",
    )
    p.add_argument("--retry-failed", action="store_true", help="solve again the pairs that failed in an earlier run")


def _add_display_arguments(p) -> None:
    """What the run shows: the trace figure's cycle, the thesis-style maps, the progress bar."""
    p.add_argument(
        "--trace-cycle",
        metavar="NAME",
        default=None,
        help="cycle of the ratio/mode/engine-speed trace figure (default wltc_class3b)",
    )
    p.add_argument(
        "--maps",
        default="missing",
        choices=["missing", "always", "never"],
        help="thesis-style efficiency maps: draw when missing (default), always, never",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _add_trip_arguments(p) -> None:
    """A folder of trips (a fleet) to compare over, and the layout the fleet's savings are taken against."""
    p.add_argument(
        "--cycle-dir",
        metavar="DIR|GLOB",
        type=input_path,
        default=None,
        help="every trace of a folder (its *.csv) or a glob ('trips/*.csv'), e.g. a fleet's logged trips; "
        "a file that cannot be read is reported in the study and skipped; the trips are followed as "
        "closely as the car can (--allow-trace-miss), those with a miss counted apart in fleet.csv",
    )
    p.add_argument(
        "--fleet-reference",
        metavar="LAYOUT",
        default=None,
        help="the layout each trip's saving is taken against in fleet.csv (default: shaft_cvt if "
        "compared, else the first of --layouts)",
    )


def _add_final_drive_arguments(p) -> None:
    """The final drive of every layout: the rule, one ratio, or sized for equal performance."""
    p.add_argument(
        "--final-drive",
        default="rule",
        metavar="rule|VALUE|equal:METRIC",
        help="the final drive of every layout: the vehicle's rule (default), one ratio for all, or sized "
        "for equal performance, e.g. equal:max_launch_accel_m_s2 or equal:t_0_100_s (both comparisons "
        "then side by side in the report; docs/performance.md)",
    )
    p.add_argument(
        "--min-top-speed-kmh",
        type=float,
        default=None,
        metavar="KMH",
        help="with equal:METRIC: the lowest top speed a sized final drive may leave (default: the largest "
        "speed of the cycles)",
    )
    p.add_argument(
        "--final-drive-reference",
        default="shaft_cvt",
        metavar="LAYOUT",
        help="with equal:METRIC: the layout whose figure the others are sized to (default shaft_cvt)",
    )


#: the most pairs printed one by one; a larger study (a fleet) prints its fleet.csv
PRINTED_PAIRS = 60


def print_table(table, out, grouped: bool = False) -> None:
    if (len(table) > PRINTED_PAIRS or grouped) and (Path(out) / "fleet.csv").exists():
        import pandas as pd

        per = "per folder and layout" if grouped else "per layout"
        print(f"{len(table)} pairs; {per} (fleet.csv; every pair in comparison.csv):")
        print(pd.read_csv(Path(out) / "fleet.csv").to_string(index=False, float_format=lambda x: f"{x:.3f}"))
        return
    cols = [
        "cycle",
        "layout",
        "model",
        "success",
        "fuel_L_per_100km",
        "co2_g_per_km",
        "loss_total_kJ",
        "lock_time_fraction",
        "mode_switches",
        "trace_miss_count",
    ]
    print(table[cols].to_string(index=False, float_format=lambda x: f"{x:.3f}"))


def run(args) -> int:
    from cvpst.commands.common import study_cycles, vehicle_from_args
    from cvpst.compare import compare

    from cvpst.commands.common import cycle_dir_from_args

    vehicle = vehicle_from_args(args)
    cycles, cycle_files = study_cycles(args)
    trips, skipped = cycle_dir_from_args(args)
    if args.cycle_dir and not trips:
        from cvpst.compare import CompareError

        raise CompareError(f"compare: no usable trace in --cycle-dir {args.cycle_dir} ({len(skipped)} skipped)")
    cycle_files = [*cycle_files, *trips]
    table = compare(
        cycles,
        args.layouts,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        solver=args.solver,
        models=args.model,
        cycle_files=cycle_files,
        vehicle=vehicle,
        allow_trace_miss=True if args.allow_trace_miss or args.cycle_dir else None,
        retry_failed=args.retry_failed,
        trace_cycle=args.trace_cycle,
        progress=not args.no_progress,
        thesis_maps=args.maps,
        final_drive=args.final_drive,
        min_top_speed_kmh=args.min_top_speed_kmh,
        final_drive_reference=args.final_drive_reference,
        skipped_cycles=skipped,
        fleet_reference=args.fleet_reference,
        start_temperature_C=args.start_temperature_C,
        group_by=args.group_by,
    )
    from cvpst.commands.common import listing

    print_table(table, args.out, grouped=args.group_by == "folder")
    print(listing(args.out, ("report.md", "report.html", "comparison.csv", "fleet.csv", "figures/")))
    failed = table[~table["success"]]
    if len(failed):
        print(
            f"cvpst compare: {len(failed)} pair(s) failed (recorded in the report; --retry-failed solves them "
            f"again): " + ", ".join(failed["pair"]),
            file=sys.stderr,
        )
        return 1
    return 0
