"""Numeric command-line options: one table of ranges, checked by argparse at parse time.

Every numeric option of every subcommand is declared with ``type=number(KEY)``,
where ``KEY`` names a row of :data:`NUMBERS` (kind, unit, allowed range,
meaning)::

    from crane_twin.cli.options import number
    parser.add_argument("--duration", type=number("duration"), default=14.0, ...)

argparse calls the row's validator on the text given: a value that is not
a number, not finite (``nan``, ``inf``, ``1e999``), not an integer where one
is needed, or outside the range ends in argparse's usual error (exit 2)
whose one line names the option and the allowed range, e.g.::

    crane-twin simulate: error: argument --duration: 1e308 s is out of range;
    allowed (0, 3600] s

so nothing downstream meets an OverflowError, a zero-length record or a
silently accepted NaN. Defaults are not passed through ``type`` by argparse
unless they are strings; keep them inside the range (test/test_cli_options.py
checks every subcommand's defaults against the table).

A new subcommand (sweep, optimize, urdf, ...) adds its rows here, with the
unit and a range that says what the program can really do, and uses
``number(...)`` for each numeric option; a range that depends on another
option (a duration covering one output sample) is checked in the
subcommand's ``run`` with a :class:`~crane_twin.errors.ConfigError`.
"""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

__all__ = ["NUMBERS", "Number", "add_out_arguments", "number"]


@dataclass(frozen=True)
class Number:
    """One numeric option's kind and allowed range.

    Attributes
    ----------
    kind : type
        ``float`` or ``int``.
    lo, hi : float
        Bounds of the allowed range, in ``unit``.
    unit : str
        Unit printed after the values ("" for a pure number).
    lo_open : bool
        True when ``lo`` itself is excluded (a duration must be > 0).
    meaning : str
        What the option is, for the table in docs/failure.md.
    """

    kind: type
    lo: float
    hi: float
    unit: str = ""
    lo_open: bool = False
    meaning: str = ""

    def describe(self) -> str:
        """The allowed range as text, e.g. ``(0, 3600] s``."""
        unit = f" {self.unit}" if self.unit else ""
        what = "an integer in " if self.kind is int else ""
        return f"{what}{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}]{unit}"

    def contains(self, value) -> bool:
        """Whether ``value`` is finite and in range."""
        return (math.isfinite(value) and (value > self.lo if self.lo_open else value >= self.lo)
                and value <= self.hi)

    def __call__(self, text):
        unit = f" {self.unit}" if self.unit else ""
        try:
            value = float(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"{text!r} is not a number; allowed {self.describe()}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number; allowed {self.describe()}")
        if self.kind is int:
            if value != int(value):
                raise argparse.ArgumentTypeError(f"{text!r} is not an integer; allowed {self.describe()}")
            value = int(value)
        if not self.contains(value):
            raise argparse.ArgumentTypeError(f"{text}{unit} is out of range; allowed {self.describe()}")
        return value


# The longest simulated time a command accepts [s]: at the default rates a
# run's arrays grow by ~0.5 MB per simulated second, so an hour stays near
# 2 GB; longer studies are a sequence of runs.
_MAX_SIM_S = 3600.0
# Times inside a record (analyze windows, replay offsets) [s]: a year.
_MAX_RECORD_S = 3.2e7

#: Every numeric option of the CLI: key -> its kind and range.
NUMBERS: dict[str, Number] = {
    # simulate, run, study
    "duration": Number(float, 0.0, _MAX_SIM_S, "s", True, "simulated time"),
    "decimation": Number(int, 1, 1000, "", False,
                         "10 kHz / N output rate (1000 -> 10 Hz, the slowest useful stream)"),
    "timeout": Number(float, 0.0, 1e6, "s", True, "wall-clock limit"),
    # study
    "jobs": Number(int, 1, 256, "", False, "cases at once"),
    "domain_base": Number(int, 0, 232, "", False, "first ROS_DOMAIN_ID (DDS allows 0-232)"),
    # run
    "domain_id": Number(int, 0, 232, "", False, "the run's ROS_DOMAIN_ID (DDS allows 0-232)"),
    "lockstep_timeout": Number(float, 0.1, 3600.0, "s", False,
                               "longest wait for a controller's answer to one tick (the simulator's range)"),
    # analyze
    "analysis_rate": Number(float, 1.0, 1e5, "Hz", False, "resampling rate"),
    "max_gap": Number(float, 0.0, 60.0, "s", False, "longest gap bridged by interpolation"),
    "window_start": Number(float, 0.0, _MAX_RECORD_S, "s", False, "start of the evaluated window"),
    "window_end": Number(float, 0.0, _MAX_RECORD_S, "s", True, "end of the evaluated window"),
    # fatigue
    "n_ref": Number(float, 0.0, 1e15, "", True, "reference number of cycles of the S-N curve (EN 13001-3-1: 2e6)"),
    # replay
    "playback_rate": Number(float, 1e-3, 1e3, "", False, "playback speed factor"),
    "start_offset": Number(float, 0.0, _MAX_RECORD_S, "s", False, "bag time skipped"),
    "clock_hz": Number(float, 0.0, 1e4, "Hz", False, "/clock rate (0 = before every message)"),
    "wait_s": Number(float, 0.0, 3600.0, "s", False, "wait for subscribers"),
    # run, replay --view
    "view_port": Number(int, 1, 65535, "", False, "TCP port of the Foxglove WebSocket server"),
}


def number(key: str) -> Number:
    """The argparse ``type`` of the numeric option ``key`` of :data:`NUMBERS`."""
    try:
        spec = NUMBERS[key]
    except KeyError:
        raise KeyError(f"no numeric option {key!r} in crane_twin.cli.options.NUMBERS; "
                       f"add its row (kind, range, unit)") from None
    # The row itself is the validator: it raises ArgumentTypeError, whose
    # text argparse prints after "argument --option: ".
    return spec


def add_out_arguments(parser, what: str, replaced: str = "replaced whole") -> None:
    """``--out DIR`` and ``--overwrite``, with the same promise in every command's ``--help``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    what : str
        What DIR holds ("results folder").
    replaced : str
        What happens to the command's own earlier output in DIR.
    """
    parser.add_argument("--out", required=True, type=Path, metavar="DIR",
                        help=f"{what} (created; this command's own earlier output in it is {replaced}; a DIR "
                             f"holding other files, --out . included, is refused unless --overwrite)")
    parser.add_argument("--overwrite", action="store_true",
                        help="write into a DIR that holds other files: only this command's own files are "
                             "replaced, the others are left as they are")
