"""Weighting-filter start states for records that begin in the middle of a vibration.

A filter started from rest (or from the steady state of the first sample)
on a record that was already vibrating adds its own start-up transient: on
a steady 8 Hz, 0.3 m/s² lateral sine (Wd) the weighted peak in the first
0.06 s made the crest factor 2.00 where the signal's is 1.41 (issue 11),
and MTVV and VDV grow with it. Our own runs start at rest and keep the
first-sample start (bit for bit); a foreign record (a measured seat, a
bag without our crane_twin metadata naming a case) or a window cut from
the middle of a record starts here instead in the state that a signal running before it
would have left.

Method ("warm the filters up on the record's own start"): the record's
first seconds are modelled as an autoregressive process (Burg's method,
order 32; exact for up to 16 sinusoids, a smooth spectrum for random
vibration) and predicted backwards in time, a virtual past as long as the
slowest filter mode needs to decay by e^-10 (5.6 s for Wd, Wk, Wc at any
rate: their 0.4 Hz high pass; 28 s for Wf); the far half of it fades in
from zero. The filters run through that past and start the record in the
state it leaves. The past continues the record smoothly (value, slope,
spectrum), so no start-up transient remains: an 8 Hz sine starting at any
phase gives crest factor 1.414 and MTVV = RMS (test/test_comfort_warmstart.py).
An unpredictable (random) past is replaced by its prediction, which fades
towards the mean; the filters then start like a signal fading in, which
raises no peak: six seeded 60 s stretches of 1-20 Hz random vibration cut
from 160 s records match the whole records' figures within 0.66 % (crest
factor), 0.45 % (MTVV), 0.07 % (VDV); the first-sample start missed by up
to 1.9 %, 8.2 % and 2.7 %. (A least-squares fit of the start state to the first
seconds, tried first, left 0.05 m/s² errors in the first 0.1 s of that sine:
the fast modes' free responses are too short to be told from the signal.)
"""
from __future__ import annotations

import math

import numpy as np
from scipy import signal  # ~1 s of a fresh process: only records that begin mid-vibration come here

from crane_twin.comfort import filters

__all__ = ["AR_ORDER", "SETTLE_DECAYS", "burg", "fit_length", "past_of", "running_states"]

#: Past extension in time constants of the slowest filter mode [-] (e^-10 = 4.5e-5).
SETTLE_DECAYS = 10.0
#: Order of the autoregressive model of a record's start [-]: 16 sinusoids
#: or a smooth broadband spectrum.
AR_ORDER = 32


def fit_length(sos: np.ndarray) -> int:
    """Samples over which the slowest mode of ``sos`` decays by e^-:data:`SETTLE_DECAYS`."""
    radius = max(float(np.max(np.abs(np.roots(row[3:])))) for row in sos)
    return int(math.ceil(SETTLE_DECAYS / -math.log(min(radius, 1.0 - 1e-12))))


def burg(x: np.ndarray, order: int) -> np.ndarray:
    """Autoregressive coefficients ``a`` (``a[0] = 1``) of ``x`` by Burg's method.

    Burg's reflection coefficients never exceed 1 in magnitude, so the model
    is stable (a pure sinusoid: poles on the unit circle) and its
    extrapolation does not grow.
    """
    x = np.asarray(x, dtype=float)
    a = np.array([1.0])
    f, b = x[1:].copy(), x[:-1].copy()
    for _ in range(min(order, x.size - 1)):
        den = float(np.dot(f, f) + np.dot(b, b))
        if den <= 0.0:
            break
        k = -2.0 * float(np.dot(f, b)) / den
        a = np.concatenate([a, [0.0]])
        a = a + k * a[::-1]
        f, b = (f + k * b)[1:], (b + k * f)[:-1]
        if f.size == 0:
            break
    return a


def past_of(x: np.ndarray, length: int, order: int = AR_ORDER) -> np.ndarray:
    """``length`` samples that plausibly preceded the record ``x`` (oldest first).

    The record's start, time-reversed and less its mean, is modelled as
    autoregressive (:func:`burg`) and predicted backwards; the far half of
    the extension fades in from zero (so the virtual past starts at rest).
    """
    x = np.asarray(x, dtype=float)
    mean = float(np.mean(x))
    r = x[::-1] - mean                                       # reversed: predicting forward = backward in time
    a = burg(r, order)
    p = a.size - 1
    if p == 0 or not np.all(np.isfinite(a)):
        ext = np.zeros(length)
    else:
        zi = signal.lfiltic([1.0], a, y=r[-1:-p - 1:-1])     # the p most recent outputs, newest first
        ext, _ = signal.lfilter([1.0], a, np.zeros(length), zi=zi)
        bound = 4.0 * float(np.max(np.abs(r))) if r.size else 0.0
        if not np.all(np.isfinite(ext)) or np.max(np.abs(ext), initial=0.0) > bound:
            ext = np.zeros(length)                           # not a usable model: the past at rest
    fade = np.ones(length)
    half = length // 2
    fade[length - half:] = np.sin(0.5 * np.pi * np.arange(half, 0, -1) / (half + 1)) ** 2
    return (ext * fade)[::-1] + mean


def running_states(sos: np.ndarray, head: np.ndarray) -> tuple[np.ndarray, int]:
    """Start states of ``sos`` for channels whose records begin mid-vibration.

    Parameters
    ----------
    sos : ndarray (n_sections, 6)
        The weighting's second-order sections.
    head : ndarray (n, channels)
        The first samples of each channel [m/s²]; at most :func:`fit_length`
        of them are used.

    Returns
    -------
    zi : ndarray (channels, n_sections, 2)
        States to start :func:`crane_twin.comfort.filters.sosfilt` from.
    n_fit : int
        Samples of the record the model of its past used.
    """
    head = np.asarray(head, dtype=float)
    length = fit_length(sos)
    n = min(head.shape[0], length)
    unit = signal.sosfilt_zi(sos)                                    # (n_sections, 2)
    pasts = np.array([past_of(head[:n, c], length) for c in range(head.shape[1])])  # (channels, length)
    _, zi = filters.sosfilt(sos, pasts, pasts[:, 0, None, None] * unit[None])
    return zi, n
