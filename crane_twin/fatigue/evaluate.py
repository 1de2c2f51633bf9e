"""The fatigue figures of a set of load signals: ``fatigue.json``'s content.

Schema ``crane_twin.fatigue/1`` (docs/analysis.md "Fatigue"): top-level
``schema``, ``source``, ``counting`` (method, library, residual rule),
``slopes``, ``n_ref``, ``notes`` and ``signals``, keyed ``<topic>/<field>``,
each ``{"unit", "cycles", "range_max", "del": {"3": .., "5": ..}, "spectrum":
{"range_edges", "cycles"}, "stress_history" (with a reference range, else
null), "samples", "duration_s", "mean", "min", "max", ...}``, every figure in
the signal's SI unit.
"""
from __future__ import annotations

import fnmatch
import math
from importlib import metadata

import numpy as np

from crane_twin.errors import ConfigError
from crane_twin.fatigue.rainflow import (
    N_REF,
    RESIDUAL_RULE,
    SLOPES,
    count_cycles,
    damage_equivalent_range,
    load_spectrum,
    stress_history_parameter,
)

__all__ = ["SCHEMA", "slope_key", "check_slopes", "check_n_ref", "parse_reference_ranges", "evaluate_signals",
           "signal_figures"]

SCHEMA = "crane_twin.fatigue/1"
SPECTRUM_BINS = 20


def slope_key(m: float) -> str:
    """The key of slope ``m`` in ``del`` / ``stress_history``: ``"3"``, ``"5"``, ``"3.5"``."""
    return f"{float(m):g}"


def check_slopes(slopes):
    """The S-N slopes as floats; ConfigError for an empty list or a slope that is not a finite number > 0."""
    out = []
    for m in slopes:
        try:
            value = float(m)
        except (TypeError, ValueError):
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(f"--slopes: {m!r} is not allowed; S-N slopes are finite numbers > 0 "
                              f"(EN 13001-3-1: 3 welded details, 5 base material)")
        if value not in out:
            out.append(value)
    if not out:
        raise ConfigError("--slopes: give at least one S-N slope > 0, e.g. 3,5")
    return tuple(out)


def check_n_ref(n_ref):
    """The reference cycle number as a float; ConfigError unless finite and > 0."""
    value = float(n_ref)
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(f"--n-ref: {n_ref!r} is not allowed; the reference number of cycles is a finite "
                          f"number > 0 (EN 13001-3-1: 2e6)")
    return value


def parse_reference_ranges(items):
    """``[(pattern, S_ref)]`` of ``--reference-range [PATTERN=]VALUE`` options (PATTERN default ``*``).

    Raises
    ------
    ConfigError
        A value that is not a finite number > 0.
    """
    out = []
    for item in items or ():
        pattern, sep, value = str(item).rpartition("=")
        pattern = pattern.strip() if sep else "*"
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not (math.isfinite(number) and number > 0) or not pattern:
            raise ConfigError(f"--reference-range {item!r}: expected [SIGNAL=]VALUE with VALUE a finite range > 0 "
                              f"in the signal's unit (SIGNAL a key or a pattern such as '*/wrench.force.norm')")
        out.append((pattern, number))
    return out


def _reference_for(key, references):
    chosen = None
    for pattern, value in references:  # the last matching option wins, as on a command line
        if fnmatch.fnmatchcase(key, pattern):
            chosen = value
    return chosen


def signal_figures(values, slopes=SLOPES, n_ref=N_REF, reference_range=None, what="signal", bins=SPECTRUM_BINS):
    """Fatigue figures of one history: cycles, range_max, del, spectrum, stress_history.

    Raises
    ------
    CycleError
        Non-finite samples or no cycle in the history.
    """
    count = count_cycles(values, what)
    edges, cycles = load_spectrum(count, bins)
    out = {
        "cycles": count.cycles,
        "range_max": count.range_max,
        "del": {slope_key(m): damage_equivalent_range(count, m, n_ref) for m in slopes},
        "spectrum": {"range_edges": edges.tolist(), "cycles": cycles.tolist()},
        "stress_history": None,
    }
    if reference_range is not None:
        out["stress_history"] = {
            "reference_range": float(reference_range),
            "s": {slope_key(m): stress_history_parameter(count, m, reference_range, n_ref) for m in slopes},
            "definition": "EN 13001-3-1: s_m = k_m nu = sum n_i (S_i / S_ref)^m / N_ref",
        }
    return out


def evaluate_signals(signals, slopes=SLOPES, n_ref=N_REF, reference_ranges=(), source=None, notes=()):
    """``fatigue.json``'s dict for :class:`crane_twin.fatigue.sources.LoadSignal` s.

    Parameters
    ----------
    signals : sequence of LoadSignal
    slopes : sequence of float
        S-N slopes m (> 0).
    n_ref : float
        Reference number of cycles N_ref.
    reference_ranges : [(pattern, S_ref)]
        From :func:`parse_reference_ranges`.
    source : dict, optional
        What was read (path, kind, ...).
    notes : sequence of str

    Raises
    ------
    ConfigError
        Bad slopes or N_ref.
    CycleError
        A signal with non-finite samples or no cycle (named in the message).
    """
    slopes = check_slopes(slopes)
    n_ref = check_n_ref(n_ref)
    out = {
        "schema": SCHEMA,
        "source": dict(source or {}),
        "counting": {"method": "rainflow, ASTM E1049-85 sec. 5.4.4", "residual": RESIDUAL_RULE,
                     "library": f"fatpack {metadata.version('fatpack')}",
                     "turning_points": "every local extreme of the samples, no hysteresis filter"},
        "slopes": list(slopes),
        "n_ref": n_ref,
        "del_definition": "DEL_m = (sum n_i S_i^m / N_ref)^(1/m), S_i the counted ranges, n_i 1 or 1/2",
        "notes": list(notes),
        "signals": {},
    }
    for signal in signals:
        values = np.asarray(signal.values, float)
        figures = signal_figures(values, slopes, n_ref, _reference_for(signal.key, reference_ranges), signal.key)
        t = np.asarray(signal.time_s, float)
        out["signals"][signal.key] = {
            "unit": signal.unit, **figures, "name": signal.name, "topic": signal.topic, "field": signal.field,
            "frame": signal.frame, "samples": int(values.size),
            "duration_s": float(t[-1] - t[0]) if t.size else 0.0, "time_base": signal.time_base,
            "mean": float(values.mean()), "min": float(values.min()), "max": float(values.max()),
        }
    return out
