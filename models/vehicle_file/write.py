"""Writing a vehicle file: every key of a spec with its unit and meaning, readable back as the
very same spec (floats written as the shortest text that reads back exactly)."""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

from models.errors import ModelInputError
from models.fuel_map_file import shipped_maps
from models.vehicle_file.schema import FORMAT_VERSION, FUEL_MAP_KEYS, SCHEMA, TABLES, Key
from models.vehicle_file.shipped import spec_from_summary
from models.vehicle_file.spec import VehicleSpec, copy_json

__all__ = ["vehicle_file_text", "write_vehicle_file"]

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
#: what a key left to its default rule means, written as a comment
_DEFAULTS = {
    "final_drive_ratio": "the rule, per layout (top_speed sizes it)",
    "top_speed_m_s": "unused: the final drive ratio is fixed, or the N/V ratio sizes it",
    "rated_torque_Nm": "the model variant's (120 N m)",
}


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
    if k.write_alias and k.aliases:
        alias = k.aliases[0].file_key
        shown = round(k.shown(alias, si_value), 9)
        if k.convert(alias, shown) == si_value:
            return alias, shown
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


def _map_reference(origin: str, folder: Path | None) -> str:
    """A fuel map's record as a vehicle file in ``folder`` names it: a shipped map by name; a map
    file (recorded relative to the working directory) relative to ``folder``, as the file is read."""
    if folder is None or origin in shipped_maps() or Path(origin).is_absolute():
        return origin
    return os.path.relpath(os.path.abspath(origin), os.path.abspath(folder))


def vehicle_file_text(spec: VehicleSpec, folder: Path | None = None) -> str:
    """The vehicle file of a spec (every key written, so a later change of a default cannot
    change the vehicle; speeds in rpm and km/h where exact), readable by
    `models.vehicle_file.read_vehicle_file` as this very spec; ``folder``: where the file is
    written (a map file's path is relative to it; default: the working directory)."""
    physics = spec.physics()
    lines = [
        "# cvpst vehicle file: format, keys, units and ranges in docs/vehicles.md",
        f"format_version = {FORMAT_VERSION}",
        "",
    ]
    lines += _meta_text({"name": spec.name, **copy_json(spec.meta)})
    for table in (t for t in TABLES if t in physics):
        lines += ["", f"[{table}]"]
        record = physics[table].get("fuel_map")
        if record is not None:  # an engine known by its fuel map: the map by name or path
            lines.append(
                f"fuel_map = {_toml_value(_map_reference(record['origin'], folder))}  # {FUEL_MAP_KEYS['fuel_map']} "
                f"(sha256 {record['sha256'][:12]}...)"
            )
        for name, k in SCHEMA[table].items():
            if name not in physics[table]:
                continue
            value = physics[table][name]
            if value is None:
                lines.append(f"# {k.aliases[0].file_key if k.write_alias else name}: {_DEFAULTS[name]}")
                continue
            key, shown = _file_value(k, value)
            lines.append(f"{key} = {_toml_value(shown)}  # {k.unit_of(key)}, {k.meaning}")
    return "\n".join(lines) + "\n"


def write_vehicle_file(spec_or_summary, path) -> Path:
    """Write a vehicle file: of a `VehicleSpec`, or of the vehicle of a result (a summary dict,
    a ``summary.json`` path or its folder, `models.vehicle_file.spec_from_summary`). Returns the path."""
    spec = spec_or_summary if isinstance(spec_or_summary, VehicleSpec) else spec_from_summary(spec_or_summary)
    path = Path(path)
    path.write_text(vehicle_file_text(spec, path.parent), encoding="utf-8")
    return path
