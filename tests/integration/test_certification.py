"""The check of real cars as a feature (issue #25 F): `cvpst validate --certification` on a
sample of the EPA's test car list: the conventional CVT cars chosen (the hybrid left out),
predicted against measured CO2 per car, a CSV, a summary and a parity figure."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cvpst import certification

SAMPLE = Path(__file__).parents[1] / "data" / "epa_test_car_list_sample.csv"


def test_the_conventional_cvt_cars_with_both_tests_are_chosen_and_the_hybrid_is_not():
    chosen = certification.configurations(SAMPLE)
    assert [(c.vehicle_id, c.config) for c in chosen] == [("151MZN4679", "0"), ("CN7U10MC175F", "0")]
    assert all(len(c.ftp) == 1 and len(c.hwfe) == 1 for c in chosen)


def test_the_command_writes_the_comparison_and_reports_the_errors(tmp_path):
    out = tmp_path / "cert"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "cvpst.cli",
            "validate",
            "--certification",
            str(SAMPLE),
            "--out",
            str(out),
            "--workers",
            "1",
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    assert "FTP-75 composite" in p.stdout and "highway (HWFE)" in p.stdout
    table = pd.read_csv(out / "certification.csv")
    assert list(table.columns) == certification.COLUMNS and len(table) == 2
    assert table["error"].isna().all()
    measured = {"CN7U10MC175F": (203.1251, 140.3508), "151MZN4679": (223.996, 165.218)}  # the list's CO2 (g/mi)
    for row in table.itertuples():
        assert (row.measured_ftp_co2_g_per_mi, row.measured_hwfe_co2_g_per_mi) == pytest.approx(
            measured[row.vehicle_id]
        )
        assert row.ftp_error_percent == pytest.approx(
            100 * (row.predicted_ftp_co2_g_per_mi / row.measured_ftp_co2_g_per_mi - 1)
        )
        assert row.predicted_bag1_over_bag3 > 1.0  # the cold start: bag 1 burns more than bag 3
        assert 0.0 < row.hwfe_cvt_loss_share < 0.3 and row.ftp_trace_miss_count == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["configurations"] == 2 and summary["failed"] == 0
    assert summary["ftp"]["median_percent"] == pytest.approx(np.median(table["ftp_error_percent"]))
    assert sum(g["cars"] for g in summary["by_make"].values()) == 2  # the same, by make and by fuel map
    assert sum(g["cars"] for g in summary["by_fuel_map"].values()) == 2 and "by fuel map (cars)" in p.stdout
    assert (out / "parity.png").stat().st_size > 10_000


def test_a_list_that_is_not_the_test_car_list_is_refused(tmp_path):
    bad = tmp_path / "cars.csv"
    bad.write_text("make,model\nA,B\n", encoding="utf-8")
    p = subprocess.run(
        [sys.executable, "-m", "cvpst.cli", "validate", "--certification", str(bad)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2 and "not the EPA's test car list" in p.stderr and "Traceback" not in p.stderr
