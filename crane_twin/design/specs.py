"""The SPEC of ``--vary PATH=SPEC``: which values one axis of a study takes.

Three forms, each of plain values or of factors (``x0.5`` = half the file's value):

==================  ============================  =======================================
form                example                       values
==================  ============================  =======================================
list                ``4e3,9e3,16e3``              the listed values, in that order
range with count    ``4e3:16e3:7``                7 values evenly spaced, ends included
log range           ``4e3:16e3:7:log``            7 values evenly spaced in log
factors             ``x0.5,x1,x2``, ``x0.5:x2:4`` the file's value times each factor
range (lhs only)    ``4e3:16e3`` (``:log``)       sampled continuously by ``--design lhs``
==================  ============================  =======================================

A grid needs a count for every range; a Latin hypercube samples a range
continuously (a count, if given, is not used) and a list by picking among
its entries, one stratum per entry. Values are kept as given: a factor stays
the string ``"x0.5"`` until :func:`crane_twin.design.variants.apply_assignments`
multiplies it into the file's value.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crane_twin.errors import ConfigError

__all__ = ["Spec", "parse_spec", "parse_factor", "format_factor", "MAX_COUNT"]

#: Largest count of a range (a 10^4-point axis is a typing error, not a study).
MAX_COUNT = 10_000

_FORMS = "a list (4e3,9e3,16e3), a range with a count (4e3:16e3:7, optionally :log), or factors (x0.5,x1,x2 or x0.5:x2:4)"


def parse_factor(text: str) -> float | None:
    """The factor of ``"x0.5"`` (0.5), or None if ``text`` is not a factor."""
    text = text.strip()
    if text[:1] not in ("x", "X"):
        return None
    try:
        value = float(text[1:])
    except ValueError:
        return None
    return value


def format_factor(factor: float) -> str:
    """``0.5 -> "x0.5"``: the assignment form of a factor (shortest exact repr)."""
    factor = float(factor)
    return f"x{int(factor)}" if factor.is_integer() and abs(factor) < 1e15 else f"x{factor!r}"


def _number(text, spec, factor):
    """One entry of a SPEC: (value, is_factor)."""
    text = text.strip()
    f = parse_factor(text)
    if f is not None:
        value, is_factor = f, True
    else:
        try:
            value, is_factor = float(text), False
        except ValueError:
            raise ConfigError(f"SPEC {spec!r}: {text!r} is not a number or a factor like x0.5; a SPEC is {_FORMS}") from None
    if not math.isfinite(value):
        raise ConfigError(f"SPEC {spec!r}: {text!r} is not finite")
    if factor is not None and is_factor != factor:
        raise ConfigError(f"SPEC {spec!r}: mixes values and factors; give all as values or all as factors (x0.5)")
    return value, is_factor


@dataclass(frozen=True)
class Spec:
    """A parsed SPEC.

    Attributes
    ----------
    text : str
        As given.
    factor : bool
        Entries are factors of the file's value, not values.
    values : tuple of float or None
        A list's entries (None for a range).
    low, high : float or None
        A range's ends.
    count : int or None
        A range's number of grid points (None: lhs only).
    log : bool
        A range spaced (grid) or sampled (lhs) evenly in log.
    """

    text: str
    factor: bool
    values: tuple | None = None
    low: float | None = None
    high: float | None = None
    count: int | None = None
    log: bool = False

    @property
    def is_range(self) -> bool:
        return self.values is None

    def _entry(self, x):
        return format_factor(x) if self.factor else float(x)

    def grid(self) -> list:
        """The grid values (floats, or factor strings ``"x0.5"``).

        Raises
        ------
        ConfigError
            A range without a count.
        """
        if not self.is_range:
            return [self._entry(v) for v in self.values]
        if self.count is None:
            raise ConfigError(f"SPEC {self.text!r}: a range needs a count for --design grid "
                              f"(LOW:HIGH:N, e.g. {self.text}:5); --design lhs samples it without one")
        if self.count == 1:
            return [self._entry(self.low)]
        if self.log:
            points = np.geomspace(self.low, self.high, self.count)
        else:
            points = np.linspace(self.low, self.high, self.count)
        points[0], points[-1] = self.low, self.high  # ends exactly as typed
        return [self._entry(v) for v in points]

    def sample(self, u: float):
        """The value at ``u`` in [0, 1): a point of a range, or the list entry of stratum ``floor(u n)``."""
        if not self.is_range:
            return self._entry(self.values[min(int(u * len(self.values)), len(self.values) - 1)])
        if self.log:
            value = math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        else:
            value = self.low + u * (self.high - self.low)
        return self._entry(value)


def parse_spec(text: str) -> Spec:
    """Parse a SPEC (see the module docstring).

    Raises
    ------
    ConfigError
        It does not parse, a range has LOW > HIGH, a count below 1 or above
        :data:`MAX_COUNT`, or a log range does not lie above 0.
    """
    spec = str(text).strip()
    if not spec:
        raise ConfigError(f"empty SPEC; a SPEC is {_FORMS}")
    if ":" not in spec:
        entries = [e for e in spec.split(",")]
        if any(not e.strip() for e in entries):
            raise ConfigError(f"SPEC {spec!r}: empty entry in the list; a SPEC is {_FORMS}")
        parsed = [_number(e, spec, None) for e in entries]
        factor = parsed[0][1]
        for e in entries:
            _number(e, spec, factor)
        return Spec(spec, factor, values=tuple(v for v, _ in parsed))
    parts = [p.strip() for p in spec.split(":")]
    log = parts[-1].lower() == "log"
    if log:
        parts = parts[:-1]
    if len(parts) not in (2, 3) or "," in spec:
        raise ConfigError(f"SPEC {spec!r}: a range is LOW:HIGH[:N][:log]; a SPEC is {_FORMS}")
    low, factor = _number(parts[0], spec, None)
    high, _ = _number(parts[1], spec, factor)
    count = None
    if len(parts) == 3:
        try:
            count = int(parts[2])
        except ValueError:
            raise ConfigError(f"SPEC {spec!r}: the count {parts[2]!r} is not an integer (LOW:HIGH:N)") from None
        if not 1 <= count <= MAX_COUNT:
            raise ConfigError(f"SPEC {spec!r}: the count must be 1 to {MAX_COUNT}, got {count}")
    if low > high:
        raise ConfigError(f"SPEC {spec!r}: LOW {parts[0]} > HIGH {parts[1]}; a range goes from low to high")
    if log and low <= 0:
        raise ConfigError(f"SPEC {spec!r}: a log range needs LOW > 0, got {parts[0]}")
    if count is not None and count > 1 and low == high:
        raise ConfigError(f"SPEC {spec!r}: LOW = HIGH gives one value; use a count of 1 or a list")
    return Spec(spec, factor, low=low, high=high, count=count, log=log)
