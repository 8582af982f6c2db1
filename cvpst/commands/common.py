"""Argument helpers shared by the sub-commands."""

from __future__ import annotations

import argparse
import contextlib
import sys

import numpy as np
import pandas as pd

from cvpst.commands.trace_options import add_trace_options, apply_trace_options, input_path


def number_list(text: str) -> np.ndarray:
    """`1,2,3` or `start:stop:step` (stop included) -> array; `--torque-nm=-60,0,60` works."""
    try:
        if ":" in text:
            parts = [float(x) for x in text.split(":")]
            if len(parts) != 3 or not np.all(np.isfinite(parts)) or parts[2] <= 0:
                raise ValueError
            start, stop, step = parts
            count = int(np.floor((stop - start) / step + 1e-9)) + 1
            if count < 1:
                raise ValueError
            return start + step * np.arange(count)
        values = np.array([float(x) for x in text.split(",") if x.strip() != ""])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a list: give comma-separated numbers or start:stop:step (step > 0)"
        ) from None
    if values.size == 0:
        raise argparse.ArgumentTypeError(f"{text!r} is an empty list: give at least one number")
    if not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"{text!r} holds a value that is not a finite number")
    return values


@contextlib.contextmanager
def output_file(path: str | None, option: str = "--csv"):
    """For ``--csv PATH``: a temporary file beside PATH, created now (before the work) and
    replacing PATH at the end (`ocp.files.atomic_file`; an empty PATH is refused); '-'
    (stdout) and None pass through."""
    if path is None or path == "-":
        yield path
        return
    from ocp.files import atomic_file

    with atomic_file(path, option) as tmp:
        yield str(tmp)


def write_table(
    frame: pd.DataFrame, csv_path: str | None, float_format: str | None = None, shown: str | None = None
) -> None:
    """CSV to a path or stdout ('-') at full precision, else a readable table on stdout;
    ``shown``: the path to name (where a temporary file of `output_file` lands)."""
    if csv_path == "-":
        frame.to_csv(sys.stdout, index=False, float_format="%.17g")
    elif csv_path:
        frame.to_csv(csv_path, index=False, float_format="%.17g")
        print(f"wrote {len(frame)} rows to {shown or csv_path}", file=sys.stderr)
    else:
        print(frame.to_string(index=False, float_format=float_format))


def listing(folder, names) -> str:
    """The line a command ends with: what ``folder`` holds of ``names`` (a writer's own names
    or patterns, in their order; ``"dir/"`` a folder) as ``folder/first, second, dir/``.
    After a write these are what was written, no more (`ocp.files.atomic_folder` removes
    its own entries that were not written again)."""
    from pathlib import Path

    found = []
    for pattern in names:
        found += [
            p
            for p in sorted(Path(folder).glob(pattern.rstrip("/")))
            if p not in found and (p.is_dir() or not pattern.endswith("/"))
        ]
    shown = [p.name + ("/" if p.is_dir() else "") for p in found]
    return f"{folder}/" + ", ".join(shown) if shown else f"{folder}: nothing written"


def add_vehicle_argument(p, purpose: str = "") -> None:
    """--vehicle NAME|FILE: a shipped vehicle or a vehicle file (docs/vehicles.md)."""
    from models.vehicle_file import shipped_vehicles

    p.add_argument(
        "--vehicle",
        default="reference",
        metavar="NAME|FILE",
        help=f"vehicle{purpose}: a shipped one ({', '.join(shipped_vehicles())}; default reference) or a "
        "vehicle file (.toml, docs/vehicles.md)",
    )


def vehicle_from_args(args):
    """The `models.vehicle_file.VehicleSpec` of --vehicle (a bad file: `ModelInputError`, exit 2)."""
    from models.vehicle_file import vehicle_spec

    return vehicle_spec(args.vehicle)


def add_solution_arguments(p) -> None:
    """The cycle, layout, model, vehicle, trace-miss and output options of simulate/optimise."""
    import drive_cycles
    from models.layouts import LAYOUTS
    from models.parameters import VARIANTS

    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--cycle", metavar="NAME", help=f"a shipped cycle ({', '.join(drive_cycles.names())})")
    source.add_argument(
        "--cycle-file", metavar="PATH", type=input_path, help="a cycle file (t_s + v_kmh columns, see docs/cycles.md)"
    )
    p.add_argument("--layout", required=True, choices=list(LAYOUTS))
    p.add_argument(
        "--model",
        default="default",
        choices=list(VARIANTS),
        help="transmission model variant (default: valid over the whole envelope; fox2003: the thesis)",
    )
    add_vehicle_argument(p)
    p.add_argument(
        "--allow-trace-miss",
        action="store_true",
        help="where the demand exceeds the powertrain, deliver what it can and report the miss "
        "(default: refuse, listing the intervals, exit status 2)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        help="write summary.json, timeseries.csv, schedule.csv and PNG figures here "
        "(one folder per piece of a trace split at its gaps)",
    )
    p.add_argument("--no-plots", action="store_true", help="with --out: skip the PNG figures")
    add_start_temperature_argument(p)
    add_trace_options(p)


def add_start_temperature_argument(p) -> None:
    """--start-temperature-C: a cold start (`models.warm_up`); default: the engine warm."""
    p.add_argument(
        "--start-temperature-C",
        type=float,
        default=None,
        metavar="DEGC",
        help="the engine starts cold at this temperature (the FTP's soak: 20 to 30 degC; models.warm_up, "
        "docs/engine.md); its friction and fuel rise while it warms up. Default: warm from the start. "
        "A trace split at its gaps starts each piece at it",
    )


def add_study_arguments(p, cycles_default: str, layouts_default: str, layouts_note: str = "") -> None:
    """--cycles, --cycle-file (repeatable) and --layouts of the studies (compare, sweep).

    ``cycles_default`` names the study's cycles when neither option is given (for the help
    text; the study resolves them), ``layouts_default`` is --layouts' default value.
    """
    import drive_cycles
    from models.layouts import LAYOUTS

    p.add_argument(
        "--cycles",
        metavar="LIST",
        default=None,
        help=f"comma-separated shipped cycles or 'all' (default: {cycles_default}, or none when "
        f"--cycle-file is given; {', '.join(drive_cycles.names())})",
    )
    p.add_argument(
        "--cycle-file",
        metavar="PATH",
        type=input_path,
        action="append",
        default=[],
        help="a cycle file (t_s + v_kmh columns, docs/cycles.md); repeatable",
    )
    p.add_argument(
        "--layouts",
        metavar="LIST",
        default=layouts_default,
        help=f"comma-separated layouts or 'all' (default: {layouts_default}{layouts_note}; {', '.join(LAYOUTS)})",
    )
    add_trace_options(p)


def cycles_from_args(args) -> list:
    """The shipped cycle named by --cycle, or the validated --cycle-file, prepared as the trace
    options say (`drive_cycles.prepare`): a list, more than one where split at its gaps."""
    import drive_cycles

    from cvpst.commands.trace_options import read_trace

    if args.cycle is not None:
        return prepared(args, drive_cycles.get(args.cycle), logged=False)
    return prepared(args, read_trace(args, args.cycle_file))


def prepared(args, cycle, logged: bool = True) -> list:
    """``cycle`` through the trace options; a note on stderr for every long step while
    moving that no option handles (the trace is taken as a straight line across it), and
    for a trace whose acceleration work is largely speed noise (`noise_notes`)."""
    import drive_cycles

    pieces = apply_trace_options(args, cycle, logged)
    noise_notes(pieces)
    if args.gaps is None and args.max_gap_s is None:
        for piece in pieces:
            for gap in drive_cycles.time_gaps(piece, drive_cycles.DEFAULT_MAX_GAP_S):
                k = int(np.searchsorted(piece.t_s, gap.start_s))
                if max(piece.v_m_s[k], piece.v_m_s[min(k + 1, piece.v_m_s.size - 1)]) > drive_cycles.IDLE_SPEED_M_S:
                    print(
                        f"cvpst: note: {piece.name}: a {gap.length_s:g} s step while moving at t = "
                        f"{gap.start_s:g} s, taken as a straight line (--gaps refuse|split to handle it)",
                        file=sys.stderr,
                    )
    return pieces


def noise_notes(cycles, file=None) -> None:
    """A note for every cycle whose acceleration work is largely speed noise
    (`drive_cycles.smoothing_pke_share` at `NOISY_PKE_SHARE` or more), with the option that
    smooths it; on stderr unless ``file``."""
    import drive_cycles
    from drive_cycles.report import NOISE_CHECK_WINDOW_S, NOISY_PKE_SHARE

    for cycle in cycles:
        share = drive_cycles.smoothing_pke_share(cycle)
        if share >= NOISY_PKE_SHARE:
            print(
                f"cvpst: note: {cycle.name}: {drive_cycles.noise_note(share)} "
                f"(--smooth {NOISE_CHECK_WINDOW_S:g} to smooth it; docs/cycles.md)",
                file=file or sys.stderr,
            )


def trace_options_given(args) -> bool:
    """Whether a preparing trace option (`add_trace_options`) is given: then a shipped cycle
    goes through them too (applied, or refused where one cannot apply), never ignored."""
    options = ("resample", "smooth", "max_gap_s", "gaps", "grade_window_m")
    return any(getattr(args, name) is not None for name in options) or args.grade_from == "altitude"


def study_cycles(args) -> tuple[list, list]:
    """(shipped cycles, cycle files) of a study's --cycles/--cycle-file, each prepared as the
    trace options say (``None`` for --cycles where none was asked: the study's default)."""
    import drive_cycles
    from cvpst.study_io import as_list

    from cvpst.commands.trace_options import read_trace

    files = [piece for path in args.cycle_file for piece in prepared(args, read_trace(args, path))]
    if not trace_options_given(args) or (args.cycles is None and (args.cycle_file or getattr(args, "cycle_dir", None))):
        return args.cycles, files
    names = as_list(args.cycles, drive_cycles.names())
    return [piece for name in names for piece in prepared(args, drive_cycles.get(name), logged=False)], files


def cycle_dir_from_args(args) -> tuple[list, list[dict]]:
    """The traces of --cycle-dir (a folder or a glob), each prepared as the trace options
    say; a file that cannot be read or prepared is a problem ``{"file", "reason"}``, and
    the rest go on. A note on stderr per problem."""
    import drive_cycles

    from cvpst.study_io import safe_name

    if getattr(args, "cycle_dir", None) is None:
        return [], []
    from cvpst.commands.trace_options import read_options

    cycles, problems = drive_cycles.load_dir(args.cycle_dir, **read_options(args))
    for cycle in cycles:
        for note in cycle.metadata.get("notes", []):
            print(f"cvpst: note: {cycle.metadata.get('file', cycle.name)}: {note}", file=sys.stderr)
    pieces, files = [], {}  # a study's file name -> the file of the trip that has it
    for cycle in cycles:
        file = cycle.metadata.get("file", cycle.name)
        if safe_name(cycle.name) in files:  # two trips would share the study's files
            problems.append(
                {
                    "file": file,
                    "reason": f"its name {cycle.name!r} gives the study's files the name of "
                    f"{files[safe_name(cycle.name)]}'s; rename one",
                }
            )
            continue
        files[safe_name(cycle.name)] = file
        try:
            pieces += prepared(args, cycle)
        except drive_cycles.CycleError as exc:
            problems.append({"file": file, "reason": str(exc)})
    for p in problems:
        print(f"cvpst: skipped {p['file']}: {p['reason']}", file=sys.stderr)
    return pieces, problems


def cycle_from_args(args):
    """The one cycle of --cycle/--cycle-file (prepared); a trace split into several pieces is
    refused here, naming them."""
    from models.errors import ModelInputError

    pieces = cycles_from_args(args)
    if len(pieces) > 1:
        raise ModelInputError(
            f"the trace was split into {len(pieces)} pieces ({', '.join(p.name for p in pieces)}); "
            "this command takes one: use --gaps refuse, or a larger --max-gap-s"
        )
    return pieces[0]


def piece_folder(out, cycle, pieces: int):
    """The output folder of a cycle: ``out`` itself, or ``out/<piece name>`` where a trace
    split at its gaps gives several pieces."""
    from pathlib import Path

    from cvpst.study_io import safe_name

    if not out or pieces == 1:
        return out
    return str(Path(out) / safe_name(cycle.name))


def solution_folder_entry(entry) -> bool:
    """What a solution's --out folder holds and a new result replaces: a solution's files
    (`ocp.solution.SOLUTION_NAMES`) and the folders of the pieces of a split trace."""
    from ocp.solution import SOLUTION_NAMES

    if entry.is_dir():
        return any((entry / name).exists() for name in ("summary.json", "last_iterate.csv"))
    return entry.name in SOLUTION_NAMES


class OutFolder:
    """A command's --out folder, written at once (`ocp.files.atomic_folder`): opened before
    any work (an unwritable place fails then), committed on success (then its paths are
    printed), removed on any exception; without --out (``out`` None) it does nothing."""

    def __init__(self, out, owned=solution_folder_entry, what: str = "--out"):
        from ocp.files import atomic_folder

        self.stage = atomic_folder(out, owned, what) if out is not None else None
        self.paths: list = []

    def __enter__(self) -> "OutFolder":
        if self.stage is not None:
            self.stage.open()
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        if self.stage is None or self.stage._done:
            return False
        self.stage.__exit__(kind, exc, tb)
        if kind is None:
            for path in self.paths:
                print(path)
        return False

    @property
    def path(self):
        """The folder to write into (a temporary one until committed), None without --out."""
        return None if self.stage is None else self.stage.path

    def folder(self, cycle, pieces: int):
        """The folder of one cycle (`piece_folder`) inside `path`."""
        return piece_folder(self.path, cycle, pieces)

    def add(self, paths) -> None:
        """Paths written inside `path`, printed where they land once committed."""
        self.paths += [self.stage.final(p) for p in paths]

    def keep_failure(self):
        """Commit what a failed run wrote where it loses nothing: in place if the target
        holds no earlier result, else beside it as ``<target>.failed`` (replacing an older
        one); returns the folder (None without --out)."""
        if self.stage is None:
            return None
        target = self.stage.target
        return self.stage.commit(None if not self.stage.holds_result() else target.with_name(target.name + ".failed"))


def report_solution(solution, args, out=None) -> list:
    """Print a solution's summary (fuel, energies, losses, trace miss); write its files into
    ``out`` if given (a folder of an `OutFolder`) and return their paths."""
    from models.powertrain import LOSS_COMPONENTS

    s = solution.summary
    e = s["energy_J"]
    print(
        f"{s['layout']} on {s['cycle']} ({s['solver']}, model {s['model']}, vehicle {s['vehicle']}, "
        f"final drive {s['final_drive_ratio']:.3f})"
    )
    per_km = (
        f"{s['fuel_L_per_100km']:.3f} L/100 km, CO2 {s['co2_g_per_km']:.1f} g/km"
        if s["distance_km"] > 0
        else "no distance, so no figure per km"
    )
    print(
        f"  distance {s['distance_km']:.3f} km, fuel {s['fuel_g']:.1f} g = {per_km}, {s['mode_switches']} mode "
        f"switches, {s['solve_time_s']:.1f} s"
    )
    print(
        f"  energy (kJ): fuel {e['fuel'] / 1e3:.0f}, engine work {e['engine_work'] / 1e3:.0f}, wheel traction "
        f"{e['wheel_traction'] / 1e3:.0f}, friction brakes {e['friction_brakes'] / 1e3:.0f}"
    )
    # + 0.0 turns a rounded -0.0 (a lossless component's numerical noise) into 0.0
    print("  losses (kJ): " + ", ".join(f"{c} {round(e[c] / 1e3, 1) + 0.0:.1f}" for c in LOSS_COMPONENTS if c in e))
    miss = s["trace_miss"]
    if miss["count"]:
        print(
            f"  trace miss at {miss['count']} interval(s), {miss['energy_short_J'] / 1e3:.1f} kJ short "
            f"(first at t = {miss['list'][0]['t_s']:g} s)"
        )
    if out:
        return solution.save(out, plots=not args.no_plots)
    return []
