"""Drive cycles: the regulatory speed traces, a registry by name, a checked CSV reader.

    import drive_cycles
    cycle = drive_cycles.get("WLTC3b")        # DriveCycle, SI units
    drive_cycles.names()                       # the nine regulatory cycles of the default studies
    drive_cycles.all_names()                   # every shipped cycle (+ NYCC, SC03, HUDDS)
    mine = drive_cycles.load_csv("trip.csv")   # t_s + v_kmh (or v_m_s, v_mph, ...) columns

This package imports neither `models` nor `ocp`. See docs/cycles.md.
"""
from drive_cycles.cycle import IDLE_SPEED_M_S, DriveCycle
from drive_cycles.errors import CycleError
from drive_cycles.nedc import nedc, nedc_breakpoints
from drive_cycles.reader import MAX_ACCEL_M_S2, accepted_headers, load_csv
from drive_cycles.registry import all_names, canonical_name, get, manifest, names

__all__ = [
    "CycleError", "DriveCycle", "IDLE_SPEED_M_S", "MAX_ACCEL_M_S2", "accepted_headers", "all_names",
    "canonical_name", "get", "load_csv", "manifest", "names", "nedc", "nedc_breakpoints",
]
