"""The causal loop every controller shares: interval by interval, what the car can do now.

A controller knows the history it made itself and reads the trace a fixed time ahead
(`ControllerSettings.preview_s`, 10 s; 0 for the interval to come only), nothing further.
At each interval the loop offers it every state of the candidate grid (`ocp.candidates`:
the DP's states), judged by the same rules as every other solver
(`models.constraints.engine_rule` through the stage arrays, the ratio-rate band from the
CVT state it left, the dwell time of its mode), as an `Offer`; the controller's policy picks
one. The schedule is then evaluated exactly (`models.evaluation.evaluate_schedule`).

Planning the spin-up and the downshift (what keeps a causal controller on the trace): a
policy names an engine-speed *target* for the interval and takes the admissible state
nearest to it from above. The target is never below the preview's floor: the lowest speed
from which the engine, by the one rule (its inertia fed forward, the ratio-rate limit and
the pump's work of the shift), can serve each interval it reads in turn
(`spin_up_need_rad_s`, passed back from the end of the preview); a mode is entered only
where it alone serves what the preview reads within its dwell time (`entry_floors_rad_s`);
where the preview reads the car at its limit (`at_limit_ahead`), a planner decides instead
of the rules (``run_causal(at_limit=...)``: the receding horizon's plan, which intervals to
give up being an optimiser's question; `ControllerSettings.plan_at_limit`), or, without
one, where an interval cannot be served in full at a speed that serves the next, the
controller gives up some of that one to follow the next (`ready_for_next`), as the DP
does. Why a preview and not only a reserve: a
trace sampled at 0.1-0.5 s asks an acceleration step within one short interval, too short
for the engine to climb; without seeing it coming, only a reserve held at every instant
meets it, at a fuel price larger than the layouts differ (bench/README.md, "Real driving:
the causal controllers"); a driver reads the trace ahead (the driver's aid of a chassis
dynamometer shows it), and with a fixed preview the controllers behave the same at any
sampling. Where the engine cannot climb in time it climbs as fast as it can and never
drops away from the target for want of reserve (`fallback`). `reserve_target_rad_s` can
also keep a reserve (a fraction of the maximum torque free, the demand's trend
extrapolated; off by default: every reserve costs fuel); `downshift_floor_rad_s` keeps the
CVT, while decelerating, where it can still reach its launch ratio before the car is slow
enough that it must park in neutral.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from models import constraints as rules
from models.checks import flag, number
from models.engine import RECOVERY_BLEND_RAD_S, kinetic_energy_J
from models.driveline import output_speed_rad_s
from models.powertrain import Powertrain, input_speed_rad_s
from models.vehicle import WheelDemand
from models.candidate import pump_rate_power_W
from ocp.candidates import States, stage_data, states

__all__ = ["Offer", "ControllerSettings", "run_causal", "reserve_target_rad_s", "nearest", "fallback", "ready_for_next",
           "in_launch", "at_limit_ahead", "steady_load"]

#: the share of the ratio-rate limit a planned downshift to the launch ratio counts on (the
#: rest is margin for a deceleration that grows)
DOWNSHIFT_RATE_SHARE = 0.5
#: intervals of stage data computed at once (for speed only: each decision reads its own
#: interval's row and the history)
CHUNK_INTERVALS = 2000
#: engine speed added to the preview's need where it is above idle, rad/s
NEED_MARGIN_RAD_S = 1.0
#: a demand at least this share of what the car delivers held steady at its speed is at the
#: car's limit (`at_limit_ahead`; where the DP misses on US06 at 0.5 s it is 0.93 or more)
LIMIT_LOAD = 0.9
#: the preview's need is passed back over at most this many intervals (the default preview
#: at 0.05 s)
MAX_PREVIEW_INTERVALS = 200


@dataclass(frozen=True)
class ControllerSettings:
    """What every causal controller shares: its reserve and the problem's limits."""

    #: fraction of the engine's maximum torque kept free at the target speed (for the
    #: acceleration that may follow and the inertia of reaching it), -; a reserve at every
    #: instant costs fuel at every instant (bench/README.md, "Real driving: the causal
    #: controllers"), so none by default
    reserve_fraction: float = 0.0
    #: the demand's trend (W/s, rising only) is extrapolated this far ahead for the target, s,
    #: in full where the demand reaches what the car can deliver at its speed, not at all
    #: below ``anticipation_load`` of it (linear between). Off by default: the preview reads
    #: the demand that comes instead of guessing it from the trend (with 2 s, the default
    #: before the 10 s preview, the controllers burnt up to 2 % more fuel, NYCC; the few
    #: intervals it kept on the lock layouts the lock's entry floor keeps: bench/README.md)
    anticipation_s: float = 0.0
    anticipation_load: float = 0.5
    #: a step of the acceleration demand the engine can take at its present speed (torque
    #: free for the car's mass times this at its speed), m/s^2
    acceleration_reserve_m_s2: float = 0.0
    #: time constant of the trend's low-pass (speed noise of logged traces), s
    trend_time_constant_s: float = 1.0
    #: the ratio-rate limit, 1/s (None: the pump model's)
    ratio_rate_max_per_s: float | None = None
    #: how far beyond the interval to come the controller reads the trace, s (a driver's
    #: view of the trace ahead, the same at any sampling): the engine is kept at least at
    #: the speed from which each interval it reads can be served in turn
    #: (`spin_up_need_rad_s`); 0: strictly causal, the interval to come only. 10 s: the
    #: farthest ahead a shipped trace asks the controller to act (at 0.1 s on the lock
    #: layouts the lock must be left for the split mode while the split mode near 1:1 still
    #: carries the demand: WLTC 3b, 8.1 s before the climb at 1566 s; bench/README.md)
    preview_s: float = 10.0
    #: shortest time a mode is held, s, unless it cannot serve the demand held steady
    #: (`ocp.candidates.stage_data` ``can_go_on``, the DP's rule) or has no state that serves
    #: the interval in full from where the history left it (a sudden deceleration the
    #: ratio-rate limit cannot follow, the split mode at 1:1 short where the lock serves:
    #: the causal controller did not see it coming, the DP did; the dwell time never forces
    #: a miss)
    min_dwell_s: float = 2.0
    #: where the preview reads an interval the car cannot serve in full (`at_limit_ahead`),
    #: the receding horizon's plan decides (`ocp.control.receding`: the DP's sweep over the
    #: preview; which intervals to give up, and how, is an optimiser's question: the rules
    #: alone gave up other intervals than the DP on US06 at 0.1-0.5 s); False: the preview's
    #: rule (`ready_for_next`)
    plan_at_limit: bool = True

    def __post_init__(self):
        for name in ("preview_s", "anticipation_s", "acceleration_reserve_m_s2", "trend_time_constant_s",
                     "min_dwell_s"):
            number(getattr(self, name), f"ControllerSettings.{name}", low=0.0)
        number(self.reserve_fraction, "ControllerSettings.reserve_fraction", low=0.0, high=1.0, high_open=True)
        number(self.anticipation_load, "ControllerSettings.anticipation_load", low=0.0, high=1.0)
        if self.ratio_rate_max_per_s is not None:
            number(self.ratio_rate_max_per_s, "ControllerSettings.ratio_rate_max_per_s", low=0.0, low_open=True,
                   unit="1/s")
        flag(self.plan_at_limit, "ControllerSettings.plan_at_limit")


@dataclass
class Offer:
    """What the car can do at interval ``k`` after the history so far (arrays over states)."""

    k: int
    states: States
    #: admissible after the history: rule, band, dwell, static constraints
    allowed: np.ndarray
    #: allowed and the wheels get the demand in full
    full: np.ndarray
    power_short_W: np.ndarray
    engine_speed_rad_s: np.ndarray
    #: steady numbers (held, no history): engine torque and its maximum, fuel
    torque_base_Nm: np.ndarray
    max_torque_Nm: np.ndarray
    fuel_base_kg_s: np.ndarray
    #: statically admissible and serving the demand in full when held
    steady_ok: np.ndarray
    #: admissible when held (perhaps short), and the miss then, W
    held_ok: np.ndarray
    power_short_base_W: np.ndarray
    engaged: np.ndarray
    v_m_s: float
    #: the interval's acceleration demand (its own, not the next one's), m/s^2
    a_m_s2: float
    wheel_power_W: float
    #: the demand's trend (low-passed, rising only), W/s
    trend_W_s: float
    dt_s: float
    #: wheel power per N m of engine torque near the demand (steady)
    wheel_power_per_Nm: np.ndarray
    #: the history: previous state, its mode index and engine speed, time held in the mode
    previous: int
    previous_mode: int
    previous_speed_rad_s: float
    held_s: float
    #: the lowest engine speed from which the intervals the preview reads can be served in turn
    preview_floor_rad_s: float = 0.0
    #: the preview finds no state that serves this interval in full and is ready for the
    #: next: this one is to be short (`ready_for_next`)
    short_first: bool = False
    #: what the loop computed ahead, for a planning policy (`ocp.control.receding`): the stage
    #: data of the chunk and the intervals its preview reads (``stage_demand``'s), this
    #: interval its row ``row``, the preview reaching up to row ``preview_end`` (exclusive)
    stage: dict | None = None
    stage_demand: WheelDemand | None = None
    row: int = 0
    preview_end: int = 0
    #: the launch ratio turns the transmission's input below idle at this interval's speed
    launch_ratio_slow: bool = False


def nearest(offer: Offer, pool: np.ndarray, target_rad_s: float) -> int | None:
    """The state of ``pool`` whose engine speed is nearest the target from above (a target
    is a floor: the speed the demand or the reserve needs), nearest from below where none
    is above (ties: the lower steady fuel, then the lower index); None for an empty pool."""
    if not pool.any():
        return None
    above = pool & (offer.engine_speed_rad_s >= target_rad_s - 1e-6)
    pool = above if above.any() else pool
    distance = np.where(pool, np.abs(offer.engine_speed_rad_s - target_rad_s), np.inf)
    tie = pool & (distance <= distance.min() + 1e-6)
    return int(np.argmin(np.where(tie, offer.fuel_base_kg_s, np.inf)))


def reserve_target_rad_s(offer: Offer, settings: ControllerSettings) -> float:
    """The engine-speed target every controller keeps at least: the lowest speed at which
    the demand, raised by its trend over ``anticipation_s``, leaves ``reserve_fraction`` of
    the maximum torque free (held steady, engaged; the highest engaged speed where none
    does); in a launch (only a slipping clutch serves held steady) the lowest speed that
    serves from where the engine is (its kinetic energy given up through the clutch helps);
    where nothing serves the demand even held steady, the speed that delivers the most held
    steady; and never below the preview's floor (`spin_up_need_rad_s`)."""
    return max(_own_target_rad_s(offer, settings), offer.preview_floor_rad_s)


def slipping(st: States) -> np.ndarray:
    """Per state: the launch clutch slips (a drive state whose engine speed is raised above
    what the CVT turns)."""
    return st.drive_of & (st.floor_of > st.pt.engine.idle_speed_rad_s + 1e-9)


def in_launch(offer: Offer) -> bool:
    """Something serves the demand in full after the history, and the launch clutch slips in
    every engaged state that serves it held steady (the car too slow for the launch ratio at
    idle, or only a raised floor serves): a launch, whose best engine speed depends on where
    the engine comes from (its kinetic energy given up through the clutch, the slip's loss
    growing with the engine speed), not on the speed and demand alone."""
    if not (offer.full & offer.engaged).any():
        return False
    if offer.launch_ratio_slow:
        return True
    return not (offer.steady_ok & offer.engaged & ~slipping(offer.states)).any()


def _own_target_rad_s(offer: Offer, settings: ControllerSettings) -> float:
    """`reserve_target_rad_s` from the present interval alone."""
    candidates = offer.steady_ok & offer.engaged
    serving = offer.full & offer.engaged
    if in_launch(offer):
        return float(np.min(offer.engine_speed_rad_s[serving]))
    if not candidates.any():
        held = offer.held_ok & offer.engaged
        if not held.any():
            return float(np.min(offer.engine_speed_rad_s[offer.allowed])) if offer.allowed.any() else 0.0
        short = np.where(held, offer.power_short_base_W, np.inf)
        return float(np.max(offer.engine_speed_rad_s[held & (short <= short.min() + 1e-6)]))
    w = offer.engine_speed_rad_s
    # the demand's rise as engine torque at each candidate (wheel power per engine N m),
    # anticipated where the demand comes near what the car can deliver at this speed
    per_nm = np.maximum(offer.wheel_power_per_Nm, 1e-9)
    available = most_delivered_W(offer.wheel_power_W, offer.max_torque_Nm, offer.torque_base_Nm,
                                 offer.wheel_power_per_Nm, candidates)
    load = offer.wheel_power_W / available if available > 0 else 0.0
    near = min(max((load - settings.anticipation_load) / max(1.0 - settings.anticipation_load, 1e-9), 0.0), 1.0)
    extra = near * offer.trend_W_s * settings.anticipation_s / per_nm
    if settings.acceleration_reserve_m_s2 > 0 and offer.v_m_s > 0:  # a step of the demand held at this speed
        vehicle = offer.states.pt.vehicle
        extra = extra + vehicle.equivalent_mass_kg * settings.acceleration_reserve_m_s2 * offer.v_m_s / per_nm
    spare = offer.max_torque_Nm - offer.torque_base_Nm - extra
    ok = candidates & (spare >= settings.reserve_fraction * offer.max_torque_Nm)
    return float(np.min(w[ok])) if ok.any() else float(np.max(w[candidates]))


def engine_side(data: dict, part: WheelDemand, rows, energy_prev_J, pump_power_W, neutral: np.ndarray,
                columns: np.ndarray | None = None) -> dict:
    """`models.constraints.engine_rule` for every state at the intervals ``rows`` of the
    stage data (an index or an index array: then ``[rows, states]``), the engine's kinetic
    energy before them ``energy_prev_J`` (broadcast). ``columns`` (with one interval): only
    these states (``pump_power_W`` theirs), the others inadmissible, short by NaN."""
    column = (lambda x: x) if np.ndim(rows) == 0 else (lambda x: x[:, None])
    at = rows if columns is None else (rows, columns)
    values = dict(
        torque_base_Nm=data["torque_base_Nm"][at], torque_zero_Nm=data["torque_zero_Nm"][at],
        torque_cap_Nm=data["torque_cap_Nm"][at], torque_floor_Nm=data["torque_floor_Nm"][at],
        energy_prev_J=energy_prev_J, energy_J=data["energy_J"][at],
        engine_speed_rad_s=np.maximum(data["engine_speed_rad_s"][at], 1e-9), dt_s=column(part.dt_s[rows]),
        pump_power_W=pump_power_W, pump_torque_per_W=data["pump_torque_per_W"][at],
        max_torque_Nm=data["max_torque_Nm"][at], motoring_torque_Nm=data["motoring_torque_Nm"][at],
        braking=column(part.wheel_torque_Nm[rows] < 0), neutral=neutral if columns is None else neutral[columns],
        wheel_power_per_Nm=data["wheel_power_per_Nm"][at], wheel_power_demand_W=column(part.wheel_power_W[rows]),
        tolerance_Nm=0.0)
    shape = values["torque_base_Nm"].shape
    inputs = np.empty((len(rules.RULE_INPUTS),) + shape)
    for i, name in enumerate(rules.RULE_INPUTS):
        inputs[i] = values[name]
    out = rules.engine_rule_rows(inputs.reshape(len(rules.RULE_INPUTS), -1))
    if columns is None:
        return {name: v.reshape(shape) for name, v in out.items()}
    size = neutral.size
    full = {name: np.full(size, np.nan) for name in rules.RULE_OUTPUTS}
    full["category"][:], full["admissible"] = rules.SHORT, np.zeros(size, dtype=bool)
    for name, v in out.items():
        full[name][columns] = v
    return full


def spin_up_need_rad_s(st: States, data: dict, part: WheelDemand, engaged: np.ndarray, neutral: np.ndarray,
                       rate_max_per_s: float, coarse: int = 12, levels: int = 5,
                       chain: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Per interval of stage data: the lowest engine speed *before* it from which an engaged
    state serves its demand in full, at an engine speed from which the next interval can be
    served in turn (the rule with the inertia of the step: climbing from below, or giving
    up the engine's kinetic energy through the clutch from above; on the ratio grid only as
    far as the ratio-rate limit shifts in the interval from the CVT state that engine speed
    meant in the interval before). Found as the first of ``coarse`` speeds over the
    engine's range that serves (a speed too high may not: its kinetic energy is more than
    the clutch can take), refined by ``levels`` bisections below it, and passed back from
    interval to interval up to ``chain`` times; idle where idle will do, 0 where no speed will (a miss the
    engine's speed cannot prevent). Where no state serves an interval in full at a speed
    that serves the next one: the speed of the coarse grid from which it is the least
    short there and ready for the next (the DP's choice where the car is at its limit: give
    up some of one interval to follow the next), flagged (flagged too where no state is
    ready for the next: then this interval's own need). Returns (need, flag) per interval."""
    pt = st.pt
    e = pt.engine
    n = len(part.dt_s)
    lo_ratio, hi_ratio = pt.ratio_range(pt.drive_mode)
    w_out = output_speed_rad_s(part.wheel_speed_rad_s, pt.driveline)
    w_out_before = np.r_[w_out[:1], w_out[:-1]]  # the interval before's (the first: its own)
    lock = np.array(pt.modes, dtype=object)[st.mode_of] == "lock"
    ratio = np.where(lock, 1.0, st.ratio_of)  # where each engaged state's CVT must be
    w = data["engine_speed_rad_s"]
    # a need is a speed of the search, the states' speeds a grid: ready for the next is at
    # its need or at the fastest engaged state where none reaches it
    fastest = np.max(np.where(data["ok"] & engaged[None, :], w, 0.0), axis=1)

    def serves(rows, speed_rad_s, after_rad_s, in_full=True, short=False):
        # the CVT where that engine speed had it (its launch ratio at rest or slipping), shifted at its rate limit
        before = np.clip(speed_rad_s / np.maximum(w_out_before[rows], 1e-9), lo_ratio, hi_ratio)
        step = ratio[None, :] - before[:, None]
        band = np.abs(step) <= rate_max_per_s * part.dt_s[rows, None] + 1e-9
        pump = np.where(st.drive_of[None, :] & band, pump_rate_power_W(pt, pt.drive_mode, step / part.dt_s[rows, None]),
                        0.0)
        side = engine_side(data, part, rows, kinetic_energy_J(speed_rad_s, e)[:, None], pump, neutral)
        full = data["ok"][rows] & side["admissible"] & engaged[None, :]
        if in_full:
            full = full & (side["category"] != rules.SHORT)
        pool = full & band & (w[rows] >= np.minimum(after_rad_s, fastest[rows])[:, None] - 1e-6)
        if short:  # the least power short of those, W (inf where none)
            return np.min(np.where(pool, side["power_short_W"], np.inf), axis=1)
        return pool.any(axis=1)

    def least_short(rows, after_rad_s):
        """The speed before of the least short admissible state ready for the next (0: none)."""
        grid = np.linspace(e.idle_speed_rad_s, e.max_speed_rad_s, coarse)
        short = np.stack([serves(rows, np.full(rows.size, g), after_rad_s, False, True) for g in grid], axis=1)
        best = np.argmin(short + 1e-6 * np.arange(coarse)[None, :], axis=1)  # ties: the lowest speed
        return np.where(np.isfinite(short.min(axis=1)), grid[best], 0.0)

    def lowest(rows, after_rad_s):
        grid = np.linspace(e.idle_speed_rad_s, e.max_speed_rad_s, coarse)
        first = np.full(rows.size, -1)  # too fast may not serve either: the first speed that does
        todo = np.arange(rows.size)
        for i, g in enumerate(grid):  # upwards, each row until a speed serves it
            if todo.size == 0:
                break
            good = serves(rows[todo], np.full(todo.size, g), after_rad_s[todo])
            first[todo[good]] = i
            todo = todo[~good]
        hi, lo = grid[np.maximum(first, 0)], grid[np.maximum(first - 1, 0)]
        b = np.flatnonzero(first > 0)
        for _ in range(levels):  # between the first speed of the grid that serves and the one below it
            if b.size == 0:
                break
            mid = 0.5 * (lo[b] + hi[b])
            good = serves(rows[b], mid, after_rad_s[b])
            hi[b], lo[b] = np.where(good, mid, hi[b]), np.where(good, lo[b], mid)
        return np.where(first >= 0, np.where(first == 0, e.idle_speed_rad_s, hi), 0.0)

    alone = lowest(np.arange(n), np.zeros(n))  # each interval by itself
    need, short_first = alone.copy(), np.zeros(n, dtype=bool)
    used = np.zeros(n)  # the next interval's need each row's was found with (0: none)
    for _ in range(chain):  # where the next interval's need has changed
        after = np.r_[need[1:], 0.0]
        after = np.where(after > e.idle_speed_rad_s + 1e-6, after, 0.0)
        rows = np.flatnonzero(after != used)
        if rows.size == 0:
            break
        again, flags = alone[rows].copy(), np.zeros(rows.size, dtype=bool)
        chained = after[rows] > 0
        r = rows[chained]
        found = lowest(r, after[r])
        failed = found <= 0  # nothing serves both in full: this one short, ready for the next
        ready = np.zeros(r.size)
        if failed.any():
            ready[failed] = least_short(r[failed], after[r[failed]])
        again[chained] = np.where(failed, np.where(ready > 0, ready, alone[r]), found)
        flags[chained] = failed
        need[rows], short_first[rows], used[rows] = again, flags, after[rows]
    return need, short_first


def entry_floors_rad_s(st: States, data: dict, part: WheelDemand, neutral: np.ndarray, rate_max_per_s: float,
                       window_s: float, need_rad_s: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Per interval and state ``[n, S]``: the lowest engine speed at which the state's mode may
    be entered there, that mode alone then serving each interval that starts within
    ``window_s`` after it in turn (`spin_up_need_rad_s` of that mode, passed back over the
    window; infinite where it cannot serve one) and, for a mode of one state (the lock,
    whose engine speed the car's sets), leaving the engine at the window's end at the speed
    ``need_rad_s`` (the preview's need of every mode) asks of the interval after it; 0 for
    neutral. With it, per interval and mode ``[n, modes]``: the mode held cannot serve the
    interval in full (where it could go on held steady; the lock also where, released, it
    leaves the engine too slow for what the interval needs). None where the layout has one
    engaged mode only."""
    engaged_modes = [m for m, name in enumerate(st.pt.modes) if name != "neutral"]
    if len(engaged_modes) < 2 or window_s <= 0:
        return None
    n = len(part.dt_s)
    out = np.zeros((n, st.size))
    held_fails = np.zeros((n, len(st.pt.modes)), dtype=bool)
    after = window_end(part.t_start_s, part.dt_s, window_s)
    seen = after < n  # the interval after the window is in the stage data
    chain = preview_intervals(part.t_start_s, part.dt_s, window_s)
    for m in engaged_modes:
        of_mode = st.mode_of == m
        need, short = spin_up_need_rad_s(st, data, part, of_mode, neutral, rate_max_per_s, chain=max(chain - 1, 0))
        floor = np.r_[need[1:], 0.0]  # the next interval's, passed back over the window
        index = np.arange(n)
        # where the mode alone cannot serve in full, in turn, an interval of the window that
        # holds it (one it serves held steady: the dwell time does not let it go there)
        fails = (need <= 0) | short
        cannot = fails & data["can_go_on"][:, m]
        if of_mode.sum() == 1:  # its engine speed is the car's: the speed before is its own
            s = int(np.flatnonzero(of_mode)[0])
            before = data["engine_speed_rad_s"][np.maximum(index - 1, 0), s]
            # held, it needs more speed before than it had (it serves only from faster: the
            # engine's kinetic energy of another mode); released, too slow for what the interval needs
            cannot |= (need > before + 1e-6) | (fails & (before < need_rad_s - 1e-6))
        held_fails[:, m] = cannot
        for offset in range(1, chain + 1):
            ahead = (index + offset < np.minimum(after, n)) & cannot[np.minimum(index + offset, n - 1)]
            floor[ahead] = np.inf
        if of_mode.sum() == 1:
            last = np.clip(after - 1, 0, n - 1)
            slow_exit = seen & (data["engine_speed_rad_s"][last, s] < need_rad_s[np.minimum(after, n - 1)] - 1e-6)
            floor = np.where(slow_exit, np.inf, floor)
        out[:, of_mode] = floor[:, None]
    return out, held_fails


def window_end(t_start_s: np.ndarray, dt_s: np.ndarray, window_s: float) -> np.ndarray:
    """Per interval: the index of the first interval that starts ``window_s`` or more after
    its end (the intervals it reads are those between)."""
    return np.searchsorted(t_start_s, t_start_s + dt_s + window_s - 1e-9, side="left")


def preview_intervals(t_start_s: np.ndarray, dt_s: np.ndarray, preview_s: float) -> int:
    """The most intervals that start within ``preview_s`` after the end of one (at most
    ``MAX_PREVIEW_INTERVALS``)."""
    if preview_s <= 0 or t_start_s.size == 0:
        return 0
    end = window_end(t_start_s, dt_s, preview_s)
    return int(min(MAX_PREVIEW_INTERVALS, (end - np.arange(t_start_s.size) - 1).max(initial=1)))


def downshift_floor_rad_s(offer: Offer, settings: ControllerSettings) -> float:
    """While decelerating: the engine speed of the lowest ratio from which the CVT, shifting
    at its rate limit, still reaches its launch ratio before the car slows to the speed at
    which the launch ratio turns the input at idle (where it must park in neutral), at the
    present deceleration; 0 while not decelerating."""
    if offer.a_m_s2 >= 0.0 or offer.v_m_s <= 0.0:
        return 0.0
    pt = offer.states.pt
    rate_max_per_s = (pt.max_ratio_rate_per_s if settings.ratio_rate_max_per_s is None
                      else settings.ratio_rate_max_per_s)
    hi = pt.ratio_range(pt.drive_mode)[1]
    w_out = pt.driveline.final_drive_ratio * offer.v_m_s / pt.vehicle.wheel_radius_m
    # below this the launch ratio turns the input too slowly to hold the clutch closed
    w_closed = pt.engine.idle_speed_rad_s + 0.5 * pt.clutch.blend_width_rad_s
    v_park = w_closed * pt.vehicle.wheel_radius_m / (pt.driveline.final_drive_ratio * hi)
    time_left = max(offer.v_m_s - v_park, 0.0) / -offer.a_m_s2
    ratio = hi - DOWNSHIFT_RATE_SHARE * rate_max_per_s * time_left
    return max(ratio, 0.0) * w_out


def overrun_target_rad_s(offer: Offer) -> float:
    """On overrun (the wheels braking), where the engine's fuel cut-off ends at a recovery speed
    (`models.engine`): three blend widths above it, where the fuel is cut, for a controller that
    holds the engine there while the ratio range allows (as production CVT controllers keep the
    cut-off while coasting); 0 where nothing serving is that fast, off overrun, or without one."""
    engine = offer.states.pt.engine
    if engine.fuel_cutoff_recovery_speed_rad_s <= 0.0 or offer.wheel_power_W >= 0.0:
        return 0.0
    target = engine.fuel_cutoff_recovery_speed_rad_s + 3.0 * RECOVERY_BLEND_RAD_S
    fast = offer.full & offer.engaged & (offer.engine_speed_rad_s >= target - 1e-6)
    return target if fast.any() else 0.0


def run_causal(pt: Powertrain, demand: WheelDemand, choose, settings: ControllerSettings = ControllerSettings(),
               st: States | None = None, floors: bool = True, at_limit=None) -> dict:
    """Drive the demand causally: ``choose(offer) -> state index`` at every interval where
    the preview does not decide (`ready_for_next`: the car at its limit, or the engine to
    be spun up free of the wheels). ``floors``: the preview's floors, entry floors and that
    call (False for a policy that plans over the preview itself, `ocp.control.receding`).
    ``at_limit``: a choice function that takes over wherever the preview reads an interval
    the car cannot serve in full (`at_limit_ahead`; e.g. the receding horizon's plan,
    `ocp.control.receding.policy`: which intervals to give up is the optimiser's question);
    None: the preview's own rule there (`ready_for_next`).

    Returns the schedule: ``modes`` (names), ``ratio``, ``engine_speed_rad_s``, ``state`` per
    interval, and ``time_s``. Where ``choose`` returns a state that is not allowed, a
    `ValueError` names the interval (a controller's error, never the car's)."""
    t0 = time.perf_counter()
    st = st or states(pt)
    n = len(demand.dt_s)
    rate_max = pt.max_ratio_rate_per_s if settings.ratio_rate_max_per_s is None else settings.ratio_rate_max_per_s
    neutral = np.array(pt.modes, dtype=object)[st.mode_of] == "neutral"
    engaged = ~neutral
    state = np.empty(n, dtype=np.int64)
    speed = np.empty(n)
    previous, previous_mode, held = st.idle_neutral, pt.modes.index("neutral"), math.inf
    energy_prev = float(kinetic_energy_J(pt.engine.idle_speed_rad_s, pt.engine))
    trend, power_prev, speed_prev = 0.0, 0.0, pt.engine.idle_speed_rad_s
    hi = pt.ratio_range(pt.drive_mode)[1]
    lock = np.array(pt.modes, dtype=object)[st.mode_of] == "lock"
    target_state = np.where(st.drive_of, st.ratio_of, np.where(lock, 1.0, np.nan))  # neutral: on its way
    cvt = hi  # the CVT's state (models.evaluation.cvt_state); before the cycle where the first interval needs it
    for k0 in range(0, n, CHUNK_INTERVALS):
        k1 = min(n, k0 + CHUNK_INTERVALS)
        # the chunk and the intervals its last one's preview reads
        k_end = min(n, max(k1, int(np.searchsorted(demand.t_start_s, demand.t_start_s[k1 - 1] + demand.dt_s[k1 - 1]
                                                   + settings.preview_s))))
        part = demand.take(slice(k0, k_end))
        data = stage_data(pt, st, part)
        chain = preview_intervals(part.t_start_s, part.dt_s, settings.preview_s) if floors else 0
        reach = np.minimum(window_end(part.t_start_s, part.dt_s, settings.preview_s), len(part.dt_s))
        floor, short_first, entry = np.zeros(len(part.dt_s)), np.zeros(len(part.dt_s), dtype=bool), None
        limit = np.zeros(len(part.dt_s), dtype=bool)
        slow = input_speed_rad_s(pt, part.wheel_speed_rad_s, hi) < pt.engine.idle_speed_rad_s * (1 - 1e-12)
        if floors:
            need, short_first = spin_up_need_rad_s(st, data, part, engaged, neutral, rate_max,
                                                   chain=max(chain - 1, 0))
            # the need's CVT state is read from the engine speed, not the history: a margin for that
            need = np.where(need > pt.engine.idle_speed_rad_s + 1e-6, need + NEED_MARGIN_RAD_S, need)
            floor = np.r_[need[1:], 0.0] if chain > 0 else floor
            entry = entry_floors_rad_s(st, data, part, neutral, rate_max,
                                       min(settings.preview_s, settings.min_dwell_s), need)
            if entry is not None:  # per interval and mode: the next interval the mode held cannot serve
                entry, held_fails = entry
                rows = np.where(held_fails, np.arange(len(part.dt_s))[:, None], len(part.dt_s))
                next_fail = np.minimum.accumulate(rows[::-1], axis=0)[::-1]
            if at_limit is not None:
                limit = at_limit_ahead(need, short_first, steady_load(data, part, engaged), part, reach)
        for r in range(k1 - k0):
            k = k0 + r
            dt = float(part.dt_s[r])
            if k == 0:  # before the cycle the CVT is where the first interval needs it
                in_band, step = np.ones(st.size, dtype=bool), np.zeros(st.size)
            else:  # the ratio-rate limit from where the CVT is (neutral: it shifts on towards its launch ratio)
                step = np.where(neutral, 0.0, target_state - cvt)
                in_band = np.abs(step) <= rate_max * dt + 1e-9
            # the rule only where the rest admits the state (the others are not offered)
            ask = np.flatnonzero(data["ok"][r] & in_band)
            pump = np.zeros(ask.size)
            shifting = st.drive_of[ask]
            if k > 0 and shifting.any():
                pump[shifting] = pump_rate_power_W(pt, pt.drive_mode, step[ask[shifting]] / dt)
            side = engine_side(data, part, r, energy_prev, pump, neutral, ask)
            switching = st.mode_of != previous_mode
            possible = data["ok"][r] & in_band & side["admissible"]
            # the mode cannot serve this interval in full from here: the dwell time never forces a miss
            stuck = not (possible & (side["category"] != rules.SHORT))[st.mode_of == previous_mode].any()
            may_switch = held >= settings.min_dwell_s - 1e-9 or not data["can_go_on"][r, previous_mode] or stuck
            if entry is not None and not may_switch:  # nor a miss the preview reads within the dwell time left
                dwell_end = np.searchsorted(part.t_start_s, part.t_start_s[r] + settings.min_dwell_s - held - 1e-9)
                may_switch = next_fail[r, previous_mode] < dwell_end
            allowed = possible & (~switching | may_switch)
            full = allowed & (side["category"] != rules.SHORT)
            if entry is not None:  # a mode entered must serve what the preview reads within its dwell time
                kept = full & ~(switching & (data["engine_speed_rad_s"][r] < entry[r] - 1e-6))
                full = kept if (kept & engaged).any() else full
            p_w = float(part.wheel_power_W[r])
            rate = max(0.0, (p_w - power_prev) / dt)
            alpha = dt / (settings.trend_time_constant_s + dt) if settings.trend_time_constant_s > 0 else 1.0
            trend = (1 - alpha) * trend + alpha * rate
            offer = Offer(k, st, allowed, full, side["power_short_W"], data["engine_speed_rad_s"][r],
                          data["torque_base_Nm"][r], data["max_torque_Nm"][r], data["fuel_base_kg_s"][r],
                          data["steady_ok"][r], data["held_ok"][r], data["power_short_base_W"][r], engaged,
                          float(part.v_m_s[r]), float(part.a_m_s2[r]), p_w, trend, dt,
                          data["wheel_power_per_Nm"][r], previous, previous_mode, speed_prev, held, float(floor[r]),
                          bool(short_first[r]) and chain > 0, data, part, r, int(reach[r]), bool(slow[r]))
            if limit[r]:  # the car at its limit within the preview: the planner's call
                j = int(at_limit(offer))
            else:  # the preview's call at the car's limit (or the engine spun up free of the wheels), first
                ready = ready_for_next(offer) if floors else None
                j = int(choose(offer)) if ready is None else ready
            if not allowed[j]:
                raise ValueError(f"controller chose state {j} at interval {k} (t = {demand.t_start_s[k]:g} s), "
                                 "which is not allowed there")
            mode = int(st.mode_of[j])
            held = held + dt if mode == previous_mode else dt
            state[k], speed[k] = j, data["engine_speed_rad_s"][r, j]
            previous, previous_mode, speed_prev = j, mode, speed[k]
            cvt = min(hi, (cvt if k > 0 else hi) + rate_max * dt) if neutral[j] else float(target_state[j])
            energy_prev = float(data["energy_J"][r, j])
            power_prev = p_w
    modes = np.array(pt.modes, dtype=object)[st.mode_of[state]]
    return {"modes": modes, "ratio": st.ratio_of[state], "engine_speed_rad_s": speed, "state": state,
            "time_s": time.perf_counter() - t0}


def most_delivered_W(wheel_power_W, max_torque_Nm, torque_base_Nm, wheel_power_per_Nm, pool):
    """The most the states of ``pool`` (last axis) deliver at the wheels held steady: the
    demand plus their engine torque to spare times the wheel power per N m near the demand,
    W (-inf where the pool is empty)."""
    spare = np.where(pool, (max_torque_Nm - torque_base_Nm) * np.maximum(wheel_power_per_Nm, 1e-9), -np.inf)
    return wheel_power_W + spare.max(axis=-1)


def steady_load(data: dict, part: WheelDemand, engaged: np.ndarray) -> np.ndarray:
    """Per interval of stage data: the wheel power demand over the most an engaged state
    delivers held steady at the interval's speed (`most_delivered_W`), -; 0 where nothing
    engaged is admissible (at rest)."""
    most = most_delivered_W(part.wheel_power_W, data["max_torque_Nm"], data["torque_base_Nm"],
                            data["wheel_power_per_Nm"], data["ok"] & engaged[None, :])
    return np.where(np.isfinite(most), part.wheel_power_W / np.maximum(most, 1e-9), 0.0)


def at_limit_ahead(need_rad_s: np.ndarray, short_first: np.ndarray, load: np.ndarray, part: WheelDemand,
                   reach: np.ndarray) -> np.ndarray:
    """Per interval: whether the preview reads (from this interval up to ``reach``, exclusive)
    an interval in traction that no engine speed serves in full, that cannot be served in
    full at a speed that serves the next (`spin_up_need_rad_s`), or whose demand is at least
    ``LIMIT_LOAD`` of what the car delivers held steady (`steady_load`; the need search reads
    the CVT state from the engine speed, not the history, and can miss the limit by a few
    hundred W): the car at its limit."""
    limit = short_first | ((need_rad_s <= 0) & (part.wheel_power_W > 0)) | (load >= LIMIT_LOAD)
    count = np.r_[0, np.cumsum(limit)]
    rows = np.arange(len(part.dt_s))
    return count[np.maximum(reach, rows + 1)] > count[rows]


def ready_for_next(offer: Offer) -> int | None:
    """Where no engaged state that serves the interval in full reaches the preview's floor:
    if the preview finds the interval cannot be served in full at a speed that serves the
    next (``short_first``), the least short engaged state at or above the floor (the fastest
    where none reaches it; ties: the lowest speed); else (or where none is) neutral at the floor where it serves in full
    (braking or at rest: the engine spun up free of the wheels, as the DP does before a
    launch); None otherwise (the policy's own choice)."""
    floor = offer.preview_floor_rad_s
    w = offer.engine_speed_rad_s
    ready = w >= floor - 1e-6
    if floor <= 0 or (offer.full & offer.engaged & ready).any():
        return None
    pool = offer.allowed & offer.engaged
    if offer.short_first and pool.any():
        # the floor is a speed of the search, the states' speeds a grid: where none reaches
        # it, the fastest (nearest it from below)
        pool = pool & ready if (pool & ready).any() else pool & (w >= np.max(w[pool]) - 1e-6)
        short = np.where(pool, offer.power_short_W, np.inf)
        tie = pool & (short <= short.min() + 1e-6)
        return int(np.argmin(np.where(tie, w, np.inf)))
    return nearest(offer, offer.full & ~offer.engaged & ready, floor)


def fallback(offer: Offer, target_rad_s: float) -> int:
    """Where nothing engaged serves the demand in full: neutral where it is allowed in
    full (spinning down as far as the preview's floor lets it), else an engaged state (it
    delivers some of the demand; neutral none) nearest the target (the way back to the demand: climbing costs
    energy now and saves more after), ties to the least short."""
    pool = offer.full
    if pool.any():  # as low as the preview lets it (the lowest where it asks nothing)
        return nearest(offer, pool, offer.preview_floor_rad_s)
    allowed = offer.allowed & offer.engaged if (offer.allowed & offer.engaged).any() else offer.allowed
    if not allowed.any():
        raise ValueError(f"no state is allowed at interval {offer.k}")
    distance = np.where(allowed, np.abs(offer.engine_speed_rad_s - target_rad_s), np.inf)
    tie = allowed & (distance <= distance.min() + 1e-6)
    return int(np.argmin(np.where(tie, offer.power_short_W, np.inf)))
