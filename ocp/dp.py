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


def _relax(value, speed_prev, state, cols, stage, lam, w, pump, reserve, reserve_low, dt, J, band, strict, braking,
           sources, mp, new, arg):  # pragma: no cover (compiled)
    """Best moves from the states of mode ``mp`` (``value``: state x dwell) into the feasible
    candidates ``cols`` of one mode (``new``, ``arg``: state x dwell, updated in place).

    A move from ratio state i to candidate j costs the candidate's stage fuel plus its
    marginal fuel ``lam`` times the coupling energy: engine inertia (from the previous
    engine speed) and pump work of the ratio step. Strict moves respect the ratio-rate
    ``band``, the engine's torque reserve for that energy (``reserve``, ``reserve_low``)
    and, while ``braking``, do not rev the engine up. ``sources``: rows (dwell counter
    before, after, extra cost in g). Ties go to the lowest state index. Compiled by
    :func:`_kernel` (numba); plain Python here.
    """
    g = value.shape[0]
    for s in range(sources.shape[0]):
        d, d_next, extra = int(sources[s, 0]), int(sources[s, 1]), sources[s, 2]
        for c in range(cols.size):
            j = cols[c]
            wj = w[c]
            inertia_next = J * wj * wj / (2 * dt)
            pump_power = pump[c] * wj / dt
            pump_torque = pump[c] / dt
            best, best_i = np.inf, -1
            for i in range(g):
                v = value[i, d]
                if not v < np.inf:
                    continue
                step = abs(state[i] - state[j])
                inertia = inertia_next - J * speed_prev[i] ** 2 / (2 * dt)
                if strict:
                    if step > band:
                        continue
                    extra_torque = inertia / wj + pump_torque * step
                    if extra_torque > reserve[c] or extra_torque < -reserve_low[c]:
                        continue
                    if braking and wj > speed_prev[i] + 1.0:
                        continue
                total = v + (stage[c] + lam[c] * (inertia + pump_power * step)) + extra
                if total < best:
                    best, best_i = total, i
            if best_i >= 0 and best < new[j, d_next]:
                new[j, d_next] = best
                arg[j, d_next, 0] = mp
                arg[j, d_next, 1] = best_i
                arg[j, d_next, 2] = d


@functools.cache
def _kernel():
    """`_relax` compiled by numba (cached on disk), loaded on first use, not at import."""
    import numba

    return numba.njit(cache=True)(_relax)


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
    relax = _kernel()
    t_candidates = time.perf_counter() - t0
    state = np.r_[grid, np.full(floors.size, grid[-1])]
    n, g, nm = len(demand.dt_s), state.size, len(modes)
    dwell = max(1, int(np.ceil(settings.min_dwell_s / max(float(np.min(demand.dt_s)), 1e-9) - 1e-9)))
    J = pt.engine.inertia_kg_m2
    switch_g = settings.mode_switch_cost_g
    braking = demand.wheel_torque_Nm < 0.0
    # (dwell counter before, after, extra cost g) of the moves: staying advances the counter
    # (saturating); a switch resets it, only after the dwell time unless the held mode cannot go on
    stay = np.array([(d, min(d + 1, dwell - 1), 0.0) for d in range(dwell)])
    switch_after_dwell = np.array([(dwell - 1, 0, switch_g)], dtype=float)
    switch_any = np.array([(d, 0, switch_g) for d in range(dwell)], dtype=float)
    # value[m, i, d]: best cost (g) to reach mode m, ratio i, d intervals into the mode (capped)
    value = np.full((nm, g, dwell), np.inf)
    w_idle = pt.engine.idle_speed_rad_s
    start = modes.index("neutral")
    value[start, :grid.size, dwell - 1] = 0.0  # the engine idles in neutral before the cycle; ratio free
    speed_prev = np.full((nm, g), w_idle)
    back = np.empty((n, nm, g, dwell, 3), dtype=np.int32)
    relaxed = []  # intervals reachable only without the rate limit, torque reserve and dwell
    for k in range(n):
        dt = demand.dt_s[k]
        can_go_on = [cand[mode]["feasible"][k].any() for mode in modes]
        for strict in (True, False):  # strict: rate limit, torque reserve, dwell; else a trace miss
            new = np.full((nm, g, dwell), np.inf)
            arg = np.zeros((nm, g, dwell, 3), dtype=np.int32)
            for m, mode in enumerate(modes):
                c = cand[mode]
                stage = 1e3 * c["fuel_rate_kg_s"][k] * dt  # g, inf where infeasible
                if not np.isfinite(stage).any():
                    continue
                cols = np.flatnonzero(np.isfinite(stage))  # only the feasible candidates of this mode
                stage = stage[cols]
                lam = 1e3 * c["marginal"][k][cols] * dt  # g per W
                w = c["engine_speed_rad_s"][k][cols]
                pump = c["pump"][k][cols]
                # the engine must also supply its inertia torque within its full-load torque
                reserve = c["max_torque_Nm"][k][cols] - c["engine_torque_Nm"][k][cols]
                # ... and may release its inertia energy only down to its motoring torque, unless
                # friction brakes are on (their share then drops instead)
                braked = (mode != "neutral") & (c["brake_torque_Nm"][k][cols] > 0)
                reserve_low = np.where(braked, np.inf, c["engine_torque_Nm"][k][cols] - c["motoring_torque_Nm"][k][cols])
                for mp in range(nm):
                    sources = stay if mp == m else switch_after_dwell if strict and can_go_on[mp] else switch_any
                    relax(value[mp], speed_prev[mp], state, cols, stage, lam, w, pump, reserve, reserve_low,
                          float(dt), float(J), float(rate_max * dt + 1e-9), strict, bool(braking[k]), sources, mp,
                          new[m], arg[m])
            if np.isfinite(new).any():
                break
            relaxed.append(k)
        value = new
        back[k] = arg
        speed_prev = np.stack([np.where(cand[mode]["feasible"][k], cand[mode]["engine_speed_rad_s"][k], w_idle)
                               for mode in modes])
        if not np.isfinite(value).any():
            raise NoAdmissibleState(k, f"dynamic programming: no admissible state at interval {k} (t = "
                                       f"{demand.t_start_s[k]:g} s)")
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
