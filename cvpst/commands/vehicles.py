"""`cvpst vehicles`: the shipped vehicles, a vehicle file checked, a result's vehicle written back
as a file (docs/vehicles.md)."""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

HELP = "list the shipped vehicles, check a vehicle file, or write the vehicle of a result back as a file"


def add_arguments(p) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--check",
        metavar="NAME|FILE",
        help="read a vehicle (a file or a shipped name) and show what it gives (final drives, power)",
    )
    g.add_argument(
        "--from-summary",
        metavar="PATH",
        help="the vehicle of a result (its summary.json or folder) as a vehicle file (--out, or stdout)",
    )
    g.add_argument(
        "--from-epa-test-car-list",
        metavar="FILE",
        help="a car from its certification record: a configuration of the US EPA's test car list (CSV) as "
        "a vehicle file, from the record and component data alone (docs/vehicles.md); with "
        "--vehicle-id and --config",
    )
    p.add_argument("--vehicle-id", metavar="ID", help="with --from-epa-test-car-list: the Test Vehicle ID")
    p.add_argument("--config", metavar="N", help="with --from-epa-test-car-list: the Test Veh Configuration #")
    p.add_argument(
        "--out",
        metavar="FILE",
        help="with --from-summary, --from-epa-test-car-list or --check: write the vehicle file here",
    )


def describe(spec) -> dict:
    """A `models.vehicle_file.VehicleSpec`'s headline numbers (SI except where the key says):
    class, mass, road load (its two forms, and at 100 km/h on a level road), displacement, peak
    and capped torque, the power at the maximum speed, the CVT rating and the final drive of
    every layout (`models.powertrain.powertrain`)."""
    from models.engine import max_torque_Nm
    from models.layouts import LAYOUTS
    from models.powertrain import powertrain
    from models.units import rad_s_to_rpm
    from models.vehicle import road_load_force_N

    e, v = spec.engine, spec.vehicle
    pts = {layout: powertrain(layout, vehicle=spec) for layout in LAYOUTS}
    return {
        "name": spec.name,
        "class": spec.meta.get("class", ""),
        "mass_kg": v.mass_kg,
        "drag_area_m2": v.drag_area_m2,
        "rolling_coefficient": v.rolling_coefficient,
        "road_load_f0_N": v.road_load_f0_N,
        "road_load_f1_N_s_per_m": v.road_load_f1_N_s_per_m,
        "road_load_f2_N_s2_per_m2": v.road_load_f2_N_s2_per_m2,
        "road_load_at_100kmh_N": float(road_load_force_N(100.0 / 3.6, 0.0, 0.0, v)),
        "displacement_l": e.displacement_m3 * 1e3,
        "peak_torque_Nm": e.peak_torque_Nm,
        "torque_cap_Nm": e.torque_cap_Nm,
        "max_speed_rpm": rad_s_to_rpm(e.max_speed_rad_s),
        "power_at_max_speed_kW": float(max_torque_Nm(e.max_speed_rad_s, e)) * e.max_speed_rad_s / 1e3,
        "cvt_rated_torque_Nm": next(iter(pts.values())).rated_cvt_torque_Nm,
        **{f"final_drive_{layout}": pt.driveline.final_drive_ratio for layout, pt in pts.items()},
        "vehicle_sha256": spec.digest,
    }


def write(spec, path: str) -> str:
    """The vehicle file of ``spec`` at ``path``, whole or not at all (`ocp.files.atomic_file`:
    an earlier file there is kept on a full disk)."""
    from models.vehicle_file import vehicle_file_text
    from ocp.files import atomic_file

    with atomic_file(path, "--out") as tmp:
        tmp.write_text(vehicle_file_text(spec, Path(path).parent), encoding="utf-8")
    return path


def run(args) -> int:
    from models.errors import ModelInputError
    from models.vehicle_file import shipped_spec, shipped_vehicles, spec_from_summary, vehicle_file_text, vehicle_spec

    for option in ("check", "from_summary", "from_epa_test_car_list"):  # '' is no vehicle: never the listing
        value = getattr(args, option)
        if value is not None and not value.strip():
            raise ModelInputError(
                f"--{option.replace('_', '-')} {value!r}: an empty name or path (an unset shell variable?)"
            )
    if args.out is not None and not (args.check or args.from_summary or args.from_epa_test_car_list):
        raise ModelInputError("--out goes with --check, --from-summary or --from-epa-test-car-list")
    if (args.vehicle_id is not None or args.config is not None) != bool(args.from_epa_test_car_list) or (
        args.from_epa_test_car_list and (args.vehicle_id is None or args.config is None)
    ):
        raise ModelInputError("--from-epa-test-car-list goes with --vehicle-id and --config (and they with it)")
    if args.from_epa_test_car_list:
        from models.vehicle_file.epa import vehicle_from_test_car_list

        spec = vehicle_from_test_car_list(args.from_epa_test_car_list, args.vehicle_id, args.config)
        if args.out is not None:
            print(write(spec, args.out))
        else:
            sys.stdout.write(vehicle_file_text(spec))
        return 0
    if args.from_summary or args.check:
        spec = spec_from_summary(args.from_summary) if args.from_summary else vehicle_spec(args.check)
        if args.check:
            row = describe(spec)
            width = max(len(k) for k in row)
            for key, value in row.items():
                shown = f"{value:.6g}" if isinstance(value, float) else "-" if value is None else value
                print(f"{key.ljust(width)}  {shown}")
        if args.out is not None:
            print(write(spec, args.out))
        elif args.from_summary:
            sys.stdout.write(vehicle_file_text(spec))
        return 0
    table = pd.DataFrame([describe(shipped_spec(name)) for name in shipped_vehicles()])
    columns = [
        "name",
        "class",
        "mass_kg",
        "road_load_at_100kmh_N",
        "displacement_l",
        "peak_torque_Nm",
        "power_at_max_speed_kW",
        "cvt_rated_torque_Nm",
    ]
    print(table[columns].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return 0
