"""Fuel model of a 1.4 l naturally aspirated spark-ignition engine (smooth, C1 or better).

Willans approximation with speed-dependent efficiency and friction (Guzzella &
Sciarretta 2013, Ch. 3, "Willans approximation"; Guzzella & Onder 2010, Ch. 2), in
mean-effective-pressure form for a four-stroke engine of displacement ``V_d``:

* brake mean effective pressure  ``p_me = 4 pi T / V_d``
* fuel mean effective pressure   ``p_mf = 4 pi H_l m_f / (V_d omega)``
* mean piston speed              ``c_m = S omega / pi``
* Willans relation               ``p_me = e0(c_m) p_mf - e1 p_mf**2 - p_me0(c_m)``

  with ``e0 = e00 + e01 c_m + e02 c_m**2`` and ``p_me0 = p_me00 + p_me02 c_m**2``.

This is the form and the coefficient set of the JRC vehicle simulator CO2MPAS
(``_ABC`` in ``co2mpas/core/model/physical/engine/fc.py``: ``bmep = A p_mf**2 + B p_mf
+ C``, ``A = a2``, ``B = a + b c_m + c c_m**2``, ``C = l + l2 c_m**2``), with its
initial-guess values for a "positive natural aspiration" engine
(``co2mpas/core/model/physical/defaults.py``, ``CO2_PARAMS``). The ``e1`` term
(efficiency falling with load) is what keeps the minimum BSFC realistic; without it a
Willans line with ``e0 ~ 0.5`` would give ~195 g/kWh.

Inverting for the fuel (the root that tends to ``x / e0`` as ``e1 -> 0``):
``p_mf = 2 x / (e0 + sqrt(e0**2 - 4 e1 x))``, ``x = p_me + p_me0``. Beyond the load
where the square root falls to a tenth of ``e0`` (about 15 bar bmep, ~144 N m, outside
the torque envelope, where the argument is >= 0.083) the root is continued by its
tangent, so the model is finite and C1 for any torque an optimiser may try.

Fuel cut-off on overrun: at ``x = 0`` the fuel is zero and the brake torque equals the
motoring torque ``-p_me0 V_d / (4 pi)``; below it ``p_mf`` would turn negative. The
model uses ``softplus(p_mf, eps)`` instead of ``max(p_mf, 0)``: fuel >= 0 everywhere,
C-infinity, and it exceeds the exact cut-off by at most ``eps ln 2`` of fuel mep, at the
motoring torque itself (with the default ``eps = 0.05 bar``: 0.035 bar, i.e.
~0.7 mg/s at 800 rpm, 0.7 % of the idle fuel), fading as ``eps exp(-|p_mf|/eps)``
away from it (< 1e-13 of the value above ``p_mf = 30 eps = 1.5 bar``).

The cut-off's recovery speed (``fuel_cutoff_recovery_speed_rad_s``; 0, the default, for the
thesis's engine: cut down to any speed): below it a production engine is fuelled again on
overrun, whatever the torque asked of it (e.g. "fuel injection starts again when the engine
speed decreases to less than 1,200 RPM", GM's service information of the 2007 Pontiac Vibe's
Toyota-built 1.8 l). :func:`fuel_rate_kg_s` then burns at least the fuel of zero brake torque
at that speed, ``m_f + s(omega) softplus(m_f(omega, 0) - m_f, eps)`` with ``s`` a tanh step
from 1 below the recovery speed to 0 above it (width `RECOVERY_BLEND_RAD_S`; below 3e-3 three
widths above it, exactly 0 `RECOVERY_OFF_WIDTHS` above: :func:`recovery_off_speed_rad_s`):
C-infinity, ``>= m_f`` everywhere, equal to it (within ``eps ln 2``) at and above zero torque. The braking the chain asks of the engine is still its motoring torque (the
friction brakes' share is not recomputed there: the fuel is right, the brakes' energy
understated by that engine braking at low speed).

Speeds are in rad/s, torques in N m, fuel in kg/s (g/kWh only in
:func:`bsfc_g_kWh`, rpm only in `ocp.engine_figure.fuel_map_figure`). All functions accept CasADi
symbols or floats/NumPy arrays (:func:`models.smooth.symbolic_or_numeric`). The model
is valid for ``0 <= speed``; the idle and maximum speeds are bounds for the caller (the
optimiser) to impose, they are not enforced here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import casadi as ca
import numpy as np

from models import parameters_base
from models.engine_checks import check_engine_parameters
from models.fuel_map import FuelMap, map_fuel_rate_kg_s, map_full_load_torque_Nm, map_motoring_torque_Nm
from models.smooth import smooth_min, softplus, symbolic_or_numeric
from models.units import rpm_to_rad_s

__all__ = [
    "EngineParameters",
    "mean_piston_speed_m_s",
    "friction_mep_Pa",
    "fuel_mep_Pa",
    "fuel_rate_kg_s",
    "cut_off_fuel_rate_kg_s",
    "recovery_off_speed_rad_s",
    "idle_fuel_rate_kg_s",
    "full_load_torque_Nm",
    "max_torque_Nm",
    "motoring_torque_Nm",
    "bsfc_g_kWh",
    "bsfc_minimum",
    "kinetic_energy_J",
]

_FOUR_PI = 4.0 * math.pi
_J_PER_KWH = 3.6e6
_G_PER_KG = 1.0e3
_PA_PER_BAR = 1.0e5
#: width of the tanh step at the fuel cut-off's recovery speed, rad/s (about 50 rpm; a model
#: choice, ten of the DP's 0.5 rad/s fuel-table steps)
RECOVERY_BLEND_RAD_S = 5.0
#: smoothing of the fuel floor below the recovery speed, kg/s (at zero torque ``eps ln 2``, about
#: 0.1 % of a small engine's idle fuel)
RECOVERY_SMOOTHING_KG_S = 1.0e-7
#: blend widths above the recovery speed from which the recovery's tanh step is exactly 0.0
#: (``tanh(x)`` rounds to 1.0 in double precision for ``x`` above about 19.1)
RECOVERY_OFF_WIDTHS = 20.0


@dataclass(frozen=True)
class EngineParameters:
    """Parameters of the 1.4 l SI engine (SI units; the unit is in each field name).

    Geometry - VW EA111 1.4 16V (1390 cm3, bore 76.5 mm, stroke 75.6 mm, 55 kW,
    126 N m; manufacturer data as compiled at motorxpertisehub.com, "Volkswagen 1.4
    MPI engine"):

    * ``displacement_m3`` 1.390e-3, ``stroke_m`` 0.0756.

    Fuel - gasoline lower heating value 43.2 MJ/kg (CO2MPAS ``defaults.py``,
    ``default_fuel_lower_heating_value``; Heywood 1988, App. D, lists 44 MJ/kg for a
    reference gasoline, ADVISOR 42.6 MJ/kg): ``fuel_lower_heating_value_J_kg``.

    Willans coefficients - CO2MPAS initial guess, "positive natural aspiration"
    (``a, b, c, a2, l, l2`` = 0.4851, 0.01193 s/m, -0.00065 s2/m2, -0.00385 1/bar,
    -2.39882 bar, -0.00286 bar s2/m2), converted to Pa:

    * ``willans_e00`` 0.4851, ``willans_e01_s_m`` 0.01193, ``willans_e02_s2_m2``
      -0.00065, ``willans_e1_per_Pa`` 3.85e-8 (= 0.00385 / bar),
    * ``friction_pme00_Pa`` 2.39882e5, ``friction_pme02_Pa_s2_m2`` 286.0.

    Full-load curve ``T_fl = T_pk (1 - k (1 - omega/omega_pk)**2)`` through the
    EA111's 126 N m, placed at 3800 rpm, and 66 N m at idle: 10 % of 55 kW rated
    power at idle speed, the idle point of CO2MPAS's normalised full-load power curve
    for positive-ignition engines (``default_full_load_speeds_and_powers``):

    * ``full_load_peak_torque_Nm`` 126, ``full_load_peak_speed_rad_s`` 3800 rpm,
      ``full_load_idle_torque_Nm`` 66.

    Envelope - the CVT's ratings (project brief): ``torque_cap_Nm`` 120 N m input
    torque, ``max_speed_rad_s`` 4000 rpm; ``idle_speed_rad_s`` 800 rpm (typical warm
    idle of a small SI engine, e.g. ADVISOR's maps start at 700-800 rpm).

    Inertia - engine with flywheel, ``inertia_kg_m2`` 0.15: between ADVISOR's generic
    0.1 kg m2 (``fc_inertia``, "unknown") and the CO2MPAS correlation
    ``0.05 + 0.1 V_d[l]`` = 0.19 kg m2 for 1.39 l (``calculate_engine_moment_inertia``).

    Smoothing (this model's choices, see the module docstring for the errors):
    ``fuel_cutoff_smoothing_Pa`` 5e3 (0.05 bar), ``torque_cap_smoothing_Nm`` 2.0
    (max torque at most 1 N m below the exact ``min(T_fl, cap)``).
    """

    displacement_m3: float = 1.390e-3
    stroke_m: float = 0.0756
    fuel_lower_heating_value_J_kg: float = 43.2e6
    willans_e00: float = 0.4851
    willans_e01_s_m: float = 0.01193
    willans_e02_s2_m2: float = -0.00065
    willans_e1_per_Pa: float = 0.00385 / _PA_PER_BAR
    friction_pme00_Pa: float = 2.39882 * _PA_PER_BAR
    friction_pme02_Pa_s2_m2: float = 0.00286 * _PA_PER_BAR
    full_load_peak_torque_Nm: float = 126.0
    full_load_peak_speed_rad_s: float = rpm_to_rad_s(3800.0)
    full_load_idle_torque_Nm: float = 66.0
    torque_cap_Nm: float = 120.0
    idle_speed_rad_s: float = rpm_to_rad_s(800.0)
    max_speed_rad_s: float = rpm_to_rad_s(4000.0)
    inertia_kg_m2: float = 0.15
    fuel_cutoff_smoothing_Pa: float = 5.0e3
    torque_cap_smoothing_Nm: float = 2.0
    #: below this engine speed the overrun fuel cut-off ends: the engine burns at least its fuel
    #: of zero brake torque (module docstring); 0: cut down to any speed (the thesis's engine)
    fuel_cutoff_recovery_speed_rad_s: float = 0.0
    #: an engine known by its measured fuel map instead of the Willans model (`models.fuel_map`):
    #: fuel, full-load and motoring torque from the map; the Willans and full-load fields unused
    fuel_map: FuelMap | None = None
    #: the map resized: torques and fuel in proportion at equal speed (the displacement ratio)
    fuel_map_scale: float = 1.0
    #: the map's full-load curve alone scaled (to a rated power)
    full_load_scale: float = 1.0

    #: the fields of the Willans model (and its parabolic full-load curve), unused with a fuel map
    WILLANS_FIELDS = (
        "stroke_m",
        "willans_e00",
        "willans_e01_s_m",
        "willans_e02_s2_m2",
        "willans_e1_per_Pa",
        "friction_pme00_Pa",
        "friction_pme02_Pa_s2_m2",
        "full_load_peak_torque_Nm",
        "full_load_peak_speed_rad_s",
        "full_load_idle_torque_Nm",
        "fuel_cutoff_smoothing_Pa",
    )

    def __post_init__(self):
        check_engine_parameters(self)

    @property
    def peak_torque_Nm(self) -> float:
        """The full-load curve's peak torque, N m (from idle to the maximum speed)."""
        return self.peak_torque()[1]

    def peak_torque(self) -> tuple[float, float]:
        """(speed, torque) of the full-load curve's peak between idle and the maximum speed."""
        if self.fuel_map is None:
            w = min(self.full_load_peak_speed_rad_s, self.max_speed_rad_s)
            return float(w), float(full_load_torque_Nm(w, self))
        w = np.linspace(self.idle_speed_rad_s, self.max_speed_rad_s, 401)
        t = np.asarray(full_load_torque_Nm(w, self), dtype=float)
        return float(w[np.argmax(t)]), float(np.max(t))

    @classmethod
    def from_dict(cls, values: Mapping[str, Any], base: "EngineParameters | None" = None) -> "EngineParameters":
        """Build from a mapping (over the defaults or over ``base``).

        Unknown keys raise :class:`models.errors.ModelInputError` naming the nearest
        valid field (``models.parameters_base.from_dict``).
        """
        return parameters_base.from_dict(cls, values, base)


# --- building blocks ----------------------------------------------------------------


@symbolic_or_numeric
def mean_piston_speed_m_s(speed_rad_s, p: EngineParameters):
    """``c_m = 2 S n = S omega / pi`` (Heywood 1988, Eq. 2.2)."""
    return p.stroke_m * speed_rad_s / math.pi


def _willans_e0(cm, p):
    return p.willans_e00 + (p.willans_e01_s_m + p.willans_e02_s2_m2 * cm) * cm


def _friction_mep(cm, p):
    return p.friction_pme00_Pa + p.friction_pme02_Pa_s2_m2 * cm * cm


@symbolic_or_numeric
def friction_mep_Pa(speed_rad_s, p: EngineParameters):
    """Willans offset ``p_me0(c_m) = p_me00 + p_me02 c_m**2`` (friction + pumping), Pa."""
    return _friction_mep(p.stroke_m * speed_rad_s / math.pi, p)


def _fuel_mep_unclipped(speed_rad_s, torque_Nm, p):
    """Root of the Willans relation for ``p_mf``; negative below the motoring torque."""
    cm = p.stroke_m * speed_rad_s / math.pi
    e0 = _willans_e0(cm, p)
    x = _FOUR_PI * torque_Nm / p.displacement_m3 + _friction_mep(cm, p)  # p_me + p_me0
    # Beyond the load where sqrt(disc) falls to a tenth of e0 (about 144 N m, above the
    # envelope) the root is continued by its tangent: finite and C1 for any torque, so
    # that an optimiser's trial points far outside the envelope cannot produce NaN.
    e1 = p.willans_e1_per_Pa
    x_lim = 0.99 * e0 * e0 / (4.0 * e1)
    x_in = ca.fmin(x, x_lim)
    root = 2.0 * x_in / (e0 + ca.sqrt(e0 * e0 - 4.0 * e1 * x_in))
    return ca.if_else(x <= x_lim, root, root + (x - x_lim) / (0.1 * e0))


@symbolic_or_numeric
def fuel_mep_Pa(speed_rad_s, torque_Nm, p: EngineParameters):
    """Fuel mean effective pressure with smooth cut-off, ``softplus(p_mf, eps)``, Pa (> 0)."""
    return softplus(_fuel_mep_unclipped(speed_rad_s, torque_Nm, p), p.fuel_cutoff_smoothing_Pa)


@symbolic_or_numeric
def fuel_rate_kg_s(speed_rad_s, torque_Nm, p: EngineParameters):
    """Fuel mass flow ``m_f = p_mf V_d omega / (4 pi H_l)`` (kg/s) at brake torque ``T``.

    ``>= 0`` for ``speed >= 0``; C1 or better in both arguments everywhere (C-infinity
    inside the envelope), including through the overrun fuel cut-off and its recovery
    speed (module docstring). With a fuel map, the map's expression
    (`models.fuel_map.map_fuel_rate_kg_s`).
    """
    fuel = cut_off_fuel_rate_kg_s(speed_rad_s, torque_Nm, p)
    w_rec = p.fuel_cutoff_recovery_speed_rad_s
    if w_rec <= 0.0:
        return fuel
    fuelled = 0.5 * (1.0 - ca.tanh((speed_rad_s - w_rec) / RECOVERY_BLEND_RAD_S))
    at_zero = cut_off_fuel_rate_kg_s(speed_rad_s, 0.0 * speed_rad_s, p)
    return fuel + fuelled * softplus(at_zero - fuel, RECOVERY_SMOOTHING_KG_S)


def recovery_off_speed_rad_s(p: EngineParameters) -> float:
    """The engine speed at and above which :func:`fuel_rate_kg_s` adds exactly nothing to the
    fuel of the cut-off down to any speed (its recovery step is 0.0 there, so ``m_f + 0``):
    `RECOVERY_OFF_WIDTHS` blend widths above the recovery speed; 0 without one. Above it an
    evaluation may skip the recovery term's second look-up of the fuel and get the same bits."""
    w_rec = p.fuel_cutoff_recovery_speed_rad_s
    return w_rec + RECOVERY_OFF_WIDTHS * RECOVERY_BLEND_RAD_S if w_rec > 0.0 else 0.0


def cut_off_fuel_rate_kg_s(speed_rad_s, torque_Nm, p: EngineParameters):
    """The fuel with the overrun cut-off down to any speed (the map's, or the Willans model's)."""
    if p.fuel_map is not None:
        return map_fuel_rate_kg_s(speed_rad_s, torque_Nm, p.fuel_map, p.fuel_map_scale, p.fuel_lower_heating_value_J_kg)
    p_mf = fuel_mep_Pa(speed_rad_s, torque_Nm, p)
    return p_mf * p.displacement_m3 * speed_rad_s / (_FOUR_PI * p.fuel_lower_heating_value_J_kg)


def idle_fuel_rate_kg_s(p: EngineParameters) -> float:
    """Fuel to hold the engine at idle speed with zero brake torque (kg/s).

    This is the Willans model at ``(idle_speed, 0)``; no further idle rule is applied
    (no extra idle enrichment, no stop-start: the engine burns this whenever the
    vehicle stands still with the engine running).
    """
    return fuel_rate_kg_s(p.idle_speed_rad_s, 0.0, p)


@symbolic_or_numeric
def motoring_torque_Nm(speed_rad_s, p: EngineParameters):
    """Brake torque at zero fuel, ``-p_me0(c_m) V_d / (4 pi)`` (negative), N m; with a fuel map,
    its motoring curve."""
    if p.fuel_map is not None:
        return map_motoring_torque_Nm(speed_rad_s, p.fuel_map, p.fuel_map_scale)
    return -friction_mep_Pa(speed_rad_s, p) * p.displacement_m3 / _FOUR_PI


@symbolic_or_numeric
def full_load_torque_Nm(speed_rad_s, p: EngineParameters):
    """Uncapped full-load curve ``T_pk (1 - k (1 - omega/omega_pk)**2)``, N m.

    ``k`` puts ``full_load_idle_torque_Nm`` at idle speed; quadratic, hence smooth. With a
    fuel map, its full-load curve (`models.fuel_map.map_full_load_torque_Nm`).
    """
    if p.fuel_map is not None:
        return map_full_load_torque_Nm(speed_rad_s, p.fuel_map, p.fuel_map_scale, p.full_load_scale)
    u_idle = 1.0 - p.idle_speed_rad_s / p.full_load_peak_speed_rad_s
    k = (1.0 - p.full_load_idle_torque_Nm / p.full_load_peak_torque_Nm) / (u_idle * u_idle)
    u = 1.0 - speed_rad_s / p.full_load_peak_speed_rad_s
    return p.full_load_peak_torque_Nm * (1.0 - k * u * u)


@symbolic_or_numeric
def max_torque_Nm(speed_rad_s, p: EngineParameters):
    """Available brake torque: ``smooth_min(T_fl(omega), torque_cap, eps)``, N m.

    Never above the full-load curve nor the cap; at most ``eps/2`` (1 N m) below the
    exact minimum, where the two cross.
    """
    return smooth_min(full_load_torque_Nm(speed_rad_s, p), p.torque_cap_Nm, p.torque_cap_smoothing_Nm)


@symbolic_or_numeric
def bsfc_g_kWh(speed_rad_s, torque_Nm, p: EngineParameters):
    """Brake-specific fuel consumption, g/kWh (an edge helper for reports).

    NaN where the brake power ``T omega`` is not positive.
    """
    power_W = torque_Nm * speed_rad_s
    positive = power_W > 0.0
    safe_power_W = ca.if_else(positive, power_W, 1.0)
    bsfc = fuel_rate_kg_s(speed_rad_s, torque_Nm, p) / safe_power_W * (_G_PER_KG * _J_PER_KWH)
    return ca.if_else(positive, bsfc, np.nan)


def bsfc_minimum(p: EngineParameters, n_speed: int = 161, n_torque: int = 161):
    """Grid search of the lowest BSFC over ``idle..max speed`` x ``0..max_torque``.

    Returns ``(speed_rad_s, torque_Nm, bsfc_g_kWh)``.
    """
    speed = np.linspace(p.idle_speed_rad_s, p.max_speed_rad_s, n_speed)
    fraction = np.linspace(0.0, 1.0, n_torque)[1:]
    w, f = np.meshgrid(speed, fraction, indexing="ij")
    torque = f * max_torque_Nm(w, p)
    bsfc = bsfc_g_kWh(w, torque, p)
    i = np.unravel_index(np.nanargmin(bsfc), bsfc.shape)
    return float(w[i]), float(torque[i]), float(bsfc[i])


@symbolic_or_numeric
def kinetic_energy_J(speed_rad_s, p: EngineParameters):
    """Kinetic energy of the engine's rotating parts, ``J omega**2 / 2``, J."""
    return 0.5 * p.inertia_kg_m2 * speed_rad_s * speed_rad_s
