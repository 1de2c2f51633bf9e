"""The report of a sweep: ``sweep.md`` and a self-contained ``sweep.html``.

Both are rendered from one list of blocks (headings, paragraphs, tables,
figures), so they always say the same; the HTML embeds every PNG as a data
URI and needs nothing beside it. Figures (matplotlib's Agg renderer through
``matplotlib.figure.Figure``, as ``crane_twin.report.plots``):

- per varied axis, every index of the rows against that axis, one series per case;
- for a grid of two axes, a heat map of SV_RMS per case;
- with two objectives (``--pareto sv_rms,seat_travel_z``), the variants'
  worst case over the cases of each objective and the Pareto front of them.

Objectives are minimised except T15 (the time to reach the discomfort level
of 15 m/s^1.75, larger is better).
"""
from __future__ import annotations

import base64
import html
import math
from pathlib import Path

import numpy as np

from crane_twin.design.record import INDEX_COLUMNS, LOAD_COLUMNS
from crane_twin.design.store import atomic_write_text
from crane_twin.errors import ConfigError
from crane_twin.outputs import staged_directory
from crane_twin.report.plots import save_figure
from crane_twin.report.render import format_number
from crane_twin.robot.frames import CRANE_JOINTS

__all__ = ["NUMERIC_INDICES", "MAXIMISED", "check_objectives", "pareto_front", "variant_table", "write_sweep_report"]

#: Numeric result columns (everything a plot or an objective can use).
NUMERIC_INDICES = tuple(c for c in INDEX_COLUMNS if c != "comfort_class")
#: The indices plotted against each axis: all but the joint peaks and the DEL_5 / bending DELs
#: (42 more panels; every one is in results.csv), keeping each joint's DEL_3 of its force.
PLOTTED_INDICES = tuple(c for c in NUMERIC_INDICES if c not in LOAD_COLUMNS) + tuple(
    f"del_m3_{joint}" for joint in CRANE_JOINTS)
#: Objectives where larger is better.
MAXIMISED = frozenset({"t15"})
#: Rows listed in the report's table (all are in results.csv).
MAX_TABLE_ROWS = 500
_TABLE_INDICES = ("sv_rms", "sv_vdv", "t15", "comfort_class", "pv_rms.seat", "seat_travel_z", "friction_energy")
#: Units of result columns, for table headers (crane_twin.design.record's docstring).
_UNITS = {"sv_rms": "m/s²", "sv_vdv": "m/s^1.75", "t15": "s", "seat_travel_x": "m", "seat_travel_y": "m",
          "seat_travel_z": "m", "friction_energy": "J"}


def _titled(column: str) -> str:
    """A column with its unit, for a table header: ``t15 [s]``."""
    unit = _UNITS.get(column) or ("m/s²" if column.startswith("pv_rms.") else
                                  "m/s^1.75" if column.startswith("pv_vdv.") else None)
    return f"{column} [{unit}]" if unit else column


def check_objectives(text: str) -> tuple:
    """The two objective names of ``--pareto A,B``.

    Raises
    ------
    ConfigError
        Not two names, or a name that is not a numeric result column.
    """
    names = tuple(n.strip() for n in str(text).split(","))
    if len(names) != 2 or names[0] == names[1]:
        raise ConfigError(f"--pareto {text!r}: give two different objectives A,B, e.g. sv_rms,seat_travel_z")
    for name in names:
        if name not in NUMERIC_INDICES:
            raise ConfigError(f"--pareto: unknown objective {name!r}; choose from {', '.join(NUMERIC_INDICES)}")
    return names


def _is_case_axis(axis):
    return axis.target.is_case


def variant_table(rows, axes, objectives):
    """Per variant (the non-case axes' values), each objective's worst value over its rows.

    Returns
    -------
    list of (variant values tuple, objective values tuple)
        Only variants whose every row is ok.
    """
    design_axes = [a for a in axes if not _is_case_axis(a)]
    groups = {}
    for row in rows:
        ident = tuple(row.get(a.column) for a in design_axes)
        groups.setdefault(ident, []).append(row)
    out = []
    for ident, group in groups.items():
        if any(r.get("status") != "ok" or any(r.get(o) is None for o in objectives) for r in group):
            continue
        worst = tuple((min if o in MAXIMISED else max)(r[o] for r in group) for o in objectives)
        out.append((ident, worst))
    return out


def pareto_front(points, objectives) -> list:
    """Indices of the non-dominated points (minimising, except :data:`MAXIMISED`), sorted by the first objective."""
    sign = np.array([-1.0 if o in MAXIMISED else 1.0 for o in objectives])
    values = np.array([p for p in points], dtype=float).reshape(len(points), len(objectives)) * sign
    front = []
    for i, v in enumerate(values):
        dominated = np.any(np.all(values <= v, axis=1) & np.any(values < v, axis=1))
        if not dominated:
            front.append(i)
    return sorted(front, key=lambda i: values[i, 0])


# ------------------------------------------------------------------ figures
def _numeric(values):
    """Plot positions of an axis's values: numbers as they are, anything else by category."""
    try:
        return [float(v) for v in values], None
    except (TypeError, ValueError):
        labels = list(dict.fromkeys(str(v) for v in values))
        return [labels.index(str(v)) for v in values], labels


def _save(fig, path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    save_figure(fig, path, dpi=80)


def plot_axis(path, rows, axis, others=(), lines=True):
    """Every numeric index against one axis.

    On a grid (``lines``) one line per case and combination of the ``others``
    axes' values, so each line varies this axis alone; otherwise (a Latin
    hypercube) the points, coloured by case.
    """
    from matplotlib.figure import Figure

    ok = [r for r in rows if r.get("status") == "ok" and r.get(axis.column) is not None]
    names = PLOTTED_INDICES
    ncol = 4
    nrow = math.ceil(len(names) / ncol)
    fig = Figure(figsize=(3.6 * ncol, 2.2 * nrow))
    # fixed margins: a layout engine costs ~2x the drawing for 20 panels
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.04, top=0.95, wspace=0.3, hspace=0.45)
    x_all, labels = _numeric([r[axis.column] for r in ok])
    others = [c for c in others if c != axis.column]
    group_of = [(r["base_case"],) + (tuple(r.get(c) for c in others) if lines else ()) for r in ok]
    groups = list(dict.fromkeys(group_of))
    log_x = axis.spec is not None and axis.spec.log
    for k, name in enumerate(names):
        ax = fig.add_subplot(nrow, ncol, k + 1)
        for group in groups:
            pts = sorted((x, r[name]) for x, r, g in zip(x_all, ok, group_of) if g == group and r.get(name) is not None)
            if not pts:
                continue
            label = group[0] + "".join(f", {c}={_fmt(v)}" for c, v in zip(others, group[1:]))
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-" if lines else "o", ms=3, lw=1, label=label)
        ax.set_title(name, fontsize=9)
        ax.tick_params(labelsize=7)
        if log_x:
            ax.set_xscale("log")
        if labels:
            ax.set_xticks(range(len(labels)), labels)
        if k == 0 and 1 < len(groups) <= 12:
            ax.legend(fontsize=6)
    fig.suptitle(f"indices against {axis.column}")
    _save(fig, path)


def _levels(rows, column):
    """The distinct values of a column in the rows: numbers ascending, others in order of appearance."""
    values = list(dict.fromkeys(r.get(column) for r in rows if r.get(column) is not None))
    if all(isinstance(v, (int, float)) for v in values):
        return sorted(values)
    return values


def plot_heatmap(path, rows, axes, index="sv_rms"):
    """Heat map of ``index`` over a two-axis grid, one panel per case."""
    from matplotlib.figure import Figure

    a, b = axes
    ka, kb = _levels(rows, a.column), _levels(rows, b.column)
    cases = list(dict.fromkeys(r["base_case"] for r in rows))
    ncol = min(len(cases), 3)
    nrow = math.ceil(len(cases) / 3)
    fig = Figure(figsize=(4.5 * ncol, 3.6 * nrow))
    fig.subplots_adjust(left=0.15, right=0.95, bottom=0.2, top=0.9, wspace=0.5, hspace=0.5)
    value = {(r["base_case"], r.get(a.column), r.get(b.column)): r.get(index)
             for r in rows if r.get("status") == "ok" and r.get(index) is not None}
    for n, case in enumerate(cases):
        ax = fig.add_subplot(nrow, ncol, n + 1)
        grid = np.array([[value.get((case, x, y), np.nan) for x in ka] for y in kb], dtype=float)
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(ka)), [_fmt(v) for v in ka], fontsize=7, rotation=45)
        ax.set_yticks(range(len(kb)), [_fmt(v) for v in kb], fontsize=7)
        ax.set_xlabel(a.column, fontsize=8)
        ax.set_ylabel(b.column, fontsize=8)
        ax.set_title(case, fontsize=9)
        fig.colorbar(image, ax=ax, label=index)
    _save(fig, path)


def plot_pareto(path, table, front, objectives):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4.5))
    fig.subplots_adjust(left=0.15, right=0.95, bottom=0.12, top=0.95)
    ax = fig.add_subplot(1, 1, 1)
    xs = [v[0] for _, v in table]
    ys = [v[1] for _, v in table]
    ax.scatter(xs, ys, s=12, color="0.6", label="variants (worst case over the cases)")
    fx = [table[i][1][0] for i in front]
    fy = [table[i][1][1] for i in front]
    ax.plot(fx, fy, "o-", color="C3", ms=5, label="Pareto front")
    ax.set_xlabel(objectives[0])
    ax.set_ylabel(objectives[1])
    ax.legend(fontsize=8)
    _save(fig, path)


# ------------------------------------------------------------------ rendering
def _fmt(value):
    if isinstance(value, bool) or value is None:
        return "–" if value is None else str(value).lower()
    if isinstance(value, (int, float)):
        return format_number(value)
    return str(value)


def _render_md(title, blocks):
    out = [f"# {title}", ""]
    for block in blocks:
        kind = block[0]
        if kind == "h2":
            out += [f"## {block[1]}", ""]
        elif kind == "p":
            out += [block[1], ""]
        elif kind == "list":
            out += [f"- {item}" for item in block[1]] + [""]
        elif kind == "table":
            header, rows = block[1], block[2]
            out += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            out += ["| " + " | ".join(r) + " |" for r in rows] + [""]
        elif kind == "img":
            out += [f"![{block[1]}]({block[2]})", ""]
    return "\n".join(out).rstrip() + "\n"


def _render_html(title, blocks, directory):
    esc = html.escape
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{esc(title)}</title><style>"
             "body{font-family:sans-serif;max-width:90em;margin:2em auto;color:#222}"
             "table{border-collapse:collapse;font-size:85%}td,th{border:1px solid #bbb;padding:2px 6px;"
             "text-align:right}th{background:#eee}img{max-width:100%}</style></head><body>",
             f"<h1>{esc(title)}</h1>"]
    for block in blocks:
        kind = block[0]
        if kind == "h2":
            parts.append(f"<h2>{esc(block[1])}</h2>")
        elif kind == "p":
            parts.append(f"<p>{esc(block[1])}</p>")
        elif kind == "list":
            parts.append("<ul>" + "".join(f"<li>{esc(i)}</li>" for i in block[1]) + "</ul>")
        elif kind == "table":
            head = "".join(f"<th>{esc(h)}</th>" for h in block[1])
            body = "".join("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>" for r in block[2])
            parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        elif kind == "img":
            data = base64.b64encode((Path(directory) / block[2]).read_bytes()).decode("ascii")
            parts.append(f"<h3>{esc(block[1])}</h3><img alt='{esc(block[1])}' src='data:image/png;base64,{data}'>")
    parts.append("</body></html>\n")
    return "".join(parts)


def _blocks(plan, rows, counts_text, objectives, plot_dir):
    axes = plan.axes
    cols = [a.column for a in axes]
    blocks = [("list", [f"vary: {' '.join(plan.settings['vary'])}",
                        f"cases: {', '.join(plan.cases)}",
                        f"design: {plan.settings['design']}"
                        + (f", {plan.settings['samples']} samples, seed {plan.settings['seed']}"
                           if plan.settings["design"] == "lhs" else f", {len(plan.variants)} variants"),
                        f"simulated time per run: {plan.settings['duration_s']:g} s, step "
                        f"{plan.settings['step_ns'] * 1e-9:g} s; indices at t = 13 s or the run's end",
                        f"parameter file: {plan.settings['parameter_file']}",
                        counts_text])]
    converged = [r for r in rows if r.get("converged") is False]
    if plan.settings.get("check_convergence"):
        checked = [r for r in rows if r.get("converged") is not None]
        blocks.append(("p", f"Convergence (half-step repeat): {len(checked) - len(converged)} of {len(checked)} "
                            f"checked rows converged within 2 %."
                       + (" Not converged: " + "; ".join(
                           f"{r['case']} {', '.join(f'{c}={_fmt(r.get(c))}' for c in cols)}: "
                           f"{r.get('convergence_index')} moved {100 * r.get('convergence_max_change', 0):.1f} %"
                           for r in converged[:20]) if converged else "")))
    header = (cols + ["case", "status"] + [_titled(c) for c in _TABLE_INDICES]
              + (["converged"] if plan.settings.get("check_convergence") else []))
    table = [[_fmt(r.get(c)) for c in cols] + [r.get("case", r.get("base_case", "")), r.get("status", "")]
             + [_fmt(r.get(c)) for c in _TABLE_INDICES]
             + ([_fmt(r.get("converged"))] if plan.settings.get("check_convergence") else []) for r in rows]
    note = "Every index of every row is in results.csv / results.json."
    if len(table) > MAX_TABLE_ROWS:
        note = f"The first {MAX_TABLE_ROWS} of {len(table)} rows; every row, with every index, is in results.csv / results.json."
    blocks += [("h2", "Results"), ("p", note),
               ("table", header, table[:MAX_TABLE_ROWS])]
    bad = [r for r in rows if r.get("status") != "ok"]
    if bad:
        blocks += [("h2", "Invalid and failed variants"),
                   ("table", cols + ["case", "status", "reason"],
                    [[_fmt(r.get(c)) for c in cols] + [r.get("case", r.get("base_case", "")), r.get("status"),
                                                        r.get("reason", "")] for r in bad])]
    ok = [r for r in rows if r.get("status") == "ok" and r.get("sv_rms") is not None]
    if ok:
        best = {}
        for r in ok:
            if r["base_case"] not in best or r["sv_rms"] < best[r["base_case"]]["sv_rms"]:
                best[r["base_case"]] = r
        blocks += [("h2", "Lowest SV_RMS per case"),
                   ("table", ["case"] + cols + [_titled(c) for c in ("sv_rms", "t15", "seat_travel_z")],
                    [[r["case"]] + [_fmt(r.get(c)) for c in cols] + [_fmt(r["sv_rms"]), _fmt(r["t15"]),
                                                                     _fmt(r["seat_travel_z"])] for r in best.values()])]
    if objectives:
        table_v = variant_table(rows, axes, objectives)
        design_cols = [a.column for a in axes if not _is_case_axis(a)]
        if table_v:
            front = pareto_front([v for _, v in table_v], objectives)
            blocks += [("h2", f"Pareto front of {objectives[0]} and {objectives[1]}"),
                       ("p", "Each variant's worst value over the cases (largest; smallest for t15); "
                             f"{len(front)} of {len(table_v)} variants are not dominated."),
                       ("table", design_cols + [_titled(o) for o in objectives],
                        [[_fmt(v) for v in table_v[i][0]] + [_fmt(v) for v in table_v[i][1]] for i in front])]
            if plot_dir is not None:
                plot_pareto(plot_dir / "pareto.png", table_v, front, objectives)
                blocks.append(("img", "Pareto front", "plots/pareto.png"))
    if plot_dir is not None and ok:
        blocks.append(("h2", "Plots"))
        for n, axis in enumerate(axes):
            name = f"plots/axis_{n}.png"
            plot_axis(plot_dir / Path(name).name, rows, axis, [a.column for a in axes], plan.settings["design"] == "grid")
            blocks.append(("img", f"every index against {axis.column}", name))
        if plan.settings["design"] == "grid" and len(axes) == 2 and all(len(a.grid()) > 1 for a in axes):
            plot_heatmap(plot_dir / "heatmap_sv_rms.png", rows, axes)
            blocks.append(("img", "SV_RMS over the grid", "plots/heatmap_sv_rms.png"))
    return blocks


def write_sweep_report(directory, plan, store, counts_text="", objectives=None, plots=True):
    """Write ``sweep.md``, ``sweep.html`` and ``plots/*.png`` for the plan's rows in ``store``.

    Parameters
    ----------
    directory : Path
        The sweep's folder.
    plan : SweepPlan
    store : ResultStore
    counts_text : str
        One line on what ran.
    objectives : tuple of two str, optional
        Pareto objectives (:func:`check_objectives`).
    plots : bool
        Draw the figures.
    """
    directory = Path(directory)
    rows = [store.get(k) for k in plan.keys if store.get(k) is not None]
    if plots:
        # the figures appear as a whole folder or not at all (crane_twin.outputs)
        with staged_directory(directory / "plots") as stage:
            blocks = _blocks(plan, rows, counts_text, objectives, stage)
    else:
        blocks = _blocks(plan, rows, counts_text, objectives, None)
    title = "Design sweep"
    atomic_write_text(directory / "sweep.md", _render_md(title, blocks))
    atomic_write_text(directory / "sweep.html", _render_html(title, blocks, directory))
