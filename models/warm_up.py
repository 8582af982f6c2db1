"""A cold start: the engine's temperature over a trace, and the friction excess it causes.

While an engine is cold its oil is viscous and its friction high: the same brake torque
costs more fuel, most in the first minutes of a cold-start test (the FTP-75's bag 1). The
model, per interval of a trace, from a start temperature:

* **Friction** (JRC CO2MPAS, ``co2mpas/core/model/physical/engine/fc.py``: the Willans
  offset ``C = l + l2 c_m^2``, the engine's friction and pumping mep, is multiplied by
  ``n_T^-t`` with ``n_T = (T + 273) / (T_trg + 273)``, at most 1): the engine's friction
  torque is ``f = n_T^-t`` times its warm friction, ``t = t0 = 4.5`` in the first 60 s after
  the cold start (the after-treatment warm-up) and ``t1 = 3.5`` after (CO2MPAS's initial
  guesses ``CO2_PARAMS`` for gasoline engines, ``defaults.py``, and
  ``default_after_treatment_warm_up_duration``). The chain adds ``(f - 1) |T_mot(omega_e)|``
  to the engine torque (`models.engine_loads.warm_up_torque_Nm`): for the Willans engine this
  is CO2MPAS's scaling exactly.
* **Temperature**, one lumped mass (the structure of NREL FASTSim 2's engine thermal model,
  ``fastsim-core/src/thermal.rs``, with its calibration on Argonne dynamometer data of a 2012
  Ford Fusion 2.5 l, ``python/fastsim/resources/vehdb/thermal/2012_Ford_Fusion_thrml.yaml``):
  ``C dT/dt = beta (P_fuel - P_brake) - UA (T - T_amb)``; ``C`` = 193.6 kJ/K scaled with the
  displacement (77.4 kJ/K per litre: the scaling is this model's assumption), ``beta`` = 0.85
  of the waste heat to the engine (the Fusion's ``fc_coeff_from_comb`` 3.707e-4 /K times an
  adiabatic flame temperature of about 2330 degC), ``UA`` = 11.9 W/K standing (the Fusion's
  7.23 W/(m^2 K) on 1.65 m^2), rising with speed as a sphere's forced convection (Incropera
  and DeWitt, 5th ed., Eq. 7.44, the Fusion's 0.276 m), and the radiator's 6.33 times that as
  the thermostat opens from 85 to 90 degC (where the temperature is held).
* **Heat input independent of the schedule**, so that every solver and controller sees the
  same friction excess: an a-priori fuel power per interval from the trace alone, the warm
  idle fuel (where the engine is not cut off on a deceleration above 20 km/h) plus the wheel's
  traction power at a marginal efficiency set so that the trace's engine efficiency is 0.27
  (the 26.5 % of EPA ALPHA's UDDS energy audit, ``ALPHA_Documentation/modeling_process.rst``),
  plus the cold engine's own extra friction fuel. Measured against the fuel of a schedule the
  estimate is about 2 % low on a cold UDDS, which moves bag 1's cold-start excess by about one
  point (/work/scratch research prototype, bench/README.md).
* **A hot soak** not driven (the FTP-75's 10 minutes before bag 3, ``hot_soak_not_driven_s``
  of the cycle's metadata) cools the engine standing, engine off.

The numbers are documented defaults, independent of any certification result; what they
predict for the FTP's bag 1 against bag 3 is reported in docs/validation.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from models.candidate import engine_load_torque_Nm
from models.engine import motoring_torque_Nm
from models.errors import ModelInputError
from models.engine_numbers import engine_limits_Nm, fuel_rate_kg_s
from models.vehicle import wheel_demand

__all__ = [
    "WarmUpParameters",
    "WARM_UP",
    "check_start_temperature",
    "friction_factor",
    "engine_temperature_C",
    "friction_excess",
    "soaks_of",
    "cycle_demand",
]


@dataclass(frozen=True)
class WarmUpParameters:
    """The warm-up model's parameters (module docstring for every source)."""

    #: CO2MPAS t0 = t1 + dt: the friction exponent in the first `first_phase_s` after a cold start
    exponent_first: float = 4.5
    #: CO2MPAS t1: the friction exponent after
    exponent: float = 3.5
    #: CO2MPAS's after-treatment warm-up duration, s
    first_phase_s: float = 60.0
    #: the temperature at which the engine counts as warm (friction factor 1), degC: the
    #: thermostat's opening (FASTSim 2's ``tstat_te_sto_deg_c``)
    warm_temperature_C: float = 85.0
    #: the thermostat's opening span, K (fully open, and the temperature held, 5 K above)
    thermostat_span_K: float = 5.0
    #: the engine's heat capacity per m^3 of displacement, J/(K m^3): the Fusion's 193.6 kJ/K / 2.5 l
    heat_capacity_J_K_per_m3: float = 193.61342955505566e3 / 2.5e-3
    #: the share of the waste heat (fuel power less brake power) that heats the engine
    heat_share: float = 0.85
    #: the engine's outer area, m^2 (FASTSim 2's pi * fc_l**0.5 with the Fusion's fc_l), and the
    #: length of its forced convection, m (the Fusion's fc_l)
    area_m2: float = math.pi * 0.27622368937132213**0.5
    length_m: float = 0.27622368937132213
    #: heat transfer standing, W/(m^2 K) (the Fusion's ``fc_htc_to_amb_stop``)
    standing_htc_W_m2_K: float = 7.23133327163385
    #: the radiator's effectiveness, a factor on the convection as the thermostat opens
    radiator_factor: float = 6.330558106102167
    #: the engine efficiency over the trace that the a-priori fuel power is scaled to (EPA ALPHA)
    trace_efficiency: float = 0.27
    #: the driveline efficiency from engine to wheel of the a-priori brake power
    driveline_efficiency: float = 0.85
    #: the a-priori engine speed while driving, rpm (the cold engine's extra friction heat)
    driving_speed_rpm: float = 1200.0
    #: above this speed a deceleration cuts the fuel (a-priori), km/h
    fuel_cut_speed_kmh: float = 20.0

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ModelInputError(f"WarmUpParameters.{f.name}: expected a positive finite number, got {value!r}")


WARM_UP = WarmUpParameters()

#: the start temperatures a cold start may have, degC (below, the friction law is far outside
#: its data; above, the engine is warm anyway)
START_TEMPERATURE_RANGE_C = (-30.0, 120.0)

#: air near 40 degC (the film temperature of the engine's convection): density, viscosity,
#: conductivity, Prandtl number (Incropera and DeWitt, Table A.4)
_AIR = dict(rho=1.13, mu=1.91e-5, k=0.0271, pr=0.71)
#: Hilpert's correlation for a cylinder/sphere in cross flow, Nu = c Re^m Pr^(1/3), by Re range
_HILPERT = (
    (4.0, 0.989, 0.330),
    (40.0, 0.911, 0.385),
    (4e3, 0.683, 0.466),
    (4e4, 0.193, 0.618),
    (math.inf, 0.027, 0.805),
)


def friction_factor(temperature_C, time_since_start_s, p: WarmUpParameters = WARM_UP):
    """The engine's friction over its warm friction, ``((T + 273)/(T_warm + 273))^-t`` (at least 1)."""
    n_t = np.minimum(1.0, (np.asarray(temperature_C, dtype=float) + 273.0) / (p.warm_temperature_C + 273.0))
    exponent = np.where(np.asarray(time_since_start_s) < p.first_phase_s, p.exponent_first, p.exponent)
    return n_t ** (-exponent)


def _conductance_W_K(temperature_C: float, v_m_s: float, engine_on: bool, p: WarmUpParameters) -> float:
    if v_m_s < 1.0:
        h = p.standing_htc_W_m2_K
    else:
        re = _AIR["rho"] * v_m_s * p.length_m / _AIR["mu"]
        c, m = next((c, m) for limit, c, m in _HILPERT if re < limit)
        h = c * re**m * _AIR["pr"] ** (1.0 / 3.0) * _AIR["k"] / p.length_m
    if engine_on:
        opening = min(max((temperature_C - p.warm_temperature_C) / p.thermostat_span_K, 0.0), 1.0)
        h *= 1.0 + opening * (p.radiator_factor - 1.0)
    return h * p.area_m2


def soaks_of(metadata: dict) -> list[tuple[float, float]]:
    """The soaks a cycle's metadata says are not driven: (time they end at, duration s), e.g.
    the FTP-75's 10 minutes before bag 3."""
    soak = metadata.get("hot_soak_not_driven_s")
    phases = metadata.get("phases") or []
    if not soak or len(phases) < 3:
        return []
    return [(float(phases[2][1]), float(soak))]


def check_start_temperature(start_temperature_C, where: str = "start_temperature_C") -> float | None:
    """A start temperature as a float, degC (None: a warm start); `ModelInputError` outside
    `START_TEMPERATURE_RANGE_C` or not a number. What every command checks before it drives."""
    if start_temperature_C is None:
        return None
    lo, hi = START_TEMPERATURE_RANGE_C
    if (
        isinstance(start_temperature_C, bool)
        or not isinstance(start_temperature_C, (int, float))
        or not lo <= start_temperature_C <= hi
    ):
        raise ModelInputError(f"{where}: expected a number from {lo:g} to {hi:g} degC, got {start_temperature_C!r}")
    return float(start_temperature_C)


def engine_temperature_C(
    demand,
    pt,
    start_temperature_C: float,
    ambient_temperature_C: float | None = None,
    soaks=(),
    p: WarmUpParameters = WARM_UP,
) -> tuple[np.ndarray, np.ndarray]:
    """(temperature at the start of each interval, degC; friction factor per interval) of a
    cold start at ``start_temperature_C`` in air at ``ambient_temperature_C`` (default: the start
    temperature, a soaked engine), over `demand` (a `models.vehicle.WheelDemand`) for the
    powertrain ``pt`` (its engine and accessories); ``soaks``: (time, duration) of engine-off
    pauses that end at that time (`soaks_of`). Module docstring for the model."""
    if check_start_temperature(start_temperature_C) is None:
        raise ModelInputError("start_temperature_C: a cold start needs its temperature, degC")
    ambient = start_temperature_C if ambient_temperature_C is None else float(ambient_temperature_C)
    e = pt.engine
    lhv = e.fuel_lower_heating_value_J_kg
    dt, v, p_w = demand.dt_s, demand.v_m_s, demand.wheel_power_W
    n = dt.size
    w_idle, w_drive = e.idle_speed_rad_s, p.driving_speed_rpm * math.pi / 30.0
    carried = float(engine_load_torque_Nm(pt, w_idle, 0.0)) * w_idle  # accessories at idle, W
    idle_fuel_W = float(fuel_rate_kg_s(pt, w_idle, carried / w_idle)) * lhv
    friction_W = {w: -float(motoring_torque_Nm(w, e)) * w for w in (w_idle, w_drive)}
    # the engine's own marginal efficiency at the driving speed (the cold friction's fuel)
    t_mid = 0.3 * float(engine_limits_Nm(pt, w_drive)[0])
    marginal = 1.0 / (
        (float(fuel_rate_kg_s(pt, w_drive, t_mid + 1.0)) - float(fuel_rate_kg_s(pt, w_drive, t_mid))) * lhv / w_drive
    )
    traction = p_w > 0.0
    cut = ~traction & (v * 3.6 > p.fuel_cut_speed_kmh)
    brake_W = np.where(traction, p_w / p.driveline_efficiency, 0.0) + carried
    fuel_target = float(np.sum(brake_W * dt)) / p.trace_efficiency
    wheel_J = float(np.sum(np.where(traction, p_w, 0.0) * dt))
    idle_J = idle_fuel_W * float(np.sum(np.where(cut, 0.0, dt)))
    per_wheel_W = wheel_J / max(fuel_target - idle_J, 0.05 * fuel_target)  # the marginal efficiency
    warm_fuel_W = np.where(cut, 0.0, idle_fuel_W + np.where(traction, p_w, 0.0) / per_wheel_W)
    heat_capacity = p.heat_capacity_J_K_per_m3 * e.displacement_m3
    soak_at = dict(soaks)
    temperature, factor = np.empty(n), np.empty(n)
    t_now, since_start = float(start_temperature_C), 0.0
    for k in range(n):
        start = float(demand.t_start_s[k])
        if start in soak_at:  # engine off, standing: it cools
            for _ in range(int(round(soak_at[start]))):
                t_now -= _conductance_W_K(t_now, 0.0, False, p) * (t_now - ambient) / heat_capacity
        temperature[k] = t_now
        f = float(friction_factor(t_now, since_start, p))
        factor[k] = f
        speed = w_drive if traction[k] else w_idle
        if cut[k]:  # motored: the friction heats it
            heat = f * friction_W[w_drive]
        else:
            fuel = warm_fuel_W[k] + (f - 1.0) * friction_W[speed] / marginal
            heat = p.heat_share * max(fuel - brake_W[k], 0.0)
        t_now += (heat - _conductance_W_K(t_now, float(v[k]), True, p) * (t_now - ambient)) * dt[k] / heat_capacity
        t_now = min(t_now, p.warm_temperature_C + p.thermostat_span_K)
        since_start += dt[k]
    return temperature, factor


def friction_excess(demand, pt, start_temperature_C: float | None, soaks=(), p: WarmUpParameters = WARM_UP):
    """Per interval, the cold engine's friction over its warm friction less 1 (0 warm; zeros
    without a start temperature: a warm engine)."""
    if start_temperature_C is None:
        return np.zeros(demand.dt_s.size)
    return engine_temperature_C(demand, pt, start_temperature_C, soaks=soaks, p=p)[1] - 1.0


def cycle_demand(cycle, pt, start_temperature_C: float | None = None, p: WarmUpParameters = WARM_UP):
    """The wheel demand of a cycle for the powertrain ``pt`` (`models.vehicle.wheel_demand`), its
    engine started cold at ``start_temperature_C`` (None: warm; the soaks of the cycle's
    metadata, `soaks_of`): what every solver and controller drives."""
    demand = wheel_demand(cycle, pt.vehicle)
    if start_temperature_C is None:
        return demand
    soaks = soaks_of(getattr(cycle, "metadata", None) or {})
    return demand.with_friction_excess(friction_excess(demand, pt, start_temperature_C, soaks, p))
