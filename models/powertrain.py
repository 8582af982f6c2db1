"""The backward powertrain chain of one time interval: wheels to fuel, one rule for every layout.

    wheel (speed, road-load torque T_w)  - friction brakes (T_b >= 0)
      -> final drive (`models.driveline`)            omega_out = i_fd omega_w
      -> transmission (layout, mode, ratio r)        omega_in = r omega_out (lock: r = 1)
      -> launch clutch (`models.launch_clutch`)      omega_e >= omega_in, loss T_in (omega_e - omega_in)
      -> engine (`models.engine`)                    T_e = T_in + P_J / omega_e, fuel m_f(omega_e, T_e)

(quasi-static backward model, Guzzella & Sciarretta 2013, Sec. 3.1). Per interval,
with ``P_w = T_w omega_w`` the road demand (negative when braking):

    P_e = P_w + P_brake + P_J + sum(losses)    (cvt, gears, planetary, bearings, pump,
                                                launch_clutch, final_drive)

holds by construction: every loss is a difference of shaft powers.

Rules (the same for every layout):

* **Engine inertia** ``P_J = J (omega_e,k^2 - omega_e,k-1^2) / (2 dt_k)`` = ``J w dw/dt``
  with the mean of the two speeds and their difference quotient: the engine speeds of
  the previous and this interval are the ends of the step (the engine idles before the
  cycle). Its sum over a cycle is exactly the change of the engine's kinetic energy; the
  price is half an interval of lag against the vehicle's midpoint rule.
* **Launch clutch**: engaged, the engine turns at
  ``launch_engine_speed_rad_s(omega_in, floor)`` (C1 max of the input speed and a floor,
  idle by default; `point` also takes the engine speed itself, as the NLP does): below the
  vehicle speed at which the input turns at idle in the launch ratio (the drive mode's
  largest input/output ratio) the clutch slips with the engine at idle; a floor above
  idle slips it harder for more torque (launch). The clutch carries the input torque on
  both sides; no engine braking through a slipping clutch (its loss must stay >= 0). The
  numeric evaluators let the clutch slip only in the launch ratio.
* **Braking** (``T_w < 0``): friction brakes take only what the engine cannot absorb
  with its fuel cut (``T_e >= motoring_torque_Nm``); ``0 <= T_b <= -T_w``. Where the
  clutch would slip (engine below idle) or at standstill: neutral, engine idling
  (above idle only while it spins down: neutral holds no engine braking, the floor is the
  engine speed in neutral).
* **Fuel** ``engine.fuel_rate_kg_s`` (its overrun cut-off included).

Symbolic use (the NLP): :func:`point` takes CasADi symbols (ratio, the mode's CVT
torque unknown, brake torque, engine speeds) and returns expressions and constraints.
Numbers: :func:`point_function` is the ``casadi.Function`` of the same expression;
:class:`CandidateGrid` evaluates many (mode, ratio) candidates over all intervals at once
(`TransmissionModel.backward_torques`: vectorised Newton on the transmission's own CVT
residual, bisection where it fails), and
:func:`evaluate_schedule` gives the exact per-interval numbers of a chosen schedule.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca
import numpy as np
import pandas as pd

from models import driveline, engine as engine_model, launch_clutch, layouts, pump
from models.compiled import compiled, evaluate
from models.driveline import DrivelineParameters
from models.engine import EngineParameters
from models.errors import ModelInputError, TraceMissError  # noqa: F401 (TraceMissError re-exported)
from models.launch_clutch import LaunchClutchParameters
from models.parameters import TransmissionParameters, variant
from models.transmission import TransmissionModel
from models.transmission import model as transmission_model
from models.units import rad_s_to_rpm
from models.vehicle import REFERENCE_VEHICLE, VehicleParameters, WheelDemand, get_vehicle

__all__ = [
    "LOSS_COMPONENTS", "POINT_FIELDS", "POINT_INPUTS", "TraceMissError", "Powertrain", "powertrain",
    "PowertrainPoint", "inertia_power_W", "point", "point_function", "evaluate_points", "cvt_state_ratio",
    "fuel_rate_kg_s", "pump_torque_change_Nm", "CandidateSet", "CandidateGrid", "evaluate_candidates",
    "evaluate_schedule",
]

#: every loss of the chain: the transmission's components, then launch clutch and final drive
LOSS_COMPONENTS = layouts.LOSS_COMPONENTS + ("launch_clutch", "final_drive")
#: modes in which the CVT sets the overall ratio (the ratio rate drives the pump there)
DRIVE_MODES = ("drive", "split")
#: tolerance of the engine torque limits in the numeric feasibility checks, N m
TORQUE_TOLERANCE_Nm = 1e-7
#: residual tolerance of this module's Newton solves (the transmission accepts 1e3 x its 1e-10)
_NEWTON_TOLERANCE_Nm = 1e-9
#: looser tolerance for screening candidates; the chosen ones are re-solved to the tight one
SCREEN_TOLERANCE_Nm = 1e-6


@dataclass(frozen=True)
class Powertrain:
    """Everything one interval of the chain needs: layout, transmission variant (a name,
    `models.parameters.variant`, or its parameters), engine, vehicle, final drive
    (default: the `models.driveline` rule) and launch clutch."""

    layout: str
    model_variant: str | TransmissionParameters = "default"
    engine: EngineParameters = EngineParameters()
    vehicle: VehicleParameters = REFERENCE_VEHICLE
    driveline: DrivelineParameters | None = None
    clutch: LaunchClutchParameters = LaunchClutchParameters()

    def __post_init__(self):
        layouts.layout(self.layout)
        self.transmission_parameters  # an unknown variant name fails here, naming the known ones
        if self.driveline is None:
            object.__setattr__(self, "driveline", driveline.driveline_parameters(
                self.layout, self.engine, self.vehicle, transmission=self.transmission_parameters))

    @property
    def transmission_parameters(self) -> TransmissionParameters:
        if isinstance(self.model_variant, str):
            return variant(self.model_variant)
        return self.model_variant

    @property
    def model_name(self) -> str:
        """The variant's name (a design study's parameters keep their variant's name)."""
        return self.transmission_parameters.name

    @property
    def modes(self) -> tuple[str, ...]:
        return layouts.layout(self.layout).modes

    def transmission(self, mode: str) -> TransmissionModel:
        return transmission_model(self.layout, mode, self.model_variant)

    @property
    def traction_only(self) -> bool:
        """The fox2003 variant has no overrun: no engine braking, the brakes take all."""
        return self.transmission(self.modes[0]).params.power_flow == "traction"

    def ratio_range(self, mode: str) -> tuple[float, float]:
        """Overall ratio range of a mode (lock: 1 to 1; neutral: the parked launch ratio)."""
        lo, hi = layouts.drive_ratio_range(self.layout, self.transmission_parameters)
        if mode == "lock":
            return 1.0, 1.0
        if mode == "neutral":
            return hi, hi
        return lo, hi


def ratio_grid(pt: Powertrain, mode: str, step: float) -> np.ndarray:
    """The mode's ratio range by ``step`` from its lowest ratio, its highest ratio always
    included (the launch ratio), e.g. 1, 1.01, ..., 2.77, 2.7778."""
    lo, hi = pt.ratio_range(mode)
    inner = np.round(lo + step * np.arange(int(np.floor((hi - lo) / step + 1e-9)) + 1), 10)
    return np.r_[inner[inner < hi - 1e-9], hi]


def powertrain(layout: str, model: str = "default", vehicle: str | VehicleParameters = "reference",
               engine: EngineParameters | None = None, driveline_: DrivelineParameters | None = None,
               clutch: LaunchClutchParameters | None = None) -> Powertrain:
    """A `Powertrain` by names (vehicle by name or parameters)."""
    vehicle = get_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    return Powertrain(layout, model, engine or EngineParameters(), vehicle, driveline_,
                      clutch or LaunchClutchParameters())


def as_powertrain(layout: str | Powertrain, model="default", vehicle: str | VehicleParameters = "reference"
                  ) -> Powertrain:
    """`layout` itself if it is a `Powertrain`, else `powertrain(layout, model, vehicle)`."""
    return layout if isinstance(layout, Powertrain) else powertrain(layout, model, vehicle)


def cvt_state_ratio(pt: Powertrain, mode: str, ratio):
    """The overall ratio the CVT is at: the ratio in drive/split, 1 in lock, the parked
    launch ratio in neutral (used for the ratio rate between intervals)."""
    if mode in DRIVE_MODES:
        return ratio
    return pt.ratio_range(mode)[0] + 0.0 * ratio


# --- the expressions ------------------------------------------------------------------

def inertia_power_W(speed_start_rad_s, speed_end_rad_s, dt_s, p: EngineParameters):
    """``J (w_end^2 - w_start^2) / (2 dt)`` = ``J w_mean (w_end - w_start)/dt``: engine inertia
    power over a step (`models.engine.inertia_power_W` with the difference quotient)."""
    return p.inertia_kg_m2 * (speed_end_rad_s * speed_end_rad_s - speed_start_rad_s * speed_start_rad_s) / (2.0 * dt_s)


class PowertrainPoint(NamedTuple):
    """One interval of the chain (expressions or numbers). Powers in W, positive = delivered."""

    mode: str
    wheel_speed_rad_s: object
    wheel_torque_Nm: object
    #: road demand T_w omega_w (negative when braking)
    wheel_power_W: object
    brake_torque_Nm: object
    #: dissipated by the friction brakes, >= 0
    brake_power_W: object
    output_speed_rad_s: object
    output_torque_Nm: object
    input_speed_rad_s: object
    input_torque_Nm: object
    #: overall ratio omega_in / omega_out (neutral: the CVT's parked ratio)
    ratio: object
    cvt_ratio: object
    cvt_torque_in_Nm: object
    cvt_residual_Nm: object
    engine_speed_rad_s: object
    engine_torque_Nm: object
    engine_power_W: object
    engine_inertia_power_W: object
    fuel_rate_kg_s: object
    max_torque_Nm: object
    motoring_torque_Nm: object
    slip_speed_rad_s: object
    #: loss power per component, keys LOSS_COMPONENTS
    losses_W: dict
    #: name -> (expression, lower bound, upper bound); the point is admissible where all hold
    constraints: dict


def point(pt: Powertrain, mode: str, wheel_speed_rad_s, wheel_torque_Nm, ratio, cvt_torque_in_Nm,
          brake_torque_Nm=0.0, engine_speed_prev_rad_s=None, dt_s=1.0, ratio_rate_per_s=0.0,
          engine_speed_rad_s=None) -> PowertrainPoint:
    """The chain of one interval, backwards from the wheel (symbolic or numeric).

    Decision variables (may be CasADi symbols): ``ratio`` (ignored in lock, where it is 1,
    and in neutral), ``cvt_torque_in_Nm`` (the mode's CVT unknown, physical where
    ``cvt_residual_Nm = 0``), ``brake_torque_Nm`` at the wheel (ignored in neutral, where
    the brakes take all of ``-T_w``), ``engine_speed_rad_s`` (default: engaged
    ``launch_engine_speed_rad_s(omega_in, idle)``, neutral idle), and the previous
    interval's engine speed for the inertia (default: none, ``P_J = 0``).
    """
    layouts.check_mode(layouts.layout(pt.layout), mode)
    e, tm = pt.engine, pt.transmission(mode)
    zero = 0.0 * wheel_speed_rad_s
    w_out = driveline.output_speed_rad_s(wheel_speed_rad_s, pt.driveline)
    if mode == "neutral":
        brake = -wheel_torque_Nm + zero
        delivered = zero  # nothing reaches the wheels
        w_e = e.idle_speed_rad_s + zero if engine_speed_rad_s is None else engine_speed_rad_s
        w_in = w_e
        r = pt.ratio_range(mode)[0] + zero
        t_out = zero
    else:
        brake = brake_torque_Nm + zero
        delivered = wheel_torque_Nm + brake
        r = 1.0 + zero if mode == "lock" else ratio
        w_in = r * w_out
        w_e = (launch_clutch.launch_engine_speed_rad_s(w_in, e.idle_speed_rad_s, pt.clutch)
               if engine_speed_rad_s is None else engine_speed_rad_s)
        t_out = driveline.output_torque_Nm(delivered, pt.driveline)
    loss_fd = t_out * w_out - delivered * wheel_speed_rad_s
    rate = ratio_rate_per_s if mode in DRIVE_MODES else 0.0
    bp = tm.point(w_in, t_out, r, cvt_torque_in_Nm, rate)
    # the pump is engine-driven (ahead of the launch clutch): the transmission's input torque
    # holds it at the input speed; while the clutch slips it turns at the engine's speed
    duty = layouts.pump_duty(pt.layout, mode, tm.params)
    pump_in = pump.torque_Nm(w_in, duty, tm.params.pump, rate)
    pump_engine = pump.torque_Nm(w_e, duty, tm.params.pump, rate)
    t_clutch = bp.torque_in_Nm - pump_in  # through the launch clutch
    t_in = t_clutch + pump_engine  # what the engine delivers, inertia apart
    loss_clutch = launch_clutch.loss_W(t_clutch, w_e, w_in)
    w_prev = w_e if engine_speed_prev_rad_s is None else engine_speed_prev_rad_s
    p_inertia = inertia_power_W(w_prev, w_e, dt_s, e)
    t_e = t_in + p_inertia / w_e
    p_e = t_in * w_e + p_inertia
    t_max = engine_model.max_torque_Nm(w_e, e)
    t_mot = engine_model.motoring_torque_Nm(w_e, e)
    losses = dict(bp.losses_W)
    losses["pump"] = pump_engine * w_e
    losses["launch_clutch"] = loss_clutch
    losses["final_drive"] = loss_fd
    inf = math.inf
    constraints = {
        "cvt_residual": (bp.cvt_residual_Nm, 0.0, 0.0),
        "engine_torque_max": (t_e - t_max, -inf, 0.0),
        "engine_torque_min": (t_e - t_mot, 0.0, inf),
        "engine_speed_max": (w_e - e.max_speed_rad_s, -inf, 0.0),
        "engine_speed_min": (w_e - e.idle_speed_rad_s, 0.0, inf),
        "brake_torque_min": (brake, 0.0, inf),
    }
    if mode != "neutral":
        constraints["brake_torque_max"] = (brake + ca.fmin(wheel_torque_Nm, 0.0), -inf, 0.0)
        constraints["clutch_slip"] = (w_e - w_in, 0.0, inf)
        constraints["clutch_loss"] = (loss_clutch, 0.0, inf)
        if pt.traction_only:
            constraints["output_torque_min"] = (t_out, 0.0, inf)
    if not _cvt_idle_or_stopped(tm):
        rated = tm.params.cvt.rated_torque_Nm
        constraints["cvt_torque"] = (cvt_torque_in_Nm, -rated, rated)
    return PowertrainPoint(
        mode, wheel_speed_rad_s, wheel_torque_Nm, wheel_torque_Nm * wheel_speed_rad_s, brake,
        brake * wheel_speed_rad_s, w_out, t_out, w_in, t_in, r, bp.cvt_ratio, cvt_torque_in_Nm,
        bp.cvt_residual_Nm, w_e, t_e, p_e, p_inertia, engine_model.fuel_rate_kg_s(w_e, t_e, e), t_max, t_mot,
        launch_clutch.slip_speed_rad_s(w_e, w_in), losses, constraints)


def _cvt_idle_or_stopped(tm: TransmissionModel) -> bool:
    """True where the CVT carries no load in this mode (lock, neutral)."""
    return tm.mode not in DRIVE_MODES


def _fast(f: ca.Function):
    """``f`` for numbers: its compiled library when cached, else CasADi's VM while the library
    builds in the background (`models.compiled`; the same numbers either way)."""
    return compiled(f, background=True)


#: the numeric columns of a point, in `point_function`'s output order
POINT_FIELDS = ("wheel_power_W", "brake_torque_Nm", "brake_power_W", "output_speed_rad_s", "output_torque_Nm",
                "input_speed_rad_s", "input_torque_Nm", "ratio", "cvt_ratio", "cvt_torque_in_Nm", "cvt_residual_Nm",
                "engine_speed_rad_s", "engine_torque_Nm", "engine_power_W", "engine_inertia_power_W",
                "fuel_rate_kg_s", "max_torque_Nm", "motoring_torque_Nm", "slip_speed_rad_s") + tuple(
                    f"loss_{c}_W" for c in LOSS_COMPONENTS)
#: inputs of `point_function`, in order
POINT_INPUTS = ("wheel_speed_rad_s", "wheel_torque_Nm", "ratio", "cvt_torque_in_Nm", "brake_torque_Nm",
                "engine_speed_prev_rad_s", "dt_s", "ratio_rate_per_s", "engine_speed_rad_s")


@functools.lru_cache(maxsize=64)
def point_function(pt: Powertrain, mode: str) -> ca.Function:
    """`casadi.Function` of :func:`point` for one mode: inputs ``POINT_INPUTS`` (scalars; call
    with 1 x n rows for n intervals), outputs ``POINT_FIELDS``. Numbers for reports come
    from here, so they are the optimiser's expressions."""
    syms = [ca.SX.sym(n) for n in POINT_INPUTS]
    p = point(pt, mode, *syms)
    outs = [getattr(p, f) if not f.startswith("loss_") else p.losses_W[f[5:-2]] for f in POINT_FIELDS]
    return _fast(ca.Function(f"powertrain_{pt.layout}_{mode}", syms,
                             [ca.SX(o) if not isinstance(o, ca.SX) else o for o in outs]))


def evaluate_points(pt: Powertrain, mode: str, **inputs) -> pd.DataFrame:
    """`point_function` on arrays (broadcast), as a DataFrame with ``POINT_FIELDS``.

    Keywords ``POINT_INPUTS``; ``engine_speed_rad_s`` may be None (the launch-clutch rule
    with an idle floor; neutral: idle) and ``engine_speed_prev_rad_s`` None (no inertia);
    the others default as in :func:`point`.
    """
    defaults = {"brake_torque_Nm": 0.0, "dt_s": 1.0, "ratio_rate_per_s": 0.0, "engine_speed_rad_s": None,
                "engine_speed_prev_rad_s": None}
    unknown = set(inputs) - set(POINT_INPUTS)
    if unknown:
        raise ModelInputError(f"evaluate_points: unknown inputs {sorted(unknown)}; known: {', '.join(POINT_INPUTS)}")
    inputs = {**defaults, **inputs}
    if inputs["engine_speed_rad_s"] is None:
        if mode == "neutral":
            inputs["engine_speed_rad_s"] = pt.engine.idle_speed_rad_s
        else:
            r = 1.0 if mode == "lock" else np.asarray(inputs["ratio"], dtype=float)
            w_in = r * pt.driveline.final_drive_ratio * np.asarray(inputs["wheel_speed_rad_s"], dtype=float)
            inputs["engine_speed_rad_s"] = launch_clutch.launch_engine_speed_rad_s(
                w_in, pt.engine.idle_speed_rad_s + 0.0 * w_in, pt.clutch)
    if inputs["engine_speed_prev_rad_s"] is None:
        inputs["engine_speed_prev_rad_s"] = inputs["engine_speed_rad_s"]
    arrays = np.broadcast_arrays(*(np.atleast_1d(np.asarray(inputs[n], dtype=float)).ravel() for n in POINT_INPUTS))
    values = evaluate(point_function(pt, mode), *arrays)
    return pd.DataFrame(dict(zip(POINT_FIELDS, values)))


# --- engine and pump numbers --------------------------------------------------------------

@functools.lru_cache(maxsize=16)
def _engine_functions(p: EngineParameters):
    """(fuel(w, T), limits(w) -> (T_max, T_mot)) as casadi Functions of `models.engine`."""
    w, t = ca.SX.sym("w"), ca.SX.sym("t")
    fuel = _fast(ca.Function("fuel", [w, t], [engine_model.fuel_rate_kg_s(w, t, p)]))
    limits = _fast(ca.Function("limits", [w], [engine_model.max_torque_Nm(w, p),
                                               engine_model.motoring_torque_Nm(w, p)]))
    return fuel, limits


def _call(f: ca.Function, *args):
    """Evaluate a scalar casadi Function elementwise on arrays (broadcast; shape kept)."""
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in args))
    shape = arrays[0].shape
    out = [v.reshape(shape) for v in evaluate(f, *arrays)]
    return out[0] if f.n_out() == 1 else out


def fuel_rate_kg_s(pt: Powertrain, engine_speed_rad_s, engine_torque_Nm):
    """`models.engine.fuel_rate_kg_s` through its casadi Function (any array shape)."""
    return _call(_engine_functions(pt.engine)[0], engine_speed_rad_s, engine_torque_Nm)


def pump_torque_change_Nm(pt: Powertrain, mode: str, input_speed_rad_s, ratio_rate_per_s, engine_speed_rad_s=None):
    """Pump torque on the engine at a ratio rate and engine speed, less the steady pump at
    the input speed that the transmission's input torque holds.

    The pump enters the transmission's input torque additively (`models.layouts.backward`)
    at the input speed; it is engine-driven, so while the launch clutch slips it turns at
    the engine's speed (:func:`point`): engine-side torque ``= T_in(0) + this``
    (``engine_speed_rad_s`` defaults to the input speed: no slip).
    """
    w_in = np.asarray(input_speed_rad_s, dtype=float)
    w_e = w_in if engine_speed_rad_s is None else engine_speed_rad_s
    if mode == "neutral":
        return 0.0 * w_in
    params = pt.transmission(mode).params
    duty = layouts.pump_duty(pt.layout, mode, params)
    rate = ratio_rate_per_s if mode in DRIVE_MODES else 0.0 * w_in
    return _call(_pump_function(pt.layout, mode, pt.model_variant, duty), w_in, w_e, rate)


@functools.lru_cache(maxsize=64)
def _pump_function(layout, mode, model_variant, duty):
    params = transmission_model(layout, mode, model_variant).params
    w_in, w_e, rate = ca.SX.sym("w_in"), ca.SX.sym("w_e"), ca.SX.sym("rate")
    change = pump.torque_Nm(w_e, duty, params.pump, rate) - pump.torque_Nm(w_in, duty, params.pump, 0.0)
    return _fast(ca.Function("pump_change", [w_in, w_e, rate], [change]))


# --- candidates over all intervals -----------------------------------------------------

class CandidateSet:
    """Candidates (columns) for intervals (rows): the parts that do not depend on history.

    Per column: ``mode``. Per cell (interval, candidate): ``ratio`` (overall),
    ``floor`` (launch engine-speed floor; neutral: the engine speed itself), the CVT's
    ``state`` ratio, engine and transmission input speeds, the input torque at the
    demanded output torque and (braking intervals) at zero output torque, both at a
    steady ratio; the engine's torque limits; whether the cell is admissible at all.
    :meth:`engine_side` adds the history (engine speed and CVT state of the previous
    interval) and gives the engine torque, fuel and feasibility. One mode:
    `CandidateGrid`; several: :meth:`concatenate`.
    """

    _CELL = ("ratio", "floor", "state", "wheel_speed_rad_s", "wheel_torque_Nm", "braking", "input_speed_rad_s",
             "engine_speed_rad_s", "output_torque_demand_Nm", "admissible", "max_torque_Nm", "motoring_torque_Nm",
             "input_torque_Nm", "cvt_torque_in_Nm", "input_torque_zero_Nm", "cvt_torque_zero_Nm")

    pt: Powertrain
    mode: np.ndarray
    rows: np.ndarray

    @property
    def shape(self):
        return self.input_torque_Nm.shape

    @classmethod
    def concatenate(cls, parts) -> "CandidateSet":
        """The union of candidate sets of the same powertrain and rows, column by column."""
        parts = list(parts)
        out = cls.__new__(cls)
        out.pt, out.rows = parts[0].pt, parts[0].rows
        out.tolerance_Nm = max(p.tolerance_Nm for p in parts)
        out.mode = np.concatenate([p.mode for p in parts])
        for name in cls._CELL:
            setattr(out, name, np.concatenate([np.broadcast_to(getattr(p, name), p.shape) for p in parts], axis=1))
        return out

    def engine_side(self, engine_speed_prev_rad_s, cvt_state_prev, dt_s, rows=slice(None), margin_Nm=0.0,
                    columns=slice(None), fuel=True):
        """Torques, fuel and feasibility for a history, at cells ``[rows, columns]``
        (the history arrays broadcast against them).

        Returns a dict of arrays: ``engine_torque_Nm``, ``input_torque_Nm`` (at the clutch),
        ``fuel_rate_kg_s``, ``engine_inertia_power_W``, ``ratio_rate_per_s``, ``category``
        (0 infeasible, 1 no brakes, 2 engine at its motoring torque and the brakes take the
        rest), ``feasible`` (with ``margin_Nm`` of safety on every torque limit), and
        ``torque_short_Nm`` > 0 where only the engine's maximum torque fails. ``fuel=False``:
        leave the fuel rate out (NaN), for callers that evaluate the cells exactly anyway.
        """
        pt, e = self.pt, self.pt.engine
        at = (rows, columns)
        mode = self.mode[columns]
        drive = np.isin(mode, DRIVE_MODES)
        w_e = self.engine_speed_rad_s[at]
        w_prev = np.asarray(engine_speed_prev_rad_s, dtype=float)
        dt = np.asarray(dt_s, dtype=float)
        rate = np.where(drive, (self.state[at] - np.asarray(cvt_state_prev, dtype=float)) / dt, 0.0) + 0.0 * w_e
        # the rate's pump work and the pump at the engine's speed (zero when steady and engaged)
        w_in = np.broadcast_to(self.input_speed_rad_s[at], w_e.shape)
        d_pump = np.zeros_like(w_e)
        for m in sorted(set(mode) - {"neutral"}):
            cells = np.broadcast_to(mode == m, w_e.shape) & ((rate != 0.0) | (w_e != w_in))
            if cells.any():
                d_pump[cells] = pump_torque_change_Nm(pt, m, w_in[cells], rate[cells], w_e[cells])
        p_j = inertia_power_W(w_prev, w_e, dt, e)
        t_j = p_j / w_e
        t_lim = self.motoring_torque_Nm[at] - t_j
        t_dem = self.input_torque_Nm[at] + d_pump
        t_zero = self.input_torque_zero_Nm[at] + d_pump
        braking = self.braking[at] & (mode != "neutral") & (self.output_torque_demand_Nm[at] < 0)
        cat_a = t_dem >= t_lim + margin_Nm
        cat_b = ~cat_a & braking & (t_zero >= t_lim + margin_Nm)
        t_clutch = np.where(cat_a, t_dem, np.where(cat_b, t_lim, t_dem))
        t_e = t_clutch + t_j
        admissible = self.admissible[at]
        torque_ok = t_e <= self.max_torque_Nm[at] + TORQUE_TOLERANCE_Nm - margin_Nm
        # CVT torque; braking-limited cells: interpolated between zero and the full demand
        span = t_dem - t_zero
        frac = np.clip((t_lim - t_zero) / np.where(span != 0, span, 1.0), 0.0, 1.0)
        c0, c1 = self.cvt_torque_zero_Nm[at], self.cvt_torque_in_Nm[at]
        t_cvt = np.abs(np.where(cat_b, c0 + frac * (c1 - c0), c1))
        rated = pt.transmission(layouts.layout(pt.layout).drive_mode).params.cvt.rated_torque_Nm
        cvt_ok = ~drive | (t_cvt <= rated + TORQUE_TOLERANCE_Nm - margin_Nm)
        feasible = admissible & (cat_a | cat_b) & torque_ok & cvt_ok
        fuel_rate = np.full(np.shape(t_e), np.nan)
        if fuel:
            fuel_rate[feasible] = fuel_rate_kg_s(pt, w_e[feasible], t_e[feasible])
        category = np.where(feasible, np.where(cat_a, 1, 2), 0)
        short = np.where(admissible & (cat_a | cat_b) & ~torque_ok, t_e - self.max_torque_Nm[at], 0.0)
        return {"engine_torque_Nm": t_e, "input_torque_Nm": t_clutch, "fuel_rate_kg_s": fuel_rate,
                "engine_inertia_power_W": p_j, "ratio_rate_per_s": rate, "category": category,
                "feasible": feasible, "torque_short_Nm": short}


class CandidateGrid(CandidateSet):
    """The candidates of one mode for intervals ``rows`` (default all).

    Columns: ``ratios`` (overall; default the mode's range on a 0.01 grid; lock 1) x
    ``engine_speed_floors_rad_s`` (default idle); with ``per_row`` one column whose ratio
    and floor are given per row (arrays of the rows' length), or, instead of floors, the
    engine speeds themselves (``engine_speeds_rad_s``, >= the input speed). Admissible
    cells: engine speed within idle..max; engaged modes only when the vehicle moves; the
    launch clutch never slips while braking; neutral only where ``T_w <= 0``, its floor
    being the engine speed (idle, or spinning down). With ``launch_rules`` (the
    baselines' candidates) the clutch slips only in the launch ratio (the drive mode's
    largest) and a floor above idle only while it slips in traction. ``tolerance_Nm``: of
    the CVT residual (a looser one screens faster).
    """

    def __init__(self, pt: Powertrain, demand: WheelDemand, mode: str, ratios=None, engine_speed_floors_rad_s=None,
                 rows=None, tolerance_Nm=_NEWTON_TOLERANCE_Nm, per_row=False, engine_speeds_rad_s=None,
                 launch_rules=True):
        layouts.check_mode(layouts.layout(pt.layout), mode)
        self.pt, self.tolerance_Nm = pt, tolerance_Nm
        e = pt.engine
        rows = np.arange(len(demand.dt_s)) if rows is None else np.asarray(rows, dtype=int)
        self.rows = rows
        n = rows.size
        w_w = demand.wheel_speed_rad_s[rows]
        t_w = demand.wheel_torque_Nm[rows]
        lo, hi = pt.ratio_range(mode)
        if mode in ("lock", "neutral"):
            ratios = np.full(n, lo) if per_row else np.array([lo])
        elif ratios is None:
            ratios = np.round(np.arange(lo, hi + 1e-9, 0.01), 10)
        ratios = np.asarray(ratios, dtype=float).ravel()
        if np.any((ratios < lo - 1e-12) | (ratios > hi + 1e-12)):
            raise ModelInputError(f"{pt.layout}/{mode}: ratios must lie in {lo:g} to {hi:g}")
        floors = np.array([e.idle_speed_rad_s]) if engine_speed_floors_rad_s is None else np.asarray(
            engine_speed_floors_rad_s, dtype=float).ravel()
        if engine_speeds_rad_s is not None:
            if not per_row:
                raise ModelInputError("CandidateGrid: engine speeds are given per row (per_row=True)")
            floors = np.asarray(engine_speeds_rad_s, dtype=float).ravel()
        if per_row:
            r_cell = np.broadcast_to(ratios, (n,))[:, None]
            f_cell = np.broadcast_to(floors, (n,))[:, None]
        else:
            r_col, f_col = (a.ravel() for a in np.meshgrid(ratios, floors, indexing="xy"))
            r_cell, f_cell = np.broadcast_to(r_col[None, :], (n, r_col.size)), np.broadcast_to(f_col[None, :],
                                                                                             (n, r_col.size))
        shape = r_cell.shape
        self.mode = np.full(shape[1], mode, dtype=object)
        self.ratio, self.floor = np.array(r_cell, dtype=float), np.array(f_cell, dtype=float)
        self.state = np.asarray(cvt_state_ratio(pt, mode, self.ratio), dtype=float) + np.zeros(shape)
        w_out = driveline.output_speed_rad_s(w_w, pt.driveline)
        self.wheel_speed_rad_s = np.broadcast_to(w_w[:, None], shape)
        self.wheel_torque_Nm = np.broadcast_to(t_w[:, None], shape)
        self.braking = self.wheel_torque_Nm < 0
        if mode == "neutral":
            self.input_speed_rad_s = self.floor.copy()
            self.engine_speed_rad_s = self.floor.copy()
            t_out_dem = np.zeros(shape)
            admissible = np.broadcast_to((t_w <= 0)[:, None], shape).copy()
        else:
            self.input_speed_rad_s = w_out[:, None] * self.ratio
            self.engine_speed_rad_s = self.floor.copy() if engine_speeds_rad_s is not None else np.asarray(
                launch_clutch.launch_engine_speed_rad_s(self.input_speed_rad_s, self.floor, pt.clutch), dtype=float)
            t_out_dem = np.broadcast_to(driveline.output_torque_Nm(t_w, pt.driveline)[:, None], shape).copy()
            if pt.traction_only:
                t_out_dem = np.maximum(t_out_dem, 0.0)
            slipping = self.engine_speed_rad_s > self.input_speed_rad_s
            launch_ratio = (mode in DRIVE_MODES) & (np.abs(self.ratio - hi) <= 1e-9)
            launch_floor = self.floor > e.idle_speed_rad_s * (1 + 1e-12)
            admissible = ((w_w > 0)[:, None] & ~(self.braking & slipping)
                          & (self.engine_speed_rad_s >= self.input_speed_rad_s * (1 - 1e-12)))
            if launch_rules:
                admissible &= (~slipping | launch_ratio) & (~launch_floor | (slipping & (self.wheel_torque_Nm > 0)))
        admissible &= (self.engine_speed_rad_s <= e.max_speed_rad_s * (1 + 1e-12))
        admissible &= self.engine_speed_rad_s >= e.idle_speed_rad_s * (1 - 1e-12)
        self.admissible = admissible
        self.output_torque_demand_Nm = t_out_dem
        self.max_torque_Nm, self.motoring_torque_Nm = _call(_engine_functions(e)[1], self.engine_speed_rad_s)

        tm = pt.transmission(mode)
        for name in ("input_torque_Nm", "cvt_torque_in_Nm", "input_torque_zero_Nm", "cvt_torque_zero_Nm"):
            setattr(self, name, np.full(shape, np.nan))
        if mode == "neutral":  # the input speed is the only variable: solve each distinct one once
            speeds, inverse = np.unique(self.input_speed_rad_s, return_inverse=True)
            k = speeds.size
            t_in, t_cvt = tm.backward_torques(speeds, np.zeros(k), np.full(k, lo), np.zeros(k), tolerance_Nm)
            inverse = inverse.reshape(shape)
            self.input_torque_Nm, self.cvt_torque_in_Nm = t_in[inverse], t_cvt[inverse]
            self.input_torque_zero_Nm, self.cvt_torque_zero_Nm = t_in[inverse], t_cvt[inverse]
            return
        self._solve(tm, admissible, t_out_dem, "input_torque_Nm", "cvt_torque_in_Nm", tolerance_Nm)
        self.input_torque_zero_Nm[:], self.cvt_torque_zero_Nm[:] = self.input_torque_Nm, self.cvt_torque_in_Nm
        braking = admissible & self.braking & (t_out_dem < 0)
        if braking.any():
            self._solve(tm, braking, np.zeros(shape), "input_torque_zero_Nm", "cvt_torque_zero_Nm", tolerance_Nm)

    #: with many columns, solve every this many first; the others start from interpolation
    _COARSE = 8

    def _solve(self, tm, cells, t_out, torque_name, cvt_name, tolerance_Nm):
        """Backward solves at ``cells``; CVT torques guessed along each row from a coarse pass."""
        t_in_all, t_cvt_all = getattr(self, torque_name), getattr(self, cvt_name)
        m = cells.shape[1]
        coarse = np.zeros(m, dtype=bool)
        if tm.carries_cvt_torque and m > 2 * self._COARSE:
            coarse[::self._COARSE] = True
            coarse[-1] = True
        passes = [cells & coarse[None, :], cells & ~coarse[None, :]] if coarse.any() else [cells]
        for number, which in enumerate(passes):
            i, j = np.nonzero(which)
            guess = None
            if number == 1:  # interpolate the coarse CVT torques along the row (ratio)
                c_idx = np.flatnonzero(coarse)
                left = c_idx[np.clip(np.searchsorted(c_idx, j, side="right") - 1, 0, c_idx.size - 1)]
                right = c_idx[np.clip(np.searchsorted(c_idx, j, side="left"), 0, c_idx.size - 1)]
                tl, tr = t_cvt_all[i, left], t_cvt_all[i, right]
                rl, rr_, rj = self.ratio[i, left], self.ratio[i, right], self.ratio[i, j]
                u = np.where(rr_ != rl, (rj - rl) / np.where(rr_ != rl, rr_ - rl, 1.0), 0.0)
                guess = np.where(np.isfinite(tl) & np.isfinite(tr), tl + u * (tr - tl), np.where(np.isfinite(tl), tl, tr))
            t_in, t_cvt = tm.backward_torques(self.input_speed_rad_s[i, j], t_out[i, j], self.ratio[i, j],
                                              np.zeros(i.size), tolerance_Nm, guess)
            t_in_all[i, j], t_cvt_all[i, j] = t_in, t_cvt


def evaluate_candidates(pt: Powertrain, demand: WheelDemand, mode: str, ratios=None, engine_speed_floors_rad_s=None,
                        engine_speed_prev_rad_s=None, cvt_state_prev=None) -> dict:
    """Every (interval, candidate) of a mode, exactly: feasible flag, speeds, torques, fuel,
    every loss and the brake power, as 2-D arrays (intervals x candidates; NaN where
    infeasible), keys ``POINT_FIELDS`` plus ``feasible``, ``category`` and
    ``engine_speed_floor_rad_s``.

    History (default: steady, i.e. the candidate's own engine speed and CVT state in the
    previous interval: no inertia, no ratio rate): ``engine_speed_prev_rad_s`` and
    ``cvt_state_prev`` (see `cvt_state_ratio`) per interval, shape (n,) or (n, m).
    """
    grid = CandidateGrid(pt, demand, mode, ratios, engine_speed_floors_rad_s)
    n, m = grid.shape
    w_prev = grid.engine_speed_rad_s if engine_speed_prev_rad_s is None else np.broadcast_to(
        np.asarray(engine_speed_prev_rad_s, dtype=float).reshape(n, -1), (n, m))
    s_prev = grid.state if cvt_state_prev is None else np.broadcast_to(
        np.asarray(cvt_state_prev, dtype=float).reshape(n, -1), (n, m))
    dt = np.broadcast_to(demand.dt_s[:, None], (n, m))
    side = grid.engine_side(w_prev, s_prev, dt, fuel=False)  # the fuel comes exactly from `_exact`
    i, j = np.nonzero(side["feasible"])
    values = _exact(grid, i, j, side["category"][i, j], side["input_torque_Nm"][i, j],
                    side["ratio_rate_per_s"][i, j], w_prev[i, j], dt[i, j])
    out = {f: np.full((n, m), np.nan) for f in POINT_FIELDS}
    for f in POINT_FIELDS:
        out[f][i, j] = values[f]
    out["feasible"] = side["feasible"]
    out["category"] = side["category"]
    out["engine_speed_floor_rad_s"] = grid.floor
    return out


def _exact(grid: CandidateSet, i, j, category, input_torque_Nm, rate, w_prev, dt) -> dict:
    """Exact chain numbers at cells (i, j) of a one-mode grid (1-D arrays aligned with i, j),
    from `point_function`: category 1 at the demanded output torque; 2 with the clutch
    torque ``input_torque_Nm`` (the engine at its motoring limit) and the brakes taking the
    rest of the braking demand."""
    pt, mode = grid.pt, _single_mode(grid)
    tm = pt.transmission(mode)
    t_w = grid.wheel_torque_Nm[i, j]
    t_out = grid.output_torque_demand_Nm[i, j].copy()
    t_cvt = grid.cvt_torque_in_Nm[i, j].copy()
    w_in = grid.input_speed_rad_s[i, j]
    r = grid.ratio[i, j]
    b = category == 2
    a = ~b
    screened = grid.tolerance_Nm > _NEWTON_TOLERANCE_Nm or np.any(rate[a] != 0.0)
    if a.any() and screened:  # re-solve at the tight tolerance (the grid may have screened with a looser one)
        t_cvt[a] = tm.backward_torques(w_in[a], t_out[a], r[a], rate[a], _NEWTON_TOLERANCE_Nm, t_cvt[a])[1]
    if b.any():
        t0 = grid.input_torque_zero_Nm[i, j][b]
        t1 = grid.input_torque_Nm[i, j][b]
        target = input_torque_Nm[b]
        d_pump = pump_torque_change_Nm(pt, mode, w_in[b], rate[b])
        frac = np.clip((target - d_pump - t0) / np.where(t1 != t0, t1 - t0, 1.0), 0.0, 1.0)
        c0 = grid.cvt_torque_zero_Nm[i, j][b]
        t_out[b], t_cvt[b] = tm.forward_torques(w_in[b], target, r[b], rate[b], frac * t_out[b],
                                                c0 + frac * (t_cvt[b] - c0))
    if mode == "neutral":
        brake = np.zeros(i.size)
    else:  # what the transmission does not deliver of a braking demand is braked
        brake = np.where(grid.braking[i, j], np.maximum(driveline.wheel_torque_Nm(t_out, pt.driveline) - t_w, 0.0),
                         0.0)
    frame = evaluate_points(pt, mode, wheel_speed_rad_s=grid.wheel_speed_rad_s[i, j], wheel_torque_Nm=t_w,
                            ratio=r, cvt_torque_in_Nm=t_cvt, brake_torque_Nm=brake, engine_speed_prev_rad_s=w_prev,
                            dt_s=dt, ratio_rate_per_s=rate, engine_speed_rad_s=grid.engine_speed_rad_s[i, j])
    return {f: frame[f].to_numpy() for f in POINT_FIELDS}


# --- a schedule, exactly ----------------------------------------------------------------

def evaluate_schedule(pt: Powertrain, demand: WheelDemand, modes, ratios, engine_speed_floors_rad_s=None,
                      engine_speed_initial_rad_s=None, cvt_state_initial=None, allow_trace_miss=False,
                      where: str = "", engine_speeds_rad_s=None) -> pd.DataFrame:
    """Exact per-interval numbers of a schedule (one mode, ratio and engine-speed floor per
    interval), SI units, one row per interval: ``t_s, dt_s, v_m_s, mode,
    engine_speed_floor_rad_s``, ``POINT_FIELDS``, ``wheel_torque_Nm`` (delivered),
    ``wheel_power_demand_W``, ``power_short_W``, ``trace_miss``.

    Braking is shared by the rule of the module docstring. Where the engine's maximum
    torque is exceeded the interval is a trace miss: `TraceMissError` unless
    ``allow_trace_miss``; then the engine delivers its maximum torque and the wheels get
    less than the demand (``wheel_power_W`` is the delivered power, ``wheel_power_demand_W``
    the demand, ``power_short_W`` the difference). Before the first interval the engine
    idles in neutral unless ``engine_speed_initial_rad_s``/``cvt_state_initial`` say
    otherwise. ``engine_speeds_rad_s`` (e.g. an optimiser's) replaces the floors: the
    engine speed of every interval, >= the transmission input speed. A schedule that is
    not admissible elsewhere raises `ModelInputError`.
    """
    e = pt.engine
    n = len(demand.dt_s)
    modes = np.asarray(modes, dtype=object).ravel()
    if modes.size != n:
        raise ModelInputError(f"{where}schedule: {modes.size} modes for {n} intervals")
    ratios = np.asarray(ratios, dtype=float) + np.zeros(n)
    floors = (np.full(n, e.idle_speed_rad_s) if engine_speed_floors_rad_s is None
              else np.asarray(engine_speed_floors_rad_s, dtype=float) + np.zeros(n))
    engine_speeds = None if engine_speeds_rad_s is None else np.asarray(engine_speeds_rad_s, dtype=float) + np.zeros(n)
    if engine_speeds is not None:
        floors = engine_speeds
    grids = {}
    w_e, state = np.empty(n), np.empty(n)
    for m in dict.fromkeys(modes):
        k = np.flatnonzero(modes == m)
        grid = CandidateGrid(pt, demand, m, ratios[k], floors[k], rows=k, per_row=True, launch_rules=False,
                             engine_speeds_rad_s=None if engine_speeds_rad_s is None else engine_speeds[k])
        grids[m] = (k, grid)
        w_e[k], state[k] = grid.engine_speed_rad_s[:, 0], grid.state[:, 0]
    # engine speeds and CVT states depend on geometry only: the history is known up front
    w_prev = np.concatenate([[e.idle_speed_rad_s if engine_speed_initial_rad_s is None
                              else engine_speed_initial_rad_s], w_e[:-1]])
    s_prev = np.concatenate([[pt.ratio_range("neutral")[0] if cvt_state_initial is None else cvt_state_initial],
                             state[:-1]])

    columns = {f: np.full(n, np.nan) for f in POINT_FIELDS}
    delivered = demand.wheel_torque_Nm.astype(float).copy()
    status = np.zeros(n, dtype=int)  # 1 ok, 2 trace miss, 0 not admissible
    for m, (k, grid) in grids.items():
        side = {name: v[:, 0] for name, v in
                grid.engine_side(w_prev[k][:, None], s_prev[k][:, None], demand.dt_s[k][:, None]).items()}
        ok = side["feasible"]
        short = ~ok & ((side["torque_short_Nm"] > 0) | ((m == "neutral") & (demand.wheel_torque_Nm[k] > 0)))
        rows = np.flatnonzero(ok)
        values = _exact(grid, rows, np.zeros(rows.size, dtype=int), side["category"][ok], side["input_torque_Nm"][ok],
                        side["ratio_rate_per_s"][ok], w_prev[k][ok], demand.dt_s[k][ok])
        for f in POINT_FIELDS:
            columns[f][k[ok]] = values[f]
        status[k[ok]] = 1
        status[k[short]] = 2
        if short.any() and allow_trace_miss:
            kk = k[short]
            values = _deliver_max(grid, np.flatnonzero(short), w_prev[kk], s_prev[kk], demand.dt_s[kk])
            for f in POINT_FIELDS:
                columns[f][kk] = values[f]
            delivered[kk] = values["wheel_torque_Nm"]
    miss = status == 2
    if miss.any() and not allow_trace_miss:
        raise TraceMissError(_miss_table(demand, grids, w_prev, s_prev, miss), where)
    if (status == 0).any():
        k = int(np.flatnonzero(status == 0)[0])
        raise ModelInputError(f"{where}schedule not admissible at t = {demand.t_start_s[k]:g} s "
                              f"(mode {modes[k]}, ratio {ratios[k]:g}, engine {rad_s_to_rpm(w_e[k]):.0f} rpm) "
                              f"and at {int((status == 0).sum()) - 1} more interval(s)")
    frame = pd.DataFrame({"t_s": demand.t_start_s, "dt_s": demand.dt_s, "v_m_s": demand.v_m_s,
                          "mode": modes.astype(str), "engine_speed_floor_rad_s": floors})
    for f in POINT_FIELDS:
        frame[f] = columns[f]
    frame["wheel_torque_Nm"] = delivered
    frame["wheel_power_demand_W"] = demand.wheel_power_W
    frame["wheel_power_W"] = delivered * demand.wheel_speed_rad_s
    frame["power_short_W"] = frame["wheel_power_demand_W"] - frame["wheel_power_W"]
    frame["trace_miss"] = miss
    return frame


def _deliver_max(grid: CandidateGrid, rows, w_prev, s_prev, dt):
    """Trace-miss rows of a per-row grid: the engine at its maximum torque, the wheels get
    what arrives (neutral: nothing)."""
    pt, mode, e = grid.pt, _single_mode(grid), grid.pt.engine
    cols = np.zeros(rows.size, dtype=int)
    w_w = grid.wheel_speed_rad_s[rows, cols]
    w_e = grid.engine_speed_rad_s[rows, cols]
    r = grid.ratio[rows, cols]
    if mode == "neutral":
        frame = evaluate_points(pt, mode, wheel_speed_rad_s=w_w, wheel_torque_Nm=0.0 * w_w, ratio=r,
                                cvt_torque_in_Nm=grid.cvt_torque_in_Nm[rows, cols], brake_torque_Nm=0.0,
                                engine_speed_prev_rad_s=w_prev, dt_s=dt, ratio_rate_per_s=0.0, engine_speed_rad_s=w_e)
        out = {f: frame[f].to_numpy() for f in POINT_FIELDS}
        out["wheel_torque_Nm"] = 0.0 * w_w
        return out
    w_in = grid.input_speed_rad_s[rows, cols]
    rate = (grid.state[rows, cols] - s_prev) / dt if mode in DRIVE_MODES else 0.0 * w_e
    t_j = inertia_power_W(w_prev, w_e, dt, e) / w_e
    target = grid.max_torque_Nm[rows, cols] - t_j
    d_pump = pump_torque_change_Nm(pt, mode, w_in, rate, w_e)
    t_dem = grid.input_torque_Nm[rows, cols] + d_pump
    scale = np.clip(target / np.where(t_dem > 0, t_dem, 1.0), 0.0, 1.0)
    tm = pt.transmission(mode)
    # the transmission's input torque holds the pump at the input speed, the engine turns it at its own
    slip_pump = d_pump - pump_torque_change_Nm(pt, mode, w_in, rate)
    t_out, t_cvt = tm.forward_torques(w_in, target - slip_pump, r, rate,
                                      scale * grid.output_torque_demand_Nm[rows, cols],
                                      scale * grid.cvt_torque_in_Nm[rows, cols])
    t_wheel = driveline.wheel_torque_Nm(t_out, pt.driveline)
    frame = evaluate_points(pt, mode, wheel_speed_rad_s=w_w, wheel_torque_Nm=t_wheel, ratio=r, cvt_torque_in_Nm=t_cvt,
                            brake_torque_Nm=0.0, engine_speed_prev_rad_s=w_prev, dt_s=dt, ratio_rate_per_s=rate,
                            engine_speed_rad_s=w_e)
    out = {f: frame[f].to_numpy() for f in POINT_FIELDS}
    out["wheel_torque_Nm"] = t_wheel
    return out


def _miss_table(demand, grids, w_prev, s_prev, miss) -> pd.DataFrame:
    """(t_s, demand_W, available_W) of the missed intervals, available at the scheduled choice."""
    available = np.zeros(len(demand.dt_s))
    for m, (k, grid) in grids.items():
        sel = miss[k]
        if sel.any():
            kk = k[sel]
            values = _deliver_max(grid, np.flatnonzero(sel), w_prev[kk], s_prev[kk], demand.dt_s[kk])
            available[kk] = values["wheel_torque_Nm"] * demand.wheel_speed_rad_s[kk]
    k = np.flatnonzero(miss)
    return pd.DataFrame({"t_s": demand.t_start_s[k], "demand_W": demand.wheel_power_W[k], "available_W": available[k]})


def _single_mode(grid: CandidateSet) -> str:
    modes = set(grid.mode)
    if len(modes) != 1:
        raise ValueError(f"expected the candidates of one mode, got {sorted(modes)}")
    return str(modes.pop())
