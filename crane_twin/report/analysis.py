"""A bag's acceleration topics -> comfort report dict (no ROS graph needed).

Steps, per location: read the topic's vectors (``crane_twin.bag``), take
the time base (header stamps, or log time where stamps are unusable), rotate
sensor axes to ISO axes, put every location on one uniform time base
(``crane_twin.comfort.regularize``: resampled if irregular, gaps reported),
and evaluate (``crane_twin.comfort.evaluate``). What was done to the data
is kept in the report's ``source`` block, which report.md shows.
"""
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from crane_twin.bag import SUPPORTED_TYPES, open_bag, read_vectors
from crane_twin.bag.cdr import choose_time_base
from crane_twin.errors import BagError, ConfigError, SignalError
from crane_twin.report.instant import recorded_report_instant
from crane_twin.report.mapping import build_channels


@dataclass
class LocationRecord:
    """One location's samples as read from the bag, before regularising.

    Attributes
    ----------
    times_ns : ndarray (N,) int64
        Sample times [ns] (header stamps or log times, see ``time_base``).
    values : ndarray (N, 3)
        Acceleration in ISO axes [m/s²].
    """

    location: str
    topic: str
    type_name: str
    times_ns: np.ndarray
    values: np.ndarray
    time_base: str
    axes: str = ""
    log_ns: np.ndarray | None = None  # (N,) int64 log times [ns], for lost spans


@dataclass
class Analysis:
    """Result of analysing one bag.

    Attributes
    ----------
    report : dict
        report.json content (the comfort layer's dict plus ``source``).
    signals : dict
        ``{location: (N, 3)}`` regularised unweighted acceleration [m/s²].
    sample_rate_hz : float
    warnings : list of str
        Data lost or altered: truncation, resampling, gaps, skipped topics.
    partial : bool
        True when something of the bag could not be read.
    """

    path: str
    report: dict
    signals: dict
    sample_rate_hz: float
    warnings: list = field(default_factory=list)
    partial: bool = False
    weighted: dict | None = None  # {location: (N, 3)} weighted [m/s²], factors not applied
    transforms: object = None  # the bag's TF tree (crane_twin.bag.transforms.TransformTree), if it has one


#: What the commands take as a bag, for the messages of a path that is not one.
BAG_FORMS = "a bare .mcap file or a rosbag2 directory (metadata.yaml beside its .mcap files)"


def open_input(path):
    """``open_bag(path)``; a path that is no bag raises a BagError that says what a bag may be.

    Raises
    ------
    BagError
        The path is missing or not an MCAP bag (the message names the
        problem and the accepted forms, :data:`BAG_FORMS`).
    """
    try:
        return open_bag(path)
    except BagError as error:
        raise BagError(f"{error}; give {BAG_FORMS}") from None


def read_locations(reader, channels):
    """Read every channel's topic; returns (records, notes).

    Default topics absent from the bag are skipped with a note; a topic the
    user named that is absent raises (the message lists the bag's topics).

    Raises
    ------
    BagError
        No channel's topic is in the bag, a named topic is missing, or a
        topic has an unsupported type (the message lists the supported ones).
    """
    topics = reader.topics()
    records, notes = [], []
    skipped, unreadable = [], []
    for channel in channels:
        if channel.topic not in topics:
            if channel.explicit:
                reader.require_topic(channel.topic)  # raises, listing the bag's topics
            skipped.append(channel)
            continue
        vectors = read_vectors(reader, channel.topic)
        if vectors.values.shape[0] == 0:
            notes.append(f"{channel.topic} holds no readable message; {channel.location} skipped")
            unreadable.append(channel.topic)
            continue
        times, base = choose_time_base(vectors.stamps_ns, vectors.log_ns)
        keep, note = distinct_times(times, channel.topic, base)
        if note:
            notes.append(note)
        values = vectors.values[keep] @ channel.rotation.T
        records.append(LocationRecord(channel.location, channel.topic, topics[channel.topic], times[keep], values,
                                      base, channel.axes_text, vectors.log_ns[keep]))
    if not records and unreadable:
        counts = reader.message_counts()
        held = ", ".join(f"{t} ({topics[t]}, {counts.get(t, 0)} messages)" for t in unreadable)
        why = f" ({reader.warnings[-1]})" if reader.warnings else ""
        raise BagError(f"the messages of {held} in {reader.path} could not be decoded{why}; "
                       f"nothing is left to evaluate")
    if not records:
        listing = ", ".join(f"{t} ({ty})" for t, ty in sorted(topics.items())) or "(no topics)"
        wanted = ", ".join(c.topic for c in channels)
        raise BagError(f"none of the acceleration topics {wanted} is in {reader.path}; it has: {listing}. "
                       f"Map topics to locations with --topic LOCATION=TOPIC; supported types: "
                       f"{', '.join(SUPPORTED_TYPES)}")
    if skipped:
        notes.append("no topic for " + ", ".join(f"{c.location} ({c.topic})" for c in skipped)
                     + "; those locations are not in the report")
    return records, notes


def distinct_times(times_ns, topic, base):
    """Which samples to keep so that times strictly increase, and a note if any were dropped.

    Samples come in log-time order, so the time base never decreases
    (header stamps that do are replaced by log time, :func:`choose_time_base`);
    it can repeat, and a rate needs distinct times: of samples with one
    time the first is kept.

    Returns
    -------
    keep : ndarray (N,) bool
    note : str or None
    """
    keep = np.ones(times_ns.size, dtype=bool)
    if times_ns.size > 1:
        keep[1:] = np.diff(times_ns) > 0
    if keep.all():
        return keep, None
    first = int(np.argmin(keep))
    if np.any(np.diff(times_ns) < 0):  # not from a BagReader: times out of order
        bad = int(np.argmax(np.diff(times_ns) < 0)) + 1
        raise SignalError(f"{topic}: sample times ({base}) decrease at message {bad} "
                          f"({times_ns[bad]} ns after {times_ns[bad - 1]} ns)")
    return keep, (f"{topic}: {int((~keep).sum())} message(s) repeat the time ({base}) of the one before, "
                  f"the first at {int(times_ns[first])} ns (message {first}); only the first of each "
                  f"time was kept")


def own_rate(times_ns):
    """A record's own sample rate: the reciprocal of its median interval [Hz]."""
    if times_ns.size < 2:
        raise SignalError(f"record too short: {times_ns.size} sample(s); need at least 2 to find a rate")
    return 1e9 / float(np.median(np.diff(times_ns)))


def find_gaps(seconds, sample_rate_hz):
    """Intervals longer than 1.5 sample periods, as ``[{"t_s", "length_s"}]``
    (``length_s`` is the time missing beyond one period) [s].

    ``sample_rate_hz`` is the record's own rate (:func:`own_rate`), not the
    analysis rate: a 100 Hz record analysed at 1 kHz has no gaps for that.
    """
    step = 1.0 / sample_rate_hz
    dt = np.diff(seconds)
    return [{"t_s": float(seconds[i]), "length_s": float(dt[i] - step)}
            for i in np.flatnonzero(dt > 1.5 * step)]


def common_window(records, regular, fs):
    """Cut the regularised records to the time span they all cover.

    Parameters
    ----------
    records : list of LocationRecord
        For the absolute first sample time of each.
    regular : dict
        ``{location: (N_i, 3)}`` on grids ``t0_i + k / fs``.
    fs : float
        [Hz]

    Returns
    -------
    signals : dict
        ``{location: (N, 3)}``, one length, common start (within half a sample).
    start_s, dropped : float, dict
        Start relative to the earliest record [s]; samples dropped per location.
    """
    t0 = {r.location: int(r.times_ns[0]) for r in records}
    first = min(t0.values())
    latest = max(t0.values())
    skip = {loc: int(round((latest - t0[loc]) * 1e-9 * fs)) for loc in regular}
    n = min(regular[loc].shape[0] - skip[loc] for loc in regular)
    if n <= 0:
        raise SignalError("the acceleration topics do not overlap in time: "
                          + ", ".join(f"{r.location} {r.times_ns[0] * 1e-9:.3f}..{r.times_ns[-1] * 1e-9:.3f} s"
                                      for r in records))
    signals = {loc: v[skip[loc]:skip[loc] + n] for loc, v in regular.items()}
    dropped = {loc: regular[loc].shape[0] - n for loc in regular}
    return signals, (latest - first) * 1e-9, dropped


def time_window(signals, sample_rate_hz, start_s=None, end_s=None):
    """Samples from ``start_s`` to ``end_s`` [s] after the first common sample.

    Sample k (time k / rate) is kept when start_s <= k / rate < end_s.

    Raises
    ------
    ConfigError
        A window that is empty or starts past the record's end.
    """
    n = next(iter(signals.values())).shape[0]
    first = 0 if start_s is None else int(math.ceil(start_s * sample_rate_hz - 1e-9))
    last = n if end_s is None else min(n, int(math.ceil(end_s * sample_rate_hz - 1e-9)))
    if start_s is not None and start_s < 0 or end_s is not None and end_s <= 0 or last - first < 2:
        raise ConfigError(f"time window --start {start_s} --end {end_s} s selects no data of a "
                          f"{n / sample_rate_hz:.3f} s record; give 0 <= start < end <= {n / sample_rate_hz:.3f}")
    return {loc: v[first:last] for loc, v in signals.items()}


def analyze_bag(path, channels=None, standard="iso2631-1", sample_rate_hz=None, max_gap_s=None,
                keep_weighted=True, start_s=None, end_s=None, recorded_end=True):
    """Comfort report of one bag.

    Parameters
    ----------
    path : path-like
        Bare ``.mcap`` or rosbag2 directory (ours or foreign).
    channels : list of Channel or None
        Topic/axis mapping (``crane_twin.report.mapping.build_channels``);
        default: our topics ``/crane/<location>/imu``.
    standard : str
        ``"iso2631-1"`` or ``"bs6841"``.
    sample_rate_hz : float or None
        Common rate to resample to [Hz]; default: the highest of the
        records' own rates.
    max_gap_s : float or None
        Longest gap bridged by interpolation [s] (default: the comfort
        layer's ``MAX_GAP_S``); a longer one raises ``SignalError``.
    keep_weighted : bool
        Keep the weighted signals (for plots).
    start_s, end_s : float or None
        Evaluate only this window [s] after the first sample all locations
        cover (e.g. ``end_s=13`` for the paper's t = 13 s).
    recorded_end : bool
        Without ``end_s``, end where the online comfort node of the run that
        recorded the bag made its report (:mod:`crane_twin.report.instant`;
        samples stamped up to that instant, as the node takes them); bags
        without our metadata are evaluated to their end. False: to the end.

    Returns
    -------
    Analysis
    """
    from crane_twin.comfort.evaluator import BATCH_BLOCK, ComfortEvaluator
    from crane_twin.comfort.timebase import MAX_GAP_S

    max_gap_s = MAX_GAP_S if max_gap_s is None else max_gap_s
    channels = build_channels() if channels is None else channels
    with open_input(path) as reader:
        instant = recorded_report_instant(reader.crane_twin) if recorded_end and end_s is None else None
        records, notes = read_locations(reader, channels)
        bag_warnings = list(reader.warnings)
        # A twin's record (crane-twin run's recorder, or our writer for a case):
        # our metadata record naming the case. Those start at rest.
        own_run = "case" in (reader.crane_twin or {})
        lost = reader.lost_spans
        transforms = read_pose_tree(reader) if keep_weighted else None
    fs = float(sample_rate_hz or max(own_rate(r.times_ns) for r in records))
    warnings = bag_warnings + notes
    window = "options --start/--end" if start_s is not None or end_s is not None else "whole record"
    if instant is not None:
        # The node takes samples stamped up to the instant: to the last grid
        # point at or before it (half a sample of margin against rounding).
        first_ns = max(int(r.times_ns[0]) for r in records)
        end_s = (round(instant.t_s * 1e9) - first_ns) * 1e-9 + 0.5 / fs
        window = f"to t = {instant.t_s:g} s, {instant.reason}"
        last_ns = min(int(r.times_ns[-1]) for r in records)
        if round(instant.t_s * 1e9) > last_ns:
            # A truncated bag: say where the data really end.
            window = (f"to t = {last_ns * 1e-9:.3f} s, the end of the readable record "
                      f"(the report instant t = {instant.t_s:g} s, {instant.reason}, lies beyond it)")
    # A foreign record's real gap longer than max_gap_s is evaluated around, as a lost span is;
    # in a record of ours (which has none) it stays an error: something is wrong with it.
    breaks = lost_breaks(records, lost, None if own_run else max_gap_s)
    origin_ns = max(int(r.times_ns[0]) for r in records)
    for item in breaks:
        if item.lost is None:
            warnings.append(f"gap of {(item.next_ns - item.last_ns) * 1e-9:.4f} s in the data, from "
                            f"t = {(item.last_ns - origin_ns) * 1e-9:.3f} to {(item.next_ns - origin_ns) * 1e-9:.3f} s, "
                            f"longer than max_gap_s = {max_gap_s:g} s and not explained by a damaged part of the "
                            f"file: the record has no samples there; evaluated on either side of it")
    if breaks:
        periods = split_at_breaks(window_records(records, start_s, end_s), breaks)
    else:
        periods = [records]
    evaluator, signal_parts, weighted_blocks, evaluated = None, [], [], []
    resampled, gaps, common_start_s = {}, {}, None
    for number, period in enumerate(periods):
        try:
            signals, start, period_resampled, period_gaps = _regular_period(period, fs, max_gap_s, warnings)
        except SignalError as error:
            if not breaks or "overlap" not in str(error):
                raise
            warnings.append(f"intact period {number + 1} of {len(periods)} "
                            f"({_period_span(period, origin_ns)}) was not evaluated: {error}")
            continue
        if not breaks and (start_s is not None or end_s is not None):
            signals = time_window(signals, fs, start_s, end_s)
        if evaluator is None:
            evaluator = ComfortEvaluator(fs, standard, tuple(signals))
            # Our runs start at rest (and keep the first-sample start, bit for bit);
            # a foreign record, or a window cut from the middle of one, starts
            # mid-vibration: its filters start as if the signal had been running.
            mid_vibration = not own_run or bool(start_s)
            fitted = evaluator.start_running(signals) if mid_vibration else {}
        n = next(iter(signals.values())).shape[0]
        # One evaluator for every period: its sums of squares and fourth powers
        # add over them (RMS by energy, VDV by fourth powers, ISO 2631-1 for an
        # exposure of several periods), and the weighting filters run on from
        # the last sample before a lost span (a fresh start would add a
        # start-up transient to every period).
        for begin in range(0, n, BATCH_BLOCK):
            # The evaluator fed in blocks is exactly crane_twin.comfort.evaluate
            # (and the online node's arithmetic); it also hands back the weighted signals.
            block = evaluator.update_all({loc: v[begin:begin + BATCH_BLOCK] for loc, v in signals.items()})
            if keep_weighted:
                weighted_blocks.append({loc: np.array(w) for loc, w in block.items()})
        common_start_s = start if common_start_s is None else common_start_s
        for loc in signals:
            resampled[loc] = resampled.get(loc, False) or period_resampled[loc]
            gaps.setdefault(loc, []).extend(period_gaps[loc])
        signal_parts.append(signals)
        evaluated.append((_period_span(period, origin_ns), n / fs))
    if evaluator is None:
        raise SignalError("no intact period of the record holds all locations: "
                          + "; ".join(w for w in warnings if w.startswith("intact period")))
    report = evaluator.report()
    locations = tuple(signal_parts[0])
    signals = {loc: np.concatenate([part[loc] for part in signal_parts]) for loc in locations}
    weighted = ({loc: np.concatenate([b[loc] for b in weighted_blocks]) for loc in locations}
                if keep_weighted else None)
    if breaks:
        warnings.append(f"the record was evaluated in {len(evaluated)} intact period(s) "
                        f"({', '.join(f'{span}: {d:.3f} s' for span, d in evaluated)}) joined as ISO 2631-1 "
                        f"combines an exposure of several periods (RMS by energy, VDV by fourth powers, MTVV "
                        f"and peaks by maximum); nothing was interpolated across the lost span(s) or gap(s), which "
                        f"count in no index and not in the duration")
    report["source"] = {
        "bag": str(path),
        "start_s": common_start_s,
        "window_s": [start_s, end_s],
        "window": window,
        "report_instant_s": None if instant is None else instant.t_s,
        "locations": {
            r.location: {
                "topic": r.topic, "type": r.type_name, "messages": int(r.times_ns.size),
                "time_base": r.time_base, "axes": r.axes or "identity",
                "resampled": bool(resampled.get(r.location, False)),
                "gaps": gaps.get(r.location, []),
            }
            for r in records
        },
        "filter_start": _filter_start(fitted),
        "lost": [{"file": str(span.file), "bytes": [span.start_byte, span.end_byte],
                  "log_time_ns": [span.start_ns, span.end_ns], "what": span.what} for span in lost],
        "periods": [{"span": span, "duration_s": d} for span, d in evaluated] if breaks else None,
        "warnings": warnings,
    }
    return Analysis(str(path), report, signals, fs, warnings, partial=bool(bag_warnings or lost or breaks),
                    weighted=weighted, transforms=transforms)


def _regular_period(records, fs, max_gap_s, warnings):
    """Regularise one period's records to ``fs`` and cut them to the span all cover.

    Returns
    -------
    signals, common_start_s, resampled, gaps
        As :func:`common_window`; per location whether it was resampled, and its gaps.
    """
    from crane_twin.comfort.timebase import regularize

    regular, resampled, gaps = {}, {}, {}
    for r in records:
        seconds = (r.times_ns - r.times_ns[0]) * 1e-9
        _fs, values, handling = regularize(seconds, r.values, fs, max_gap_s=max_gap_s)
        regular[r.location] = np.asarray(values, dtype=float)
        resampled[r.location] = regular[r.location].shape[0] != r.values.shape[0] or bool(handling)
        gaps[r.location] = find_gaps(seconds, own_rate(r.times_ns))
        warnings += [f"{r.location} ({r.topic}): {h.removeprefix('warning: ')}" for h in handling]
    signals, common_start_s, dropped = common_window(records, regular, fs)
    if max(dropped.values()) > 1:
        warnings.append(f"records cut to the {next(iter(signals.values())).shape[0] / fs:.3f} s all locations "
                        f"cover (samples dropped: {dropped})")
    return signals, common_start_s, resampled, gaps


@dataclass
class Break:
    """A stretch of the record with no samples, evaluated around: the intact periods on either side.

    Attributes
    ----------
    last_ns, next_ns : int
        Sample times (the records' own time base) of the last sample before it and the first after
        it, over every location.
    lost : LostSpan or None
        The damaged part of the file that explains it; None for a gap in the data itself (a foreign
        record, longer than ``max_gap_s``).
    """

    last_ns: int
    next_ns: int
    lost: object = None


def lost_breaks(records, lost, max_gap_s=None):
    """Where the record is cut into intact periods: its gaps that a lost span explains, and (given
    ``max_gap_s``) its gaps longer than that which nothing explains.

    A gap of a record (samples further apart than ``GAP_FACTOR`` intervals)
    is attributed to a lost span (a damaged chunk or record,
    :attr:`BagReader.lost_spans`) when the span's log times meet the log times
    of the samples on either side of it: the missing samples were in it.
    The cut is in the records' own time base, as rosbag2's log times and the
    header stamps need not agree (a recorder writes a sample after its stamp,
    and chunks overlap in log time). Gaps of several locations that overlap
    are one break. A span at the end (truncation) or one that held none of the
    records' messages is no break.

    Parameters
    ----------
    records : list of LocationRecord
    lost : list of LostSpan
    max_gap_s : float or None
        Also break at gaps longer than this [s] that no lost span explains
        (a foreign record's real gap); None: those stay errors downstream.

    Returns
    -------
    list of Break
        Sorted, not overlapping.
    """
    from crane_twin.comfort.timebase import GAP_FACTOR

    found = []
    for r in records:
        if r.times_ns.size < 2:
            continue
        steps = np.diff(r.times_ns)
        step = float(np.median(steps))
        for i in np.flatnonzero(steps > GAP_FACTOR * step).tolist():
            lo, hi = sorted((int(r.log_ns[i]), int(r.log_ns[i + 1])))
            span = next((s for s in lost if s.start_ns is not None and s.end_ns is not None
                         and s.start_ns <= hi and s.end_ns >= lo), None)
            if span is not None or (max_gap_s is not None and steps[i] > max_gap_s * 1e9):
                found.append(Break(int(r.times_ns[i]), int(r.times_ns[i + 1]), span))
    merged = []
    for item in sorted(found, key=lambda b: b.last_ns):
        if merged and item.last_ns < merged[-1].next_ns:
            top = merged[-1]
            merged[-1] = Break(min(top.last_ns, item.last_ns), max(top.next_ns, item.next_ns), top.lost or item.lost)
        else:
            merged.append(item)
    return merged


def window_records(records, start_s, end_s):
    """Samples from ``start_s`` to ``end_s`` [s] after the first sample all records cover."""
    if start_s is None and end_s is None:
        return records
    first = max(int(r.times_ns[0]) for r in records)
    out = []
    for r in records:
        rel = (r.times_ns - first) * 1e-9
        keep = np.ones(rel.size, dtype=bool)
        if start_s is not None:
            keep &= rel >= start_s - 1e-9
        if end_s is not None:
            keep &= rel < end_s - 1e-9
        out.append(_subset(r, keep))
    if not all(r.times_ns.size >= 2 for r in out):
        raise ConfigError(f"time window --start {start_s} --end {end_s} s selects no data of the record")
    return out


def split_at_breaks(records, breaks):
    """The records cut into periods at the :class:`Break` s (samples inside a break, which some
    location still has, are left out so that every location covers the same periods); periods
    some location has fewer than 2 samples of are left out."""
    periods = []
    edges = [None] + list(breaks) + [None]
    for before, after in itertools.pairwise(edges):
        period = []
        for r in records:
            keep = np.ones(r.times_ns.size, dtype=bool)
            if before is not None:
                keep &= r.times_ns >= before.next_ns
            if after is not None:
                keep &= r.times_ns <= after.last_ns
            period.append(_subset(r, keep))
        if all(r.times_ns.size >= 2 for r in period):
            periods.append(period)
    return periods


def _subset(record, keep):
    return LocationRecord(record.location, record.topic, record.type_name, record.times_ns[keep],
                          record.values[keep], record.time_base, record.axes, record.log_ns[keep])


def _period_span(records, origin_ns):
    """``t = a..b s`` of a period, after ``origin_ns`` (the record's first common sample)."""
    first = max(int(r.times_ns[0]) for r in records)
    last = min(int(r.times_ns[-1]) for r in records)
    return f"t = {(first - origin_ns) * 1e-9:.3f}..{(last - origin_ns) * 1e-9:.3f} s"


def _filter_start(fitted):
    """The report's account of how the weighting filters were started."""
    if not fitted:
        return {"method": "rest", "fit_s": None,
                "description": "from the steady state of each channel's first sample (a record of "
                               "crane-twin run, which starts at rest)"}
    fit = max(fitted.values())
    return {"method": "running", "fit_s": fit,
            "description": f"as if the signal had been running before the record: its first {fit:.2f} s, "
                           f"modelled as autoregressive, predicted backwards and filtered first (no "
                           f"start-up transient in crest factor, MTVV, VDV; crane_twin.comfort.warmstart)"}


def read_pose_tree(reader):
    """The bag's TF tree if it has the crane's moving frames (for pose.png), else None."""
    from crane_twin.bag.transforms import TF_TOPICS, read_transforms
    from crane_twin.report.pose import ARM_FRAMES

    if not any(t in reader.topics() for t in TF_TOPICS):
        return None
    try:
        tree = read_transforms(reader)
    except BagError:
        return None
    if not set(ARM_FRAMES) <= tree.frames or not tree.moving_stamps().size:
        return None
    return tree


def write_analysis(analysis, directory, plots=True, title=None):
    """report.json / .md / .html (and PNG plots unless ``plots`` is False).

    Returns
    -------
    list of Path
        Every file written.
    """
    from crane_twin.report.render import write_report

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    title = title or f"Vibration comfort report: {Path(analysis.path).name}"
    figures = []
    if plots:
        if analysis.weighted is None:
            raise ValueError("plots need the weighted signals: analyze_bag(..., keep_weighted=True)")
        figures = write_plots(analysis, directory)
    paths = [directory / name for _caption, name in figures]
    return paths + write_report(directory, analysis.report, title, figures)


def write_plots(analysis, directory):
    """The PNGs of one analysis; returns ``[(caption, filename)]``."""
    from crane_twin.comfort.weighting import analog_response
    from crane_twin.report import plots

    fs = analysis.sample_rate_hz
    weighted = analysis.weighted
    figures = []
    for loc, raw in analysis.signals.items():
        name = f"time_{loc}.png"
        plots.plot_time_histories(directory / name, loc, fs, raw, weighted[loc])
        figures.append((f"{loc}: unweighted and weighted time histories", name))
        name = f"spectrum_{loc}.png"
        plots.plot_spectra(directory / name, loc, fs, raw, weighted[loc])
        figures.append((f"{loc}: amplitude spectra", name))
    used = sorted({analysis.report["locations"][loc][axis]["weighting"]
                   for loc in analysis.signals for axis in "xyz"})
    f = np.geomspace(0.1, 400.0, 400)
    plots.plot_weightings(directory / "weightings.png", {w: (f, np.abs(analog_response(w, f))) for w in used})
    figures.append(("frequency weightings used", "weightings.png"))
    plots.plot_indices(directory / "indices.png", analysis.report)
    figures.append(("PV, SV and T15 (paper Fig. 11 for this record)", "indices.png"))
    if analysis.transforms is not None:
        from crane_twin.report.pose import plot_pose
        stamps = analysis.transforms.moving_stamps()
        drawn = plot_pose(directory / "pose.png", analysis.transforms, int(stamps[0]), int(stamps[-1]))
        figures.append((f"crane pose from /tf at t = {', '.join(f'{t:g}' for t in drawn)} s, side and top "
                        "view (paper Fig. 3)", "pose.png"))
    return figures


__all__ = ["Analysis", "BAG_FORMS", "analyze_bag", "open_input", "choose_time_base", "common_window",
           "Break", "distinct_times", "find_gaps", "lost_breaks", "own_rate", "read_locations", "split_at_breaks",
           "window_records", "write_analysis"]
