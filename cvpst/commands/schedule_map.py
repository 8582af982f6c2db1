"""`cvpst schedule-map`: a causal mode and ratio map distilled from optimal solutions."""

from __future__ import annotations

import sys
from pathlib import Path

from cvpst.commands.common import OutFolder
from ocp import SOLVERS
from ocp.schedule_map import MapSettings, plot_policy, save_policy, train_policy

HELP = (
    "build a causal schedule map (mode with hysteresis, engine-speed/ratio target over vehicle speed and wheel "
    "power demand) from the optimal solutions of training cycles"
)
#: the settings' API names -> the options that set them (for the messages)
#: what a policy folder holds (`--out`; an earlier policy there is replaced whole)
POLICY_FOLDER = ("policy.csv", "policy.json", "mode_regions.png", "ratio_surface.png", "training/")
OPTIONS = {
    "MapSettings.lock_engage": "--lock-engage",
    "MapSettings.lock_release": "--lock-release",
    "MapSettings.min_dwell_s": "--min-dwell-s",
}


def add_arguments(p):
    from models.layouts import LAYOUTS
    from cvpst.commands.common import add_start_temperature_argument, add_vehicle_argument
    from cvpst.commands.trace_options import add_trace_options
    from models.parameters import VARIANTS

    d = MapSettings()
    p.add_argument("--layout", required=True, choices=list(LAYOUTS))
    p.add_argument(
        "--train",
        required=True,
        metavar="LIST",
        help="comma-separated training cycles: shipped names (see `cvpst cycles`) or cycle files (.csv)",
    )
    p.add_argument("--out", metavar="DIR", help="policy folder (default out/schedule-map/<layout>)")
    p.add_argument(
        "--solver",
        default="dp",
        choices=list(SOLVERS),
        help="solver of the training optima: dp (default, 10-45 s a cycle) or nlp (slower, a little better)",
    )
    p.add_argument("--model", default="default", choices=list(VARIANTS), help="transmission model variant")
    add_vehicle_argument(p, " of the training optima")
    p.add_argument(
        "--allow-trace-miss",
        action="store_true",
        help="optimise training cycles the car cannot follow everywhere (as closely as it can)",
    )
    p.add_argument(
        "--lock-engage",
        type=float,
        default=d.lock_engage,
        help=f"lock score at which the lock engages (default {d.lock_engage})",
    )
    p.add_argument(
        "--lock-release",
        type=float,
        default=d.lock_release,
        help=f"lock score below which it is released (default {d.lock_release})",
    )
    p.add_argument(
        "--min-dwell-s",
        type=float,
        default=d.min_dwell_s,
        help=f"a mode is held at least this long where it can serve the demand, s (default {d.min_dwell_s})",
    )
    p.add_argument(
        "--no-check", action="store_true", help="skip running the map over its training cycles (the reproduction table)"
    )
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    add_start_temperature_argument(p)
    add_trace_options(p)


def run(args) -> int:
    from cvpst.commands.common import vehicle_from_args

    vehicle = vehicle_from_args(args)
    cycles = [piece for c in args.train.split(",") if c.strip() for piece in _training(args, c.strip())]
    settings = MapSettings(lock_engage=args.lock_engage, lock_release=args.lock_release, min_dwell_s=args.min_dwell_s)
    out = args.out if args.out is not None else f"out/schedule-map/{args.layout}"

    def progress(text):
        print(f"cvpst schedule-map: note: {text}", file=sys.stderr, flush=True)

    with OutFolder(out, POLICY_FOLDER) as folder:  # tested before training; written at once at the end
        policy, solutions, runs = train_policy(
            cycles,
            args.layout,
            args.solver,
            args.model,
            vehicle,
            settings,
            allow_trace_miss=args.allow_trace_miss,
            check=not args.no_check,
            progress=progress,
            start_temperature_C=args.start_temperature_C,
        )
        staged = Path(folder.path)
        paths = save_policy(policy, staged)
        for solution in solutions:
            paths += solution.save(staged / "training" / solution.summary["cycle"])
        if not args.no_plots:
            paths += plot_policy(policy, solutions, staged)
        folder.add(paths)
        _print_training(args, policy, solutions, runs)
    return 0


def _training(args, item: str) -> list:
    """A training cycle: a log read and prepared as the trace options say (its pieces, where
    split at its gaps); a shipped cycle's name as it is, or where a trace option is given the
    cycle prepared as it says (as `study_cycles` does for the other commands: never ignored)."""
    import drive_cycles
    from cvpst.commands.common import prepared, trace_options_given
    from cvpst.commands.trace_options import check_grade_options, read_trace

    if Path(item).suffix.lower() in (".csv", *drive_cycles.reader.MDF_SUFFIXES) or Path(item).is_file():
        return prepared(args, read_trace(args, item))
    check_grade_options(args, item, logged=False)
    if trace_options_given(args):
        return prepared(args, drive_cycles.get(item), logged=False)
    return [item]


def _print_training(args, policy, solutions, runs) -> None:
    print(f"{args.layout}: schedule map from {len(solutions)} optimal solution(s) ({args.solver}, model {args.model})")
    if runs:
        print(
            f"  {'cycle':14s} {'optimum g':>10s} {'policy g':>10s} {'gap %':>7s} {'optimum sw':>10s} {'policy sw':>9s}"
        )
        for record in policy.training:
            print(
                f"  {record['cycle']:14s} {record['optimum_fuel_g']:10.2f} {record['policy_fuel_g']:10.2f} "
                f"{record['fuel_gap_percent']:7.2f} {record['optimum_mode_switches']:10d} "
                f"{record['policy_mode_switches']:9d}"
            )
