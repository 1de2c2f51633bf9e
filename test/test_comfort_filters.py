"""The comfort path without scipy: shipped weighting designs, the core's SOS kernel, no scipy import.

The designs at 1 kHz ship with the package (crane_twin/comfort/weighting_designs.json);
they must be the ones scipy designs now. The file holds the floats' exact repr, so on the
machine that wrote it the match is bit for bit; the test allows 1e-12 relative (1e-15
absolute for the O(1) coefficients) so that another machine's last-ulp differences in libm
(tan, exp in sosfreqz) do not fail it, while any real change of the design (a parameter, the
warp, the method) moves the coefficients by far more (a 1e-3 Hz change of the 100 Hz warp:
~1e-6). If it fails, regenerate the file with ``weighting.write_shipped_designs()``.
"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy import signal

from crane_twin.comfort import filters
from crane_twin.comfort import weighting as W


@pytest.mark.parametrize("fs", W.SHIPPED_RATES_HZ)
@pytest.mark.parametrize("name", W.WEIGHTING_NAMES)
def test_the_shipped_designs_are_scipys(name, fs):
    shipped, fresh = W._shipped(name, fs), W._scipy_design(name, fs)
    assert shipped is not None, f"{name} at {fs:g} Hz is not in {W.SHIPPED.name}"
    np.testing.assert_allclose(shipped.sos, fresh.sos, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(shipped.zi, fresh.zi, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(shipped.zi, signal.sosfilt_zi(shipped.sos), rtol=1e-12, atol=1e-15)
    assert shipped.lowpass_warp_hz == pytest.approx(fresh.lowpass_warp_hz, rel=1e-12)
    assert shipped.max_error == pytest.approx(fresh.max_error, rel=1e-9)
    assert shipped.band_hz == fresh.band_hz and shipped.sample_rate_hz == fs
    assert W.design(name, fs).sos is not fresh.sos and np.array_equal(W.design(name, fs).sos, shipped.sos)


def test_write_then_read_the_shipped_designs(tmp_path, monkeypatch):
    path = tmp_path / "designs.json"
    W.write_shipped_designs(path, rates_hz=(1200.0,))
    monkeypatch.setattr(W, "SHIPPED", path)
    W._shipped_file.cache_clear()
    try:
        got = W._shipped("Wd", 1200.0)
        want = W._scipy_design("Wd", 1200.0)
        np.testing.assert_array_equal(got.sos, want.sos)
        np.testing.assert_array_equal(got.zi, want.zi)
        assert (got.max_error, got.lowpass_warp_hz) == (want.max_error, want.lowpass_warp_hz)
        assert W._shipped("Wd", 1000.0) is None  # a rate the file does not hold
        assert json.loads(path.read_text())["schema"] == "crane_twin.weighting_designs/1"
    finally:
        monkeypatch.undo()
        W._shipped_file.cache_clear()


def test_a_changed_weighting_table_is_designed_anew(monkeypatch):
    changed = W.WeightingParameters(**{**W.WEIGHTINGS["Wk"].__dict__, "f4": 12.0})
    monkeypatch.setitem(W.WEIGHTINGS, "Wk", changed)
    assert W._shipped("Wk", 1000.0) is None
    assert W._shipped("Wd", 1000.0) is not None


@pytest.mark.parametrize("channels", [1, 3, 12])
def test_sosfilt_equals_scipys_block_by_block(channels):
    rng = np.random.default_rng(100 + channels)
    sos = W.design("Wk", 1000.0).sos
    x = rng.standard_normal((channels, 4001)) * np.logspace(-2, 2, channels)[:, None] + 9.81
    zi = rng.standard_normal((channels, sos.shape[0], 2))
    want, zf_want = signal.sosfilt(sos, x, axis=-1, zi=np.moveaxis(zi, 0, 1))
    parts, z = [], zi
    for a, b in [(0, 1), (1, 10), (10, 10), (10, 2500), (2500, 4001)]:
        y, z = filters.sosfilt(sos, x[:, a:b], z)
        parts.append(y)
    np.testing.assert_allclose(np.concatenate(parts, axis=1), want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    np.testing.assert_allclose(z, np.moveaxis(zf_want, 1, 0), rtol=1e-12, atol=1e-12 * np.abs(zf_want).max())


def test_first_order_section_equals_lfilter():
    rng = np.random.default_rng(9)
    beta = np.exp(-1.0 / 1000.0)
    y2 = rng.standard_normal((4, 3000)) ** 2
    z0 = rng.random((4, 1))
    want, zf = signal.lfilter([1 - beta], [1, -beta], y2, axis=1, zi=z0)
    got, z = filters.sosfilt(filters.first_order_section(1 - beta, beta), y2,
                             np.concatenate([z0[:, :, None], np.zeros((4, 1, 1))], axis=2))
    np.testing.assert_allclose(got, want, rtol=1e-12)
    np.testing.assert_allclose(z[:, 0, 0], zf[:, 0], rtol=1e-12)
    assert not z[:, 0, 1].any()  # the section's second state stays empty


CHILD = r"""
import json, sys
from pathlib import Path
import numpy as np
out = Path(sys.argv[1])
from crane_twin.cli import main
assert main(["simulate", "D1-F2-d20-F", "--duration", "1.1", "--out", str(out), "--quiet"]) == 0
report = json.loads((out / "report.json").read_text())
after_simulate = [m for m in sys.modules if m == "scipy" or m.startswith("scipy.")]
import crane_twin.nodes.comfort  # the comfort node's own imports
from crane_twin.comfort.presets import LOCATIONS
from crane_twin.runtime.inprocess import node_report  # the node's evaluation blocks
rng = np.random.default_rng(4)
t_ns = np.arange(1500, dtype=np.int64) * 1_000_000
for standard in ("iso2631-1", "bs6841"):
    node = node_report({l: rng.standard_normal((1500, 3)) for l in LOCATIONS}, t_ns, 1.4, standard=standard)
after_node = [m for m in sys.modules if m == "scipy" or m.startswith("scipy.")]
print(json.dumps({"report": report["schema"], "node": node["schema"], "after_simulate": after_simulate,
                  "after_node": after_node}))
"""


def test_simulate_and_the_comfort_node_import_no_scipy(tmp_path):
    """scipy (~1.0 s of a fresh process) stays out of simulate's report.json and the comfort node's start."""
    proc = subprocess.run([sys.executable, "-c", CHILD, str(tmp_path / "out")], capture_output=True, text=True,
                          env={**os.environ, "CRANE_TWIN_CACHE_DIR": str(tmp_path / "cache")})
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got["report"].startswith("crane_twin") and got["node"] == got["report"]
    assert got["after_simulate"] == [] and got["after_node"] == []
