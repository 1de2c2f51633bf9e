"""Write a comfort report dict as report.json, report.md and report.html.

The report dict is the comfort layer's (``crane_twin.comfort.evaluate``),
whose layout is report.json's schema (docs/contracts.md); the analysis adds
a ``source`` block (bag, topics, time base, resampling, gaps, warnings).
Markdown and HTML show the same tables, in the layout of the paper's Tables
6-8; the HTML embeds the PNG plots as base64 so it is one self-contained file.
"""
import base64
import html
import json
import math
from pathlib import Path

from crane_twin.report.paper import AXES, TABLE_LOCATION_TITLES, format_duration

# Rows of the per-location table, in the paper's order plus T15 and MTVV.
TABLE_ROWS = (
    ("rms", "RMS [m/s²]", "axis"),
    ("pv_rms", "PV_RMS [m/s²]", "location"),
    ("sv_rms", "SV_RMS [m/s²]", "total"),
    ("rmq", "RMQ [m/s²]", "axis"),
    ("vdv", "VDV [m/s^1.75]", "axis"),
    ("pv_vdv", "PV_VDV [m/s^1.75]", "location"),
    ("sv_vdv", "SV_VDV [m/s^1.75]", "total"),
    ("kurtosis", "K [-]", "axis"),
    ("crest_factor", "C_f [-]", "axis"),
    ("mtvv", "MTVV [m/s²]", "axis"),
    ("t15", "T15 [s]", "axis"),
)


def format_number(value, digits=3):
    """A figure for a table: 3 significant digits, '–' for missing/non-finite."""
    if value is None:
        return "–"
    try:
        value = float(value)
    except (TypeError, ValueError):
        return html.escape(str(value))
    if not math.isfinite(value):
        return "∞" if value > 0 else "–"
    if value != 0 and (abs(value) >= 1e5 or abs(value) < 1e-3):
        return f"{value:.{digits - 1}e}"
    if abs(value) >= 10 ** digits:
        return f"{value:.0f}"
    return f"{value:.{digits}g}"


#: How an index an axis or record at rest does not have is shown (crane_twin.comfort.evaluator.REST_FLOOR).
AT_REST = "at rest"


def figure(container, key, digits=3):
    """``container[key]`` as :func:`format_number` does, or "at rest" for an index that a
    record at rest (``container["at_rest"]``) leaves null."""
    value = container.get(key)
    if value is None and container.get("at_rest"):
        return AT_REST
    return format_number(value, digits)


def headline(report) -> str:
    """One line of the whole-seat figures, for the console: SV_RMS, SV_VDV, T15, comfort class
    (or "at rest")."""
    if report.get("at_rest"):
        return f"SV_RMS, SV_VDV, T15: {AT_REST} (no vibration above the floor; see the notes)"
    return (f"SV_RMS {format_number(report.get('sv_rms'))} m/s², SV_VDV {format_number(report.get('sv_vdv'))} "
            f"m/s^1.75, T15 {format_number(report.get('t15'))} s, {report.get('comfort_class')}")


def index_table(report):
    """The report's indices as (header, rows) in the paper's table layout.

    Columns are location × axis for the locations present, in the order
    seat_mount, seat, backrest, feet, then any others.

    Returns
    -------
    header : list of str
    rows : list of list of str
    """
    known = [loc for loc in TABLE_LOCATION_TITLES if loc in report.get("locations", {})]
    locations = known + [loc for loc in report.get("locations", {}) if loc not in known]
    header = ["index"] + [f"{TABLE_LOCATION_TITLES.get(loc, loc)} {axis}" for loc in locations for axis in AXES]
    rows = []
    for key, title, kind in TABLE_ROWS:
        row = [title]
        for loc in locations:
            entry = report["locations"][loc]
            if kind == "axis":
                row += [figure(entry.get(axis, {}), key) for axis in AXES]
            elif kind == "location":
                row += [figure(entry, key), "", ""]
            else:
                row += ["", "", ""]
        if kind == "total":
            # The whole-seat value goes under the first location column.
            row[1] = figure(report, key)
        rows.append(row)
    weighting = ["weighting"]
    for loc in locations:
        entry = report["locations"][loc]
        for axis in AXES:
            w = entry.get(axis, {})
            weighting.append(f"{w.get('weighting', '?')} ×{format_number(w.get('factor'), 2)}")
    rows.append(weighting)
    return header, rows


def fatigue_table(result):
    """(header, rows) of the per-signal figures."""
    keys = [f"{m:g}" for m in result["slopes"]]
    with_s = any(e["stress_history"] for e in result["signals"].values())
    header = ["signal", "unit", "cycles", "range max"] + [f"DEL_{k}" for k in keys]
    header += [f"s_{k}" for k in keys] if with_s else []
    rows = []
    for key, e in result["signals"].items():
        row = [key + (f" ({e['name']})" if e.get("name") else ""), e["unit"] or "–", format_number(e["cycles"]),
               format_number(e["range_max"])] + [format_number(e["del"][k]) for k in keys]
        if with_s:
            s = e["stress_history"]
            row += [format_number(s["s"][k]) if s else "–" for k in keys]
        rows.append(row)
    return header, rows


FATIGUE_TITLE = "Fatigue of the load topics (rainflow, ASTM E1049-85)"
FATIGUE_NOTE = "Damage-equivalent ranges DEL_m = (sum n_i S_i^m / N_ref)^(1/m); spectra and time histories in fatigue.html."


def _markdown_table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def _summary_lines(report):
    """Key: value lines for the head of the report."""
    lines = [
        ("standard", report.get("standard")),
        ("duration", f"{format_number(report.get('duration_s'))} s"),
        ("sample rate", f"{format_number(report.get('sample_rate_hz'))} Hz"),
        ("SV_RMS (seat, backrest, feet)", f"{format_number(report.get('sv_rms'))} m/s²"),
        ("SV_VDV", f"{format_number(report.get('sv_vdv'))} m/s^1.75"),
        ("T15 (time to VDV = 15 m/s^1.75)", f"{format_number(report.get('t15'))} s ({format_duration(report.get('t15'))})"),
        ("comfort class (ISO 2631-1 Annex C)", report.get("comfort_class")),
    ]
    if report.get("at_rest"):
        lines[3:7] = [("SV_RMS, SV_VDV, T15, comfort class",
                       f"{AT_REST} (every SV axis's weighted RMS is below the floor; see the notes)")]
    return [(k, v) for k, v in lines if v is not None]


def _health_rows(report):
    """The health guidance as rows (quantity, value, action / lower, limit / upper, status, source).

    Returns
    -------
    header : list of str
    rows : list of list of str
    notes : list of str
        What the rows assume (exposure, k factors, the record being representative).
    """
    health = report.get("health")
    if not health:
        return None, [], []
    eu, iso = health.get("eu_2002_44_ec", {}), health.get("iso2631_1_annex_b", {})
    a8 = f"{format_number(health.get('a8_m_s2'))} m/s² ({health.get('a8_axis')})"
    vdv = f"{format_number(health.get('vdv_daily_m_s1_75'))} m/s^1.75 ({health.get('vdv_axis')})"
    header = ["quantity", "value (axis)", "action / lower", "limit / upper", "status", "source"]
    rows = [
        ["A(8), EU", a8, format_number(eu.get("a8", {}).get("action")), format_number(eu.get("a8", {}).get("limit")),
         str(eu.get("a8", {}).get("status")), "Directive 2002/44/EC Art. 3(2)"],
        ["daily VDV, EU", vdv, format_number(eu.get("vdv", {}).get("action")),
         format_number(eu.get("vdv", {}).get("limit")), str(eu.get("vdv", {}).get("status")),
         "Directive 2002/44/EC Art. 3(2)"],
        ["A(8), ISO caution zone", a8, format_number(iso.get("rms", {}).get("lower_8h")),
         format_number(iso.get("rms", {}).get("upper_8h")), str(iso.get("rms", {}).get("status")),
         "ISO 2631-1:1997 Annex B.3.1, eq. (B.1)"],
        ["daily VDV, ISO caution zone", vdv, format_number(iso.get("vdv", {}).get("lower")),
         format_number(iso.get("vdv", {}).get("upper")), str(iso.get("vdv", {}).get("status")),
         "ISO 2631-1:1997 Annex B.3.1, eq. (B.2)"],
    ]
    k = health.get("k_factors") or {}
    notes = [f"{health.get('location')}, {format_number(health.get('measured_s'))} s measured, scaled to "
             f"{format_number(health.get('daily_exposure_h'))} h a day; k factors "
             + ", ".join(f"{a} {format_number(v)}" for a, v in k.items())
             + f"; {health.get('assumption')}", f"EU: {eu.get('source')}", f"ISO: {iso.get('source')}"]
    return header, rows, notes


def _source_lines(report):
    source = report.get("source") or {}
    lines = []
    if source.get("bag"):
        lines.append(("bag", source["bag"]))
    for loc, info in (source.get("locations") or {}).items():
        text = f"{info.get('topic')} ({info.get('type')}), {info.get('messages')} messages, time from {info.get('time_base')}"
        if info.get("axes"):
            text += f", axes {info['axes']}"
        if info.get("resampled"):
            text += f", resampled to {format_number(report.get('sample_rate_hz'))} Hz"
        if info.get("gaps"):
            text += f", {len(info['gaps'])} gap(s)"
        lines.append((loc, text))
    if (source.get("filter_start") or {}).get("description"):
        lines.append(("weighting filters start", source["filter_start"]["description"]))
    return lines


def render_markdown(report, title, plots=()):
    """report.md text.

    Parameters
    ----------
    report : dict
        Report dict (report.json schema).
    title : str
        First heading.
    plots : sequence of (caption, filename)
        PNGs in the same directory, linked below the tables.
    """
    out = [f"# {title}", ""]
    out += [f"- **{k}**: {v}" for k, v in _summary_lines(report)]
    source = _source_lines(report)
    if source:
        out += ["", "## Source", ""] + [f"- **{k}**: {v}" for k, v in source]
    warnings = (report.get("source") or {}).get("warnings") or []
    if warnings:
        out += ["", "## Warnings", ""] + [f"- {w}" for w in warnings]
    out += ["", "## Indices per location and axis (layout of the paper's Tables 6-8)", "",
            "Per-axis values are frequency weighted and not multiplied by the factor; "
            "PV and SV include the factors.", ""]
    out.append(_markdown_table(*index_table(report)))
    header, rows, health_notes = _health_rows(report)
    if rows:
        out += ["", "## Health guidance (seat)", "", _markdown_table(header, rows), ""]
        out += [f"- {n}" for n in health_notes]
    if report.get("fatigue"):
        out += ["", f"## {FATIGUE_TITLE}", "", FATIGUE_NOTE, "", _markdown_table(*fatigue_table(report["fatigue"]))]
    notes = report.get("notes") or []
    if notes:
        out += ["", "## Notes from the evaluation", ""] + [f"- {n}" for n in notes]
    if plots:
        out += ["", "## Plots", ""]
        for caption, name in plots:
            out += [f"### {caption}", "", f"![{caption}]({name})", ""]
    return "\n".join(out).rstrip() + "\n"


def _html_table(header, rows):
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


_CSS = """body{font-family:sans-serif;max-width:80em;margin:2em auto;color:#222}
table{border-collapse:collapse;font-size:85%}td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}
th{background:#eee}td:first-child{text-align:left}img{max-width:100%}.warn{color:#a40}"""


def render_html(report, title, plots=(), directory=None):
    """Self-contained report.html: the same content as report.md, with each
    PNG of ``plots`` (read from ``directory``) embedded as a data URI."""
    esc = html.escape
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{esc(title)}</title>",
             f"<style>{_CSS}</style></head><body><h1>{esc(title)}</h1><ul>"]
    parts += [f"<li><b>{esc(k)}</b>: {esc(str(v))}</li>" for k, v in _summary_lines(report)]
    parts.append("</ul>")
    source = _source_lines(report)
    if source:
        parts.append("<h2>Source</h2><ul>" + "".join(f"<li><b>{esc(k)}</b>: {esc(str(v))}</li>" for k, v in source)
                     + "</ul>")
    warnings = (report.get("source") or {}).get("warnings") or []
    if warnings:
        parts.append("<h2>Warnings</h2><ul>" + "".join(f"<li class='warn'>{esc(w)}</li>" for w in warnings)
                     + "</ul>")
    parts.append("<h2>Indices per location and axis (layout of the paper's Tables 6-8)</h2>"
                 "<p>Per-axis values are frequency weighted and not multiplied by the factor; "
                 "PV and SV include the factors.</p>")
    parts.append(_html_table(*index_table(report)))
    header, rows, health_notes = _health_rows(report)
    if rows:
        parts.append("<h2>Health guidance (seat)</h2>" + _html_table(header, rows)
                     + "<ul>" + "".join(f"<li>{esc(n)}</li>" for n in health_notes) + "</ul>")
    if report.get("fatigue"):
        parts.append(f"<h2>{esc(FATIGUE_TITLE)}</h2><p>{esc(FATIGUE_NOTE)}</p>"
                     + _html_table(*fatigue_table(report["fatigue"])))
    notes = report.get("notes") or []
    if notes:
        parts.append("<h2>Notes from the evaluation</h2><ul>" + "".join(f"<li>{esc(n)}</li>" for n in notes)
                     + "</ul>")
    parts.append(html_figures(plots, directory))
    parts.append("</body></html>\n")
    return "".join(parts)


def html_figures(plots, directory):
    """A "Plots" section with each PNG of ``plots`` (caption, filename in ``directory``) embedded
    as a data URI, so the page is one self-contained file; "" without plots."""
    if not plots:
        return ""
    parts = ["<h2>Plots</h2>"]
    for caption, name in plots:
        data = base64.b64encode((Path(directory) / name).read_bytes()).decode("ascii")
        parts.append(f"<h3>{html.escape(caption)}</h3><img alt='{html.escape(caption)}' "
                     f"src='data:image/png;base64,{data}'>")
    return "".join(parts)


def _json_default(value):
    """numpy scalars and arrays in a report dict become plain JSON."""
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _finite_or_none(value):
    """JSON has no inf/NaN: T15 of an all-zero signal is infinite -> null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    return value


def to_json(report):
    """report.json text: strict JSON (non-finite numbers written as null)."""
    plain = json.loads(json.dumps(report, default=_json_default))
    return json.dumps(_finite_or_none(plain), indent=2, allow_nan=False) + "\n"


def write_report(directory, report, title, plots=()):
    """Write report.json, report.md and report.html into ``directory``.

    Parameters
    ----------
    directory : path-like
        Created if needed; the PNGs of ``plots`` must already be in it.
    report : dict
        Report dict (report.json schema).
    title : str
    plots : sequence of (caption, filename)

    Returns
    -------
    list of Path
        The three files written.
    """
    return write_documents(directory, "report", to_json(report), render_markdown(report, title, plots),
                           render_html(report, title, plots, directory))


def write_documents(directory, stem: str, json_text: str, markdown: str, html_text: str):
    """Write ``<stem>.json``, ``<stem>.md`` and ``<stem>.html`` (UTF-8) into ``directory`` (created).

    Returns
    -------
    list of Path
        The three files, in that order.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = [directory / f"{stem}.{ext}" for ext in ("json", "md", "html")]
    for path, text in zip(paths, (json_text, markdown, html_text)):
        path.write_text(text, encoding="utf-8")
    return paths


__all__ = ["AT_REST", "figure", "format_number", "headline", "index_table", "fatigue_table", "render_markdown",
           "render_html", "html_figures", "to_json", "write_documents", "write_report"]
