"""Errors raised by the physical models on bad input."""
from __future__ import annotations


class ModelInputError(ValueError):
    """An input outside what the model accepts (unknown name, out of envelope, ...)."""


class OutsideEnvelopeError(ModelInputError):
    """An operating point beyond rated torque or speed, or a ratio out of range."""


class TraceMissError(ValueError):
    """The demand exceeds what the powertrain can deliver at some intervals.

    ``misses`` is a DataFrame with one row per missed interval: ``t_s``,
    ``demand_W`` (wheel power demanded) and ``available_W`` (deliverable).
    """

    def __init__(self, misses, where: str = ""):
        self.misses = misses
        lines = [f"t = {r.t_s:g} s: demand {r.demand_W / 1e3:.2f} kW, available {r.available_W / 1e3:.2f} kW"
                 for r in misses.head(20).itertuples()]
        more = f"\n  ... and {len(misses) - 20} more" if len(misses) > 20 else ""
        super().__init__(f"{where}the powertrain cannot follow the trace at {len(misses)} interval(s) "
                         f"(demand above the engine's torque at every admissible ratio and mode, given its speed in "
                         f"the interval before, or above its speed); allow a trace miss to follow it as closely as "
                         f"possible:\n  "
                         + "\n  ".join(lines) + more)
