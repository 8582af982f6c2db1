"""The certification check's summary: the errors' statistics per test, and the same by the
fuel map the cars took and by make (makes spelt in other cases are one make)."""

import math

import numpy as np
import pandas as pd
import pytest

from cvpst.certification import summary_of


def _table():
    rows = [  # make, technology, fuel map, FTP error %, HWFE error %, error
        ("Kia", "pfi_na", "generic_pfi_na", -4.0, 2.0, ""),
        ("KIA", "pfi_na", "generic_pfi_na", -2.0, 6.0, ""),
        ("SUBARU", "pfi_na", "generic_pfi_na", 1.0, 10.0, ""),
        ("TOYOTA", "atkinson", "generic_atkinson", 8.0, 12.0, ""),
        ("TOYOTA", "atkinson", "generic_atkinson", -9.0, 1.0, ""),
        ("NISSAN", None, None, math.nan, math.nan, "ModelInputError: a row it cannot read"),
    ]
    columns = ["make", "technology", "fuel_map", "ftp_error_percent", "hwfe_error_percent", "error"]
    return pd.DataFrame(rows, columns=columns).replace({"": None})


def test_the_statistics_per_test_and_the_gap_between_the_medians():
    s = summary_of(_table())
    assert s["configurations"] == 6 and s["failed"] == 1
    ftp = np.array([-4.0, -2.0, 1.0, 8.0, -9.0])
    hwfe = np.array([2.0, 6.0, 10.0, 12.0, 1.0])
    assert s["ftp"]["median_percent"] == np.median(ftp) == -2.0
    assert s["ftp"]["p10_percent"] == pytest.approx(np.percentile(ftp, 10))
    assert s["ftp"]["within_7_percent_share"] == pytest.approx(3 / 5)
    assert s["hwfe"]["within_3_percent_share"] == pytest.approx(2 / 5)
    assert s["median_gap_points"] == np.median(hwfe) - np.median(ftp) == 8.0


def test_the_same_by_fuel_map_and_by_make_without_the_cars_refused():
    s = summary_of(_table())
    assert sorted(s["by_fuel_map"]) == ["generic_atkinson", "generic_pfi_na"]
    assert (
        s["by_technology"]["atkinson"]["cars"] == 2 and s["by_technology"]["atkinson"]["ftp"]["median_percent"] == -0.5
    )
    pfi = s["by_fuel_map"]["generic_pfi_na"]
    assert pfi["cars"] == 3 and pfi["ftp"]["median_percent"] == -2.0 and pfi["hwfe"]["median_percent"] == 6.0
    assert sorted(s["by_make"]) == ["KIA", "SUBARU", "TOYOTA"]  # 'Kia' and 'KIA' one make; the refused Nissan out
    kia = s["by_make"]["KIA"]
    assert kia["cars"] == 2 and kia["ftp"]["median_percent"] == -3.0 and kia["median_gap_points"] == 7.0
    assert s["by_make"]["TOYOTA"]["hwfe"]["within_7_percent_share"] == 0.5
