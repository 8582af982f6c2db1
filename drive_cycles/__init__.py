"""Drive cycles: the regulatory speed traces, a registry by name, a checked CSV reader.

    import drive_cycles
    cycle = drive_cycles.get("WLTC3b")        # DriveCycle, SI units
    drive_cycles.names()                       # the nine regulatory cycles of the default studies
    drive_cycles.all_names()                   # every shipped cycle (+ NYCC, SC03, HUDDS)
    mine = drive_cycles.load_csv("trip.csv")   # t_s + v_kmh (or v_m_s, v_mph, ...) columns
    drive_cycles.describe(mine)                # TraceReport: sampling, gaps, noise, stops
    drive_cycles.prepare(mine, smooth_s=2, resample_s=1, gaps="split")   # explicit, recorded

Variants for testing on messy data (`resampled`, `noisy`, `jittered`, `test_set`) are in
`drive_cycles.variants`. This package imports neither `models` nor `ocp`. See docs/cycles.md.
"""
from drive_cycles.cycle import IDLE_SPEED_M_S, DriveCycle
from drive_cycles.errors import CycleError
from drive_cycles.logged import (
    DEFAULT_MAX_GAP_S, TimeGap, TraceReport, describe, noise_note, positive_kinetic_energy_J_kg, prepare,
    refuse_gaps, resample, smooth, smoothing_pke_share, speed_noise_m_s, split_at_gaps, time_gaps,
)
from drive_cycles.nedc import nedc, nedc_breakpoints
from drive_cycles.reader import MAX_ACCEL_M_S2, accepted_headers, cycle_files, load_csv, load_dir
from drive_cycles.registry import all_names, canonical_name, get, manifest, names
from drive_cycles.variants import jittered, noisy, resampled, test_set

__all__ = [
    "CycleError", "DEFAULT_MAX_GAP_S", "DriveCycle", "IDLE_SPEED_M_S", "MAX_ACCEL_M_S2",
    "TimeGap", "TraceReport", "accepted_headers", "all_names", "canonical_name", "describe", "get", "jittered",
    "cycle_files", "load_csv", "load_dir", "manifest", "names", "nedc", "nedc_breakpoints", "noise_note", "noisy",
    "positive_kinetic_energy_J_kg", "prepare", "refuse_gaps", "resample", "resampled", "smooth", "smoothing_pke_share",
    "speed_noise_m_s", "split_at_gaps", "test_set", "time_gaps",
]
