"""Rainflow counting (ASTM E1049-85 sec. 5.4.4) and the figures of a load spectrum.

The turning points are found here (exactly, in numpy: no hysteresis bins),
the cycles closed by :func:`fatpack.find_rainflow_cycles`, the maintained
implementation of the standard's three-point stack rule. What the stack
leaves, the residue, is counted as the standard counts it: each range
between two consecutive residual turning points is one half cycle (E1049-85
5.4.4 step 6, "count each range that has not been previously counted as one
half cycle"). A record therefore counts (R - 1) / 2 cycles for R turning
points, and a cosine of N whole periods counts N cycles of range 2A.

From the counted cycles (ranges S_i, counts n_i of 1 or 1/2):

- ``DEL_m = (sum n_i S_i^m / N_ref)^(1/m)``: the constant range that does the
  damage of the record in N_ref cycles on a one-slope S-N curve of slope m
  (EN 13001-3-1: m = 3 for welded details, 5 for base material, N_ref = 2e6);
- EN 13001-3-1's stress-history parameter of the record against a reference
  range S_ref (the detail's Δσ̂): ``s_m = k_m ν = sum n_i (S_i / S_ref)^m / N_ref``
  (k_m the spectrum factor, ν = N_t / N_ref), which is ``(DEL_m / S_ref)^m``;
  it grows linearly with the number of times the record is repeated.
"""
from __future__ import annotations

from dataclasses import dataclass

import fatpack
import numpy as np

from crane_twin.errors import SignalError

__all__ = ["CycleCount", "CycleError", "turning_points", "count_cycles", "damage_equivalent_range",
           "load_spectrum", "stress_history_parameter", "N_REF", "SLOPES", "RESIDUAL_RULE"]

#: EN 13001-3-1's reference number of cycles and its two S-N slopes.
N_REF = 2.0e6
SLOPES = (3.0, 5.0)
RESIDUAL_RULE = ("ASTM E1049-85 5.4.4: cycles closed by the three-point rule count 1; every range of the "
                 "residue left at the end counts as one half cycle")


class CycleError(SignalError):
    """A signal that cannot be counted: non-finite samples, or too short to hold a cycle."""


@dataclass(frozen=True)
class CycleCount:
    """Counted cycles of one signal.

    Attributes
    ----------
    ranges : (k,)
        Range S_i of each counted cycle or half cycle [signal unit], >= 0.
    counts : (k,)
        1.0 for a full cycle, 0.5 for a half cycle.
    means : (k,)
        Mean of each cycle [signal unit].
    """

    ranges: np.ndarray
    counts: np.ndarray
    means: np.ndarray

    @property
    def cycles(self) -> float:
        """Total counted cycles (half cycles as 1/2)."""
        return float(self.counts.sum())

    @property
    def range_max(self) -> float:
        return float(self.ranges.max()) if self.ranges.size else 0.0


def turning_points(y) -> np.ndarray:
    """The signal's turning points in order: first sample, every local extreme, last sample.

    Runs of equal samples count once; a point where the slope changes sign is
    an extreme. No hysteresis: every reversal, however small, is kept.
    """
    y = np.asarray(y, float).ravel()
    if y.size == 0:
        return y
    keep = np.concatenate([[True], np.diff(y) != 0])
    y = y[keep]  # plateaus collapsed
    if y.size < 3:
        return y
    d = np.diff(y)
    extreme = np.sign(d[1:]) != np.sign(d[:-1])
    return np.concatenate([y[:1], y[1:-1][extreme], y[-1:]])


def count_cycles(y, what: str = "signal") -> CycleCount:
    """Rainflow-count a load history (module docstring).

    Parameters
    ----------
    y : (n,)
        Samples in time order [any unit].
    what : str
        The signal's name, for messages.

    Raises
    ------
    CycleError
        Non-finite samples, or fewer than three turning points (less than one cycle).
    """
    y = np.asarray(y, float).ravel()
    bad = ~np.isfinite(y)
    if bad.any():
        raise CycleError(f"{what}: {int(bad.sum())} of {y.size} samples are not finite (first at sample "
                         f"{int(np.flatnonzero(bad)[0])}); a load history must be finite to be counted")
    points = turning_points(y)
    if points.size < 3:
        raise CycleError(f"{what}: {y.size} samples with {points.size} turning point(s) hold no load cycle "
                         f"(at least 3 turning points are needed, i.e. one rise and one fall)")
    cycles, residue = fatpack.find_rainflow_cycles(points)
    cycles = np.asarray(cycles, float).reshape(-1, 2)
    residue = np.asarray(residue, float).ravel()
    halves = np.stack([residue[:-1], residue[1:]], axis=1)
    pairs = np.concatenate([cycles, halves])
    counts = np.concatenate([np.ones(cycles.shape[0]), np.full(halves.shape[0], 0.5)])
    return CycleCount(ranges=np.abs(pairs[:, 1] - pairs[:, 0]), counts=counts, means=pairs.mean(axis=1))


def damage_equivalent_range(count: CycleCount, m: float, n_ref: float = N_REF) -> float:
    """``DEL_m = (sum n_i S_i^m / N_ref)^(1/m)`` [signal unit].

    Parameters
    ----------
    count : CycleCount
    m : float
        S-N slope, > 0.
    n_ref : float
        Reference number of cycles, > 0.
    """
    if not m > 0 or not n_ref > 0:
        raise ValueError(f"slope m and n_ref must be > 0, got m = {m!r}, n_ref = {n_ref!r}")
    scale = count.range_max
    if scale == 0.0:
        return 0.0
    # scaled by the largest range so that S^m cannot overflow for m up to a few hundred
    return scale * float(np.sum(count.counts * (count.ranges / scale) ** m) / n_ref) ** (1.0 / m)


def stress_history_parameter(count: CycleCount, m: float, reference_range: float, n_ref: float = N_REF) -> float:
    """EN 13001-3-1's ``s_m = sum n_i (S_i / S_ref)^m / N_ref`` [-] (module docstring).

    Parameters
    ----------
    reference_range : float
        S_ref, the detail's reference range [signal unit], > 0.
    """
    if not reference_range > 0:
        raise ValueError(f"reference range must be > 0, got {reference_range!r}")
    return (damage_equivalent_range(count, m, n_ref) / reference_range) ** m


def load_spectrum(count: CycleCount, bins: int = 20):
    """Cycles per range bin: ``bins`` equal bins from 0 to the largest range.

    Returns
    -------
    edges : (bins + 1,)
        Bin edges [signal unit]; the last bin includes its upper edge.
    cycles : (bins,)
        Counted cycles (half cycles as 1/2) whose range falls in each bin.
    """
    top = count.range_max if count.range_max > 0 else 1.0
    edges = np.linspace(0.0, top, int(bins) + 1)
    cycles, _ = np.histogram(count.ranges, bins=edges, weights=count.counts)
    return edges, cycles
