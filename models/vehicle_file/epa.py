"""A car from its certification record: a configuration of the US EPA's test car list as a
`VehicleSpec`, every number with its source, each estimate named as one.

The test car list ("Data on Cars Used for Testing Fuel Economy", one row per certification
test) gives a configuration's equivalent test weight, the target road-load coefficients A, B,
C of its coast-down, its engine's displacement, rated power and cylinders, and the N/V ratio
(engine rpm per mph in the top ratio). The engine's family and technology are component data
(``engine_families.csv``: the engines' public specifications, matched by make, displacement
and rated power); the rest are documented estimates. The description reads only
`RECORD_COLUMNS`: never a measured result of the rows (CO2, fuel economy, the bags'
values, emissions), so a prediction from it is one.

What it writes (`spec_from_record`):

* road load: the EPA's target coefficients with the equivalent test weight (``[road_load]``);
* rotating mass: the driven wheels' inertia on the dynamometer's rolls, 2 x 0.815 kg m^2
  (NREL FASTSim's wheel inertia per wheel, ``wheelInertiaKgM2``) over r^2 and the mass;
  the dynamometer simulates the test weight, the non-driven wheels stand;
* wheel radius: 0.32 m, an estimate (a 205/55 R16 to 215/60 R16 tyre); with the final drive
  sized from the N/V ratio it does not change the engine's speed or torque, only the small
  rotating-mass term;
* accessories: 520 W at the crankshaft (the EU's type-approval electrical demand of 350 W,
  Commission Implementing Decision (EU) 2017/785, over its baseline alternator's 0.67);
* engine: the family's fuel map (`models.fuel_map`), resized to the record's displacement
  and its full-load curve to the rated power; where no family matches, the technology from
  the specific power (turbocharged above 70 kW per litre, an estimate); idle 700 rpm (an
  estimate); held to the CVT model's rated 4000 rpm; inertia by CO2MPAS's correlation
  0.05 + 0.1 V_d[l] kg m^2;
* transmission: the shaft CVT's rating scaled to the engine's peak torque (up to 4000 rpm);
* driveline: the final drive from the N/V ratio, its efficiency 0.975 (the value at which
  the production-CVT fit of `models.parameters.CVTParameters` took the final drive out of its
  measured map; a helical final drive has 0.97-0.98, Naunheimer et al. 2011).
"""

from __future__ import annotations

import csv
import dataclasses
import difflib
import functools
import io
import math
import re
from pathlib import Path

from models.checks import file_number
from models.driveline import DrivelineSpec
from models.engine import EngineParameters, full_load_torque_Nm
from models.errors import ModelInputError
from models.fuel_map import shipped_map
from models.units import rpm_to_rad_s
from models.vehicle import ACCESSORY_POWER_DEFAULT_W, VehicleParameters
from models.vehicle_file.schema import LB_KG, LBF_N, MPH_M_S, RPM_PER_MPH
from models.vehicle_file.spec import VehicleSpec, check_rating

__all__ = [
    "RECORD_COLUMNS",
    "RESULT_COLUMNS",
    "read_test_car_list",
    "configuration",
    "spec_from_record",
    "engine_family",
    "vehicle_from_test_car_list",
    "ENGINE_FAMILIES",
]

#: the columns the description reads, by the name it gives them
RECORD_COLUMNS = {
    "model_year": "Model Year",
    "manufacturer": "Vehicle Manufacturer Name",
    "make": "Represented Test Veh Make",
    "model": "Represented Test Veh Model",
    "vehicle_id": "Test Vehicle ID",
    "config": "Test Veh Configuration #",
    "displacement_l": "Test Veh Displacement (L)",
    "test_group": "Actual Tested Testgroup",
    "rated_hp": "Rated Horsepower",
    "cylinders": "# of Cylinders and Rotors",
    "engine_code": "Engine Code",
    "transmission": "Tested Transmission Type",
    "drive": "Drive System Description",
    "etw_lb": "Equivalent Test Weight (lbs.)",
    "axle_ratio": "Axle Ratio",
    "n_v": "N/V Ratio",
    "a_lbf": "Target Coef A (lbf)",
    "b_lbf_per_mph": "Target Coef B (lbf/mph)",
    "c_lbf_per_mph2": "Target Coef C (lbf/mph**2)",
}
#: the test's own columns that say which test a row is (procedure, fuel, measured or derived):
#: read to choose the tests to compare with (`models.certification`), never by the description
TEST_COLUMNS = {
    "procedure": "Test Procedure Description",
    "category": "Test Category",
    "fuel": "Test Fuel Type Description",
    "derived": "Analytically Derived FE?",
}
#: the measured results of a row: never read to describe a car
RESULT_COLUMNS = (
    "THC (g/mi)",
    "CO (g/mi)",
    "CO2 (g/mi)",
    "NOx (g/mi)",
    "PM (g/mi)",
    "CH4 (g/mi)",
    "N2O (g/mi)",
    "RND_ADJ_FE",
    "FE Bag 1",
    "FE Bag 2",
    "FE Bag 3",
    "FE Bag 4",
)

#: the engine families of the list's CVT cars (component data; module docstring)
ENGINE_FAMILIES = Path(__file__).with_name("engine_families.csv")
#: estimates (module docstring)
WHEEL_RADIUS_M = 0.32
WHEEL_INERTIA_KG_M2 = 0.815
DRIVEN_WHEELS = 2
ACCESSORY_POWER_W = ACCESSORY_POWER_DEFAULT_W
IDLE_SPEED_RPM = 700.0
MAX_SPEED_RPM = 4000.0
#: the overrun fuel cut-off ends below this engine speed (GM's service information of the 2007
#: Pontiac Vibe, the Toyota-built 1.8 l: "fuel injection starts again when the engine speed
#: decreases to less than 1,200 RPM"; one engine's figure, standing for every make's)
FUEL_CUTOFF_RECOVERY_RPM = 1200.0
FINAL_DRIVE_EFFICIENCY = 0.975
TURBO_ABOVE_KW_PER_L = 70.0
HP_KW = 0.745699872


def _fail(where: str, text: str):
    raise ModelInputError(f"{where}: {text}")


def read_test_car_list(path, columns: dict | None = None) -> list[dict]:
    """The rows of a test car list (CSV, every cell as text), ``columns`` only (default: the
    record's and the test's, `RECORD_COLUMNS`, `TEST_COLUMNS`), by the names given them; a file
    that is missing, not a CSV or lacks a column is refused naming it."""
    path = Path(path)
    columns = columns or {**RECORD_COLUMNS, **TEST_COLUMNS}
    try:
        text = path.read_text(encoding="utf-8-sig", errors="strict")
    except FileNotFoundError:
        raise ModelInputError(f"{path}: no such file (the EPA's test car list, a CSV)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelInputError(f"{path}: cannot read the test car list ({exc})") from None
    # the file's own lines (a quoted cell may span lines; str.splitlines would also cut at \x1c, \x85, ...)
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader, None)
    if not header:
        _fail(str(path), "empty: expected the EPA's test car list (a CSV with a header)")
    header = [h.strip() for h in header]
    missing = [c for c in columns.values() if c not in header]
    if missing:
        _fail(
            str(path),
            f"not the EPA's test car list: no column {', '.join(repr(m) for m in missing)} "
            f"(it has {len(header)} columns: {', '.join(header[:6])}, ...)",
        )
    twice = [c for c in columns.values() if header.count(c) > 1]
    if twice:
        where = "; ".join(
            f"{c!r} is columns {', '.join(str(k + 1) for k, h in enumerate(header) if h == c)}" for c in twice
        )
        _fail(str(path), f"line 1 (header): a column read is there twice ({where}): which is meant?")
    index = {name: header.index(col) for name, col in columns.items()}
    rows = []
    start = reader.line_num + 1
    for cells in reader:
        line, start = start, reader.line_num + 1  # the line a row starts on
        if not any(c.strip() for c in cells):
            continue
        if len(cells) != len(header):
            _fail(str(path), f"line {line}: {len(cells)} cells, the header has {len(header)}")
        rows.append({"_line": line, **{name: cells[i].strip() for name, i in index.items()}})
    return rows


def configuration(rows: list[dict], vehicle_id: str, config, where: str) -> list[dict]:
    """The rows of one configuration (test vehicle ID, configuration number): unknown ones refused
    naming them and the nearest; rows that disagree on the record refused naming the column."""
    ids = sorted({r["vehicle_id"] for r in rows})
    mine = [r for r in rows if r["vehicle_id"] == vehicle_id]
    if not mine:
        near = difflib.get_close_matches(vehicle_id, ids, n=3, cutoff=0.6)
        _fail(
            where,
            f"no test vehicle ID {vehicle_id!r} in the list" + (f"; did you mean {', '.join(near)}?" if near else ""),
        )
    configs = sorted({r["config"] for r in mine}, key=lambda c: (len(c), c))
    chosen = [r for r in mine if r["config"] == str(config).strip()]
    if not chosen:
        _fail(where, f"test vehicle {vehicle_id}: no configuration {config!r} (it has {', '.join(configs)})")
    for name, column in RECORD_COLUMNS.items():
        values = {r[name] for r in chosen}
        if len(values) > 1:
            lines = ", ".join(str(r["_line"]) for r in chosen)
            _fail(
                where,
                f"test vehicle {vehicle_id} configuration {config}: its rows (lines {lines}) disagree on "
                f"{column!r}: {', '.join(sorted(values))}",
            )
    return chosen


def _number(row: dict, name: str, where: str, low: float, high: float) -> float:
    text = row[name]
    try:
        value = file_number(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and low <= value <= high):
        _fail(
            where,
            f"line {row['_line']}: {RECORD_COLUMNS[name]!r} = {text!r}: expected a number from {low:g} to {high:g}",
        )
    return value


@functools.cache
def _families() -> list[dict]:
    with open(ENGINE_FAMILIES, encoding="utf-8") as handle:
        lines = [line for line in handle if not line.startswith("#")]
    return list(csv.DictReader(lines))


def engine_family(make: str, displacement_l: float, rated_hp: float) -> dict | None:
    """The engine family of ``engine_families.csv`` with this make, displacement (to 0.05 l) and
    rated horsepower, or None."""
    for f in _families():
        if (
            f["make"] == make.upper()
            and abs(float(f["displacement_l"]) - displacement_l) <= 0.05
            and abs(float(f["rated_hp"]) - rated_hp) < 0.5
        ):
            return f
    return None


def _name(make: str, model: str, vehicle_id: str, config: str) -> str:
    text = f"{make} {model} {vehicle_id} {config}".lower()
    return re.sub(r"[^a-z0-9]+", "_", text).strip("_")


def spec_from_record(rows: list[dict], source: str, where: str) -> VehicleSpec:
    """The `VehicleSpec` of one configuration's rows (`configuration`; module docstring for every
    number). A hybrid or fuel-cell car, or a transmission other than a CVT, is refused."""
    r = rows[0]
    label = f"{r['make']} {r['model']} (test vehicle {r['vehicle_id']}, configuration {r['config']})"
    if "continuously variable" not in r["transmission"].lower():
        _fail(where, f"{label}: its transmission is {r['transmission']!r}, not a CVT")
    displacement_l = _number(r, "displacement_l", where, 0.3, 8.0)
    rated_hp = _number(r, "rated_hp", where, 20.0, 1500.0)
    etw_lb = _number(r, "etw_lb", where, 1000.0, 12000.0)
    a, b, c = (
        _number(r, k, where, lo, hi)
        for k, lo, hi in (("a_lbf", 1.0, 300.0), ("b_lbf_per_mph", -5.0, 5.0), ("c_lbf_per_mph2", 0.001, 0.2))
    )
    n_v = _number(r, "n_v", where, 10.0, 80.0)
    family = engine_family(r["make"], displacement_l, rated_hp)
    if family is not None and family["kind"] != "conventional":
        _fail(
            where,
            f"{label}: a {family['kind'].replace('_', '-')} car ({family['engine']}): this model drives a "
            "conventional engine through a belt or chain CVT (not an electric power split)",
        )
    rated_kW = rated_hp * HP_KW
    specific = rated_kW / displacement_l
    if family is not None:
        technology, map_name = family["technology"], family["fuel_map"]
        engine_source = (
            f"component data: {family['engine']} ({technology}; engine_families.csv, the engine's public "
            f"specifications); the fuel map {map_name!r}, resized to the record's displacement and rated "
            "power"
        )
    else:
        technology = "turbo_di" if specific > TURBO_ABOVE_KW_PER_L else "pfi_na"
        map_name = f"generic_{technology}"
        engine_source = (
            f"estimate: no engine family known for this make, displacement and rated power; "
            f"{specific:.0f} kW per litre reads as {technology} (turbocharged above "
            f"{TURBO_ABOVE_KW_PER_L:g} kW/l); the fuel map {map_name!r}, resized"
        )
    m = shipped_map(map_name)
    scale = displacement_l * 1e-3 / m.displacement_m3
    radius = WHEEL_RADIUS_M
    mass = etw_lb * LB_KG
    vehicle = VehicleParameters.from_coefficients(
        mass,
        a * LBF_N,
        b * LBF_N / MPH_M_S,
        c * LBF_N / MPH_M_S**2,
        rotating_mass_fraction=DRIVEN_WHEELS * WHEEL_INERTIA_KG_M2 / radius**2 / mass,
        wheel_radius_m=radius,
        accessory_power_W=ACCESSORY_POWER_W,
    )
    base = EngineParameters(
        fuel_map=m,
        fuel_map_scale=scale,
        displacement_m3=displacement_l * 1e-3,
        full_load_scale=rated_kW * 1e3 / (m.max_power_W * scale),
        idle_speed_rad_s=rpm_to_rad_s(IDLE_SPEED_RPM),
        max_speed_rad_s=rpm_to_rad_s(MAX_SPEED_RPM),
        fuel_cutoff_recovery_speed_rad_s=rpm_to_rad_s(FUEL_CUTOFF_RECOVERY_RPM),
        inertia_kg_m2=0.05 + 0.1 * displacement_l,
        fuel_lower_heating_value_J_kg=42.9e6,
        torque_cap_Nm=1000.0,
    )
    peak = float(max(full_load_torque_Nm(rpm_to_rad_s(s), base) for s in range(700, 4001, 25)))
    rating = math.ceil(peak * 10.0) / 10.0
    engine = dataclasses.replace(base, torque_cap_Nm=rating)
    driveline = DrivelineSpec(n_v_ratio_rad_per_m=n_v * RPM_PER_MPH, final_drive_efficiency=FINAL_DRIVE_EFFICIENCY)
    meta = {
        "class": f"{r['model_year']} {r['make']} {r['model']}, {displacement_l:g} l {r['cylinders']}-cylinder, "
        f"{rated_hp:g} hp, {r['drive']} (a certification record)",
        "description": f"{label} of the US EPA's test car list ({source}), test group {r['test_group']}, engine code "
        f"{r['engine_code']}; described by cvpst vehicles --from-epa-test-car-list from the record and "
        "component data alone (never from its measured results)",
        "references": [
            "US EPA, Data on Cars Used for Testing Fuel Economy (test car list), model year "
            f"{r['model_year']}: {source}",
            "docs/vehicles.md, 'A car from its certification record' (every estimate's source)",
        ],
        "sources": _sources(r, family, engine_source, specific, peak),
    }
    spec = VehicleSpec(
        _name(r["make"], r["model"], r["vehicle_id"], r["config"]), vehicle, engine, driveline, rating, meta
    )
    check_rating(spec, where=where)
    return spec


def _sources(r: dict, family, engine_source: str, specific: float, peak: float) -> dict:
    record = "the test car list"
    return {
        "vehicle": {
            "rotating_mass_fraction": f"estimate: the driven wheels on the dynamometer's rolls, {DRIVEN_WHEELS} x "
            f"{WHEEL_INERTIA_KG_M2} kg m^2 (NREL FASTSim's wheel inertia) / r^2 / the test weight",
            "wheel_radius_m": f"estimate: {WHEEL_RADIUS_M} m (a 205/55 R16 to 215/60 R16 tyre); with the final drive "
            "from the N/V ratio it changes no engine speed or torque",
            "accessory_power_W": "the EU's type-approval electrical demand, 350 W (Commission Implementing Decision "
            "(EU) 2017/785), over its baseline alternator efficiency 0.67",
            "air_density_kg_m3": "default (about 20 degC at sea level; the coast-down's coefficients hold the aero)",
            "gravity_m_s2": "standard value",
        },
        "road_load": {
            "a_lbf": f"{record}: Target Coef A (lbf) = {r['a_lbf']}",
            "b_lbf_per_mph": f"{record}: Target Coef B (lbf/mph) = {r['b_lbf_per_mph']}",
            "c_lbf_per_mph2": f"{record}: Target Coef C (lbf/mph**2) = {r['c_lbf_per_mph2']}",
            "equivalent_test_weight_lb": f"{record}: Equivalent Test Weight (lbs.) = {r['etw_lb']}",
        },
        "engine": {
            "displacement_m3": f"{record}: Test Veh Displacement (L) = {r['displacement_l']}",
            "fuel_map_scale": f"the record's displacement over the map's; {engine_source}",
            "full_load_scale": f"{record}: Rated Horsepower = {r['rated_hp']} ({float(r['rated_hp']) * HP_KW:.1f} kW, "
            f"{specific:.0f} kW/l): the map's full-load curve scaled to it",
            "idle_speed_rpm": f"estimate: {IDLE_SPEED_RPM:g} rpm (a current engine's warm idle in drive)",
            "max_speed_rpm": f"the CVT model's rated input speed {MAX_SPEED_RPM:g} rpm (the engine revs higher)",
            "fuel_cutoff_recovery_speed_rpm": f"estimate: {FUEL_CUTOFF_RECOVERY_RPM:g} rpm, one engine's (GM's service "
            "information of the 2007 Pontiac Vibe, the Toyota-built 1.8 l: fuel "
            "injection starts again below 1,200 RPM)",
            "inertia_kg_m2": "CO2MPAS's correlation 0.05 + 0.1 V_d[l] kg m^2 (calculate_engine_moment_inertia)",
            "fuel_lower_heating_value_J_kg": "Tier 2 certification gasoline, about 42.9 MJ/kg (the maps' test fuel)",
            "torque_cap_Nm": f"the full-load curve's peak up to 4000 rpm, {peak:.1f} N m: the CVT's rating below",
            "torque_cap_smoothing_Nm": "model default",
        },
        "driveline": {
            "n_v_ratio_rpm_per_mph": f"{record}: N/V Ratio = {r['n_v']} (engine rpm per mph in the top ratio; axle "
            f"ratio {r['axle_ratio']})",
            "final_drive_efficiency": f"{FINAL_DRIVE_EFFICIENCY}: the production-CVT fit's final drive "
            "(models.parameters.CVTParameters); Naunheimer et al. 2011: 0.97-0.98",
        },
        "transmission": {
            "rated_torque_Nm": "scaled to the engine's peak torque (the shaft CVT model's rating, docs/vehicles.md)"
        },
    }


def vehicle_from_test_car_list(path, vehicle_id: str, config) -> VehicleSpec:
    """The `VehicleSpec` of a configuration of the test car list at ``path`` (module docstring)."""
    where = str(path)
    rows = configuration(read_test_car_list(path, RECORD_COLUMNS), vehicle_id, config, where)
    return spec_from_record(rows, Path(path).name, where)
