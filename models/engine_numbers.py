"""The engine's numbers for a powertrain's arrays (``pt`` a `models.powertrain.Powertrain`):
fuel rate and torque limits through the compiled twins of `models.engine`'s expressions
(`models.compiled`), any array shape. The expressions are `models.engine`'s; this module only
evaluates them, fast."""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from models import engine as engine_model
from models.compiled import compiled, evaluate
from models.engine import EngineParameters

__all__ = ["fuel_rate_kg_s", "engine_limits_Nm"]


@functools.lru_cache(maxsize=16)
def _engine_functions(p: EngineParameters):
    """(fuel(w, T), limits(w) -> (T_max, T_mot), the fuel without the cut-off's recovery
    (w, T)) as casadi Functions of `models.engine`, compiled in the background (`models.compiled`:
    the same numbers either way)."""
    w, t = ca.SX.sym("w"), ca.SX.sym("t")
    fuel = compiled(ca.Function("fuel", [w, t], [engine_model.fuel_rate_kg_s(w, t, p)]), background=True)
    limits = compiled(
        ca.Function("limits", [w], [engine_model.max_torque_Nm(w, p), engine_model.motoring_torque_Nm(w, p)]),
        background=True,
    )
    cut_off = compiled(ca.Function("fuel_cut", [w, t], [engine_model.cut_off_fuel_rate_kg_s(w, t, p)]), background=True)
    return fuel, limits, cut_off


def _evaluate_elementwise(f, *args):
    """Evaluate a scalar casadi Function elementwise on arrays (broadcast; shape kept)."""
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in args))
    shape = arrays[0].shape
    out = [v.reshape(shape) for v in evaluate(f, *(a.ravel() for a in arrays))]
    return out[0] if f.n_out() == 1 else out


def fuel_rate_kg_s(pt, engine_speed_rad_s, engine_torque_Nm):
    """`models.engine.fuel_rate_kg_s` through its casadi Function (any array shape). At and
    above `models.engine.recovery_off_speed_rad_s`, where the cut-off's recovery adds exactly
    nothing, through the cheaper Function without it (the same bits, one look-up of a fuel map
    instead of two)."""
    fuel, _, cut_off = _engine_functions(pt.engine)
    off = engine_model.recovery_off_speed_rad_s(pt.engine)
    w, t = np.broadcast_arrays(np.asarray(engine_speed_rad_s, dtype=float), np.asarray(engine_torque_Nm, dtype=float))
    if off <= 0.0:  # no recovery speed: the two are one expression
        return _evaluate_elementwise(fuel, w, t)
    fast = w >= off
    out = np.empty(w.shape)
    out[fast] = _evaluate_elementwise(cut_off, w[fast], t[fast])
    out[~fast] = _evaluate_elementwise(fuel, w[~fast], t[~fast])
    return out


def engine_limits_Nm(pt, engine_speed_rad_s):
    """(maximum, motoring) engine torque at engine speeds (any array shape), N m."""
    return _evaluate_elementwise(_engine_functions(pt.engine)[1], engine_speed_rad_s)
