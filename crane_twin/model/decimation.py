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
whose import costs about a second of a fresh process. Those of the factors
a run uses (10, 100 and the loads stream's 50, and 20 and 200 at half the
step, the convergence check's) ship with the package (``antialias_designs.json``, written by
:func:`write_shipped_designs`; a test checks that they are scipy's, bit for
bit); others are kept in the per-user cache (:mod:`crane_twin.model.diskcache`,
keyed by the scipy version and the design).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from crane_twin import kernels
from crane_twin.model import diskcache

__all__ = ["Decimator", "antialias_design", "antialias_sos"]

ORDER = 8
STOPBAND_DB = 80.0
_DESIGNS = {}  # factor -> (sos, zi) of this process
#: The designs shipped with the package, and the factors they are for.
SHIPPED = Path(__file__).with_name("antialias_designs.json")
SHIPPED_FACTORS = (10, 100, 50, 20, 200)


def _design_key(factor: int) -> str:
    """The cache key of a design: scipy's version (its version file, read without importing scipy) and the design."""
    return diskcache.content_key("antialias", diskcache.version_stamp("scipy"), ORDER, STOPBAND_DB, int(factor))


def _shipped(factor: int):
    """(sos, zi) of ``factor`` from :data:`SHIPPED`, or None (another factor or design, or no file)."""
    try:
        data = json.loads(SHIPPED.read_text())
        entry = data["designs"][str(factor)]
        if (data["order"], data["stopband_db"]) != (ORDER, STOPBAND_DB):
            return None
        return np.array(entry["sos"], dtype=float), np.array(entry["zi"], dtype=float)
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _scipy_design(factor: int):
    """(sos, zi) designed by scipy.signal now."""
    from scipy import signal  # ~1 s: only for a factor the package does not ship

    sos = signal.cheby2(ORDER, STOPBAND_DB, 1.0 / factor, btype="low", output="sos")
    return sos, signal.sosfilt_zi(sos)


def _design(factor: int):
    """(sos (sections, 6), zi (sections, 2)): the filter of :func:`antialias_sos` and its unit steady state."""
    if factor in _DESIGNS:
        return _DESIGNS[factor]
    design = _shipped(factor)
    if design is None:
        key = _design_key(factor)
        cached = diskcache.load(key)
        if cached is not None and cached.ndim == 2 and cached.shape[1] == 8:
            design = np.ascontiguousarray(cached[:, :6]), np.ascontiguousarray(cached[:, 6:])
        else:
            design = _scipy_design(factor)
            diskcache.store(key, np.concatenate(design, axis=1))
    _DESIGNS[factor] = design
    return design


def write_shipped_designs(path=SHIPPED, factors=SHIPPED_FACTORS):
    """Write scipy's designs of ``factors`` as :data:`SHIPPED` reads them (floats as their exact repr)."""
    designs = {str(f): {"sos": sos.tolist(), "zi": zi.tolist()} for f in factors for sos, zi in [_scipy_design(f)]}
    text = json.dumps({"order": ORDER, "stopband_db": STOPBAND_DB, "designs": designs}, indent=1)
    Path(path).write_text(text + "\n")  # a developer's step on a file git keeps: no staging needed


def antialias_sos(factor: int):
    """Second-order sections of the anti-alias low-pass for a decimation ``factor``.

    The stopband (>= 80 dB attenuation) begins at the output Nyquist
    frequency, 0.5/factor of the input rate: a Chebyshev type II design of
    :func:`scipy.signal.cheby2` (from the cache when it holds it, bit for bit).
    """
    return _design(int(factor))[0].copy()


def antialias_design(factor: int):
    """The filter of a :class:`Decimator` by ``factor``: sections (s, 6) and their unit steady state (s, 2).

    Copies; factor 1 (samples pass unfiltered) has no sections, (0, 6) and (0, 2).
    """
    factor = int(factor)
    if factor < 1:
        raise ValueError(f"decimation factor must be >= 1, got {factor}")
    if factor == 1:
        return np.empty((0, 6)), np.empty((0, 2))
    sos, zi = _design(factor)
    return sos.copy(), zi.copy()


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
        kernels.sos_decimate(self._sos, np.ascontiguousarray(x), self._z0, self._z1, first, self.factor, out, self._cur)
        self._phase = (self._phase + n) % self.factor
        return out

    __call__ = process
