"""Logged traces as users have them: a description of the trace, and explicit preprocessing.

    report = describe(cycle)                      # TraceReport: sampling, gaps, noise, stops
    print(report.to_text())
    pieces = prepare(cycle, smooth_s=2.0, resample_s=1.0, gaps="split")

Nothing here changes a trace unless asked. Each preprocessing step is a pure function
that returns a new `DriveCycle` whose ``metadata["preprocessing"]`` list gains one record
(the operation's name and its parameters, e.g. ``{"op": "resample", "dt_s": 1.0}``).
`prepare` applies them in one documented order: gaps first (refuse or split), then
`smooth`, then `resample`. See docs/cycles.md, "Logged traces".
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from drive_cycles.cycle import IDLE_SPEED_M_S, KMH_PER_M_S, DriveCycle
from drive_cycles.errors import CycleError

#: A step longer than this (s) is a time gap: the logger lost the car for a while, and a
#: straight line across it would be made-up data. Loggers sample at 1-10 Hz; the
#: regulatory traces at 1 s.
DEFAULT_MAX_GAP_S = 5.0

#: Steps equal to this relative tolerance count as regular sampling.
REGULAR_RTOL = 1e-6

#: Fewer moving sample triples than this: no estimate of the speed noise.
MIN_NOISE_TRIPLES = 10

#: Consistency factor of the median absolute deviation for Gaussian data, 1/Phi^-1(3/4).
MAD_TO_SIGMA = 1.482602218505602

#: The noise check: the smoothing window (s), and the share of the trace's positive kinetic
#: energy whose removal by that smoothing marks the trace as noisy: above what the shipped
#: 1 Hz cycles lose, below what GPS noise at 10 Hz makes (bench/README.md, "Logged traces").
NOISE_CHECK_WINDOW_S = 2.0
NOISY_PKE_SHARE = 0.25

#: The choices of `prepare(gaps=...)`.
GAP_POLICIES = ("refuse", "split")

#: Metadata keys that stop being true once the samples change or are cut.
_PER_SAMPLE_KEYS = ("file_lines",)
_WHOLE_CYCLE_KEYS = ("phases", "weights", "weighting")


# --- small helpers ------------------------------------------------------------------------
def _where(cycle: DriveCycle) -> str:
    """``cycle 'trip' (file trip.csv)``, for messages."""
    file = cycle.metadata.get("file")
    return f"cycle {cycle.name!r}" + (f" (file {file})" if file else "")


def _positive(value, what: str, cycle: DriveCycle) -> float:
    """`value` as a positive finite float, or `CycleError` naming `what`."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not (math.isfinite(number) and number > 0):
        raise CycleError(f"{_where(cycle)}: {what} must be a positive number of seconds, got {value!r}")
    return number


def _line(cycle: DriveCycle, index: int) -> int | None:
    """The file line of sample `index`, if the cycle was read from a file and not resampled."""
    lines = cycle.metadata.get("file_lines")
    return int(lines[index]) if lines is not None and len(lines) == len(cycle.t_s) else None


def _with_record(metadata: dict, record: dict, *, drop=()) -> dict:
    """`metadata` with `record` appended to its ``preprocessing`` list and the keys `drop` removed."""
    kept = {k: v for k, v in metadata.items() if k not in drop}
    return {**kept, "preprocessing": [*metadata.get("preprocessing", []), record]}


def _seconds(value: float) -> str:
    return f"{value:.15g}"


# --- the trace report ---------------------------------------------------------------------
@dataclass(frozen=True)
class TimeGap:
    """A step longer than the gap threshold: from `start_s` for `length_s` seconds.

    `start_line` and `end_line` are the file lines of the samples on either side, when
    the cycle was read from a file (``None`` otherwise)."""

    start_s: float
    length_s: float
    start_line: int | None = None
    end_line: int | None = None

    def describe(self) -> str:
        lines = f" (lines {self.start_line}-{self.end_line})" if self.start_line is not None else ""
        return f"{self.length_s:g} s from t = {_seconds(self.start_s)} s{lines}"


@dataclass(frozen=True)
class TraceReport:
    """What a trace is like, before anything is done to it (`describe`). SI units."""

    name: str
    file: str | None
    samples: int
    duration_s: float
    median_step_s: float
    min_step_s: float
    max_step_s: float
    #: All steps equal to `REGULAR_RTOL` relative.
    regular_sampling: bool
    #: Steps longer than this are listed in `gaps`.
    max_gap_s: float
    gaps: tuple[TimeGap, ...]
    #: Robust estimate of the white-noise standard deviation of the speed (`speed_noise_m_s`);
    #: None when fewer than `MIN_NOISE_TRIPLES` moving sample triples exist.
    speed_noise_m_s: float | None
    #: The number of moving sample triples the noise estimate rests on.
    noise_triples: int
    #: Time spanned by the idle samples (below `IDLE_SPEED_M_S`) before the car first moves,
    #: and after it last moves.
    leading_stop_s: float
    trailing_stop_s: float
    #: The largest |dv/dt| between consecutive samples.
    max_abs_acceleration_m_s2: float
    #: The share of the positive kinetic energy that smoothing over `NOISE_CHECK_WINDOW_S`
    #: removes (`smoothing_pke_share`): at `NOISY_PKE_SHARE` or more the trace asks the car
    #: to follow its speed noise.
    smoothing_pke_share: float

    @property
    def noisy(self) -> bool:
        return self.smoothing_pke_share >= NOISY_PKE_SHARE

    def to_dict(self) -> dict:
        """The report as plain JSON-ready types (gaps as a list of dicts)."""
        return dataclasses.asdict(self)

    def to_text(self) -> str:
        """The report in words, one fact per line."""
        source = f" (file {self.file})" if self.file else ""
        if self.regular_sampling:
            sampling = f"regular, every {self.median_step_s:g} s ({1 / self.median_step_s:g} Hz)"
        else:
            sampling = (f"irregular, steps median {self.median_step_s:g} s, min {self.min_step_s:g} s, "
                        f"max {self.max_step_s:g} s")
        if self.gaps:
            shown = "; ".join(gap.describe() for gap in self.gaps[:5])
            more = f"; and {len(self.gaps) - 5} more" if len(self.gaps) > 5 else ""
            gaps = f"{len(self.gaps)}: {shown}{more}"
        else:
            gaps = "none"
        if self.speed_noise_m_s is None:
            noise = f"not estimated (only {self.noise_triples} moving sample triples)"
        else:
            noise = (f"{self.speed_noise_m_s * KMH_PER_M_S:.3g} km/h ({self.speed_noise_m_s:.3g} m/s), "
                     f"robust estimate from {self.noise_triples} moving sample triples")
        return "\n".join([
            f"trace {self.name!r}{source}: {self.samples} samples over {self.duration_s:g} s",
            f"  sampling: {sampling}",
            f"  time gaps (steps longer than {self.max_gap_s:g} s): {gaps}",
            f"  speed noise: {noise}",
            f"  stops: {self.leading_stop_s:g} s at the start, {self.trailing_stop_s:g} s at the end",
            f"  max |acceleration|: {self.max_abs_acceleration_m_s2:.3g} m/s^2",
            f"  acceleration work: {noise_note(self.smoothing_pke_share)}",
        ])


def noise_note(smoothing_pke_share: float) -> str:
    """What smoothing would take from a trace's acceleration work (`smoothing_pke_share`), and
    where that is speed noise the car would be asked to follow (`NOISY_PKE_SHARE`), that it is."""
    text = (f"smoothing over {NOISE_CHECK_WINDOW_S:g} s would remove "
            f"{100 * max(smoothing_pke_share, 0.0):.0f} % of its positive kinetic energy")
    if smoothing_pke_share >= NOISY_PKE_SHARE:
        text += ": speed noise that the car would be asked to follow, in the fuel and in any trace miss"
    return text


def time_gaps(cycle: DriveCycle, max_gap_s: float = DEFAULT_MAX_GAP_S) -> tuple[TimeGap, ...]:
    """The steps of `cycle` longer than `max_gap_s`, with the file lines around them if known."""
    max_gap_s = _positive(max_gap_s, "max_gap_s", cycle)
    return tuple(TimeGap(float(cycle.t_s[k]), float(cycle.dt_s[k]), _line(cycle, k), _line(cycle, k + 1))
                 for k in np.flatnonzero(cycle.dt_s > max_gap_s))


def speed_noise_m_s(t_s, v_m_s, max_gap_s: float = math.inf) -> tuple[float | None, int]:
    """Robust estimate of the standard deviation of white noise on the speed, and the number
    of sample triples it rests on.

    Pseudo-residuals for irregular sampling (Gasser, Sroka & Jennen-Steinmetz 1986,
    Biometrika 73(3)): the middle sample's distance from the straight line through its
    neighbours, r_k = v_k - (b_k v_{k-1} + a_k v_{k+1}), a_k = (t_k - t_{k-1})/(t_{k+1} - t_{k-1}),
    b_k = 1 - a_k, scaled by 1/sqrt(1 + a_k^2 + b_k^2) so that white noise of deviation
    sigma gives residuals of deviation sigma (a scaled second difference at uniform
    steps). sigma = 1.4826 median|r - median r| (the MAD, Hampel 1974), which ignores the
    minority of samples where the trace itself bends sharply. Only triples whose three
    speeds are at or above `IDLE_SPEED_M_S` (moving) and whose two steps are at most
    `max_gap_s` count. Where the trace curves over a step h, h^2 |dv2/dt2| / 2 adds to the
    estimate: it reads the noise of a smooth trace sampled fast enough, not of a coarse one.
    """
    t, v = np.asarray(t_s, dtype=float), np.asarray(v_m_s, dtype=float)
    h_before, h_after = np.diff(t)[:-1], np.diff(t)[1:]
    moving = v >= IDLE_SPEED_M_S
    use = moving[:-2] & moving[1:-1] & moving[2:] & (h_before <= max_gap_s) & (h_after <= max_gap_s)
    a = h_before / (h_before + h_after)
    b = 1.0 - a
    residual = (v[1:-1] - (b * v[:-2] + a * v[2:])) / np.sqrt(1.0 + a * a + b * b)
    residual = residual[use]
    if residual.size < MIN_NOISE_TRIPLES:
        return None, int(residual.size)
    return float(MAD_TO_SIGMA * np.median(np.abs(residual - np.median(residual)))), int(residual.size)


def positive_kinetic_energy_J_kg(cycle: DriveCycle) -> float:
    """The acceleration work a trace asks per kg of vehicle: the sum of the increases of
    v^2 / 2 between samples (J/kg)."""
    return float(np.clip(np.diff(cycle.v_m_s ** 2 / 2.0), 0.0, None).sum())


def smoothing_pke_share(cycle: DriveCycle, window_s: float = NOISE_CHECK_WINDOW_S) -> float:
    """The share of `positive_kinetic_energy_J_kg` that `smooth(cycle, window_s)` removes (0
    for a trace that never speeds up). White speed noise adds to the positive kinetic energy
    in every step (each rise is paid, each fall braked away), the more the shorter the steps;
    on a clean trace the smoothing removes only what rounds its sharpest corners."""
    energy = positive_kinetic_energy_J_kg(cycle)
    return 0.0 if energy <= 0.0 else 1.0 - positive_kinetic_energy_J_kg(smooth(cycle, window_s)) / energy


def _stops_s(t: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """(leading, trailing) stop: time from the start to the last idle sample before the car
    first moves, and from the first idle sample after it last moves to the end. Idle is
    below `IDLE_SPEED_M_S`."""
    moving = np.flatnonzero(v >= IDLE_SPEED_M_S)
    if moving.size == 0:
        return float(t[-1] - t[0]), float(t[-1] - t[0])
    first, last = moving[0], moving[-1]
    leading = t[first - 1] - t[0] if first > 0 else 0.0
    trailing = t[-1] - t[last + 1] if last < len(t) - 1 else 0.0
    return float(leading), float(trailing)


def describe(cycle: DriveCycle, max_gap_s: float = DEFAULT_MAX_GAP_S) -> TraceReport:
    """The `TraceReport` of `cycle`: samples, sampling, time gaps (steps longer than
    `max_gap_s`), speed noise (`speed_noise_m_s`), leading and trailing stops, max |dv/dt|,
    the acceleration work smoothing would remove (`smoothing_pke_share`).
    Changes nothing."""
    max_gap_s = _positive(max_gap_s, "max_gap_s", cycle)
    steps = cycle.dt_s
    median = float(np.median(steps))
    noise, triples = speed_noise_m_s(cycle.t_s, cycle.v_m_s, max_gap_s)
    leading, trailing = _stops_s(cycle.t_s, cycle.v_m_s)
    return TraceReport(
        name=cycle.name, file=cycle.metadata.get("file"), samples=len(cycle.t_s),
        duration_s=cycle.duration_s, median_step_s=median, min_step_s=float(steps.min()),
        max_step_s=float(steps.max()),
        regular_sampling=bool(steps.max() - steps.min() <= REGULAR_RTOL * median),
        max_gap_s=max_gap_s, gaps=time_gaps(cycle, max_gap_s),
        speed_noise_m_s=noise, noise_triples=triples, leading_stop_s=leading, trailing_stop_s=trailing,
        max_abs_acceleration_m_s2=float(np.max(np.abs(cycle.acceleration_m_s2))),
        smoothing_pke_share=smoothing_pke_share(cycle),
    )


# --- preprocessing --------------------------------------------------------------------------
def resample(cycle: DriveCycle, dt_s: float) -> DriveCycle:
    """`cycle` linearly interpolated (speed and grade) onto t0, t0 + dt_s, t0 + 2 dt_s, ...

    Any trace: if the duration is not a whole multiple of `dt_s` (to 1e-9 relative), the
    last original sample is kept as a final, shorter step, so the cycle keeps its start,
    end and duration. The file lines of the samples are dropped from the metadata.
    """
    dt_s = _positive(dt_s, "the resampling step dt_s", cycle)
    t_start, t_end = cycle.t_s[0], cycle.t_s[-1]
    steps = cycle.duration_s / dt_s
    tolerance = 1e-9 * max(steps, 1.0)
    whole = int(math.floor(steps + tolerance))
    t = t_start + dt_s * np.arange(whole + 1)
    if abs(steps - whole) <= tolerance:
        t[-1] = t_end
    else:
        t = np.append(t, t_end)
    metadata = _with_record(cycle.metadata, {"op": "resample", "dt_s": dt_s}, drop=_PER_SAMPLE_KEYS)
    return DriveCycle(cycle.name, t, np.interp(t, cycle.t_s, cycle.v_m_s),
                      np.interp(t, cycle.t_s, cycle.grade_rad), metadata)


#: Rows x window samples handled at once by `_local_linear` (bounds its memory).
_CHUNK_CELLS = 1 << 20


def _local_linear(t: np.ndarray, v: np.ndarray, half_s: float) -> np.ndarray:
    """At each t_k, the value at t_k of the least-squares straight line through the samples
    with |t_j - t_k| <= half_s (local-linear regression with a uniform kernel; a moving
    average where the window is symmetric). A lone sample in its window is kept."""
    n = len(t)
    lo = np.searchsorted(t, t - half_s, side="left")
    hi = np.searchsorted(t, t + half_s, side="right")
    width = int(np.max(hi - lo))
    out = np.empty(n)
    rows = max(1, _CHUNK_CELLS // width)
    for start in range(0, n, rows):
        k = np.arange(start, min(start + rows, n))
        j = lo[k, None] + np.arange(width)[None, :]
        inside = j < hi[k, None]
        j = np.minimum(j, n - 1)
        tau = np.where(inside, t[j] - t[k, None], 0.0)   # times relative to t_k: no cancellation
        y = np.where(inside, v[j], 0.0)
        s0, s1, s2 = inside.sum(axis=1), tau.sum(axis=1), (tau * tau).sum(axis=1)
        sy, sty = y.sum(axis=1), (tau * y).sum(axis=1)
        det = s0 * s2 - s1 * s1
        line = det > 1e-12 * s0 * s2
        out[k] = np.where(line, (s2 * sy - s1 * sty) / np.where(line, det, 1.0), sy / s0)
    return out


def smooth(cycle: DriveCycle, window_s: float) -> DriveCycle:
    """`cycle` with its speed low-pass filtered: at each sample, the local-linear
    least-squares fit of the samples within +-window_s/2 of it (local-linear regression
    with a uniform kernel, Fan & Gijbels 1996, Ch. 3; on uniform samples Savitzky-Golay of
    order 1, the centred moving average). It works on any sampling, reproduces a straight-line trace exactly,
    and leaves a stop whose window holds only zeros at exactly zero. Negative values
    (from a line fitted near a stop) are set to zero. The sample times, and so the first
    and last, are kept; the grade is kept as given.
    """
    window_s = _positive(window_s, "the smoothing window window_s", cycle)
    v = np.maximum(_local_linear(cycle.t_s, cycle.v_m_s, window_s / 2), 0.0)
    metadata = _with_record(cycle.metadata, {"op": "smooth", "window_s": window_s})
    return DriveCycle(cycle.name, cycle.t_s, v, cycle.grade_rad, metadata)


def _gap_message(cycle: DriveCycle, gaps, max_gap_s: float) -> str:
    shown = "; ".join(gap.describe() for gap in gaps[:3])
    more = f" (and {len(gaps) - 3} more)" if len(gaps) > 3 else ""
    return (f"{_where(cycle)}: {len(gaps)} time gap(s) longer than max_gap_s = {max_gap_s:g} s: "
            f"{shown}{more}. A straight line across a gap is not data: split the trace at its "
            f"gaps (split_at_gaps; --gaps split), or allow longer steps (max_gap_s; --max-gap-s)")


def refuse_gaps(cycle: DriveCycle, max_gap_s: float = DEFAULT_MAX_GAP_S) -> DriveCycle:
    """`cycle` itself (with the check recorded) if no step is longer than `max_gap_s`;
    otherwise `CycleError` naming each gap's time, length and file lines."""
    max_gap_s = _positive(max_gap_s, "max_gap_s", cycle)
    gaps = time_gaps(cycle, max_gap_s)
    if gaps:
        raise CycleError(_gap_message(cycle, gaps, max_gap_s))
    metadata = _with_record(cycle.metadata, {"op": "refuse_gaps", "max_gap_s": max_gap_s})
    return DriveCycle(cycle.name, cycle.t_s, cycle.v_m_s, cycle.grade_rad, metadata)


def split_at_gaps(cycle: DriveCycle, max_gap_s: float = DEFAULT_MAX_GAP_S) -> list[DriveCycle]:
    """`cycle` cut at every step longer than `max_gap_s`: the pieces in time order, named
    ``name#1``, ``name#2``, ... (just ``name`` if there is no gap), each keeping its own
    time axis. A lone sample between two gaps is no interval to follow; it is dropped and
    its time listed in every piece's record (``dropped_samples_t_s``). Phases and weights
    do not survive a cut. `CycleError` if no piece has two samples."""
    max_gap_s = _positive(max_gap_s, "max_gap_s", cycle)
    cuts = np.flatnonzero(cycle.dt_s > max_gap_s) + 1
    bounds = list(zip([0, *cuts], [*cuts, len(cycle.t_s)]))
    kept = [(a, b) for a, b in bounds if b - a >= 2]
    dropped = [float(cycle.t_s[a]) for a, b in bounds if b - a < 2]
    if not kept:
        raise CycleError(f"{_where(cycle)}: every step is longer than max_gap_s = {max_gap_s:g} s; "
                         f"no piece of the trace has two samples")
    lines = cycle.metadata.get("file_lines")
    pieces = []
    for number, (a, b) in enumerate(kept, start=1):
        record = {"op": "split_at_gaps", "max_gap_s": max_gap_s, "piece": number, "pieces": len(kept),
                  "t_start_s": float(cycle.t_s[a]), "t_end_s": float(cycle.t_s[b - 1])}
        if dropped:
            record["dropped_samples_t_s"] = dropped
        drop = _WHOLE_CYCLE_KEYS if len(kept) > 1 or dropped else ()
        metadata = _with_record(cycle.metadata, record, drop=drop)
        if lines is not None and len(lines) == len(cycle.t_s):
            metadata["file_lines"] = list(lines[a:b])
        name = f"{cycle.name}#{number}" if len(kept) > 1 else cycle.name
        pieces.append(DriveCycle(name, cycle.t_s[a:b], cycle.v_m_s[a:b], cycle.grade_rad[a:b], metadata))
    return pieces


def prepare(cycle: DriveCycle, *, resample_s: float | None = None, smooth_s: float | None = None,
            max_gap_s: float | None = DEFAULT_MAX_GAP_S, gaps: str = "refuse") -> list[DriveCycle]:
    """`cycle` made ready for use, in this order:

    1. gaps (steps longer than `max_gap_s`): ``gaps="refuse"`` raises `CycleError` naming
       them (`refuse_gaps`), ``gaps="split"`` cuts the trace into pieces (`split_at_gaps`);
       ``max_gap_s=None`` (with ``gaps="refuse"``) skips this step: the trace is taken
       as given, straight lines across any long step;
    2. `smooth` with a window of `smooth_s` seconds, if given (on each piece: never across a gap);
    3. `resample` to a step of `resample_s` seconds, if given (after smoothing, so the
       filter sees the samples as logged).

    Returns the list of cycles (one unless split), each with its records in
    ``metadata["preprocessing"]``.
    """
    if gaps not in GAP_POLICIES:
        raise CycleError(f"{_where(cycle)}: gaps must be one of {', '.join(GAP_POLICIES)}, got {gaps!r}")
    if max_gap_s is None and gaps == "split":
        raise CycleError(f"{_where(cycle)}: gaps='split' needs a max_gap_s to split at")
    if max_gap_s is None:
        pieces = [cycle]
    elif gaps == "refuse":
        pieces = [refuse_gaps(cycle, max_gap_s)]
    else:
        pieces = split_at_gaps(cycle, max_gap_s)
    if smooth_s is not None:
        pieces = [smooth(piece, smooth_s) for piece in pieces]
    if resample_s is not None:
        pieces = [resample(piece, resample_s) for piece in pieces]
    return pieces
