"""Streaming anti-alias filtering and downsampling of 10 kHz step outputs.

A :class:`Decimator` low-passes each channel with a Chebyshev type II filter
(flat passband, 80 dB stopband from the output Nyquist frequency on, order 8,
designed by :func:`scipy.signal.cheby2` as second-order sections) and keeps
every ``factor``-th sample. Output sample k is the filtered signal at
integration step (k+1)*factor, i.e. at time (k+1)*factor*DT. The filter state
and the decimation phase are carried between calls, so the output does not
depend on how the input is split into blocks. The filter starts in steady
state at the first input sample, so a signal that starts constant (the
equilibrium start) has no start-up transient.

The designs (sections and the unit steady state) come from scipy.signal,
whose import costs about a second; they are kept in the per-user cache
(:mod:`crane_twin.model.diskcache`, keyed by the scipy version and the
design), so a process that finds them there does not import it.
"""
from __future__ import annotations

import functools

import numpy as np
from numba import njit

from crane_twin.model import diskcache

__all__ = ["Decimator", "antialias_sos"]

ORDER = 8
STOPBAND_DB = 80.0
_DESIGNS = {}  # factor -> (sos, zi) of this process


@functools.lru_cache(maxsize=1)
def _scipy_version():
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("scipy")
    except PackageNotFoundError:  # pragma: no cover - scipy is a dependency
        return "unknown"


def _design(factor: int):
    """(sos (sections, 6), zi (sections, 2)): the filter of :func:`antialias_sos` and its unit steady state."""
    if factor in _DESIGNS:
        return _DESIGNS[factor]
    key = diskcache.content_key("antialias", _scipy_version(), ORDER, STOPBAND_DB, int(factor))
    cached = diskcache.load(key)
    if cached is not None and cached.ndim == 2 and cached.shape[1] == 8:
        sos, zi = np.ascontiguousarray(cached[:, :6]), np.ascontiguousarray(cached[:, 6:])
    else:
        from scipy import signal

        sos = signal.cheby2(ORDER, STOPBAND_DB, 1.0 / factor, btype="low", output="sos")
        zi = signal.sosfilt_zi(sos)
        diskcache.store(key, np.concatenate([sos, zi], axis=1))
    _DESIGNS[factor] = (sos, zi)
    return sos, zi


def antialias_sos(factor: int):
    """Second-order sections of the anti-alias low-pass for a decimation ``factor``.

    The stopband (>= 80 dB attenuation) begins at the output Nyquist
    frequency, 0.5/factor of the input rate: a Chebyshev type II design of
    :func:`scipy.signal.cheby2` (from the cache when it holds it, bit for bit).
    """
    return _design(int(factor))[0].copy()


@njit(cache=True, error_model="numpy")
def _sos_decimate(sos, x, z0, z1, first, factor, out, cur):
    """Run samples through the cascaded sections and keep every ``factor``-th output.

    The arithmetic per channel is scipy's sosfilt (transposed direct form II,
    scipy/signal/_sosfilt.pyx) operation for operation, so the samples are
    bit-identical to it (test/test_decimation_kernel.py). Channels are the
    inner loop: they are independent, so the compiler runs several at once,
    and blocks come row-major from the simulator, so no transposed copies.

    Parameters
    ----------
    sos : (sections, 6)
        Second-order sections (b0, b1, b2, 1, a1, a2).
    x : (n, channels)
        Input samples.
    z0, z1 : (sections, channels)
        The two delay states of each section, updated in place.
    first, factor : int
        Keep the outputs of rows first, first + factor, ...
    out : (m, channels), any layout
        The kept outputs, m = number of such rows below n.
    cur : (channels,)
        Scratch.
    """
    n = x.shape[0]
    c = x.shape[1]
    k = 0
    for i in range(n):
        cur[:] = x[i]
        for s in range(sos.shape[0]):
            b0, b1, b2, a1, a2 = sos[s, 0], sos[s, 1], sos[s, 2], sos[s, 4], sos[s, 5]
            za = z0[s]
            zb = z1[s]
            for ch in range(c):
                xc = cur[ch]
                xn = b0 * xc + za[ch]
                za[ch] = b1 * xc - a1 * xn + zb[ch]
                zb[ch] = b2 * xc - a2 * xn
                cur[ch] = xn
        if i >= first and (i - first) % factor == 0:
            for ch in range(c):
                out[k, ch] = cur[ch]
            k += 1


class Decimator:
    """Anti-alias filter + downsample by ``factor`` for ``n_channels`` channels.

    Parameters
    ----------
    factor : int
        Decimation factor (>= 1); 1 passes samples through unfiltered.
    n_channels : int
        Number of channels (columns of each block).
    """

    def __init__(self, factor: int, n_channels: int):
        factor = int(factor)
        if factor < 1:
            raise ValueError(f"decimation factor must be >= 1, got {factor}")
        self.factor = factor
        self.n_channels = int(n_channels)
        self._sos, self._zi_unit = _design(factor) if factor > 1 else (None, None)
        self._z0 = self._z1 = None  # the sections' delay states, (sections, n_channels) each
        self._cur = np.empty(self.n_channels)
        self._phase = 0  # samples consumed since the last output sample

    def process(self, block):
        """Filter a block of samples (n, n_channels) and return the decimated samples (m, n_channels)."""
        x = np.asarray(block, dtype=float).reshape(-1, self.n_channels)
        if self._sos is None:
            return x.copy()
        n = x.shape[0]
        if n == 0:
            return np.empty((0, self.n_channels))
        if self._z0 is None:
            # steady state at the first sample: zi0 (sections, 2) scaled per channel
            zi0 = self._zi_unit
            self._z0 = zi0[:, 0][:, None] * x[0][None, :]
            self._z1 = zi0[:, 1][:, None] * x[0][None, :]
        # Output at integration steps that are multiples of factor: input row i is step (consumed + i + 1).
        first = self.factor - 1 - self._phase
        m = (n - 1 - first) // self.factor + 1 if first < n else 0
        # Column-major, as sosfilt's output along axis 0 was: concatenations of
        # blocks stay column-major, so reductions over them (simulate's summary
        # RMS) add in the same order as before, to the last bit.
        out = np.empty((self.n_channels, m)).T
        _sos_decimate(self._sos, np.ascontiguousarray(x), self._z0, self._z1, first, self.factor, out, self._cur)
        self._phase = (self._phase + n) % self.factor
        return out

    __call__ = process
