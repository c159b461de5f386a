"""Counts on the command line are checked where they are parsed, with the option named."""

import pytest

from tools.cli import main


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["robot", "--trials", "-1"], "--trials: must be an integer >= 1, got -1"),
        (["bench", "sim", "--json", "x.json", "--scenes", "0"], "--scenes: must be an integer >= 1, got 0"),
        (["scan", "--sim", "--views", "two", "--out", "rec"], "--views: must be an integer >= 1, got 'two'"),
    ],
)
def test_a_bad_count_is_refused_before_any_work(argv, named, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2 and named in capsys.readouterr().err
