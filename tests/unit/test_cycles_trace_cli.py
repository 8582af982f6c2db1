"""`cvpst cycles` with logged traces: the report, --json, and the trace options."""

import argparse
import csv
import io
import json

import pytest

import cvpst.cli as cli
from cvpst.commands.trace_options import seconds

COLUMNS = [
    "name",
    "duration_s",
    "distance_km",
    "max_speed_kmh",
    "mean_speed_kmh",
    "idle_fraction",
    "traction_energy_kJ",
    "braking_energy_kJ",
]


@pytest.fixture(autouse=True)
def only_cycles(monkeypatch):
    """Register just this sub-command: the others are built by other people in parallel."""
    monkeypatch.setattr(cli, "COMMANDS", {"cycles": "cycles"})


@pytest.fixture
def gps(tmp_path):
    """A 1 Hz log: at rest 0-2 s, a 20 s gap (lines 8-9), at rest 28-29 s."""
    rows = [(0, 0), (1, 0), (2, 0), (3, 3.6), (4, 7.2), (5, 10.8), (25, 10.8), (26, 7.2), (27, 3.6), (28, 0), (29, 0)]
    path = tmp_path / "gps.csv"
    path.write_text("# phone logger\nt_s,v_kmh\n" + "".join(f"{t},{v}\n" for t, v in rows))
    return path


def test_the_report_follows_the_table(gps, capsys):
    assert cli.main(["cycles", "--file", str(gps)]) == 0
    out = capsys.readouterr().out
    assert all(column in out for column in COLUMNS)
    report = out[out.index("trace 'gps'") :]
    assert out.index("traction_energy_kJ") < out.index("trace 'gps'")
    assert "11 samples over 29 s" in report and "20 s from t = 5 s (lines 8-9)" in report
    assert "2 s at the start" in report and "1 s at the end" in report  # rest 0-2 s and 28-29 s
    assert "gps: none (used as read)" in report


def test_json_to_stdout_alone(gps, capsys):
    assert cli.main(["cycles", "--file", str(gps), "--json", "-"]) == 0
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert report["samples"] == 11 and report["regular_sampling"] is False
    assert report["gaps"] == [{"start_s": 5.0, "length_s": 20.0, "start_line": 8, "end_line": 9}]
    assert report["leading_stop_s"] == 2 and report["prepared"] == [
        {"name": "gps", "preprocessing": [], "climb_m": 0.0, "descent_m": 0.0}
    ]
    assert "trace 'gps'" in captured.err  # the words went to stderr


def test_json_to_a_file_with_csv_on_stdout(gps, tmp_path, capsys):
    target = tmp_path / "report.json"
    assert (
        cli.main(
            [
                "cycles",
                "--file",
                str(gps),
                "--csv",
                "-",
                "--json",
                str(target),
                "--gaps",
                "split",
                "--resample",
                "500ms",
            ]
        )
        == 0
    )
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert [r["name"] for r in rows] == ["gps#1", "gps#2"] and set(COLUMNS) <= set(rows[0])
    assert float(rows[0]["duration_s"]) == 5 and float(rows[1]["duration_s"]) == 4
    report = json.loads(target.read_text())
    assert [[r["op"] for r in p["preprocessing"]] for p in report["prepared"]] == [["split_at_gaps", "resample"]] * 2


def test_gaps_refused_when_asked(gps, capsys):
    assert cli.main(["cycles", "--file", str(gps), "--gaps", "refuse"]) == 2
    err = capsys.readouterr().err
    assert str(gps) in err and "lines 8-9" in err and "Traceback" not in err
    assert cli.main(["cycles", "--file", str(gps), "--max-gap-s", "30"]) == 0


def test_resample_takes_any_step_where_dt_s_must_divide(capsys):
    assert cli.main(["cycles", "--resample", "2s", "--csv", "-"]) == 0
    rows = {r["name"]: r for r in csv.DictReader(io.StringIO(capsys.readouterr().out))}
    assert float(rows["udds"]["duration_s"]) == 1369  # the last step is 1 s
    assert float(rows["udds"]["distance_km"]) == pytest.approx(11.99, rel=0.005)
    assert cli.main(["cycles", "--dt-s", "2"]) == 2


def test_smoothing_is_reported(gps, capsys):
    assert cli.main(["cycles", "--file", str(gps), "--smooth", "3", "--max-gap-s", "30"]) == 0
    assert "gps: refuse_gaps(max_gap_s=30); smooth(window_s=3)" in capsys.readouterr().out


@pytest.mark.parametrize(
    "text, value",
    [("1", 1.0), ("1s", 1.0), ("0.1s", 0.1), ("100ms", 0.1), ("2.5", 2.5), (" 20 ms", 0.02), ("1e-1s", 0.1)],
)
def test_durations(text, value):
    assert seconds(text) == pytest.approx(value, rel=1e-15)


@pytest.mark.parametrize("option", ["--resample", "--smooth", "--max-gap-s"])
@pytest.mark.parametrize("value", ["-1", "0", "nan", "inf", "abc", "1h", ""])
def test_bad_durations_are_argparse_errors_naming_the_option(option, value, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["cycles", f"{option}={value}"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {option}" in err and "Traceback" not in err
    with pytest.raises(argparse.ArgumentTypeError):
        seconds(value)


@pytest.mark.parametrize(
    "argv, needle", [(["--resample", "1", "--dt-s", "1"], "not both"), (["--json", "-"], "--json")]
)
def test_conflicting_options_exit_2(argv, needle, capsys):
    assert cli.main(["cycles", *argv]) == 2
    assert needle in capsys.readouterr().err


def test_csv_and_json_cannot_both_take_stdout(gps, capsys):
    assert cli.main(["cycles", "--file", str(gps), "--csv", "-", "--json", "-"]) == 2
    assert "stdout" in capsys.readouterr().err


def test_bad_gaps_choice(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["cycles", "--gaps", "ignore"])
    assert info.value.code == 2 and "argument --gaps" in capsys.readouterr().err


@pytest.fixture
def noisy_log(tmp_path):
    """Two minutes at 10 Hz of a smooth trip with 0.3 km/h of GPS noise on the moving samples."""
    import numpy as np

    t = np.round(np.arange(0.0, 120.0 + 1e-9, 0.1), 1)
    v = 50.0 * np.sin(np.pi * t / 120.0) ** 2
    v = np.where(v > 0.5, v + np.random.default_rng(1).normal(0.0, 0.3, t.size), 0.0)
    path = tmp_path / "noisy.csv"
    path.write_text("t_s,v_kmh\n" + "".join(f"{a:.1f},{b:.3f}\n" for a, b in zip(t, np.maximum(v, 0.0))))
    return path


def test_a_noisy_log_is_named_with_the_option_that_smooths_it(noisy_log, capsys):
    assert cli.main(["cycles", "--file", str(noisy_log)]) == 0
    out = capsys.readouterr().out
    assert "note: noisy: smoothing over 2 s would remove" in out and "(--smooth 2 to smooth it" in out
    assert cli.main(["cycles", "--file", str(noisy_log), "--smooth", "2"]) == 0
    assert "note:" not in capsys.readouterr().out  # the report still says it of the trace as read


def test_every_command_that_reads_a_trace_notes_its_noise_on_stderr(noisy_log, capsys):
    import drive_cycles
    from cvpst.commands.common import prepared

    options = dict(resample=None, max_gap_s=None, gaps=None, grade_from="column", grade_window_m=None)
    cycle = drive_cycles.load_csv(noisy_log)
    prepared(argparse.Namespace(smooth=None, **options), cycle)
    assert "cvpst: note: noisy: smoothing over 2 s" in capsys.readouterr().err
    prepared(argparse.Namespace(smooth=2.0, **options), cycle)
    assert capsys.readouterr().err == ""
