"""What the preview reads: the engine side of the stage data, the spin-up need passed back
from the end of the preview, the entry floors of a mode, and whether the car is at its limit ahead."""

from __future__ import annotations

import numpy as np

from models import constraints as rules
from models.candidate import pump_rate_power_W
from models.driveline import output_speed_rad_s
from models.engine import kinetic_energy_J
from models.vehicle import WheelDemand
from ocp.candidates import States
from ocp.control.causal.settings import LIMIT_LOAD, MAX_PREVIEW_INTERVALS


def engine_side(
    data: dict,
    part: WheelDemand,
    rows,
    energy_prev_J,
    pump_power_W,
    neutral: np.ndarray,
    columns: np.ndarray | None = None,
    packed: rules.RuleRows | None = None,
) -> dict:
    """`models.constraints.engine_rule` for every state at the intervals ``rows`` of the
    stage data (an index or an index array: then ``[rows, states]``), the engine's kinetic
    energy before them ``energy_prev_J`` (broadcast). ``columns`` (with one interval): only
    these states (``pump_power_W`` theirs), the others inadmissible, short by NaN;
    ``packed``: the stage data's `models.constraints.RuleRows` (the same numbers, packed
    faster)."""
    at = rows if columns is None else (rows, columns)
    given = _rule_given(
        data,
        part,
        at,
        rows if np.ndim(rows) == 0 else np.asarray(rows)[:, None],
        energy_prev_J,
        pump_power_W,
        neutral if columns is None else neutral[columns],
    )
    if columns is None:
        return rules.engine_rule_of(data, at, **given)
    out = rules.engine_rule_of(data, at, **given) if packed is None else packed.rule(rows, columns, **given)
    size = neutral.size
    full = dict(zip(rules.RULE_OUTPUTS, np.full((len(rules.RULE_OUTPUTS), size), np.nan)))  # one block, a row each
    full["category"][:], full["admissible"] = rules.SHORT, np.zeros(size, dtype=bool)
    for name, v in out.items():
        full[name][columns] = v
    return full


def _rule_given(data: dict, part: WheelDemand, at, rows, energy_prev_J, pump_power_W, neutral) -> dict:
    """The engine rule's inputs besides the candidates' at the cells ``at`` of the stage data:
    the history (``energy_prev_J``, ``pump_power_W``), the intervals ``rows`` (shaped to
    broadcast against the cells), the modes' ``neutral``; a solver's tolerance (0)."""
    return dict(
        energy_prev_J=energy_prev_J,
        engine_speed_rad_s=np.maximum(data["engine_speed_rad_s"][at], 1e-9),
        dt_s=part.dt_s[rows],
        pump_power_W=pump_power_W,
        braking=part.wheel_torque_Nm[rows] < 0,
        neutral=neutral,
        wheel_power_demand_W=part.wheel_power_W[rows],
        tolerance_Nm=0.0,
    )


def spin_up_need_rad_s(
    st: States,
    data: dict,
    part: WheelDemand,
    engaged: np.ndarray,
    neutral: np.ndarray,
    rate_max_per_s: float,
    coarse: int = 12,
    levels: int = 5,
    chain: int = 6,
) -> tuple[np.ndarray, np.ndarray]:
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
    grid = np.linspace(e.idle_speed_rad_s, e.max_speed_rad_s, coarse)  # the coarse speeds of the search

    def serves(rows, speed_rad_s, after_rad_s, in_full=True, short=False):
        # the CVT where that engine speed had it (its launch ratio at rest or slipping), shifted at its rate limit
        before = np.clip(speed_rad_s / np.maximum(w_out_before[rows], 1e-9), lo_ratio, hi_ratio)
        step = ratio[None, :] - before[:, None]
        band = np.abs(step) <= rate_max_per_s * part.dt_s[rows, None] + 1e-9
        # the rule only where the rest admits the state (elementwise: the same numbers there)
        i, j = np.nonzero(
            data["ok"][rows]
            & engaged[None, :]
            & band
            & (w[rows] >= np.minimum(after_rad_s, fastest[rows])[:, None] - 1e-6)
        )
        k = rows[i]
        pump = np.where(st.drive_of[j], pump_rate_power_W(pt, pt.drive_mode, step[i, j] / part.dt_s[k]), 0.0)
        given = _rule_given(data, part, (k, j), k, kinetic_energy_J(speed_rad_s, e)[i], pump, neutral[j])
        side = rules.engine_rule_of(data, (k, j), **given)
        kept = side["admissible"] & (side["category"] != rules.SHORT) if in_full else side["admissible"]
        if short:  # the least power short of those, W (inf where none)
            least = np.full(rows.size, np.inf)
            np.minimum.at(least, i[kept], side["power_short_W"][kept])
            return least
        return np.bincount(i[kept], minlength=rows.size) > 0

    alone = _lowest_serving(serves, np.arange(n), np.zeros(n), grid, levels, e.idle_speed_rad_s)  # each by itself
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
        found = _lowest_serving(serves, r, after[r], grid, levels, e.idle_speed_rad_s)
        failed = found <= 0  # nothing serves both in full: this one short, ready for the next
        ready = np.zeros(r.size)
        if failed.any():
            ready[failed] = _least_short_speed(serves, r[failed], after[r[failed]], grid)
        again[chained] = np.where(failed, np.where(ready > 0, ready, alone[r]), found)
        flags[chained] = failed
        need[rows], short_first[rows], used[rows] = again, flags, after[rows]
    return need, short_first


def _lowest_serving(serves, rows, after_rad_s, grid, levels: int, idle_rad_s: float) -> np.ndarray:
    """`spin_up_need_rad_s`'s search per interval of ``rows``: the first speed of the coarse
    ``grid`` from which ``serves`` (too fast may not serve either), refined by ``levels``
    bisections below it; idle where the grid's first serves, 0 where none does."""
    first = np.full(rows.size, -1)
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
    return np.where(first >= 0, np.where(first == 0, idle_rad_s, hi), 0.0)


def _least_short_speed(serves, rows, after_rad_s, grid) -> np.ndarray:
    """The speed of the coarse ``grid`` before each interval of ``rows`` from which its least
    short admissible state is ready for the next (``serves`` asked for the shortfall; 0: none)."""
    short = np.stack([serves(rows, np.full(rows.size, g), after_rad_s, False, True) for g in grid], axis=1)
    best = np.argmin(short + 1e-6 * np.arange(grid.size)[None, :], axis=1)  # ties: the lowest speed
    return np.where(np.isfinite(short.min(axis=1)), grid[best], 0.0)


def entry_floors_rad_s(
    st: States,
    data: dict,
    part: WheelDemand,
    neutral: np.ndarray,
    rate_max_per_s: float,
    window_s: float,
    need_rad_s: np.ndarray,
) -> tuple[np.ndarray, np.ndarray] | None:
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


def most_delivered_W(wheel_power_W, torque_limit_Nm, torque_base_Nm, wheel_power_per_Nm, pool):
    """The most the states of ``pool`` (last axis) deliver at the wheels held steady: the
    demand plus their engine torque to spare up to the engine rule's limit (the engine's
    full load, or less where the CVT's rating binds) times the wheel power per N m near the
    demand, W (-inf where the pool is empty)."""
    spare = np.where(pool, (torque_limit_Nm - torque_base_Nm) * np.maximum(wheel_power_per_Nm, 1e-9), -np.inf)
    return wheel_power_W + spare.max(axis=-1)


def steady_load(data: dict, part: WheelDemand, engaged: np.ndarray) -> np.ndarray:
    """Per interval of stage data: the wheel power demand over the most an engaged state
    delivers held steady at the interval's speed (`most_delivered_W`), -; 0 where nothing
    engaged is admissible (at rest)."""
    most = most_delivered_W(
        part.wheel_power_W,
        data["torque_limit_Nm"],
        data["torque_base_Nm"],
        data["wheel_power_per_Nm"],
        data["ok"] & engaged[None, :],
    )
    return np.where(np.isfinite(most), part.wheel_power_W / np.maximum(most, 1e-9), 0.0)


def at_limit_ahead(
    need_rad_s: np.ndarray, short_first: np.ndarray, load: np.ndarray, part: WheelDemand, reach: np.ndarray
) -> np.ndarray:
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
