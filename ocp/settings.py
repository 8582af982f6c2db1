"""Settings of the cycle optimisation, apart from the problem it solves."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from models.checks import flag, name, number
from models.errors import InputTypeError, ModelInputError
from models.parameters_base import unknown_name_message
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
    #: start of the relaxed NLP of "sur": "dp" (the DP's schedule with one-hot mode weights; no
    #: baseline run) or "causal" (the causal baseline's schedule, independent of the DP's modes).
    #: "dp" reaches the same or a lower optimum (bench/README.md, "Design choices, measured")
    relaxed_start: Literal["dp", "causal"] = "dp"
    #: start of the re-solve of "sur" with the rounded modes: "dp" (the DP over the rounded
    #: modes: a consistent schedule; the relaxed optimum where those modes cannot follow the
    #: demand) or "spliced" (the relaxed NLP's start where the rounded mode is the start's, the
    #: relaxed optimum elsewhere: no second DP)
    resolve_start: Literal["dp", "spliced"] = "dp"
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
        def check(field, **limits):
            value = getattr(self, field)
            if not symbolic(value):  # a design parameter under differentiation (ocp.sensitivity)
                number(value, f"OCPSettings.{field}", **limits)

        if self.ratio_rate_max_per_s is not None:
            check("ratio_rate_max_per_s", unit="1/s")
            if not symbolic(self.ratio_rate_max_per_s) and not self.ratio_rate_max_per_s > 0:
                raise ModelInputError(f"OCPSettings.ratio_rate_max_per_s: the ratio-rate limit must be > 0 (1/s), "
                                      f"got {self.ratio_rate_max_per_s!r}; None for the pump model's")
        check("mode_switch_cost_g", low=0.0, unit="g")
        check("min_dwell_s", low=0.0, unit="s")
        if name(self.integer, "OCPSettings.integer") not in ("dp", "sur"):
            raise ModelInputError(unknown_name_message(self.integer, ["dp", "sur"], "OCPSettings.integer treatment"))
        for field, names in (("relaxed_start", ["dp", "causal"]), ("resolve_start", ["dp", "spliced"])):
            if name(getattr(self, field), f"OCPSettings.{field}") not in names:
                raise ModelInputError(unknown_name_message(getattr(self, field), names, f"OCPSettings.{field}"))
        check("tolerance", low=0.0, low_open=True)
        number(self.max_iterations, "OCPSettings.max_iterations", low=1, integer=True)
        number(self.print_level, "OCPSettings.print_level", low=0, high=12, integer=True)
        check("switch_smoothing", low=0.0, low_open=True)
        for field in ("structured_derivatives", "compiled", "jit"):
            flag(getattr(self, field), f"OCPSettings.{field}")
        options = self.ipopt_options
        if not isinstance(options, (tuple, list)) or not all(
                isinstance(o, (tuple, list)) and len(o) == 2 and isinstance(o[0], str) for o in options):
            raise InputTypeError(f"OCPSettings.ipopt_options: expected (name, value) pairs, got {options!r}")
