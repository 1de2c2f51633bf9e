"""Checking samples and turning time-stamped records into uniformly sampled ones.

The weightings are digital filters for one fixed rate, so every record must
be uniformly sampled.  :func:`regularize` is the gate for data with time
stamps (bags, CSV): it either passes a regular record through untouched,
resamples an irregular one with a warning note, or stops with a
:class:`SignalError` that names the problem.
"""
from __future__ import annotations

import math

import numpy as np

from crane_twin.errors import SignalError

#: Intervals within this fraction of the median interval count as regular [-].
JITTER_TOLERANCE = 0.01
#: An interval longer than this many median intervals is a gap [-].
GAP_FACTOR = 1.5
#: Gaps up to this long are bridged by interpolation (with a note) [s];
#: longer ones stop the evaluation, since a bridged gap is invented signal.
MAX_GAP_S = 0.05


def check_number(value, name: str, unit: str, *, minimum: float = 0.0,
                 allow_minimum: bool = False) -> float:
    """Return ``value`` as a finite float above ``minimum`` or raise naming it.

    Parameters
    ----------
    value : real number
    name : str
        The parameter's name, for the message.
    unit : str
        Its unit, for the message (e.g. ``"Hz"``, ``"s"``).
    minimum : float
        Lower bound, excluded unless ``allow_minimum``.
    """
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if isinstance(value, (bool, str, bytes, complex, np.complexfloating)):
        x = math.nan  # float(True) == 1.0 or float("10") would hide a mix-up of arguments
    ok = math.isfinite(x) and (x >= minimum if allow_minimum else x > minimum)
    if not ok:
        bound = f">= {minimum:g}" if allow_minimum else f"> {minimum:g}"
        raise SignalError(f"{name} must be a finite number {bound} {unit}, got {value!r}")
    return x


def _as_real_array(values, where: str) -> np.ndarray:
    """``values`` as float64, refusing text, objects and complex numbers by name."""
    a = np.asarray(values)
    # Casting complex to float drops the imaginary part with only a warning,
    # and text that happens to parse would pass: both are garbage here.
    if a.dtype.kind not in "biuf":
        raise SignalError(f"{where}: samples must be real numbers, got an array of dtype "
                          f"{a.dtype} (kind {a.dtype.kind!r}); convert them to float first")
    return a.astype(float, copy=False)


def check_samples(values, where: str = "samples", first_index: int = 0) -> np.ndarray:
    """Return ``values`` as a float64 (n, 3) array or raise naming the bad input.

    Parameters
    ----------
    values : array_like (n, 3)
        Accelerations [m/s²], columns x, y, z.
    where : str
        Name used in messages, e.g. the location.
    first_index : int
        Absolute index of the first row, for messages.
    """
    a = _as_real_array(values, where)
    if a.ndim != 2 or a.shape[1] != 3:
        raise SignalError(f"{where}: expected an (n, 3) array of x, y, z accelerations, "
                          f"got shape {a.shape}")
    if not np.isfinite(a).all():
        row, col = np.argwhere(~np.isfinite(a))[0]
        raise SignalError(f"{where}: non-finite sample {float(a[row, col])} at index "
                          f"{first_index + int(row)}, axis {'xyz'[col]}; remove or repair it "
                          f"(no value is computed on NaN or inf)")
    return np.ascontiguousarray(a)


def regularize(times_s, values, sample_rate_hz: float | None = None, *,
               max_gap_s: float = MAX_GAP_S, jitter_tolerance: float = JITTER_TOLERANCE):
    """Uniformly sampled values from time-stamped ones.

    Parameters
    ----------
    times_s : array_like (n,)
        Sample times [s]; must be finite and strictly increasing.
    values : array_like (n, k)
        Samples (e.g. accelerations [m/s²]); must be finite.
    sample_rate_hz : float, optional
        Target rate [Hz]; default the reciprocal of the median interval.
    max_gap_s : float
        Longest gap that is bridged [s]; a longer one raises.
    jitter_tolerance : float
        Largest relative deviation of an interval from 1/rate for the record
        to count as regular [-].

    Returns
    -------
    sample_rate_hz : float
    values : ndarray (m, k)
        On the grid t0 + i / rate, i = 0..m-1, t0 = times_s[0].  A regular
        record is returned as is (m = n).
    notes : list of str
        One line per handling applied (resampling, bridged gaps); empty for
        a clean record.

    Raises
    ------
    SignalError
        Fewer than 2 samples, non-finite times or values, times that do not
        strictly increase (the first offending index is named), a gap longer
        than ``max_gap_s``, or a target rate that does not fit the data.
    """
    t = _as_real_array(times_s, "time stamps")
    v = _as_real_array(values, "values")
    max_gap_s = check_number(max_gap_s, "max_gap_s", "s", allow_minimum=True)
    jitter_tolerance = check_number(jitter_tolerance, "jitter_tolerance", "(fraction of 1/rate)",
                                    allow_minimum=True)
    if v.ndim == 1:
        v = v[:, None]
    if t.ndim != 1 or v.shape[0] != t.shape[0]:
        raise SignalError(f"times ({t.shape}) and values ({v.shape}) must have one row per sample")
    if t.size < 2:
        raise SignalError(f"record too short: {t.size} sample(s); need at least 2 to find a rate")
    if not np.isfinite(t).all():
        raise SignalError(f"non-finite time stamp at index {int(np.argmax(~np.isfinite(t)))}")
    if not np.isfinite(v).all():
        row = int(np.argwhere(~np.isfinite(v))[0, 0])
        raise SignalError(f"non-finite sample at index {row} (t = {t[row]:.6f} s); "
                          f"remove or repair it (no value is computed on NaN or inf)")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0)) + 1
        kind = "repeated" if dt[i - 1] == 0 else "decreasing"
        raise SignalError(f"time stamps must strictly increase: {kind} stamp at index {i} "
                          f"(t[{i - 1}] = {t[i - 1]:.9f} s, t[{i}] = {t[i]:.9f} s)")
    median_dt = float(np.median(dt))
    fs = (check_number(sample_rate_hz, "sample rate", "Hz") if sample_rate_hz is not None
          else 1.0 / median_dt)
    if fs * median_dt < 1.0 - jitter_tolerance:
        raise SignalError(
            f"target rate {fs:g} Hz is below the record's own rate {1.0 / median_dt:g} Hz; "
            f"down-sampling needs an anti-alias filter first (e.g. scipy.signal.decimate)")
    step = 1.0 / fs
    notes: list[str] = []

    # A gap is measured against the record's own interval, not the target
    # step: up-sampling a 100 Hz record to 1 kHz bridges no gaps.
    gap_idx = np.flatnonzero(dt > GAP_FACTOR * median_dt)
    for i in gap_idx:
        length = dt[i] - median_dt
        if length > max_gap_s:
            raise SignalError(
                f"gap of {dt[i]:.4f} s between samples {i} and {i + 1} "
                f"(t = {t[i]:.4f} s) exceeds max_gap_s = {max_gap_s:g} s; split the record "
                f"there or raise max_gap_s to bridge it by interpolation")
    if gap_idx.size:
        shown = ", ".join(f"{t[i]:.4f} s (+{dt[i] - median_dt:.4f} s)" for i in gap_idx[:5])
        more = f" and {gap_idx.size - 5} more" if gap_idx.size > 5 else ""
        notes.append(f"warning: {gap_idx.size} gap(s) bridged by cubic-spline interpolation "
                     f"at {shown}{more}")

    regular = (np.max(np.abs(dt - step)) <= jitter_tolerance * step)
    if regular:
        return fs, (v[:, 0] if np.ndim(values) == 1 else v), notes

    own_hz = 1.0 / median_dt
    if fs * median_dt > 1.0 + jitter_tolerance:
        notes.append(f"warning: up-sampled (resampled) from the record's {own_hz:g} Hz to {fs:g} Hz by "
                     f"cubic-spline interpolation; it holds nothing above {own_hz / 2:g} Hz, "
                     f"so weighted values miss any vibration between that and 80 Hz")
    elif gap_idx.size == 0:
        jitter = float(np.max(np.abs(dt - step)) / step)
        notes.append(f"warning: irregular time stamps (largest interval deviation "
                     f"{jitter:.1%} of 1/{fs:g} Hz); resampled to {fs:g} Hz by cubic-spline "
                     f"interpolation")
    # scipy.interpolate costs ~0.5 s of a fresh process: imported only for a record that needs it.
    from scipy.interpolate import CubicSpline

    m = int(np.floor((t[-1] - t[0]) * fs + 1e-9)) + 1
    grid = t[0] + np.arange(m) * step
    # A cubic spline keeps the in-band amplitude far better than linear
    # interpolation, whose sinc^2 response is -5 % at 80 Hz for 1 kHz.
    # Relative times: epoch-sized stamps would cost the spline precision.
    out = CubicSpline(t - t[0], v, axis=0)(grid - t[0])
    return fs, (out[:, 0] if np.ndim(values) == 1 else out), notes
