"""Vehicle files: a vehicle, its engine and final drive (and the transmission's rating) in one
documented, versioned TOML file, and `VehicleSpec`, the bundle every command takes by name or
by file (``--vehicle NAME|FILE``) and every result records (``summary.json``).

The format (``format_version = 1``; every key, unit and range: docs/vehicles.md)::

    format_version = 1
    [meta]          name, class, description, references, notes, [meta.sources.<table>]
    [vehicle]       `models.vehicle.VehicleParameters` fields (road load)
    [engine]        `models.engine.EngineParameters` fields; speeds in rpm or rad/s
    [driveline]     `models.driveline.DrivelineSpec`: a fixed final drive, or the rule's top speed
    [transmission]  rated_torque_Nm: the CVT's rating, scaled (the only way to exceed 120 N m)

One source of truth for the checks: this module checks what a file can get wrong (an
unknown table or key, with the nearest valid name; a missing required key; a value that is
not a number or out of its plausible range, which catches unit slips such as litres for
m^3) and hands the values to the dataclasses, whose own validation applies (positive,
idle below maximum speed, ...). Every refusal is a `ModelInputError` naming the file, the
table, the key and the reason.

The transmission's rated envelope (the CVT's 120 N m and 4000 rpm input, `models.parameters.
CVTParameters`): an engine whose torque cap exceeds the CVT's rated torque, or whose maximum
speed exceeds its rated speed, is refused with the reason (`check_rating`). The torque
rating may be scaled through one parameter, ``[transmission] rated_torque_Nm``
(`models.parameters.with_cvt_rated_torque`); the speed rating cannot (the CVT loss model is
fitted up to it).
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

from models.driveline import DrivelineSpec
from models.engine import EngineParameters
from models.errors import InputTypeError, ModelInputError
from models.parameters import (CVT_RATED_TORQUE_RANGE_NM, VARIANTS, TransmissionParameters, variant,
                               with_cvt_rated_torque)
from models.parameters import DEFAULT as DEFAULT_TRANSMISSION
from models.parameters_base import from_dict, unknown_name_message
from models.units import rad_s_to_rpm, rpm_to_rad_s
from models.vehicle import REFERENCE_VEHICLE, VehicleParameters

__all__ = ["FORMAT_VERSION", "DATA_DIR", "Key", "SCHEMA", "VehicleSpec", "check_rating", "read_vehicle_file",
           "spec_from_dict", "spec_from_summary", "shipped_vehicles", "shipped_spec", "vehicle_spec",
           "vehicle_file_text", "write_vehicle_file", "spec_of", "vehicle_meta", "describe"]

#: the version of the vehicle-file format this code reads and writes
FORMAT_VERSION = 1
#: the shipped vehicles, one file each (its stem is the vehicle's name)
DATA_DIR = Path(__file__).with_name("vehicles")
#: the data tables of a file, in the order they are written
TABLES = ("vehicle", "engine", "driveline", "transmission")

#: other units a file may give a key in: suffix -> (unit shown, to SI, from SI)
_UNITS: dict[str, tuple[str, Callable[[float], float], Callable[[float], float]]] = {
    "rpm": ("rpm", rpm_to_rad_s, rad_s_to_rpm),
    "kmh": ("km/h", lambda v: v / 3.6, lambda v: v * 3.6),
}


@dataclass(frozen=True)
class Key:
    """One key of a vehicle file: the dataclass field it sets (SI), its unit, plausible range
    (inclusive, SI) and meaning; ``alias``: the same quantity in other units (rpm, km/h)."""

    table: str
    name: str
    unit: str
    low: float
    high: float
    meaning: str
    required: bool = False
    alias: str | None = None

    def convert(self, file_key: str, value: float) -> float:
        """The SI value of ``value`` given under ``file_key`` (the key or its alias)."""
        return _UNITS[self._alias_suffix][1](value) if file_key == self.alias and self.alias else value

    @property
    def alias_unit(self) -> str | None:
        """The unit of the alias, as shown (rpm, km/h)."""
        return _UNITS[self._alias_suffix][0] if self.alias else None

    @property
    def _alias_suffix(self) -> str:
        return self.alias.rsplit("_", 1)[1]

    def shown(self, file_key: str, si_value: float) -> float:
        """``si_value`` in the unit of ``file_key``."""
        return _UNITS[self._alias_suffix][2](si_value) if file_key == self.alias and self.alias else si_value


def _rpm(v):
    return rpm_to_rad_s(v)


def _kmh(v):
    return v / 3.6


#: every key of every data table
SCHEMA: dict[str, dict[str, Key]] = {t: {} for t in TABLES}
for _key in (
    Key("vehicle", "mass_kg", "kg", 300.0, 5000.0, "test mass (kerb mass plus driver and load)", True),
    Key("vehicle", "rotating_mass_fraction", "-", 0.0, 0.3,
        "rotating-mass allowance of wheels and driveline downstream of the transmission, fraction of mass_kg"),
    Key("vehicle", "drag_area_m2", "m^2", 0.2, 3.0, "aerodynamic drag area c_d A", True),
    Key("vehicle", "rolling_coefficient", "-", 0.003, 0.05, "rolling-resistance coefficient c_r", True),
    Key("vehicle", "air_density_kg_m3", "kg/m^3", 0.8, 1.5, "air density"),
    Key("vehicle", "gravity_m_s2", "m/s^2", 9.7, 9.9, "gravitational acceleration"),
    Key("vehicle", "wheel_radius_m", "m", 0.15, 0.6, "dynamic rolling radius of the driven wheels", True),
    Key("engine", "displacement_m3", "m^3", 3e-4, 8e-3, "swept volume (1.4 l = 1.4e-3 m^3)", True),
    Key("engine", "stroke_m", "m", 0.03, 0.15, "piston stroke", True),
    Key("engine", "fuel_lower_heating_value_J_kg", "J/kg", 2.0e7, 5.5e7, "fuel lower heating value"),
    Key("engine", "willans_e00", "-", 0.2, 0.7, "Willans efficiency e0 at zero piston speed"),
    Key("engine", "willans_e01_s_m", "s/m", -0.1, 0.1, "Willans efficiency, term linear in piston speed"),
    Key("engine", "willans_e02_s2_m2", "s^2/m^2", -0.01, 0.01, "Willans efficiency, quadratic term"),
    Key("engine", "willans_e1_per_Pa", "1/Pa", 0.0, 1e-7, "Willans efficiency fall with load"),
    Key("engine", "friction_pme00_Pa", "Pa", 0.0, 6e5, "friction + pumping mep at zero piston speed"),
    Key("engine", "friction_pme02_Pa_s2_m2", "Pa s^2/m^2", 0.0, 2000.0, "friction mep, quadratic term"),
    Key("engine", "full_load_peak_torque_Nm", "N m", 20.0, 1000.0, "peak of the full-load torque curve", True),
    Key("engine", "full_load_peak_speed_rad_s", "rad/s", _rpm(1000.0), _rpm(8000.0),
        "engine speed of that peak", True, "full_load_peak_speed_rpm"),
    Key("engine", "full_load_idle_torque_Nm", "N m", 5.0, 1000.0, "full-load torque at idle speed", True),
    Key("engine", "torque_cap_Nm", "N m", 10.0, 1000.0,
        "cap on the engine's torque (default: the transmission's rated torque; never above it)"),
    Key("engine", "idle_speed_rad_s", "rad/s", _rpm(400.0), _rpm(1500.0), "warm idle speed", True, "idle_speed_rpm"),
    Key("engine", "max_speed_rad_s", "rad/s", _rpm(1500.0), _rpm(9000.0),
        "highest engine speed used (never above the CVT's rated input speed)", True, "max_speed_rpm"),
    Key("engine", "inertia_kg_m2", "kg m^2", 0.02, 1.0, "rotating inertia of engine and flywheel", True),
    Key("engine", "fuel_cutoff_smoothing_Pa", "Pa", 1e2, 5e4, "smoothing of the overrun fuel cut-off (model choice)"),
    Key("engine", "torque_cap_smoothing_Nm", "N m", 0.1, 20.0, "smoothing of the torque cap (model choice)"),
    Key("driveline", "final_drive_ratio", "-", 0.5, 20.0,
        "fixed final drive ratio for every layout (default: the rule, per layout)"),
    Key("driveline", "top_speed_m_s", "m/s", _kmh(80.0), _kmh(300.0),
        "design top speed of the final-drive rule (default 160 km/h)", False, "top_speed_kmh"),
    Key("driveline", "final_drive_efficiency", "-", 0.8, 1.0, "constant mesh efficiency of the final drive"),
    Key("transmission", "rated_torque_Nm", "N m", *CVT_RATED_TORQUE_RANGE_NM,
        "the CVT's rated input torque (default: the model variant's, 120 N m); scales the CVT"),
):
    SCHEMA[_key.table][_key.name] = _key

#: the dataclass each data table builds (the transmission table is the spec's own field)
_CLASSES = {"vehicle": VehicleParameters, "engine": EngineParameters, "driveline": DrivelineSpec}
#: keys of [meta] and their TOML types
_META = {"name": str, "class": str, "description": str, "references": list, "notes": str, "sources": dict,
         "derived_from": str}


@dataclass(frozen=True)
class VehicleSpec:
    """A vehicle as a file states it: name, road load, engine, final drive, and the CVT's rated
    torque (None: the model variant's own). ``meta`` (class, description, references,
    sources, ...) is carried along for the record and compares as nothing: two specs of
    equal physics and name are equal. Picklable (sweeps and comparisons send it to workers)."""

    name: str
    vehicle: VehicleParameters = REFERENCE_VEHICLE
    engine: EngineParameters = EngineParameters()
    driveline: DrivelineSpec = DrivelineSpec()
    #: the CVT's rated input torque, N m (``[transmission] rated_torque_Nm``); None: the variant's
    rated_torque_Nm: float | None = None
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip() or "\n" in self.name:
            raise ModelInputError(f"VehicleSpec.name: expected a non-empty one-line text, got {self.name!r}")
        for attr, cls in (("vehicle", VehicleParameters), ("engine", EngineParameters), ("driveline", DrivelineSpec)):
            if not isinstance(getattr(self, attr), cls):
                raise ModelInputError(f"VehicleSpec.{attr}: expected {cls.__name__}, got {getattr(self, attr)!r}")
        r = self.rated_torque_Nm
        if r is not None:
            lo, hi = CVT_RATED_TORQUE_RANGE_NM
            if isinstance(r, bool) or not isinstance(r, (int, float)) or not (math.isfinite(r) and lo <= r <= hi):
                raise ModelInputError(f"VehicleSpec.rated_torque_Nm: expected a number from {lo:g} to {hi:g} N m "
                                      f"or None, got {r!r}")
        if not isinstance(self.meta, dict):
            raise ModelInputError(f"VehicleSpec.meta: expected a dict, got {self.meta!r}")

    def physics(self) -> dict:
        """Every number of the spec, SI, by table (what the results depend on)."""
        d = self.driveline
        return {
            "vehicle": {k: float(v) for k, v in dataclasses.asdict(self.vehicle).items()},
            "engine": {k: float(v) for k, v in dataclasses.asdict(self.engine).items()},
            "driveline": {"final_drive_ratio": None if d.is_rule else float(d.final_drive_ratio),
                          "top_speed_m_s": float(d.top_speed_m_s) if d.is_rule else None,
                          "final_drive_efficiency": float(d.final_drive_efficiency)},
            "transmission": {"rated_torque_Nm": None if self.rated_torque_Nm is None else float(self.rated_torque_Nm)},
        }

    @property
    def digest(self) -> str:
        """SHA-256 of `physics` (canonical JSON): equal numbers, equal digest, whatever the name
        or meta. Studies record it, so a changed file under the same name is not reused."""
        text = json.dumps(self.physics(), sort_keys=True, allow_nan=False, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def to_dict(self) -> dict:
        """The spec as the file's tables (SI keys; None where a default rule applies): what
        ``summary.json`` holds as ``vehicle_spec``, read back by `spec_from_dict`."""
        return {"format_version": FORMAT_VERSION, "meta": {"name": self.name, **_copy(self.meta)}, **self.physics()}

    def transmission(self, model: str | TransmissionParameters = "default") -> str | TransmissionParameters:
        """The transmission for `models.powertrain.Powertrain`: ``model`` itself, or its
        parameters with the CVT scaled to this spec's rated torque."""
        if self.rated_torque_Nm is None:
            return model
        params = _variant(model)
        if params.cvt.rated_torque_Nm == self.rated_torque_Nm:
            return model
        return with_cvt_rated_torque(params, float(self.rated_torque_Nm))


def _variant(model) -> TransmissionParameters:
    return variant(model) if isinstance(model, str) else model


def _copy(value):
    """A deep copy of JSON-like data (meta)."""
    return json.loads(json.dumps(value))


def check_rating(spec: VehicleSpec, transmission: str | TransmissionParameters = DEFAULT_TRANSMISSION,
                 where: str | None = None) -> None:
    """Refuse a vehicle that asks more of the transmission than its rated envelope: the
    engine's torque cap above the CVT's rated input torque (the spec's own rating if it
    scales it), or its maximum speed above the CVT's rated input speed."""
    cvt = _variant(spec.transmission(transmission)).cvt
    where = where or f"vehicle {spec.name}"
    e = spec.engine
    if e.torque_cap_Nm > cvt.rated_torque_Nm:
        raise ModelInputError(
            f"{where}: [engine] torque_cap_Nm = {e.torque_cap_Nm:g} N m is above the transmission's rated input "
            f"torque {cvt.rated_torque_Nm:g} N m: the CVT would be overloaded. Lower torque_cap_Nm (the engine is "
            "then held to it), or scale the CVT with [transmission] rated_torque_Nm (docs/vehicles.md)")
    if e.max_speed_rad_s > cvt.rated_speed_rad_s * (1 + 1e-12):
        raise ModelInputError(
            f"{where}: [engine] max_speed = {rad_s_to_rpm(e.max_speed_rad_s):g} rpm is above the CVT's rated "
            f"input speed {rad_s_to_rpm(cvt.rated_speed_rad_s):g} rpm: give max_speed_rpm <= "
            f"{rad_s_to_rpm(cvt.rated_speed_rad_s):g} (the engine is then governed there; the CVT's speed rating "
            "cannot be scaled, its loss model is fitted up to it)")


# --- reading ------------------------------------------------------------------------------
def _fail(where: str, text: str):
    raise ModelInputError(f"{where}: {text}")


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _table_values(table: str, values, where: str) -> tuple[dict, dict]:
    """(SI field values, file key of each field) of one data table, each key known, each value
    a number within its range, each required key present."""
    keys = SCHEMA[table]
    by_file_key = {k.name: k for k in keys.values()} | {k.alias: k for k in keys.values() if k.alias}
    if not isinstance(values, Mapping):
        _fail(where, f"[{table}] must be a table of keys, got {values!r}")
    out, given = {}, {}
    for file_key, value in values.items():
        if file_key not in by_file_key:
            _fail(where, f"[{table}] " + unknown_name_message(file_key, list(by_file_key), "key"))
        if value is None:  # a summary's null: the default
            continue
        k = by_file_key[file_key]
        if k.name in given:
            _fail(where, f"[{table}] give {given[k.name]} or {file_key}, not both (the same quantity)")
        unit = k.alias_unit if file_key == k.alias else k.unit
        if not _number(value):
            _fail(where, f"[{table}] {file_key} = {value!r}: expected a number ({unit}; {k.meaning})")
        si = float(k.convert(file_key, value))
        if not k.low <= si <= k.high:
            lo, hi = k.shown(file_key, k.low), k.shown(file_key, k.high)
            _fail(where, f"[{table}] {file_key} = {value:g}: out of range, expected {lo:.6g} to {hi:.6g} {unit} "
                         f"({k.meaning})")
        out[k.name], given[k.name] = si, file_key
    for k in keys.values():
        if k.required and k.name not in out:
            names = f"{k.alias} (or {k.name})" if k.alias else k.name
            _fail(where, f"[{table}] {names} missing: a required key ({k.meaning}, {k.alias_unit or k.unit})")
    return out, given


def _build(cls, table: str, values: dict, given: dict, where: str):
    """The dataclass of a table, its own validation applied; its message names the file key."""
    try:
        return from_dict(cls, values)
    except ModelInputError as exc:
        text = str(exc)
        notes = [f"{name} from the file's {key}" for name, key in given.items() if key != name and name in text]
        _fail(where, f"[{table}] {text}" + (f" ({'; '.join(notes)})" if notes else ""))


def _meta(values, where: str) -> dict:
    if not isinstance(values, Mapping):
        _fail(where, f"[meta] must be a table, got {values!r}")
    out = {}
    for key, value in values.items():
        if key not in _META:
            _fail(where, "[meta] " + unknown_name_message(key, list(_META), "key"))
        if value is None:
            continue
        if not isinstance(value, _META[key]) or (key == "references" and not all(isinstance(v, str) for v in value)):
            kind = {str: "a text", list: "a list of texts", dict: "a table"}[_META[key]]
            _fail(where, f"[meta] {key}: expected {kind}, got {value!r}")
        out[key] = _copy(value)
    for table, keys in out.get("sources", {}).items():
        if table not in SCHEMA:
            _fail(where, "[meta.sources] " + unknown_name_message(table, list(SCHEMA), "table"))
        if not isinstance(keys, Mapping):
            _fail(where, f"[meta.sources.{table}] must be a table of key = \"source\"")
        valid = [k.name for k in SCHEMA[table].values()] + [k.alias for k in SCHEMA[table].values() if k.alias]
        for key, text in keys.items():
            if key not in valid:
                _fail(where, f"[meta.sources.{table}] " + unknown_name_message(key, valid, "key"))
            if not isinstance(text, str):
                _fail(where, f"[meta.sources.{table}] {key}: expected a text, got {text!r}")
    return out


def spec_from_dict(data: Mapping[str, Any], where: str, default_name: str | None = None) -> VehicleSpec:
    """A `VehicleSpec` from a vehicle file's content (a parsed TOML file, or a summary's
    ``vehicle_spec``); ``where`` names it in the messages (a path). Refuses, with a
    `ModelInputError` naming ``where``, the table, the key and the reason: an unknown table
    or key, a missing or unsupported ``format_version``, a missing required key, a value that
    is not a number or out of range, what the dataclasses refuse, and an engine beyond the
    transmission's rating (`check_rating`)."""
    if not isinstance(data, Mapping):
        _fail(where, f"expected the tables of a vehicle file, got {type(data).__name__}")
    for key in data:
        if key != "format_version" and key not in ("meta", *TABLES):
            _fail(where, unknown_name_message(key, ["format_version", "meta", *TABLES], "table or key"))
    version = data.get("format_version")
    if version is None:
        _fail(where, f"format_version missing: a vehicle file starts with format_version = {FORMAT_VERSION} "
                     "(docs/vehicles.md)")
    if isinstance(version, bool) or version != FORMAT_VERSION:
        _fail(where, f"format_version = {version!r} is not supported: this cvpst reads format_version = "
                     f"{FORMAT_VERSION}")
    for table in ("vehicle", "engine"):
        if table not in data:
            _fail(where, f"[{table}] missing: a vehicle file has [vehicle] and [engine] tables (docs/vehicles.md)")
    meta = _meta(data.get("meta") or {}, where)
    name = meta.pop("name", None) or default_name
    if not name or not name.strip() or "\n" in name:
        _fail(where, f"[meta] name: expected a non-empty one-line text, got {name!r}")
    values = {t: _table_values(t, data.get(t) or {}, where) for t in TABLES}
    rating = values["transmission"][0].get("rated_torque_Nm")
    engine_values, engine_given = values["engine"]
    if "torque_cap_Nm" not in engine_values:  # the transmission's rating, as the reference engine's 120 N m
        engine_values["torque_cap_Nm"] = DEFAULT_TRANSMISSION.cvt.rated_torque_Nm if rating is None else rating
    driveline_values, driveline_given = values["driveline"]
    if "final_drive_ratio" in driveline_values and "top_speed_m_s" in driveline_values:
        _fail(where, f"[driveline] give final_drive_ratio or {driveline_given['top_speed_m_s']}, not both (the "
                     "top speed sizes the final drive by the rule; a fixed ratio replaces the rule)")
    parts = {t: _build(cls, t, *values[t], where) for t, cls in _CLASSES.items()}
    spec = VehicleSpec(name.strip(), parts["vehicle"], parts["engine"], parts["driveline"], rating, meta)
    check_rating(spec, DEFAULT_TRANSMISSION, where)
    return spec


def read_vehicle_file(path) -> VehicleSpec:
    """The `VehicleSpec` of a vehicle file (TOML, docs/vehicles.md); any problem raises a
    `ModelInputError` naming the file, the table, the key and the reason, never another
    exception. Its name: ``[meta] name``, else the file's stem; a name of a shipped vehicle
    is refused unless the numbers are that vehicle's."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ModelInputError(f"{path}: no such vehicle file (or a shipped vehicle's name: "
                              f"{', '.join(shipped_vehicles())})") from None
    except OSError as exc:
        raise ModelInputError(f"{path}: cannot read the vehicle file ({exc.strerror or exc})") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise ModelInputError(f"{path}: not a text file (a vehicle file is UTF-8 TOML, docs/vehicles.md)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelInputError(f"{path}: not valid TOML ({exc}); a vehicle file is TOML, docs/vehicles.md") from None
    spec = spec_from_dict(data, str(path), default_name=path.stem)
    if path.resolve().parent != DATA_DIR.resolve():
        _check_name(spec, str(path))
    return spec


def _check_name(spec: VehicleSpec, where: str) -> None:
    """A shipped vehicle's name is refused on other numbers (results would name the wrong car)."""
    if spec.name in shipped_vehicles() and shipped_spec(spec.name).digest != spec.digest:
        _fail(where, f"[meta] name = {spec.name!r} is a shipped vehicle's name, but the numbers differ from "
                     f"that vehicle's: give this vehicle a name of its own")


def spec_from_summary(summary) -> VehicleSpec:
    """The vehicle of a result: a ``summary.json`` (its path, its folder, or the dict) as
    `ocp.solution.Solution` writes it (``vehicle_spec``); a summary from before vehicle files
    names a shipped vehicle (``vehicle``)."""
    where = "summary"
    if not isinstance(summary, Mapping):
        path = Path(summary)
        path = path / "summary.json" if path.is_dir() else path
        where = str(path)
        try:
            summary = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ModelInputError(f"{path}: cannot read a summary ({exc})") from None
        if not isinstance(summary, Mapping):
            _fail(where, "not a summary (expected a JSON object)")
    data = summary.get("vehicle_spec")
    if data is None:
        name = summary.get("vehicle")
        if isinstance(name, str) and name in shipped_vehicles():
            return shipped_spec(name)
        _fail(where, f"no vehicle_spec, and vehicle {name!r} is not a shipped vehicle")
    spec = spec_from_dict(data, f"{where}: vehicle_spec")
    recorded = summary.get("vehicle_sha256")
    if recorded is not None and recorded != spec.digest:
        _fail(where, "vehicle_sha256 does not match vehicle_spec (the summary was edited?)")
    _check_name(spec, f"{where}: vehicle_spec")
    return spec


# --- the shipped vehicles -----------------------------------------------------------------
@functools.cache
def shipped_vehicles() -> tuple[str, ...]:
    """The shipped vehicles' names (``models/vehicles/*.toml``), the reference car first."""
    names = sorted(p.stem for p in DATA_DIR.glob("*.toml"))
    return tuple(["reference"] + [n for n in names if n != "reference"])


@functools.cache
def shipped_spec(name: str) -> VehicleSpec:
    """A shipped vehicle by name (read once)."""
    if name not in shipped_vehicles():
        raise ModelInputError(unknown_name_message(name, list(shipped_vehicles()), "vehicle"))
    return read_vehicle_file(DATA_DIR / f"{name}.toml")


def _looks_like_path(text: str) -> bool:
    return text.lower().endswith(".toml") or os.sep in text or "/" in text or Path(text).is_file()


def vehicle_spec(value: "VehicleSpec | VehicleParameters | str | os.PathLike" = "reference") -> VehicleSpec:
    """The `VehicleSpec` of a shipped vehicle's name, a vehicle file's path, a spec itself, or
    road-load parameters alone (with the reference engine and final-drive rule; named
    "reference" where they are the reference car's, else "custom")."""
    if isinstance(value, VehicleSpec):
        return value
    if isinstance(value, VehicleParameters):
        ref = shipped_spec("reference")
        return ref if value == ref.vehicle else VehicleSpec("custom", value)
    if isinstance(value, os.PathLike):
        return read_vehicle_file(value)
    if isinstance(value, str):
        if value in shipped_vehicles():
            return shipped_spec(value)
        if _looks_like_path(value):
            return read_vehicle_file(value)
        raise ModelInputError(unknown_name_message(value, list(shipped_vehicles()), "vehicle")
                              + "; or give a vehicle file (.toml, docs/vehicles.md)")
    raise InputTypeError(f"vehicle: expected a name, a vehicle file or a VehicleSpec, got {type(value).__name__} {value!r}")


# --- what a result records ----------------------------------------------------------------
def _matches(spec: VehicleSpec, pt) -> bool:
    """True where the powertrain ``pt`` has exactly the spec's vehicle, engine, final drive and
    CVT rating."""
    if spec.vehicle != pt.vehicle or spec.engine != pt.engine:
        return False
    if spec.driveline.parameters(pt.layout, pt.engine, pt.vehicle, pt.transmission_parameters) != pt.driveline:
        return False
    own = VARIANTS.get(pt.model_name)
    rating = spec.rated_torque_Nm if spec.rated_torque_Nm is not None else (own.cvt.rated_torque_Nm if own else None)
    return rating == pt.rated_cvt_torque_Nm


def spec_of(pt) -> VehicleSpec:
    """The vehicle a `models.powertrain.Powertrain` drives: the spec it was built from (or a
    shipped one) where its parts are exactly that spec's; else a spec of its own parts named
    "custom" (a design study that changed the mass, the final drive, ...), with the final
    drive fixed where it is not the rule's and ``meta.derived_from`` naming its origin."""
    own = getattr(pt, "vehicle_spec", None)
    for spec in ([own] if own is not None else []) + [shipped_spec(n) for n in shipped_vehicles()]:
        if _matches(spec, pt):
            return spec
    rule = own.driveline if own is not None else DrivelineSpec()
    d = pt.driveline
    if rule.parameters(pt.layout, pt.engine, pt.vehicle, pt.transmission_parameters) != d:
        rule = DrivelineSpec(final_drive_ratio=float(d.final_drive_ratio),
                             final_drive_efficiency=float(d.final_drive_efficiency))
    base = VARIANTS.get(pt.model_name)
    rating = float(pt.rated_cvt_torque_Nm)
    meta = {"notes": "the parameters of this run, changed from those of a named vehicle (a design study)"}
    if own is not None:
        meta["derived_from"] = own.name
    return VehicleSpec("custom", pt.vehicle, pt.engine, rule,
                       None if base is not None and base.cvt.rated_torque_Nm == rating else rating, meta)


def vehicle_meta(pt) -> dict:
    """What a result's summary records of its vehicle: ``vehicle`` (the name),
    ``vehicle_sha256`` (`VehicleSpec.digest`) and ``vehicle_spec`` (`VehicleSpec.to_dict`)."""
    spec = spec_of(pt)
    return {"vehicle": spec.name, "vehicle_sha256": spec.digest, "vehicle_spec": spec.to_dict()}


# --- writing ------------------------------------------------------------------------------
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else _toml_string(key)


def _toml_string(text: str) -> str:
    # a JSON string is a TOML basic string, once DEL is escaped too
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ModelInputError(f"vehicle file: cannot write the non-finite number {value!r}")
        return repr(value)  # the shortest text that reads back as this float
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list):
        items = [_toml_value(v) for v in value]
        if sum(len(i) + 2 for i in items) < 60:
            return "[" + ", ".join(items) + "]"
        return "[\n" + "".join(f"    {i},\n" for i in items) + "]"
    raise ModelInputError(f"vehicle file: cannot write {value!r} in TOML")


def _file_value(k: Key, si_value: float) -> tuple[str, float]:
    """(key, value) to write: the rpm or km/h alias where it reads back as exactly this value."""
    if k.alias:
        shown = round(k.shown(k.alias, si_value), 9)
        if k.convert(k.alias, shown) == si_value:
            return k.alias, shown
    return k.name, si_value


def _meta_text(meta: dict) -> list[str]:
    lines = ["[meta]"]
    sources = meta.get("sources") or {}
    for key, value in meta.items():
        if key != "sources":
            lines.append(f"{_toml_key(key)} = {_toml_value(value)}")
    for table, keys in sources.items():
        lines += ["", f"[meta.sources.{_toml_key(table)}]"]
        lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in keys.items()]
    return lines


def vehicle_file_text(spec: VehicleSpec) -> str:
    """The vehicle file of a spec (every key written, so a later change of a default cannot
    change the vehicle; speeds in rpm and km/h where exact), readable by `read_vehicle_file`
    as this very spec."""
    physics = spec.physics()
    lines = ["# cvpst vehicle file: format, keys, units and ranges in docs/vehicles.md",
             f"format_version = {FORMAT_VERSION}", ""]
    lines += _meta_text({"name": spec.name, **_copy(spec.meta)})
    for table in TABLES:
        lines += ["", f"[{table}]"]
        for name, k in SCHEMA[table].items():
            value = physics[table][name]
            if value is None:
                default = {"final_drive_ratio": "the rule, per layout (top_speed sizes it)",
                           "top_speed_m_s": "unused: the final drive ratio is fixed",
                           "rated_torque_Nm": "the model variant's (120 N m)"}[name]
                lines.append(f"# {k.alias or name}: {default}")
                continue
            key, shown = _file_value(k, value)
            unit = k.alias_unit if key == k.alias else k.unit
            lines.append(f"{key} = {_toml_value(shown)}  # {unit}, {k.meaning}")
    return "\n".join(lines) + "\n"


def write_vehicle_file(spec_or_summary, path) -> Path:
    """Write a vehicle file: of a `VehicleSpec`, or of the vehicle of a result (a summary dict,
    a ``summary.json`` path or its folder, `spec_from_summary`). Returns the path."""
    spec = spec_or_summary if isinstance(spec_or_summary, VehicleSpec) else spec_from_summary(spec_or_summary)
    path = Path(path)
    path.write_text(vehicle_file_text(spec), encoding="utf-8")
    return path


def describe(spec: VehicleSpec) -> dict:
    """A spec's headline numbers, for reports (SI except where the key says): class, mass,
    drag area, displacement, peak and capped torque, the power at the maximum speed, the CVT
    rating and the final drive of every layout (`models.powertrain.powertrain`)."""
    from models.engine import max_torque_Nm
    from models.layouts import LAYOUTS
    from models.powertrain import powertrain

    e = spec.engine
    pts = {layout: powertrain(layout, vehicle=spec) for layout in LAYOUTS}
    return {
        "name": spec.name, "class": spec.meta.get("class", ""), "mass_kg": spec.vehicle.mass_kg,
        "drag_area_m2": spec.vehicle.drag_area_m2, "rolling_coefficient": spec.vehicle.rolling_coefficient,
        "displacement_l": e.displacement_m3 * 1e3, "peak_torque_Nm": e.full_load_peak_torque_Nm,
        "torque_cap_Nm": e.torque_cap_Nm, "max_speed_rpm": rad_s_to_rpm(e.max_speed_rad_s),
        "power_at_max_speed_kW": float(max_torque_Nm(e.max_speed_rad_s, e)) * e.max_speed_rad_s / 1e3,
        "cvt_rated_torque_Nm": next(iter(pts.values())).rated_cvt_torque_Nm,
        **{f"final_drive_{layout}": pt.driveline.final_drive_ratio for layout, pt in pts.items()},
        "vehicle_sha256": spec.digest,
    }
