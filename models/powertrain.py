"""The backward powertrain chain of one time interval: wheels to fuel, one rule for every layout.

    wheel (speed, road-load torque T_w)  - friction brakes (T_b >= 0)
      -> final drive (`models.driveline`)            omega_out = i_fd omega_w
      -> transmission (layout, mode, ratio r)        omega_in = r omega_out (lock: r = 1)
      -> launch clutch (`models.launch_clutch`)      omega_e >= omega_in, loss T_in (omega_e - omega_in)
      -> engine (`models.engine`)                    T_e = T_in + P_J / omega_e, fuel m_f(omega_e, T_e)

(quasi-static backward model, Guzzella & Sciarretta 2013, Sec. 3.1). Per interval,
with ``P_w = T_w omega_w`` the power the wheels get (negative when braking):

    P_e = P_w + P_brake + P_J + sum(losses)    (cvt, gears, planetary, bearings, pump,
                                                launch_clutch, final_drive, accessory,
                                                engine_warm_up)

holds by construction: every loss is a difference of shaft powers (the accessories and a
cold engine's extra friction are torques the engine delivers besides, `models.engine_loads`).

* **Engine inertia** ``P_J = (E_k - E_k-1) / dt_k`` with ``E = J w**2 / 2`` =
  ``J w dw/dt`` with the mean of the two speeds and their difference quotient: the engine
  speeds of the previous and this interval are the ends of the step (the engine idles
  before the cycle). Its sum over a cycle is exactly the change of the engine's kinetic
  energy; the price is half an interval of lag against the vehicle's midpoint rule.
* **Launch clutch**: engaged, the engine turns at ``launch_engine_speed_rad_s(omega_in,
  floor)`` (C1 max of the input speed and a floor, idle by default; `point` also takes
  the engine speed itself, as the NLP does). The clutch carries the input torque on both
  sides and slips only while it drives the wheels.
* **Pump**: engine-driven, ahead of the launch clutch; the transmission's input torque
  holds it at the input speed, while the clutch slips it turns at the engine's speed.
* **Fuel** ``engine.fuel_rate_kg_s`` (its overrun cut-off included).

What the interval must satisfy is `models.constraints.interval_constraints`, built here
from the chain's quantities (``PowertrainPoint.constraints``); how a schedule is turned
into exact numbers (brake share, trace miss) is `models.evaluation`.

Symbolic use (the NLP): :func:`point` takes CasADi symbols. Numbers: :func:`point_function`
is the ``casadi.Function`` of the same expression (its outputs ``POINT_FIELDS`` and the
margins ``MARGIN_FIELDS`` of every constraint), :func:`evaluate_points` evaluates it on
arrays. What the chain is made of, `Powertrain`, and its assembly by name are
`models.powertrain_parts` (re-exported here).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import casadi as ca
import numpy as np
import pandas as pd

from models import constraints as rules
from models import driveline, engine as engine_model, engine_loads, launch_clutch, layouts, pump
from models.compiled import compiled, evaluate
from models.engine import EngineParameters
from models.engine_numbers import engine_limits_Nm, fuel_rate_kg_s  # re-exported: the engine's numbers
from models.errors import InputTypeError, ModelInputError, TraceMissError  # noqa: F401 (re-exported)
from models.powertrain_parts import Powertrain, as_powertrain, powertrain, ratio_grid  # noqa: F401 (re-exported)

__all__ = [
    "LOSS_COMPONENTS",
    "POINT_FIELDS",
    "POINT_INPUTS",
    "MARGIN_FIELDS",
    "CONSTRAINT_NAMES",
    "TraceMissError",
    "Powertrain",
    "powertrain",
    "as_powertrain",
    "PowertrainPoint",
    "inertia_power_W",
    "point",
    "point_function",
    "evaluate_points",
    "fuel_rate_kg_s",
    "engine_limits_Nm",
    "ratio_grid",
    "DRIVE_MODES",
    "input_speed_rad_s",
]

#: every loss of the chain: the transmission's components, then launch clutch and final drive, and
#: what the engine carries besides: the accessories and a cold engine's extra friction
#: (`models.engine_loads`)
LOSS_COMPONENTS = layouts.LOSS_COMPONENTS + ("launch_clutch", "final_drive", "accessory", "engine_warm_up")
#: modes in which the CVT sets the overall ratio (the ratio rate drives the pump there)
DRIVE_MODES = ("drive", "split")


# --- the expressions ------------------------------------------------------------------


def input_speed_rad_s(pt: Powertrain, wheel_speed_rad_s, ratio):
    """The transmission input speed ``r * (i_fd * omega_w)`` of an engaged mode (lock: r = 1),
    in the very arithmetic of :func:`point` (numbers from anywhere compare exactly)."""
    return ratio * driveline.output_speed_rad_s(wheel_speed_rad_s, pt.driveline)


def inertia_power_W(speed_start_rad_s, speed_end_rad_s, dt_s, p: EngineParameters):
    """``(E_end - E_start) / dt`` with ``E = J w**2 / 2`` (`models.engine.kinetic_energy_J`):
    ``J w_mean (w_end - w_start)/dt``, the engine inertia power over a step."""
    return (
        engine_model.kinetic_energy_J(speed_end_rad_s, p) - engine_model.kinetic_energy_J(speed_start_rad_s, p)
    ) / dt_s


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
    #: through the launch clutch (the transmission's input torque without the pump's)
    clutch_torque_Nm: object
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
    #: name -> `models.constraints.Bound`; the point is admissible where all hold
    constraints: dict


def point(
    pt: Powertrain,
    mode: str,
    wheel_speed_rad_s,
    wheel_torque_Nm,
    ratio,
    cvt_torque_in_Nm,
    brake_torque_Nm=0.0,
    engine_speed_prev_rad_s=None,
    dt_s=1.0,
    ratio_rate_per_s=0.0,
    engine_speed_rad_s=None,
    ratio_rate_max_per_s=None,
    engine_friction_excess=0.0,
) -> PowertrainPoint:
    """The chain of one interval, backwards from the wheel (symbolic or numeric).

    Decision variables (may be CasADi symbols): ``ratio`` (the CVT state: the overall ratio
    in drive/split; lock must be at 1, neutral ignores it), ``cvt_torque_in_Nm`` (the
    mode's CVT unknown, physical where ``cvt_residual_Nm = 0``), ``brake_torque_Nm`` at the
    wheel (ignored in neutral, where the brakes take all of ``-T_w``),
    ``engine_speed_rad_s`` (default: engaged ``launch_engine_speed_rad_s(omega_in, idle)``,
    neutral idle), and the previous interval's engine speed for the inertia (default:
    none, ``P_J = 0``). ``wheel_torque_Nm`` is what reaches the wheels.
    ``ratio_rate_max_per_s`` (default: the pump model's) bounds the ratio rate.
    ``engine_friction_excess``: a cold engine's extra friction, a fraction of its warm
    friction (`models.engine_loads`; 0 warm).
    """
    layouts.check_mode(layouts.layout(pt.layout), mode)
    e, tm = pt.engine, pt.transmission(mode)
    w_out = driveline.output_speed_rad_s(wheel_speed_rad_s, pt.driveline)
    brake, delivered, r, w_in, w_e, t_out = _wheel_end(
        pt, mode, wheel_speed_rad_s, wheel_torque_Nm, ratio, brake_torque_Nm, engine_speed_rad_s
    )
    loss_fd = t_out * w_out - delivered * wheel_speed_rad_s
    rate = ratio_rate_per_s if mode in DRIVE_MODES else 0.0
    bp = tm.point(w_in, t_out, r, cvt_torque_in_Nm, rate)
    duty = layouts.pump_duty(pt.layout, mode, tm.params)
    pump_in = pump.torque_Nm(w_in, duty, tm.params.pump, rate)
    pump_engine = pump.torque_Nm(w_e, duty, tm.params.pump, rate)
    t_clutch = bp.torque_in_Nm - pump_in  # through the launch clutch
    t_in = t_clutch + pump_engine  # the transmission's input torque, the engine-driven pump's included
    t_accessory = engine_loads.accessory_torque_Nm(w_e, pt.vehicle.accessory_power_W)
    t_warm_up = engine_loads.warm_up_torque_Nm(w_e, engine_friction_excess, e)
    loss_clutch = launch_clutch.loss_W(t_clutch, w_e, w_in)
    w_prev = w_e if engine_speed_prev_rad_s is None else engine_speed_prev_rad_s
    p_inertia = inertia_power_W(w_prev, w_e, dt_s, e)
    t_loaded = t_in + t_accessory + t_warm_up  # what the engine delivers, inertia apart
    t_e = t_loaded + p_inertia / w_e
    p_e = t_loaded * w_e + p_inertia
    t_max = engine_model.max_torque_Nm(w_e, e)
    t_mot = engine_model.motoring_torque_Nm(w_e, e)
    losses = dict(bp.losses_W)
    losses["pump"] = pump_engine * w_e
    losses["launch_clutch"] = loss_clutch
    losses["final_drive"] = loss_fd
    losses["accessory"] = t_accessory * w_e
    losses["engine_warm_up"] = t_warm_up * w_e
    chain = PowertrainPoint(
        mode,
        wheel_speed_rad_s,
        wheel_torque_Nm,
        wheel_torque_Nm * wheel_speed_rad_s,
        brake,
        brake * wheel_speed_rad_s,
        w_out,
        t_out,
        w_in,
        t_in,
        t_clutch,
        r,
        bp.cvt_ratio,
        cvt_torque_in_Nm,
        bp.cvt_residual_Nm,
        w_e,
        t_e,
        p_e,
        p_inertia,
        engine_model.fuel_rate_kg_s(w_e, t_e, e),
        t_max,
        t_mot,
        launch_clutch.slip_speed_rad_s(w_e, w_in),
        losses,
        constraints={},
    )
    return chain._replace(constraints=_constraint_set(pt, mode, chain, ratio, ratio_rate_per_s, ratio_rate_max_per_s))


def _wheel_end(
    pt: Powertrain, mode: str, wheel_speed_rad_s, wheel_torque_Nm, ratio, brake_torque_Nm, engine_speed_rad_s
):
    """The chain from the wheel to the transmission's input in a mode (`point`'s arguments):
    brake torque, torque delivered to the wheels, overall ratio, input and engine speed, output
    torque. Neutral: nothing delivered, the brakes take all of ``-T_w``, the engine at idle
    unless given; engaged: the launch clutch's engine speed unless given."""
    e = pt.engine
    zero = 0.0 * wheel_speed_rad_s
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
        w_in = input_speed_rad_s(pt, wheel_speed_rad_s, r)
        w_e = (
            launch_clutch.launch_engine_speed_rad_s(w_in, e.idle_speed_rad_s, pt.clutch)
            if engine_speed_rad_s is None
            else engine_speed_rad_s
        )
        t_out = driveline.output_torque_Nm(delivered, pt.driveline)
    return brake, delivered, r, w_in, w_e, t_out


def _constraint_set(pt: Powertrain, mode: str, chain: PowertrainPoint, ratio, ratio_rate_per_s, ratio_rate_max_per_s):
    """`models.constraints.interval_constraints` on the quantities of the interval's ``chain``
    (its point; ``ratio`` the CVT state as `point` got it, ``ratio_rate_max_per_s`` None for
    the pump model's limit)."""
    e, c = pt.engine, chain
    return rules.interval_constraints(
        engaged=mode != "neutral",
        lock=mode == "lock",
        loaded_cvt=mode in DRIVE_MODES,
        traction_only=pt.traction_only,
        engine_speed_rad_s=c.engine_speed_rad_s,
        input_speed_rad_s=c.input_speed_rad_s,
        engine_torque_Nm=c.engine_torque_Nm,
        max_torque_Nm=c.max_torque_Nm,
        motoring_torque_Nm=c.motoring_torque_Nm,
        idle_speed_rad_s=e.idle_speed_rad_s,
        max_speed_rad_s=e.max_speed_rad_s,
        wheel_torque_Nm=c.wheel_torque_Nm,
        brake_torque_Nm=c.brake_torque_Nm,
        output_torque_Nm=c.output_torque_Nm,
        clutch_loss_W=c.losses_W["launch_clutch"],
        cvt_residual_Nm=c.cvt_residual_Nm,
        cvt_torque_in_Nm=c.cvt_torque_in_Nm,
        rated_cvt_torque_Nm=pt.transmission(mode).params.cvt.rated_torque_Nm,
        ratio=ratio,
        ratio_rate_per_s=ratio_rate_per_s,
        ratio_rate_max_per_s=pt.max_ratio_rate_per_s if ratio_rate_max_per_s is None else ratio_rate_max_per_s,
        parked_ratio=pt.ratio_range("neutral")[0],
    )


def _compiled_in_background(f: ca.Function):
    """``f`` for numbers: its compiled library when cached, else CasADi's VM while the library
    builds in the background (`models.compiled`; the same numbers either way)."""
    return compiled(f, background=True)


#: the numeric columns of a point, in `point_function`'s output order
POINT_FIELDS = (
    "wheel_power_W",
    "brake_torque_Nm",
    "brake_power_W",
    "output_speed_rad_s",
    "output_torque_Nm",
    "input_speed_rad_s",
    "input_torque_Nm",
    "ratio",
    "cvt_ratio",
    "cvt_torque_in_Nm",
    "cvt_residual_Nm",
    "engine_speed_rad_s",
    "engine_torque_Nm",
    "engine_power_W",
    "engine_inertia_power_W",
    "fuel_rate_kg_s",
    "max_torque_Nm",
    "motoring_torque_Nm",
    "slip_speed_rad_s",
) + tuple(f"loss_{c}_W" for c in LOSS_COMPONENTS)
#: every constraint of `models.constraints.interval_constraints` (a mode may lack some)
CONSTRAINT_NAMES = (
    "cvt_residual",
    "engine_torque_max",
    "engine_torque_min",
    "engine_speed_max",
    "engine_speed_min",
    "brake_torque_min",
    "brake_torque_max",
    "clutch_slip",
    "clutch_slip_driving",
    "clutch_loss",
    "ratio_rate",
    "output_torque_min",
    "lock_ratio",
    "neutral_ratio",
    "cvt_torque",
)
#: the constraints' margins after POINT_FIELDS: min(value - lower, upper - value), negative
#: where violated, +inf for a constraint the mode does not have
MARGIN_FIELDS = tuple(f"margin_{c}" for c in CONSTRAINT_NAMES)
#: inputs of `point_function`, in order
POINT_INPUTS = (
    "wheel_speed_rad_s",
    "wheel_torque_Nm",
    "ratio",
    "cvt_torque_in_Nm",
    "brake_torque_Nm",
    "engine_speed_prev_rad_s",
    "dt_s",
    "ratio_rate_per_s",
    "engine_speed_rad_s",
    "ratio_rate_max_per_s",
    "engine_friction_excess",
)


def _margin(bound: rules.Bound):
    value, lower, upper = bound
    return ca.fmin(value - lower, upper - value)


@functools.lru_cache(maxsize=64)
def point_function(pt: Powertrain, mode: str) -> ca.Function:
    """`casadi.Function` of :func:`point` for one mode: inputs ``POINT_INPUTS`` (scalars),
    outputs ``POINT_FIELDS`` then ``MARGIN_FIELDS``. Numbers for reports and the checks of
    the exact evaluation come from here, so they are the optimiser's expressions."""
    syms = [ca.SX.sym(n) for n in POINT_INPUTS]
    p = point(pt, mode, *syms)
    unknown = set(p.constraints) - set(CONSTRAINT_NAMES)
    if unknown:
        raise ModelInputError(f"point_function: constraints {sorted(unknown)} missing from CONSTRAINT_NAMES")
    outs = [getattr(p, f) if not f.startswith("loss_") else p.losses_W[f[5:-2]] for f in POINT_FIELDS]
    outs += [_margin(p.constraints[c]) if c in p.constraints else ca.inf for c in CONSTRAINT_NAMES]
    return _compiled_in_background(
        ca.Function(f"powertrain_{pt.layout}_{mode}", syms, [ca.SX(o) if not isinstance(o, ca.SX) else o for o in outs])
    )


def evaluate_points(pt: Powertrain, mode: str, **inputs) -> pd.DataFrame:
    """`point_function` on arrays (broadcast), as a DataFrame with ``POINT_FIELDS`` and
    ``MARGIN_FIELDS``.

    Keywords ``POINT_INPUTS``; ``engine_speed_rad_s`` may be None (the launch-clutch rule
    with an idle floor; neutral: idle) and ``engine_speed_prev_rad_s`` None (no inertia);
    the others default as in :func:`point`.
    """
    defaults = {
        "brake_torque_Nm": 0.0,
        "dt_s": 1.0,
        "ratio_rate_per_s": 0.0,
        "engine_speed_rad_s": None,
        "engine_speed_prev_rad_s": None,
        "ratio_rate_max_per_s": pt.max_ratio_rate_per_s,
        "engine_friction_excess": 0.0,
    }
    unknown = set(inputs) - set(POINT_INPUTS)
    if unknown:
        raise ModelInputError(f"evaluate_points: unknown inputs {sorted(unknown)}; known: {', '.join(POINT_INPUTS)}")
    inputs = {**defaults, **inputs}
    if inputs["engine_speed_rad_s"] is None:
        if mode == "neutral":
            inputs["engine_speed_rad_s"] = pt.engine.idle_speed_rad_s
        else:
            r = 1.0 if mode == "lock" else np.asarray(inputs["ratio"], dtype=float)
            w_in = input_speed_rad_s(pt, np.asarray(inputs["wheel_speed_rad_s"], dtype=float), r)
            inputs["engine_speed_rad_s"] = launch_clutch.launch_engine_speed_rad_s(
                w_in, pt.engine.idle_speed_rad_s + 0.0 * w_in, pt.clutch
            )
    if inputs["engine_speed_prev_rad_s"] is None:
        inputs["engine_speed_prev_rad_s"] = inputs["engine_speed_rad_s"]
    arrays = np.broadcast_arrays(*(np.atleast_1d(np.asarray(inputs[n], dtype=float)).ravel() for n in POINT_INPUTS))
    values = evaluate(point_function(pt, mode), *arrays)
    return pd.DataFrame(dict(zip(POINT_FIELDS + MARGIN_FIELDS, values)))
