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
"""
from __future__ import annotations

import numpy as np
from scipy import signal

try:
    # scipy's own compiled SOS kernel, as sosfilt calls it after its argument
    # handling: in place on channel-major C-ordered x (channels, n) and zi
    # (channels, sections, 2). sosfilt's wrapper (axis moves, copies, checks)
    # costs more than the filtering of a 40-step block; calling the kernel on
    # the same layout gives the same numbers. Private API (as in
    # crane_twin.comfort.evaluator): if it moves, the public sosfilt is used.
    from scipy.signal._sosfilt import _sosfilt as _sos_kernel
except ImportError:  # pragma: no cover - depends on the scipy version
    _sos_kernel = None

__all__ = ["Decimator", "antialias_sos"]

ORDER = 8
STOPBAND_DB = 80.0


def antialias_sos(factor: int):
    """Second-order sections of the anti-alias low-pass for a decimation ``factor``.

    The stopband (>= 80 dB attenuation) begins at the output Nyquist
    frequency, 0.5/factor of the input rate.
    """
    return signal.cheby2(ORDER, STOPBAND_DB, 1.0 / factor, btype="low", output="sos")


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
        self._sos = antialias_sos(factor) if factor > 1 else None
        self._zi = None  # filter state, channel-major (n_channels, sections, 2)
        self._phase = 0  # samples consumed since the last output sample

    def process(self, block):
        """Filter a block of samples (n, n_channels) and return the decimated samples (m, n_channels)."""
        x = np.asarray(block, dtype=float).reshape(-1, self.n_channels)
        if self._sos is None:
            return x.copy()
        # The kernel filters channel-major rows in place: a transposed copy.
        return self.process_channels(np.array(x.T, order="C"))

    def process_channels(self, xt):
        """:meth:`process` for channel-major samples, filtered in place.

        Saves the transposed copy when the caller can assemble the block
        channel-major itself (the simulator node's pipeline does).

        Parameters
        ----------
        xt : float64 C-ordered array (n_channels, n)
            Samples, one row per channel; overwritten by the filtered samples
            (with factor 1 left as it is).

        Returns
        -------
        (m, n_channels)
            The decimated samples, a view of ``xt``.
        """
        if xt.dtype != np.float64 or not xt.flags.c_contiguous or xt.ndim != 2 or xt.shape[0] != self.n_channels:
            raise ValueError(f"expected a C-ordered float64 array ({self.n_channels}, n), got {xt.dtype} {xt.shape}")
        n = xt.shape[1]
        if self._sos is None:
            return xt.T
        if n == 0:
            return np.empty((0, self.n_channels))
        if self._zi is None:
            # steady state at the first sample: zi0 (sections, 2) scaled per channel
            zi0 = signal.sosfilt_zi(self._sos)
            self._zi = xt[:, 0][:, None, None] * zi0[None, :, :]
        if _sos_kernel is not None:
            _sos_kernel(self._sos, xt, self._zi)
        else:
            y, zf = signal.sosfilt(self._sos, xt, axis=-1, zi=np.moveaxis(self._zi, 0, 1))
            xt[...] = y
            self._zi = np.ascontiguousarray(np.moveaxis(zf, 1, 0))
        # Output at integration steps that are multiples of factor: input sample i is step (consumed + i + 1).
        first = self.factor - 1 - self._phase
        out = xt[:, first :: self.factor].T if first < n else np.empty((0, self.n_channels))
        self._phase = (self._phase + n) % self.factor
        return out

    __call__ = process
