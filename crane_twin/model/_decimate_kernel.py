"""The compiled kernel of :class:`crane_twin.model.decimation.Decimator`.

Kept apart from ``decimation.py`` so that a process which finds the kernel
compiled ahead of time (:mod:`crane_twin.model.kernels`) imports neither
numba nor this file; everything else of the decimator is plain numpy.
"""
from numba import njit

__all__ = ["sos_decimate"]


@njit(cache=True, error_model="numpy")
def sos_decimate(sos, x, z0, z1, first, factor, out, cur):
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
