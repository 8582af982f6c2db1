"""Fitting the schedule map to optimal solutions, and training it on cycles (optimise, fit,
check the policy on its own training cycles)."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

import drive_cycles
from models.errors import ModelInputError
from models.parameters import VARIANTS
from models.powertrain import Powertrain, powertrain
from models.vehicle import WheelDemand
from models.vehicle_file import spec_from_summary
from models.warm_up import check_start_temperature
from ocp import interrupt
from ocp.api import check_solver, optimise
from ocp.candidates import serves_in_full
from ocp.schedule_map import tables
from ocp.schedule_map.controller import gap_fields, policy_on
from ocp.schedule_map.files import RPM_DECIMALS, SCORE_DECIMALS, TIME_DECIMALS
from ocp.schedule_map.policy import MapSettings, PolicyError, SchedulePolicy, layout_of
from models.units import RAD_S_PER_RPM
from ocp.settings import OCPSettings
from ocp.solution import Solution

__all__ = ["fit_policy", "train_policy"]


def fit_policy(
    solutions: Sequence[Solution],
    layout: str,
    settings: MapSettings = MapSettings(),
    training: Sequence[dict] | None = None,
) -> SchedulePolicy:
    """The map from the optimal solutions of ``layout`` (see the module docstring).

    ``training``: one provenance dict per solution for policy.json (default: cycle name,
    solver, fuel and mode switches from each solution's summary).
    """
    lay = layout_of(layout)
    if not solutions:
        raise PolicyError("cannot build the map: no optimal solution given")
    first = solutions[0].summary
    for s in solutions:
        summary = s.summary
        if summary.get("layout") != layout:
            raise PolicyError(f"solution on {summary.get('cycle')} is of layout {summary.get('layout')}, not {layout}")
        for key in ("model", "vehicle", "vehicle_sha256", "solver"):
            if summary.get(key) != first.get(key):
                raise PolicyError(f"training solutions differ in {key}: {first.get(key)!r} and {summary.get(key)!r}")
    try:
        vehicle = spec_from_summary(first)
    except ModelInputError as exc:
        raise PolicyError(f"training solution on {first.get('cycle')}: {exc}") from None
    frame = pd.concat([s.frame for s in solutions], ignore_index=True)
    engaged = frame["mode"].to_numpy() != "neutral"
    f = frame[engaged]
    vb, pb = settings.speed_breakpoints_m_s, settings.power_breakpoints_W
    size = vb.size * pb.size
    v, p, dt = f["v_m_s"].to_numpy(), f["wheel_power_W"].to_numpy(), f["dt_s"].to_numpy()
    nodes, weights = tables.splat(vb, pb, v, p, dt)
    support = np.bincount(nodes, weights, minlength=size)
    measured = support >= max(settings.min_support_s, 1e-12)

    def table(values, median, known=None):
        if median:
            t = tables.weighted_medians(nodes, weights, np.tile(values, 4), size)
        else:
            with np.errstate(invalid="ignore", divide="ignore"):
                t = np.bincount(nodes, weights * np.tile(values, 4), minlength=size) / support
        t = np.where(measured, t, np.nan).reshape(vb.size, pb.size)
        if known is not None:
            t = np.where(np.isnan(t), known, t)
        if np.isnan(t).all():
            raise PolicyError("cannot build the map: no optimal point lies within the table")
        return tables.smooth(tables.harmonic_fill(t), settings.smoothing_passes)

    speed = table(f["engine_speed_rad_s"].to_numpy(), median=True)
    lock = None
    if lay.has_lock:
        never = _lock_impossible(powertrain(layout, str(first.get("model")), vehicle), vb, pb)
        lock = table((f["mode"].to_numpy() == "lock").astype(float), median=False, known=np.where(never, 0.0, np.nan))
        lock = np.round(np.minimum(np.maximum(lock, 0.0), 1.0), SCORE_DECIMALS)
    # at the precision of policy.csv, so that a saved and loaded map is this one
    speed = np.round(speed / RAD_S_PER_RPM, RPM_DECIMALS) * RAD_S_PER_RPM
    support = np.round(support, TIME_DECIMALS)
    if training is None:
        training = [_training_record(s) for s in solutions]
    return SchedulePolicy(
        layout,
        vb,
        pb,
        speed,
        lock,
        settings.lock_engage,
        settings.lock_release,
        settings.min_dwell_s,
        model=str(first.get("model")),
        vehicle=vehicle,
        solver=str(first.get("solver")),
        training_time_s=support.reshape(vb.size, pb.size),
        training=tuple(training),
        settings=dataclasses.asdict(settings),
    )


def _lock_impossible(pt: Powertrain, speeds_m_s, powers_W) -> np.ndarray:
    """Breakpoints (speed x wheel power) where the lock cannot serve the demand held steady:
    the chain's own judgement at each (`ocp.candidates.serves_in_full`: engaged without
    slipping, the engine's speed window, every constraint, the engine rule with the losses and
    what the engine carries besides); at rest, never."""
    v, p = np.meshgrid(np.asarray(speeds_m_s, dtype=float), np.asarray(powers_W, dtype=float), indexing="ij")
    moving = v.ravel() > 0.0
    w_w = v.ravel()[moving] / pt.vehicle.wheel_radius_m
    p_w = p.ravel()[moving]
    n = w_w.size
    zeros = np.zeros(n)
    held = WheelDemand(
        t_start_s=np.arange(n, dtype=float),
        dt_s=np.ones(n),
        v_m_s=v.ravel()[moving],
        a_m_s2=zeros,
        grade_rad=zeros,
        force_N=p_w / v.ravel()[moving],
        wheel_speed_rad_s=w_w,
        wheel_torque_Nm=p_w / w_w,
        wheel_power_W=p_w,
    )
    never = np.ones(v.size, dtype=bool)
    if n:
        never[moving] = ~serves_in_full(pt, held, "lock")
    return never.reshape(v.shape)


def _training_record(solution: Solution, cycle=None, source: str | None = None) -> dict:
    s = solution.summary
    record = {
        "cycle": s.get("cycle"),
        "solver": s.get("solver"),
        "intervals": len(solution.frame),
        "duration_s": s["duration_s"],
        "distance_km": s["distance_km"],
        "optimum_fuel_g": s["fuel_g"],
        "optimum_fuel_L_per_100km": s["fuel_L_per_100km"],
        "optimum_mode_switches": s["mode_switches"],
        "optimum_trace_miss": s["trace_miss"]["count"],
        "solve_time_s": s["solve_time_s"],
    }
    if s.get("start_temperature_C") is not None:
        record["start_temperature_C"] = s["start_temperature_C"]
    if s.get("settings") is not None:
        record["ocp_settings"] = s["settings"]
    if cycle is not None:
        meta = cycle.metadata or {}
        record["source"] = source or "shipped"
        record["cycle_sha256"] = cycle.trace_sha256
        for key in ("title", "defined_by", "construction", "file", "sha256"):
            if key in meta and isinstance(meta[key], (str, int, float)):
                record[f"cycle_{key}"] = meta[key]
    return record


def _resolve_cycle(item) -> tuple:
    """(DriveCycle, source) for a `DriveCycle`, a shipped cycle's name or a cycle file path."""
    if isinstance(item, drive_cycles.DriveCycle):
        meta = item.metadata or {}
        shipped = drive_cycles.manifest().get(item.name.split("#")[0], {})
        if meta.get("sha256") and meta.get("sha256") == shipped.get("sha256"):  # a shipped cycle, maybe prepared
            return item, "shipped, prepared" if meta.get("preprocessing") else "shipped"
        return item, f"file {meta['file']}" if meta.get("file") else "given"
    text = str(item)
    path = Path(text)
    if path.suffix.lower() in drive_cycles.reader.LOG_SUFFIXES or path.is_file():
        return drive_cycles.load(path), f"file {path}"
    return drive_cycles.get(text), "shipped"


@interrupt.interruptible
def train_policy(
    cycles: Sequence,
    layout: str,
    solver: str = "dp",
    model: str = "default",
    vehicle="reference",
    settings: MapSettings = MapSettings(),
    ocp_settings: OCPSettings = OCPSettings(),
    allow_trace_miss: bool = False,
    check: bool = True,
    progress: Callable[[str], None] | None = None,
    start_temperature_C: float | None = None,
) -> tuple[SchedulePolicy, list[Solution], list]:
    """Optimise every training cycle (names, files or `DriveCycle`s), fit the map.

    Returns (policy, the optimal solutions, the policy's own runs on the training cycles
    (empty unless ``check``)). ``progress`` is called with a line of text before and after
    each solve. With ``check`` each training record also gets the policy's fuel, mode
    switches and gap on that cycle. ``start_temperature_C``: every training cycle (and the
    check) starts with the engine cold at this temperature (`models.warm_up`; None: warm).
    """
    check_solver(solver, VARIANTS.get(model), PolicyError)
    layout_of(layout)
    start_temperature_C = check_start_temperature(start_temperature_C)
    resolved = [_resolve_cycle(c) for c in cycles]
    if not resolved:
        raise PolicyError("schedule map: no training cycle given")
    names = [c.name for c, _ in resolved]
    if len(set(names)) != len(names):
        raise PolicyError(f"schedule map: a training cycle is given twice ({', '.join(names)})")
    say = progress or (lambda text: None)
    solutions, records = [], []
    for number, (cycle, source) in enumerate(resolved, 1):
        say(f"[{number}/{len(resolved)}] {cycle.name}: optimising ({solver}, {len(cycle.t_s) - 1} intervals) ...")
        t0 = time.perf_counter()
        solution = optimise(cycle, layout, solver, model, vehicle, ocp_settings, allow_trace_miss, start_temperature_C)
        s = solution.summary
        say(
            f"[{number}/{len(resolved)}] {cycle.name}: {s['fuel_g']:.2f} g, {s['mode_switches']} mode switches, "
            f"{time.perf_counter() - t0:.1f} s"
        )
        solutions.append(solution)
        records.append(_training_record(solution, cycle, source))
    policy = fit_policy(solutions, layout, settings, records)
    runs = []
    if check:
        for record, (cycle, _), optimum in zip(records, resolved, solutions):
            run = policy_on(
                cycle,
                layout,
                policy,
                model,
                vehicle,
                allow_trace_miss,
                optimum,
                start_temperature_C=start_temperature_C,
            )
            runs.append(run)
            record.update(gap_fields(run, optimum))
        policy = dataclasses.replace(policy, training=tuple(records))
    return policy, solutions, runs
