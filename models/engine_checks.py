"""The checks of `models.engine.EngineParameters`: every field a finite number, the positive
ones positive, the speeds in order, a full-load curve that stays above zero up to the maximum
speed, and a fuel map's displacement and speeds consistent with the parameters. Each failure
is a `models.errors.ModelInputError` naming the field and the reason."""

from __future__ import annotations

import dataclasses
import math

from models.errors import ModelInputError
from models.fuel_map_file import FuelMap
from models.units import rad_s_to_rpm

#: fields that must be > 0
POSITIVE = (
    "displacement_m3",
    "stroke_m",
    "fuel_lower_heating_value_J_kg",
    "willans_e00",
    "full_load_peak_torque_Nm",
    "full_load_peak_speed_rad_s",
    "full_load_idle_torque_Nm",
    "torque_cap_Nm",
    "idle_speed_rad_s",
    "max_speed_rad_s",
    "inertia_kg_m2",
    "fuel_cutoff_smoothing_Pa",
    "torque_cap_smoothing_Nm",
    "fuel_map_scale",
    "full_load_scale",
)
#: fields that must be >= 0
NON_NEGATIVE = ("willans_e1_per_Pa", "friction_pme00_Pa", "friction_pme02_Pa_s2_m2", "fuel_cutoff_recovery_speed_rad_s")


def check_engine_parameters(p) -> None:
    """Raise `ModelInputError` where the parameters ``p`` (an `EngineParameters`) cannot
    describe an engine (module docstring)."""
    if p.fuel_map is not None and not isinstance(p.fuel_map, FuelMap):
        raise ModelInputError(
            f"EngineParameters.fuel_map: expected a models.fuel_map.FuelMap or None, got {type(p.fuel_map).__name__}"
        )
    for f in dataclasses.fields(p):
        if f.name == "fuel_map":
            continue
        value = getattr(p, f.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ModelInputError(f"EngineParameters.{f.name}: expected a finite number, got {value!r}")
    for name in POSITIVE:
        if not getattr(p, name) > 0.0:
            raise ModelInputError(f"EngineParameters.{name}: must be > 0, got {getattr(p, name)!r}")
    for name in NON_NEGATIVE:
        if getattr(p, name) < 0.0:
            raise ModelInputError(f"EngineParameters.{name}: must be >= 0, got {getattr(p, name)!r}")
    if not p.idle_speed_rad_s < p.max_speed_rad_s:
        raise ModelInputError(
            "EngineParameters: idle_speed_rad_s "
            f"({p.idle_speed_rad_s!r}) must be below max_speed_rad_s "
            f"({p.max_speed_rad_s!r})"
        )
    if not p.fuel_cutoff_recovery_speed_rad_s < p.max_speed_rad_s:
        raise ModelInputError(
            "EngineParameters: fuel_cutoff_recovery_speed_rad_s "
            f"({p.fuel_cutoff_recovery_speed_rad_s!r}) must be below max_speed_rad_s "
            f"({p.max_speed_rad_s!r})"
        )
    if p.fuel_map is not None:
        _check_map(p)
        return
    if not p.full_load_idle_torque_Nm <= p.full_load_peak_torque_Nm:
        raise ModelInputError(
            "EngineParameters: full_load_idle_torque_Nm "
            f"({p.full_load_idle_torque_Nm!r}) must not exceed "
            f"full_load_peak_torque_Nm ({p.full_load_peak_torque_Nm!r})"
        )
    if not p.idle_speed_rad_s < p.full_load_peak_speed_rad_s:
        raise ModelInputError(
            "EngineParameters: full_load_peak_speed_rad_s "
            f"({p.full_load_peak_speed_rad_s!r}) must be above idle_speed_rad_s "
            f"({p.idle_speed_rad_s!r})"
        )
    u_idle = 1.0 - p.idle_speed_rad_s / p.full_load_peak_speed_rad_s
    k = (1.0 - p.full_load_idle_torque_Nm / p.full_load_peak_torque_Nm) / (u_idle * u_idle)
    u_max = 1.0 - p.max_speed_rad_s / p.full_load_peak_speed_rad_s
    if k > 0 and 1.0 - k * u_max * u_max <= 0.0:  # the parabola falls to zero before the maximum speed
        zero_rpm = rad_s_to_rpm(p.full_load_peak_speed_rad_s * (1.0 + 1.0 / math.sqrt(k)))
        raise ModelInputError(
            f"EngineParameters: the full-load torque falls to zero at {zero_rpm:.0f} rpm, below max_speed_rad_s "
            f"({rad_s_to_rpm(p.max_speed_rad_s):.0f} rpm): lower the maximum speed, or raise "
            "full_load_idle_torque_Nm or the peak speed (the curve is the parabola through idle and peak)"
        )


def _check_map(p) -> None:
    m = p.fuel_map
    if abs(p.displacement_m3 - m.displacement_m3 * p.fuel_map_scale) > 1e-9 * p.displacement_m3:
        raise ModelInputError(
            f"EngineParameters: displacement_m3 ({p.displacement_m3!r}) is not the fuel map's "
            f"{m.displacement_m3!r} m^3 times fuel_map_scale ({p.fuel_map_scale!r})"
        )
    lo, hi = m.speed_rad_s[0], m.speed_rad_s[-1]
    if p.idle_speed_rad_s < lo * (1 - 1e-9) or p.max_speed_rad_s > hi * (1 + 1e-9):
        raise ModelInputError(
            f"EngineParameters: the speeds idle {rad_s_to_rpm(p.idle_speed_rad_s):.0f} to maximum "
            f"{rad_s_to_rpm(p.max_speed_rad_s):.0f} rpm must lie within the speeds of the fuel map "
            f"{m.name!r}, {rad_s_to_rpm(lo):.0f} to {rad_s_to_rpm(hi):.0f} rpm"
        )
