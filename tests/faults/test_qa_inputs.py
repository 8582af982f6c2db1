"""An adversarial pass over the users' own files (cycle traces, vehicle files, fuel maps,
the EPA's test car list): each input that once gave a traceback, a message without its
place or a silently wrong result is refused in one line naming the file, the line (or key)
and the problem, with exit status 2."""

import csv
import json
import re
from pathlib import Path

import pandas as pd
import pytest

from cvpst.cli import main
from faults_helpers import ROOT, one_line
from models.errors import ModelInputError
from models.fuel_map_file import read_fuel_map
from models.vehicle_file import read_vehicle_file


def refused(capsys, *args) -> str:
    """The one line of ``cvpst ARGS`` refused as bad input (exit status 2)."""
    try:
        status = main([str(a) for a in args])
    except SystemExit as exc:  # argparse's refusals
        status = exc.code
    _, err = capsys.readouterr()
    line = one_line(err)
    assert status == 2, (args, status, err)
    return line


def test_a_time_beyond_the_year_9999_as_an_epoch_stamp_is_refused_naming_its_line(tmp_path, capsys):
    # was: "internal error OverflowError: date value out of range", exit 1
    for header, first in (("t_s", "1e12"), ("time_ms", "1e16"), ("epoch", "-1e15")):
        path = tmp_path / f"{header}.csv"
        path.write_text(f"{header},v_kmh\n{first},0\n{float(first) + 1:.17g},0\n")
        line = refused(capsys, "cycles", "--file", path)
        assert f"{path}: line 2, column 1 ('{header}')" in line and "outside the years 1 to 9999" in line, line


def test_a_number_with_an_underscore_is_no_number_in_any_column(tmp_path, capsys):
    # was: '1_0' read as 10 (Python's float groups digits with underscores), silently
    for text, line in (
        ("t_s,v_kmh\n0,0\n1,1_0\n2,0\n", "line 3, column 2 ('v_kmh')"),
        ("t_s,v_kmh\n0,0\n1_0,0\n", "line 3, column 1 ('t_s')"),
        ("time,v_kmh\n1700000000,0\n17_00000001,0\n", "line 3, column 1 ('time')"),
    ):
        path = tmp_path / "trip.csv"
        path.write_text(text)
        message = refused(capsys, "cycles", "--file", path)
        assert line in message and "is not a number" in message, message


@pytest.mark.parametrize("name", ["trip.xlsx", "trip.xlsm", "trip.xls", "trip.csv", "trip"])
@pytest.mark.parametrize("option", ["cycles --file", "optimise --layout cvpst --cycle-file"])
def test_an_excel_workbook_given_as_a_trace_is_refused_naming_the_file(tmp_path, capsys, name, option):
    # was: "trip.xlsx: not a UTF-8 text file" (or a header of noise from the zip's bytes)
    import zipfile

    path = tmp_path / name
    if name.endswith(".xls"):
        path.write_bytes(b"\xd0\xcf\x11\xe0\xa1\xb1\x1a\xe1" + bytes(504))  # an OLE2 file, Excel 97-2003
    else:
        with zipfile.ZipFile(path, "w") as archive:  # what a workbook is: a zip of XML parts
            archive.writestr("[Content_Types].xml", "<Types/>")
            archive.writestr("xl/workbook.xml", "<workbook/>")
    message = refused(capsys, *option.split(), path)
    assert message.endswith(
        f"{path}: an Excel workbook, not a CSV: export it as CSV (comma-separated, decimals "
        "with a point, one header line such as 't_s,v_kmh')"
    ), message


def test_a_zip_archive_given_as_a_trace_is_refused_naming_the_file(tmp_path, capsys):
    import zipfile

    path = tmp_path / "trip.csv"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("trip.csv", "t_s,v_kmh\n0,0\n1,0\n")
    message = refused(capsys, "cycles", "--file", path)
    assert message.endswith(f"{path}: a zip archive, not a CSV: unpack it and give the CSV inside"), message


@pytest.mark.parametrize("header, more", [("time", ()), ("t_s", ()), ("timestamp", ()), ("time", ("--time-unit", "s"))])
def test_spreadsheet_day_numbers_as_times_are_refused_naming_the_column(tmp_path, capsys, header, more):
    # was: 'time' refused as a column without a unit, t_s and timestamp read as seconds: an hour's trip
    # 0.04 s long, accelerations of 1e4 m/s^2 (accepted: no span reached the 1 s of the acceleration check)
    path = tmp_path / "excel.csv"
    stamps = [45286.5 + k / 86400 for k in range(120)] + [45286.5 + (150 + k) / 86400 for k in range(30)]
    path.write_text(f"{header},v_kmh\n" + "".join(f"{t:.8f},{min(k, 30)}\n" for k, t in enumerate(stamps)))
    message = refused(capsys, "cycles", "--file", path, *more)
    assert message.endswith(
        f"{path}: line 2, column 1 ({header!r}): the times look like spreadsheet day numbers (days since "
        "1899-12-30: 45286.50000000 is 2023-12-26 12:00:00, the samples 1 s apart), not seconds; convert "
        "them to seconds, e.g. t_s = (day - first day) * 86400"
    ), message


def test_seconds_since_a_start_in_the_day_number_range_are_read_as_seconds(tmp_path):
    from drive_cycles import load

    path = tmp_path / "trip.csv"
    for step in (1.0, 0.1, 0.01):  # a 1 Hz, 10 Hz, 100 Hz log of seconds since the ECU woke, 12.6 h ago
        path.write_text("t_s,v_kmh\n" + "".join(f"{45286 + k * step:.2f},0\n" for k in range(50)))
        assert load(path).t_s[-1] == pytest.approx(45286 + 49 * step)


# --- validate --certification on a broken test car list -------------------------------------------------
EPA_SAMPLE = Path(__file__).parents[1] / "data" / "epa_test_car_list_sample.csv"


def car_list(tmp_path, vehicle_id="CN7U10MC175F", keep_others=False, **cells) -> Path:
    """The sample list, its rows of ``vehicle_id`` only (with ``keep_others`` all of them),
    ``cells`` (column -> text) set in that vehicle's rows."""
    with open(EPA_SAMPLE, encoding="utf-8-sig", newline="") as handle:
        rows = list(csv.reader(handle))
    header, body = rows[0], rows[1:]
    ids = header.index("Test Vehicle ID")
    out = [header]
    for row in body:
        if row[ids] == vehicle_id:
            for column, text in cells.items():
                row[header.index(column)] = text
        if row[ids] == vehicle_id or keep_others:
            out.append(row)
    path = tmp_path / "list.csv"
    with open(path, "w", encoding="utf-8", newline="") as handle:
        csv.writer(handle).writerows(out)
    return path


@pytest.mark.parametrize("text", ["abc", "", "0", "-250", "0.25", "1_0"])
def test_a_measured_co2_that_is_no_co2_is_refused_naming_its_line_and_column(tmp_path, capsys, text):
    # was: an internal error (ValueError 'abc', ZeroDivisionError '0', the parity figure's NaN limits ''),
    # or a silent +82682 % (0.25: kg/mi), -183 % (-250)
    path = car_list(tmp_path, **{"CO2 (g/mi)": text})
    line = refused(capsys, "validate", "--certification", path, "--workers", 1, "--no-progress")
    assert f"{path}: line 2: 'CO2 (g/mi)' = {text!r}: expected a number from 10 to 3000 g/mi" in line, line


def test_a_bag_that_is_no_fuel_economy_is_refused_naming_its_line_and_column(tmp_path, capsys):
    path = car_list(tmp_path, **{"FE Bag 3": "x"})  # was: an internal error, ValueError
    line = refused(capsys, "validate", "--certification", path, "--workers", 1, "--no-progress")
    assert f"{path}: line 2: 'FE Bag 3' = 'x': expected mpg" in line, line


@pytest.mark.parametrize(
    "cells",
    [
        {"Tested Transmission Type": "Automatic"},
        {"Analytically Derived FE?": "Yes"},
        {"Test Fuel Type Description": "E85"},
    ],
)
def test_a_list_with_no_car_to_compare_is_refused(tmp_path, capsys, cells):
    # was: an internal error (the parity figure's NaN axis limits), exit 1
    path = car_list(tmp_path, **cells)
    line = refused(capsys, "validate", "--certification", path, "--workers", 1, "--no-progress")
    assert f"{path}: no conventional CVT configuration" in line and "nothing to compare" in line, line


def test_a_list_whose_every_car_is_refused_writes_its_rows_and_an_empty_figure(tmp_path, capsys):
    # was: an internal error ('abc': ValueError; a range: the parity figure's NaN axis limits), exit 1
    for cells in ({"Test Veh Displacement (L)": "abc"}, {"Target Coef C (lbf/mph**2)": "0.4"}):
        path = car_list(tmp_path, **cells)
        out = tmp_path / "cert"
        status = main(["validate", "--certification", str(path), "--workers", "1", "--no-progress", "--out", str(out)])
        _, err = capsys.readouterr()
        assert status == 1, err  # was 0: a run whose every car was refused said it was done
        assert "Traceback" not in err and "internal error" not in err, err
        assert (
            f"refused: CN7U10MC175F 0 HYUNDAI Elantra: ModelInputError: list.csv: line 2: '{next(iter(cells))}'" in err
        )
        table = pd.read_csv(out / "certification.csv")
        assert len(table) == 1 and table["error"].str.contains("line 2").all()
        assert (out / "parity.png").stat().st_size > 0


def test_a_number_with_an_underscore_is_no_number_in_a_fuel_map_nor_a_record(tmp_path, capsys):
    # was: '0_3262' g/s read as 3262 (refused as fuel falling with torque, the wrong reason), and
    # a displacement '1_6' as 16 l (refused as out of range, the wrong reason)
    text = (ROOT / "models" / "engines" / "generic_atkinson.csv").read_text(encoding="utf-8")
    (tmp_path / "map.csv").write_text(text.replace("\n700,50,0.3262\n", "\n700,50,0_3262\n"), encoding="utf-8")
    car = (ROOT / "models" / "vehicles" / "reference.toml").read_text(encoding="utf-8")
    head, engine = car.split("[engine]\n")
    engine = engine[engine.index("[driveline]") :]
    car = head.replace('name = "reference"', 'name = "mapped"')
    car += '[engine]\nfuel_map = "map.csv"\nmax_speed_rpm = 4000.0\ninertia_kg_m2 = 0.2\n\n' + engine
    (tmp_path / "car.toml").write_text(car, encoding="utf-8")
    line = refused(capsys, "vehicles", "--check", tmp_path / "car.toml")
    assert "map.csv: line 25: '700,50,0_3262': not a number" in line, line
    path = car_list(tmp_path, **{"Test Veh Displacement (L)": "1_6"})
    line = refused(
        capsys, "vehicles", "--from-epa-test-car-list", path, "--vehicle-id", "CN7U10MC175F", "--config", "0"
    )
    assert "line 2: 'Test Veh Displacement (L)' = '1_6': expected a number" in line, line


@pytest.mark.parametrize(
    "key, line, table",
    [
        ("top_speed_kmh = 150.0", "[vehicle] unknown key 'top_speed_kmh'", "driveline"),
        ("f0_N = 120.0", "[vehicle] unknown key 'f0_N'", "road_load"),
        ("rated_torque_Nm = 150.0", "[vehicle] unknown key 'rated_torque_Nm'", "transmission"),
        ('fuel_map = "generic_atkinson"', "[vehicle] unknown key 'fuel_map'", "engine"),
    ],
)
def test_a_key_in_the_wrong_table_is_refused_naming_the_table_it_belongs_in(tmp_path, capsys, key, line, table):
    # was: only the valid keys of the table it stood in (and, for rated_torque_Nm, "did you mean drag_area_m2?")
    car = (ROOT / "models" / "vehicles" / "reference.toml").read_text(encoding="utf-8")
    car = car.replace('name = "reference"', 'name = "mine"').replace(
        "\nwheel_radius_m = 0.29", f"\n{key}\nwheel_radius_m = 0.29"
    )
    (tmp_path / "car.toml").write_text(car, encoding="utf-8")
    message = refused(capsys, "vehicles", "--check", tmp_path / "car.toml")
    name = key.split(" = ")[0]
    assert line in message and message.endswith(f"; {name} is a key of [{table}]"), message


def test_an_empty_road_load_table_is_refused_as_empty_naming_what_it_takes(tmp_path, capsys):
    # was: "[vehicle] drag_area_m2 missing: a required key", the empty [road_load] not mentioned
    car = (ROOT / "models" / "vehicles" / "reference.toml").read_text(encoding="utf-8")
    car = car.replace('name = "reference"', 'name = "mine"').replace("[engine]\n", "[road_load]\n\n[engine]\n", 1)
    (tmp_path / "both.toml").write_text(car, encoding="utf-8")  # c_r and c_d A given: the empty table harmless
    assert read_vehicle_file(tmp_path / "both.toml").vehicle.drag_area_m2 == 0.7
    for line in ("drag_area_m2 = 0.7", "rolling_coefficient = 0.01"):
        car = re.sub(rf"\n{line}[^\n]*", "", car)
    (tmp_path / "car.toml").write_text(car, encoding="utf-8")
    message = refused(capsys, "vehicles", "--check", tmp_path / "car.toml")
    assert f"{tmp_path / 'car.toml'}: [road_load] is empty: give its three coefficients, f0_N, f1_N_s_per_m, " in (
        message
    ), message
    assert "the EPA's a_lbf, b_lbf_per_mph, c_lbf_per_mph2" in message and "drag_area_m2 missing" not in message
    assert message.endswith(
        "or delete the table and give [vehicle] rolling_coefficient and drag_area_m2 (docs/vehicles.md)"
    )


def _map_car(tmp_path, *engine_lines: str) -> Path:
    """The reference car with an [engine] of a fuel map: ``engine_lines``."""
    car = (ROOT / "models" / "vehicles" / "reference.toml").read_text(encoding="utf-8")
    head, rest = car.split("[engine]\n")
    car = head.replace('name = "reference"', 'name = "mine"') + "[engine]\n" + "\n".join(engine_lines) + "\n\n"
    (tmp_path / "car.toml").write_text(car + rest[rest.index("[driveline]") :], encoding="utf-8")
    return tmp_path / "car.toml"


def test_a_misspelt_shipped_fuel_map_name_is_refused_with_the_nearest_name(tmp_path, capsys):
    # was: "generic_atkinsn: no such fuel map file (or a shipped map's name: ...)", no nearest name
    from models.fuel_map import fuel_map

    message = refused(capsys, "vehicles", "--check", _map_car(tmp_path, 'fuel_map = "generic_atkinsn"'))
    assert "[engine] fuel_map: unknown fuel map 'generic_atkinsn'; did you mean generic_atkinson" in message, message
    with pytest.raises(ModelInputError, match="unknown fuel map 'generic_atkinsn'; did you mean generic_atkinson"):
        fuel_map("generic_atkinsn")
    with pytest.raises(ModelInputError, match=r"maps/none\.csv: no such fuel map file"):  # a path stays a path
        fuel_map("maps/none.csv")


@pytest.mark.parametrize(
    "line, words",
    [
        ("max_speed_rpm = 9000.0", "9000 rpm must lie within the speeds of the fuel map 'generic_atkinson', 700 to"),
        ("rated_power_kW = 400.0", "is 3.46 times the rated power of the map 'generic_atkinson', 115.7 kW"),
    ],
)
def test_a_fuel_map_named_in_a_message_is_quoted_once(tmp_path, capsys, line, words):
    # was: "the fuel map 'generic_atkinson''s 700 to 6000 rpm", "the map 'generic_atkinson''s 115.7 kW"
    message = refused(
        capsys, "vehicles", "--check", _map_car(tmp_path, 'fuel_map = "generic_atkinson"', line, "inertia_kg_m2 = 0.2")
    )
    assert words in message and "''s" not in message, message


def test_a_table_key_at_the_top_level_is_refused_naming_its_table(tmp_path, capsys):
    car = (ROOT / "models" / "vehicles" / "reference.toml").read_text(encoding="utf-8")
    car = car.replace('name = "reference"', 'name = "mine"').replace("\nmass_kg = 1150.0", "\n")
    car = car.replace("format_version = 1\n", "format_version = 1\nmass_kg = 1150.0\n")
    (tmp_path / "car.toml").write_text(car, encoding="utf-8")
    message = refused(capsys, "vehicles", "--check", tmp_path / "car.toml")
    assert "unknown table or key 'mass_kg'" in message and message.endswith("; mass_kg is a key of [vehicle]"), message


def test_a_row_of_the_test_car_list_is_named_by_its_line_after_a_cell_of_two_lines(tmp_path, capsys):
    # was: 'line 4' for the row on line 5 (rows were counted, not lines, after a quoted cell of two lines)
    path = car_list(tmp_path, keep_others=True, **{"N/V Ratio": "abc"})
    text = path.read_text(encoding="utf-8").replace(",MALIBU,", ',"MALIBU\nLS",', 1)
    path.write_text(text, encoding="utf-8")
    line_no = next(k for k, line in enumerate(text.splitlines(), start=1) if ",abc," in line)
    message = refused(
        capsys, "vehicles", "--from-epa-test-car-list", path, "--vehicle-id", "CN7U10MC175F", "--config", "0"
    )
    assert line_no == 5 and f"line {line_no}: 'N/V Ratio' = 'abc'" in message, message


def test_a_column_of_the_test_car_list_given_twice_is_refused(tmp_path, capsys):
    # was: the first of the two read, silently
    path = car_list(tmp_path)
    lines = path.read_text(encoding="utf-8").splitlines()
    path.write_text(
        "\n".join([lines[0] + ",N/V Ratio"] + [line + ",99" for line in lines[1:]]) + "\n", encoding="utf-8"
    )
    for args in (
        ("vehicles", "--from-epa-test-car-list", path, "--vehicle-id", "CN7U10MC175F", "--config", "0"),
        ("validate", "--certification", path, "--workers", 1, "--no-progress"),
    ):
        message = refused(capsys, *args)
        assert f"{path}: line 1 (header): a column read is there twice ('N/V Ratio' is columns 24, 68)" in message


@pytest.mark.parametrize("separator", [",", ";"])
def test_a_spreadsheets_separator_line_is_named_as_one(tmp_path, capsys, separator):
    # was: "no time column among 'sep=', ''" (sep=,) and "columns must be separated by commas, found 'sep=;'"
    path = tmp_path / "export.csv"
    rows = ["t_s,v_kmh", "0,0", "1,3.6", "2,0"]
    path.write_text("\r\n".join([f"sep={separator}"] + [r.replace(",", separator) for r in rows]) + "\r\n")
    message = refused(capsys, "cycles", "--file", path)
    assert f"{path}: line 1: 'sep={separator}' is a spreadsheet's separator line, not a header" in message, message


@pytest.mark.parametrize(
    "args",
    [
        ("simulate", "--cycle", "nedc", "--layout", "cvpst", "--no-plots"),
        ("cycles",),
        ("compare", "--cycles", "nedc", "--layouts", "cvpst", "--workers", "1", "--no-progress"),
        ("sweep", "--param", "pump_power_W=150", "--cycles", "nedc", "--scheduler", "serial", "--out", "sweep"),
        ("schedule-map", "--layout", "cvpst", "--train", "nedc", "--no-check", "--no-plots"),
    ],
)
def test_grade_options_that_would_be_ignored_are_refused(tmp_path, capsys, monkeypatch, args):
    # was: a shipped cycle driven flat, exit 0, whatever --grade-from altitude asked; --grade-window-m
    # without --grade-from altitude ignored
    monkeypatch.chdir(tmp_path)
    message = refused(capsys, *args, "--grade-from", "altitude")
    assert "--grade-from altitude: nedc is a shipped cycle, with no altitude" in message, message
    message = refused(capsys, *args, "--grade-window-m", "100")
    assert "--grade-window-m goes with --grade-from altitude" in message, message
    assert list(tmp_path.iterdir()) == []  # refused before anything was written


@pytest.mark.parametrize("option, value", [("--smooth", "2"), ("--resample", "2"), ("--max-gap-s", "5")])
def test_a_trace_option_on_a_shipped_training_cycle_of_schedule_map_is_applied(
    tmp_path, capsys, monkeypatch, option, value
):
    # was: schedule-map --train nedc --smooth 2 (or --resample, --max-gap-s, --gaps) trained on nedc as
    # shipped, the option silently ignored; simulate, optimise and compare apply it to a shipped cycle
    import numpy as np

    from cvpst.commands import schedule_map

    trained = []

    def train(cycles, *args, **kwargs):
        trained.extend(cycles)
        raise ModelInputError("stopped before training (test)")

    monkeypatch.setattr(schedule_map, "train_policy", train)
    monkeypatch.chdir(tmp_path)
    refused(capsys, "schedule-map", "--layout", "cvpst", "--train", "nedc", "--no-plots")
    assert trained == ["nedc"]  # no option: the shipped cycle by its name, as before
    trained.clear()
    refused(capsys, "schedule-map", "--layout", "cvpst", "--train", "nedc", "--no-plots", option, value)
    [cycle] = trained
    ops = [record["op"] for record in cycle.metadata.get("preprocessing", [])]
    if option == "--smooth":
        assert ops == ["smooth"], ops
    if option == "--resample":
        assert ops == ["resample"] and np.allclose(np.diff(cycle.t_s), 2.0), ops
    if option == "--max-gap-s":
        assert ops == ["refuse_gaps"], ops
    from ocp.schedule_map.fit import _resolve_cycle

    assert _resolve_cycle(cycle)[1] == "shipped, prepared"  # was recorded as 'file nedc.csv'


def test_grade_window_is_taken_with_grade_from_altitude(tmp_path, capsys):
    path = tmp_path / "hill.csv"
    path.write_text("t_s,v_kmh,altitude_m\n" + "".join(f"{k},36,{100 + 0.5 * k}\n" for k in range(61)))
    assert main(["cycles", "--file", str(path), "--grade-from", "altitude", "--grade-window-m", "150"]) == 0
    assert "grade_from_altitude(window_m=150)" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args",
    [
        ("--check", ""),
        ("--check", " "),
        ("--from-summary", ""),
        ("--from-epa-test-car-list", "", "--vehicle-id", "CN7U10MC175F", "--config", "0"),
    ],
)
def test_an_empty_vehicle_to_check_or_write_is_refused(capsys, args):
    # was: --check '' and --from-summary '' listed the shipped vehicles, exit 0 (an unset shell variable)
    message = refused(capsys, "vehicles", *args)
    assert message.endswith(f"{args[0]} {args[1]!r}: an empty name or path (an unset shell variable?)"), message


@pytest.mark.parametrize(
    "args, option",
    [
        (("cycles", "--file", ""), "--file"),  # was: the shipped cycles listed, exit 0
        (("validate", "--certification", ""), "--certification"),  # was: the thesis's comparison, exit 0
        (("optimise", "--cycle-file", "", "--layout", "cvpst"), "--cycle-file"),  # was: '.: cannot read the file'
        (("simulate", "--cycle", "nedc", "--layout", "cvpst", "--policy", ""), "--policy"),
        (
            ("compare", "--cycle-dir", "", "--layouts", "cvpst", "--out", "study"),
            "--cycle-dir",
        ),  # was: every CSV under .
        (("compare", "--cycle-file", "", "--layouts", "cvpst", "--out", "study"), "--cycle-file"),
    ],
)
def test_an_empty_path_to_read_is_refused_naming_the_option(tmp_path, capsys, monkeypatch, args, option):
    monkeypatch.chdir(tmp_path)
    message = refused(capsys, *args)
    assert f"argument {option}: expected a path, got '' (an unset shell variable?)" in message, message
    assert list(tmp_path.iterdir()) == []


def test_one_column_named_for_two_quantities_is_refused(tmp_path, capsys):
    # was: 'the speed column 't_s' states no unit' (and with --speed-unit, the time read as the speed)
    path = tmp_path / "log.csv"
    path.write_text("t_s,v_kmh\n0,0\n1,3.6\n2,0\n")
    message = refused(capsys, "cycles", "--file", path, "--columns", "time=t_s,speed=t_s", "--speed-unit", "kmh")
    assert message.endswith(f"{path}: line 1: --columns names column 1 ('t_s') for both the time and the speed"), (
        message
    )
    message = refused(capsys, "cycles", "--file", path, "--columns", "speed=v_kmh,grade=v_kmh")
    assert "--columns names column 2 ('v_kmh') for both the speed and the grade" in message, message


def test_a_result_with_a_map_file_written_back_elsewhere_reads_the_same_map(tmp_path, capsys, monkeypatch):
    # was: fuel_map = "maps/map.csv" (the path as recorded, relative to the working directory)
    # written into out/car.toml, which reads it relative to out/: "no such fuel map file"
    monkeypatch.chdir(tmp_path)
    (tmp_path / "maps").mkdir()
    text = (ROOT / "models" / "engines" / "generic_atkinson.csv").read_text(encoding="utf-8")
    (tmp_path / "maps" / "map.csv").write_text(text.replace('name = "generic_atkinson"', 'name = "mine"'))
    car = (ROOT / "models" / "vehicles" / "reference.toml").read_text(encoding="utf-8")
    head, engine = car.split("[engine]\n")
    car = head.replace('name = "reference"', 'name = "mapped"') + '[engine]\nfuel_map = "map.csv"\n'
    car += "max_speed_rpm = 4000.0\ninertia_kg_m2 = 0.2\n\n" + engine[engine.index("[driveline]") :]
    (tmp_path / "maps" / "car.toml").write_text(car, encoding="utf-8")
    summary = {"vehicle": "mapped", "vehicle_spec": read_vehicle_file("maps/car.toml").to_dict()}
    (tmp_path / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
    for out in ("out/car.toml", "out/deep/car.toml", "again.toml"):
        (tmp_path / out).parent.mkdir(parents=True, exist_ok=True)
        assert main(["vehicles", "--from-summary", "summary.json", "--out", out]) == 0, capsys.readouterr().err
        again = read_vehicle_file(out)
        assert again.engine.fuel_map.sha256 == read_fuel_map("maps/map.csv").sha256
    capsys.readouterr()


@pytest.mark.parametrize(
    "line, words",
    [
        ('# name = ""', "header: name = '': expected a non-empty one-line text"),
        ("# rated_power_kW = -5", "header: rated_power_kW = -5: expected a positive number"),
        ("# rated_speed_rpm = 0", "header: rated_speed_rpm = 0: expected a positive number"),
        ("# reference_displacement_l = nan", "header: reference_displacement_l = nan: expected a positive number"),
    ],
)
def test_a_fuel_map_header_of_no_name_or_a_number_not_positive_is_refused(tmp_path, line, words):
    # was: read, the map named '' in every result, a rated power of -5 kW kept
    text = (ROOT / "models" / "engines" / "generic_atkinson.csv").read_text(encoding="utf-8")
    key = line.split(" = ")[0]
    text = "\n".join(ln for ln in text.splitlines() if not ln.startswith(key + " ")) + "\n"
    (tmp_path / "map.csv").write_text(text.replace("# format_version = 1\n", f"# format_version = 1\n{line}\n"))
    with pytest.raises(ModelInputError, match="map.csv: " + re.escape(words)):
        read_fuel_map(tmp_path / "map.csv")
