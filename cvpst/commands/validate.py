"""`cvpst validate`: the fox2003 model against Appendix D and Table 5-3 of the thesis; with
``--certification``, real CVT cars against their certified CO2 (docs/validation.md)."""

import os
import sys

from cvpst.commands.common import output_file
from cvpst.commands.trace_options import input_path
from cvpst.validation import appendix_d_comparison, table_5_3_comparison

HELP = (
    "compare the fox2003 model with the thesis's Appendix D and Table 5-3 (non-zero exit on a failure); with "
    "--certification, predict real CVT cars' certified CO2"
)


def add_arguments(p):
    p.add_argument("--csv", metavar="PATH", help="also write the point-by-point comparison as CSV")
    g = p.add_argument_group("real cars (docs/validation.md)")
    g.add_argument(
        "--certification",
        metavar="FILE",
        type=input_path,
        help="the US EPA's test car list (CSV): every conventional CVT configuration with a measured FTP "
        "and highway test on certification gasoline, described from its record alone, driven on "
        "shaft_cvt by the default controller; predicted against measured CO2 per car",
    )
    g.add_argument(
        "--out",
        metavar="DIR",
        help="with --certification: write certification.csv (per car), summary.json and parity.png here",
    )
    g.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="with --certification: processes (default: the machine's cores)",
    )
    g.add_argument(
        "--limit",
        type=int,
        default=None,
        metavar="N",
        help="with --certification: the first N configurations only (a quick look)",
    )
    g.add_argument("--no-progress", action="store_true", help="with --certification: no progress bar")


def run(args) -> int:
    if args.certification:
        return _certification(args)
    from models.errors import ModelInputError

    for option in ("out", "workers", "limit"):
        if getattr(args, option) is not None:
            raise ModelInputError(f"--{option} goes with --certification")
    with output_file(args.csv) as path:  # tested first (an empty PATH refused); PATH replaced whole at the end
        return _validate(args, path)


def _validate(args, csv_path) -> int:
    points = appendix_d_comparison()
    averages = table_5_3_comparison()
    fmt = "%.4f"
    print("Appendix D (P_out/P_in at 1:1), fox2003 model:")
    print(points.to_string(index=False, float_format=lambda x: fmt % x))
    print("\nTable 5-3 (average efficiency, 250-4000 rpm by 250, 20-120 N m by 20):")
    print(averages.to_string(index=False, float_format=lambda x: fmt % x))
    summary = points.groupby(["layout", "status"]).size().unstack(fill_value=0)
    print("\n" + summary.to_string())
    worst = points[points.status != "known deviation"].assign(a=lambda d: d.deviation.abs()).groupby("layout").a.max()
    print("\nworst deviation in scope: " + ", ".join(f"{k} {v:.4f}" for k, v in worst.items()))
    if csv_path is not None:
        points.to_csv(csv_path, index=False)
    failed = int((points.status == "FAIL").sum() + (averages.status == "FAIL").sum())
    if failed:
        print(f"\n{failed} comparison(s) outside the documented tolerance", file=sys.stderr)
        return 1
    print("\nall comparisons within the documented tolerances")
    return 0


def _certification(args) -> int:
    from cvpst import certification as cert
    from models.errors import ModelInputError
    from ocp.files import atomic_folder
    from ocp.solution import json_text, write_csv

    if args.csv:
        raise ModelInputError("--csv goes with the thesis's comparison; with --certification give --out DIR")
    workers = os.cpu_count() or 1 if args.workers is None else args.workers
    if not 1 <= workers <= 256:
        raise ModelInputError(f"--workers {args.workers}: expected 1 to 256")
    if args.limit is not None and args.limit < 1:
        raise ModelInputError(f"--limit {args.limit}: expected a positive number of configurations")
    names = ("certification.csv", "summary.json", "parity.png")
    with atomic_folder(args.out, names) if args.out else _nothing() as stage:
        progress = None if args.no_progress else _progress_bar()
        table = cert.validate_certification(args.certification, workers, args.limit, progress)
        summary = cert.summary_of(table)
        if stage is not None:
            write_csv(table, stage.path / "certification.csv")
            (stage.path / "summary.json").write_text(
                json_text(
                    {
                        **summary,
                        "list": str(args.certification),
                        "layout": cert.LAYOUT,
                        "controller": cert.POLICY,
                        "ftp_start_temperature_C": cert.START_TEMPERATURE_C,
                    }
                ),
                encoding="utf-8",
            )
            cert.parity_figure(table, stage.path / "parity.png")
            written = [stage.final(stage.path / name) for name in names]
    print(
        f"{summary['configurations']} conventional CVT configurations ({summary['failed']} could not be "
        f"described or driven); CO2 predicted / measured - 1, %:"
    )
    for test, title in (("ftp", "FTP-75 composite"), ("hwfe", "highway (HWFE)")):
        s = summary[test]
        print(
            f"  {title:17s} median {s['median_percent']:+6.2f}   p10 {s['p10_percent']:+6.2f}   p90 "
            f"{s['p90_percent']:+6.2f}   within +-7 %: {100 * s['within_7_percent_share']:.0f} % of cars"
        )
    print(f"  medians {summary['median_gap_points']:+.2f} points apart (highway - FTP)")
    print("  by fuel map (cars): FTP / HWFE median, %")
    for name, g in summary["by_fuel_map"].items():
        print(f"    {name} ({g['cars']}): {g['ftp']['median_percent']:+.2f} / {g['hwfe']['median_percent']:+.2f}")
    failed = table[table["error"].fillna("") != ""]
    for row in failed.itertuples():
        print(f"  refused: {row.vehicle_id} {row.config} {row.make} {row.model}: {row.error}", file=sys.stderr)
    if args.out:
        print("\n".join(str(p) for p in written))
    return 1 if len(failed) else 0  # as compare's: the cars refused are recorded, and the run says so


class _nothing:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


def _progress_bar():
    """A progress callback on stderr (rich)."""
    from rich.progress import Progress

    state = {}

    def update(done: int, total: int) -> None:
        if "bar" not in state:
            state["bar"] = Progress(transient=True)
            state["bar"].start()
            state["task"] = state["bar"].add_task("runs (two per car)", total=total)
        state["bar"].update(state["task"], completed=done)
        if done >= total:
            state["bar"].stop()

    return update
