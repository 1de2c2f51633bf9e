"""The decimator's compiled filter equals scipy's public sosfilt, bit for bit."""
import numpy as np
import pytest
from scipy import signal

from crane_twin.model.decimation import Decimator, antialias_sos

SPLITS = (0, 1, 9, 10, 11, 40, 333, 1000, 2500, 5003)


def sosfilt_reference(factor, x, splits):
    """Block by block with the public sosfilt along axis 0, as the decimator was first written."""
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


def blocks(dec, x, splits):
    return np.concatenate([dec.process(x[a:b]) for a, b in zip(splits[:-1], splits[1:])])


@pytest.mark.parametrize("factor", [2, 10, 100])
@pytest.mark.parametrize("channels", [1, 7, 24, 43, 99])
def test_equals_public_sosfilt(factor, channels):
    # channels of different scales, around an offset (the signals start away from 0)
    x = np.random.default_rng(channels).standard_normal((5003, channels)) * np.logspace(-3, 3, channels) + 3.0
    np.testing.assert_array_equal(blocks(Decimator(factor, channels), x, SPLITS), sosfilt_reference(factor, x, SPLITS))


def test_strided_input_gives_the_same_samples():
    x = np.random.default_rng(6).standard_normal((3000, 10))
    whole = Decimator(10, 5).process(np.ascontiguousarray(x[:, ::2]))
    np.testing.assert_array_equal(Decimator(10, 5).process(x[:, ::2]), whole)  # a strided view
    np.testing.assert_array_equal(Decimator(10, 5).process(np.asfortranarray(x[:, ::2])), whole)


def test_output_rows_follow_the_phase_for_every_block_length():
    x = np.random.default_rng(8).standard_normal((700, 3))
    for n in range(1, 25):
        d = Decimator(10, 3)
        parts = [d.process(x[a:a + n]) for a in range(0, 700, n)]
        assert all(p.shape[1] == 3 and p.flags.f_contiguous for p in parts)  # column-major, as sosfilt's was
        np.testing.assert_array_equal(np.concatenate(parts), sosfilt_reference(10, x, tuple(range(0, 700, n)) + (700,)))


def test_factor_one_passes_through():
    x = np.arange(12.0).reshape(4, 3)
    np.testing.assert_array_equal(Decimator(1, 3).process(x), x)
    assert Decimator(10, 3).process(np.empty((0, 3))).shape == (0, 3)
