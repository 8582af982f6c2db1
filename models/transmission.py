"""Numbers from the layout expressions: CasADi Functions, rootfinders, vectorised maps.

One source of truth: `models.layouts.backward` builds the expressions; this module
wraps them, unchanged, in `casadi.Function`s. The implicit CVT torque is found by
CasADi's Newton rootfinder (with line search) on the residual the NLP also carries:

* backward: (input speed, output torque, ratio) -> input torque and losses;
* forward:  (input speed, input torque, ratio) -> output torque and losses, a 2-unknown
  rootfinder on (output torque, CVT torque).

In the thesis variant the CVT torque is solved as T_rated * exp(x): its loss fit
(Eq. 3-31) is singular at zero torque and has a spurious root at tiny negative torque,
so the unknown is kept positive by construction.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pandas as pd

from models import cvt, layouts
from models.compiled import compiled, evaluate
from models.parameters import TransmissionParameters, variant
from models.units import rad_s_to_rpm

#: residual tolerance of the rootfinders, N m
ROOT_TOLERANCE_Nm = 1e-10
_OUTPUTS = ("torque_in_Nm", "torque_out_Nm", "speed_out_rad_s", "cvt_ratio", "cvt_torque_in_Nm",
            "cvt_torque_out_Nm", "cvt_residual_Nm")


class SolverError(RuntimeError):
    """A rootfinder or optimiser that did not converge; the message says where."""


def efficiency(power_in_W, power_out_W):
    """Useful power delivered over power supplied, in [0, 1].

    Traction (power in at the input, out at the output): P_out / P_in. Overrun (power
    in at the output, delivered to the input): P_in / P_out. Power entering at both
    ends (the transmission's drag exceeds what one side supplies): 0, nothing useful.
    """
    p_in = np.asarray(power_in_W, dtype=float)
    p_out = np.asarray(power_out_W, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        traction = np.where((p_in > 0) & (p_out >= 0), p_out / np.where(p_in > 0, p_in, 1.0), 0.0)
        overrun = np.where((p_in <= 0) & (p_out < 0), p_in / np.where(p_out < 0, p_out, 1.0), 0.0)
    return traction + overrun


@dataclass(frozen=True)
class TransmissionModel:
    """One layout in one mode with one parameter variant: expressions and numbers."""

    layout: str
    mode: str
    params: TransmissionParameters

    def __post_init__(self):
        layouts.check_mode(layouts.layout(self.layout), self.mode)

    @property
    def positive_cvt_torque(self) -> bool:
        """True for the thesis's CVT fit, defined for positive input torque only."""
        return self.params.cvt.regularise_below_torque_fraction is None

    def point(self, speed_in_rad_s, torque_out_Nm, ratio, cvt_torque_in_Nm, ratio_rate_per_s=0.0):
        """The backward expressions (symbolic or numeric), see `models.layouts.backward`."""
        return layouts.backward(self.layout, self.mode, self.params, speed_in_rad_s, torque_out_Nm,
                                ratio, cvt_torque_in_Nm, ratio_rate_per_s)

    def _cvt_torque(self, x):
        return self.params.cvt.rated_torque_Nm * ca.exp(x) if self.positive_cvt_torque else x

    def _cvt_unknown(self, torque_Nm):
        if self.positive_cvt_torque:
            return np.log(np.maximum(torque_Nm, 1e-6) / self.params.cvt.rated_torque_Nm)
        return torque_Nm

    def _outputs(self, w, t_out, r, t_cvt, rate):
        bp = self.point(w, t_out, r, t_cvt, rate)
        values = [bp.torque_in_Nm, t_out, bp.speed_out_rad_s, bp.cvt_ratio, t_cvt, bp.cvt_output_torque_Nm,
                  bp.cvt_residual_Nm]
        return values + [bp.losses_W[c] for c in layouts.LOSS_COMPONENTS]

    @functools.cached_property
    def backward_function(self) -> ca.Function:
        """(speed_in, torque_out, ratio, ratio_rate, guess) -> outputs, CVT torque by rootfinder."""
        w, t_out, r, rate, x = (ca.SX.sym(n) for n in ("w", "t_out", "r", "rate", "x"))
        bp = self.point(w, t_out, r, self._cvt_torque(x), rate)
        residual = ca.Function("cvt_residual", [x, ca.vertcat(w, t_out, r, rate)], [bp.cvt_residual_Nm])
        root = ca.rootfinder("cvt_root", "newton", residual,
                             {"abstol": ROOT_TOLERANCE_Nm, "max_iter": 100, "error_on_fail": False})
        guess = ca.MX.sym("guess")
        p = ca.MX.sym("p", 4)
        x_sol = root(guess, p)
        outs = ca.Function("outs", [w, t_out, r, rate, x], self._outputs(w, t_out, r, self._cvt_torque(x), rate))
        return ca.Function("backward", [p, guess], [ca.vertcat(*outs(p[0], p[1], p[2], p[3], x_sol))])

    @functools.cached_property
    def forward_function(self) -> ca.Function:
        """(speed_in, torque_in, ratio, ratio_rate, guess[2]) -> outputs, by a 2-unknown rootfinder."""
        w, t_in, r, rate = (ca.SX.sym(n) for n in ("w", "t_in", "r", "rate"))
        x = ca.SX.sym("x", 2)  # output torque, CVT unknown
        bp = self.point(w, x[0], r, self._cvt_torque(x[1]), rate)
        g = ca.Function("g", [x, ca.vertcat(w, t_in, r, rate)], [ca.vertcat(bp.torque_in_Nm - t_in, bp.cvt_residual_Nm)])
        root = ca.rootfinder("forward_root", "newton", g,
                             {"abstol": ROOT_TOLERANCE_Nm, "max_iter": 100, "error_on_fail": False})
        guess = ca.MX.sym("guess", 2)
        p = ca.MX.sym("p", 4)
        x_sol = root(guess, p)
        xs = ca.SX.sym("xs", 2)
        outs = ca.Function("outs", [w, r, rate, xs], self._outputs(w, xs[0], r, self._cvt_torque(xs[1]), rate))
        return ca.Function("forward", [p, guess], [ca.vertcat(*outs(p[0], p[2], p[3], x_sol))])

    def _cvt_guess(self, w, t_cvt_out, cvt_ratio):
        """Starting CVT torque: lossless-plus-10 % torque plus the no-load drag (or the thesis's idle drag)."""
        p = self.params.cvt
        drag = np.asarray(cvt.no_load_torque_Nm(w, p), dtype=float)
        if self.positive_cvt_torque:
            drag = 5.0 * np.sqrt(np.maximum(w, 1.0) / (p.rated_speed_rad_s / 4.0))
        return t_cvt_out / cvt_ratio / 0.9 + drag

    def solve_backward(self, speed_in_rad_s, torque_out_Nm, ratio, ratio_rate_per_s=0.0) -> pd.DataFrame:
        """Input torque and component losses for given output torques (vectorised)."""
        w, t_out, r, rate = np.broadcast_arrays(*(np.atleast_1d(np.asarray(a, dtype=float)) for a in
                                                 (speed_in_rad_s, torque_out_Nm, ratio, ratio_rate_per_s)))
        params = np.vstack([w, t_out, r, rate])
        n = w.size
        # the CVT output torque does not depend on the CVT torque: one direct pass gives it
        first = self._frame(self._direct(params, self._cvt_unknown(np.full(n, 10.0))), check=False)
        guess = self._cvt_guess(w, first["cvt_torque_out_Nm"].to_numpy(), first["cvt_ratio"].to_numpy())
        values = self._map(self.backward_function, params, self._cvt_unknown(guess)[None, :])
        failed = ~(np.abs(values[_OUTPUTS.index("cvt_residual_Nm")]) <= ROOT_TOLERANCE_Nm * 1e3)
        if failed.any():
            values[:, failed] = self._bisect(params[:, failed])
        return self._frame(values)

    def _bisect_forward(self, w, t_in, r, rate) -> pd.DataFrame:
        """Output torque for an input torque by bisection on T_in(T_out), which rises monotonically."""
        big = 10.0 * self.params.cvt.rated_torque_Nm * r
        lo, hi = -big, big
        for _ in range(120):
            mid = 0.5 * (lo + hi)
            above = self.solve_backward(w, mid, r, rate)["torque_in_Nm"].to_numpy() >= t_in
            new_lo, new_hi = np.where(above, lo, mid), np.where(above, mid, hi)
            if np.array_equal(new_lo, lo) and np.array_equal(new_hi, hi):
                break  # a fixed point (neighbouring floats): every further step is the same
            lo, hi = new_lo, new_hi
        return self.solve_backward(w, hi, r, rate)

    def _bisect(self, params):
        """Fallback where Newton fails: bisection on the monotone CVT residual.

        It returns the smallest CVT torque whose output meets the demand, which is also
        what the thesis's 0.001 N m search finds where its fit jumps (Eqs. 3-25/3-27 at
        t = 0.3 and 0.5) and no exact root exists.
        """
        n = params.shape[1]
        rated = self.params.cvt.rated_torque_Nm
        lo = np.full(n, self._cvt_unknown(1e-6) if self.positive_cvt_torque else -10.0 * rated)
        hi = np.full(n, self._cvt_unknown(10.0 * rated))
        k = _OUTPUTS.index("cvt_residual_Nm")
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            r = self._direct(params, mid)[k]
            new_lo, new_hi = np.where(r < 0, mid, lo), np.where(r < 0, hi, mid)
            if np.array_equal(new_lo, lo) and np.array_equal(new_hi, hi):
                break  # a fixed point (neighbouring floats): every further step is the same
            lo, hi = new_lo, new_hi
        return self._direct(params, hi)

    def solve_forward(self, speed_in_rad_s, torque_in_Nm, ratio, ratio_rate_per_s=0.0) -> pd.DataFrame:
        """Output torque and component losses for given input torques (vectorised)."""
        w, t_in, r, rate = np.broadcast_arrays(*(np.atleast_1d(np.asarray(a, dtype=float)) for a in
                                                (speed_in_rad_s, torque_in_Nm, ratio, ratio_rate_per_s)))
        # guess: a backward solve at a lossless-ish output torque, then a secant step
        probe = self.solve_backward(w, 0.9 * t_in * r, r, rate)
        zero = self.solve_backward(w, 0.0 * t_in, r, rate)
        slope = (probe["torque_in_Nm"].to_numpy() - zero["torque_in_Nm"].to_numpy()) / np.where(
            t_in == 0, 1.0, 0.9 * t_in * r)
        slope = np.where(np.abs(slope) > 1e-9, slope, 1.0 / r)
        t_out0 = (t_in - zero["torque_in_Nm"].to_numpy()) / slope
        mid = self.solve_backward(w, t_out0, r, rate)
        guess = np.vstack([t_out0, self._cvt_unknown(mid["cvt_torque_in_Nm"].to_numpy())])
        params = np.vstack([w, t_in, r, rate])
        result = self._frame(self._map(self.forward_function, params, guess), check=False)
        bad = ~(np.abs(result["torque_in_Nm"].to_numpy() - t_in) <= 1e-8 * np.maximum(1.0, np.abs(t_in)))
        bad |= ~(np.abs(result["cvt_residual_Nm"].to_numpy()) <= 1e3 * ROOT_TOLERANCE_Nm)
        if bad.any():  # Newton failed (the thesis's fit jumps): bisect on the monotone backward map
            result.iloc[np.flatnonzero(bad)] = self._bisect_forward(w[bad], t_in[bad], r[bad], rate[bad]).to_numpy()
        result = self._frame(result.to_numpy().T)
        bad = ~(np.abs(result["torque_in_Nm"].to_numpy() - t_in) <= 1e-6 * np.maximum(1.0, np.abs(t_in)))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise SolverError(f"{self.layout}/{self.mode}: forward solve did not converge at input speed "
                              f"{rad_s_to_rpm(w[i]):.6g} rpm, torque {t_in[i]:.6g} N m, ratio {r[i]:.6g}")
        return result

    @functools.cached_property
    def direct_function(self):
        """(speed_in, torque_out, ratio, ratio_rate, CVT unknown) -> outputs, no solve; scalars,
        compiled in the background (`models.compiled`)."""
        w, t_out, r, rate, x = (ca.SX.sym(n) for n in ("w", "t_out", "r", "rate", "x"))
        outs = self._outputs(w, t_out, r, self._cvt_torque(x), rate)
        return compiled(ca.Function("direct", [w, t_out, r, rate, x], [ca.SX(o) for o in outs]), background=True)

    def _direct(self, params, unknowns) -> np.ndarray:
        """`direct_function` on columns of ``params`` (4 x n) and ``unknowns`` (n): outputs x n."""
        return np.array(evaluate(self.direct_function, *params, np.ravel(unknowns)))

    @staticmethod
    def _map(function, params, unknowns):
        return np.asarray(function.map(params.shape[1])(params, unknowns), dtype=float)

    def _frame(self, values, check=True) -> pd.DataFrame:
        names = _OUTPUTS + tuple(f"loss_{c}_W" for c in layouts.LOSS_COMPONENTS)
        frame = pd.DataFrame(dict(zip(names, values)))
        bad = ~np.isfinite(frame["cvt_residual_Nm"]) | (np.abs(frame["cvt_residual_Nm"]) > 1e3 * ROOT_TOLERANCE_Nm)
        if self.params.cvt.polynomial_joins == "step":  # the thesis's fit jumps: no exact root there
            t = frame["cvt_torque_in_Nm"] / self.params.cvt.rated_torque_Nm
            at_jump = (np.abs(t - cvt.ETA_25_JOIN) < 1e-9) | (np.abs(t - cvt.ETA_04_JOIN) < 1e-9)
            bad &= ~(at_jump & (frame["cvt_residual_Nm"] > 0))
        if check and bad.any():
            raise SolverError(f"{self.layout}/{self.mode}: the CVT torque did not converge at "
                              f"{int(bad.sum())} of {len(frame)} points (first: row {int(np.flatnonzero(bad)[0])})")
        return frame


@functools.lru_cache(maxsize=256)
def model(layout: str, mode: str, model_variant: str | TransmissionParameters = "default") -> TransmissionModel:
    """The cached `TransmissionModel` of a layout, mode and variant (a name or its parameters)."""
    params = variant(model_variant) if isinstance(model_variant, str) else model_variant
    return TransmissionModel(layout, mode, params)
