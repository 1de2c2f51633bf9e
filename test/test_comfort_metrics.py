"""Indices: closed forms on sinusoids, brute-force checks, streaming == batch."""
import math

import numpy as np
import pytest
from scipy import signal

from crane_twin.comfort import LOCATIONS, ComfortEvaluator, analog_response, design, evaluate
from crane_twin.comfort.metrics import MetricState

FS = 1000.0


def sine(b, f, duration, fs=FS, phase=0.0):
    t = np.arange(int(round(duration * fs))) / fs
    return b * np.sin(2 * np.pi * f * t + phase)


def state_of(y, fs=FS, blocks=None):
    st = MetricState(y.shape[0], fs)
    if blocks is None:
        st.update(y)
    else:
        for a, b in zip(blocks[:-1], blocks[1:]):
            st.update(y[:, a:b])
    return st


# ------------------------------------------------------------ closed forms
@pytest.mark.parametrize("f", [2.0, 5.0, 25.0])
def test_sinusoid_closed_forms(f):
    """RMS = B/sqrt2, VDV = B (3T/8)^(1/4), C_f = sqrt2, K = 1.5, MTVV = B/sqrt2, T15."""
    b, T = 0.7, 20.0
    y = sine(b, f, T, phase=np.pi / 2)[None, :]   # a sample on every crest
    ind = state_of(y).indices()
    assert ind["rms"][0] == pytest.approx(b / math.sqrt(2), rel=1e-12)
    assert ind["rmq"][0] == pytest.approx(b * (3 / 8) ** 0.25, rel=1e-12)
    assert ind["vdv"][0] == pytest.approx(b * (3 * T / 8) ** 0.25, rel=1e-12)
    assert ind["crest_factor"][0] == pytest.approx(math.sqrt(2), rel=1e-12)
    assert ind["kurtosis"][0] == pytest.approx(1.5, rel=1e-9)
    assert ind["mtvv"][0] == pytest.approx(b / math.sqrt(2), rel=1e-9)
    assert ind["t15"][0] == pytest.approx((15 / ind["vdv"][0]) ** 4 * T, rel=1e-12)
    assert ind["t15"][0] == pytest.approx(15 ** 4 / (b ** 4 * 3 / 8), rel=1e-12)


def test_exponential_mtvv_of_a_sinusoid():
    """Steady state of the first-order mean square: B^2/2 (1 + |G(2 omega)|) at the peak."""
    b, f, T = 1.3, 4.0, 30.0
    y = sine(b, f, T)[None, :]
    ind = state_of(y).indices()
    beta = math.exp(-1.0 / FS)
    g = abs((1 - beta) / (1 - beta * np.exp(-2j * np.pi * 2 * f / FS)))
    assert ind["mtvv_exponential"][0] == pytest.approx(b / math.sqrt(2) * math.sqrt(1 + g),
                                                       rel=2e-4)
    # the linear running RMS of whole periods has no ripple at all
    assert ind["mtvv"][0] == pytest.approx(b / math.sqrt(2), rel=1e-9)


@pytest.mark.parametrize("name,f", [("Wk", 1.0), ("Wk", 6.3), ("Wk", 63.0), ("Wd", 1.0),
                                    ("Wd", 16.0), ("Wc", 8.0), ("Wb", 5.0)])
def test_weighted_sinusoid_rms_vdv(name, f):
    """End to end on a steady weighted sinusoid: RMS = A |W(f)| / sqrt2, VDV = A |W| (3T/8)^(1/4),
    C_f = sqrt2, K = 1.5, MTVV = RMS; |W| the digital response, itself within 2 % of the analog."""
    a, settle, T = 1.0, 20.0, 40.0
    x = sine(a, f, settle + T)
    presets = {"p": {ax: (name, 1.0) for ax in "xyz"}}
    r = evaluate({"p": np.column_stack([x, x, x])}, FS, presets=presets, sv_locations=(),
                 settle_s=settle)
    got = r["locations"]["p"]["z"]
    assert r["duration_s"] == pytest.approx(T)
    _, hd = signal.sosfreqz(design(name, FS).sos, worN=[f], fs=FS)
    wd, wa = abs(hd[0]), abs(analog_response(name, f))
    b = a * wd
    assert got["rms"] == pytest.approx(b / math.sqrt(2), rel=1e-4)
    assert got["vdv"] == pytest.approx(b * (3 * T / 8) ** 0.25, rel=1e-4)
    assert got["rms"] == pytest.approx(a * wa / math.sqrt(2), rel=0.02)
    # the sampled crest is within (1 - cos(pi f / fs)) of the true one
    assert got["crest_factor"] == pytest.approx(math.sqrt(2), rel=1e-4 + (1 - math.cos(math.pi * f / FS)))
    assert got["kurtosis"] == pytest.approx(1.5, rel=1e-3)
    # 1-s windows of a sinusoid: mean square B^2/2 (1 - cos-sum ripple); the ripple is
    # |sin(N theta/2)| / (N sin(theta/2)), theta = 2 omega / fs (-> |sin(omega tau)|/(omega tau)),
    # zero for whole periods per window.
    n, theta = int(FS), 4 * math.pi * f / FS
    ripple = abs(math.sin(n * theta / 2)) / (n * math.sin(theta / 2))
    assert got["mtvv"] == pytest.approx(b / math.sqrt(2) * math.sqrt(1 + ripple), rel=2e-4)


# ------------------------------------------------------- brute-force checks
def test_running_rms_against_direct_windows():
    rng = np.random.default_rng(7)
    y = rng.standard_normal((2, 3500)) * np.linspace(0.1, 2.0, 3500)
    st = MetricState(2, FS)
    lin, ex = st.update(y, want_series=True)
    N = 1000
    c = np.concatenate([np.zeros((2, 1)), np.cumsum(y * y, axis=1)], axis=1)
    k = np.arange(y.shape[1])
    direct = (c[:, k + 1] - c[:, np.maximum(k + 1 - N, 0)]) / N
    np.testing.assert_allclose(lin ** 2, direct, rtol=1e-10, atol=1e-13)
    beta = math.exp(-1 / FS)
    e = signal.lfilter([1 - beta], [1, -beta], y * y, axis=1)
    np.testing.assert_allclose(ex ** 2, e, rtol=1e-12)
    assert st.mtvv_lin == pytest.approx(np.sqrt(direct.max(axis=1)))


def test_kurtosis_is_stable_under_a_large_offset():
    rng = np.random.default_rng(3)
    y = 1e4 + rng.standard_normal((1, 20000)) ** 3
    cuts = np.unique(np.r_[0, np.sort(rng.integers(1, 20000, 40)), 20000])
    k = state_of(y, blocks=cuts).indices()["kurtosis"][0]
    d = y[0] - y[0].mean()
    assert k == pytest.approx(np.mean(d ** 4) / np.mean(d ** 2) ** 2, rel=1e-9)


# ----------------------------------------------------- streaming == batch
def flatten(d, prefix=""):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from flatten(v, f"{prefix}.{k}")
    elif isinstance(d, (list, tuple)):
        for i, v in enumerate(d):
            yield from flatten(v, f"{prefix}[{i}]")
    else:
        yield prefix, d


def assert_reports_equal(a, b, rel=1e-9):
    fa, fb = dict(flatten(a)), dict(flatten(b))
    assert fa.keys() == fb.keys()
    for k, va in fa.items():
        vb = fb[k]
        if isinstance(va, float) and isinstance(vb, float):
            assert vb == pytest.approx(va, rel=rel, abs=1e-300), k
        else:
            assert va == vb, k


def crane_like(rng, n):
    """Noise plus a few shocks and a gravity offset on z: not a test-friendly signal."""
    x = 0.3 * rng.standard_normal((n, 3))
    for i in rng.integers(0, n, 5):
        x[i:i + 20] += rng.normal(0, 4.0, 3)
    return x + np.array([0.0, 0.0, 9.81])


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_streaming_equals_batch_for_random_blocks(seed):
    rng = np.random.default_rng(seed)
    n = 4321
    sig = {loc: crane_like(rng, n) for loc in LOCATIONS}
    ev = ComfortEvaluator(FS)
    pos = 0
    checks = 0
    while pos < n:
        size = int(rng.choice([0, 1, 2, 7, 10, 99, 1000, 1001, 2500]))
        size = min(size, n - pos)
        if rng.random() < 0.5:
            ev.update_all({loc: s[pos:pos + size] for loc, s in sig.items()})
        else:  # location by location: the other code path
            for loc in rng.permutation(LOCATIONS):
                ev.update(loc, sig[loc][pos:pos + size])
        pos += size
        if pos >= 1000 and (rng.random() < 0.3 or pos == n):
            batch = evaluate({loc: s[:pos] for loc, s in sig.items()}, FS)
            assert_reports_equal(batch, ev.report())
            run = ev.running()
            for loc in LOCATIONS:
                for ax in "xyz":
                    b = batch["locations"][loc][ax]
                    assert run[loc][ax]["vdv"] == pytest.approx(b["vdv"], rel=1e-9)
                    assert run[loc][ax]["mtvv"] == pytest.approx(b["mtvv"], rel=1e-9)
                    assert run[loc][ax]["running_rms"] == pytest.approx(b["running_rms"],
                                                                        rel=1e-9)
                for key in ("pv_rms", "pv_vdv"):
                    assert run[loc][key] == pytest.approx(batch["locations"][loc][key], rel=1e-9)
            checks += 1
    assert checks >= 1


def test_streaming_weighted_output_equals_batch_filter():
    rng = np.random.default_rng(5)
    x = crane_like(rng, 3000)
    ev = ComfortEvaluator(FS, locations=("seat",))
    parts = [ev.update("seat", x[a:b]) for a, b in [(0, 1), (1, 10), (10, 1777), (1777, 3000)]]
    y = np.concatenate(parts)
    sos = design("Wk", FS).sos
    ref = signal.sosfilt(sos, x[:, 2], zi=signal.sosfilt_zi(sos) * x[0, 2])[0]
    np.testing.assert_allclose(y[:, 2], ref, rtol=1e-12, atol=1e-12)


def test_gravity_offset_gives_no_start_transient():
    """Filters start in the steady state of the first sample: 9.81 on z weighs nothing."""
    x = np.zeros((3000, 3)) + [0.0, 0.0, 9.81]
    r = evaluate({"seat": x}, FS, sv_locations=())
    assert r["locations"]["seat"]["z"]["rms"] < 1e-9


def test_scipys_public_sosfilt_gives_the_same_figures(monkeypatch):
    """The evaluator filters through the compiled core's SOS kernel; with scipy's sosfilt, the same report."""
    from crane_twin.comfort import filters

    def scipy_sosfilt(sos, x, zi):
        y, zf = signal.sosfilt(sos, x, axis=-1, zi=np.moveaxis(zi, 0, 1))
        return y, np.moveaxis(zf, 1, 0)

    rng = np.random.default_rng(21)
    sig = {loc: crane_like(rng, 2500) for loc in LOCATIONS}
    fast = evaluate(sig, FS)
    monkeypatch.setattr(filters, "sosfilt", scipy_sosfilt)
    assert_reports_equal(fast, evaluate(sig, FS), rel=1e-12)


def test_linear_running_rms_does_not_drift_after_a_loud_stretch():
    """A running sum minus a lagged one would lose the quiet window to cancellation."""
    rng = np.random.default_rng(17)
    y = np.r_[np.full(200_000, 100.0), 1e-3 * rng.standard_normal(5_000)][None, :]
    st = MetricState(1, FS)
    for a in range(0, y.shape[1], 997):
        st.update(y[:, a:a + 997])
    direct = math.sqrt(np.mean(y[0, -1000:] ** 2))
    assert st.run_lin[0] == pytest.approx(direct, rel=1e-12)
