"""The paper's printed Tables 6-8 as data, and its claims as checks.

The source is the paper in ``/work/shared/seed`` (section 4.2). Its tables
have four column groups, mapped here to our locations: "rigid seat" ->
``seat_mount``, "flexible seat" -> ``seat``, "back" -> ``backrest``,
"feet" -> ``feet``. Per-axis values are *unfactored* weighted figures; the
PV and SV rows include the multiplying factors (checked: Table 8 feet
PV_RMS = sqrt((0.25*5.11)^2 + (0.25*3.10)^2 + (0.4*1.38)^2) = 1.59).

Table 6 is captioned "D2-F2-d0-E", a case name that does not exist (there is
no D2); the text says the table is case D1-F2-d0-E, which is what we use.
Table 7's crest-factor row is printed with only four of twelve values (rigid
seat x, y and feet y, z); the missing cells are ``None``.
"""
from dataclasses import dataclass

from crane_twin.constants import LOCATIONS

# Our location names in the column order of the paper's tables.
TABLE_LOCATIONS = LOCATIONS
TABLE_LOCATION_TITLES = {
    "seat_mount": "rigid seat",
    "seat": "flexible seat",
    "backrest": "back",
    "feet": "feet",
}
AXES = ("x", "y", "z")
# Per-axis rows of the tables, as report.json index names, in printed order.
AXIS_ROWS = (("rms", "RMS"), ("rmq", "RMQ"), ("vdv", "VDV"), ("kurtosis", "K"), ("crest_factor", "C_f"))
LOCATION_ROWS = (("pv_rms", "PV_RMS"), ("pv_vdv", "PV_VDV"))

# ISO 2631-1:1997 Annex C: "less than 0.315 m/s²: not uncomfortable".
NOT_UNCOMFORTABLE_BELOW = 0.315


def _table(rms, pv_rms, sv_rms, rmq, vdv, pv_vdv, kurtosis, crest_factor):
    """Build ``{location: {axis: {index: value}, "pv_rms", "pv_vdv"}, "sv_rms"}``
    from the printed rows (12 per-axis values, 4 per-location values)."""
    rows = {"rms": rms, "rmq": rmq, "vdv": vdv, "kurtosis": kurtosis, "crest_factor": crest_factor}
    table = {"locations": {}, "sv_rms": sv_rms}
    for i, loc in enumerate(TABLE_LOCATIONS):
        entry = {axis: {name: values[3 * i + j] for name, values in rows.items()} for j, axis in enumerate(AXES)}
        entry["pv_rms"] = pv_rms[i]
        entry["pv_vdv"] = pv_vdv[i]
        table["locations"][loc] = entry
    return table


_ = None  # a cell the paper leaves blank

#: The paper's Tables 6-8, keyed by our case name; units m/s² (RMS, RMQ),
#: m/s^1.75 (VDV), dimensionless (K, C_f).
PAPER_TABLES = {
    "D1-F2-d0-E": dict(
        number=6,
        caption="Table 6 (printed as 'D2-F2-d0-E'; the text says D1-F2-d0-E)",
        **_table(
            rms=(0.01, 0.00, 0.00, 0.06, 0.21, 0.00, 0.07, 0.22, 0.00, 0.01, 0.00, 0.00),
            pv_rms=(0.01, 0.22, 0.12, 0.00),
            sv_rms=0.25,
            rmq=(0.01, 0.00, 0.01, 0.10, 0.32, 0.01, 0.10, 0.33, 0.01, 0.03, 0.01, 0.01),
            vdv=(0.02, 0.00, 0.01, 0.19, 0.61, 0.01, 0.20, 0.63, 0.01, 0.05, 0.01, 0.02),
            pv_vdv=(0.02, 0.61, 0.63, 0.05),
            kurtosis=(20.51, 12.68, 62.06, 5.44, 5.21, 20.25, 5.44, 5.03, 5.68, 54.81, 24.95, 68.61),
            crest_factor=(6.90, 5.32, 11.66, 3.21, 3.28, 6.99, 3.20, 3.18, 3.09, 10.64, 8.37, 11.17),
        ),
    ),
    "D1-F1-d0-F": dict(
        number=7,
        caption="Table 7 (crest factor row printed incomplete)",
        **_table(
            rms=(0.19, 0.04, 0.19, 0.13, 0.24, 0.06, 0.16, 0.25, 0.03, 0.50, 0.09, 0.15),
            pv_rms=(0.27, 0.28, 0.18, 0.14),
            sv_rms=0.36,
            rmq=(0.38, 0.09, 0.47, 0.23, 0.36, 0.10, 0.30, 0.37, 0.06, 1.21, 0.19, 0.35),
            vdv=(0.72, 0.17, 0.89, 0.44, 0.68, 0.20, 0.56, 0.70, 0.11, 2.30, 0.36, 0.66),
            pv_vdv=(0.97, 0.71, 0.48, 0.58),
            kurtosis=(13.90, 20.27, 37.11, 10.39, 4.95, 9.98, 11.23, 4.75, 13.14, 34.62, 22.47, 31.63),
            crest_factor=(6.06, 7.10, _, _, _, _, _, _, _, _, 7.72, 9.90),
        ),
    ),
    "D1-F2-d20-F": dict(
        number=8,
        caption="Table 8",
        **_table(
            rms=(1.04, 0.73, 2.01, 0.13, 0.24, 0.07, 0.17, 0.25, 0.04, 5.11, 3.10, 1.38),
            pv_rms=(2.38, 0.28, 0.18, 1.59),
            sv_rms=1.63,
            rmq=(1.67, 1.07, 2.45, 0.24, 0.37, 0.15, 0.31, 0.37, 0.07, 6.53, 2.28, 1.64),
            vdv=(3.18, 2.04, 4.65, 0.45, 0.69, 0.29, 0.59, 0.71, 0.13, 12.39, 4.33, 3.11),
            pv_vdv=(4.92, 0.73, 0.51, 3.13),
            kurtosis=(29.38, 29.10, 53.16, 11.69, 4.88, 9.10, 12.21, 4.69, 8.28, 64.23, 65.46, 44.08),
            crest_factor=(8.91, 8.56, 11.87, 5.10, 3.36, 4.59, 5.47, 3.20, 4.30, 13.02, 12.46, 11.09),
        ),
    ),
}
del _


def table_value(table, location, index, axis=None):
    """One cell of a table in our report layout (paper table or report dict).

    Parameters
    ----------
    table : dict
        A ``PAPER_TABLES`` entry or a report dict (report.json schema).
    location : str
        One of ``TABLE_LOCATIONS``.
    index : str
        A per-axis index (``rms``, ``vdv``, ...) or ``pv_rms`` / ``pv_vdv``.
    axis : str or None
        ``x``, ``y`` or ``z`` for per-axis indices, ``None`` for PV rows.

    Returns
    -------
    float or None
        ``None`` where the cell is blank or the location is absent.
    """
    entry = table.get("locations", {}).get(location)
    if entry is None:
        return None
    value = entry.get(index) if axis is None else entry.get(axis, {}).get(index)
    return None if value is None else float(value)


@dataclass(frozen=True)
class CellComparison:
    """Our figure beside the paper's for one cell of Tables 6-8."""

    case: str
    location: str
    axis: str | None
    index: str
    ours: float | None
    paper: float | None

    @property
    def ratio(self):
        """ours / paper, or ``None`` when either is missing or the paper prints 0.00."""
        if self.ours is None or self.paper is None or self.paper == 0.0:
            return None
        return self.ours / self.paper


def compare_table(case, report):
    """Every cell of the paper's table for ``case`` beside our report's value.

    Parameters
    ----------
    case : str
        A key of ``PAPER_TABLES``.
    report : dict
        Our report dict for the same case (report.json schema).

    Returns
    -------
    list of CellComparison
        In the paper's row order; SV_RMS last (location ``"all"``).
    """
    paper = PAPER_TABLES[case]
    cells = []
    for index, _title in AXIS_ROWS:
        for loc in TABLE_LOCATIONS:
            for axis in AXES:
                cells.append(CellComparison(case, loc, axis, index, table_value(report, loc, index, axis),
                                            table_value(paper, loc, index, axis)))
    for index, _title in LOCATION_ROWS:
        for loc in TABLE_LOCATIONS:
            cells.append(CellComparison(case, loc, None, index, table_value(report, loc, index),
                                        table_value(paper, loc, index)))
    ours_sv = report.get("sv_rms")
    cells.append(CellComparison(case, "all", None, "sv_rms", None if ours_sv is None else float(ours_sv),
                                paper["sv_rms"]))
    return cells


@dataclass(frozen=True)
class ClaimCheck:
    """The outcome of checking one of the paper's statements on our study.

    ``status`` is ``"agrees"``, ``"differs"`` or ``"not evaluated"`` (a case
    the check needs was not run or failed); ``detail`` gives the numbers.
    """

    claim: str
    status: str
    detail: str


def _sv(reports, case):
    report = reports.get(case)
    return None if report is None or report.get("sv_rms") is None else float(report["sv_rms"])


def _missing(claim, needed, reports):
    absent = [c for c in needed if reports.get(c) is None]
    if absent:
        return ClaimCheck(claim, "not evaluated", f"needs case(s) {', '.join(absent)}, not in this study's results")
    resting = [c for c in needed if reports[c].get("at_rest")]
    if resting:
        return ClaimCheck(claim, "not evaluated", f"case(s) {', '.join(resting)} at rest: the record ends before "
                                                  f"the crane moves (no SV_RMS)")
    return None


def check_offset_effect(reports):
    """Set-2 friction, d = 20 cm: far worse than d = 0 ("double SV_RMS").

    Agrees when our SV_RMS of D1-F2-d20-F is at least 1.5 times that of
    D1-F2-d0-F (the paper says it doubles) and T15 is shorter.
    """
    claim = "Set-2 with d = 20 cm far worse than d = 0 (paper: SV_RMS doubles, T15 down to minutes)"
    needed = ("D1-F2-d20-F", "D1-F2-d0-F")
    missing = _missing(claim, needed, reports)
    if missing:
        return missing
    sv20, sv0 = _sv(reports, needed[0]), _sv(reports, needed[1])
    t20, t0 = reports[needed[0]].get("t15"), reports[needed[1]].get("t15")
    ratio = sv20 / sv0 if sv0 else float("inf")
    agrees = ratio >= 1.5 and (t20 is None or t0 is None or t20 < t0)
    detail = (f"SV_RMS d20 = {sv20:.3g} m/s², d0 = {sv0:.3g} m/s², ratio {ratio:.2f} (paper ≈ 2); "
              f"T15 d20 = {_fmt_time(t20)}, d0 = {_fmt_time(t0)}")
    return ClaimCheck(claim, "agrees" if agrees else "differs", detail)


def check_seat_isolation(reports, case="D1-F2-d20-F"):
    """The seat suspension removes most of the rigid-seat RMS.

    Paper, Table 8: PV_RMS 2.38 m/s² on the rigid seat, 0.28 m/s² on the
    flexible seat (88 % removed). Agrees when ours removes more than half.
    """
    claim = f"seat suspension removes most of the rigid-seat RMS ({case}; paper: 2.38 -> 0.28 m/s², 88 %)"
    missing = _missing(claim, (case,), reports)
    if missing:
        return missing
    rigid = table_value(reports[case], "seat_mount", "pv_rms")
    flexible = table_value(reports[case], "seat", "pv_rms")
    if rigid is None or flexible is None:
        return ClaimCheck(claim, "not evaluated", "the report lacks seat_mount or seat PV_RMS")
    removed = 1.0 - flexible / rigid if rigid > 0 else 0.0
    detail = f"PV_RMS rigid seat {rigid:.3g} m/s², flexible seat {flexible:.3g} m/s², {100 * removed:.0f} % removed"
    return ClaimCheck(claim, "agrees" if removed > 0.5 else "differs", detail)


def check_empty_not_uncomfortable(reports):
    """The empty crane is "not uncomfortable": SV_RMS < 0.315 m/s² for every
    empty (``-E``) case of the study (paper: 0.25 m/s², both friction sets)."""
    claim = "empty crane 'not uncomfortable' (paper: SV_RMS = 0.25 m/s² with either friction set)"
    empty = {c: _sv(reports, c) for c in sorted(reports) if c.endswith("-E") and _sv(reports, c) is not None}
    if not empty:
        return ClaimCheck(claim, "not evaluated", "no empty-crane (-E) case with an SV_RMS in this study's results "
                                                  "(none ran, or each is at rest)")
    worst_case = max(empty, key=lambda c: empty[c])
    worst = empty[worst_case]
    friction = ""
    if _sv(reports, "D1-F1-d0-E") is not None and _sv(reports, "D1-F2-d0-E") is not None:
        a, b = _sv(reports, "D1-F1-d0-E"), _sv(reports, "D1-F2-d0-E")
        friction = f"; D1-F1-d0-E {a:.3g} vs D1-F2-d0-E {b:.3g} m/s² (paper: friction does not matter)"
    detail = (f"{len(empty)} empty case(s), largest SV_RMS {worst:.3g} m/s² ({worst_case}); "
              f"'not uncomfortable' below {NOT_UNCOMFORTABLE_BELOW} m/s²{friction}")
    return ClaimCheck(claim, "agrees" if worst < NOT_UNCOMFORTABLE_BELOW else "differs", detail)


def check_claims(reports):
    """All of the paper's checked statements on ``{case: report dict or None}``."""
    return [check_offset_effect(reports), check_seat_isolation(reports), check_empty_not_uncomfortable(reports)]


def _fmt_time(seconds):
    if seconds is None:
        return "n/a"
    seconds = float(seconds)
    if seconds >= 3600:
        return f"{seconds / 3600:.3g} h"
    if seconds >= 60:
        return f"{seconds / 60:.3g} min"
    return f"{seconds:.3g} s"


format_duration = _fmt_time
