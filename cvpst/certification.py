"""Real cars against their certified CO2 (`cvpst validate --certification`): a prediction.

Every conventional CVT configuration of the US EPA's test car list that has a measured FTP
and highway (HWFE) test on certification gasoline is described from its record and
component data alone (`models.vehicle_file.epa`), driven over the FTP-75 (a cold start at the
test's temperature, the EPA's 0.43/0.57 composite) and the HWFET (warm, as the test after its
preparation cycle) by the default causal controller on the shaft CVT, and its CO2 per mile
set beside the mean of its measured tests. Nothing is fitted to them: the model's defaults
come from measurements of the components (docs/validation.md).

The selection (`configurations`): the transmission "continuously variable"; the engine
family of ``engine_families.csv`` a conventional one (hybrids with an electric power split,
plug-in hybrids and fuel-cell cars out; where no family matches, a model name that says
hybrid or plug-in is out too); a measured test ("Analytically Derived FE?" No) of each kind
on "Tier 2 Cert Gasoline". The measured CO2 is read here and only here, after the car is
described.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from models.checks import file_number
from models.errors import ModelInputError
from models.vehicle_file.epa import configuration, engine_family, read_test_car_list, spec_from_record

__all__ = [
    "START_TEMPERATURE_C",
    "configurations",
    "predict",
    "validate_certification",
    "summary_of",
    "parity_figure",
    "COLUMNS",
]

#: the FTP's cold start: the middle of its test temperatures, 20 to 30 degC (40 CFR 86.130)
START_TEMPERATURE_C = 25.0
#: the test fuel the comparison takes
CERTIFICATION_FUEL = "Tier 2 Cert Gasoline"
#: the layout and controller of the prediction
LAYOUT, POLICY = "shaft_cvt", "min_engine_speed"
#: a model name that says the car is not a conventional one (where no engine family says so)
_HYBRID_NAME = re.compile(r"hybrid|\bhev\b|fhev|phev|plug-in|prime|prius|\b\d{3}h\+?\b", re.IGNORECASE)
#: the measured results read for the comparison
RESULTS = {
    "co2_g_per_mi": "CO2 (g/mi)",
    "fe_bag1_mpg": "FE Bag 1",
    "fe_bag2_mpg": "FE Bag 2",
    "fe_bag3_mpg": "FE Bag 3",
}
#: the measured CO2 a test's row may give, g/mi (a gasoline car's, 105 to 441 in the 2022 list's
#: CVT cars: below 10 a unit slip, kg/mi; above 3000 no passenger car)
CO2_RANGE_G_PER_MI = (10.0, 3000.0)
#: the columns of certification.csv
COLUMNS = [
    "vehicle_id",
    "config",
    "make",
    "model",
    "displacement_l",
    "rated_hp",
    "technology",
    "fuel_map",
    "test_weight_lb",
    "measured_ftp_co2_g_per_mi",
    "predicted_ftp_co2_g_per_mi",
    "ftp_error_percent",
    "measured_hwfe_co2_g_per_mi",
    "predicted_hwfe_co2_g_per_mi",
    "hwfe_error_percent",
    "measured_bag1_over_bag3",
    "predicted_bag1_over_bag3",
    "measured_ftp_tests",
    "measured_hwfe_tests",
    "hwfe_cvt_loss_share",
    "hwfe_pump_loss_share",
    "hwfe_accessory_share",
    "ftp_warm_up_share",
    "hwfe_engine_efficiency",
    "ftp_engine_efficiency",
    "ftp_trace_miss_count",
    "hwfe_trace_miss_count",
    "error",
]


@dataclass(frozen=True)
class Configuration:
    """One configuration to compare: its record rows, and its measured tests per kind."""

    vehicle_id: str
    config: str
    rows: tuple
    ftp: tuple
    hwfe: tuple


def configurations(path) -> list[Configuration]:
    """Every conventional CVT configuration of the list at ``path`` with a measured FTP and HWFE
    test on certification gasoline (module docstring), in the list's order."""
    where = str(path)
    rows = read_test_car_list(path)
    results = read_test_car_list(path, {"_id": "Test Vehicle ID", **{k: v for k, v in RESULTS.items()}})
    by_line = {r["_line"]: r for r in results}
    keys = list(
        dict.fromkeys(
            (r["vehicle_id"], r["config"]) for r in rows if "continuously variable" in r["transmission"].lower()
        )
    )
    out = []
    for vehicle_id, config in keys:
        mine = configuration(rows, vehicle_id, config, where)
        r = mine[0]
        try:
            family = engine_family(r["make"], float(r["displacement_l"]), float(r["rated_hp"]))
        except ValueError:
            family = None
        if family is not None and family["kind"] != "conventional":
            continue
        if family is None and _HYBRID_NAME.search(r["model"]):
            continue
        measured = [t for t in mine if t["derived"].strip().lower() == "no" and t["fuel"] == CERTIFICATION_FUEL]
        ftp = tuple(by_line[t["_line"]] for t in measured if t["category"] == "FTP")
        hwfe = tuple(by_line[t["_line"]] for t in measured if t["category"] == "HWY")
        if ftp and hwfe:
            for test in ftp + hwfe:
                _check_results(test, where)
            out.append(Configuration(vehicle_id, config, tuple(mine), ftp, hwfe))
    if not out:
        raise ModelInputError(
            f"{where}: no conventional CVT configuration with a measured FTP and highway test on "
            f"{CERTIFICATION_FUEL!r} (Analytically Derived FE? No) in the list: nothing to compare"
        )
    return out


def _check_results(test: dict, where: str) -> None:
    """A measured test's results as the comparison reads them: CO2 a number in `CO2_RANGE_G_PER_MI`,
    a bag's fuel economy empty or a number from 0 (`ModelInputError` naming the line and column)."""
    for key, column in RESULTS.items():
        text = test[key]
        co2 = key == "co2_g_per_mi"
        if not co2 and not text:
            continue
        value = _float(text)
        low, high = CO2_RANGE_G_PER_MI if co2 else (0.0, math.inf)
        if not (low <= value <= high):  # NaN too
            expected = (
                f"a number from {low:g} to {high:g} g/mi (a measured test's CO2)" if co2 else "mpg, 0 or more, or empty"
            )
            raise ModelInputError(f"{where}: line {test['_line']}: {column!r} = {text!r}: expected {expected}")


def _measured(tests, key: str) -> float:
    values = [float(t[key]) for t in tests if t[key].strip()]
    return float(np.mean(values)) if values else math.nan


def _shares(s: dict) -> dict:
    e = s["energy_J"]
    wheel = e["wheel_traction"]
    return {
        "cvt": e["cvt"] / wheel,
        "pump": e["pump"] / wheel,
        "accessory": e["accessory"] / wheel,
        "warm_up": e["engine_warm_up"] / e["fuel"],
        "efficiency": e["engine_work_positive"] / e["fuel"],
    }


def _float(text: str) -> float:
    """A record's number, NaN where it is none (the description refuses it, naming its line)."""
    try:
        return file_number(text)
    except ValueError:
        return math.nan


def _described(item: Configuration, source: str) -> tuple[dict, object]:
    """The configuration's row before its runs (the record's figures and the measured CO2)
    and the car as its record describes it (None, the row naming the error, where it cannot
    be described)."""
    r = item.rows[0]
    row = {
        "vehicle_id": item.vehicle_id,
        "config": item.config,
        "make": r["make"],
        "model": r["model"],
        "displacement_l": _float(r["displacement_l"]),
        "rated_hp": _float(r["rated_hp"]),
        "test_weight_lb": _float(r["etw_lb"]),
        "measured_ftp_co2_g_per_mi": _measured(item.ftp, "co2_g_per_mi"),
        "measured_hwfe_co2_g_per_mi": _measured(item.hwfe, "co2_g_per_mi"),
        "measured_ftp_tests": len(item.ftp),
        "measured_hwfe_tests": len(item.hwfe),
        "error": "",
    }
    bag1, bag3 = _measured(item.ftp, "fe_bag1_mpg"), _measured(item.ftp, "fe_bag3_mpg")
    row["measured_bag1_over_bag3"] = bag3 / bag1 if bag1 > 0 else math.nan  # fuel per mile, bag 1 over bag 3
    try:
        spec = spec_from_record(list(item.rows), source, source)
    except Exception as exc:  # noqa: BLE001 - a car that cannot be described is that car's row, the others go on
        row["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0][:300]
        return row, None
    row["fuel_map"] = spec.engine.fuel_map.name
    row["technology"] = spec.engine.fuel_map.technology
    return row, spec


def _runs(spec) -> list:
    """The two tests of a car: the FTP-75 from a cold start, the HWFET warm."""
    from ocp.control.batch import Run

    return [
        Run("ftp75", LAYOUT, spec, POLICY, start_temperature_C=START_TEMPERATURE_C, allow_trace_miss=True),
        Run("hwfet", LAYOUT, spec, POLICY, allow_trace_miss=True),
    ]


def _predicted(row: dict, ftp, hwfe) -> dict:
    """The row with the predictions of the car's two runs (summaries, or `RunFailure`s)."""
    for result in (ftp, hwfe):
        if not isinstance(result, dict):
            row["error"] = f"{result.error_type}: {result.error}"[:300]
            return row
    b1, _, b3 = ftp["phases"]
    row.update(
        predicted_ftp_co2_g_per_mi=ftp["co2_g_per_mi"],
        predicted_hwfe_co2_g_per_mi=hwfe["co2_g_per_mi"],
        predicted_bag1_over_bag3=b1["co2_g_per_mi"] / b3["co2_g_per_mi"],
        ftp_trace_miss_count=ftp["trace_miss"]["count"],
        hwfe_trace_miss_count=hwfe["trace_miss"]["count"],
    )
    h, f = _shares(hwfe), _shares(ftp)
    row.update(
        hwfe_cvt_loss_share=h["cvt"],
        hwfe_pump_loss_share=h["pump"],
        hwfe_accessory_share=h["accessory"],
        ftp_warm_up_share=f["warm_up"],
        hwfe_engine_efficiency=h["efficiency"],
        ftp_engine_efficiency=f["efficiency"],
    )
    for test in ("ftp", "hwfe"):
        row[f"{test}_error_percent"] = 100.0 * (
            row[f"predicted_{test}_co2_g_per_mi"] / row[f"measured_{test}_co2_g_per_mi"] - 1.0
        )
    return row


def predict(item: Configuration, source: str) -> dict:
    """The prediction for one configuration, beside its measurement (a row of `COLUMNS`); a car
    that cannot be described or driven is a row with its ``error``."""
    from ocp.control.batch import simulate_batch

    row, spec = _described(item, source)
    return row if spec is None else _predicted(row, *simulate_batch(_runs(spec), summaries=True))


def validate_certification(path, workers: int = 1, limit: int | None = None, progress=None) -> pd.DataFrame:
    """`predict` for every configuration of the list (`configurations`; the first ``limit``): the
    cars described here, their runs in one batch on ``workers`` processes
    (`ocp.control.batch.simulate_batch`); ``progress(done, total)`` (runs) as they finish. One
    row per configuration."""
    from ocp.control.batch import simulate_batch

    items = configurations(path)[:limit]
    source = Path(path).name
    described = [_described(item, source) for item in items]
    runs = [run for _, spec in described if spec is not None for run in _runs(spec)]
    results = iter(simulate_batch(runs, workers, summaries=True, progress=progress))
    rows = [row if spec is None else _predicted(row, next(results), next(results)) for row, spec in described]
    return pd.DataFrame(rows).reindex(columns=COLUMNS)


def _statistics(e: np.ndarray) -> dict:
    """The median, 10th and 90th percentiles of errors (%) and the shares within +-7 and +-3 %."""
    if not e.size:
        return dict.fromkeys(
            ("median_percent", "p10_percent", "p90_percent", "within_7_percent_share", "within_3_percent_share"),
            math.nan,
        )
    return {
        "median_percent": float(np.median(e)),
        "p10_percent": float(np.percentile(e, 10)),
        "p90_percent": float(np.percentile(e, 90)),
        "within_7_percent_share": float(np.mean(np.abs(e) <= 7.0)),
        "within_3_percent_share": float(np.mean(np.abs(e) <= 3.0)),
    }


def _tests(table: pd.DataFrame) -> dict:
    """`_statistics` of each test's errors, and the gap between the two medians (points)."""
    out = {test: _statistics(table[f"{test}_error_percent"].dropna().to_numpy(dtype=float)) for test in ("ftp", "hwfe")}
    out["median_gap_points"] = out["hwfe"]["median_percent"] - out["ftp"]["median_percent"]
    return out


def summary_of(table: pd.DataFrame) -> dict:
    """The errors' median, 10th and 90th percentiles and the shares within +-7 and +-3 %, per
    test; the gap between the two medians; the cars refused; the same by the technology and the
    fuel map the cars took (``by_technology``, ``by_fuel_map``) and by make (``by_make``), each
    group with its number of ``cars``."""
    out = {"configurations": int(len(table)), "failed": int((table["error"].fillna("") != "").sum())}
    out.update(_tests(table))
    driven = table[table["error"].fillna("") == ""]
    groups = {
        "by_technology": driven["technology"],
        "by_fuel_map": driven["fuel_map"],
        "by_make": driven["make"].astype(str).str.upper(),  # 'Kia' is 'KIA'
    }
    for key, by in groups.items():
        out[key] = {
            str(name): {"cars": int(len(group)), **_tests(group)} for name, group in driven.groupby(by, sort=True)
        }
    return out


def parity_figure(table: pd.DataFrame, path) -> Path:
    """Predicted against measured CO2 per mile, FTP composite and HWFE, one point per car."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 4.8), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, test, title in ((axes[0], "ftp", "FTP-75 composite"), (axes[1], "hwfe", "highway (HWFET)")):
        m, p = table[f"measured_{test}_co2_g_per_mi"], table[f"predicted_{test}_co2_g_per_mi"]
        ok = m.notna() & p.notna()
        if not ok.any():  # every car refused: an empty panel that says so
            ax.set_title(f"{title}: no car predicted", fontsize=9)
            continue
        lo, hi = float(min(m[ok].min(), p[ok].min())) * 0.95, float(max(m[ok].max(), p[ok].max())) * 1.05
        ax.fill_between([lo, hi], [lo * 0.93, hi * 0.93], [lo * 1.07, hi * 1.07], color="0.9", label="+-7 %")
        ax.plot([lo, hi], [lo, hi], color="0.4", linewidth=0.8)
        for tech, marker in (("atkinson", "o"), ("pfi_na", "s"), ("turbo_di", "^")):
            sel = ok & (table["technology"] == tech)
            ax.scatter(m[sel], p[sel], s=14, marker=marker, label=f"{tech} ({int(sel.sum())})", alpha=0.75)
        e = table[f"{test}_error_percent"].dropna()
        ax.set_title(
            f"{title}: median {np.median(e):+.1f} %, {100 * np.mean(np.abs(e) <= 7):.0f} % of cars within +-7 %",
            fontsize=9,
        )
        ax.set_xlabel("measured CO2 (g/mi, EPA test car list)")
        ax.set_ylabel("predicted CO2 (g/mi)")
        ax.set_xlim(lo, hi)
        ax.set_ylim(lo, hi)
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(
        f"cvpst {LAYOUT}, controller {POLICY}, {len(table)} conventional CVT cars (a prediction, "
        "fitted to none of them)",
        fontsize=10,
    )
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path
