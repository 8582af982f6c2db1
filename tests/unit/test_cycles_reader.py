"""The CSV reader: accepted headers, and every rejection names file, line and column."""

import math

import numpy as np
import pytest

from drive_cycles import CycleError, load_csv


def write(tmp_path, text, name="cycle.csv", mode="w"):
    path = tmp_path / name
    if mode == "wb":
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def rejected(path, *needles, **kwargs):
    """Load `path`, expect CycleError, check the message names the file and each needle."""
    with pytest.raises(CycleError) as info:
        load_csv(path, **kwargs)
    message = str(info.value)
    assert str(path) in message
    for needle in needles:
        assert needle in message, f"{needle!r} not in {message!r}"
    return message


# --- accepted input ------------------------------------------------------------------------
@pytest.mark.parametrize(
    "header, value, v_m_s",
    [
        ("v_kmh", "36", 10.0),
        ("speed [km/h]", "36", 10.0),
        ("Speed (km/h)", "36", 10.0),
        ("v_m_s", "10", 10.0),
        ("velocity [m/s]", "10", 10.0),
        ("V_MPH", "10", 4.4704),
        ("speed [mph]", "10", 4.4704),
    ],
)
def test_speed_headers(tmp_path, header, value, v_m_s):
    cycle = load_csv(write(tmp_path, f"t_s,{header}\n0,0\n5,{value}\n"))
    assert cycle.v_m_s[-1] == pytest.approx(v_m_s)


@pytest.mark.parametrize("header", ["t_s", "time_s", "time [s]", "t [s]", "Time (s)", "TIME_S"])
def test_time_headers(tmp_path, header):
    cycle = load_csv(write(tmp_path, f"{header},v_kmh\n0,0\n2.5,3.6\n"))
    assert list(cycle.t_s) == [0.0, 2.5]


@pytest.mark.parametrize(
    "header, value, grade_rad",
    [
        ("grade_pct", "5", math.atan(0.05)),
        ("grade [%]", "-5", -math.atan(0.05)),
        ("slope_rad", "0.02", 0.02),
        ("grade (rad)", "0.02", 0.02),
    ],
)
def test_grade_headers(tmp_path, header, value, grade_rad):
    cycle = load_csv(write(tmp_path, f"t_s,v_kmh,{header}\n0,0,{value}\n1,1,{value}\n"))
    assert cycle.grade_rad == pytest.approx([grade_rad, grade_rad])


def test_comments_blank_lines_other_columns_and_bom(tmp_path):
    text = "\ufeff# my trip\n# logged 2024\nt_s,gear,v_kmh\n0,1,0\n\n1,1,3.6\n2,2,7.2\n"
    cycle = load_csv(write(tmp_path, text, "trip.csv"))
    assert cycle.name == "trip"
    assert cycle.v_m_s == pytest.approx([0, 1, 2])
    assert cycle.metadata["file"].endswith("trip.csv")


def test_no_grade_column_means_flat(tmp_path):
    cycle = load_csv(write(tmp_path, "t_s,v_kmh\n0,0\n1,1\n"))
    assert np.array_equal(cycle.grade_rad, [0.0, 0.0])


# --- rejections: each names file, line and column where they apply ------------------------
def test_unsorted_time(tmp_path):
    path = write(tmp_path, "t_s,v_kmh\n0,0\n2,1\n1,2\n")
    rejected(path, "line 4", "column 1", "'t_s'", "is before", "line 3", "1-based")


def test_a_repeated_time_is_merged_and_said(tmp_path):
    """An OBD logger repeats a sample when the bus is slow: the rows of one stamp are one
    sample, the mean of their values, and a note names the first repeat's line."""
    cycle = load_csv(write(tmp_path, "t_s,v_kmh\n0,0\n1,1\n1,2\n2,3\n"))
    assert list(cycle.t_s) == [0, 1, 2] and cycle.v_kmh == pytest.approx([0, 1.5, 3])
    assert "line 4" in cycle.metadata["notes"][0] and cycle.metadata["file_lines"] == [2, 3, 5]


def test_every_row_at_one_time_is_one_sample_and_refused(tmp_path):
    rejected(write(tmp_path, "t_s,v_kmh\n1,0\n1,1\n1,2\n"), "one sample only")


@pytest.mark.parametrize("cell", ["nan", "NaN", "inf", "-inf"])
def test_nan_or_infinite_cell(tmp_path, cell):
    path = write(tmp_path, f"t_s,v_kmh\n0,0\n1,5\n2,{cell}\n3,10\n")
    rejected(path, "line 4", "column 2", "'v_kmh'", "not a finite number")


def test_nan_in_time(tmp_path):
    rejected(write(tmp_path, "t_s,v_kmh\n0,0\nnan,5\n"), "line 3", "column 1", "'t_s'")


@pytest.mark.parametrize("row", ["1,", "1", "1, "])
def test_empty_cell(tmp_path, row):
    path = write(tmp_path, f"t_s,v_kmh\n0,0\n{row}\n2,3\n")
    rejected(path, "line 3", "column 2", "'v_kmh'", "empty cell")


def test_empty_time_cell(tmp_path):
    rejected(write(tmp_path, "t_s,v_kmh\n0,0\n,3\n"), "line 3", "column 1", "'t_s'", "empty cell")


def test_negative_speed(tmp_path):
    path = write(tmp_path, "t_s,v_kmh\n0,0\n1,-2\n")
    rejected(path, "line 3", "column 2", "'v_kmh'", "negative speed")


@pytest.mark.parametrize("cell", ["abc", "1,5 km/h", "12a"])
def test_non_numeric_text(tmp_path, cell):
    path = write(tmp_path, f'time [s],speed [km/h]\n0,0\n1,"{cell}"\n')
    rejected(path, "line 3", "column 2", "'speed [km/h]'", "is not a number")


def test_missing_speed_column(tmp_path):
    path = write(tmp_path, "t_s,vehicle_speed\n0,0\n1,1\n")
    rejected(path, "line 1", "no speed column", "'vehicle_speed'", "v_kmh", "v_m_s", "speed [km/h]")


def test_missing_time_column(tmp_path):
    path = write(tmp_path, "v_kmh\n0\n1\n")
    rejected(path, "line 1", "no time column", "t_s")


@pytest.mark.parametrize(
    "header, column",
    [
        ("t_s,v_ftps", "'v_ftps'"),
        ("t_s,speed [kph]", "'speed [kph]'"),
        ("t_min,v_kmh", "'t_min'"),
        ("t_s,v_kmh,grade_deg", "'grade_deg'"),
    ],
)
def test_unknown_unit(tmp_path, header, column):
    ncols = header.count(",") + 1
    path = write(tmp_path, f"{header}\n" + ",".join(["0"] * ncols) + "\n" + ",".join(["1"] * ncols) + "\n")
    rejected(path, "line 1", column, "unknown unit", "accepted headers")


@pytest.mark.parametrize(
    "header, column, listed",
    [
        ("t_s,speed", "'speed'", "v_kmh"),
        ("t_s,v", "'v'", "speed [km/h]"),
        ("time,v_kmh", "'time'", "t_s"),
        ("t_s,v_kmh,grade", "'grade'", "grade_pct"),
    ],
)
def test_column_without_unit_is_not_guessed(tmp_path, header, column, listed):
    ncols = header.count(",") + 1
    path = write(tmp_path, f"{header}\n" + ",".join(["0"] * ncols) + "\n" + ",".join(["1"] * ncols) + "\n")
    rejected(path, "line 1", column, "no unit", listed)


def test_duplicate_speed_column(tmp_path):
    path = write(tmp_path, "t_s,v_kmh,v_m_s\n0,0,0\n1,3.6,1\n")
    rejected(path, "line 1", "column 3", "'v_m_s'", "second speed column")


def test_empty_file(tmp_path):
    rejected(write(tmp_path, ""), "empty")


def test_comments_only(tmp_path):
    rejected(write(tmp_path, "# nothing here\n\n"), "empty")


def test_header_only(tmp_path):
    rejected(write(tmp_path, "t_s,v_kmh\n"), "no data rows", "at least two samples")


def test_single_data_row(tmp_path):
    rejected(write(tmp_path, "t_s,v_kmh\n0,0\n"), "only one data row", "line 2", "at least two samples")


def test_acceleration_beyond_limit(tmp_path):
    path = write(tmp_path, "t_s,v_kmh\n0,0\n1,0\n2,30\n3,30\n")  # 8.3 m/s^2
    rejected(path, "line 4", "column 2", "'v_kmh'", "acceleration 8.33 m/s^2", "from line 3", "limit of 6")
    decel = write(tmp_path, "t_s,v_kmh\n0,30\n1,0\n", "decel.csv")
    rejected(decel, "line 3", "acceleration -8.33")


def test_acceleration_limit_is_configurable(tmp_path):
    path = write(tmp_path, "t_s,v_kmh\n0,0\n1,30\n")
    assert load_csv(path, max_accel_m_s2=10.0).v_m_s[-1] == pytest.approx(30 / 3.6)
    rejected(write(tmp_path, "t_s,v_kmh\n0,0\n1,9\n", "b.csv"), "line 3", "limit of 2", max_accel_m_s2=2.0)


def test_line_numbers_count_comments_and_blank_lines(tmp_path):
    path = write(tmp_path, "# source: my logger\nt_s,v_kmh\n\n0,0\n1,x\n")
    rejected(path, "line 5", "column 2")


def test_too_many_fields(tmp_path):
    rejected(write(tmp_path, "t_s,v_kmh\n0,0\n1,2,3\n"), "line 3", "3 fields", "header (line 1) has 2")


def test_semicolon_separated(tmp_path):
    rejected(write(tmp_path, "t_s;v_kmh\n0;0\n1;1\n"), "line 1", "commas")


def test_grade_of_ninety_degrees(tmp_path):
    path = write(tmp_path, "t_s,v_kmh,grade_rad\n0,0,0\n1,1,2\n")
    rejected(path, "line 3", "column 3", "'grade_rad'", "90 degrees")


@pytest.mark.parametrize(
    "header, value, shown",
    [("grade_pct", "80", "80 %"), ("grade_rad", "0.8", "103 %"), ("grade_pct", "-38", "-38 %")],  # a unit slip
)
def test_a_grade_steeper_than_any_road_is_refused_naming_its_line(tmp_path, header, value, shown):
    path = write(tmp_path, f"t_s,v_kmh,{header}\n0,0,0\n1,1,{value}\n2,2,0\n")
    rejected(path, "line 3", "column 3", f"'{header}'", shown, "steeper than any road (37 %)")


def test_the_steepest_road_is_read(tmp_path):
    cycle = load_csv(write(tmp_path, "t_s,v_kmh,grade_pct\n0,0,0\n1,1,37\n2,2,-37\n"))
    np.testing.assert_allclose(np.tan(cycle.grade_rad), [0.0, 0.37, -0.37])


def test_missing_file(tmp_path):
    rejected(tmp_path / "absent.csv", "cannot read")


def test_directory(tmp_path):
    rejected(tmp_path, "cannot read")


def test_binary_file(tmp_path):
    rejected(write(tmp_path, b"\xff\xfe\x00\x81\x00\x00", "bin.csv", mode="wb"), "UTF-8")


@pytest.mark.parametrize("limit", [0.0, -1.0, float("nan")])
def test_invalid_acceleration_limit(tmp_path, limit):
    rejected(write(tmp_path, "t_s,v_kmh\n0,0\n1,1\n"), "max_accel_m_s2", max_accel_m_s2=limit)
