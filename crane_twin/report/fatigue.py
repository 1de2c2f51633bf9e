"""Write a fatigue evaluation as fatigue.json, fatigue.md and a self-contained fatigue.html.

The dict is :func:`crane_twin.fatigue.evaluate_signals`'s (schema
``crane_twin.fatigue/1``). Markdown and HTML show one table row per signal
(cycles, largest range, DEL per slope, the stress-history parameter where a
reference range was given) and, per topic, the load spectra and the time
histories as PNGs, which the HTML embeds (:func:`crane_twin.report.render.render_html`'s way).
"""
from __future__ import annotations

import html
import re
from pathlib import Path

from crane_twin.bag import normalize_type_name, open_bag
from crane_twin.errors import BagError
from crane_twin.fatigue.evaluate import evaluate_signals
from crane_twin.fatigue.sources import WRENCH, read_signals
from crane_twin.report import plots
from crane_twin.report.render import (
    _CSS,
    _html_table,
    _markdown_table,
    fatigue_table,
    format_number,
    html_figures,
    to_json,
    write_documents,
)

__all__ = ["render_fatigue_markdown", "render_fatigue_html", "write_fatigue", "summary_line", "bag_fatigue"]


def _facts(result):
    src = result.get("source") or {}
    facts = [("source", f"{src.get('path', '?')} ({src.get('kind', '?')})"),
             ("counting", f"{result['counting']['method']} with {result['counting']['library']}"),
             ("residual", result["counting"]["residual"]),
             ("DEL", f"{result['del_definition']}, N_ref = {result['n_ref']:g}"),
             ("signals", str(len(result["signals"])))]
    if any(e["stress_history"] for e in result["signals"].values()):
        facts.append(("stress-history parameter", "EN 13001-3-1: s_m = sum n_i (S_i / S_ref)^m / N_ref "
                                                  "for the record as given (it scales with its repetitions)"))
    return facts


def _plot_name(kind, topic):
    return f"{kind}_{re.sub(r'[^A-Za-z0-9]+', '_', topic).strip('_') or 'topic'}.png"


def write_plots(directory, result, signals):
    """Per topic a spectra and a time-history PNG; returns ``[(caption, filename)]``."""
    figures = []
    by_topic = {}
    for signal in signals:
        by_topic.setdefault(signal.topic, []).append(signal)
    for topic, group in by_topic.items():
        name = _plot_name("spectrum", topic)
        plots.plot_load_spectra(Path(directory) / name, topic, {s.key: result["signals"][s.key] for s in group})
        figures.append((f"{topic}: load spectra", name))
        name = _plot_name("loads", topic)
        plots.plot_load_histories(Path(directory) / name, topic, group)
        figures.append((f"{topic}: time histories", name))
    return figures


def render_fatigue_markdown(result, title, figures=()):
    """fatigue.md text."""
    out = [f"# {title}", ""] + [f"- **{k}**: {v}" for k, v in _facts(result)]
    if result.get("notes"):
        out += ["", "## Notes", ""] + [f"- {n}" for n in result["notes"]]
    out += ["", "## Load cycles and damage-equivalent ranges", ""]
    out.append(_markdown_table(*fatigue_table(result)))
    if figures:
        out += ["", "## Plots", ""]
        for caption, name in figures:
            out += [f"### {caption}", "", f"![{caption}]({name})", ""]
    return "\n".join(out).rstrip() + "\n"


def render_fatigue_html(result, title, figures=(), directory=None):
    """Self-contained fatigue.html: fatigue.md's content with the PNGs embedded."""
    esc = html.escape
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{esc(title)}</title>",
             f"<style>{_CSS}</style></head><body><h1>{esc(title)}</h1><ul>"]
    parts += [f"<li><b>{esc(k)}</b>: {esc(str(v))}</li>" for k, v in _facts(result)]
    parts.append("</ul>")
    if result.get("notes"):
        parts.append("<h2>Notes</h2><ul>" + "".join(f"<li>{esc(n)}</li>" for n in result["notes"]) + "</ul>")
    parts.append("<h2>Load cycles and damage-equivalent ranges</h2>")
    parts.append(_html_table(*fatigue_table(result)))
    parts.append(html_figures(figures, directory))
    parts.append("</body></html>\n")
    return "".join(parts)


def write_fatigue(directory, result, signals, title=None, with_plots=True):
    """Write fatigue.json, fatigue.md, fatigue.html (and the PNGs) into ``directory``.

    Returns
    -------
    list of Path
        Every file written.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    title = title or f"Fatigue: {Path((result.get('source') or {}).get('path', '')).name or 'loads'}"
    figures = write_plots(directory, result, signals) if with_plots else []
    paths = [directory / name for _caption, name in figures]
    return paths + write_documents(directory, "fatigue", to_json(result),
                                   render_fatigue_markdown(result, title, figures),
                                   render_fatigue_html(result, title, figures, directory))


def summary_line(result, key_filter=None):
    """One line of the largest DELs (for the CLI): ``<key>: DEL_3 ..., DEL_5 ...``, up to three signals."""
    entries = [(k, e) for k, e in result["signals"].items() if key_filter is None or key_filter(k)]
    first = f"{result['slopes'][0]:g}"
    entries.sort(key=lambda item: -item[1]["del"][first])
    return "; ".join(f"{k}: " + ", ".join(f"DEL_{m} {format_number(v)} {e['unit']}".rstrip() for m, v in e["del"].items())
                     for k, e in entries[:3])


def bag_fatigue(path):
    """The fatigue evaluation and signals of a bag's WrenchStamped topics, or None if it has none.

    What ``crane-twin analyze`` adds to a bag's report (its ``fatigue`` block, fatigue.*
    beside report.*): the defaults of ``crane-twin fatigue``.
    """
    with open_bag(path) as reader:
        types = list(reader.topics().values())
    if not any(_type_is(raw, WRENCH) for raw in types):
        return None
    signals, notes, kind = read_signals(path)
    return evaluate_signals(signals, source={"path": str(path), "kind": kind}, notes=notes), signals


def _type_is(raw, type_name):
    try:
        return normalize_type_name(raw) == type_name
    except BagError:  # a foreign bag's odd type name is simply not a wrench
        return False
