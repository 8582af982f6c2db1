"""The powertrain chain of one interval: symbolic identity, numeric evaluators, braking and clutch rules."""

import casadi as ca
import numpy as np
import pytest

from cvpst.errors import USER_ERRORS
from drive_cycles import DriveCycle
from models import compiled as compiled_code
from models import engine as engine_model
from models.layouts import LAYOUTS, drive_ratio_range
from models.parameters import DEFAULT
from models.candidate import pump_rate_power_W
from models.evaluation import evaluate_schedule
from models.powertrain import (
    CONSTRAINT_NAMES,
    LOSS_COMPONENTS,
    POINT_FIELDS,
    POINT_INPUTS,
    TraceMissError,
    evaluate_points,
    inertia_power_W,
    point,
    point_function,
    powertrain,
)
from models.transmission import model as transmission_model
from models.vehicle import wheel_demand

MODES = [(name, mode) for name, lay in LAYOUTS.items() for mode in lay.modes]
LOSSES = [f"loss_{c}_W" for c in LOSS_COMPONENTS]


def balance_residual(values):
    """engine power - (wheel + brakes + inertia + losses), relative to the largest term."""
    losses = sum(values[c] for c in LOSSES)
    residual = values["engine_power_W"] - (
        values["wheel_power_W"] + values["brake_power_W"] + values["engine_inertia_power_W"] + losses
    )
    scale = np.maximum.reduce(
        [
            np.abs(values["engine_power_W"]),
            np.abs(values["wheel_power_W"]),
            np.abs(values["brake_power_W"]),
            np.ones_like(residual),
        ]
    )
    return np.abs(residual) / scale


def ramp_cycle(v_top_kmh=60.0, accel_s=20, cruise_s=30, brake_s=15, stand_s=3):
    """Stand, accelerate, cruise, brake to a stop, stand (1 Hz)."""
    v = (
        [0.0] * stand_s
        + list(np.linspace(0, v_top_kmh, accel_s + 1))
        + [v_top_kmh] * cruise_s
        + list(np.linspace(v_top_kmh, 0, brake_s + 1))
        + [0.0] * stand_s
    )
    return DriveCycle.from_kmh("ramp", np.arange(len(v), dtype=float), v)


@pytest.mark.parametrize("layout, mode", MODES)
def test_energy_identity_holds_symbolically(layout, mode):
    """P_e = P_w + P_brake + P_J + sum(losses) for any values, converged CVT torque or not."""
    pt = powertrain(layout)
    syms = [ca.SX.sym(n) for n in ("w_w", "t_w", "r", "t_cvt", "t_b", "w_prev", "dt", "rate", "w_e")]
    p = point(pt, mode, *syms, ratio_rate_max_per_s=1.0)
    residual = p.engine_power_W - (
        p.wheel_power_W + p.brake_power_W + p.engine_inertia_power_W + sum(p.losses_W.values())
    )
    f = ca.Function("r", syms, [residual, p.engine_power_W])
    rng = np.random.default_rng(1)
    lo = [1.0, -600.0, drive_ratio_range(layout, DEFAULT)[0], -50.0, 0.0, 80.0, 0.5, -1.0, 90.0]
    hi = [140.0, 800.0, drive_ratio_range(layout, DEFAULT)[1], 80.0, 300.0, 400.0, 2.0, 1.0, 400.0]
    for _ in range(50):
        r, power = (float(v) for v in f(*rng.uniform(lo, hi)))
        assert abs(r) <= 1e-9 * max(1.0, abs(power))
    assert set(p.losses_W) == set(LOSS_COMPONENTS)
    assert (
        {"cvt_residual", "engine_torque_max", "engine_torque_min", "engine_speed_max", "ratio_rate"}
        <= set(p.constraints)
        <= set(CONSTRAINT_NAMES)
    )
    assert ("clutch_slip_driving" in p.constraints) == (mode != "neutral")
    assert ("lock_ratio" in p.constraints) == (mode == "lock")


def test_point_function_is_the_point_expression():
    pt = powertrain("modified_cvpst")
    args = dict(
        wheel_speed_rad_s=30.0,
        wheel_torque_Nm=200.0,
        ratio=1.6,
        cvt_torque_in_Nm=20.0,
        brake_torque_Nm=0.0,
        engine_speed_prev_rad_s=140.0,
        dt_s=1.0,
        ratio_rate_per_s=0.1,
        engine_speed_rad_s=None,
        ratio_rate_max_per_s=1.0,
    )
    syms = {k: ca.SX.sym(k) for k in args if k != "engine_speed_rad_s"}
    p = point(pt, "split", **syms)
    f = ca.Function("f", list(syms.values()), [p.fuel_rate_kg_s, p.engine_torque_Nm])
    fuel, torque = (float(v) for v in f(*[args[k] for k in syms]))
    w_e = 30.0 * pt.driveline.final_drive_ratio * 1.6  # locked clutch: engine at the input speed
    frame = evaluate_points(pt, "split", **{**args, "engine_speed_rad_s": w_e})
    assert frame.fuel_rate_kg_s[0] == pytest.approx(fuel, rel=1e-12)
    assert frame.engine_torque_Nm[0] == pytest.approx(torque, rel=1e-12)
    assert point_function(pt, "split").n_out() == len(POINT_FIELDS) + len(CONSTRAINT_NAMES)
    assert point_function(pt, "split").n_in() == len(POINT_INPUTS)


@pytest.mark.parametrize("layout, mode", [m for m in MODES if m[1] != "neutral"] + [("cvpst", "neutral")])
def test_vectorised_newton_agrees_with_bisection_and_forward_inverts_backward(layout, mode):
    rng = np.random.default_rng(2)
    n = 40
    w = rng.uniform(90.0, 400.0, n)
    t_out = np.zeros(n) if mode == "neutral" else rng.uniform(-60.0, 150.0, n)
    r = np.ones(n) if mode in ("lock", "neutral") else rng.uniform(*drive_ratio_range(layout, DEFAULT), n)
    rate = rng.uniform(-0.5, 0.5, n)
    tm = transmission_model(layout, mode)
    t_in, t_cvt = tm.backward_torques(w, t_out, r, rate)
    if tm.carries_cvt_torque:  # the independent method: bisection on the monotone residual
        np.testing.assert_allclose(t_cvt, tm._bisect(w, t_out, r, rate), rtol=1e-9, atol=1e-9)
    frame = tm.solve_backward(w, t_out, r, rate)
    np.testing.assert_array_equal(frame.torque_in_Nm, t_in)
    if mode != "neutral":  # and forward: back to the output torque from the input torque
        t_back, _ = tm.forward_torques(w, t_in, r, rate, 0.9 * t_out, 0.9 * t_cvt)
        np.testing.assert_allclose(t_back, t_out, rtol=1e-8, atol=1e-7)
        np.testing.assert_allclose(tm.solve_forward(w, t_in, r, rate).torque_out_Nm, t_out, rtol=1e-8, atol=1e-7)


def test_pump_ratio_rate_term_is_additive():
    tm = transmission_model("cvpst", "split")
    w, t_out, r = np.full(5, 200.0), np.full(5, 60.0), np.linspace(1.2, 2.8, 5)
    rate = np.array([-1.0, -0.3, 0.0, 0.4, 1.0])
    moving = tm.solve_backward(w, t_out, r, rate).torque_in_Nm.to_numpy()
    steady = tm.solve_backward(w, t_out, r, 0.0).torque_in_Nm.to_numpy()
    from models import pump

    extra = pump_rate_power_W(powertrain("cvpst"), "split", rate) * np.asarray(pump.torque_per_W(w, tm.params.pump))
    np.testing.assert_allclose(moving - steady, extra, atol=1e-9)
    assert np.all(extra[rate != 0] > 0)


def test_inertia_power_telescopes():
    e = engine_model.EngineParameters()
    w = np.array([83.8, 120.0, 250.0, 180.0, 90.0])
    dt = np.array([1.0, 0.5, 2.0, 1.0])
    energy = np.sum(inertia_power_W(w[:-1], w[1:], dt, e) * dt)
    assert energy == pytest.approx(0.5 * e.inertia_kg_m2 * (w[-1] ** 2 - w[0] ** 2), rel=1e-12)


def test_schedule_with_a_trace_miss():
    """A launch far beyond the engine: TraceMissError naming the time, or delivered power."""
    pt = powertrain("cvpst")
    v = [0.0, 0.0, 30.0, 60.0, 60.0]  # km/h: 8 m/s^2
    demand = wheel_demand(DriveCycle.from_kmh("steep", np.arange(5.0), v), pt.vehicle)
    modes = ["neutral", "split", "split", "split"]
    ratios = [3.0, 3.0, 2.0, 1.2]
    floor = [pt.engine.idle_speed_rad_s, 300.0, pt.engine.idle_speed_rad_s, pt.engine.idle_speed_rad_s]
    with pytest.raises(TraceMissError, match=r"t = 1 s") as caught:
        evaluate_schedule(pt, demand, modes, ratios, floor)
    assert isinstance(caught.value, ValueError) and isinstance(caught.value, USER_ERRORS)
    assert (caught.value.misses.available_W < caught.value.misses.demand_W).all()
    frame = evaluate_schedule(pt, demand, modes, ratios, floor, allow_trace_miss=True)
    assert frame.trace_miss.sum() == len(caught.value.misses)
    missed = frame[frame.trace_miss]
    assert (missed.power_short_W > 0).all()
    np.testing.assert_allclose(missed.engine_torque_Nm, missed.max_torque_Nm, atol=1e-7)
    assert np.all(balance_residual(frame) <= 1e-9)


def test_schedule_with_given_engine_speeds_slips_the_clutch_anywhere_in_traction():
    """An optimiser's schedule: engine speeds as decisions, clutch slipping above the input speed."""
    pt = powertrain("cvpst")
    demand = wheel_demand(ramp_cycle(), pt.vehicle)
    n = len(demand.dt_s)
    moving = demand.wheel_speed_rad_s > 0
    modes = np.where(moving, "split", "neutral")
    ratios = np.full(n, 2.0)
    w_in = demand.wheel_speed_rad_s * pt.driveline.final_drive_ratio * ratios
    speeds = np.where(moving, np.maximum(w_in, pt.engine.idle_speed_rad_s), pt.engine.idle_speed_rad_s)
    traction = moving & (demand.wheel_torque_Nm > 0)
    speeds[traction] = np.maximum(w_in[traction] + 20.0, 150.0)  # slipping on purpose
    braking_slip = moving & (demand.wheel_torque_Nm < 0) & (w_in < pt.engine.idle_speed_rad_s)
    modes[braking_slip] = "neutral"  # no engine braking through a slipping clutch
    frame = evaluate_schedule(pt, demand, modes, ratios, engine_speeds_rad_s=speeds)
    assert np.all(balance_residual(frame) <= 1e-9)
    np.testing.assert_allclose(frame.engine_speed_rad_s[frame["mode"] == "split"], speeds[modes == "split"])
    slipping = frame.slip_speed_rad_s > 0
    assert slipping[traction].all() and (frame.loss_launch_clutch_W[slipping] > 0).all()
    # the inertia over the schedule is the engine's kinetic-energy change from idle
    energy = np.sum(frame.engine_inertia_power_W * frame.dt_s)
    e = pt.engine
    assert energy == pytest.approx(
        0.5 * e.inertia_kg_m2 * (frame.engine_speed_rad_s.iloc[-1] ** 2 - e.idle_speed_rad_s**2), abs=1e-6
    )


def test_elementwise_evaluation_reads_structural_zeros_as_zero():
    """A structurally zero output (a derivative that vanishes identically, e.g. the shaft CVT's
    dT_in/dT_out at a fixed CVT torque) is never written by CasADi: it must read as 0."""
    from models.compiled import evaluate as _evaluate

    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [2.0 * x, ca.jacobian(2.0 * x, ca.SX.sym("unrelated"))])
    assert f.sparsity_out(1).nnz() == 0
    for _ in range(3):  # leave freed memory full of non-zeros for the next allocation
        junk = np.full(50_000, 7.0)
        del junk
        doubled, zero = _evaluate(f, np.arange(50_000, dtype=float))
        assert np.array_equal(doubled, 2.0 * np.arange(50_000)) and not zero.any()
    forward = compiled_code.resolve(transmission_model("shaft_cvt", "drive")._numeric["forward"])
    assert forward.sparsity_out(2).nnz() == 0  # the case in the model


@pytest.mark.parametrize("mapped", [False, True])
def test_fuel_above_the_recovery_off_speed_is_the_one_expression_to_the_bit(mapped):
    """`fuel_rate_kg_s` takes the cheaper Function without the cut-off's recovery at and above
    `recovery_off_speed_rad_s`: the same bits as the one expression everywhere, and just
    below that speed the recovery still acts on overrun (so the switch is not too low)."""
    import dataclasses

    from models.fuel_map import shipped_map
    from models.engine_numbers import _engine_functions, fuel_rate_kg_s

    pt = powertrain("shaft_cvt")
    e = pt.engine
    if mapped:
        m = shipped_map("generic_pfi_na")
        e = dataclasses.replace(e, fuel_map=m, displacement_m3=m.displacement_m3)
    e = dataclasses.replace(e, fuel_cutoff_recovery_speed_rad_s=125.0)
    pt = dataclasses.replace(pt, engine=e)
    off = engine_model.recovery_off_speed_rad_s(e)
    assert off == 125.0 + engine_model.RECOVERY_OFF_WIDTHS * engine_model.RECOVERY_BLEND_RAD_S
    w = np.repeat(np.linspace(off - 60.0, off + 200.0, 261), 5)
    t_mot = np.asarray(engine_model.motoring_torque_Nm(w, e), dtype=float)
    t = t_mot + np.tile([-5.0, 0.0, 0.5, 1.0, 2.0], 261) * np.abs(t_mot)  # overrun to load
    one = compiled_code.evaluate(_engine_functions(e)[0], w, t)[0]
    assert np.array_equal(fuel_rate_kg_s(pt, w, t), one)
    assert np.array_equal(fuel_rate_kg_s(pt, w.reshape(-1, 5), t.reshape(-1, 5)), one.reshape(-1, 5))
    cut = compiled_code.evaluate(_engine_functions(e)[2], w, t)[0]
    above, near = w >= off, (w < off) & (w > off - 3 * engine_model.RECOVERY_BLEND_RAD_S)
    assert np.array_equal(cut[above], one[above])
    assert np.any(one[near] > cut[near])  # the recovery is still there below the switch
