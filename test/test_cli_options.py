"""Numeric CLI options: finite and in range at parse time, one line naming the range (issue 11)."""
import argparse

import pytest

from crane_twin.cli import SUBCOMMANDS, build_parser, main
from crane_twin.cli.options import NUMBERS, Number


def _subparser(name):
    parser = build_parser([name])
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


@pytest.mark.parametrize("name", list(SUBCOMMANDS))
def test_every_numeric_option_uses_the_table_and_its_default_is_in_range(name):
    for action in _subparser(name)._actions:
        assert action.type not in (float, int), f"{name} {action.option_strings}: use cli.options.number()"
        if isinstance(action.type, Number) and action.default is not None:
            assert action.type.contains(action.default), (name, action.option_strings, action.default)


ISSUE_CASES = [  # the issue's examples and their kin; each subcommand's numeric options
    (["simulate", "--duration", "1e308"], "--duration: 1e308 s is out of range; allowed (0, 3600] s"),
    (["simulate", "--duration", "1e-9"], "--duration 1e-09 s is shorter than one sample"),
    (["simulate", "--duration", "0"], "out of range; allowed (0, 3600] s"),
    (["simulate", "--accel-decimation", "100000"], "--accel-decimation: 100000 is out of range; allowed an integer in [1, 1000]"),
    (["simulate", "--joint-decimation", "2.5"], "'2.5' is not an integer"),
    (["run", "--duration", "inf"], "--duration: 'inf' is not a finite number"),
    (["run", "--timeout", "-1"], "--timeout: -1 s is out of range"),
    (["analyze", "b.mcap", "--start", "nan"], "--start: 'nan' is not a finite number; allowed [0, 3.2e+07] s"),
    (["analyze", "b.mcap", "--end", "0"], "--end: 0 s is out of range"),
    (["analyze", "b.mcap", "--rate", "1e400"], "--rate: '1e400' is not a finite number"),
    (["analyze", "b.mcap", "--max-gap", "-0.1"], "--max-gap: -0.1 s is out of range"),
    (["replay", "b.mcap", "--rate", "1e-300"], "--rate: 1e-300 is out of range; allowed [0.001, 1000]"),
    (["replay", "b.mcap", "--start-offset", "nan"], "--start-offset: 'nan' is not a finite number"),
    (["replay", "b.mcap", "--clock-hz", "nan"], "--clock-hz: 'nan' is not a finite number; allowed [0, 10000] Hz"),
    (["replay", "b.mcap", "--wait-for-subscribers", "x"], "'x' is not a number"),
    (["study", "--jobs", "0"], "--jobs: 0 is out of range; allowed an integer in [1, 256]"),
    (["study", "--domain-base", "233"], "--domain-base: 233 is out of range"),
    (["study", "--duration", "-5"], "--duration: -5 s is out of range"),
]


@pytest.mark.parametrize("argv, message", ISSUE_CASES)
def test_bad_number_exits_2_with_the_allowed_range(argv, message, tmp_path, capsys):
    out = [] if argv[0] in ("replay",) else ["--out", str(tmp_path / "out")]
    with pytest.raises(SystemExit) as info:
        code = main(argv + out)
        raise SystemExit(code)
    assert info.value.code == 2
    err = capsys.readouterr().err
    error_lines = [line for line in err.splitlines() if "error:" in line]
    assert len(error_lines) == 1 and message in error_lines[0], err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_every_row_is_used_and_describes_itself():
    used = set()
    for name in SUBCOMMANDS:
        used |= {key for key, spec in NUMBERS.items()
                 for a in _subparser(name)._actions if a.type is spec}
    assert used == set(NUMBERS)
    assert NUMBERS["duration"].describe() == "(0, 3600] s"
