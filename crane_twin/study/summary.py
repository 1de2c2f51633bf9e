"""The study report: every case's indices, Fig. 11 across cases, and the paper beside ours.

Writes ``study.json`` (stable, for scripts), ``study.md`` and a self-contained
``study.html`` plus ``fig11.png`` into the study directory.
"""
import base64
import html
import json
import math
from pathlib import Path

from crane_twin.report.paper import (
    AXES,
    PAPER_TABLES,
    TABLE_LOCATION_TITLES,
    TABLE_LOCATIONS,
    check_claims,
    compare_table,
    format_duration,
)
from crane_twin.report.render import format_number, index_table, to_json

STUDY_SCHEMA = "crane_twin.study/1"

# Why our figures can differ from the printed ones, whatever the case.
DIFFERENCE_REASONS = (
    "Geometry, masses, inertias, centres of mass, pin radii, base mass and drive stiffness are not given in "
    "the paper; ours are estimates (config/crane.yaml marks each), and the drive modes they set (1-3 Hz) "
    "sit where the weightings Wk/Wd are most sensitive, so modest parameter differences move RMS by factors.",
    "The drive functions are read from the paper's Fig. 3 (only the phase times are printed) and realised as "
    "smooth piecewise quintics; any jerk in the paper's own profiles shows up as shocks (high crest factor "
    "and kurtosis) that smooth profiles do not produce.",
    "The paper does not say how its weighting filters were realised; ours are the standards' analog "
    "definitions realised digitally with a documented error bound (indices at t = 13 s, as the paper's).",
    "Friction sticks only where a drive starts, stops or reverses: every drive of our smooth cycle moves "
    "20-100 times faster than the Stribeck velocity (0.005), so the shocks are a few 20-50 ms events per "
    "cycle (high kurtosis and crest factor on the rigid seat and feet) and the 13 s RMS stays dominated by "
    "the 0.1-2 Hz slewing and lifting motion, which the seat suspension (about 1 Hz laterally) transmits "
    "rather than isolates (docs/model.md, 'Friction and the paper's findings').",
    "The paper prints two decimals: cells printed 0.00 carry no ratio, and small values (feet and rigid-seat "
    "z of the empty crane) are relative errors of 50 % from rounding alone.",
)


def _convergence_fields(report):
    """converged / max change / index of a case report's ``convergence`` block (None when not checked)."""
    check = report.get("convergence")
    if not check:
        return {"converged": None, "max_change": None, "convergence_index": None, "convergence_warning": ""}
    warning = "" if check["converged"] else (
        f"not converged: {check['index']} changes by "
        f"{'inf' if check['max_change'] is None else format(100 * check['max_change'], '.3g')} % when the RK4 "
        f"step is halved ({check['step_s']:g} s -> {check['half_step_s']:g} s)")
    return {"converged": check["converged"], "max_change": check["max_change"],
            "convergence_index": check["index"], "convergence_warning": warning}


def _case_row(outcome):
    report = outcome.report or {}
    locs = report.get("locations", {})
    return {
        **_convergence_fields(report),
        "ok": outcome.ok,
        "directory": outcome.directory,
        "elapsed_s": round(outcome.elapsed_s, 3),
        "message": outcome.message,
        "domain_id": outcome.domain_id,
        "sv_rms": report.get("sv_rms"),
        "sv_vdv": report.get("sv_vdv"),
        "t15": report.get("t15"),
        "comfort_class": report.get("comfort_class"),
        "pv_rms": {loc: locs[loc].get("pv_rms") for loc in locs},
        "pv_vdv": {loc: locs[loc].get("pv_vdv") for loc in locs},
        "locations": locs,
    }


def study_dict(outcomes, order, settings):
    """The ``study.json`` content.

    Parameters
    ----------
    outcomes : dict
        ``{case: CaseOutcome}``.
    order : list of str
        Cases in the order to list them.
    settings : dict
        How the study ran (executor, duration, ...), copied in.
    """
    reports = {c: outcomes[c].report if outcomes[c].ok else None for c in order}
    comparison = {}
    for case in PAPER_TABLES:
        if reports.get(case) is not None:
            comparison[case] = [
                {"location": c.location, "axis": c.axis, "index": c.index, "ours": c.ours, "paper": c.paper,
                 "ratio": c.ratio}
                for c in compare_table(case, reports[case])
            ]
    study = {
        "schema": STUDY_SCHEMA,
        "settings": settings,
        "cases": {c: _case_row(outcomes[c]) for c in order},
        "failed": [c for c in order if not outcomes[c].ok],
        "unconverged": [c for c in order if outcomes[c].ok
                        and _convergence_fields(outcomes[c].report)["converged"] is False],
        "claims": [{"claim": k.claim, "status": k.status, "detail": k.detail} for k in check_claims(reports)],
        "paper_comparison": comparison,
    }
    study["observations"] = observations(study)
    return study


def _md_table(header, rows):
    return "\n".join(["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
                     + ["| " + " | ".join(r) + " |" for r in rows])


def across_cases_table(study):
    """Fig. 11 as a table: one row per case."""
    header = ["case", "status", "SV_RMS [m/s²]", "SV_VDV [m/s^1.75]", "T15", "comfort class"] + [
        f"PV_RMS {TABLE_LOCATION_TITLES[loc]}" for loc in TABLE_LOCATIONS]
    checked = any(row.get("converged") is not None for row in study["cases"].values())
    if checked:
        header.append("converged (largest change at half step)")
    rows = []
    for case, row in study["cases"].items():
        status = "ok" if row["ok"] else "FAILED"
        rows.append([case, status, format_number(row["sv_rms"]), format_number(row["sv_vdv"]), format_duration(row["t15"]),
                     str(row["comfort_class"] or "–")] + [format_number(row["pv_rms"].get(loc)) for loc in TABLE_LOCATIONS])
        if checked:
            rows[-1].append(_convergence_cell(row))
    return header, rows


def _convergence_cell(row):
    if row.get("converged") is None:
        return "–"
    change = "inf" if row["max_change"] is None else f"{100 * row['max_change']:.2g} %"
    return f"{'yes' if row['converged'] else 'NO'} ({change}, {row['convergence_index']})"


def comparison_table(cells):
    """Paper table beside ours: cells ``ours / paper`` in the paper's layout."""
    header = ["index"] + [f"{TABLE_LOCATION_TITLES[loc]} {axis}" for loc in TABLE_LOCATIONS for axis in AXES]
    by_key = {(c["index"], c["location"], c["axis"]): c for c in cells}
    rows = []
    for index in ("rms", "pv_rms", "sv_rms", "rmq", "vdv", "pv_vdv", "kurtosis", "crest_factor"):
        row = [{"kurtosis": "K", "crest_factor": "C_f"}.get(index, index.upper())]
        for loc in TABLE_LOCATIONS:
            for axis in AXES:
                if index in ("pv_rms", "pv_vdv"):
                    cell = by_key.get((index, loc, None)) if axis == "x" else None
                elif index == "sv_rms":
                    cell = by_key.get(("sv_rms", "all", None)) if (loc, axis) == ("seat_mount", "x") else None
                else:
                    cell = by_key.get((index, loc, axis))
                row.append("" if cell is None else f"{format_number(cell['ours'])} / {format_number(cell['paper'])}")
        rows.append(row)
    return header, rows


def largest_differences(cells, factor=2.0):
    """Cells where ours and the paper's differ by more than ``factor`` either way,
    largest first (cells the paper prints as 0.00 or blank are skipped)."""
    far = [c for c in cells if c["ratio"] is not None and c["ratio"] > 0
           and abs(math.log(c["ratio"])) > math.log(factor)]
    return sorted(far, key=lambda c: -abs(math.log(c["ratio"])))


def agreement_counts(cells, factor=2.0):
    """(cells within ``factor`` of the paper, cells compared)."""
    rated = [c for c in cells if c["ratio"] is not None and c["ratio"] > 0]
    return sum(abs(math.log(c["ratio"])) <= math.log(factor) for c in rated), len(rated)


def _ratios(cells, index, locations, axis_wanted=True):
    return [c["ratio"] for c in cells if c["index"] == index and c["location"] in locations
            and (c["axis"] is not None) == axis_wanted and c["ratio"] is not None and c["ratio"] > 0]


def _median(values):
    values = sorted(values)
    n = len(values)
    return None if n == 0 else (values[n // 2] if n % 2 else 0.5 * (values[n // 2 - 1] + values[n // 2]))


def observations(study):
    """Data-driven remarks on where and how our figures differ from the paper's.

    Returns
    -------
    list of str
        Empty when none of the paper's table cases ran.
    """
    out = []
    impulsive_gap = False
    for case, cells in study["paper_comparison"].items():
        structure = _median(_ratios(cells, "rms", ("seat_mount", "feet")))
        seat = _median(_ratios(cells, "rms", ("seat", "backrest")))
        kurt = _median(_ratios(cells, "kurtosis", ("seat_mount", "feet")))
        parts = []
        if structure is not None:
            parts.append(f"per-axis RMS on the rigid seat and feet ×{structure:.2g} of the paper's (median)")
        if seat is not None:
            parts.append(f"on the flexible seat and back ×{seat:.2g}")
        if kurt is not None:
            parts.append(f"kurtosis on the rigid seat and feet ×{kurt:.2g}")
            impulsive_gap |= case == "D1-F2-d20-F" and kurt < 0.5
        if parts:
            out.append(f"{case}: " + ", ".join(parts) + ".")
    cases = study["cases"]
    def moving(case):  # a case that ran and has an SV_RMS (not at rest)
        return cases.get(case, {}).get("ok") and cases[case].get("sv_rms")

    loaded = [c for c in ("D1-F1-d0-F", "D1-F2-d20-F") if moving(c)]
    if len(loaded) == 2:
        ours = cases["D1-F2-d20-F"]["sv_rms"] / cases["D1-F1-d0-F"]["sv_rms"]
        paper = PAPER_TABLES["D1-F2-d20-F"]["sv_rms"] / PAPER_TABLES["D1-F1-d0-F"]["sv_rms"]
        out.append(f"Friction Set-2 with d = 20 cm against Set-1 with d = 0 (Tables 8 / 7): SV_RMS ×{ours:.2f} in "
                   f"ours, ×{paper:.2f} in the paper.")
    damped = [(c, c.replace("D1-", "D0-", 1)) for c in cases if c.startswith("D1-")]
    pairs = [(a, b) for a, b in damped if moving(a) and moving(b)]
    if pairs:
        ratios = [cases[b]["sv_rms"] / cases[a]["sv_rms"] for a, b in pairs]
        out.append(f"Seat without damping (D0) against nominal (D1): SV_RMS ×{min(ratios):.2f}-{max(ratios):.2f} "
                   f"over {len(pairs)} case pair(s).")
    if impulsive_gap:
        out.append("Where the paper's rigid-seat and feet figures are large and impulsive (kurtosis 30-65, the "
                   "friction peaks of its Fig. 10 at 6-9 s) and ours are not, the difference lies in the crane "
                   "model's friction response, not in the evaluation: our indices equal the online node's and "
                   "the closed forms (test_analyze*.py).")
    return out


def _cell_name(cell):
    where = TABLE_LOCATION_TITLES.get(cell["location"], cell["location"])
    return f"{cell['index']} {where}{' ' + cell['axis'] if cell['axis'] else ''}"


def render_study_markdown(study, figure=None):
    """``study.md`` text."""
    s = study["settings"]
    ok = [c for c, r in study["cases"].items() if r["ok"]]
    out = ["# Load-case study", "",
           f"- **cases**: {len(study['cases'])} run, {len(ok)} ok, {len(study['failed'])} failed",
           f"- **executor**: {s.get('executor')}",
           f"- **simulated per case**: "
           f"{str(s['duration_s']) + ' s' if s.get('duration_s') else 'the default of crane-twin run'}",
           f"- **wall time**: {format_number(s.get('wall_time_s'))} s",
           f"- **path**: {'in-process (no ROS)' if s.get('in_process') else 'crane-twin run (ROS 2 nodes, MCAP)'}"]
    if s.get("check_convergence"):
        bad = study.get("unconverged", [])
        out.append("- **convergence** (each case again at half the RK4 step; > 2 % change = not converged): "
                   + (f"{len(bad)} case(s) NOT converged: {', '.join(bad)}" if bad else "every case converged"))
    out.append("")
    out += ["## SV_RMS, SV_VDV and T15 across cases (paper Fig. 11)", ""]
    out.append(_md_table(*across_cases_table(study)))
    if figure:
        out += ["", f"![SV and T15 across cases]({figure})"]
    out += ["", "## The paper's statements checked on our study", ""]
    out += [f"- **{k['status']}** — {k['claim']}: {k['detail']}" for k in study["claims"]]
    out += ["", "## The paper's printed tables beside ours (cells: ours / paper)", ""]
    for case, paper in PAPER_TABLES.items():
        cells = study["paper_comparison"].get(case)
        out += [f"### {paper['caption']}: {case}", ""]
        if cells is None:
            out += ["not run or failed in this study", ""]
            continue
        within, compared = agreement_counts(cells)
        out += [_md_table(*comparison_table(cells)), "",
                f"{within} of {compared} printed non-zero cells agree within a factor of 2."]
        far = largest_differences(cells)
        if far:
            out.append("Largest differences: " + "; ".join(
                f"{_cell_name(c)} ours {format_number(c['ours'])} vs {format_number(c['paper'])} (×{c['ratio']:.2g})"
                for c in far[:8]) + ".")
        out.append("")
    remarks = observations(study)
    if remarks:
        out += ["### What the numbers say", ""] + [f"- {r}" for r in remarks] + [""]
    out += ["### Why our figures differ", ""] + [f"- {r}" for r in DIFFERENCE_REASONS]
    if study["failed"]:
        out += ["", "## Failed cases", ""]
        for case in study["failed"]:
            out += [f"### {case}", "", "```", study["cases"][case]["message"], "```", ""]
    out += ["", "## Per-case indices (layout of the paper's Tables 6-8)", ""]
    for case in ok:
        out += [f"### {case}", "", _md_table(*index_table({"locations": study["cases"][case]["locations"],
                                                            "sv_rms": study["cases"][case]["sv_rms"],
                                                            "sv_vdv": study["cases"][case]["sv_vdv"]})), ""]
    return "\n".join(out).rstrip() + "\n"


def render_study_html(markdown_text, figure_path=None):
    """``study.html``: the markdown shown preformatted, with the figure embedded.

    The tables are wide; a monospace rendering keeps columns aligned without
    a markdown dependency.
    """
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>Load-case study</title>",
             "<style>body{font-family:sans-serif;margin:2em}pre{font-size:80%}img{max-width:100%}</style>",
             "</head><body><h1>Load-case study</h1>"]
    if figure_path is not None and Path(figure_path).exists():
        data = base64.b64encode(Path(figure_path).read_bytes()).decode("ascii")
        parts.append(f"<img alt='SV and T15 across cases' src='data:image/png;base64,{data}'>")
    parts.append(f"<pre>{html.escape(markdown_text)}</pre></body></html>\n")
    return "".join(parts)


def write_study(directory, outcomes, order, settings, plots=True):
    """Write study.json, study.md, study.html (and fig11.png) into ``directory``.

    Returns
    -------
    dict
        The study dict written as study.json.
    """
    directory = Path(directory)
    study = study_dict(outcomes, order, settings)
    figure = None
    if plots:
        from crane_twin.report.plots import plot_study

        figure = "fig11.png"
        rows = study["cases"]
        plot_study(directory / figure, list(rows), [r["sv_rms"] for r in rows.values()],
                   [r["sv_vdv"] for r in rows.values()], [r["t15"] for r in rows.values()])
    (directory / "study.json").write_text(to_json(study), encoding="utf-8")
    text = render_study_markdown(study, figure)
    (directory / "study.md").write_text(text, encoding="utf-8")
    (directory / "study.html").write_text(render_study_html(text, directory / figure if figure else None),
                                          encoding="utf-8")
    return json.loads(to_json(study))
