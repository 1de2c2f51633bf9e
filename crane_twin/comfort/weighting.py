"""Frequency weightings of ISO 2631-1:1997 and BS 6841:1987, analog and digital.

Each weighting is the standards' realisable analog filter: a band-limiting
high pass (f1, Q1) and low pass (f2, Q2), an acceleration-velocity
transition (f3, f4, Q4) and an upward step (f5, Q5, f6, Q6), times a gain K
(ISO 2631-1:1997 Annex A, Table A.2; ISO 8041:2005 Table 3, which also
carries BS 6841's Wb in the same form).  In Laplace variable ``p = j 2 pi f``::

    Hh = 1 / (1 + w1/(Q1 p) + (w1/p)^2)                       high pass
    Hl = 1 / (1 + p/(Q2 w2) + (p/w2)^2)                       low pass
    Ht = (1 + p/w3) / (1 + p/(Q4 w4) + (p/w4)^2)              a-v transition
    Hs = (1 + p/(Q5 w5) + (p/w5)^2) / (1 + p/(Q6 w6) + (p/w6)^2) * (w5/w6)^2
    H  = K Hh Hl Ht Hs

A parameter given as infinity in the table drops its term (f3 = inf: the
a-v numerator is 1; f4 = inf: no a-v section; f5 = f6 = inf: no step).

The digital realisation maps every second-order section with the bilinear
transform, pre-warped at that section's own characteristic frequency (f1,
f4, sqrt(f5 f6)).  Plain bilinear on the whole cascade compresses the
frequency axis near the 100 Hz band limit (3.4 % magnitude error at 80 Hz at
1 kHz); pre-warping each section at its corner brings that to 1.4 %.  The
remaining error sits at the top of the band, where the warped a-v and step
sections and the low pass add up; so the band-limiting low pass's warping
frequency is then chosen, per weighting and rate, by a bounded 1-D
minimisation of the largest in-band error (it lands near 1.3 f2 at 1 kHz),
which gives 0.4 % at 1 kHz.  :func:`design` measures the realised error
against the analog response over the weighting's nominal band and refuses
rates where it exceeds :data:`REFUSE_ERROR`.

That design imports scipy.signal and scipy.optimize, ~1.0 s of a fresh
process (``python -X importtime``, this 2-core AMD host), and takes ~0.1 s
a weighting. The designs at the rate the twin itself uses (1 kHz: the
acceleration streams of ``crane-twin simulate`` and ``run``, the comfort
node's ``sample_rate_hz``, the rate ``analyze`` finds in our bags) ship
with the package (``weighting_designs.json``, written by
:func:`write_shipped_designs`; test/test_comfort_filters.py checks that they
are scipy's), so simulate's report.json and the comfort node never import
scipy. Other rates (foreign records) are designed by scipy when asked for.
"""
from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crane_twin.errors import SignalError

#: Magnitude error bound the twin guarantees at 1 kHz and above [-], ±2 % = ±0.17 dB.
ERROR_BOUND = 0.02
#: Above this realised error a rate is refused outright [-] (ISO 8041's ±1 dB
#: in-band tolerance is about ±12 %; beyond 10 % a number would mislead).
REFUSE_ERROR = 0.10

_INF = math.inf
_Q_BUTTER = 1.0 / math.sqrt(2.0)
#: The designs shipped with the package, and the rates [Hz] they are for.
SHIPPED = Path(__file__).with_name("weighting_designs.json")
SHIPPED_RATES_HZ = (1000.0,)


@dataclass(frozen=True)
class WeightingParameters:
    """Parameters of one analog frequency weighting.

    Frequencies in [Hz]; ``math.inf`` where the table prints infinity.
    ``band_hz`` is the nominal frequency range over which the digital error
    is measured (ISO 2631-1 clause 1: 0.5-80 Hz; 0.1-0.5 Hz for Wf).
    """

    name: str
    f1: float
    f2: float
    f3: float
    f4: float
    q4: float
    f5: float
    q5: float
    f6: float
    q6: float
    k: float
    band_hz: tuple[float, float]
    use: str
    source: str
    q1: float = _Q_BUTTER
    q2: float = _Q_BUTTER


_ISO = "ISO 2631-1:1997 Annex A Table A.2 (= ISO 8041:2005 Table 3)"
_BS = ("BS 6841:1987 Wb, parameters as ISO 8041:2005 Table 3 / ISO 2631-4:2001 "
       "(K = 1.024 with the normalised step; BS 6841 writes 0.4 x (4/2.5)^2)")

#: The seven weightings, by name.
WEIGHTINGS: dict[str, WeightingParameters] = {
    p.name: p
    for p in (
        WeightingParameters("Wk", 0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91, 1.0,
                            (0.5, 80.0), "z-axis seat surface, feet (health, comfort)", _ISO),
        WeightingParameters("Wd", 0.4, 100.0, 2.0, 2.0, 0.63, _INF, 1.0, _INF, 1.0, 1.0,
                            (0.5, 80.0), "x- and y-axis seat surface, backrest y/z", _ISO),
        WeightingParameters("Wc", 0.4, 100.0, 8.0, 8.0, 0.63, _INF, 1.0, _INF, 1.0, 1.0,
                            (0.5, 80.0), "x-axis backrest", _ISO),
        WeightingParameters("We", 0.4, 100.0, 1.0, 1.0, 0.63, _INF, 1.0, _INF, 1.0, 1.0,
                            (0.5, 80.0), "rotational vibration, seat surface", _ISO),
        WeightingParameters("Wf", 0.08, 0.63, _INF, 0.25, 0.86, 0.0625, 0.80, 0.10, 0.80, 1.0,
                            (0.1, 0.5), "motion sickness, z-axis", _ISO),
        WeightingParameters("Wj", 0.4, 100.0, _INF, _INF, 1.0, 3.75, 0.91, 5.32, 0.91, 1.0,
                            (0.5, 80.0), "x-axis under the head, recumbent", _ISO),
        WeightingParameters("Wb", 0.4, 100.0, 16.0, 16.0, 0.55, 2.5, 0.9, 4.0, 0.95, 1.024,
                            (0.5, 80.0), "z-axis seat surface, feet (BS 6841)", _BS),
    )
}

WEIGHTING_NAMES = tuple(WEIGHTINGS)


def parameters(name: str) -> WeightingParameters:
    """The parameters of weighting ``name``; a :class:`SignalError` lists the valid names."""
    try:
        return WEIGHTINGS[name]
    except KeyError:
        raise SignalError(
            f"unknown frequency weighting {name!r}; valid: {', '.join(WEIGHTING_NAMES)}"
        ) from None


def analog_sections(name: str) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Second-order analog sections of a weighting.

    Returns
    -------
    list of (b, a, f_char)
        Numerator and denominator polynomials in ``s`` [rad/s] (highest power
        first) and the section's characteristic frequency [Hz] used to
        pre-warp its bilinear map.  The gain K is not included.
    """
    p = parameters(name)
    w = lambda f: 2.0 * math.pi * f  # noqa: E731 - tiny local unit conversion
    w1, w2 = w(p.f1), w(p.f2)
    out = [
        (np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / p.q1, w1 * w1]), p.f1),
        (np.array([w2 * w2]), np.array([1.0, w2 / p.q2, w2 * w2]), p.f2),
    ]
    if math.isfinite(p.f4):
        w4 = w(p.f4)
        # (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2), multiplied through by w4^2.
        num = np.array([w4 * w4 / w(p.f3), w4 * w4]) if math.isfinite(p.f3) else np.array([w4 * w4])
        out.append((num, np.array([1.0, w4 / p.q4, w4 * w4]), p.f4))
    if math.isfinite(p.f5):
        w5, w6 = w(p.f5), w(p.f6)
        # (w5/w6)^2 (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2)
        # = (s^2 + s w5/Q5 + w5^2) / (s^2 + s w6/Q6 + w6^2)
        out.append((np.array([1.0, w5 / p.q5, w5 * w5]), np.array([1.0, w6 / p.q6, w6 * w6]),
                    math.sqrt(p.f5 * p.f6)))
    return out


def analog_response(name: str, f_hz) -> np.ndarray:
    """Complex analog frequency response H(j 2 pi f) of a weighting [-]."""
    s = 2j * np.pi * np.asarray(f_hz, dtype=float)
    h = np.full(s.shape, parameters(name).k, dtype=complex)
    for b, a, _ in analog_sections(name):
        h *= np.polyval(b, s) / np.polyval(a, s)
    return h


@dataclass(frozen=True)
class DigitalWeighting:
    """A weighting realised at one sample rate.

    Attributes
    ----------
    sos : ndarray (n_sections, 6)
        Second-order sections (scipy.signal's layout, ``a0 = 1``), run by
        :func:`crane_twin.comfort.filters.sosfilt`.
    max_error : float
        Largest relative magnitude error against the analog response over
        ``band_hz`` [-].
    lowpass_warp_hz : float
        Frequency at which the band-limiting low pass was pre-warped [Hz].
    zi : ndarray (n_sections, 2)
        The sections' delay states in steady state for a constant input of 1
        (:func:`scipy.signal.sosfilt_zi`); times a first sample, the filter
        starts as if that value had always been its input.
    """

    name: str
    sample_rate_hz: float
    sos: np.ndarray
    max_error: float
    band_hz: tuple[float, float]
    lowpass_warp_hz: float
    zi: np.ndarray

    @property
    def within_bound(self) -> bool:
        """True when the realised error is within :data:`ERROR_BOUND`."""
        return self.max_error <= ERROR_BOUND


def _sections_sos(name: str, fs: float, lowpass_warp_hz: float | None = None) -> np.ndarray:
    from scipy import signal  # ~1 s: only to design a rate the package does not ship

    rows = []
    for i, (b, a, f_char) in enumerate(analog_sections(name)):
        if i == 1 and lowpass_warp_hz is not None:   # section 1 is the band-limiting low pass
            f_char = lowpass_warp_hz
        z, p, k = signal.tf2zpk(b, a)
        # Pre-warp: a bilinear map at rate fs' = pi f_c / tan(pi f_c / fs)
        # puts the analog frequency f_c exactly at the digital f_c.
        fs_warp = math.pi * f_char / math.tan(math.pi * f_char / fs)
        zd, pd, kd = signal.bilinear_zpk(z, p, k, fs_warp)
        rows.append(signal.zpk2sos(zd, pd, kd))
    sos = np.vstack(rows)
    sos[0, :3] *= parameters(name).k
    return sos


def realisation_error(name: str, sos: np.ndarray, fs: float, n: int = 512) -> float:
    """Largest relative magnitude error of ``sos`` against the analog weighting.

    Evaluated on ``n`` log-spaced frequencies across the weighting's band [-].
    """
    from scipy import signal  # ~1 s: only to design a rate the package does not ship

    lo, hi = parameters(name).band_hz
    f = np.geomspace(lo, hi, n)
    _, hd = signal.sosfreqz(sos, worN=f, fs=fs)
    return float(np.max(np.abs(np.abs(hd) / np.abs(analog_response(name, f)) - 1.0)))


def _scipy_design(name: str, fs: float) -> DigitalWeighting:
    """Weighting ``name`` realised at ``fs`` [Hz] by scipy now (the rate already checked)."""
    from scipy import optimize, signal  # ~1 s: only to design a rate the package does not ship

    p = parameters(name)
    # Pre-warp the low pass where the largest in-band error is smallest,
    # searched from half to twice its corner (and below Nyquist).
    lo_w, hi_w = 0.5 * p.f2, min(2.0 * p.f2, 0.45 * fs)
    best = optimize.minimize_scalar(
        lambda fw: realisation_error(name, _sections_sos(name, fs, fw), fs, n=160),
        bounds=(lo_w, hi_w), method="bounded", options={"xatol": 1e-3 * p.f2})
    warp = float(best.x) if best.fun < realisation_error(name, _sections_sos(name, fs), fs, 160) \
        else p.f2
    sos = _sections_sos(name, fs, warp)
    return DigitalWeighting(name, fs, sos, realisation_error(name, sos, fs), p.band_hz, warp,
                            signal.sosfilt_zi(sos))


def _shipped(name: str, fs: float) -> DigitalWeighting | None:
    """Weighting ``name`` at ``fs`` from :data:`SHIPPED`, or None (another rate, changed parameters, no file)."""
    try:
        entry = _shipped_file()["designs"][repr(float(fs))][name]
        if entry["parameters"] != repr(parameters(name)):
            return None  # the table changed since the file was written: design anew
        sos, zi = np.array(entry["sos"], dtype=float), np.array(entry["zi"], dtype=float)
        if sos.ndim != 2 or sos.shape[1] != 6 or zi.shape != (sos.shape[0], 2):
            return None
        return DigitalWeighting(name, fs, sos, float(entry["max_error"]), parameters(name).band_hz,
                                float(entry["lowpass_warp_hz"]), zi)
    except (KeyError, TypeError, ValueError):
        return None


@functools.lru_cache(maxsize=1)
def _shipped_file() -> dict:
    try:
        return json.loads(SHIPPED.read_text())
    except (OSError, ValueError):
        return {}


def write_shipped_designs(path=SHIPPED, rates_hz=SHIPPED_RATES_HZ):
    """Write scipy's designs of every weighting at ``rates_hz`` as :data:`SHIPPED` reads them.

    Floats are written as their exact repr, so the file holds scipy's
    numbers (sections, steady state, error, warp) bit for bit. Run it after a change of :data:`WEIGHTINGS` or of
    the design (test/test_comfort_filters.py says when).
    """
    designs = {}
    for fs in rates_hz:
        designs[repr(float(fs))] = {
            name: {"parameters": repr(parameters(name)), "sos": d.sos.tolist(), "zi": d.zi.tolist(),
                   "max_error": d.max_error, "lowpass_warp_hz": d.lowpass_warp_hz}
            for name in WEIGHTING_NAMES for d in [_scipy_design(name, float(fs))]}
    text = json.dumps({"schema": "crane_twin.weighting_designs/1", "designs": designs}, indent=1)
    Path(path).write_text(text + "\n")  # a developer's step on a file git keeps: no staging needed
    _shipped_file.cache_clear()


@functools.lru_cache(maxsize=128)
def design(name: str, sample_rate_hz: float) -> DigitalWeighting:
    """Realise weighting ``name`` at ``sample_rate_hz`` [Hz].

    The shipped design where there is one (:data:`SHIPPED_RATES_HZ`),
    otherwise scipy's (imported then).

    Raises
    ------
    SignalError
        For an unknown weighting, a rate whose Nyquist frequency does not
        exceed the band's upper edge, or a rate where the realised error
        exceeds :data:`REFUSE_ERROR`.  Between :data:`ERROR_BOUND` and
        :data:`REFUSE_ERROR` the weighting is returned and its
        ``max_error`` must be reported by the caller.
    """
    p = parameters(name)
    fs = float(sample_rate_hz)
    if not math.isfinite(fs) or fs <= 0.0:
        raise SignalError(f"sample rate must be a positive finite number of Hz, got {sample_rate_hz!r}")
    lo, hi = p.band_hz
    if fs <= 2.0 * hi or fs <= 2.0 * p.f2:
        raise SignalError(
            f"sample rate {fs:g} Hz is too low for weighting {name}: its band reaches {hi:g} Hz "
            f"and its band limit is {p.f2:g} Hz, so the rate must exceed {2 * max(hi, p.f2):g} Hz "
            f"(1000 Hz or more keeps the error within {ERROR_BOUND:.0%})"
        )
    d = _shipped(name, fs) or _scipy_design(name, fs)
    if d.max_error > REFUSE_ERROR:
        raise SignalError(
            f"sample rate {fs:g} Hz is too low for weighting {name}: the digital filter deviates "
            f"{d.max_error:.1%} from the analog response in {lo:g}-{hi:g} Hz (refused above "
            f"{REFUSE_ERROR:.0%}); 1000 Hz or more keeps it within {ERROR_BOUND:.0%}"
        )
    return d


def error_table(rates_hz=(400.0, 500.0, 800.0, 1000.0, 2000.0, 5000.0, 10000.0)) -> dict:
    """Realised magnitude error [%] per weighting and rate; ``None`` where refused."""
    table = {}
    for name in WEIGHTING_NAMES:
        row = {}
        for fs in rates_hz:
            try:
                row[fs] = 100.0 * design(name, float(fs)).max_error
            except SignalError:
                row[fs] = None
        table[name] = row
    return table
