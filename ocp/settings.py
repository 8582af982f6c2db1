"""Settings of the cycle optimisation, apart from the problem it solves."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from models.errors import ModelInputError
from models.smooth import symbolic


@dataclass(frozen=True)
class OCPSettings:
    """How the optimal-control problem is posed and solved."""

    #: largest rate of change of the overall ratio, 1/s. Default: the pump model's
    #: maximum ratio rate (`models.parameters.PumpParameters.max_ratio_rate_per_s`,
    #: 1/s): a full-range shift of the CVPST in about 2 s. A typical value for metal-belt
    #: CVTs, not a measured one: the thesis gives none, and Carbone et al. (2007, Mech.
    #: Mach. Theory 42:409) model the shift dynamics without a single number for it.
    ratio_rate_max_per_s: float | None = None
    #: fuel-equivalent cost of one mode switch, g (0: switches are free)
    mode_switch_cost_g: float = 0.05
    #: shortest time a mode is held once entered, s (enforced by the rounding)
    min_dwell_s: float = 2.0
    #: mixed-integer treatment of the NLP solver: "dp" (the modes of the DP reference, then
    #: the NLP over ratios, engine speeds and brakes with the modes fixed: the best and
    #: fastest here) or "sur" (outer convexification: relaxed mode weights, sum-up
    #: rounding with the dwell time, re-solve with the modes fixed; reports the relaxed
    #: optimum and the rounding gap)
    integer: Literal["dp", "sur"] = "dp"
    #: IPOPT's tolerance and limits
    tolerance: float = 1e-7
    max_iterations: int = 3000
    #: IPOPT print level (0 silent ... 5 verbose)
    print_level: int = 0
    #: width of the smooth |.| in the mode-switch cost (weight units)
    switch_smoothing: float = 1e-3
    #: give IPOPT the gradient, constraint Jacobian and Lagrangian Hessian assembled from
    #: each interval's symbolic derivatives (much faster than CasADi's default
    #: differentiation of the whole mapped graph; same numbers)
    structured_derivatives: bool = True
    #: evaluate each interval's functions and derivatives as C code compiled once and cached
    #: on disk (`models.compiled`; same numbers, several times faster than CasADi's VM)
    compiled: bool = True
    #: compile the whole NLP's functions to C (CasADi JIT with the system's C compiler): slower
    #: to build (seconds), several times faster per IPOPT iteration
    jit: bool = False
    #: extra solver options as (name, value) pairs, e.g. (("expand", True),)
    ipopt_options: tuple = ()

    def __post_init__(self):
        def number(name):
            value = getattr(self, name)
            if symbolic(value):  # a design parameter under differentiation (ocp.sensitivity)
                return 1.0
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ModelInputError(f"OCPSettings.{name}: expected a finite number, got {value!r}")
            return value

        if self.ratio_rate_max_per_s is not None and not number("ratio_rate_max_per_s") > 0:
            raise ModelInputError(f"OCPSettings.ratio_rate_max_per_s: the ratio-rate limit must be > 0 (1/s), got "
                                  f"{self.ratio_rate_max_per_s!r}; None for the pump model's")
        for name in ("mode_switch_cost_g", "min_dwell_s"):
            if not number(name) >= 0:
                raise ModelInputError(f"OCPSettings.{name}: must be >= 0, got {getattr(self, name)!r}")
