"""Causal baselines: a drive cycle driven interval by interval with a simple ratio policy.

At each interval every admissible candidate is considered: the layout's drive mode
(``drive``/``split``) on its ratio range by 0.01, ``lock`` at 1 where the layout has it,
launch candidates (drive mode at the largest ratio with the engine held above idle,
100 rpm steps, clutch slipping) and ``neutral`` (engine idling or spinning down, 25 rpm
steps). The history of the previous interval (engine speed for the inertia, CVT ratio
for the pump's ratio-rate term) is the one actually chosen: the policy is causal and
greedy. Neutral is used only where no engaged candidate is admissible (standstill,
braking with the engine below idle). Policies:

* ``min_engine_speed``: the lowest engine speed that meets the demand; ties (the engine
  at its floor while the clutch slips; split and lock at ratio 1) go to the lower fuel
  rate, so the lock is taken wherever it can be.
* ``best_efficiency``: the lowest fuel rate at that instant, ranked as if the candidate
  were held (no engine-inertia or ratio-rate term: the operating-line choice of a CVT
  controller; with those terms in the ranking a greedy choice never raises the engine
  speed, whose inertia cost comes now and whose benefit later, and it degenerates into
  ``min_engine_speed``); feasibility and the reported fuel include both terms.

Where nothing meets the demand the interval is a trace miss (`models.powertrain.
TraceMissError`, or with ``allow_trace_miss`` the candidate that delivers the most).
The chosen schedule is then evaluated exactly by `models.powertrain.evaluate_schedule`.

Speed: the candidates' transmission solves for all intervals at once (vectorised Newton on
the CVT residual), then one cheap vectorised step per interval for the history.
"""
from __future__ import annotations

import time

import numpy as np

import drive_cycles
from ocp.solution import Solution
from models import layouts
from models.powertrain import (SCREEN_TOLERANCE_Nm, CandidateGrid, CandidateSet, Powertrain, as_powertrain,
                               evaluate_schedule, ratio_grid)
from models.units import rpm_to_rad_s
from models.vehicle import vehicle_name, wheel_demand

#: ratio policies by name
POLICIES = ("min_engine_speed", "best_efficiency")
#: step of the ratio grid
RATIO_STEP = 0.01
#: launch engine-speed floors above idle, rad/s (engine held while the clutch slips)
LAUNCH_FLOOR_STEP_RAD_S = rpm_to_rad_s(100.0)
#: neutral engine-speed grid step (spin-down after an engaged interval), rad/s
NEUTRAL_SPEED_STEP_RAD_S = rpm_to_rad_s(25.0)
#: safety margin on the torque limits when screening (the exact evaluation uses 1e-7 N m)
SCREEN_MARGIN_Nm = 1e-4
#: engine speeds within this of the lowest count as equal (min_engine_speed ties), rad/s
SPEED_TIE_RAD_S = 1e-6


def simulate(cycle, layout: str | Powertrain, ratio_policy: str = "min_engine_speed", model: str = "default",
             vehicle="reference", allow_trace_miss: bool = False) -> Solution:
    """Drive ``cycle`` (a `drive_cycles.DriveCycle` or a shipped cycle's name) with ``layout``
    (a layout's name, with ``model`` and ``vehicle``, or a complete `Powertrain`).

    Returns a `Solution` (summary, timeseries, schedule, files, figures). Raises
    `models.powertrain.TraceMissError` listing the missed intervals unless
    ``allow_trace_miss``.
    """
    from models.errors import ModelInputError
    from models.parameters_base import unknown_name_message

    if ratio_policy not in POLICIES:
        raise ModelInputError(unknown_name_message(ratio_policy, list(POLICIES), "ratio policy"))
    cycle = drive_cycles.get(cycle) if isinstance(cycle, str) else cycle
    t0 = time.perf_counter()
    pt = as_powertrain(layout, model, vehicle)
    layout, model = pt.layout, pt.model_name
    demand = wheel_demand(cycle, pt.vehicle)
    candidates = candidate_set(pt, demand)
    modes, ratios, floors = choose(candidates, demand, ratio_policy)
    frame = evaluate_schedule(pt, demand, modes, ratios, floors, allow_trace_miss=allow_trace_miss,
                              where=f"{layout} on {cycle.name}: ")
    meta = {"success": True, "layout": layout, "cycle": cycle.name, "solver": f"policy:{ratio_policy}",
            "model": model, "vehicle": vehicle_name(pt.vehicle),
            "final_drive_ratio": pt.driveline.final_drive_ratio,
            "final_drive_efficiency": pt.driveline.final_drive_efficiency,
            "solve_time_s": time.perf_counter() - t0}
    return Solution(frame, meta, pt.engine)


def candidate_set(pt, demand) -> CandidateSet:
    """Every candidate column of the layout for every interval (see the module docstring)."""
    lay = layouts.layout(pt.layout)
    e = pt.engine
    ratios = ratio_grid(pt, lay.drive_mode, RATIO_STEP)
    hi = ratios[-1]
    parts = [CandidateGrid(pt, demand, lay.drive_mode, ratios, tolerance_Nm=SCREEN_TOLERANCE_Nm)]
    launch = np.arange(e.idle_speed_rad_s + LAUNCH_FLOOR_STEP_RAD_S, e.max_speed_rad_s + 1e-9, LAUNCH_FLOOR_STEP_RAD_S)
    parts.append(CandidateGrid(pt, demand, lay.drive_mode, [hi], launch, tolerance_Nm=SCREEN_TOLERANCE_Nm))
    if lay.has_lock:
        parts.append(CandidateGrid(pt, demand, "lock", tolerance_Nm=SCREEN_TOLERANCE_Nm))
    spin = np.arange(e.idle_speed_rad_s, e.max_speed_rad_s + 1e-9, NEUTRAL_SPEED_STEP_RAD_S)
    parts.append(CandidateGrid(pt, demand, "neutral", engine_speed_floors_rad_s=spin, tolerance_Nm=SCREEN_TOLERANCE_Nm))
    return CandidateSet.concatenate(parts)


def causal_pass(c: CandidateSet, demand, pick, rate_max: float | None = None, chosen=None):
    """The causal loop every policy shares: (modes, ratios, floors) arrays.

    Interval by interval, with the history actually chosen (engine speed for the inertia,
    CVT state for the pump's ratio-rate term): the admissible candidates ``cols`` (neutral
    never above the previous engine speed, which would spin the engine up for nothing),
    their engine side ``side``, ``feasible`` (kept within the ratio-rate limit ``rate_max``,
    1/s, default the pump model's maximum ratio rate, wherever some candidate allows it) and
    ``engaged`` (feasible and not neutral). ``pick(k, cols, side, feasible, engaged)``
    returns the chosen column or None (a trace miss: the candidate closest to the demand);
    ``chosen(k, mode)``, if given, is told the mode finally taken.
    """
    pt, e = c.pt, c.pt.engine
    if rate_max is None:
        rate_max = pt.transmission(layouts.layout(pt.layout).drive_mode).params.pump.max_ratio_rate_per_s
    n = c.shape[0]
    neutral = c.mode == "neutral"
    modes = np.empty(n, dtype=object)
    ratios, floors = np.empty(n), np.empty(n)
    w_prev, s_prev = e.idle_speed_rad_s, pt.ratio_range("neutral")[0]
    for k in range(n):
        cols = np.flatnonzero(c.admissible[k] & (~neutral | (c.floor[k] <= max(w_prev, e.idle_speed_rad_s) + 1e-9)))
        side = c.engine_side(w_prev, s_prev, demand.dt_s[k], rows=k, columns=cols, margin_Nm=SCREEN_MARGIN_Nm)
        feasible = side["feasible"]
        in_rate = np.abs(c.state[k, cols] - s_prev) <= rate_max * demand.dt_s[k] + 1e-9
        feasible = feasible & in_rate if (feasible & in_rate).any() else feasible
        j = pick(k, cols, side, feasible, feasible & ~neutral[cols])
        if j is None:
            j = closest_to_demand(c, k, w_prev, s_prev, demand.dt_s[k])
        modes[k], ratios[k], floors[k] = c.mode[j], c.ratio[k, j], c.floor[k, j]
        if chosen is not None:
            chosen(k, modes[k])
        w_prev, s_prev = c.engine_speed_rad_s[k, j], c.state[k, j]
    return modes, ratios, floors


def choose(c: CandidateSet, demand, policy: str, rate_max: float | None = None):
    """Greedy causal choice per interval by a ratio policy (module docstring): (modes, ratios, floors)."""
    if policy == "best_efficiency":  # rank by the fuel each candidate needs when held steady
        steady = c.engine_side(c.engine_speed_rad_s, c.state, demand.dt_s[:, None])
        steady_fuel = np.where(steady["category"] > 0, steady["fuel_rate_kg_s"], np.inf)

    def pick(k, cols, side, feasible, engaged):
        pool = engaged if engaged.any() else feasible
        if not pool.any():
            return None
        if policy == "min_engine_speed":
            w = np.where(pool, c.engine_speed_rad_s[k, cols], np.inf)
            pool = pool & (w <= w.min() + SPEED_TIE_RAD_S)
        else:
            f = np.where(pool, steady_fuel[k, cols], np.inf)
            pool = pool & (f <= f.min() * (1 + 1e-9))
        return int(cols[np.argmin(np.where(pool, side["fuel_rate_kg_s"], np.inf))])

    return causal_pass(c, demand, pick, rate_max)


def closest_to_demand(c: CandidateSet, k, w_prev, s_prev, dt) -> int:
    """A trace miss: the engaged candidate whose maximum torque covers most of the demand
    (neutral at idle where none is admissible)."""
    side = c.engine_side(w_prev, s_prev, dt, rows=k)
    usable = c.admissible[k] & (side["torque_short_Nm"] > 0) & (c.mode != "neutral")
    if usable.any():
        inertia_torque = side["engine_torque_Nm"] - side["input_torque_Nm"]
        cover = np.where(usable, (c.max_torque_Nm[k] - inertia_torque) / np.maximum(side["input_torque_Nm"], 1e-9),
                         -np.inf)
        return int(np.argmax(cover))
    idle = np.flatnonzero((c.mode == "neutral") & (np.abs(c.floor[k] - c.pt.engine.idle_speed_rad_s) < 1e-9))
    return int(idle[0])
