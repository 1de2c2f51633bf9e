"""Designs of experiments over the axes of a study, and the study's option table.

``grid``: every combination of the axes' values, the first axis varying
slowest. ``lhs``: a Latin hypercube of N samples from
:class:`scipy.stats.qmc.LatinHypercube` seeded with ``--seed``: each axis is
cut into N equal strata and each stratum holds exactly one sample, so N
samples cover every axis evenly however many axes there are (a grid needs
n^d runs for n values per axis). A range is sampled continuously (evenly in
log with ``:log``); a list (and a case axis) by its entries, stratum
``floor(u * entries)``.
"""
from __future__ import annotations

import itertools
import math

from crane_twin.errors import ConfigError

__all__ = ["DESIGNS", "OPTIONS", "check_option", "design_points", "grid", "latin_hypercube"]

#: Design name -> what it runs.
DESIGNS = {
    "grid": "every combination of the axes' values",
    "lhs": "a seeded Latin hypercube of --samples points",
}

#: Option -> (type, min, max, meaning). Like the parameter file's schema: every
#: check of a sweep option is this table, and its errors quote it.
OPTIONS = {
    "samples": (int, 1, 100_000, "points of --design lhs"),
    "seed": (int, 0, 2 ** 32 - 1, "seed of --design lhs or of the optimiser"),
    "jobs": (int, 1, 1024, "worker processes at once"),
    "duration": (float, 1.0, 1000.0, "simulated time per run [s] (at least one 1 s running-RMS window)"),
    "grid_points": (int, 1, 100_000, "variants of a grid (the product of the axes' counts)"),
    # crane-twin optimize
    "budget": (int, 1, 100_000, "trials, each one variant over every case"),
    "batch": (int, 1, 1024, "trials evaluated at once"),
}


def check_option(name: str, value):
    """``value`` checked against :data:`OPTIONS`; returns it as the option's type.

    Raises
    ------
    ConfigError
        Wrong type or out of range; the message names the option and its range.
    """
    kind, lo, hi, meaning = OPTIONS[name]
    flag = f"--{name.replace('_', '-')}"
    try:
        typed = kind(value)
        if kind is int and typed != float(value):
            raise ValueError
    except (TypeError, ValueError):
        raise ConfigError(f"{flag} ({meaning}) must be {'an integer' if kind is int else 'a number'} "
                          f"from {lo:g} to {hi:g}, got {value!r}") from None
    if not (math.isfinite(typed) and lo <= typed <= hi):
        raise ConfigError(f"{flag} ({meaning}) must be from {lo:g} to {hi:g}, got {value!r}")
    return typed


def _check_axes(axes):
    if not axes:
        raise ConfigError("give at least one --vary PATH=SPEC")
    paths = [a.path for a in axes]
    twice = sorted({p for p in paths if paths.count(p) > 1})
    if twice:
        raise ConfigError(f"--vary {twice[0]} is given more than once; give one SPEC per path")


def grid(axes) -> list:
    """Every combination: a list of ``{path: value}``, the first axis varying slowest."""
    _check_axes(axes)
    values = [a.grid() for a in axes]
    count = math.prod(len(v) for v in values)
    check_option("grid_points", count)
    return [dict(zip((a.path for a in axes), combo)) for combo in itertools.product(*values)]


def latin_hypercube(axes, samples: int, seed: int) -> list:
    """``samples`` points of a seeded Latin hypercube over the axes: a list of ``{path: value}``."""
    from scipy.stats import qmc

    _check_axes(axes)
    samples = check_option("samples", samples)
    seed = check_option("seed", seed)
    u = qmc.LatinHypercube(d=len(axes), seed=seed).random(samples)
    return [{a.path: a.sample(float(p[i])) for i, a in enumerate(axes)} for p in u]


def design_points(axes, design: str = "grid", samples=None, seed=0) -> list:
    """The variants of a design: ``grid(axes)`` or ``latin_hypercube(axes, samples, seed)``.

    Raises
    ------
    ConfigError
        An unknown design, ``--samples`` with a grid or missing for lhs, or
        an option out of range.
    """
    if design not in DESIGNS:
        raise ConfigError(f"--design {design!r} unknown; choose one of: "
                          + "; ".join(f"{k} ({v})" for k, v in DESIGNS.items()))
    if design == "grid":
        if samples is not None:
            raise ConfigError("--samples is for --design lhs; a grid runs every combination of the axes")
        return grid(axes)
    if samples is None:
        raise ConfigError("--design lhs needs --samples N (points of the Latin hypercube)")
    return latin_hypercube(axes, samples, seed)
