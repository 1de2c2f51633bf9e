"""Per-channel vibration indices of a weighted signal, accumulated block by block.

One state object serves batch and streaming: a batch evaluation is the same
updates on larger blocks.  Every quantity is either an exact recurrence
(filter states, running sums over fixed absolute windows) or a sum merged
with numerically stable formulas, so that the figures do not depend on how
the samples were split into blocks (to round-off).

Definitions (paper nomenclature; ISO 2631-1:1997 clause 6), for a weighted
signal y_k sampled at fs over n samples, T = n / fs:

- RMS = sqrt(sum y^2 / n), RMQ = (sum y^4 / n)^(1/4)
- crest factor C_f = max|y| / RMS
- kurtosis K = sum (y - mean)^4 / (n sigma^4), sigma the population standard deviation
- VDV = (sum y^4 / fs)^(1/4) (rectangle rule for the integral over T)
- T15 = (15 / VDV)^4 T
- running RMS (ISO 2631-1 6.3.1, eq. 2), linear integration over the last
  tau: a(t0) = sqrt(1/tau sum_{t0 - tau < t_k <= t0} y_k^2 / fs), with the
  window holding round(tau fs) samples; before one tau has elapsed the
  missing part counts as zero (the signal starts from rest);
- exponential running RMS, a(t0)^2 = beta a(t0 - 1/fs)^2 + (1 - beta) y^2,
  beta = exp(-1 / (tau fs)): the discrete form of
  1/tau int y^2 exp((t - t0)/tau) dt that gives exactly y^2 for a constant
  y^2;
- MTVV = the largest running RMS so far (each integration method).
"""
from __future__ import annotations

import math

import numpy as np

from crane_twin.comfort import filters


class MetricState:
    """Running sums and running-RMS state for ``n_channels`` weighted signals.

    Parameters
    ----------
    n_channels : int
    sample_rate_hz : float
        [Hz]
    tau_s : float
        Running-RMS integration time [s] (ISO 2631-1: 1 s).

    Notes
    -----
    The linear running RMS splits time into fixed windows of N = round(tau
    fs) samples counted from the first sample.  The window ending at sample
    k is the prefix of k's fixed window plus the suffix of the previous one
    (van Herk / Gil-Werman).  Each is a sequential cumulative sum of
    non-negative terms in a fixed order, so it has no cancellation, does not
    drift over long records, and is bit-identical for any block split.
    """

    def __init__(self, n_channels: int, sample_rate_hz: float, tau_s: float = 1.0):
        c = int(n_channels)
        self.fs = float(sample_rate_hz)
        self.tau_s = float(tau_s)
        self.window = max(1, int(round(self.tau_s * self.fs)))
        self.n = np.zeros(c, dtype=np.int64)
        self.s2 = np.zeros(c)
        self.s4 = np.zeros(c)
        self.peak = np.zeros(c)
        self.mean = np.zeros(c)
        self.m2 = np.zeros(c)
        self.m3 = np.zeros(c)
        self.m4 = np.zeros(c)
        # Linear running RMS: current fixed window's squares, its prefix sum,
        # and the previous window's suffix sums (row N is 0).
        self._cur = np.zeros((c, self.window))
        self._pre = np.zeros(c)
        self._prev_suf = np.zeros((c, self.window + 1))
        self.run_lin = np.zeros(c)
        self.mtvv_lin = np.zeros(c)
        # Exponential running RMS (first-order filter on y^2, lfilter's [1 - beta], [1, -beta]),
        # run as one second-order section by the weighting filters' kernel.
        beta = math.exp(-1.0 / (self.tau_s * self.fs))
        self._exp_sos = filters.first_order_section(1.0 - beta, beta)
        self._exp_z = np.zeros((c, 1, 2))
        self.run_exp = np.zeros(c)
        self.mtvv_exp = np.zeros(c)

    # ------------------------------------------------------------------ update
    def update(self, y: np.ndarray, idx=slice(None), want_series: bool = False):
        """Fold a block of weighted samples into the state.

        Parameters
        ----------
        y : ndarray (c, n)
            Weighted acceleration [m/s²] of the channels ``idx``, channel
            major (each row one channel's samples).  All channels in ``idx``
            must have seen the same number of samples so far.
        idx : slice or int array
            Which channels ``y`` holds.
        want_series : bool
            Also return the running RMS of every sample.

        Returns
        -------
        None or (linear, exponential) ndarrays (c, n) of running RMS [m/s²].
        """
        n = y.shape[1]
        if n == 0:
            return (np.zeros_like(y), np.zeros_like(y)) if want_series else None
        counts = self.n[idx]
        n0 = int(counts.flat[0])
        if np.any(counts != n0):
            raise ValueError("channels updated together must have equal sample counts")
        y2 = y * y
        self._moments(y, y2, idx, n0)
        win = self._linear_windows(y2, idx, n0)
        e, self._exp_z[idx] = filters.sosfilt(self._exp_sos, y2, self._exp_z[idx])
        # sqrt is monotonic: take maxima of the mean squares, root once.
        self.run_lin[idx] = np.sqrt(win[:, -1] / self.window)
        self.run_exp[idx] = np.sqrt(e[:, -1])
        self.mtvv_lin[idx] = np.maximum(self.mtvv_lin[idx], np.sqrt(win.max(axis=1) / self.window))
        self.mtvv_exp[idx] = np.maximum(self.mtvv_exp[idx], np.sqrt(e.max(axis=1)))
        self.n[idx] = n0 + n
        if want_series:
            return np.sqrt(win / self.window), np.sqrt(e)
        return None

    def _moments(self, y, y2, idx, n0):
        nb = y.shape[1]
        self.s2[idx] += y2.sum(axis=1)
        self.s4[idx] += np.einsum("ij,ij->i", y2, y2)
        self.peak[idx] = np.maximum(self.peak[idx],
                                    np.maximum(y.max(axis=1), -y.min(axis=1)))
        # Central moments of the block, merged with the running ones by the
        # pairwise update formulas (Chan et al. 1979; Pebay 2008): exact in
        # exact arithmetic, and stable where raw power sums would cancel.
        mb = y.sum(axis=1) / nb
        d = y - mb[:, None]
        d2 = d * d
        m2b = d2.sum(axis=1)
        m3b = np.einsum("ij,ij->i", d2, d)
        m4b = np.einsum("ij,ij->i", d2, d2)
        if n0 == 0:
            self.mean[idx], self.m2[idx], self.m3[idx], self.m4[idx] = mb, m2b, m3b, m4b
            return
        na, n = float(n0), float(n0 + nb)
        # Copies: with a slice index these would be views overwritten below.
        ma, m2a, m3a, m4a = (self.mean[idx].copy(), self.m2[idx].copy(),
                             self.m3[idx].copy(), self.m4[idx].copy())
        delta = mb - ma
        self.mean[idx] = ma + delta * nb / n
        self.m2[idx] = m2a + m2b + delta ** 2 * na * nb / n
        self.m3[idx] = (m3a + m3b + delta ** 3 * na * nb * (na - nb) / n ** 2
                        + 3.0 * delta * (na * m2b - nb * m2a) / n)
        self.m4[idx] = (m4a + m4b
                        + delta ** 4 * na * nb * (na * na - na * nb + nb * nb) / n ** 3
                        + 6.0 * delta ** 2 * (na * na * m2b + nb * nb * m2a) / n ** 2
                        + 4.0 * delta * (na * m3b - nb * m3a) / n)

    def _linear_windows(self, y2, idx, n0):
        """Sum of y^2 over the last ``window`` samples, for every new sample (c, n)."""
        N = self.window
        c, n = y2.shape
        out = np.empty_like(y2)
        i = 0
        fill = n0 % N
        if fill:
            i = min(n, N - fill)
            out[:, :i] = self._partial(y2[:, :i], idx, fill)
        m = (n - i) // N
        if m:
            blocks = y2[:, i:i + m * N].reshape(c, m, N)
            pre = np.cumsum(blocks, axis=2)
            suf = np.zeros((c, m, N + 1))
            suf[:, :, :N] = np.cumsum(blocks[:, :, ::-1], axis=2)[:, :, ::-1]
            prev = np.concatenate([self._prev_suf[idx][:, None, :], suf[:, :-1]], axis=1)
            out[:, i:i + m * N] = (pre + prev[:, :, 1:]).reshape(c, m * N)
            self._prev_suf[idx] = suf[:, -1]
            self._pre[idx] = 0.0
            i += m * N
        if i < n:
            out[:, i:] = self._partial(y2[:, i:], idx, 0)
        return out

    def _partial(self, seg, idx, fill):
        """Samples ``fill .. fill+len(seg)`` of one fixed window (c, L)."""
        N = self.window
        c, L = seg.shape
        carry = self._pre[idx] if fill else np.zeros(c)
        pre = np.cumsum(np.concatenate([carry[:, None], seg], axis=1), axis=1)[:, 1:]
        out = pre + self._prev_suf[idx][:, fill + 1:fill + 1 + L]
        if fill + L == N:
            cur = np.concatenate([self._cur[idx][:, :fill], seg], axis=1) if fill else seg
            suf = np.zeros((c, N + 1))
            suf[:, :N] = np.cumsum(cur[:, ::-1], axis=1)[:, ::-1]
            self._prev_suf[idx] = suf
            self._pre[idx] = 0.0
        else:
            self._cur[idx, fill:fill + L] = seg
            self._pre[idx] = pre[:, -1]
        return out

    # ----------------------------------------------------------------- results
    def indices(self) -> dict[str, np.ndarray]:
        """Per-channel indices as arrays; NaN where undefined (no signal)."""
        n = self.n.astype(float)
        with np.errstate(divide="ignore", invalid="ignore"):
            rms = np.sqrt(self.s2 / n)
            vdv = (self.s4 / self.fs) ** 0.25
            out = {
                "rms": rms,
                "crest_factor": np.where(rms > 0, self.peak / rms, np.nan),
                "rmq": (self.s4 / n) ** 0.25,
                "kurtosis": np.where(self.m2 > 0, n * self.m4 / self.m2 ** 2, np.nan),
                "vdv": vdv,
                "t15": np.where(self.s4 > 0, 15.0 ** 4 * n / self.s4, np.nan),
                "mtvv": self.mtvv_lin.copy(),
                "mtvv_exponential": self.mtvv_exp.copy(),
                "running_rms": self.run_lin.copy(),
                "running_rms_exponential": self.run_exp.copy(),
                "peak": self.peak.copy(),
                "mean": self.mean.copy(),
            }
        return out
