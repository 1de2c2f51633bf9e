"""PNG plots of a comfort report, drawn with matplotlib's Agg renderer.

Figures are built with ``matplotlib.figure.Figure`` (no pyplot, no global
backend state), so plotting works headless and from worker processes.
Every function takes plain arrays and writes one PNG.
"""
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import ScalarFormatter

from crane_twin.report.paper import AXES, TABLE_LOCATION_TITLES

_DPI = 100
_RAW_COLOR = "0.6"
_WEIGHTED_COLOR = "tab:blue"


def save_figure(fig, path, **options):
    """``fig.savefig(path, **options)`` with tick labels as plain numbers: matplotlib's offset
    labels ("1e-5+9.81") would sit over the axes' titles, and read as part of them."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            formatter = axis.get_major_formatter()
            if isinstance(formatter, ScalarFormatter):
                formatter.set_useOffset(False)
    fig.savefig(path, **options)


def _title(location):
    return TABLE_LOCATION_TITLES.get(location, location)


def plot_time_histories(path, location, sample_rate_hz, raw, weighted):
    """Unweighted and weighted acceleration against time, one panel per axis.

    Parameters
    ----------
    path : path-like
        PNG to write.
    location : str
    sample_rate_hz : float
        [Hz] of both signals.
    raw, weighted : ndarray (N, 3)
        Acceleration in ISO axes x, y, z [m/s²], unweighted and weighted.
    """
    t = np.arange(raw.shape[0]) / sample_rate_hz
    fig = Figure(figsize=(9, 6.5), dpi=_DPI, layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(t, raw[:, i], color=_RAW_COLOR, lw=0.6, label="unweighted")
        ax.plot(t, weighted[:, i], color=_WEIGHTED_COLOR, lw=0.6, label="weighted")
        ax.set_ylabel(f"a_{AXES[i]} [m/s²]")
        ax.grid(True, lw=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{_title(location)}: acceleration time histories")
    save_figure(fig, path)


def amplitude_spectrum(signal, sample_rate_hz):
    """One-sided amplitude spectrum (rectangular window, amplitude 2|X|/N).

    A sinusoid of amplitude A on an FFT bin shows as a line of height A,
    the scale of the paper's frequency plots.

    Returns
    -------
    f : ndarray [Hz]
    amplitude : ndarray, same unit as ``signal``
    """
    n = signal.shape[0]
    amplitude = 2.0 * np.abs(np.fft.rfft(signal, axis=0)) / max(n, 1)
    amplitude[0] /= 2.0  # the mean is not doubled
    return np.fft.rfftfreq(n, 1.0 / sample_rate_hz), amplitude


def plot_spectra(path, location, sample_rate_hz, raw, weighted, f_max_hz=80.0):
    """Amplitude spectra of unweighted and weighted acceleration per axis,
    from the first non-zero bin up to ``f_max_hz`` [Hz] (the weightings'
    band, as the paper's Figs. 7-10), on a logarithmic frequency axis: crane
    content sits at 0.1-5 Hz, shocks reach tens of Hz."""
    f, raw_amp = amplitude_spectrum(raw, sample_rate_hz)
    _, w_amp = amplitude_spectrum(weighted, sample_rate_hz)
    keep = (f > 0) & (f <= min(f_max_hz, sample_rate_hz / 2))
    fig = Figure(figsize=(9, 6.5), dpi=_DPI, layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    for i, ax in enumerate(axes):
        ax.semilogx(f[keep], raw_amp[keep, i], color=_RAW_COLOR, lw=0.7, label="unweighted")
        ax.semilogx(f[keep], w_amp[keep, i], color=_WEIGHTED_COLOR, lw=0.7, label="weighted")
        ax.set_ylabel(f"|a_{AXES[i]}| [m/s²]")
        ax.grid(True, which="both", lw=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("frequency [Hz]")
    fig.suptitle(f"{_title(location)}: amplitude spectra")
    save_figure(fig, path)


def plot_weightings(path, curves):
    """Magnitude of each frequency weighting used, log-log.

    Parameters
    ----------
    curves : dict
        ``{label: (f [Hz], |W(f)| [-])}``.
    """
    fig = Figure(figsize=(8, 5), dpi=_DPI, layout="constrained")
    ax = fig.subplots()
    for label, (f, magnitude) in curves.items():
        ax.loglog(f, magnitude, label=label)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|W(f)| [-]")
    ax.set_ylim(1e-3, 2)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    fig.suptitle("frequency weightings used")
    save_figure(fig, path)


def plot_indices(path, report):
    """PV_RMS / PV_VDV per location with SV_RMS / SV_VDV, and T15, as bars
    (the paper's Fig. 11 for one record)."""
    locations = [loc for loc in report["locations"]]
    pv_rms = [report["locations"][loc].get("pv_rms") or 0.0 for loc in locations]
    pv_vdv = [report["locations"][loc].get("pv_vdv") or 0.0 for loc in locations]
    labels = [_title(loc) for loc in locations] + ["SV (seat)"]
    pv_rms.append(report.get("sv_rms") or 0.0)
    pv_vdv.append(report.get("sv_vdv") or 0.0)
    fig = Figure(figsize=(10, 4.5), dpi=_DPI, layout="constrained")
    left, right = fig.subplots(1, 2, width_ratios=(3, 1))
    x = np.arange(len(labels))
    left.bar(x - 0.2, pv_rms, 0.4, label="PV_RMS / SV_RMS [m/s²]")
    left.bar(x + 0.2, pv_vdv, 0.4, label="PV_VDV / SV_VDV [m/s^1.75]")
    left.set_xticks(x, labels)
    left.legend(fontsize=8)
    left.grid(True, axis="y", lw=0.3)
    t15 = report.get("t15")
    hours = float(t15) / 3600 if t15 is not None and np.isfinite(t15) else 0.0
    right.bar([0], [hours], 0.5, color="tab:red")
    right.set_xticks([0], ["T15"])
    right.set_ylabel("T15 [h]")
    right.grid(True, axis="y", lw=0.3)
    fig.suptitle("point and seat values; time to VDV = 15 m/s^1.75")
    save_figure(fig, path)


def plot_study(path, names, sv_rms, sv_vdv, t15_s):
    """SV_RMS, SV_VDV and T15 across the cases of a study (the paper's Fig. 11).

    Parameters
    ----------
    names : list of str
        Case names, one bar group each.
    sv_rms, sv_vdv, t15_s : list of float or None
        [m/s²], [m/s^1.75], [s]; ``None`` for a failed case (no bar).
    """
    def clean(values, scale=1.0):
        return [np.nan if v is None or not np.isfinite(v) else v / scale for v in values]

    fig = Figure(figsize=(max(8, 0.55 * len(names) + 3), 7), dpi=_DPI, layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    x = np.arange(len(names))
    top.bar(x - 0.2, clean(sv_rms), 0.4, label="SV_RMS [m/s²]")
    top.bar(x + 0.2, clean(sv_vdv), 0.4, label="SV_VDV [m/s^1.75]")
    top.legend(fontsize=8)
    top.grid(True, axis="y", lw=0.3)
    bottom.bar(x, clean(t15_s, 3600.0), 0.6, color="tab:red")
    bottom.set_yscale("log")
    bottom.set_ylabel("T15 [h]")
    bottom.grid(True, axis="y", which="both", lw=0.3)
    bottom.set_xticks(x, names, rotation=60, ha="right", fontsize=8)
    fig.suptitle("SV_RMS, SV_VDV and T15 across load cases (paper Fig. 11)")
    save_figure(fig, path)


def _load_panels(keys, units):
    """Panels of a topic's load signals: one per unit (forces, moments, ...), keys in order."""
    panels = {}
    for key in keys:
        panels.setdefault(units[key], []).append(key)
    return list(panels.items())


def plot_load_histories(path, topic, signals):
    """Time histories of one topic's load signals, one panel per unit.

    Parameters
    ----------
    path : path-like
        PNG to write.
    topic : str
    signals : sequence of LoadSignal
        The topic's signals (``time_s`` [s], ``values`` in ``unit``).
    """
    by_key = {s.key: s for s in signals}
    panels = _load_panels(list(by_key), {k: s.unit for k, s in by_key.items()})
    fig = Figure(figsize=(9, 2.2 + 2.3 * len(panels)), dpi=_DPI, layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True))
    for ax, (unit, keys) in zip(axes, panels):
        for key in keys:
            ax.plot(by_key[key].time_s, by_key[key].values, lw=0.7, label=by_key[key].field)
        ax.set_ylabel(f"[{unit}]" if unit else "[as recorded]")
        ax.grid(True, lw=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=4)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{topic}: load time histories")
    save_figure(fig, path)


def plot_load_spectra(path, topic, entries):
    """Load spectra (cycles per range bin, log scale) of one topic's signals, one panel per unit.

    Parameters
    ----------
    path : path-like
    topic : str
    entries : {key: fatigue.json signal entry}
    """
    panels = _load_panels(list(entries), {k: e["unit"] for k, e in entries.items()})
    fig = Figure(figsize=(9, 2.2 + 2.3 * len(panels)), dpi=_DPI, layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(panels), 1))
    for ax, (unit, keys) in zip(axes, panels):
        for key in keys:
            edges = np.asarray(entries[key]["spectrum"]["range_edges"])
            cycles = np.asarray(entries[key]["spectrum"]["cycles"])
            ax.stairs(np.where(cycles > 0, cycles, np.nan), edges, label=entries[key]["field"] or key, lw=1.0)
        ax.set_yscale("log")
        ax.set_xlabel(f"range [{unit}]" if unit else "range [as recorded]")
        ax.set_ylabel("cycles")
        ax.grid(True, which="both", lw=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=4)
    fig.suptitle(f"{topic}: load spectra (rainflow, ASTM E1049-85)")
    save_figure(fig, path)
