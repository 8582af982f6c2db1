"""Candidates of an interval: a mode, CVT ratio and engine speed, solved without history,
and their engine side after a history.

A candidate fixes everything of the chain that does not depend on the interval before:
input and engine speed, the torque through the launch clutch for the wheel demand
(backward solve of the transmission, `models.transmission`), the same with the
transmission delivering nothing (for the brake share and the trace miss), the engine's
torque limits, the kinematic constraints of `models.constraints.interval_constraints`
(engine speed window, clutch slip only while driving, the CVT's rated torque) and the fuel
when held steady. :func:`engine_side` then applies the one rule of
`models.constraints.engine_rule` for a history (previous engine speed, CVT state).

`steady` serves every numeric consumer: the exact evaluation (`models.evaluation`, one
candidate per interval), the DP's and the controllers' grids (`ocp.candidates`, many).
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from models import constraints as rules
from models import engine as engine_model
from models import engine_loads, launch_clutch, layouts, pump
from models.compiled import compiled, evaluate
from models.engine_numbers import engine_limits_Nm, fuel_rate_kg_s
from models.powertrain import DRIVE_MODES, Powertrain, input_speed_rad_s

__all__ = [
    "STATIC_CONSTRAINTS",
    "SPEED_CONSTRAINTS",
    "SCREEN_TOLERANCE_Nm",
    "EXACT_TOLERANCE_Nm",
    "steady",
    "transmission_side",
    "held_steady",
    "in_speed_window",
    "engine_side",
    "pump_rate_power_W",
    "engine_speed_rad_s",
]

#: the constraints that do not depend on the history, checked on every candidate (the
#: others, engine torque window and ratio rate, by `engine_side` and the solvers' moves)
STATIC_CONSTRAINTS = (
    "engine_speed_max",
    "engine_speed_min",
    "clutch_slip",
    "clutch_slip_driving",
    "clutch_loss",
    "cvt_torque",
    "lock_ratio",
    "output_torque_min",
)
#: those of `STATIC_CONSTRAINTS` that depend on the speeds alone (`in_speed_window`)
SPEED_CONSTRAINTS = ("engine_speed_max", "engine_speed_min")
#: residual tolerance of the candidates' transmission solves (grids), N m: far inside the
#: exact evaluation's tolerance (`models.constraints.TORQUE_TOLERANCE_Nm`)
SCREEN_TOLERANCE_Nm = 1e-8
#: residual tolerance of the exact evaluation's solves, N m
EXACT_TOLERANCE_Nm = 1e-10
#: the share of the CVT's rated torque that the candidates let it take where a demand asks
#: more (their cap is a linear estimate; the exact CVT torque is checked against the rating)
CAP_SHARE = 0.995


@functools.lru_cache(maxsize=64)
def _pump_function(layout: str, mode: str, model_variant):
    """(steady pump torque at the input speed, at the engine speed, pump torque per W at the
    engine speed, extra pump power for a ratio rate) of a mode's duty."""
    from models.transmission import model as transmission_model

    params = transmission_model(layout, mode, model_variant).params
    duty = layouts.pump_duty(layout, mode, params)
    w_in, w_e, rate = ca.SX.sym("w_in"), ca.SX.sym("w_e"), ca.SX.sym("rate")
    used = rate if mode in DRIVE_MODES else 0.0 * rate
    extra = pump.power_demand_W(duty, params.pump, used) - pump.power_demand_W(duty, params.pump, 0.0)
    outs = [
        pump.torque_Nm(w_in, duty, params.pump, 0.0),
        pump.torque_Nm(w_e, duty, params.pump, 0.0),
        pump.torque_per_W(w_e, params.pump),
        extra,
    ]
    return compiled(ca.Function("pump_numbers", [w_in, w_e, rate], [ca.SX(o) for o in outs]), background=True)


@functools.lru_cache(maxsize=64)
def _static_function(pt: Powertrain, mode: str, names: tuple = STATIC_CONSTRAINTS):
    """The margins of ``names`` (of `STATIC_CONSTRAINTS`; `models.constraints.interval_constraints`,
    the interval's own set) as a Function of a candidate's kinematics and torques: engine and
    input speed, wheel torque, clutch torque, CVT torque, output torque, ratio."""
    e = pt.engine
    w_e, w_in, t_w, t_c, t_cvt, t_out, r = (ca.SX.sym(n) for n in ("w_e", "w_in", "t_w", "t_c", "t_cvt", "t_out", "r"))
    zero = ca.SX(0.0)
    c = rules.interval_constraints(
        engaged=mode != "neutral",
        lock=mode == "lock",
        loaded_cvt=mode in DRIVE_MODES,
        traction_only=pt.traction_only,
        engine_speed_rad_s=w_e,
        input_speed_rad_s=w_in,
        engine_torque_Nm=zero,
        max_torque_Nm=zero,
        motoring_torque_Nm=zero,
        idle_speed_rad_s=e.idle_speed_rad_s,
        max_speed_rad_s=e.max_speed_rad_s,
        wheel_torque_Nm=t_w,
        brake_torque_Nm=zero,
        output_torque_Nm=t_out,
        clutch_loss_W=launch_clutch.loss_W(t_c, w_e, w_in),
        cvt_residual_Nm=zero,
        cvt_torque_in_Nm=t_cvt,
        rated_cvt_torque_Nm=pt.rated_cvt_torque_Nm,
        ratio=r,
        ratio_rate_per_s=zero,
        ratio_rate_max_per_s=1.0,
        parked_ratio=pt.ratio_range("neutral")[0],
    )
    margins = [
        ca.fmin(c[n].expression - c[n].lower, c[n].upper - c[n].expression) if n in c else ca.SX(ca.inf) for n in names
    ]
    name = "static_margins" if names == STATIC_CONSTRAINTS else "margins_" + "_".join(names)
    return compiled(
        ca.Function(
            name,
            [w_e, w_in, t_w, t_c, t_cvt, t_out, r],
            [ca.fmin(ca.vertcat(*margins)[i], ca.inf) for i in range(len(margins))],
        ),
        background=True,
    )


@functools.lru_cache(maxsize=64)
def _loads_function(pt: Powertrain):
    """What the engine carries besides the transmission (`models.engine_loads`: accessories,
    a cold engine's extra friction), N m, as a Function of engine speed and friction excess:
    the expressions of `models.powertrain.point`."""
    w_e, excess = ca.SX.sym("w_e"), ca.SX.sym("excess")
    loads = engine_loads.accessory_torque_Nm(w_e, pt.vehicle.accessory_power_W) + engine_loads.warm_up_torque_Nm(
        w_e, excess, pt.engine
    )
    return compiled(ca.Function("engine_loads", [w_e, excess], [loads]), background=True)


def in_speed_window(pt: Powertrain, mode: str, engine_speed_rad_s, input_speed_rad_s) -> np.ndarray:
    """Whether candidates (1-D arrays) meet the `SPEED_CONSTRAINTS` of `steady`'s check (its
    margins and tolerance): a candidate outside cannot be admissible, whatever its torques."""
    w_e = np.asarray(engine_speed_rad_s, dtype=float)
    zero = np.zeros(w_e.size)
    margins = evaluate(
        _static_function(pt, mode, SPEED_CONSTRAINTS), w_e, input_speed_rad_s, zero, zero, zero, zero, zero
    )
    return _hold(margins, w_e.size)


def _hold(margins, n: int) -> np.ndarray:
    """Where all ``margins`` (arrays of ``n``) hold, within `models.constraints.TORQUE_TOLERANCE_Nm`."""
    ok = np.ones(n, dtype=bool)
    for margin in margins:
        ok &= margin >= -rules.TORQUE_TOLERANCE_Nm
    return ok


def engine_load_torque_Nm(pt: Powertrain, engine_speed_rad_s, friction_excess):
    """The engine's torque for its accessories and a cold engine's extra friction (arrays)."""
    w_e, excess = np.broadcast_arrays(
        np.asarray(engine_speed_rad_s, dtype=float), np.asarray(friction_excess, dtype=float)
    )
    return evaluate(_loads_function(pt), w_e.ravel(), excess.ravel())[0].reshape(w_e.shape)


def _pump_numbers(pt: Powertrain, mode: str, w_in, w_e, rate):
    f = _pump_function(pt.layout, mode, pt.model_variant)
    return evaluate(f, w_in, w_e, rate)


def pump_rate_power_W(pt: Powertrain, mode: str, ratio_rate_per_s):
    """Extra pump power of a ratio rate in a mode (0 outside drive/split), W."""
    rate = np.asarray(ratio_rate_per_s, dtype=float)
    flat = rate.ravel()
    ones = np.ones_like(flat)
    return _pump_numbers(pt, mode, ones, ones, flat)[3].reshape(rate.shape)


def engine_speed_rad_s(pt: Powertrain, mode: str, input_speed_rad_s, floor_rad_s):
    """The engine speed of a candidate with a launch floor: engaged, the launch clutch's
    C1 max of input speed and floor (`models.launch_clutch`); neutral, the floor itself."""
    if mode == "neutral":
        return np.asarray(floor_rad_s, dtype=float) + 0.0 * np.asarray(input_speed_rad_s, dtype=float)
    w_in, floor = np.broadcast_arrays(np.asarray(input_speed_rad_s, dtype=float), np.asarray(floor_rad_s, dtype=float))
    return np.asarray(launch_clutch.launch_engine_speed_rad_s(w_in, floor, pt.clutch), dtype=float)


def steady(
    pt: Powertrain,
    mode: str,
    wheel_speed_rad_s,
    wheel_torque_Nm,
    ratio,
    engine_speed,
    dt_s,
    tolerance_Nm: float = SCREEN_TOLERANCE_Nm,
    cvt_guess_Nm=None,
    cvt_guess_zero_Nm=None,
    exact: bool = False,
    friction_excess=0.0,
) -> dict:
    """The history-free numbers of candidates (1-D arrays of one length, one candidate each).

    ``ratio``: the CVT state (lock: 1; neutral: ignored); ``engine_speed``: the engine speed
    itself (engaged: at least the input speed; the caller applies the launch rule).
    Returns a dict of arrays: ``input_speed_rad_s``, ``output_torque_Nm`` (the demand at the
    transmission output), ``clutch_torque_Nm``/``cvt_torque_in_Nm`` (for the demand),
    ``clutch_torque_zero_Nm``/``cvt_torque_zero_Nm`` (nothing delivered; in neutral the
    demand's), ``torque_base_Nm``/``torque_zero_Nm`` (engine torque
    held steady), ``pump_torque_per_W``, ``max_torque_Nm``, ``motoring_torque_Nm``,
    ``energy_J``, ``wheel_power_per_Nm``, ``static_ok`` (every `STATIC_CONSTRAINTS` holds),
    ``fuel_base_kg_s`` (fuel held steady, brakes sharing by the rule), ``torque_limit_Nm`` (the
    most engine torque the engine and the transmission take held steady, the rule's), ``category_base``,
    ``power_short_base_W`` (the miss when held steady), ``steady_ok`` (admissible held steady).
    ``cvt_guess_Nm``/``cvt_guess_zero_Nm``: starts of the CVT torque's Newton solves (NaN:
    none), e.g. a grid's interpolation of its neighbours. ``exact``: the cap where the CVT
    reaches its rating solved for (the exact evaluation); else a linear estimate a little
    inside it (`CAP_SHARE`, the grids). ``friction_excess``: a cold engine's extra friction
    (`models.engine_loads`; 0 warm): it and the accessories add to every engine torque.
    """
    c = transmission_side(
        pt,
        mode,
        wheel_speed_rad_s,
        wheel_torque_Nm,
        ratio,
        engine_speed,
        tolerance_Nm,
        cvt_guess_Nm,
        cvt_guess_zero_Nm,
        exact,
    )
    return held_steady(pt, mode, c, dt_s, friction_excess)


def transmission_side(
    pt: Powertrain,
    mode: str,
    wheel_speed_rad_s,
    wheel_torque_Nm,
    ratio,
    engine_speed,
    tolerance_Nm: float = SCREEN_TOLERANCE_Nm,
    cvt_guess_Nm=None,
    cvt_guess_zero_Nm=None,
    exact: bool = False,
) -> dict:
    """The part of `steady` that does not depend on the interval's length or on a cold engine:
    the kinematics, the transmission's backward solves, the pump, the engine's limits, the
    static constraints; the torques the engine carries besides the clutch's not added yet
    (`held_steady` adds them). Shared by the intervals that differ only in those (a cold
    start's bags, `ocp.candidates.distinct_stage_data`)."""
    e, tm = pt.engine, pt.transmission(mode)
    w_w, t_w, r, w_e = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (wheel_speed_rad_s, wheel_torque_Nm, ratio, engine_speed))
    )
    n = w_w.size
    braking = t_w < 0.0
    if mode == "neutral":
        w_in = w_e.copy()
        r_used = np.full(n, pt.ratio_range("neutral")[0])
        t_out = np.zeros(n)
    else:
        r_used = np.ones(n) if mode == "lock" else r
        w_in = np.asarray(input_speed_rad_s(pt, w_w, r_used), dtype=float)
        from models import driveline

        t_out = np.asarray(driveline.output_torque_Nm(t_w, pt.driveline), dtype=float) + np.zeros(n)
        if pt.traction_only:
            t_out = np.maximum(t_out, 0.0)
    t_in, t_cvt = tm.backward_torques(w_in, t_out, r_used, np.zeros(n), tolerance_Nm, cvt_guess_Nm)
    pump_in, pump_e, per_w, _ = _pump_numbers(pt, mode, w_in, w_e, np.zeros(n))
    clutch = t_in - pump_in
    clutch0, cvt0 = _nothing_delivered(
        tm, mode, w_in, t_out, r_used, clutch, t_cvt, pump_in, tolerance_Nm, cvt_guess_zero_Nm
    )
    t_max, t_mot = engine_limits_Nm(pt, w_e)
    energy = np.asarray(engine_model.kinetic_energy_J(w_e, e), dtype=float)
    p_w = t_w * w_w
    span = clutch - clutch0
    traction = (p_w > 0) & (mode != "neutral")
    with np.errstate(divide="ignore", invalid="ignore"):
        per_nm = np.where(traction & (span > 1e-9), p_w / np.where(span > 1e-9, span, 1.0), w_in)
    # the most the transmission may take (traction; braking: the most it may absorb, the
    # brakes taking the rest): the clutch torque at which the CVT reaches its rating (a
    # linear estimate between nothing delivered and the demand, `CAP_SHARE` of the rating;
    # or, exact, solved for at the rating itself)
    rated = pt.rated_cvt_torque_Nm * (1.0 if exact else CAP_SHARE)
    engaged_braking = braking & (mode != "neutral")
    over_rating = (traction | engaged_braking) & (np.abs(t_cvt) > rated) & (np.abs(t_cvt) > np.abs(cvt0))
    with np.errstate(divide="ignore", invalid="ignore"):
        share = (rated - np.abs(cvt0)) / np.where(over_rating, np.abs(t_cvt) - np.abs(cvt0), 1.0)
    cap = np.where(over_rating, clutch0 + np.clip(share, 0.0, 1.0) * span, np.inf)
    if exact and over_rating.any():
        i = np.flatnonzero(over_rating)
        held = np.sign(t_cvt[i]) * rated
        t_out_cap = tm.output_torque_at_cvt_torque(
            w_in[i], held, r_used[i], np.zeros(i.size), np.clip(share[i], 0.0, 1.0) * t_out[i]
        )
        t_in_cap = tm.backward_torques(w_in[i], t_out_cap, r_used[i], np.zeros(i.size), tolerance_Nm, held)[0]
        cap[i] = np.where(np.isfinite(t_in_cap), t_in_cap - pump_in[i], cap[i])
    # the kinematic constraints, from the interval's own constraint set (the CVT's torque at
    # what it transmits: the demand, or the cap)
    t_cvt_taken = np.where(over_rating, np.sign(t_cvt) * rated, t_cvt)
    static_ok = _static_ok(pt, mode, w_e, w_in, t_w, clutch, t_cvt_taken, t_out, r_used, clutch0, cvt0)
    return {
        "clutch_cap_Nm": np.where(traction, cap, np.inf),
        "clutch_floor_Nm": np.where(engaged_braking & over_rating, cap, -np.inf),
        "input_speed_rad_s": w_in,
        "output_torque_Nm": t_out,
        "clutch_torque_Nm": clutch,
        "cvt_torque_in_Nm": t_cvt,
        "clutch_torque_zero_Nm": clutch0,
        "cvt_torque_zero_Nm": cvt0,
        "pump_torque_per_W": per_w,
        "pump_input_Nm": pump_in,
        "pump_engine_Nm": pump_e,
        "max_torque_Nm": t_max,
        "motoring_torque_Nm": t_mot,
        "energy_J": energy,
        "wheel_power_per_Nm": per_nm,
        "engine_speed_rad_s": w_e,
        "braking": braking,
        "wheel_power_demand_W": p_w,
        "static_ok": static_ok,
        "ratio": r_used,
    }


def _nothing_delivered(tm, mode: str, w_in, t_out, r_used, clutch, t_cvt, pump_in, tolerance_Nm, cvt_guess_zero_Nm):
    """`transmission_side`'s clutch and CVT torques with the transmission delivering nothing
    (for the brake share and the trace miss): the backward solve at no output torque; in
    neutral, or where the demand at the output is nothing, those of the demand."""
    clutch0, cvt0 = clutch.copy(), t_cvt.copy()
    if mode != "neutral":
        need = t_out != 0.0
        if need.any():
            guess = None if cvt_guess_zero_Nm is None else np.asarray(cvt_guess_zero_Nm, dtype=float)[need]
            t0, c0 = tm.backward_torques(
                w_in[need], np.zeros(int(need.sum())), r_used[need], np.zeros(int(need.sum())), tolerance_Nm, guess
            )
            clutch0[need], cvt0[need] = t0 - pump_in[need], c0
    return clutch0, cvt0


def _static_ok(pt: Powertrain, mode: str, w_e, w_in, t_w, clutch, t_cvt_taken, t_out, r_used, clutch0, cvt0):
    """Whether candidates meet `STATIC_CONSTRAINTS` (the CVT's torque at what it transmits,
    ``t_cvt_taken``) and, in drive/split, the CVT's rating with nothing delivered too
    (``clutch0``, ``cvt0``): the CVT within its rating wherever the brake share puts it."""
    margins = evaluate(_static_function(pt, mode), w_e, w_in, t_w, clutch, t_cvt_taken, t_out, r_used)
    static_ok = _hold(margins, w_e.size)
    if mode in DRIVE_MODES:  # the set's bound
        (margin,) = evaluate(_static_function(pt, mode, ("cvt_torque",)), w_e, w_in, t_w, clutch0, cvt0, t_out, r_used)
        static_ok &= margin >= -rules.TORQUE_TOLERANCE_Nm
    return static_ok


def held_steady(pt: Powertrain, mode: str, transmission: dict, dt_s, friction_excess=0.0) -> dict:
    """`steady` from its `transmission_side` (a dict of 1-D arrays): the torques the engine
    carries besides the clutch's (the pump, the accessories, a cold engine's extra friction)
    added, and the engine rule held steady for intervals of ``dt_s`` (broadcast)."""
    c = transmission
    w_e = c["engine_speed_rad_s"]
    n = w_e.size
    dt, excess = (np.broadcast_to(np.asarray(x, dtype=float), w_e.shape) for x in (dt_s, friction_excess))
    carried = c["pump_engine_Nm"] + engine_load_torque_Nm(pt, w_e, excess)  # the engine's, besides the clutch torque
    out = {
        **c,
        "torque_cap_Nm": c["clutch_cap_Nm"] + carried,
        "torque_floor_Nm": c["clutch_floor_Nm"] + carried,
        "torque_base_Nm": c["clutch_torque_Nm"] + carried,
        "torque_zero_Nm": c["clutch_torque_zero_Nm"] + carried,
    }
    held = engine_side(pt, mode, out, c["energy_J"], np.zeros(n), dt)
    out["category_base"] = held["category"]
    out["power_short_base_W"] = held["power_short_W"]
    out["engine_torque_base_Nm"] = held["engine_torque_Nm"]
    out["torque_limit_Nm"] = held["engine_torque_limit_Nm"]  # the rule's, held steady: the headroom's ceiling
    out["fuel_base_kg_s"] = fuel_rate_kg_s(pt, w_e, held["engine_torque_Nm"])
    out["steady_ok"] = c["static_ok"] & held["admissible"]
    return out


def engine_side(
    pt: Powertrain, mode: str, candidates: dict, energy_prev_J, pump_power_W, dt_s, tolerance_Nm: float = 0.0
) -> dict:
    """`models.constraints.engine_rule` for candidates (a `steady` dict) after a history:
    the engine's kinetic energy in the interval before and the ratio rate's extra pump power
    (broadcast against the candidates); ``tolerance_Nm`` as there (0: a solver choosing)."""
    c = candidates
    return rules.engine_rule_of(
        c,
        energy_prev_J=energy_prev_J,
        dt_s=dt_s,
        pump_power_W=pump_power_W,
        braking=c["braking"],
        neutral=float(mode == "neutral"),
        wheel_power_demand_W=c["wheel_power_demand_W"],
        tolerance_Nm=tolerance_Nm,
    )
