"""What the powertrain can deliver: the chain's rules, stated once.

Every solver and controller asks the same question of one interval: can this mode, CVT
ratio and engine speed, after that history, deliver the wheel demand? The answer is
written here once, in two forms of the same rules:

* :func:`interval_constraints`: the constraint set of one interval as CasADi expressions
  with bounds, built by `models.powertrain.point` from the chain's own quantities. The NLP
  takes its rows from it, and the exact evaluation (`models.evaluation`) checks every
  interval of every schedule against it, whichever solver made the schedule.
* :func:`engine_rule`: for the solvers that choose among discrete candidates (the DP,
  the causal controllers, the exact evaluation itself), the engine torque that a
  candidate needs given the history, and what follows from it:

  - **inertia**: ``T_J = (E - E_prev) / (dt w_e)`` with ``E = J w**2 / 2``
    (`models.engine.kinetic_energy_J`; the same power as `models.powertrain.
    inertia_power_W`);
  - **pump**: the ratio rate's extra pump power at the engine's speed
    (`models.pump.torque_per_W`);
  - **brakes** (braking demand, engaged): the engine absorbs what it can down to its
    motoring torque (fuel cut) and down to what the transmission may carry within its
    CVT's rated torque (the floor, engine side), the friction brakes take the rest; not
    admissible if even with all the braking on the brakes the engine would fall below
    that (it cannot release its inertia energy that fast);
  - **trace miss** (traction demand): above the engine's maximum torque, or above what the
    transmission may take within its CVT's rated torque, the engine runs at that limit and
    the wheels get less (the energy short); not admissible if the engine could not even
    carry the transmission with nothing delivered. In neutral a traction demand is all short;
  - otherwise the engine torque must lie within its motoring and maximum torque.

The DP's C sweep includes this function's generated C code (:func:`engine_rule_c_source`),
the others evaluate its compiled twin (:func:`engine_rule_numbers`): one rule, one
arithmetic. Kinematic rules that do not depend on the history (engine speed window,
clutch slip only while driving, the CVT's rated torque, lock at 1:1) are the same
constraints of :func:`interval_constraints`, evaluated on the candidates.

Ratio-rate limit and CVT state: the rate ``(s - s_prev)/dt`` of the CVT's state ``s``
(the overall ratio in drive/split, 1 in lock) is limited in every interval. In neutral the
CVT shifts towards its launch ratio, where it parks (`models.layouts`), at the rate limit:
its state is ``min(launch ratio, s_prev + rate_max dt)`` (`models.evaluation.cvt_state`),
so a schedule may open the clutch at any ratio, and re-engages from where the CVT has got
to. (The DP and the NLP enter neutral only with the CVT at its launch ratio: a smaller
search, whose schedules this rule accepts.)
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import casadi as ca
import numpy as np

from models.compiled import compiled, evaluate_rows

__all__ = [
    "Bound",
    "TORQUE_TOLERANCE_Nm",
    "RULE_INPUTS",
    "RULE_OUTPUTS",
    "CANDIDATE_INPUTS",
    "FULL",
    "BRAKES",
    "SHORT",
    "interval_constraints",
    "cvt_torque_bound",
    "engine_rule",
    "rule_arguments",
    "engine_rule_numbers",
    "engine_rule_of",
    "engine_rule_numpy",
    "engine_rule_c_source",
    "RuleRows",
]

#: tolerance of the exact evaluation's checks on torques (N m) and on every other
#: constraint in its own unit (rad/s, 1/s): the screening solves of the candidates are
#: accurate to well below it, so what a solver accepted the exact evaluation accepts
TORQUE_TOLERANCE_Nm = 1e-6

#: categories of :func:`engine_rule`: as demanded; braking shared with the friction brakes;
#: trace miss (the engine at its maximum torque, the wheels get less)
FULL, BRAKES, SHORT = 1.0, 2.0, 3.0

#: inputs of :func:`engine_rule`, in order
RULE_INPUTS = (
    "torque_base_Nm",
    "torque_zero_Nm",
    "torque_cap_Nm",
    "torque_floor_Nm",
    "energy_prev_J",
    "energy_J",
    "engine_speed_rad_s",
    "dt_s",
    "pump_power_W",
    "pump_torque_per_W",
    "max_torque_Nm",
    "motoring_torque_Nm",
    "braking",
    "neutral",
    "wheel_power_per_Nm",
    "wheel_power_demand_W",
    "tolerance_Nm",
)
#: the inputs of :func:`engine_rule` a candidate carries (the keys of `models.candidate.steady`
#: and of the stage data built from it); the others are the history's (``energy_prev_J``,
#: ``pump_power_W``), the interval's (``dt_s``, ``braking``, ``wheel_power_demand_W``), the
#: mode's (``neutral``) and the caller's (``tolerance_Nm``)
CANDIDATE_INPUTS = (
    "torque_base_Nm",
    "torque_zero_Nm",
    "torque_cap_Nm",
    "torque_floor_Nm",
    "energy_J",
    "engine_speed_rad_s",
    "pump_torque_per_W",
    "max_torque_Nm",
    "motoring_torque_Nm",
    "wheel_power_per_Nm",
)
_RULE_INPUT_NAMES = frozenset(RULE_INPUTS)
#: outputs of :func:`engine_rule`, in order
RULE_OUTPUTS = (
    "engine_torque_Nm",
    "category",
    "power_short_W",
    "admissible",
    "engine_torque_demand_Nm",
    "engine_torque_zero_Nm",
    "engine_torque_limit_Nm",
)


class Bound(NamedTuple):
    """A constraint ``lower <= expression <= upper`` (either bound may be infinite)."""

    expression: object
    lower: object
    upper: object


def interval_constraints(
    *,
    engaged: bool,
    lock: bool,
    loaded_cvt: bool,
    traction_only: bool,
    engine_speed_rad_s,
    input_speed_rad_s,
    engine_torque_Nm,
    max_torque_Nm,
    motoring_torque_Nm,
    idle_speed_rad_s,
    max_speed_rad_s,
    wheel_torque_Nm,
    brake_torque_Nm,
    output_torque_Nm,
    clutch_loss_W,
    cvt_residual_Nm,
    cvt_torque_in_Nm,
    rated_cvt_torque_Nm,
    ratio,
    ratio_rate_per_s,
    ratio_rate_max_per_s,
    parked_ratio,
) -> dict:
    """The constraint set of one interval: name -> `Bound` (CasADi expressions or numbers).

    ``wheel_torque_Nm`` is what the wheels get (the demand, or less at a trace miss);
    ``ratio`` the CVT state (lock: must be 1; neutral: on its way to ``parked_ratio``, the
    launch ratio); ``ratio_rate_per_s`` the rate of the CVT state (module docstring). Names are stable: the NLP and the tests refer to them.
    """
    inf = math.inf
    slip = engine_speed_rad_s - input_speed_rad_s
    c = {
        "cvt_residual": Bound(cvt_residual_Nm, 0.0, 0.0),
        "engine_torque_max": Bound(engine_torque_Nm - max_torque_Nm, -inf, 0.0),
        "engine_torque_min": Bound(engine_torque_Nm - motoring_torque_Nm, 0.0, inf),
        "engine_speed_max": Bound(engine_speed_rad_s - max_speed_rad_s, -inf, 0.0),
        "engine_speed_min": Bound(engine_speed_rad_s - idle_speed_rad_s, 0.0, inf),
        "brake_torque_min": Bound(brake_torque_Nm, 0.0, inf),
    }
    if engaged:
        driven = ca.if_else(wheel_torque_Nm > 0.0, 1.0, 0.0)
        c["brake_torque_max"] = Bound(brake_torque_Nm + ca.fmin(wheel_torque_Nm, 0.0), -inf, 0.0)
        c["clutch_slip"] = Bound(slip, 0.0, inf)
        # the launch clutch slips only while it drives the wheels: no engine braking through it
        c["clutch_slip_driving"] = Bound(slip - max_speed_rad_s * driven, -inf, 0.0)
        c["clutch_loss"] = Bound(clutch_loss_W, 0.0, inf)
        if traction_only:
            c["output_torque_min"] = Bound(output_torque_Nm, 0.0, inf)
    c["ratio_rate"] = Bound(ratio_rate_per_s, -ratio_rate_max_per_s, ratio_rate_max_per_s)
    if lock:
        c["lock_ratio"] = Bound(ratio - 1.0, 0.0, 0.0)
    if not engaged:
        c["neutral_ratio"] = Bound(ratio - parked_ratio, -math.inf, 0.0)
    if loaded_cvt:
        c["cvt_torque"] = cvt_torque_bound(cvt_torque_in_Nm, rated_cvt_torque_Nm)
    return c


def cvt_torque_bound(cvt_torque_in_Nm, rated_cvt_torque_Nm) -> Bound:
    """The CVT's input torque within its rated torque, in either direction (the
    ``cvt_torque`` row of :func:`interval_constraints`; the NLP's weighted sum of the modes
    also puts a mode without a loaded CVT under it)."""
    return Bound(cvt_torque_in_Nm, -rated_cvt_torque_Nm, rated_cvt_torque_Nm)


def engine_rule(
    torque_base_Nm,
    torque_zero_Nm,
    torque_cap_Nm,
    torque_floor_Nm,
    energy_prev_J,
    energy_J,
    engine_speed_rad_s,
    dt_s,
    pump_power_W,
    pump_torque_per_W,
    max_torque_Nm,
    motoring_torque_Nm,
    braking,
    neutral,
    wheel_power_per_Nm,
    wheel_power_demand_W,
    tolerance_Nm,
):
    """The engine side of one candidate after a history (module docstring), as expressions.

    ``torque_base_Nm``: engine torque for the full demand held steady (the torque through
    the launch clutch plus the engine-driven pump at rest); ``torque_zero_Nm``: the same
    with the transmission delivering nothing (equal to the base in neutral and wherever
    the demand is zero). ``torque_cap_Nm``/``torque_floor_Nm``: held steady, the most and
    the least engine torque at which the transmission carries the demand's direction within
    the CVT's rated torque (traction: the wheels get less above the cap; braking: the brakes
    take more below the floor; +-inf where the rating does not bind). ``energy_*``: the engine's kinetic energy before and in the
    interval; ``pump_power_W``: the pump's extra power for the ratio rate;
    ``wheel_power_per_Nm``: wheel power per N m of engine torque near the demand (for the
    energy short; the exact evaluation solves the transmission forwards instead);
    ``braking``, ``neutral``: 0 or 1. ``tolerance_Nm``: how far a torque may exceed a limit
    and still count as within it: 0 for the solvers that choose (the DP, the controllers),
    `TORQUE_TOLERANCE_Nm` for the exact evaluation, so that whatever a solver accepted on
    its screened numbers the evaluation accepts on its exact ones.

    Returns (engine torque, category `FULL`/`BRAKES`/`SHORT`, power short in W, admissible
    0/1, engine torque for the demand, and with nothing delivered, inertia and pump included,
    and the most engine torque the engine and the transmission take in traction: the limit
    a controller's headroom is measured to, `models.candidate.held_steady`).
    """
    inertia = (energy_J - energy_prev_J) / (dt_s * engine_speed_rad_s)
    coupling = inertia + pump_torque_per_W * pump_power_W
    need = torque_base_Nm + coupling
    zero = torque_zero_Nm + coupling
    engaged_braking = (braking > 0.5) * (neutral < 0.5)
    traction = (wheel_power_demand_W > 0.0) * (braking < 0.5)
    # braking: down to the motoring torque, and to what the transmission may carry, by the
    # engine; the rest by the brakes
    floor = ca.fmax(motoring_torque_Nm, torque_floor_Nm + coupling)
    shared = engaged_braking * (need < floor)
    # traction above what the engine or the transmission may take: at that limit, the wheels short
    limit = ca.fmin(max_torque_Nm, torque_cap_Nm + coupling)
    over = (neutral < 0.5) * traction * (need > limit + tolerance_Nm)
    torque = ca.if_else(shared, floor, ca.if_else(over, limit, need))
    category = ca.if_else(shared, BRAKES, ca.if_else(over + (neutral > 0.5) * traction, SHORT, FULL))
    short = ca.if_else(
        over, (need - limit) * wheel_power_per_Nm, ca.if_else((neutral > 0.5) * traction, wheel_power_demand_W, 0.0)
    )
    within = (torque <= max_torque_Nm + tolerance_Nm) * (torque >= motoring_torque_Nm - tolerance_Nm)
    # braking: the brakes can take enough; a miss: the engine still carries the transmission
    enough = ca.if_else(shared, zero >= floor - tolerance_Nm, 1.0) * ca.if_else(over, zero <= limit + tolerance_Nm, 1.0)
    return torque, category, short, within * enough, need, zero, limit


@functools.lru_cache(maxsize=1)
def _rule_function() -> ca.Function:
    """:func:`engine_rule` as a `casadi.Function` of scalars (no model constants in it: one
    function, one compiled library, for every powertrain)."""
    syms = [ca.SX.sym(name) for name in RULE_INPUTS]
    return ca.Function(
        "engine_rule", syms, [ca.SX(o) for o in engine_rule(*syms)], list(RULE_INPUTS), list(RULE_OUTPUTS)
    )


@functools.lru_cache(maxsize=1)
def _rule_compiled():
    return compiled(_rule_function(), background=True)


def rule_arguments(candidates, at=(), **given) -> list:
    """The arguments of :func:`engine_rule` in the order of ``RULE_INPUTS``: ``given[name]``
    where given (the history's, the interval's, or a candidate's number replaced), else
    ``candidates[name][at]`` (the `CANDIDATE_INPUTS` of a `models.candidate.steady` dict or of
    stage data, at an index). The packer of the rule's inputs by name: the candidates, the
    causal controllers and the DP's NumPy sweep (its C sweep sets the same names,
    `ocp.dp_kernel.candidate_arguments_c`; the causal loop's `RuleRows` the same order, by
    position)."""
    if not given.keys() <= _RULE_INPUT_NAMES:
        raise TypeError(f"engine rule: unknown inputs {sorted(set(given) - _RULE_INPUT_NAMES)}")
    try:
        return [given[name] if name in given else candidates[name][at] for name in RULE_INPUTS]
    except KeyError:
        missing = [name for name in RULE_INPUTS if name not in given and name not in candidates]
        if not missing:
            raise
        raise TypeError(f"engine rule: missing inputs {missing}") from None


def engine_rule_of(candidates, at=(), **given) -> dict:
    """:func:`engine_rule` on the arrays of `rule_arguments` (broadcast; booleans as 0/1): a
    dict of ``RULE_OUTPUTS`` arrays of the broadcast shape (``category`` a float,
    ``admissible`` a boolean array)."""
    arguments = rule_arguments(candidates, at, **given)
    shapes = {np.shape(a) for a in arguments} - {()}
    shape = (shapes.pop() if shapes else ()) if len(shapes) <= 1 else np.broadcast_shapes(*shapes)
    rows = np.empty((len(arguments),) + shape)
    for i, a in enumerate(arguments):
        rows[i] = a  # broadcast in the assignment (booleans as 0/1)
    out = engine_rule_rows(rows.reshape(len(arguments), -1))
    return {name: v.reshape(shape) for name, v in out.items()}


class RuleRows:
    """`engine_rule_of` for one interval of stage data after another, packed with less
    overhead (the loop of `ocp.control.causal`): ``candidates`` a dict of ``[n, S]`` arrays,
    each call taking one interval's states ``columns`` and the other inputs by name. The same
    numbers as `engine_rule_of` with the same inputs: the same packing order
    (``RULE_INPUTS``), the same compiled rule."""

    _POSITION = {name: i for i, name in enumerate(RULE_INPUTS)}
    _OTHERS = frozenset(RULE_INPUTS) - frozenset(CANDIDATE_INPUTS)

    def __init__(self, candidates: dict):
        self._fields = [(self._POSITION[name], candidates[name]) for name in CANDIDATE_INPUTS]

    def rule(self, row: int, columns: np.ndarray, **given) -> dict:
        """The rule's outputs for the states ``columns`` of interval ``row``; ``given``: every
        input a candidate does not carry (and any it carries, replaced), scalars or arrays
        over ``columns``."""
        if not self._OTHERS <= given.keys() or not given.keys() <= _RULE_INPUT_NAMES:
            raise TypeError(
                f"engine rule: missing inputs {sorted(self._OTHERS - given.keys())} or unknown ones "
                f"{sorted(given.keys() - _RULE_INPUT_NAMES)}"
            )
        rows = np.empty((len(RULE_INPUTS), np.size(columns)))
        for i, field in self._fields:
            rows[i] = field[row, columns]
        for name, value in given.items():
            rows[self._POSITION[name]] = value  # broadcast (booleans as 0/1)
        return engine_rule_rows(rows)


def engine_rule_numbers(**inputs) -> dict:
    """:func:`engine_rule` on arrays given by name (keywords ``RULE_INPUTS``, broadcast):
    `engine_rule_of` without candidates."""
    return engine_rule_of({}, **inputs)


def engine_rule_rows(inputs: np.ndarray) -> dict:
    """:func:`engine_rule` on the ``RULE_INPUTS`` as the rows of one array (17 x n, float64;
    booleans as 0/1): `engine_rule_numbers` for a loop that refills the same array."""
    out = dict(zip(RULE_OUTPUTS, evaluate_rows(_rule_compiled(), inputs)))
    out["admissible"] = out["admissible"] > 0.5
    return out


def engine_rule_numpy():
    """:func:`engine_rule` as a function of NumPy arrays (the ``RULE_INPUTS`` in order; a list
    of the ``RULE_OUTPUTS``), evaluated from its CasADi instructions (`models.sx_numpy`):
    the DP's sweep where no C compiler is found."""
    from models.sx_numpy import numpy_function

    return numpy_function(_rule_function())


def engine_rule_c_source() -> str:
    """The C code CasADi generates for :func:`engine_rule` (a function ``engine_rule(arg,
    res, iw, w, mem)`` of the ``RULE_INPUTS`` scalars), for the DP's sweep to include."""
    gen = ca.CodeGenerator("engine_rule.c", {"with_header": False})
    gen.add(_rule_function())
    return gen.dump()
