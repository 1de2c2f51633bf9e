"""Comfort evaluation of several locations: streaming evaluator and batch entry point.

:func:`evaluate` is :class:`ComfortEvaluator` fed with the whole record in
large blocks, so batch and streaming share every line of numerics.
"""
from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from crane_twin.comfort import combine, filters
from crane_twin.comfort import weighting as _w
from crane_twin.comfort.guidance import comfort_scale, health_guidance
from crane_twin.comfort.metrics import MetricState
from crane_twin.comfort.presets import AXES, LOCATIONS, SV_LOCATIONS, resolve_presets
from crane_twin.comfort.timebase import check_number, check_samples
from crane_twin.errors import SignalError

SCHEMA = "crane_twin.comfort/1"
#: Block length used by :func:`evaluate` [samples]: large enough to amortise
#: per-call overhead, small enough to keep the working set in cache.
BATCH_BLOCK = 1 << 15
#: ISO 2631-1:1997 6.2.1: above this crest factor the basic RMS method may
#: underestimate; 6.3.3: ratios above which the additional methods are needed.
CREST_LIMIT = 9.0
MTVV_RATIO_LIMIT = 1.5
VDV_RATIO_LIMIT = 1.75
#: Weighted RMS below which an axis is "at rest" [m/s²]: the crane has not moved (a run of
#: 1.5 s gives ~1e-14, numerical noise of the static equilibrium), and ratios of that noise
#: (crest factor, kurtosis, MTVV/RMS) or T15 of it (~1e57 s) would be reported as figures.
#: 1e-6 m/s² is 4 orders below the least perceptible vibration (~0.01 m/s², ISO 2631-1 C.3).
REST_FLOOR = 1e-6
#: The indices an axis at rest reports as null.
REST_NULL = ("crest_factor", "kurtosis", "t15")


def _names(value, what):
    """A tuple of location names; one bare string is one name, not its letters."""
    if value is None:
        return None
    if isinstance(value, str):
        return (value,)
    try:
        names = tuple(value)
    except TypeError:
        raise SignalError(f"{what} must be location names, got {value!r}") from None
    bad = [n for n in names if not isinstance(n, str)]
    if bad:
        raise SignalError(f"{what} must be location names (str), got {bad!r}")
    return names


def _f(x):
    """A JSON-able float: NaN/inf (undefined index) become None."""
    x = float(x)
    return x if math.isfinite(x) else None


class ComfortEvaluator:
    """Streaming comfort evaluation of locations x axes at one sample rate.

    Parameters
    ----------
    sample_rate_hz : float
        Rate of every location's samples [Hz].
    standard : {"iso2631-1", "bs6841"}
        Selects the location presets (weightings and factors).
    locations : iterable of str
        Locations to evaluate (default the four of ``LOCATIONS``).
    presets : dict, optional
        ``{location: {axis: (weighting, factor)}}`` overriding the standard's.
    tau_s : float
        Running-RMS integration time [s] (ISO 2631-1 6.3.1: 1 s).
    daily_exposure_h : float
        Daily exposure duration for the health guidance [h].
    sv_locations : iterable of str
        Locations combined into SV and T15 (eqs. 3.3, 3.4, 4.1); those not
        evaluated are skipped.
    settle_s : float
        The first ``settle_s`` of every location pass through the filters
        but count in no index [s] (default 0: the paper evaluates the whole
        cycle).  Use it to keep a filter start-up transient out of the
        figures of a record that starts mid-vibration.

    Notes
    -----
    Each filter starts in the steady state of its channel's first sample
    (``sosfilt_zi`` times that sample), as if the signal had been constant
    before: a constant offset such as gravity on z then gives no start-up
    transient, and a record starting from rest starts from zero state.
    A record that starts mid-vibration is started with
    :meth:`start_running` instead.
    """

    def __init__(self, sample_rate_hz: float, standard: str = "iso2631-1",
                 locations=LOCATIONS, presets=None, *, tau_s: float = 1.0,
                 daily_exposure_h: float = 8.0, sv_locations=SV_LOCATIONS,
                 settle_s: float = 0.0):
        self.fs = check_number(sample_rate_hz, "sample rate", "Hz")
        self.standard = standard
        self.table = resolve_presets(standard, _names(locations, "locations"), presets)
        self.locations = tuple(self.table)
        self.tau_s = check_number(tau_s, "tau_s", "s")
        self.settle_s = check_number(settle_s, "settle_s", "s", allow_minimum=True)
        self._settle = int(round(self.settle_s * self.fs))
        self.daily_exposure_h = check_number(daily_exposure_h, "daily_exposure_h", "h")
        sv_locations = _names(sv_locations, "sv_locations")
        unknown = [l for l in sv_locations if l not in self.table and l not in LOCATIONS]
        if unknown:
            raise SignalError(f"unknown sv_locations {unknown}; valid: "
                              f"{', '.join(dict.fromkeys(LOCATIONS + self.locations))}")
        self.sv_locations = tuple(l for l in sv_locations if l in self.table)
        # Channel c = 3 * location index + axis index.
        self._chan = [(loc, ax, *self.table[loc][ax]) for loc in self.locations for ax in AXES]
        names = sorted({w for _, _, w, _ in self._chan})
        self._design = {w: _w.design(w, self.fs) for w in names}  # raises for bad rates
        self._zi = {}
        col_of = {}
        for w in names:
            chans = [c for c, (_, _, cw, _) in enumerate(self._chan) if cw == w]
            self._zi[w] = np.zeros((len(chans), self._design[w].sos.shape[0], 2))
            col_of.update({c: i for i, c in enumerate(chans)})
        self._zi_unit = {w: d.zi for w, d in self._design.items()}
        # Columns whose start state start_running() set (the rest start from their first sample).
        self._primed_cols = {w: np.zeros(z.shape[0], dtype=bool) for w, z in self._zi.items()}
        #: Per location, the seconds of record start_running() modelled the past on (absent: at rest).
        self.running_start_s = {}

        def groups(channels):
            out = []
            for w in names:
                pos = [i for i, c in enumerate(channels) if self._chan[c][2] == w]
                if pos:
                    out.append((w, np.array(pos), np.array([col_of[channels[i]] for i in pos])))
            return out

        self._loc_index = {loc: i for i, loc in enumerate(self.locations)}
        self._loc_groups = {loc: groups(list(range(3 * i, 3 * i + 3)))
                            for loc, i in self._loc_index.items()}
        self._all_groups = groups(list(range(3 * len(self.locations))))
        # Samples received per location, and those counted in the indices (past settle_s).
        self._received = dict.fromkeys(self.locations, 0)
        self._count = dict.fromkeys(self.locations, 0)
        self.state = MetricState(3 * len(self.locations), self.fs, self.tau_s)

    # ----------------------------------------------------------------- input
    def _check_location(self, location):
        if location not in self._loc_index:
            raise SignalError(f"unknown location {location!r}; this evaluator has "
                              f"{', '.join(self.locations)}")

    def _filter(self, x, groups, fresh):
        """Weight channel-major samples ``x`` (c, n) group by group."""
        y = np.empty_like(x)
        for w, pos, cols in groups:
            zi = self._zi[w]                     # (channels, sections, 2)
            if fresh:
                start = x[pos, 0][:, None, None] * self._zi_unit[w][None]
                zi[cols] = np.where(self._primed_cols[w][cols][:, None, None], zi[cols], start)
            y[pos], zi[cols] = filters.sosfilt(self._design[w].sos, x[pos], zi[cols])
        return y

    def start_running(self, samples_by_location: dict) -> dict:
        """Start these locations' filters as if their signals had been running before.

        For records that begin mid-vibration (a measured seat, a foreign
        bag): each filter first runs through a virtual past, the record's
        first seconds modelled as autoregressive and predicted backwards
        (:mod:`crane_twin.comfort.warmstart`), so that the filters add no
        start-up transient to the peak-based indices. Call it before the
        first :meth:`update` of those locations, with at least the record's
        first seconds (more is ignored); the samples are then fed as usual.

        Returns
        -------
        dict
            ``{location: seconds of the record the virtual past was modelled on}``.
        """
        # Here, not at the top: warmstart imports scipy.signal (~1 s of a fresh process), which only
        # records that begin mid-vibration (foreign ones) need; our runs and the comfort node do not.
        from crane_twin.comfort.warmstart import running_states

        for loc, samples in samples_by_location.items():
            self._check_location(loc)
            if self._received[loc]:
                raise SignalError(f"start_running({loc!r}) must come before the location's first samples")
            x = check_samples(samples, loc, 0)
            if x.shape[0] == 0:
                continue
            used = 0
            for w, pos, cols in self._loc_groups[loc]:
                zi, n = running_states(self._design[w].sos, x[:, pos])
                self._zi[w][cols] = zi
                self._primed_cols[w][cols] = True
                used = max(used, n)
            self.running_start_s[loc] = used / self.fs
        return dict(self.running_start_s)

    def update(self, location: str, samples) -> np.ndarray:
        """Add samples of one location.

        Parameters
        ----------
        location : str
        samples : array_like (n, 3)
            Unweighted accelerations x, y, z [m/s²], any n >= 0.

        Returns
        -------
        ndarray (n, 3)
            The frequency-weighted accelerations [m/s²] (factors not applied).
        """
        self._check_location(location)
        x = check_samples(samples, location, self._received[location])
        if x.shape[0] == 0:
            return x
        i = self._loc_index[location]
        y = self._filter(np.ascontiguousarray(x.T), self._loc_groups[location],
                         self._received[location] == 0)
        self._accumulate(y, slice(3 * i, 3 * i + 3), (location,))
        return y.T

    def _accumulate(self, y, idx, locations):
        """Count the block (c, n) in the indices, past the settling samples."""
        n = y.shape[1]
        skip = min(n, max(0, self._settle - self._received[locations[0]]))
        if skip < n:
            self.state.update(y[:, skip:] if skip else y, idx)
        for loc in locations:
            self._received[loc] += n
            self._count[loc] += n - skip

    def update_all(self, samples_by_location: dict) -> dict:
        """Add a block for several locations at once.

        When every location is given, all have the same number of samples so
        far and in the block, the 12 channels are processed as one array
        (the fast path of the online node); otherwise location by location.

        Returns
        -------
        dict
            ``{location: weighted (n, 3) [m/s²]}``.
        """
        if not isinstance(samples_by_location, Mapping):
            raise SignalError("update_all takes a {location: (n, 3) array} mapping, got "
                              f"{type(samples_by_location).__name__}")
        xs = {}
        for loc, s in samples_by_location.items():
            self._check_location(loc)
            xs[loc] = check_samples(s, loc, self._received[loc])
        lengths = {x.shape[0] for x in xs.values()}
        counts = {self._received[loc] for loc in xs}
        if set(xs) == set(self.locations) and len(lengths) == 1 and len(counts) == 1:
            n = lengths.pop()
            if n == 0:
                return xs
            # Channel-major (12, n): sosfilt, reductions and cumsums all run
            # along contiguous rows.
            x = np.concatenate([xs[loc].T for loc in self.locations], axis=0)
            y = self._filter(x, self._all_groups, counts.pop() == 0)
            self._accumulate(y, slice(None), self.locations)
            return {loc: y[3 * i:3 * i + 3].T for loc, i in self._loc_index.items()}
        return {loc: self.update(loc, x) for loc, x in xs.items()}

    # ---------------------------------------------------------------- output
    def sample_counts(self) -> dict:
        """Samples received so far per location (settling samples included)."""
        return dict(self._received)

    def running(self) -> dict:
        """Current running RMS (both integrations), MTVV, VDV and RMS so far.

        Returns
        -------
        dict
            ``{location: {"time_s": t, "x"|"y"|"z": {"running_rms",
            "running_rms_exponential", "mtvv", "mtvv_exponential", "vdv",
            "rms"}, "pv_rms", "pv_vdv"}}`` [m/s², m/s^1.75]; zeros before
            the first sample. PV uses the location's factors (eqs. 3.1, 3.2),
            so that a live display needs no arithmetic of its own.
        """
        st = self.state
        out = {}
        for loc, i in self._loc_index.items():
            n = self._count[loc]
            entry = {"time_s": self._received[loc] / self.fs}
            for k, ax in enumerate(AXES):
                c = 3 * i + k
                entry[ax] = {
                    "running_rms": float(st.run_lin[c]),
                    "running_rms_exponential": float(st.run_exp[c]),
                    "mtvv": float(st.mtvv_lin[c]),
                    "mtvv_exponential": float(st.mtvv_exp[c]),
                    "vdv": float((st.s4[c] / self.fs) ** 0.25),
                    "rms": float(math.sqrt(st.s2[c] / n)) if n else 0.0,
                }
            factors = {ax: self.table[loc][ax][1] for ax in AXES}
            entry["pv_rms"] = combine.pv_rms({ax: entry[ax]["rms"] for ax in AXES}, factors)
            entry["pv_vdv"] = combine.pv_vdv({ax: entry[ax]["vdv"] for ax in AXES}, factors)
            out[loc] = entry
        return out

    def report(self) -> dict:
        """The full set of indices, in the schema of ``report.json`` (docs/contracts.md).

        Raises
        ------
        SignalError
            If a location has no samples or less than one running-RMS
            integration time ``tau_s`` of them.
        """
        for loc, n in self._count.items():
            if n < self.state.window:
                raise SignalError(
                    f"record too short at {loc}: {n} samples ({n / self.fs:.3f} s) at "
                    f"{self.fs:g} Hz; need at least {self.state.window} ({self.tau_s:g} s, one "
                    f"running-RMS integration time)")
        st = self.state
        overflow = ~(np.isfinite(st.s4) & np.isfinite(st.m4))
        if overflow.any():
            loc, ax, _, _ = self._chan[int(np.argmax(overflow))]
            # VDV, RMQ and kurtosis sum y^4: past ~1e77 m/s² that is inf, and
            # every index computed from it would be a silent inf or None.
            raise SignalError(
                f"{loc}.{ax}: the weighted samples are too large for the fourth-power sums "
                f"of VDV, RMQ and kurtosis (they overflow float64 above about 1e77 m/s²); "
                f"check the units of the input, accelerations are expected in m/s²")
        ind = st.indices()
        notes = []
        for w, d in self._design.items():
            if not d.within_bound:
                notes.append(f"warning: weighting {w} at {self.fs:g} Hz deviates up to "
                             f"{100 * d.max_error:.2f} % from the analog response in "
                             f"{d.band_hz[0]:g}-{d.band_hz[1]:g} Hz (bound "
                             f"{100 * _w.ERROR_BOUND:g} %, met at 1000 Hz and above)")
        counts = set(self._count.values())
        if len(counts) > 1:
            notes.append(f"warning: locations have unequal sample counts {self._count}; each "
                         f"location's indices use its own duration, SV and T15 the longest")
        duration = max(self._count.values()) / self.fs
        locs = {}
        resting = []
        for loc, i in self._loc_index.items():
            t_loc = self._count[loc] / self.fs
            entry = {}
            for k, ax in enumerate(AXES):
                c = 3 * i + k
                _, _, wname, factor = self._chan[c]
                axis = {key: _f(arr[c]) for key, arr in ind.items()}
                axis.update(weighting=wname, factor=factor,
                            weighting_error_pct=100.0 * self._design[wname].max_error)
                axis["at_rest"] = bool(ind["rms"][c] < REST_FLOOR)
                if axis["at_rest"]:
                    axis.update(dict.fromkeys(REST_NULL))
                    resting.append(f"{loc}.{ax}")
                else:
                    notes.extend(self._method_notes(loc, ax, ind, c, t_loc))
                entry[ax] = axis
            factors = {ax: entry[ax]["factor"] for ax in AXES}
            entry["pv_rms"] = combine.pv_rms({ax: ind["rms"][3 * i + k] for k, ax in enumerate(AXES)},
                                             factors)
            entry["pv_vdv"] = combine.pv_vdv({ax: ind["vdv"][3 * i + k] for k, ax in enumerate(AXES)},
                                             factors)
            entry["at_rest"] = all(entry[ax]["at_rest"] for ax in AXES)
            entry["t15"] = None if entry["at_rest"] else combine.t15(entry["pv_vdv"], t_loc)
            entry["duration_s"] = t_loc
            entry["comfort"] = comfort_scale(None if entry["at_rest"] else entry["pv_rms"])
            entry["comfort_class"] = entry["comfort"]["label"]
            locs[loc] = entry
        out = {
            "schema": SCHEMA,
            "standard": self.standard,
            "sample_rate_hz": self.fs,
            "duration_s": duration,
            "n_samples": dict(self._count),
            "tau_s": self.tau_s,
            "settle_s": self.settle_s,
            "locations": locs,
            "sv_locations": list(self.sv_locations),
        }
        out["at_rest"] = bool(self.sv_locations) and all(locs[l]["at_rest"] for l in self.sv_locations)
        if resting:
            what = ("every SV axis is at rest: sv_rms, sv_vdv, t15 and the comfort class are null too"
                    if out["at_rest"] else "their crest factor, kurtosis, T15 and MTVV/RMS notes are null")
            notes.append(f"at rest (weighted RMS below {REST_FLOOR:g} m/s², the record shows no vibration): "
                         f"{', '.join(resting)}; {what}")
        if out["at_rest"]:
            out.update(sv_rms=None, sv_vdv=None, t15=None, comfort=comfort_scale(None), comfort_class=None)
        elif self.sv_locations:
            sv_rms = combine.sv(locs[l]["pv_rms"] for l in self.sv_locations)
            sv_vdv = combine.sv(locs[l]["pv_vdv"] for l in self.sv_locations)
            out["sv_rms"], out["sv_vdv"] = sv_rms, sv_vdv
            # eq. 4.1: T15 = (15 / sqrt(sum PV_VDV^2))^4 t
            out["t15"] = combine.t15(sv_vdv, duration)
            out["comfort"] = comfort_scale(sv_rms)
            out["comfort_class"] = out["comfort"]["label"]
        else:
            out.update(sv_rms=None, sv_vdv=None, t15=None, comfort=comfort_scale(None),
                       comfort_class=None)
            notes.append("no SV locations evaluated: sv_rms, sv_vdv and t15 are null")
        if "seat" in locs:
            seat = locs["seat"]
            out["health"] = health_guidance({a: seat[a]["rms"] or 0.0 for a in AXES},
                                            {a: seat[a]["vdv"] or 0.0 for a in AXES},
                                            locs["seat"]["duration_s"], self.daily_exposure_h)
            out["health"]["weightings"] = {a: seat[a]["weighting"] for a in AXES}
        else:
            out["health"] = None
            notes.append("no 'seat' location: health guidance not evaluated")
        out["notes"] = notes
        return out

    @staticmethod
    def _method_notes(loc, ax, ind, c, t):
        """ISO 2631-1 6.2.1 / 6.3.3 hints that the RMS alone understates the exposure."""
        notes = []
        rms, cf = ind["rms"][c], ind["crest_factor"][c]
        if rms > 0 and cf > CREST_LIMIT:
            notes.append(f"{loc}.{ax}: crest factor {cf:.1f} > {CREST_LIMIT:g}; ISO 2631-1 "
                         f"6.2.1: the RMS may underestimate, see VDV and MTVV")
        if rms > 0 and ind["mtvv"][c] / rms > MTVV_RATIO_LIMIT:
            notes.append(f"{loc}.{ax}: MTVV/RMS = {ind['mtvv'][c] / rms:.2f} > "
                         f"{MTVV_RATIO_LIMIT:g} (ISO 2631-1 6.3.3, eq. 7)")
        if rms > 0 and ind["vdv"][c] / (rms * t ** 0.25) > VDV_RATIO_LIMIT:
            notes.append(f"{loc}.{ax}: VDV/(RMS T^1/4) = {ind['vdv'][c] / (rms * t ** 0.25):.2f}"
                         f" > {VDV_RATIO_LIMIT:g} (ISO 2631-1 6.3.3, eq. 8)")
        return notes


def evaluate(signals: dict, sample_rate_hz: float, standard: str = "iso2631-1",
             presets=None, **options) -> dict:
    """Batch comfort evaluation: the :class:`ComfortEvaluator` report for whole records.

    Parameters
    ----------
    signals : dict
        ``{location: (N, 3) accelerations x, y, z [m/s²]}``, all of one length
        and rate.
    sample_rate_hz : float
        [Hz]
    standard, presets, **options
        As for :class:`ComfortEvaluator` (``tau_s``, ``daily_exposure_h``,
        ``sv_locations``, ``settle_s``), plus ``running_start=True`` for
        records that begin mid-vibration (:meth:`ComfortEvaluator.start_running`).

    Returns
    -------
    dict
        The report, in the schema of ``report.json`` (:meth:`ComfortEvaluator.report`).
    """
    if not isinstance(signals, Mapping) or not signals:
        raise SignalError("signals must be a non-empty {location: (N, 3) array} mapping, got "
                          f"{type(signals).__name__}")
    xs = {loc: check_samples(s, loc) for loc, s in signals.items()}
    lengths = {loc: x.shape[0] for loc, x in xs.items()}
    if len(set(lengths.values())) > 1:
        raise SignalError(f"locations have different record lengths {lengths}; "
                          f"evaluate needs one time base")
    running_start = options.pop("running_start", False)
    ev = ComfortEvaluator(sample_rate_hz, standard, tuple(xs), presets, **options)
    if running_start:
        ev.start_running(xs)
    n = next(iter(lengths.values()))
    for start in range(0, n, BATCH_BLOCK):
        ev.update_all({loc: x[start:start + BATCH_BLOCK] for loc, x in xs.items()})
    return ev.report()
