"""Dynamic programming over (mode, ratio): the global reference for the NLP.

State: clutch mode m, CVT ratio on a grid (0.01 by default), and the time spent in the
mode (up to the minimum dwell time; a mode that cannot go on may be left earlier, as in
the rounding). Where no state can be reached within the ratio-rate limit, the engine's
torque reserve and the dwell time (a trace the car cannot follow), that interval is
reached without them and listed in ``relaxed_intervals``. The ratio is the CVT's state in every mode, as in
the NLP: `lock` admits only ratio 1, `neutral` carries the ratio without using it. Moves
between intervals respect the ratio-rate limit; a mode switch costs `mode_switch_cost_g`
and is allowed only after the dwell time.

Stage costs are the steady fuel of every candidate, from `models.powertrain.
evaluate_candidates` (the same model functions as the NLP, solved by Newton). The two
terms that couple intervals, engine inertia and the pump's ratio-rate power, are charged
at each candidate's marginal fuel per engine power (exact for an engine whose fuel is
affine in power, close for a Willans engine), and the engine must supply them within its
full-load torque and release them only down to its motoring torque. While braking the engine may not be revved up (at fuel cut-off the
marginal fuel is zero and the linearisation would make that look free). The schedule
found is then evaluated exactly (`models.powertrain.evaluate_schedule`, which also
settles the brake share with the actual engine-speed history), so the reported fuel has
no linearisation.
"""
from __future__ import annotations

import functools
import time

import numpy as np

from models.powertrain import Powertrain, evaluate_candidates, fuel_rate_kg_s, pump_torque_change_Nm, ratio_grid
from models.vehicle import WheelDemand
from ocp.settings import OCPSettings

class NoAdmissibleState(ValueError):
    """No mode and ratio can serve interval `interval` (the car cannot follow the trace there)."""

    def __init__(self, interval: int, message: str):
        super().__init__(message)
        self.interval = interval


#: torque step of the marginal-fuel finite difference, N m
_DT_NM = 0.5


def _candidates(pt: Powertrain, demand: WheelDemand, grid: np.ndarray, floors: np.ndarray):
    """Per mode: fuel rate, engine speed, marginal fuel, pump coefficient, one column per state.

    Drive/split states: the ratio grid with the engine at (at least) idle, then the launch
    ratio with the engine held at higher speeds (`floors`: a slipping launch clutch gives
    more torque). Lock and neutral: one candidate, repeated on the common state vector.
    """
    n, g = len(demand.dt_s), grid.size + floors.size
    out = {}
    for mode in pt.modes:
        if mode in ("split", "drive"):
            parts = [evaluate_candidates(pt, demand, mode, ratios=grid),
                     evaluate_candidates(pt, demand, mode, ratios=grid[-1:], engine_speed_floors_rad_s=floors)]
            c = {k: np.concatenate([p[k] for p in parts], axis=1) for k in parts[0]}
        else:
            c = evaluate_candidates(pt, demand, mode)
        cols = {}
        for name in ("fuel_rate_kg_s", "engine_speed_rad_s", "engine_torque_Nm", "cvt_torque_in_Nm",
                     "brake_torque_Nm", "input_speed_rad_s", "max_torque_Nm", "motoring_torque_Nm"):
            v = c[name]
            cols[name] = np.broadcast_to(v, (n, g)).copy() if v.shape[1] == 1 else v
        feasible = np.broadcast_to(c["feasible"], (n, g)).copy()
        state = np.r_[grid, np.full(floors.size, grid[-1])]
        if mode == "lock":
            feasible &= np.isclose(state, 1.0)[None, :] & (np.arange(g) < grid.size)[None, :]
        if mode == "neutral":
            feasible &= (np.arange(g) < grid.size)[None, :]
        w, t = cols["engine_speed_rad_s"], cols["engine_torque_Nm"]
        ok = feasible & np.isfinite(w) & np.isfinite(t)
        marginal = np.zeros((n, g))
        pump = np.zeros((n, g))
        if ok.any():
            f1 = fuel_rate_kg_s(pt, w[ok], t[ok] + _DT_NM)
            marginal[ok] = (f1 - cols["fuel_rate_kg_s"][ok]) / (_DT_NM * w[ok])  # kg/s per W
            pump[ok] = pump_torque_change_Nm(pt, mode, w[ok], 1.0)  # the rate part, at the engine speed
        cols["fuel_rate_kg_s"] = np.where(ok, cols["fuel_rate_kg_s"], np.inf)
        out[mode] = dict(cols, feasible=ok, marginal=marginal, pump=pump)
    return out


def _sweep(stage, lam, w, pump, reserve, reserve_low, speed_next, state, dt, braking, can_go_on, J, rate_max,
           dwell, switch_g, start, w_idle, n_grid, back):  # pragma: no cover (compiled)
    """The DP's forward sweep over all intervals; fills ``back`` (interval, mode, state,
    dwell -> previous mode, state, dwell) and returns (final values: mode x state x dwell,
    relaxed: interval flags, the first interval with no admissible state or -1).

    Per mode, interval and state (arrays mode x interval x state): ``stage`` fuel in g (inf
    where infeasible), ``lam`` marginal fuel in g per W, engine speed ``w``, the pump's
    ratio-rate coefficient ``pump``, the engine's torque reserve above (``reserve``) and
    below (``reserve_low``) its torque, and ``speed_next``: the engine speed the next
    interval starts from. A move from state i to candidate j costs the candidate's stage
    fuel plus its marginal fuel times the coupling energy: engine inertia (from the previous
    engine speed) and pump work of the ratio step. Strict moves respect the ratio-rate band,
    the engine's torque reserve for that energy and, while braking, do not rev the engine
    up; a switch costs ``switch_g`` and comes only after the dwell time, unless the held
    mode cannot go on. Where no strict move reaches any state, the interval is reached
    without those limits and flagged in ``relaxed``. Ties go to the lowest state index.
    Compiled by :func:`_kernel` (numba); plain Python here.
    """
    nm, n, g = stage.shape
    value = np.full((nm, g, dwell), np.inf)
    value[start, :n_grid, dwell - 1] = 0.0  # the engine idles in neutral before the cycle; ratio free
    prev = np.full((nm, g), w_idle)
    relaxed = np.zeros(n, dtype=np.bool_)
    new = np.empty((nm, g, dwell))
    src = np.empty(g, dtype=np.int64)
    cols = np.empty(g, dtype=np.int64)
    for k in range(n):
        step_dt = dt[k]
        band = rate_max * step_dt + 1e-9
        for strict in (True, False):
            new[:] = np.inf
            back[k] = 0
            for m in range(nm):
                nc = 0
                for j in range(g):
                    if stage[m, k, j] < np.inf:
                        cols[nc] = j
                        nc += 1
                if nc == 0:
                    continue
                for mp in range(nm):
                    # (dwell counter before, after, extra g): staying advances the counter (saturating);
                    # a switch resets it, only after the dwell unless the held mode cannot go on
                    if mp == m:
                        d_lo, d_hi, extra = 0, dwell, 0.0
                    elif strict and can_go_on[k, mp]:
                        d_lo, d_hi, extra = dwell - 1, dwell, switch_g
                    else:
                        d_lo, d_hi, extra = 0, dwell, switch_g
                    for d in range(d_lo, d_hi):
                        d_next = min(d + 1, dwell - 1) if mp == m else 0
                        ns = 0  # the reachable source states, in index order
                        for i in range(g):
                            if value[mp, i, d] < np.inf:
                                src[ns] = i
                                ns += 1
                        for c in range(nc):
                            j = cols[c]
                            wj = w[m, k, j]
                            inertia_next = J * wj * wj / (2 * step_dt)
                            pump_power = pump[m, k, j] * wj / step_dt
                            pump_torque = pump[m, k, j] / step_dt
                            st, lm = stage[m, k, j], lam[m, k, j]
                            hi, lo = reserve[m, k, j], -reserve_low[m, k, j]
                            best, best_i = np.inf, -1
                            for q in range(ns):
                                i = src[q]
                                step = abs(state[i] - state[j])
                                inertia = inertia_next - J * prev[mp, i] ** 2 / (2 * step_dt)
                                if strict:
                                    if step > band:
                                        continue
                                    extra_torque = inertia / wj + pump_torque * step
                                    if extra_torque > hi or extra_torque < lo:
                                        continue
                                    if braking[k] and wj > prev[mp, i] + 1.0:
                                        continue
                                total = value[mp, i, d] + (st + lm * (inertia + pump_power * step)) + extra
                                if total < best:
                                    best, best_i = total, i
                            if best_i >= 0 and best < new[m, j, d_next]:
                                new[m, j, d_next] = best
                                back[k, m, j, d_next, 0] = mp
                                back[k, m, j, d_next, 1] = best_i
                                back[k, m, j, d_next, 2] = d
            reached = False
            for m in range(nm):
                for j in range(g):
                    for d in range(dwell):
                        if new[m, j, d] < np.inf:
                            reached = True
            if reached:
                break
            relaxed[k] = True
        if not reached:
            return value, relaxed, k
        value[:] = new
        prev[:] = speed_next[:, k, :]
    return value, relaxed, -1


@functools.cache
def _kernel():
    """`_sweep` compiled by numba (cached on disk), loaded on first use, not at import."""
    import numba

    return numba.njit(cache=True)(_sweep)


def solve_dp(pt: Powertrain, demand: WheelDemand, settings: OCPSettings = OCPSettings(),
             ratio_step: float = 0.01, launch_floor_step_rad_s: float = 10.0) -> dict:
    """The DP optimum: modes, ratios, engine speeds, CVT torques, brake torques per interval."""
    t0 = time.perf_counter()
    grid = ratio_grid(pt, pt.modes[0], ratio_step)
    modes = pt.modes
    rate_max = settings.ratio_rate_max_per_s or pt.transmission(modes[0]).params.pump.max_ratio_rate_per_s
    e = pt.engine
    floors = np.arange(e.idle_speed_rad_s + launch_floor_step_rad_s, e.max_speed_rad_s, launch_floor_step_rad_s)
    cand = _candidates(pt, demand, grid, floors)
    t_candidates = time.perf_counter() - t0
    state = np.r_[grid, np.full(floors.size, grid[-1])]
    n, g, nm = len(demand.dt_s), state.size, len(modes)
    dwell = max(1, int(np.ceil(settings.min_dwell_s / max(float(np.min(demand.dt_s)), 1e-9) - 1e-9)))
    w_idle = pt.engine.idle_speed_rad_s
    dt = demand.dt_s[:, None]
    arrays = {name: np.empty((nm, n, g)) for name in ("stage", "lam", "w", "pump", "reserve", "reserve_low",
                                                       "speed_next")}
    for m, mode in enumerate(modes):
        c = cand[mode]
        arrays["stage"][m] = 1e3 * c["fuel_rate_kg_s"] * dt  # g, inf where infeasible
        arrays["lam"][m] = 1e3 * c["marginal"] * dt  # g per W
        arrays["w"][m] = c["engine_speed_rad_s"]
        arrays["pump"][m] = c["pump"]
        # the engine must also supply its inertia torque within its full-load torque ...
        arrays["reserve"][m] = c["max_torque_Nm"] - c["engine_torque_Nm"]
        # ... and may release its inertia energy only down to its motoring torque, unless
        # friction brakes are on (their share then drops instead)
        braked = (mode != "neutral") & (c["brake_torque_Nm"] > 0)
        arrays["reserve_low"][m] = np.where(braked, np.inf, c["engine_torque_Nm"] - c["motoring_torque_Nm"])
        arrays["speed_next"][m] = np.where(c["feasible"], c["engine_speed_rad_s"], w_idle)
    can_go_on = np.stack([cand[mode]["feasible"].any(axis=1) for mode in modes], axis=1)
    back = np.empty((n, nm, g, dwell, 3), dtype=np.int32)
    value, relaxed_flags, failed = _kernel()(
        arrays["stage"], arrays["lam"], arrays["w"], arrays["pump"], arrays["reserve"], arrays["reserve_low"],
        arrays["speed_next"], state, np.ascontiguousarray(demand.dt_s, dtype=float), demand.wheel_torque_Nm < 0.0,
        can_go_on, float(pt.engine.inertia_kg_m2), float(rate_max), dwell, float(settings.mode_switch_cost_g),
        modes.index("neutral"), float(w_idle), grid.size, back)
    if failed >= 0:
        raise NoAdmissibleState(int(failed), f"dynamic programming: no admissible state at interval {failed} (t = "
                                             f"{demand.t_start_s[failed]:g} s)")
    relaxed = [int(k) for k in np.flatnonzero(relaxed_flags)]  # reachable only without the rate limit, reserve, dwell
    m, i, d = np.unravel_index(int(np.argmin(value)), value.shape)
    best_cost = float(value[m, i, d])
    mode_idx, ratio_idx = np.empty(n, dtype=int), np.empty(n, dtype=int)
    for k in range(n - 1, -1, -1):
        mode_idx[k], ratio_idx[k] = m, i
        m, i, d = back[k, m, i, d]
    pick = lambda name: np.array([cand[modes[mm]][name][k, ii] for k, (mm, ii) in enumerate(zip(mode_idx, ratio_idx))])
    return dict(modes=mode_idx, ratio=state[ratio_idx], engine_speed_rad_s=pick("engine_speed_rad_s"),
                cvt_torque_in_Nm=pick("cvt_torque_in_Nm"), brake_torque_Nm=pick("brake_torque_Nm"),
                cost_g=best_cost, time_s=time.perf_counter() - t0, candidates_time_s=t_candidates,
                ratio_grid_step=ratio_step, dwell_intervals=dwell, relaxed_intervals=relaxed)
