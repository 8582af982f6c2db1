"""Longitudinal vehicle: road-load forces and the quasi-static wheel demand of a drive cycle.

Road load after Guzzella & Sciarretta (2013), *Vehicle Propulsion Systems*, 3rd ed.,
Sec. 2.1: F = m_eq a + 1/2 rho c_d A v|v| + c_r m g cos(alpha) + m g sin(alpha).
The forces are pure functions of CasADi symbols or numbers (`models.smooth.
symbolic_or_numeric`); `wheel_demand` evaluates the same expressions through one
`casadi.Function` (`road_load_function`), so reports and optimiser agree.

Quasi-static step (Guzzella & Sciarretta 2013, Sec. 3.1), used everywhere in the
project: over each interval [t_k, t_k+1] the speed is the mean (v_k + v_k+1)/2 and
the acceleration the difference quotient (v_k+1 - v_k)/(t_k+1 - t_k); the grade is
the mean of its end values. With this rule the inertia work over an interval is
exactly the change of kinetic energy m_eq (v_k+1^2 - v_k^2)/2.
"""
from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace

import casadi as ca
import numpy as np

from models.errors import ModelInputError
from models.parameters_base import from_dict, unknown_name_message
from models.smooth import symbolic, symbolic_or_numeric


@dataclass(frozen=True)
class VehicleParameters:
    """A passenger car for the road-load model (SI units).

    The defaults are the project's reference car (issue #3): a compact car sized for a
    120 N m CVT. Typical ranges from Guzzella & Sciarretta (2013, Sec. 2.1): rolling
    coefficient 0.008-0.015 on asphalt, drag area c_d A about 0.6-0.8 m^2 for compact
    cars, rotating parts adding a few per cent to the inertial mass.
    """

    #: test mass (kerb mass plus driver and load), kg (issue #3)
    mass_kg: float = 1150.0
    #: rotating-mass allowance of the wheels and driveline downstream of the
    #: transmission, as a fraction of `mass_kg` (issue #3; G&S 2013, Sec. 2.1.4).
    #: The engine and transmission inertias are modelled separately.
    rotating_mass_fraction: float = 0.03
    #: aerodynamic drag area c_d A, m^2 (issue #3)
    drag_area_m2: float = 0.70
    #: rolling-resistance coefficient c_r (issue #3)
    rolling_coefficient: float = 0.010
    #: air density, kg/m^3 (issue #3; about 20 degC at sea level)
    air_density_kg_m3: float = 1.20
    #: gravitational acceleration, m/s^2
    gravity_m_s2: float = 9.81
    #: dynamic rolling radius of the driven wheels, m (issue #3)
    wheel_radius_m: float = 0.29

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if symbolic(value):  # a design parameter under differentiation (ocp.sensitivity)
                continue
            zero_ok = f.name == "rotating_mass_fraction"
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not (number and math.isfinite(value) and (value >= 0 if zero_ok else value > 0)):
                raise ModelInputError(f"VehicleParameters.{f.name} must be a finite "
                                      f"{'non-negative' if zero_ok else 'positive'} number, got {value!r}")

    @property
    def equivalent_mass_kg(self) -> float:
        """Inertial mass including rotating parts, m (1 + fraction) (G&S 2013, Sec. 2.1.4)."""
        return self.mass_kg * (1.0 + self.rotating_mass_fraction)

    @classmethod
    def from_dict(cls, values: dict, base: "VehicleParameters | None" = None) -> "VehicleParameters":
        """From a dict of field values over the defaults (or `base`); unknown keys raise
        `ModelInputError` naming the nearest field."""
        return from_dict(cls, values, base)


class _NamedVehicles(Mapping):
    """Name -> road load (`VehicleParameters`) of every shipped vehicle: the ``[vehicle]``
    table of its file (`models.vehicle_file`, ``models/vehicles/*.toml``; read on first use)."""

    def __getitem__(self, name: str) -> VehicleParameters:
        from models.vehicle_file import shipped_spec, shipped_vehicles

        if name not in shipped_vehicles():
            raise KeyError(name)
        return shipped_spec(name).vehicle

    def __iter__(self):
        from models.vehicle_file import shipped_vehicles

        return iter(shipped_vehicles())

    def __len__(self) -> int:
        from models.vehicle_file import shipped_vehicles

        return len(shipped_vehicles())


#: Named vehicles' road loads (the whole vehicles, engine and final drive included:
#: `models.vehicle_file.shipped_spec`).
VEHICLES: Mapping[str, VehicleParameters] = _NamedVehicles()
#: the reference car (issue #3), the dataclass defaults; ``models/vehicles/reference.toml``
#: holds the same numbers (a test checks it bit for bit)
REFERENCE_VEHICLE = VehicleParameters()


def vehicle_names() -> list[str]:
    """The shipped vehicles' names, the reference car first."""
    return list(VEHICLES)


def vehicle_name(vehicle: VehicleParameters) -> str:
    """The name of a shipped vehicle with exactly this road load, else "custom"."""
    return next((name for name in VEHICLES if VEHICLES[name] == vehicle), "custom")


def get_vehicle(name: str) -> VehicleParameters:
    """A named vehicle's road load; an unknown name raises `ModelInputError` with the nearest names."""
    if name not in VEHICLES:
        raise ModelInputError(unknown_name_message(name, list(VEHICLES), "vehicle"))
    return VEHICLES[name]


# --- road-load forces (N), positive opposing forward motion ------------------------------
@symbolic_or_numeric
def inertia_force_N(a_m_s2, vehicle: VehicleParameters = REFERENCE_VEHICLE):
    """m_eq a, rotating parts included (G&S 2013, Sec. 2.1.4)."""
    return vehicle.equivalent_mass_kg * a_m_s2


@symbolic_or_numeric
def aerodynamic_force_N(v_m_s, vehicle: VehicleParameters = REFERENCE_VEHICLE):
    """1/2 rho c_d A v|v|, still air (G&S 2013, Sec. 2.1.1)."""
    return 0.5 * vehicle.air_density_kg_m3 * vehicle.drag_area_m2 * v_m_s * ca.fabs(v_m_s)


@symbolic_or_numeric
def rolling_force_N(v_m_s, grade_rad, vehicle: VehicleParameters = REFERENCE_VEHICLE):
    """c_r m g cos(alpha) sign(v) (G&S 2013, Sec. 2.1.2).

    Rule at rest: sign(0) = 0, so a stationary car (v = 0 exactly) feels no rolling
    force and needs no wheel torque; any v > 0 gets the full force. The cycle speed is
    data, never a decision variable, so the jump at v = 0 does not reach the optimiser.
    """
    return (vehicle.rolling_coefficient * vehicle.mass_kg * vehicle.gravity_m_s2
            * ca.cos(grade_rad) * ca.sign(v_m_s))


@symbolic_or_numeric
def grade_force_N(grade_rad, vehicle: VehicleParameters = REFERENCE_VEHICLE):
    """m g sin(alpha), alpha > 0 uphill (G&S 2013, Sec. 2.1.3)."""
    return vehicle.mass_kg * vehicle.gravity_m_s2 * ca.sin(grade_rad)


@symbolic_or_numeric
def road_load_force_N(v_m_s, a_m_s2, grade_rad, vehicle: VehicleParameters = REFERENCE_VEHICLE):
    """Traction force the wheels must deliver: inertia + aerodynamic + rolling + grade
    (G&S 2013, Eq. of Sec. 2.1); negative means braking."""
    return (inertia_force_N(a_m_s2, vehicle) + aerodynamic_force_N(v_m_s, vehicle)
            + rolling_force_N(v_m_s, grade_rad, vehicle) + grade_force_N(grade_rad, vehicle))


@functools.lru_cache(maxsize=16)
def road_load_function(vehicle: VehicleParameters = REFERENCE_VEHICLE) -> ca.Function:
    """`casadi.Function` ``road_load(v_m_s, a_m_s2, grade_rad) -> (force_N,
    wheel_speed_rad_s, wheel_torque_Nm, wheel_power_W)`` for scalar inputs (use
    ``.map(n)`` for n intervals): omega = v/r, T = F r, P = F v."""
    v, a, grade = ca.SX.sym("v_m_s"), ca.SX.sym("a_m_s2"), ca.SX.sym("grade_rad")
    force = road_load_force_N(v, a, grade, vehicle)
    r = vehicle.wheel_radius_m
    return ca.Function("road_load", [v, a, grade], [force, v / r, force * r, force * v],
                       ["v_m_s", "a_m_s2", "grade_rad"],
                       ["force_N", "wheel_speed_rad_s", "wheel_torque_Nm", "wheel_power_W"])


# --- the quasi-static wheel demand of a cycle -------------------------------------------
@dataclass(frozen=True, eq=False)
class WheelDemand:
    """Per-interval wheel demand of a cycle (quasi-static step, see module docstring).

    Positive `wheel_power_W` is traction, negative is braking demand (to be shared
    between engine braking and the friction brakes).
    """

    t_start_s: np.ndarray
    dt_s: np.ndarray
    v_m_s: np.ndarray
    a_m_s2: np.ndarray
    grade_rad: np.ndarray
    force_N: np.ndarray
    wheel_speed_rad_s: np.ndarray
    wheel_torque_Nm: np.ndarray
    wheel_power_W: np.ndarray

    def with_wheel_torque(self, wheel_torque_Nm) -> "WheelDemand":
        """The same intervals asked for other wheel torques (and the powers that go with
        them), e.g. cut to what the car can deliver where it cannot follow the trace."""
        torque = np.asarray(wheel_torque_Nm, dtype=float)
        return replace(self, wheel_torque_Nm=torque, wheel_power_W=torque * self.wheel_speed_rad_s)

    def take(self, rows) -> "WheelDemand":
        """The demand of some of the intervals (indices or a mask), in that order."""
        return replace(self, **{f.name: np.asarray(getattr(self, f.name))[rows] for f in fields(self)})

    @property
    def traction_energy_J(self) -> float:
        """Sum of positive wheel power x dt."""
        return float(np.sum(np.where(self.wheel_power_W > 0, self.wheel_power_W, 0.0) * self.dt_s))

    @property
    def braking_energy_J(self) -> float:
        """Sum of |negative wheel power| x dt (a positive number)."""
        return float(np.sum(np.where(self.wheel_power_W < 0, -self.wheel_power_W, 0.0) * self.dt_s))

    def to_dataframe(self):
        """The intervals as a pandas DataFrame, one column per field."""
        import pandas as pd

        return pd.DataFrame({f.name: getattr(self, f.name) for f in fields(self)})


def quasi_static_intervals(t_s, v_m_s, grade_rad):
    """(t_start_s, dt_s, v_m_s, a_m_s2, grade_rad) per interval: mean speed and grade,
    difference-quotient acceleration (G&S 2013, Sec. 3.1)."""
    t, v, grade = (np.asarray(x, dtype=float) for x in (t_s, v_m_s, grade_rad))
    dt = np.diff(t)
    return t[:-1], dt, 0.5 * (v[1:] + v[:-1]), np.diff(v) / dt, 0.5 * (grade[1:] + grade[:-1])


def wheel_demand(cycle, vehicle: VehicleParameters = REFERENCE_VEHICLE) -> WheelDemand:
    """Wheel force, speed, torque and power of `cycle` (a `drive_cycles.DriveCycle`, or
    anything with ``t_s``, ``v_m_s``, ``grade_rad``) for `vehicle`, per interval."""
    t0, dt, v, a, grade = quasi_static_intervals(cycle.t_s, cycle.v_m_s, cycle.grade_rad)
    outputs = road_load_function(vehicle).map(len(dt))(v[None, :], a[None, :], grade[None, :])
    force, speed, torque, power = (np.asarray(x, dtype=float).ravel() for x in outputs)
    return WheelDemand(t0, dt, v, a, grade, force, speed, torque, power)
