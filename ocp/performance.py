"""What a layout can do in a vehicle: the largest wheel force at each speed, the launch,
the top speed and the gradeability, and the minimum times of 0-100 and 80-120 km/h as
optimal-control problems, all on the chain's one constraint set (`models.powertrain.point`).

* **Tractive effort** (:func:`max_wheel_force`): at a vehicle speed, held steady (no
  engine inertia, no ratio change), the largest wheel torque a mode delivers over its CVT
  ratio, engine speed (the launch clutch may slip) and CVT torque unknown, every
  constraint of the interval holding (engine full load and speed window, the CVT's rated
  torque, clutch rules). An NLP per speed, warm-started along the speeds and restarted
  from a few guesses; the best is kept.
* **Minimum time** (:func:`min_time`): from a speed and a state of the chain to a target
  speed as fast as the car can. The speeds at N+1 instants and the duration of each phase
  are decisions; over each interval the quasi-static step of `models.vehicle` gives the
  wheel demand (the mean speed, the difference quotient, so the inertia work is the change
  of kinetic energy), and `point` must deliver it in full: the CVT ratio, the engine speed
  (the clutch slipping or not), the CVT torque unknown are free per interval; the engine's
  inertia (its speed from interval to interval), the ratio-rate limit and the pump are in
  the chain. The mode is free by enumeration: each sequence of phases the layout allows
  (its drive mode; the drive mode, then the lock) is solved, the fastest kept.

The minimum times are checked against a forward simulation of their controls
(`models.forward`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from models import driveline, vehicle as road
from models.errors import ModelInputError
from models.powertrain import DRIVE_MODES, Powertrain, point
from models.units import M_S_PER_KMH
from ocp.delivery import bounded

__all__ = ["max_wheel_force", "tractive_effort", "TractiveEffort", "top_speed_m_s", "max_grade", "min_time",
           "MinTime", "GRADES_PERCENT"]

#: nominal sizes of the decisions
_SPEED_RAD_S, _TORQUE_NM, _WHEEL_NM = 200.0, 50.0, 1000.0
#: the grades of the road-load lines of the tractive-effort diagram, %
GRADES_PERCENT = (0.0, 5.0, 10.0, 20.0)
_IPOPT = {"print_level": 0, "sb": "yes", "tol": 1e-9, "max_iter": 500}
#: the last interval of a minimum time's first phase over its first (`_grid`)
LAUNCH_GRID_GROWTH = 30.0


def _engaged_modes(pt: Powertrain) -> list[str]:
    return [m for m in pt.modes if m != "neutral"]


class _ForceProblem:
    """The steady largest-wheel-torque NLP of one mode, built once, solved per speed."""

    def __init__(self, pt: Powertrain, mode: str):
        self.pt, self.mode = pt, mode
        opti = ca.Opti()
        self.w_w = opti.parameter()
        self.r, self.w, self.t, self.f = (opti.variable() for _ in range(4))
        lo, hi = pt.ratio_range(mode)
        ratio = 1.0 if mode == "lock" else self.r
        w_e = self.w * _SPEED_RAD_S
        q = point(pt, mode, self.w_w, self.f * _WHEEL_NM, ratio, self.t * _TORQUE_NM, 0.0, w_e, 1.0, 0.0, w_e)
        for name, b in q.constraints.items():
            if name != "ratio_rate":
                bounded(opti, b.expression, b.lower, b.upper)
        if mode in DRIVE_MODES:
            opti.subject_to(opti.bounded(lo, self.r, hi))
        else:
            opti.subject_to(self.r == 1.0)
        opti.subject_to(self.f >= 0.0)
        opti.minimize(-self.f)
        opti.solver("ipopt", {"print_time": False}, _IPOPT)
        self.opti, self.range = opti, (lo, hi)

    def solve(self, wheel_speed_rad_s: float, guesses) -> dict | None:
        """The best of the solves from ``guesses`` (ratio, engine speed rad/s), or None."""
        best = None
        self.opti.set_value(self.w_w, wheel_speed_rad_s)
        for ratio, w_e in guesses:
            self.opti.set_initial(self.r, ratio)
            self.opti.set_initial(self.w, w_e / _SPEED_RAD_S)
            self.opti.set_initial(self.t, 20.0 / _TORQUE_NM)
            self.opti.set_initial(self.f, 0.5)
            try:
                sol = self.opti.solve()
            except RuntimeError:
                continue
            result = {"wheel_torque_Nm": float(sol.value(self.f)) * _WHEEL_NM, "ratio": float(sol.value(self.r)),
                      "engine_speed_rad_s": float(sol.value(self.w)) * _SPEED_RAD_S}
            if best is None or result["wheel_torque_Nm"] > best["wheel_torque_Nm"]:
                best = result
        return best


def _guesses(pt: Powertrain, mode: str, wheel_speed_rad_s: float, previous: dict | None):
    """Starts for the force NLP: the previous speed's optimum, then the mode's ratio
    extremes with the engine at its input speed (or its speed of peak torque, if higher)."""
    lo, hi = pt.ratio_range(mode)
    e = pt.engine
    out = [] if previous is None else [(previous["ratio"], previous["engine_speed_rad_s"])]
    for ratio in (hi, 0.5 * (lo + hi), lo):
        w_in = ratio * driveline.output_speed_rad_s(wheel_speed_rad_s, pt.driveline)
        w_e = min(max(w_in * 1.02 + 1.0, e.full_load_peak_speed_rad_s), e.max_speed_rad_s * 0.999)
        if w_in < e.max_speed_rad_s:
            out.append((ratio, max(w_e, w_in + 1.0)))
    return out


def max_wheel_force(pt: Powertrain, mode: str, v_m_s) -> dict:
    """The largest steady wheel force of ``mode`` at each speed of ``v_m_s`` (module
    docstring): arrays ``v_m_s``, ``wheel_force_N`` (NaN where the mode cannot run at that
    speed: the engine above its maximum speed at the smallest ratio), ``ratio``,
    ``engine_speed_rad_s``."""
    if mode not in _engaged_modes(pt):
        raise ModelInputError(f"max_wheel_force: {pt.layout} has no engaged mode {mode!r}; "
                              f"its engaged modes: {', '.join(_engaged_modes(pt))}")
    v = np.atleast_1d(np.asarray(v_m_s, dtype=float))
    problem = _ForceProblem(pt, mode)
    radius = pt.vehicle.wheel_radius_m
    out = {k: np.full(v.size, np.nan) for k in ("wheel_force_N", "ratio", "engine_speed_rad_s")}
    previous = None
    for i in np.argsort(v):
        w_w = float(v[i]) / radius
        best = problem.solve(w_w, _guesses(pt, mode, w_w, previous))
        if best is not None:
            out["wheel_force_N"][i] = best["wheel_torque_Nm"] / radius
            out["ratio"][i], out["engine_speed_rad_s"][i] = best["ratio"], best["engine_speed_rad_s"]
        previous = best
    return {"v_m_s": v, **out}


def road_load_N(v_m_s, grade_percent: float, pt: Powertrain):
    """Steady road load (no acceleration) at a grade, N (`models.vehicle`); moving (v > 0)."""
    v = np.maximum(np.asarray(v_m_s, dtype=float), 1e-9)
    grade = math.atan(grade_percent / 100.0)
    return np.asarray(road.road_load_force_N(v, 0.0 * v, grade + 0.0 * v, pt.vehicle), dtype=float)


@dataclass(frozen=True)
class TractiveEffort:
    """The tractive-effort diagram of a layout: per engaged mode, the largest steady wheel
    force over the speeds (`max_wheel_force`), and its envelope over the modes."""

    layout: str
    v_m_s: np.ndarray
    by_mode: dict
    envelope_N: np.ndarray

    def power_max_W(self) -> float:
        return float(np.nanmax(self.envelope_N * self.v_m_s))


def tractive_effort(pt: Powertrain, v_m_s) -> TractiveEffort:
    by_mode = {m: max_wheel_force(pt, m, v_m_s) for m in _engaged_modes(pt)}
    stack = np.vstack([np.where(np.isnan(b["wheel_force_N"]), -np.inf, b["wheel_force_N"]) for b in by_mode.values()])
    envelope = stack.max(axis=0)
    return TractiveEffort(pt.layout, np.asarray(v_m_s, dtype=float), by_mode,
                          np.where(np.isfinite(envelope), envelope, np.nan))


def _best_force_N(pt: Powertrain, v_m_s: float) -> float:
    forces = [max_wheel_force(pt, m, [v_m_s])["wheel_force_N"][0] for m in _engaged_modes(pt)]
    forces = [f for f in forces if np.isfinite(f)]
    return max(forces) if forces else -math.inf


def top_speed_m_s(pt: Powertrain, effort: TractiveEffort) -> float:
    """The highest speed at which the largest wheel force meets the level road load:
    bracketed on the diagram's speeds, then bisected on `max_wheel_force` to 0.01 km/h."""
    surplus = effort.envelope_N - road_load_N(effort.v_m_s, 0.0, pt)
    ok = np.flatnonzero(np.nan_to_num(surplus, nan=-1.0) >= 0.0)
    if ok.size == 0:
        raise ModelInputError(f"{pt.layout}: the car cannot hold any speed of the diagram on a level road")
    i = int(ok[-1])
    if i == effort.v_m_s.size - 1:
        raise ModelInputError(f"{pt.layout}: still accelerating at {effort.v_m_s[-1] / M_S_PER_KMH:.0f} km/h, the "
                              "diagram's last speed; extend the speeds")
    a, b = float(effort.v_m_s[i]), float(effort.v_m_s[i + 1])
    while b - a > 0.01 * M_S_PER_KMH:
        m = 0.5 * (a + b)
        if _best_force_N(pt, m) >= float(road_load_N(m, 0.0, pt)):
            a = m
        else:
            b = m
    return a


def max_grade(pt: Powertrain, v_m_s: float) -> float:
    """The steepest grade the car climbs steadily at ``v_m_s``, % (bisection on the grade
    with the largest wheel force at that speed)."""
    force = _best_force_N(pt, v_m_s)
    if not force >= float(road_load_N(v_m_s, 0.0, pt)):
        return 0.0
    a, b = 0.0, 100.0
    while b - a > 1e-3:
        m = 0.5 * (a + b)
        a, b = (m, b) if force >= float(road_load_N(v_m_s, m, pt)) else (a, m)
    return a


# --- minimum time ---------------------------------------------------------------------

@dataclass(frozen=True)
class MinTime:
    """A minimum-time solution: the instants ``t_s`` and speeds ``v_m_s`` (N+1), the
    controls and the chain's numbers per interval (N), the phases' modes, IPOPT's status."""

    layout: str
    time_s: float
    t_s: np.ndarray
    v_m_s: np.ndarray
    modes: np.ndarray
    ratio: np.ndarray
    engine_speed_rad_s: np.ndarray
    engine_torque_Nm: np.ndarray
    clutch_torque_Nm: np.ndarray
    slip_rad_s: np.ndarray
    cvt_torque_in_Nm: np.ndarray
    sequence: tuple
    success: bool
    status: str
    start: dict


def sequences(pt: Powertrain) -> list[tuple[str, ...]]:
    """The phase sequences a minimum time enumerates: the drive mode alone, and where the
    layout locks, the drive mode then the lock."""
    out = [(pt.drive_mode,)]
    if "lock" in pt.modes:
        out.append((pt.drive_mode, "lock"))
    return out


def _interval_guess(pt: Powertrain, mode: str, v_mean: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ratio and engine speed of the steady largest force at each speed (the start)."""
    best = max_wheel_force(pt, mode, v_mean)
    lo, hi = pt.ratio_range(mode)
    r = np.nan_to_num(best["ratio"], nan=lo)
    w = np.nan_to_num(best["engine_speed_rad_s"], nan=pt.engine.max_speed_rad_s * 0.99)
    return r, w


def _speed_guess(pt: Powertrain, v_start: float, v_end: float, effort: TractiveEffort):
    """The speed over time from the steady envelope (no inertia, `TractiveEffort`): the
    times ``m_eq dv / (F - F_road)`` summed over small speed steps. Returns (times, speeds)."""
    v = np.linspace(v_start, v_end, 401)
    mid = 0.5 * (v[1:] + v[:-1])
    force = np.interp(mid, effort.v_m_s, np.nan_to_num(effort.envelope_N, nan=0.0))
    surplus = np.maximum(force - road_load_N(mid, 0.0, pt), 0.05 * np.maximum(force, 1.0))
    t = np.concatenate([[0.0], np.cumsum(pt.vehicle.equivalent_mass_kg * np.diff(v) / surplus)])
    return t, v


def min_time(pt: Powertrain, v_start_m_s: float, v_end_m_s: float, intervals: int = 100,
             start: dict | None = None, sequence: tuple[str, ...] | None = None,
             effort: TractiveEffort | None = None) -> MinTime:
    """The minimum time from ``v_start_m_s`` to ``v_end_m_s`` (module docstring) over
    ``intervals`` intervals. ``start``: the chain's state before the first interval,
    ``engine_speed_rad_s`` and ``ratio`` (the CVT state; default: at rest with the engine
    at idle and the CVT at its launch ratio). ``sequence``: one phase sequence (default:
    each of `sequences`, the fastest kept)."""
    if not (math.isfinite(v_start_m_s) and math.isfinite(v_end_m_s) and 0.0 <= v_start_m_s < v_end_m_s):
        raise ModelInputError(f"min_time: need 0 <= v_start < v_end, got {v_start_m_s!r}, {v_end_m_s!r} m/s")
    if not (isinstance(intervals, int) and intervals >= 4):
        raise ModelInputError(f"min_time: intervals must be an integer >= 4, got {intervals!r}")
    start = dict(start or {"engine_speed_rad_s": pt.engine.idle_speed_rad_s,
                            "ratio": pt.ratio_range(pt.drive_mode)[1]})
    effort = effort or tractive_effort(pt, np.linspace(0.0, v_end_m_s * 1.05, 43))
    if sequence is None:
        solved = [min_time(pt, v_start_m_s, v_end_m_s, intervals, start, s, effort) for s in sequences(pt)]
        good = [s for s in solved if s.success] or solved
        return min(good, key=lambda s: s.time_s)
    return _solve_min_time(pt, v_start_m_s, v_end_m_s, intervals, start, tuple(sequence), effort)


def _grid(count: int, growth: float) -> np.ndarray:
    """Fractions of a phase's duration per interval, growing linearly by ``growth`` from
    the first to the last (the engine's spin-up at a launch wants short first steps: the
    quasi-static step holds one engine speed per interval)."""
    f = 1.0 + (growth - 1.0) * np.arange(count) / max(count - 1, 1)
    return f / f.sum()


def _solve_min_time(pt, v_start, v_end, n, start, sequence, effort) -> MinTime:
    radius = pt.vehicle.wheel_radius_m
    lo, hi = pt.ratio_range(pt.drive_mode)
    t_path, v_path = _speed_guess(pt, v_start, v_end, effort)
    # phases: the drive mode over the first part of the speeds, the lock over the rest
    # (start: the lock from where its steady force beats the drive mode's)
    counts = [n] if len(sequence) == 1 else [n - n // 3, n // 3]
    modes = np.concatenate([[m] * c for m, c in zip(sequence, counts)])
    opti = ca.Opti()
    v = opti.variable(n + 1)
    durations = opti.variable(len(sequence))
    r, w, t = opti.variable(n), opti.variable(n), opti.variable(n)
    opti.subject_to(v[0] == v_start)
    opti.subject_to(v[n] == v_end)
    opti.subject_to(v[1:] - v[:-1] >= 0.0)
    for p, c in enumerate(counts):
        opti.subject_to(durations[p] >= 0.01 * c)
    r_prev, w_prev = float(start["ratio"]), float(start["engine_speed_rad_s"])
    fields = {k: [] for k in ("engine_torque_Nm", "clutch_torque_Nm", "slip_rad_s")}
    fractions = [_grid(c, LAUNCH_GRID_GROWTH if p == 0 else 1.0) for p, c in enumerate(counts)]
    k = 0
    for p, c in enumerate(counts):
        for i in range(c):
            dt = durations[p] * fractions[p][i]
            mode = str(modes[k])
            v_mean, accel = 0.5 * (v[k] + v[k + 1]), (v[k + 1] - v[k]) / dt
            wheel_torque = road.road_load_force_N(v_mean, accel, 0.0, pt.vehicle) * radius
            ratio = 1.0 if mode == "lock" else r[k]
            if mode == "lock":
                opti.subject_to(r[k] == 1.0)
            else:
                opti.subject_to(opti.bounded(lo, r[k], hi))
            w_e = w[k] * _SPEED_RAD_S
            q = point(pt, mode, v_mean / radius, wheel_torque, ratio, t[k] * _TORQUE_NM, 0.0, w_prev, dt,
                      (ratio - r_prev) / dt, w_e)
            for b in q.constraints.values():
                bounded(opti, b.expression, b.lower, b.upper)
            fields["engine_torque_Nm"].append(q.engine_torque_Nm)
            fields["slip_rad_s"].append(q.slip_speed_rad_s)
            fields["clutch_torque_Nm"].append(q.clutch_torque_Nm)
            r_prev, w_prev = ratio, w_e
            k += 1
    opti.minimize(ca.sum1(durations))
    # the start: the steady envelope's speeds over time, the phases split as `counts`
    t_guess = float(t_path[-1])
    shares = np.array(counts, dtype=float) / n
    dt_guess = np.concatenate([t_guess * shares[p] * fractions[p] for p in range(len(counts))])
    v_guess = np.interp(np.concatenate([[0.0], np.cumsum(dt_guess)]), t_path, v_path)
    mid = 0.5 * (v_guess[1:] + v_guess[:-1])
    r0 = np.empty(n)
    w0 = np.empty(n)
    k = 0
    for mode, c in zip(sequence, counts):
        rr, ww = _interval_guess(pt, mode, mid[k:k + c])
        r0[k:k + c], w0[k:k + c] = rr, ww
        k += c
    opti.set_initial(v, v_guess)
    opti.set_initial(durations, t_guess * shares)
    opti.set_initial(r, r0)
    opti.set_initial(w, w0 / _SPEED_RAD_S)
    opti.set_initial(t, np.full(n, 30.0 / _TORQUE_NM))
    opti.solver("ipopt", {"print_time": False}, {**_IPOPT, "max_iter": 3000, "tol": 1e-8})
    try:
        sol = opti.solve()
        value, success = sol.value, True
        status = sol.stats()["return_status"]
    except RuntimeError:
        value, success = opti.debug.value, False
        status = opti.debug.stats()["return_status"]
    dts = np.concatenate([float(value(durations[p])) * fractions[p] for p in range(len(counts))])
    t_s = np.concatenate([[0.0], np.cumsum(dts)])
    ratio = np.asarray(value(r), dtype=float).ravel()
    numbers = {key: np.array([float(value(x)) for x in xs]) for key, xs in fields.items()}
    return MinTime(pt.layout, float(t_s[-1]), t_s, np.asarray(value(v), dtype=float).ravel(), modes, ratio,
                   np.asarray(value(w), dtype=float).ravel() * _SPEED_RAD_S, numbers["engine_torque_Nm"],
                   numbers["clutch_torque_Nm"], numbers["slip_rad_s"],
                   np.asarray(value(t), dtype=float).ravel() * _TORQUE_NM, sequence, success, status, start)
