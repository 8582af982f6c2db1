"""An adversarial pass over the users' own files (cycle traces, vehicle files, fuel maps,
the EPA's test car list): each input that once gave a traceback, a message without its
place or a silently wrong result is refused in one line naming the file, the line (or key)
and the problem, with exit status 2."""

from cvpst.cli import main
from faults_helpers import one_line


def refused(capsys, *args) -> str:
    """The one line of ``cvpst ARGS`` refused as bad input (exit status 2)."""
    status = main([str(a) for a in args])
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
