"""Second-order-section filtering of weighted channels, without importing scipy.signal.

Importing scipy.signal costs ~1.0 s of a fresh process (``python -X
importtime``, this 2-core AMD host): more than the rest of a whole
``crane-twin simulate`` start-up, and as much CPU again in the comfort node.
The twin's own comfort path (simulate's report.json, the comfort node,
``crane-twin analyze`` of our bags) therefore filters here:

- :func:`sosfilt` runs the sections through the compiled core's SOS kernel
  (:func:`crane_twin.kernels.sos_decimate` keeping every sample), which is
  scipy's ``sosfilt`` operation for operation (transposed direct form II), so
  the samples equal scipy's (test/test_comfort_filters.py, and bit for bit
  for the decimators in test/test_decimation_kernel.py);
- :func:`first_order_section` writes a first-order recursion
  ``y[k] = b0 x[k] + p y[k-1]`` (lfilter's ``[b0], [1, -p]``) as one section,
  so the exponential running RMS runs through the same kernel.

The steady start state (``scipy.signal.sosfilt_zi``) is not recomputed
here: scipy's numbers ship with each design (:mod:`.weighting`). A closed
form of its 2 x 2 system per section, tried, differed from scipy's LU solve
by 1.8e-11 (Wk) to 2.9e-10 (Wf) of its size at 1 kHz (the sums cancel:
``1 + a1 + a2`` ~ 6e-6 for the 0.4 Hz high pass), which moved the first
weighted samples by up to 1.7e-7 relative, beyond the tests' 1e-12
agreement with scipy; with scipy's numbers our reports stay bit for bit.
scipy stays what designs the filters (rates the package does not ship)
and what the tests compare with.
"""
from __future__ import annotations

import numpy as np

from crane_twin import kernels

__all__ = ["first_order_section", "sosfilt"]


def sosfilt(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Filter channel-major samples through second-order sections.

    Parameters
    ----------
    sos : ndarray (n_sections, 6)
        Normalised sections (``a0 = 1``).
    x : ndarray (channels, n)
        Samples, each row one channel.
    zi : ndarray (channels, n_sections, 2)
        Delay states at the start (scipy's ``sosfilt(..., axis=-1)`` layout
        with the channels first).

    Returns
    -------
    y : ndarray (channels, n)
    zf : ndarray (channels, n_sections, 2)
        The states after the last sample, to continue with the next block
        (a transposed view of a fresh array; ``zi`` is not changed).
    """
    s = np.ascontiguousarray(sos, dtype=float)
    x = np.asarray(x, dtype=float)
    c = x.shape[0]
    # The core's layout: samples row-major (n, channels), each delay state (sections, channels);
    # one transposed copy (2, sections, channels) holds both, updated in place by the kernel.
    z = np.ascontiguousarray(np.transpose(zi, (2, 1, 0)), dtype=float)
    y = np.empty((c, x.shape[1]))
    kernels.sos_decimate(s, np.ascontiguousarray(x.T), z[0], z[1], 0, 1, y.T, np.empty(c))
    return y, np.transpose(z, (2, 1, 0))


def first_order_section(b0: float, pole: float) -> np.ndarray:
    """The section (1, 6) of ``y[k] = b0 x[k] + pole y[k-1]`` (lfilter's ``b = [b0], a = [1, -pole]``).

    Its second delay state stays 0; the first is lfilter's single state.
    """
    return np.array([[float(b0), 0.0, 0.0, 1.0, -float(pole), 0.0]])
