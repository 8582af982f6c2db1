"""Checking the samples of a log once read: order, repeated stamps, speed, grade, acceleration.

    samples, notes = checked(samples, where, sort=False, max_accel_m_s2=6.0)

Loggers repeat a sample when the bus is slow (an OBD logger's held value): rows that repeat
a time stamp are merged into one, the mean of their values, with a note saying how many.
A time that goes back is refused with its line, unless ``sort`` (then the rows are put in
time order, stably, with a note). Then: no negative speed, no grade of 90 degrees or more
nor one steeper than any road (`drive_cycles.altitude.MAX_ROAD_GRADE`, as a grade derived from
the altitude), and the mean |dv/dt| over every span of at least `ACCEL_SPAN_S` within ``max_accel_m_s2``.
Every refusal is a `CycleError` naming the file and the line (or the sample).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from drive_cycles.altitude import MAX_ROAD_GRADE
from drive_cycles.errors import CycleError

#: Default limit on |dv/dt|; the steepest regulatory trace (US06) stays below 4 m/s^2.
MAX_ACCEL_M_S2 = 6.0
#: the limit bounds the mean acceleration over spans of at least this length (s): on a
#: 10 Hz log speed noise alone makes dv/dt between neighbours exceed any physical limit
#: (0.3 km/h of noise: about 1.2 m/s^2 rms), over 1 s it adds about 0.1 m/s^2; at 1 Hz
#: and coarser the span is the step between neighbours
ACCEL_SPAN_S = 1.0
#: how file lines are counted in the messages
LINE_NOTE = "(line numbers 1-based from the top of the file, as a text editor shows them)"


@dataclass(frozen=True)
class Samples:
    """A log's samples in SI units, in file order; ``lines``: the file line of each (None
    for a binary log); ``headers``: quantity -> (column number, header), for messages."""

    t_s: np.ndarray
    v_m_s: np.ndarray
    grade_rad: np.ndarray
    altitude_m: np.ndarray | None = None
    lines: list[int] | None = None
    headers: dict | None = None

    def at(self, k: int, quantity: str | None = None) -> str:
        """Where sample ``k`` is: ``line 12, column 'v_kmh'`` or ``sample 12 (t = 11 s)``."""
        if self.lines is None:
            return f"sample {k + 1} (t = {self.t_s[k]:.15g} s)"
        column = ""
        if quantity and self.headers and quantity in self.headers:
            number, header = self.headers[quantity]
            column = f", column {number} ({header!r})"
        return f"line {self.lines[k]}{column}"

    def take(self, index: np.ndarray) -> "Samples":
        lines = None if self.lines is None else [self.lines[k] for k in index]
        altitude = None if self.altitude_m is None else self.altitude_m[index]
        return replace(
            self,
            t_s=self.t_s[index],
            v_m_s=self.v_m_s[index],
            grade_rad=self.grade_rad[index],
            altitude_m=altitude,
            lines=lines,
        )


def _in_time_order(s: Samples, where: str, sort: bool, notes: list[str]) -> Samples:
    back = np.flatnonzero(np.diff(s.t_s) < 0)
    if not back.size:
        return s
    if not sort:
        k = back[0] + 1
        raise CycleError(
            f"{where}: {s.at(k, 'time')}: time {s.t_s[k]:.15g} s is before the previous sample's "
            f"{s.t_s[k - 1]:.15g} s ({s.at(k - 1)}); sort the rows by time (--sort; in Python sort=True) "
            f"if the log is out of order, or convert local-time stamps to UTC {LINE_NOTE}"
        )
    order = np.argsort(s.t_s, kind="stable")
    notes.append(
        f"{back.size} sample(s) went back in time (the first at {s.at(back[0] + 1)}): the rows were "
        "sorted by time (--sort)"
    )
    return s.take(order)


def _merged(s: Samples, notes: list[str]) -> Samples:
    """Rows of one time stamp as one sample: the mean of their values, the first's line."""
    new = np.concatenate(([True], np.diff(s.t_s) > 0))
    if new.all():
        return s
    group = np.cumsum(new) - 1
    count = np.bincount(group)
    first = np.flatnonzero(new)

    def mean(x):
        return None if x is None else np.bincount(group, weights=x) / count

    repeated = int(len(s.t_s) - first.size)
    notes.append(
        f"{repeated} row(s) repeated the time stamp of the row before (the first at "
        f"{s.at(int(np.flatnonzero(~new)[0]))}): merged, {len(s.t_s)} rows into {first.size} samples, each "
        "the mean of its stamp's rows"
    )
    lines = None if s.lines is None else [s.lines[k] for k in first]
    return replace(
        s,
        t_s=s.t_s[first],
        v_m_s=mean(s.v_m_s),
        grade_rad=mean(s.grade_rad),
        altitude_m=mean(s.altitude_m),
        lines=lines,
    )


def checked(
    s: Samples, where: str, sort: bool = False, max_accel_m_s2: float = MAX_ACCEL_M_S2
) -> tuple[Samples, list[str]]:
    """The samples in time order, repeated stamps merged, checked (module docstring); and
    the notes on what was merged or sorted."""
    if (
        isinstance(max_accel_m_s2, bool)
        or not isinstance(max_accel_m_s2, (int, float))
        or not 0 < max_accel_m_s2 < math.inf
    ):
        raise CycleError(f"{where}: max_accel_m_s2 must be a positive number, got {max_accel_m_s2!r}")
    notes: list[str] = []
    negative = np.flatnonzero(s.v_m_s < 0)
    if negative.size:
        k = negative[0]
        raise CycleError(f"{where}: {s.at(k, 'speed')}: negative speed {s.v_m_s[k]:.6g} m/s {LINE_NOTE}")
    steep = np.flatnonzero(np.abs(s.grade_rad) >= math.pi / 2)
    if steep.size:
        k = steep[0]
        raise CycleError(
            f"{where}: {s.at(k, 'grade')}: grade {s.grade_rad[k]:.6g} rad is 90 degrees or more {LINE_NOTE}"
        )
    steep = np.flatnonzero(np.abs(np.tan(s.grade_rad)) > MAX_ROAD_GRADE)
    if steep.size:  # as a grade derived from altitude is refused (drive_cycles.altitude)
        k = steep[0]
        raise CycleError(
            f"{where}: {s.at(k, 'grade')}: grade {100 * math.tan(s.grade_rad[k]):.4g} % ({s.grade_rad[k]:.6g} rad) "
            f"is steeper than any road ({100 * MAX_ROAD_GRADE:.0f} %): check the column's unit (a percentage "
            f"in a fraction or radian column?) {LINE_NOTE}"
        )
    s = _merged(_in_time_order(s, where, sort, notes), notes)
    if len(s.t_s) < 2:
        raise CycleError(
            f"{where}: one sample only (every row at t = {s.t_s[0]:.15g} s); a cycle needs at least two {LINE_NOTE}"
        )
    t, v = s.t_s, s.v_m_s
    start = np.maximum(np.searchsorted(t, t - ACCEL_SPAN_S, side="right") - 1, 0)  # >= 1 s before, or the first
    span = np.maximum(t - t[start], ACCEL_SPAN_S)
    steep = np.flatnonzero(np.abs(v - v[start]) > max_accel_m_s2 * span)
    if steep.size:
        k, j = steep[0], start[steep[0]]
        accel = (v[k] - v[j]) / span[k]
        raise CycleError(
            f"{where}: {s.at(k, 'speed')}: acceleration {accel:.3g} m/s^2 from {s.at(j)} (the mean over "
            f"{span[k]:.3g} s) exceeds the limit of {max_accel_m_s2:g} m/s^2 (argument max_accel_m_s2, "
            f"checked over spans of at least {ACCEL_SPAN_S:g} s) {LINE_NOTE}"
        )
    return s, notes
