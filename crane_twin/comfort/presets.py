"""Measurement locations: weighting and multiplying factor per axis, per standard.

The factors are ISO 2631-1:1997 clause 8.2.2 / Table 1 and BS 6841:1987
Table 3 (comfort, seated): seat surface 1/1/1, backrest 0.8/0.5/0.4, feet
0.25/0.25/0.4.  They are the ones the paper's Tables 6-8 use (their PV and
SV rows recompute from the per-axis rows with them, see the tests).  The
"rigid seat" of the paper is the column point the seat is mounted on,
evaluated as if it were the seat surface; it is reported but not in SV.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from copy import deepcopy

from crane_twin.comfort.weighting import WEIGHTING_NAMES, WEIGHTINGS
from crane_twin.constants import LOCATIONS as LOCATIONS  # re-exported: the comfort layer's names
from crane_twin.constants import SV_LOCATIONS as SV_LOCATIONS
from crane_twin.errors import SignalError

#: Axes in ISO 2631-1 basicentric order: x fore-aft, y lateral, z vertical.
AXES = ("x", "y", "z")
STANDARDS = ("iso2631-1", "bs6841")

_SEAT_ISO = {"x": ("Wd", 1.0), "y": ("Wd", 1.0), "z": ("Wk", 1.0)}
_SEAT_BS = {"x": ("Wd", 1.0), "y": ("Wd", 1.0), "z": ("Wb", 1.0)}
_BACK = {"x": ("Wc", 0.8), "y": ("Wd", 0.5), "z": ("Wd", 0.4)}

#: ``LOCATION_PRESETS[standard][location][axis] = (weighting, factor)``.
LOCATION_PRESETS: dict[str, dict[str, dict[str, tuple[str, float]]]] = {
    "iso2631-1": {
        "seat_mount": dict(_SEAT_ISO),
        "seat": dict(_SEAT_ISO),
        "backrest": dict(_BACK),
        "feet": {"x": ("Wk", 0.25), "y": ("Wk", 0.25), "z": ("Wk", 0.4)},
    },
    "bs6841": {
        "seat_mount": dict(_SEAT_BS),
        "seat": dict(_SEAT_BS),
        "backrest": dict(_BACK),
        "feet": {"x": ("Wb", 0.25), "y": ("Wb", 0.25), "z": ("Wb", 0.4)},
    },
}


def check_standard(standard: str) -> str:
    """Return ``standard`` if known, else raise a :class:`SignalError` listing the valid ones."""
    if standard not in LOCATION_PRESETS:
        raise SignalError(f"unknown standard {standard!r}; valid: {', '.join(STANDARDS)}")
    return standard


def resolve_presets(standard: str, locations=None, presets=None) -> dict:
    """The effective ``{location: {axis: (weighting, factor)}}`` table.

    Parameters
    ----------
    standard : str
        ``"iso2631-1"`` or ``"bs6841"``: the base presets.
    locations : iterable of str, optional
        Locations to evaluate; default all of the standard's presets plus
        any new ones in ``presets``.
    presets : dict, optional
        Overrides ``{location: {axis: (weighting, factor)}}``; an axis left
        out keeps the standard's entry; a new location must give all axes.
    """
    table = deepcopy(LOCATION_PRESETS[check_standard(standard)])
    if presets is not None and not isinstance(presets, Mapping):
        raise SignalError(f"presets must be {{location: {{axis: (weighting, factor)}}}}, got "
                          f"{type(presets).__name__}")
    for loc, axes in (presets or {}).items():
        if not isinstance(axes, Mapping):
            raise SignalError(f"presets[{loc!r}] must be {{axis: (weighting, factor)}} with axes "
                              f"x, y, z, got {axes!r}")
        entry = table.setdefault(loc, {})
        for axis, spec in axes.items():
            if axis not in AXES:
                raise SignalError(f"unknown axis {axis!r} in presets for {loc!r}; valid: x, y, z")
            try:
                weighting, factor = spec
                factor = float(factor)
            except (TypeError, ValueError):
                raise SignalError(
                    f"preset {loc}.{axis} must be (weighting, factor), got {spec!r}") from None
            if weighting not in WEIGHTINGS:
                raise SignalError(f"unknown frequency weighting {weighting!r} in presets for "
                                  f"{loc}.{axis}; valid: {', '.join(WEIGHTING_NAMES)}")
            if not (math.isfinite(factor) and factor >= 0.0):
                raise SignalError(f"multiplying factor {loc}.{axis} must be a finite number "
                                  f">= 0, got {factor}")
            entry[axis] = (weighting, factor)
        missing = [a for a in AXES if a not in entry]
        if missing:
            raise SignalError(f"preset for new location {loc!r} lacks axes {missing}")
    if locations is None:
        locations = tuple(table)
    ignored = [loc for loc in (presets or {}) if loc not in locations]
    if ignored:
        # A preset that is silently not evaluated looks like a result that is missing.
        raise SignalError(f"presets give {', '.join(map(repr, ignored))}, which is not among the "
                          f"locations evaluated ({', '.join(locations)}); add it to locations=")
    out = {}
    for loc in locations:
        if loc not in table:
            raise SignalError(f"unknown location {loc!r}; valid: {', '.join(table)} "
                              f"(or give its weightings in presets=)")
        out[loc] = table[loc]
    if not out:
        raise SignalError("no locations to evaluate")
    return out
