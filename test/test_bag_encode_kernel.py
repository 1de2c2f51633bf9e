"""The compiled message filler (``kernels.fill_messages``) against numpy, the slow reference.

``MessageTemplate.encode`` writes N messages with one compiled call; the
reference below is the numpy form it replaced (template copies, stamp words,
float64 runs written column block by column block). Seeded layouts, stamps
and values, NaN, ±inf and −0.0 included, values given whole, as column
blocks and as strided views: the bytes must be equal.
"""
import numpy as np
import pytest

from crane_twin.bag.encode import MessageTemplate, TemplateBuilder
from crane_twin.kernels import fill_messages

NS = 1_000_000_000


def reference_encode(template: bytes, stamp_at, runs, stamps_ns, values):
    """The messages by numpy alone: what the compiled filler must write."""
    base = np.frombuffer(template, dtype=np.uint8)
    stamps = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
    n = stamps.size
    out = np.empty((n, base.size), dtype=np.uint8)
    out[:] = base
    words = np.empty((n, 2), dtype="<u4")
    sec = stamps // NS
    words[:, 0] = sec
    words[:, 1] = stamps - sec * NS
    for at in stamp_at:
        out[:, at:at + 8] = words.view(np.uint8)
    if runs:
        v = np.ascontiguousarray(values, dtype="<f8").reshape(n, -1).view(np.uint8)
        col = 0
        for at, count in runs:
            out[:, at:at + 8 * count] = v[:, col:col + 8 * count]
            col += 8 * count
    return [bytes(row) for row in out]


def random_layout(rng):
    """A Header-first layout: a frame id, then float64 runs between other fields, one or two stamps."""
    b = TemplateBuilder()
    b.stamp()
    b.string("frame_" + "x" * int(rng.integers(0, 9)))
    for _ in range(int(rng.integers(1, 5))):
        if rng.random() < 0.3:
            b.stamp()
        b.values(int(rng.integers(1, 8)))
        if rng.random() < 0.5:
            b.values(rng.normal(size=int(rng.integers(1, 4))))
    return b.template()


def special_values(rng, shape):
    v = rng.normal(scale=1e3, size=shape)
    flat = v.reshape(-1)
    picks = rng.choice(flat.size, size=min(flat.size, 4), replace=False)
    flat[picks] = rng.choice([np.nan, np.inf, -np.inf, -0.0], size=picks.size)
    return v


@pytest.mark.parametrize("seed", range(12))
def test_compiled_filler_writes_what_numpy_writes(seed):
    rng = np.random.default_rng(seed)
    t = random_layout(rng)
    n = int(rng.integers(1, 30))
    stamps = np.sort(rng.integers(0, 2**31 * NS // 2, size=n))
    values = special_values(rng, (n, t.width))
    want = reference_encode(t.template, t._stamp_at, t._runs, stamps, values)
    assert t.encode(stamps, values) == want
    # The same columns as blocks of views (of a wider, transposed array: any strides).
    cuts = np.sort(rng.choice(np.arange(1, t.width), size=min(2, t.width - 1), replace=False)) if t.width > 1 else []
    wide = np.asfortranarray(np.hstack([values, rng.normal(size=(n, 3))]))
    blocks = np.split(wide[:, :t.width], cuts, axis=1)
    assert t.encode(stamps, blocks) == want
    assert t.encode(stamps.tolist(), [b[::1] for b in blocks]) == want


def test_stamps_at_the_edges_of_a_second():
    t = TemplateBuilder()
    t.stamp()
    t.values(1)
    tmpl = t.template()
    stamps = np.array([0, 1, NS - 1, NS, 2**31 * NS - 1], dtype=np.int64)
    values = np.arange(5.0).reshape(5, 1)
    assert tmpl.encode(stamps, values) == reference_encode(tmpl.template, tmpl._stamp_at, tmpl._runs, stamps, values)


def test_no_messages_and_no_runs():
    t = TemplateBuilder()
    t.stamp()
    tmpl = t.template()
    assert tmpl.encode(np.array([], dtype=np.int64)) == []
    assert tmpl.encode([5 * NS]) == reference_encode(tmpl.template, tmpl._stamp_at, (), [5 * NS], None)


def test_wrong_inputs_are_refused_with_a_message():
    t = TemplateBuilder()
    t.stamp()
    t.values(3)
    tmpl = t.template()
    with pytest.raises(ValueError, match="stamps must be >= 0"):
        tmpl.encode([-1], np.zeros((1, 3)))
    with pytest.raises(ValueError, match="0 columns, the template takes 3"):
        tmpl.encode([0])
    with pytest.raises(ValueError, match="2 columns, the template takes 3"):
        tmpl.encode([0], [np.zeros((1, 2))])
    with pytest.raises(ValueError, match=r"shape \(1, k\)"):
        tmpl.encode([0], [np.zeros((2, 3))])
    odd = np.lib.stride_tricks.as_strided(np.zeros(64, dtype=np.uint8).view(np.float64), (1, 3), (8, 4))
    with pytest.raises(ValueError, match="strides must be whole float64"):
        fill_messages(tmpl.template, tmpl._stamp_array, tmpl._run_array, np.array([0]), [odd])
    size = len(tmpl.template)
    with pytest.raises(ValueError, match="outside the template"):
        fill_messages(tmpl.template, np.array([size - 4]), np.zeros((0, 2), dtype=np.int64), np.array([0]), [])
    with pytest.raises(ValueError, match="outside the template"):
        fill_messages(tmpl.template, np.array([], dtype=np.int64), np.array([[size - 8, 2]]), np.array([0]),
                      [np.zeros((1, 2))])


def test_template_of_a_real_message_is_unchanged_by_encoding():
    """encode never writes into the template it copies (a bytes object shared by every call)."""
    t = TemplateBuilder()
    t.stamp()
    t.string("seat")
    t.values(4)
    tmpl = t.template()
    before = bytes(tmpl.template)
    MessageTemplate.encode(tmpl, [NS], np.full((1, 4), 7.0))
    assert tmpl.template == before
