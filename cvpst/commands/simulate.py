"""`cvpst simulate`: drive a cycle with a causal ratio policy (the baseline for the optimiser),
or with a schedule map (`cvpst schedule-map`) and its gap to the optimum."""

from __future__ import annotations

import sys

from cvpst.commands.common import (
    OutFolder,
    add_solution_arguments,
    cycle_from_args,
    cycles_from_args,
    report_solution,
    vehicle_from_args,
)
from cvpst.commands.trace_options import input_path
from ocp.control.baseline import POLICIES, simulate
from ocp.control.causal import ControllerSettings

HELP = "simulate a drive cycle with a causal ratio policy or schedule map; fuel, losses by component, files and figures"
#: the settings' API names -> the options that set them (for the messages)
OPTIONS = {
    "ControllerSettings.reserve_fraction": "--reserve-fraction",
    "ControllerSettings.acceleration_reserve_m_s2": "--acceleration-reserve-m-s2",
    "ControllerSettings.anticipation_s": "--anticipation-s",
    "ControllerSettings.preview_s": "--preview-s",
}


def add_arguments(p):
    add_solution_arguments(p)
    p.add_argument(
        "--ratio-policy",
        default=None,
        choices=list(POLICIES),
        help="min_engine_speed (default): lowest engine speed that meets the demand; "
        "best_efficiency: lowest fuel rate at each instant; receding_horizon: the DP over the "
        "trace the preview reads, from where the car is, replanned every 2 s",
    )
    p.add_argument(
        "--policy",
        metavar="DIR",
        type=input_path,
        help="drive with the schedule map in DIR (from `cvpst schedule-map`) instead; reports the gap to "
        "the optimum on the same cycle",
    )
    p.add_argument("--no-gap", action="store_true", help="with --policy: skip the optimum (and the gap)")
    d = ControllerSettings()
    g = p.add_argument_group(
        "reserve (a causal controller does not see the demand coming; what it keeps free for it "
        "costs fuel at every instant)"
    )
    g.add_argument(
        "--reserve-fraction",
        type=float,
        default=d.reserve_fraction,
        help=f"share of the most engine torque the car takes (full load, or the CVT's cap) kept free (default {d.reserve_fraction:g})",
    )
    g.add_argument(
        "--acceleration-reserve-m-s2",
        type=float,
        default=d.acceleration_reserve_m_s2,
        help="engine torque kept free for a step of the acceleration demand of this size at the present "
        f"speed, m/s^2 (default {d.acceleration_reserve_m_s2:g})",
    )
    g.add_argument(
        "--anticipation-s",
        type=float,
        default=d.anticipation_s,
        help=f"the demand's rising trend extrapolated this far near the limit, s (default {d.anticipation_s:g})",
    )
    g.add_argument(
        "--preview-s",
        type=float,
        default=d.preview_s,
        help="how far beyond the interval to come the controller reads the trace, s: the engine is brought "
        f"up in time for what it reads (default {d.preview_s:g}; 0: strictly causal)",
    )
    g.add_argument(
        "--rules-at-limit",
        action="store_true",
        help="where the preview reads the car at its limit, the rules' own choice; by default the "
        "receding horizon's plan decides there which intervals to give up",
    )


def controller_settings(args, min_dwell_s: float | None = None) -> ControllerSettings:
    """The causal loop's settings from the reserve options (the dwell: the policy's, if any)."""
    extra = {} if min_dwell_s is None else {"min_dwell_s": min_dwell_s}
    return ControllerSettings(
        reserve_fraction=args.reserve_fraction,
        anticipation_s=args.anticipation_s,
        acceleration_reserve_m_s2=args.acceleration_reserve_m_s2,
        preview_s=args.preview_s,
        plan_at_limit=not args.rules_at_limit,
        **extra,
    )


def run(args) -> int:
    if args.policy is None:
        if args.no_gap:
            from models.errors import ModelInputError

            raise ModelInputError("--no-gap goes with --policy")
        vehicle = vehicle_from_args(args)
        pieces = cycles_from_args(args)
        settings = controller_settings(args)
        with OutFolder(args.out) as out:
            for cycle in pieces:
                solution = simulate(
                    cycle,
                    args.layout,
                    args.ratio_policy or "min_engine_speed",
                    args.model,
                    vehicle,
                    args.allow_trace_miss,
                    settings,
                    args.start_temperature_C,
                )
                out.add(report_solution(solution, args, out.folder(cycle, len(pieces))))
        return 0
    return _run_policy(args)


def _run_policy(args) -> int:
    from models.vehicle_file import vehicle_spec
    from ocp.schedule_map import PolicyError, load_policy

    if args.ratio_policy is not None:
        raise PolicyError("--policy and --ratio-policy exclude each other: the schedule map sets mode and ratio")
    policy = load_policy(args.policy)
    if policy.layout != args.layout:
        raise PolicyError(f"{args.policy}: the policy was built for layout {policy.layout}, not --layout {args.layout}")
    vehicle = vehicle_from_args(args)
    trained = vehicle_spec(policy.vehicle)
    for what, theirs, ours in (("model", policy.model, args.model), ("vehicle", trained.name, vehicle.name)):
        if theirs != ours:
            print(
                f"cvpst simulate: note: the policy was trained with {what} {theirs}, simulating with {ours}",
                file=sys.stderr,
            )
    if trained.name == vehicle.name and trained.digest != vehicle.digest:
        print(
            f"cvpst simulate: note: the policy was trained with other numbers for vehicle {vehicle.name} (its "
            "file changed since?)",
            file=sys.stderr,
        )
    cycle = cycle_from_args(args)
    settings = controller_settings(args, policy.min_dwell_s)
    with OutFolder(args.out) as out:
        return _drive_policy(args, policy, cycle, settings, out, vehicle)


def _drive_policy(args, policy, cycle, settings, out, vehicle) -> int:
    from ocp.schedule_map import policy_gap, simulate_policy

    solution = simulate_policy(
        cycle, args.layout, policy, args.model, vehicle, args.allow_trace_miss, settings, args.start_temperature_C
    )
    solution.meta["policy_dir"] = str(args.policy)
    gap = None
    if not args.no_gap:
        print(f"cvpst simulate: optimising {cycle.name} ({policy.solver}) for the gap ...", file=sys.stderr, flush=True)
        gap, _ = policy_gap(
            cycle,
            args.layout,
            policy,
            args.model,
            vehicle,
            allow_trace_miss=args.allow_trace_miss,
            run=solution,
            settings=settings,
            start_temperature_C=args.start_temperature_C,
        )
        solution.meta.update(gap)
    out.add(report_solution(solution, args, out.path))
    if gap is not None:
        ratio = f"{gap['mode_switches'] / gap['optimum_mode_switches']:.2f}x" if gap["optimum_mode_switches"] else "n/a"
        print(
            f"  gap to the optimum ({gap['optimum_solver']}, {gap['gap_basis']}): fuel {gap['gap_policy_fuel_g']:.2f} g "
            f"against {gap['optimum_fuel_g']:.2f} g = {gap['fuel_gap_percent']:+.2f} %; mode switches "
            f"{gap['mode_switches']} against {gap['optimum_mode_switches']} ({ratio})"
        )
        if gap["gap_basis"] != "cycle demand" and gap["gap_policy_trace_miss"]:
            print(
                f"  on that demand the policy falls short at {gap['gap_policy_trace_miss']} more interval(s), "
                f"{gap['gap_policy_energy_short_J'] / 1e3:.1f} kJ"
            )
    return 0
