"""The decimator on scipy's compiled SOS kernel equals the public sosfilt, bit for bit."""
import numpy as np
import pytest
from scipy import signal

from crane_twin.model import decimation as D
from crane_twin.model.decimation import Decimator, antialias_sos

SPLITS = (0, 1, 9, 10, 11, 40, 333, 1000, 2500, 5003)


def sosfilt_reference(factor, x, splits):
    """Block by block with the public sosfilt along axis 0, as the decimator was written."""
    sos = antialias_sos(factor)
    zi = signal.sosfilt_zi(sos)[:, :, None] * x[0][None, None, :]
    out, phase = [], 0
    for a, b in zip(splits[:-1], splits[1:]):
        if b == a:
            continue
        y, zi = signal.sosfilt(sos, x[a:b], axis=0, zi=zi)
        first = factor - 1 - phase
        out.append(y[first::factor])
        phase = (phase + b - a) % factor
    return np.concatenate(out)


def blocks(dec, x, splits, channel_major=False):
    parts = []
    for a, b in zip(splits[:-1], splits[1:]):
        parts.append(dec.process_channels(np.array(x[a:b].T, order="C")) if channel_major else dec.process(x[a:b]))
    return np.concatenate(parts)


@pytest.mark.parametrize("factor", [10, 100])
@pytest.mark.parametrize("channel_major", [False, True])
def test_equals_public_sosfilt(factor, channel_major):
    x = np.random.default_rng(5).standard_normal((5003, 7)) + 3.0
    got = blocks(Decimator(factor, 7), x, SPLITS, channel_major)
    np.testing.assert_array_equal(got, sosfilt_reference(factor, x, SPLITS))


def test_public_sosfilt_fallback_gives_the_same_samples(monkeypatch):
    assert D._sos_kernel is not None  # the fast path is what the node runs
    x = np.random.default_rng(6).standard_normal((5003, 5))
    fast = blocks(Decimator(10, 5), x, SPLITS)
    monkeypatch.setattr(D, "_sos_kernel", None)
    np.testing.assert_array_equal(blocks(Decimator(10, 5), x, SPLITS), fast)
    np.testing.assert_array_equal(blocks(Decimator(10, 5), x, SPLITS, channel_major=True), fast)


def test_factor_one_passes_through_and_bad_layout_is_refused():
    x = np.arange(12.0).reshape(4, 3)
    np.testing.assert_array_equal(Decimator(1, 3).process(x), x)
    np.testing.assert_array_equal(Decimator(1, 3).process_channels(np.array(x.T, order="C")), x)
    with pytest.raises(ValueError):
        Decimator(10, 3).process_channels(x.T)  # not C-ordered
    with pytest.raises(ValueError):
        Decimator(10, 3).process_channels(np.zeros((4, 3)))  # wrong channel count
