"""Reading a vehicle file's content: every key known, in range and in its unit, every required
key present, the tables handed to their dataclasses (whose own checks apply) and the engine
held to the transmission's rating. Every refusal is a `ModelInputError` naming the file, the
table, the key and the reason, never another exception."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

from models.driveline import DrivelineSpec
from models.engine import EngineParameters
from models.fuel_map import fuel_map
from models.errors import ModelInputError
from models.parameters import DEFAULT as DEFAULT_TRANSMISSION
from models.parameters_base import from_dict, unknown_name_message
from models.vehicle import VehicleParameters
from models.vehicle_file.schema import FORMAT_VERSION, META_TYPES, SCHEMA, TABLES, keys_by_file_key
from models.vehicle_file.spec import VehicleSpec, check_rating, copy_json

__all__ = ["spec_from_dict", "file_content"]


def fail(where: str, text: str):
    raise ModelInputError(f"{where}: {text}")


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _elsewhere(key, table: str | None = None) -> str:
    """Where an unknown key of ``table`` (None: the top level) belongs, if it is another table's."""
    engine_only = ("fuel_map", "rated_power_kW")  # read by `_engine`, not keys of the schema
    tables = [
        t
        for t in TABLES
        if t != table
        and isinstance(key, str)
        and (key in keys_by_file_key(t) or (t == "engine" and key in engine_only))
    ]
    return f"; {key} is a key of [{tables[0]}]" if tables else ""


def _table_values(table: str, values, where: str) -> tuple[dict, dict]:
    """(SI field values, file key of each field) of one data table, each key known, each value
    a number within its range, each quantity given once."""
    by_file_key = keys_by_file_key(table)
    if not isinstance(values, Mapping):
        fail(where, f"[{table}] must be a table of keys, got {values!r}")
    out, given = {}, {}
    for file_key, value in values.items():
        if file_key not in by_file_key:
            fail(
                where,
                f"[{table}] " + unknown_name_message(file_key, list(by_file_key), "key") + _elsewhere(file_key, table),
            )
        if value is None:  # a summary's null: the default
            continue
        k = by_file_key[file_key]
        if k.target in given:
            fail(where, f"[{table}] give {given[k.target]} or {file_key}, not both (the same quantity)")
        unit = k.unit_of(file_key)
        if not _number(value):
            fail(where, f"[{table}] {file_key} = {value!r}: expected a number ({unit}; {k.meaning})")
        si = float(k.convert(file_key, value))
        if not k.low <= si <= k.high:
            lo, hi = k.shown(file_key, k.low), k.shown(file_key, k.high)
            fail(
                where,
                f"[{table}] {file_key} = {value:g}: out of range, expected {lo:.6g} to {hi:.6g} {unit} ({k.meaning})",
            )
        out[k.target], given[k.target] = si, file_key
    return out, given


def _require(table: str, out: dict, where: str, skip: tuple[str, ...] = ()) -> None:
    """Every required key of ``table`` present (but those in ``skip``, given another way)."""
    for k in SCHEMA[table].values():
        if k.required and k.target not in out and k.name not in skip:
            if k.write_alias:
                names, unit = f"{k.aliases[0].file_key} (or {k.name})", k.aliases[0].unit
            else:
                names = k.name + (f" (or {', '.join(a.file_key for a in k.aliases)})" if k.aliases else "")
                unit = k.unit
            fail(where, f"[{table}] {names} missing: a required key ({k.meaning}, {unit})")


#: what an empty [road_load] table is told it takes (docs/vehicles.md)
ROAD_LOAD_SETS = (
    "f0_N, f1_N_s_per_m, f2_N_s2_per_m2 (SI), the EPA's a_lbf, b_lbf_per_mph, c_lbf_per_mph2 or the "
    "WLTP's f0_N, f1_N_per_kmh, f2_N_per_kmh2, with test_mass_kg (or equivalent_test_weight_lb) "
    "or [vehicle] mass_kg"
)


def _road_load(values: dict, where: str, empty_table: bool = False) -> tuple[dict, dict]:
    """The [vehicle] and [road_load] tables merged into the fields of `VehicleParameters`: the
    road load from c_r and c_d A, or from published coefficients (then c_r and c_d A are None,
    and the coefficients' test mass may give the mass). ``empty_table``: the file has a
    [road_load] table with no key (refused where [vehicle] does not give c_r and c_d A)."""
    vehicle, vehicle_given = values["vehicle"]
    road, road_given = values["road_load"]
    if not road:
        if empty_table and any(n not in vehicle for n in VehicleParameters._PROPERTIES):
            fail(
                where,
                f"[road_load] is empty: give its three coefficients, {ROAD_LOAD_SETS}; or delete the "
                "table and give [vehicle] rolling_coefficient and drag_area_m2 (docs/vehicles.md)",
            )
        _require("vehicle", vehicle, where)
        return vehicle, vehicle_given
    both = [vehicle_given[n] for n in VehicleParameters._PROPERTIES if n in vehicle]
    if both:
        fail(
            where,
            f"[vehicle] {', '.join(both)} and [road_load] give the road load twice: give the coefficients "
            "of [road_load], or rolling_coefficient and drag_area_m2 (docs/vehicles.md)",
        )
    if "mass_kg" in vehicle and "mass_kg" in road:
        fail(where, f"[vehicle] mass_kg and [road_load] {road_given['mass_kg']} give the mass twice: give one")
    _require("road_load", road, where)
    merged = {**vehicle, **road, "drag_area_m2": None, "rolling_coefficient": None}
    _require("vehicle", merged, where, skip=VehicleParameters._PROPERTIES)
    return merged, {**vehicle_given, **road_given}


def _engine(values, where: str, folder: Path | None) -> tuple[dict, dict]:
    """The [engine] table's fields: the Willans engine's, or an engine known by its fuel map
    (``fuel_map``: the map's name, a path relative to ``folder``, or a result's record of it),
    resized to the displacement given and its full-load curve to ``rated_power_kW``."""
    if not isinstance(values, Mapping):
        fail(where, f"[engine] must be a table of keys, got {values!r}")
    raw = dict(values)
    reference, rated = raw.pop("fuel_map", None), raw.pop("rated_power_kW", None)
    out, given = _table_values("engine", raw, where)
    if reference is None:
        if rated is not None:
            fail(where, "[engine] rated_power_kW goes with fuel_map (it scales the map's full-load curve)")
        _require("engine", out, where, skip=("fuel_map_scale", "full_load_scale"))
        for name in ("fuel_map_scale", "full_load_scale"):
            if name in out:
                fail(where, f"[engine] {name} goes with fuel_map")
        return out, given
    m = _fuel_map(reference, where, folder)
    willans = [given[name] for name in EngineParameters.WILLANS_FIELDS if name in out]
    if willans:
        fail(
            where,
            f"[engine] fuel_map gives the fuel, full-load and motoring torque: {', '.join(willans)} "
            "(the Willans model's keys) go without it",
        )
    if "displacement_m3" in out and "fuel_map_scale" in out:
        if abs(out["displacement_m3"] - m.displacement_m3 * out["fuel_map_scale"]) > 1e-9 * out["displacement_m3"]:
            fail(
                where,
                f"[engine] displacement_m3 and fuel_map_scale disagree (the map {m.name!r} has "
                f"{m.displacement_m3 * 1e3:g} l): give one of the two",
            )
    elif "displacement_m3" in out:
        out["fuel_map_scale"] = out["displacement_m3"] / m.displacement_m3
    else:
        out["fuel_map_scale"] = out.get("fuel_map_scale", 1.0)
        out["displacement_m3"] = m.displacement_m3 * out["fuel_map_scale"]
    if rated is not None:
        if "full_load_scale" in out:
            fail(where, "[engine] give rated_power_kW or full_load_scale, not both")
        if not (
            isinstance(rated, (int, float))
            and not isinstance(rated, bool)
            and math.isfinite(rated)
            and 5.0 <= rated <= 500.0
        ):
            fail(where, f"[engine] rated_power_kW = {rated!r}: expected a number from 5 to 500 kW")
        out["full_load_scale"] = rated * 1e3 / (m.max_power_W * out["fuel_map_scale"])
        given["full_load_scale"] = "rated_power_kW"
        lo, hi = SCHEMA["engine"]["full_load_scale"].low, SCHEMA["engine"]["full_load_scale"].high
        if not lo <= out["full_load_scale"] <= hi:
            fail(
                where,
                f"[engine] rated_power_kW = {rated:g} is {out['full_load_scale']:.3g} times the rated "
                f"power of the map {m.name!r}, {m.max_power_W * out['fuel_map_scale'] / 1e3:.4g} kW (resized): expected "
                f"{lo:g} to {hi:g} times (another map fits this engine better)",
            )
    out.setdefault("idle_speed_rad_s", m.idle_speed_rad_s)
    _require("engine", {**out, **dict.fromkeys(EngineParameters.WILLANS_FIELDS)}, where)
    out["fuel_map"] = m
    return out, given


def _fuel_map(reference, where: str, folder: Path | None):
    """The fuel map a vehicle file or a result names: a shipped map's name or a file's path, or
    a result's record of it ({name, origin, sha256}: the same data, or refused)."""
    record = reference if isinstance(reference, Mapping) else None
    origin = record.get("origin") if record is not None else reference
    if not isinstance(origin, str) or not origin.strip():
        fail(where, f"[engine] fuel_map = {reference!r}: expected a shipped map's name or a map file's path")
    try:
        m = fuel_map(origin, folder)
    except ModelInputError as exc:
        fail(where, f"[engine] fuel_map: {exc}")
    if record is not None and record.get("sha256") != m.sha256:
        fail(
            where,
            f"[engine] fuel_map {origin!r} is not the map the result was solved with (its content changed: "
            f"sha256 {m.sha256[:12]}..., recorded {str(record.get('sha256'))[:12]}...)",
        )
    return m


def _build(cls, table: str, values: dict, given: dict, where: str):
    """The dataclass of a table, its own validation applied; its message names the file key."""
    try:
        return from_dict(cls, values)
    except ModelInputError as exc:
        text = str(exc)
        notes = [f"{name} from the file's {key}" for name, key in given.items() if key != name and name in text]
        fail(where, f"[{table}] {text}" + (f" ({'; '.join(notes)})" if notes else ""))


def _meta(values, where: str) -> dict:
    if not isinstance(values, Mapping):
        fail(where, f"[meta] must be a table, got {values!r}")
    out = {}
    for key, value in values.items():
        if key not in META_TYPES:
            fail(where, "[meta] " + unknown_name_message(key, list(META_TYPES), "key"))
        if value is None:
            continue
        if not isinstance(value, META_TYPES[key]) or (
            key == "references" and not all(isinstance(v, str) for v in value)
        ):
            kind = {str: "a text", list: "a list of texts", dict: "a table"}[META_TYPES[key]]
            fail(where, f"[meta] {key}: expected {kind}, got {value!r}")
        out[key] = copy_json(value)
    for table, keys in out.get("sources", {}).items():
        if table not in SCHEMA:
            fail(where, "[meta.sources] " + unknown_name_message(table, list(SCHEMA), "table"))
        if not isinstance(keys, Mapping):
            fail(where, f'[meta.sources.{table}] must be a table of key = "source"')
        valid = list(keys_by_file_key(table))
        for key, text in keys.items():
            if key not in valid:
                fail(where, f"[meta.sources.{table}] " + unknown_name_message(key, valid, "key"))
            if not isinstance(text, str):
                fail(where, f"[meta.sources.{table}] {key}: expected a text, got {text!r}")
    return out


def spec_from_dict(
    data: Mapping[str, Any], where: str, default_name: str | None = None, folder: Path | None = None
) -> VehicleSpec:
    """A `VehicleSpec` from a vehicle file's content (a parsed TOML file, or a summary's
    ``vehicle_spec``); ``where`` names it in the messages (a path). Refuses, with a
    `ModelInputError` naming ``where``, the table, the key and the reason: an unknown table
    or key, a missing or unsupported ``format_version``, a missing required key, a value that
    is not a number or out of range, what the dataclasses refuse, and an engine beyond the
    transmission's rating (`check_rating`). ``folder``: where a fuel map's relative path starts
    (the vehicle file's folder)."""
    if not isinstance(data, Mapping):
        fail(where, f"expected the tables of a vehicle file, got {type(data).__name__}")
    for key in data:
        if key != "format_version" and key not in ("meta", *TABLES):
            fail(
                where, unknown_name_message(key, ["format_version", "meta", *TABLES], "table or key") + _elsewhere(key)
            )
    version = data.get("format_version")
    if version is None:
        fail(
            where,
            f"format_version missing: a vehicle file starts with format_version = {FORMAT_VERSION} (docs/vehicles.md)",
        )
    if isinstance(version, bool) or version != FORMAT_VERSION:
        fail(
            where, f"format_version = {version!r} is not supported: this cvpst reads format_version = {FORMAT_VERSION}"
        )
    for table in ("vehicle", "engine"):
        if table not in data:
            fail(where, f"[{table}] missing: a vehicle file has [vehicle] and [engine] tables (docs/vehicles.md)")
    meta = _meta(data.get("meta") or {}, where)
    name = meta.pop("name", None) or default_name
    if not name or not name.strip() or "\n" in name:
        fail(where, f"[meta] name: expected a non-empty one-line text, got {name!r}")
    values = {t: _table_values(t, data.get(t) or {}, where) for t in TABLES if t != "engine"}
    values["engine"] = _engine(data.get("engine") or {}, where, folder)
    _require("driveline", values["driveline"][0], where)
    rating = values["transmission"][0].get("rated_torque_Nm")
    engine_values = values["engine"][0]
    if "torque_cap_Nm" not in engine_values:  # the transmission's rating, as the reference engine's 120 N m
        engine_values["torque_cap_Nm"] = DEFAULT_TRANSMISSION.cvt.rated_torque_Nm if rating is None else rating
    driveline_values, driveline_given = values["driveline"]
    sizing = [
        driveline_given[k]
        for k in ("final_drive_ratio", "top_speed_m_s", "n_v_ratio_rad_per_m")
        if k in driveline_values
    ]
    if len(sizing) > 1:
        fail(
            where,
            f"[driveline] give {' or '.join(sizing)}, not both (the top speed or the N/V ratio sizes the "
            "final drive by the rule; a fixed ratio replaces the rule)",
        )
    road_table = "road_load" if values["road_load"][0] else "vehicle"
    empty_road_table = isinstance(data.get("road_load"), Mapping) and not data["road_load"]
    vehicle = _build(VehicleParameters, road_table, *_road_load(values, where, empty_road_table), where)
    engine = _build(EngineParameters, "engine", *values["engine"], where)
    driveline = _build(DrivelineSpec, "driveline", *values["driveline"], where)
    spec = VehicleSpec(name.strip(), vehicle, engine, driveline, rating, meta)
    check_rating(spec, DEFAULT_TRANSMISSION, where)
    return spec


def file_content(path: Path, missing_hint: str = "") -> dict:
    """The parsed TOML of a vehicle file, as editors save it (a UTF-8 byte-order mark and CRLF
    line ends accepted); an unreadable, binary or invalid file refused naming it."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ModelInputError(f"{path}: no such vehicle file{missing_hint}") from None
    except OSError as exc:
        raise ModelInputError(f"{path}: cannot read the vehicle file ({exc.strerror or exc})") from None
    try:
        return tomllib.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError:
        raise ModelInputError(f"{path}: not a text file (a vehicle file is UTF-8 TOML, docs/vehicles.md)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelInputError(f"{path}: not valid TOML ({exc}); a vehicle file is TOML, docs/vehicles.md") from None
