"""A fuel-map file read and checked (the format: docs/engine.md): its TOML header, its grid of
engine speed x brake torque -> fuel rate or BSFC, and the shipped maps (`models/engines/`).
The smooth CasADi expression of a map is `models.fuel_map`'s."""

from __future__ import annotations

import functools
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.checks import file_number
from models.errors import ModelInputError
from models.parameters_base import unknown_name_message
from models.units import rpm_to_rad_s

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

#: the shipped maps, one file each (its stem is its name)
DATA_DIR = Path(__file__).with_name("engines")


#: the format version of a fuel-map file this code reads
FORMAT_VERSION = 1


#: the highest brake efficiency a gasoline engine's map may show (the best production SI
#: engines reach about 0.41; 0.45 is beyond any: a BSFC of 186 g/kWh at 43 MJ/kg)
MAX_BRAKE_EFFICIENCY = 0.45


#: header keys: name -> (TOML type, required, meaning)
HEADER = {
    "format_version": (int, True, "the format version, 1"),
    "name": (str, True, "the map's name"),
    "title": (str, False, "a one-line description"),
    "technology": (str, False, "pfi_na, atkinson or turbo_di"),
    "displacement_l": (float, True, "the engine's displacement, litres"),
    "rated_power_kW": (float, False, "the rated power, kW"),
    "rated_speed_rpm": (float, False, "the rated speed, rpm"),
    "idle_speed_rpm": (float, True, "the warm idle speed, rpm"),
    "fuel": (str, False, "the test fuel"),
    "fuel_lower_heating_value_MJ_per_kg": (float, True, "the test fuel's lower heating value, MJ/kg"),
    "source": (str, True, "where the data come from"),
    "licence": (str, True, "the data's licence"),
    "derivation": (str, False, "what was done to the source data"),
    "notes": (str, False, "notes"),
    "reference_displacement_l": (float, False, "a generic map's reference displacement, litres"),
    "reference_rated_speed_rpm": (float, False, "a generic map's reference rated speed, rpm"),
    "full_load_speed_rpm": (list, True, "the full-load curve's speeds, rpm"),
    "full_load_torque_Nm": (list, True, "the full-load torque at those speeds, N m"),
    "motoring_torque_Nm": (list, True, "the zero-fuel (motoring) brake torque at those speeds, N m (negative)"),
}


TECHNOLOGIES = ("pfi_na", "atkinson", "turbo_di")


FUEL_COLUMNS = {"fuel_g_per_s": "fuel rate, g/s", "bsfc_g_per_kWh": "brake-specific fuel consumption, g/kWh"}


@dataclass(frozen=True, eq=False)
class FuelMap:
    """A fuel map as read (SI): its grid ``fuel_kg_s[i][j]`` at ``speed_rad_s[i]``, ``torque_Nm[j]``,
    its curves, the test fuel's heating value and its header (``meta``: name, source, licence,
    ...). Compares and hashes by ``sha256`` (of the file's bytes, or of the data)."""

    name: str
    speed_rad_s: tuple
    torque_Nm: tuple
    fuel_kg_s: tuple
    curve_speed_rad_s: tuple
    full_load_torque_Nm: tuple
    motoring_torque_Nm: tuple
    displacement_m3: float
    idle_speed_rad_s: float
    fuel_lower_heating_value_J_kg: float
    meta: dict = field(default_factory=dict)
    sha256: str = ""
    #: where it was read from: a shipped map's name, or a file's path
    origin: str = ""

    def __eq__(self, other):
        return isinstance(other, FuelMap) and other.sha256 == self.sha256

    def __hash__(self):
        return hash(self.sha256)

    @property
    def max_power_W(self) -> float:
        """The largest power on the full-load curve's points, W."""
        return float(max(t * w for t, w in zip(self.full_load_torque_Nm, self.curve_speed_rad_s)))

    @property
    def technology(self) -> str:
        return str(self.meta.get("technology", ""))

    def record(self) -> dict:
        """What a result records of the map: its name, origin and digest (the data themselves are
        the file's, shipped or the user's)."""
        return {"name": self.name, "origin": self.origin, "sha256": self.sha256}


# --- reading ------------------------------------------------------------------------------
def _fail(where: str, text: str):
    raise ModelInputError(f"{where}: {text}")


def _header(lines: list[str], where: str) -> dict:
    text = "\n".join(line[1:].lstrip(" ") if line.startswith("#") else line for line in lines)
    try:
        head = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        _fail(where, f"the header (the leading '# ' lines) is not valid TOML ({exc}); docs/engine.md")
    for key, value in head.items():
        if key not in HEADER:
            _fail(where, "header: " + unknown_name_message(key, list(HEADER), "key"))
        kind = HEADER[key][0]
        ok = isinstance(value, kind) or (kind is float and isinstance(value, int) and not isinstance(value, bool))
        if not ok:
            _fail(where, f"header: {key} = {value!r}: expected {kind.__name__} ({HEADER[key][2]})")
    for key, (_, required, meaning) in HEADER.items():
        if required and key not in head:
            _fail(where, f"header: {key} missing ({meaning}; docs/engine.md)")
    if head["format_version"] != FORMAT_VERSION:
        _fail(
            where,
            f"header: format_version = {head['format_version']!r} is not supported: this cvpst reads {FORMAT_VERSION}",
        )
    if "technology" in head and head["technology"] not in TECHNOLOGIES:
        _fail(where, "header: " + unknown_name_message(head["technology"], list(TECHNOLOGIES), "technology"))
    if not head["name"].strip() or "\n" in head["name"]:
        _fail(where, f"header: name = {head['name']!r}: expected a non-empty one-line text (the map's name)")
    for key in (k for k, (kind, _, _) in HEADER.items() if kind is float and k in head):
        if not (math.isfinite(head[key]) and head[key] > 0):
            _fail(where, f"header: {key} = {head[key]!r}: expected a positive number ({HEADER[key][2]})")
    if not 0.3 <= head["displacement_l"] <= 8.0:
        _fail(where, f"header: displacement_l = {head['displacement_l']:g}: out of range, expected 0.3 to 8 l")
    if not 30.0 <= head["fuel_lower_heating_value_MJ_per_kg"] <= 50.0:
        _fail(
            where,
            f"header: fuel_lower_heating_value_MJ_per_kg = {head['fuel_lower_heating_value_MJ_per_kg']:g}: "
            "out of range, expected 30 to 50 MJ/kg (gasoline about 42-44)",
        )
    curves = [head[k] for k in ("full_load_speed_rpm", "full_load_torque_Nm", "motoring_torque_Nm")]
    if len({len(c) for c in curves}) != 1 or len(curves[0]) < 2:
        _fail(
            where,
            "header: full_load_speed_rpm, full_load_torque_Nm and motoring_torque_Nm must be lists of the "
            f"same length, at least 2 (got {', '.join(str(len(c)) for c in curves)})",
        )
    for key, values in zip(("full_load_speed_rpm", "full_load_torque_Nm", "motoring_torque_Nm"), curves):
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values):
            _fail(where, f"header: {key}: expected finite numbers")
    speeds, full, motoring = curves
    bad = next((k for k in range(1, len(speeds)) if not speeds[k] > speeds[k - 1]), None)
    if bad is not None:
        _fail(
            where,
            f"header: full_load_speed_rpm not increasing at its item {bad + 1} ({speeds[bad]:g} after "
            f"{speeds[bad - 1]:g} rpm)",
        )
    for k, (s, t, m) in enumerate(zip(speeds, full, motoring)):
        if not t > 0:
            _fail(where, f"header: full_load_torque_Nm = {t:g} at {s:g} rpm: the full-load torque must be positive")
        if not m < 0:
            _fail(
                where,
                f"header: motoring_torque_Nm = {m:g} at {s:g} rpm: the motoring (zero-fuel) torque is "
                "negative (the engine's friction and pumping)",
            )
    return head


def _grid(body: list[tuple[int, str]], where: str):
    """(speeds rpm, torques N m, values [speed][torque], fuel column) of the CSV body."""
    if not body:
        _fail(where, "no grid after the header (columns speed_rpm,torque_Nm,fuel_g_per_s)")
    line_no, header_line = body[0]
    names = [n.strip() for n in header_line.split(",")]
    value = [n for n in names if n in FUEL_COLUMNS]
    if names[:2] != ["speed_rpm", "torque_Nm"] or len(names) != 3 or len(value) != 1:
        _fail(
            where,
            f"line {line_no}: columns {', '.join(names)}: expected speed_rpm,torque_Nm and one of "
            f"{', '.join(FUEL_COLUMNS)}",
        )
    rows = []
    for line_no, text in body[1:]:
        cells = [c.strip() for c in text.split(",")]
        if len(cells) != 3 or any(c == "" for c in cells):
            _fail(where, f"line {line_no}: {text!r}: expected 3 numbers (a hole in the grid?)")
        try:
            numbers = [file_number(c) for c in cells]
        except ValueError:
            _fail(where, f"line {line_no}: {text!r}: not a number")
        if not all(math.isfinite(x) for x in numbers):
            _fail(where, f"line {line_no}: {text!r}: not a finite number")
        rows.append((line_no, *numbers))
    speeds, torques = [], []
    for (_, s0, t0, _), (line_no, s, t, _) in zip(rows, rows[1:]):
        if s < s0 or (s == s0 and not t > t0):
            _fail(
                where,
                f"line {line_no}: ({s:g} rpm, {t:g} N m) after ({s0:g} rpm, {t0:g} N m): the rows must be "
                "sorted by speed, then by torque, both increasing",
            )
    for _, s, t, _ in rows:
        if not speeds or s != speeds[-1]:
            speeds.append(s)
        if len(speeds) == 1:
            torques.append(t)
    grid = {}
    for line_no, s, t, v in rows:
        grid[(s, t)] = (line_no, v)
    for s in speeds:
        for t in torques:
            if (s, t) not in grid:
                _fail(
                    where,
                    f"a hole in the grid: no row at {s:g} rpm, {t:g} N m (every speed needs the torques "
                    f"{', '.join(f'{x:g}' for x in torques)})",
                )
    if len(grid) != len(rows) or len(rows) != len(speeds) * len(torques):
        extra = next((line for line, s, t, _ in rows if t not in torques), rows[-1][0])
        _fail(where, f"line {extra}: a torque the first speed does not have (the grid is rectangular)")
    if len(speeds) < 4 or len(torques) < 4:
        _fail(where, f"the grid has {len(speeds)} speeds and {len(torques)} torques: at least 4 of each")
    values = [[grid[(s, t)] for t in torques] for s in speeds]
    return speeds, torques, values, value[0]


def parse_fuel_map(text: str, where: str, origin: str = "") -> FuelMap:
    """A `FuelMap` from a map file's text (docs/engine.md); every problem refused with the line or
    key and the reason (`ModelInputError`)."""
    text = text.lstrip("\ufeff")
    lines = text.splitlines()
    head_lines, body = [], []
    for k, line in enumerate(lines, start=1):
        if line.startswith("#") and not body:
            head_lines.append(line)
        elif line.strip():
            body.append((k, line))
    head = _header(head_lines, where)
    speeds, torques, values, column = _grid(body, where)
    lhv = head["fuel_lower_heating_value_MJ_per_kg"] * 1e6
    fuel = []
    for s, row in zip(speeds, values):
        w = rpm_to_rad_s(s)
        out = []
        for t, (line_no, v) in zip(torques, row):
            if column == "bsfc_g_per_kWh":
                if not t > 0:
                    _fail(
                        where,
                        f"line {line_no}: a BSFC at {t:g} N m: BSFC is undefined at zero or negative torque "
                        "(give fuel_g_per_s, or leave the row out: the fuel there follows the Willans line "
                        "to the motoring torque)",
                    )
                if not v > 0:
                    _fail(where, f"line {line_no}: BSFC {v:g} g/kWh: must be positive")
                kg_s = v / 3.6e9 * t * w
            else:
                if v < 0:
                    _fail(where, f"line {line_no}: negative fuel {v:g} g/s at {s:g} rpm, {t:g} N m")
                kg_s = v / 1e3
            if t > 0 and kg_s > 0 and t * w / (kg_s * lhv) > MAX_BRAKE_EFFICIENCY:
                bsfc = kg_s * 3.6e9 / (t * w)
                _fail(
                    where,
                    f"line {line_no}: {bsfc:.0f} g/kWh at {s:g} rpm, {t:g} N m is a brake efficiency of "
                    f"{t * w / (kg_s * lhv):.2f}, above what gasoline engines reach ({MAX_BRAKE_EFFICIENCY:g}): "
                    "check the units (g/s, N m, rpm) and the heating value",
                )
            if t > 0 and kg_s <= 0:
                _fail(where, f"line {line_no}: no fuel at {s:g} rpm, {t:g} N m: a positive torque burns fuel")
            out.append(kg_s)
        for j in range(1, len(out)):
            if not out[j] > out[j - 1]:
                _fail(
                    where,
                    f"line {row[j][0]}: the fuel does not rise with torque at {s:g} rpm ({out[j] * 1e3:g} g/s "
                    f"at {torques[j]:g} N m after {out[j - 1] * 1e3:g} g/s at {torques[j - 1]:g} N m)",
                )
        fuel.append(tuple(out))
    curve_speeds = head["full_load_speed_rpm"]
    if not (curve_speeds[0] <= speeds[0] * 1.0001 and curve_speeds[-1] >= speeds[-1] * 0.9999):
        _fail(
            where,
            f"header: the full-load curve ({curve_speeds[0]:g} to {curve_speeds[-1]:g} rpm) must span the "
            f"grid's speeds ({speeds[0]:g} to {speeds[-1]:g} rpm)",
        )
    top = np.interp(speeds, curve_speeds, head["full_load_torque_Nm"])
    short = next((k for k, (s, t) in enumerate(zip(speeds, top)) if torques[-1] < t - 1e-9), None)
    if short is not None:
        _fail(
            where,
            f"the grid's top torque {torques[-1]:g} N m is below the full-load torque {top[short]:.4g} N m at "
            f"{speeds[short]:g} rpm: the grid covers the engine up to full load",
        )
    if not speeds[0] <= head["idle_speed_rpm"] * 1.0001:
        _fail(
            where,
            f"header: idle_speed_rpm = {head['idle_speed_rpm']:g}: the grid starts above it, at "
            f"{speeds[0]:g} rpm (it must cover idle)",
        )
    meta = {k: v for k, v in head.items() if not k.startswith(("full_load_", "motoring_"))}
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    return FuelMap(
        name=head["name"],
        speed_rad_s=tuple(rpm_to_rad_s(s) for s in speeds),
        torque_Nm=tuple(float(t) for t in torques),
        fuel_kg_s=tuple(fuel),
        curve_speed_rad_s=tuple(rpm_to_rad_s(s) for s in curve_speeds),
        full_load_torque_Nm=tuple(float(t) for t in head["full_load_torque_Nm"]),
        motoring_torque_Nm=tuple(float(t) for t in head["motoring_torque_Nm"]),
        displacement_m3=head["displacement_l"] * 1e-3,
        idle_speed_rad_s=rpm_to_rad_s(head["idle_speed_rpm"]),
        fuel_lower_heating_value_J_kg=lhv,
        meta=meta,
        sha256=digest,
        origin=origin,
    )


def read_fuel_map(path) -> FuelMap:
    """The `FuelMap` of a map file; a missing, unreadable or bad file refused naming it."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ModelInputError(
            f"{path}: no such fuel map file (or a shipped map's name: {', '.join(shipped_maps())})"
        ) from None
    except OSError as exc:
        raise ModelInputError(f"{path}: cannot read the fuel map ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ModelInputError(f"{path}: not a text file (a fuel map is a UTF-8 CSV, docs/engine.md)") from None
    return parse_fuel_map(text, str(path), origin=str(path))


@functools.cache
def shipped_maps() -> tuple[str, ...]:
    """The shipped maps' names (``models/engines/*.csv``)."""
    return tuple(sorted(p.stem for p in DATA_DIR.glob("*.csv")))


@functools.cache
def shipped_map(name: str) -> FuelMap:
    """A shipped map by name (read once)."""
    if name not in shipped_maps():
        raise ModelInputError(unknown_name_message(name, list(shipped_maps()), "fuel map"))
    path = DATA_DIR / f"{name}.csv"
    return parse_fuel_map(path.read_text(encoding="utf-8"), str(path), origin=name)


def fuel_map(reference: str, relative_to: Path | None = None) -> FuelMap:
    """A map by reference: a shipped map's name, or a file's path (relative to ``relative_to``,
    e.g. the vehicle file's folder)."""
    if reference in shipped_maps():
        return shipped_map(reference)
    path = Path(reference)
    if not path.is_absolute() and relative_to is not None:
        path = relative_to / path
    if isinstance(reference, str) and not path.exists() and len(Path(reference).parts) == 1 and not path.suffix:
        # a name, not a path: a shipped map's, misspelt ("did you mean ...?")
        raise ModelInputError(
            unknown_name_message(reference, list(shipped_maps()), "fuel map") + f"; nor a map file {path}"
        )
    return read_fuel_map(path)
