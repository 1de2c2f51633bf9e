"""Load and validate ``config/crane.yaml``: every physical parameter of the model.

Each leaf of the file is ``{value: ..., unit: ..., origin: ...}``. The schema
below lists every key with its shape, unit and allowed range; anything
missing, unknown, of the wrong type or shape, non-finite, out of range, or an
inertia tensor that is not symmetric positive definite (or violates the
triangle inequality) raises :class:`crane_twin.errors.ConfigError` naming the
key and the allowed values.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from crane_twin.drives import motion_distance, motion_spans, s_curve_min_jerk
from crane_twin.errors import ConfigError
from crane_twin.safeyaml import load_yaml_file
from crane_twin.share import share_file

__all__ = ["CraneParameters", "load_parameters", "default_config_path", "SCHEMA"]

INF = math.inf
_INERTIA = ((3, 3), "kg*m^2", -INF, INF, "inertia")  # products of inertia may be negative
#: Velocity-profile families of a motion (crane_twin.cycle): the quintic of the paper's
#: cycle, or a jerk-limited S-curve.
PROFILE_SHAPES = ("quintic", "s_curve")


def _body(mass_max):
    return {
        "mass": ((), "kg", 0.0, mass_max, "positive"),
        "com": ((3,), "m", -20.0, 20.0, None),
        "inertia": _INERTIA,
    }


# key path -> (shape, unit, min, max, extra check); str-valued keys have a tuple of choices.
SCHEMA = {
    "gravity": ((), "m/s^2", 0.0, 30.0, None),
    "base": {
        **_body(1e6),
        "support_points": ((8, 3), "m", -20.0, 20.0, None),
        "support_stiffness": ((3,), "N/m", 0.0, 1e10, "positive"),
        "support_damping": ((3,), "N*s/m", 0.0, 1e8, None),
    },
    "links": {
        "lengths": ((4,), "m", 0.0, 20.0, "positive"),
        "jib_length": ((), "m", 0.0, 20.0, "positive"),
        "telescope_stroke": ((), "m", 0.0, 20.0, None),
        **{name: _body(1e5) for name in ("column", "boom", "jib", "telescope", "hanger", "rotator", "grapple")},
    },
    "load": {
        "mass": ((), "kg", 0.0, 1e5, "positive"),
        "length": ((), "m", 0.0, 30.0, "positive"),
        "diameter": ((), "m", 0.0, 5.0, "positive"),
        "com_depth": ((), "m", -5.0, 5.0, None),
    },
    "seat": {
        **_body(1e4),
        "seat_points": ((4, 3), "m", -5.0, 5.0, None),
        "column_points": ((4, 3), "m", -5.0, 5.0, None),
        "support_stiffness": ((3,), "N/m", 0.0, 1e9, "positive"),
        "support_damping": ((3,), "N*s/m", 0.0, 1e7, None),
    },
    "drives": {
        "stiffness": ((5,), "N*m/rad | N/m", 0.0, 1e10, "positive"),
        "damping": ((5,), "N*m*s/rad | N*s/m", 0.0, 1e9, None),
    },
    "friction": {
        "reading": (("force", "coefficient"), "-"),
        "set1_mu_k": ((7,), "-", 0.0, 2.0, "positive"),
        "set1_mu_s": ((7,), "-", 0.0, 2.0, "positive"),
        "set2_mu_k": ((7,), "-", 0.0, 2.0, "positive"),
        "set2_mu_s": ((7,), "-", 0.0, 2.0, "positive"),
        "transition_velocity": ((7,), "rad/s | m/s", 0.0, 10.0, "positive"),
        "sigma0": ((7,), "N*m/rad | N/m", 0.0, 1e12, "positive"),
        "sigma1": ((7,), "N*m*s/rad | N*s/m", 0.0, 1e9, None),
        "sigma2": ((7,), "N*m*s/rad | N*s/m", 0.0, 1e9, None),
        "pin_radius": ((7,), "m", 0.0, 5.0, "positive"),
        "axial_factor": ((7,), "-", 0.0, 10.0, None),
        "span": ((7,), "m", 0.0, 10.0, "positive"),
        "presliding_stiffness_max": ((7,), "N*m/rad | N/m", 0.0, 1e15, "positive"),
        "telescope_length": ((), "m", 0.0, 20.0, None),
    },
    "points": {name: ((3,), "m", -10.0, 10.0, None) for name in ("seat_mount", "seat", "backrest", "feet")},
    "cycle": {
        "slew": ((2,), "rad", -10.0, 10.0, None),
        "slew_times": ((3,), "s", 0.0, 1000.0, "increasing"),
        "slew_mid_velocity": ((), "rad/s", -5.0, 5.0, None),
        "boom": ((), "rad", -3.2, 3.2, None),
        "jib": ((2,), "rad", -3.2, 3.2, None),
        "lift_times": ((2,), "s", 0.0, 1000.0, "increasing"),
        "lower_times": ((2,), "s", 0.0, 1000.0, "increasing"),
        "telescope": ((2,), "m", 0.0, 30.0, None),
        "telescope_times": ((2,), "s", 0.0, 1000.0, "increasing"),
        "rotator": ((), "rad", -10.0, 10.0, None),
        "end_time": ((), "s", 0.0, 1000.0, "positive"),
        # Drive functions of the four motions (crane_twin.cycle): the velocity profile's shape
        # family, the S-curve's jerk limit and a time scaling of the motion about its start.
        "profile": {
            motion: {
                "shape": (PROFILE_SHAPES, "-"),
                "jerk": ((), jerk_unit, 0.0, 1e4, "positive"),
                "time_scale": ((), "-", 0.2, 5.0, "positive"),
            }
            for motion, jerk_unit in (("slew", "rad/s^3"), ("lift", "rad/s^3"), ("lower", "rad/s^3"),
                                      ("telescope", "m/s^3"))
        },
    },
}


def default_config_path() -> Path:
    """Path of the default ``crane.yaml``: the source tree's ``config/`` if
    running from a checkout, else the installed share folder (:func:`crane_twin.share.share_file`)."""
    return share_file("config/crane.yaml")


def _shown(value, limit=160):
    """``repr(value)`` cut to ``limit`` characters: a message stays one readable line
    whatever a hostile file holds (a whole file parsed as one string, a huge array)."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def _check_leaf(key, spec, leaf):
    if not isinstance(leaf, dict) or set(leaf) != {"value", "unit", "origin"}:
        raise ConfigError(f"{key}: expected a mapping with exactly 'value', 'unit', 'origin', got {_shown(leaf)}")
    if not isinstance(leaf["origin"], str) or not leaf["origin"].strip():
        raise ConfigError(f"{key}.origin: must be a non-empty string (paper table or 'estimate: reason')")
    unit = spec[1]
    if str(leaf["unit"]) != unit:
        raise ConfigError(f"{key}.unit: expected {unit!r}, got {_shown(leaf['unit'])}")
    value = leaf["value"]
    if isinstance(spec[0], tuple) and spec[0] and isinstance(spec[0][0], str):
        if value not in spec[0]:
            raise ConfigError(f"{key}: must be one of {', '.join(spec[0])}, got {_shown(value)}")
        return value
    shape, _, lo, hi, extra = spec

    def bad_type():
        expected = "a number" if shape == () else f"an array of numbers of shape {shape}"
        return ConfigError(f"{key}: expected {expected}, got {_shown(value)}")

    try:
        flat = np.asarray(value)
    except Exception as exc:  # ragged lists
        raise bad_type() from exc
    if flat.dtype == object or flat.dtype.kind not in "iuf" or flat.shape != shape:
        raise bad_type()
    if isinstance(value, bool) or (flat.dtype.kind == "b"):
        raise bad_type()
    array = flat.astype(float)
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{key}: must be finite, got {_shown(value)}")
    lo_ok = array > lo if extra == "positive" else array >= lo
    if not np.all(lo_ok & (array <= hi)):
        bracket = "(" if extra == "positive" else "["
        raise ConfigError(f"{key}: out of range, allowed {bracket}{lo:g}, {hi:g}], got {_shown(value)}")
    if extra == "increasing" and not np.all(np.diff(array) > 0):
        raise ConfigError(f"{key}: times must be strictly increasing, got {_shown(value)}")
    if extra == "inertia":
        if not np.allclose(array, array.T, rtol=0, atol=1e-9 * max(1.0, np.abs(array).max())):
            raise ConfigError(f"{key}: inertia tensor must be symmetric, got {_shown(value)}")
        eig = np.linalg.eigvalsh(array)
        if eig[0] <= 0:
            raise ConfigError(f"{key}: inertia tensor must be positive definite (eigenvalues {eig}), got {_shown(value)}")
        a, b, c = eig
        if a + b < c * (1 - 1e-9):
            raise ConfigError(f"{key}: principal moments {eig} violate the triangle inequality I1 + I2 >= I3 of a real body")
    return float(array) if shape == () else array


def _validate(tree, schema, prefix=""):
    if not isinstance(tree, dict):
        raise ConfigError(f"{prefix or 'top level'}: expected a mapping, got {_shown(tree)}")
    missing = [k for k in schema if k not in tree]
    if missing:
        raise ConfigError(f"{prefix + '.' if prefix else ''}{missing[0]}: missing key (required keys here: {', '.join(schema)})")
    unknown = [k for k in tree if k not in schema]
    if unknown:
        raise ConfigError(f"{prefix + '.' if prefix else ''}{unknown[0]}: unknown key (allowed: {', '.join(schema)})")
    out = {}
    for name, spec in schema.items():
        key = f"{prefix}.{name}" if prefix else name
        out[name] = _validate(tree[name], spec, key) if isinstance(spec, dict) else _check_leaf(key, spec, tree[name])
    return out


def _cross_checks(values):
    cyc, links = values["cycle"], values["links"]
    lo, hi = links["jib_length"], links["jib_length"] + links["telescope_stroke"]
    for z in cyc["telescope"]:
        if not lo - 1e-12 <= z <= hi + 1e-12:
            raise ConfigError(f"cycle.telescope: {z} m outside the telescope's range [{lo:g}, {hi:g}] m "
                              "(links.jib_length + links.telescope_stroke)")
    spans = motion_spans(cyc)
    late = [m for m, (t0, t1) in spans.items() if t1 > cyc["end_time"] + 1e-12]
    if late:
        m = late[0]
        raise ConfigError(f"cycle: every motion must end by cycle.end_time = {cyc['end_time']:g} s; the {m} ends at "
                          f"{spans[m][1]:g} s (its times x cycle.profile.{m}.time_scale "
                          f"{cyc['profile'][m]['time_scale']:g})")
    if spans["lift"][1] > spans["lower"][0]:
        raise ConfigError(f"cycle.lower_times: lowering must start after the lift ends (cycle.lift_times, "
                          f"x cycle.profile.lift.time_scale: {spans['lift'][1]:g} s)")
    for motion, (t0, t1) in spans.items():
        prof = cyc["profile"][motion]
        need = s_curve_min_jerk(motion_distance(cyc, motion), t1 - t0)
        if prof["shape"] == "s_curve" and prof["jerk"] < need * (1 - 1e-12):
            raise ConfigError(f"cycle.profile.{motion}.jerk: {prof['jerk']:g} is too low for an S-curve of the {motion} "
                              f"({motion_distance(cyc, motion):g} in {t1 - t0:g} s); allowed [{need:.4g}, 1e4] "
                              f"(32 distance / duration^3, the triangular-acceleration S-curve)")
    for s in (1, 2):
        if np.any(values["friction"][f"set{s}_mu_s"] < values["friction"][f"set{s}_mu_k"]):
            raise ConfigError(f"friction.set{s}_mu_s: static coefficients must be >= the kinetic ones (friction.set{s}_mu_k)")


@dataclass(frozen=True)
class CraneParameters:
    """Validated physical parameters (SI units), as nested dicts of floats / numpy arrays.

    Use ``params["seat"]["mass"]`` etc.; ``source`` is the file it came from.
    """

    values: dict
    raw: dict = field(repr=False)
    source: str = ""

    def __getitem__(self, key):
        return self.values[key]

    def to_dict(self) -> dict:
        """Plain, JSON-able copy of the file's content (value, unit, origin per key)."""
        return copy.deepcopy(self.raw)

    def replaced(self, path: str, value) -> CraneParameters:
        """A validated copy with the leaf at dotted ``path`` (e.g. ``"seat.mass"``) set to ``value``."""
        raw = copy.deepcopy(self.raw)
        node = raw
        parts = path.split(".")
        for part in parts[:-1]:
            node = node[part]
        if parts[-1] not in node:
            raise ConfigError(f"{path}: unknown key")
        node[parts[-1]]["value"] = value.tolist() if isinstance(value, np.ndarray) else value
        return parameters_from_dict(raw, self.source)


def parameters_from_dict(raw: dict, source: str = "<dict>") -> CraneParameters:
    """Validate a parsed parameter tree (same layout as ``crane.yaml``)."""
    values = _validate(raw, SCHEMA)
    _cross_checks(values)
    return CraneParameters(values=values, raw=copy.deepcopy(raw), source=source)


def load_parameters(path=None) -> CraneParameters:
    """Load and validate a parameter file.

    Parameters
    ----------
    path : str or Path, optional
        A YAML file in ``config/crane.yaml``'s format; default that file.

    Raises
    ------
    ConfigError
        The file is missing, unreadable, too large, not UTF-8 or not valid
        YAML (:mod:`crane_twin.safeyaml`: also anchors/aliases, too deep
        nesting, duplicate keys), or a key is missing, unknown, of the wrong
        type, non-finite or out of range.
    """
    path = Path(path) if path is not None else default_config_path()
    # Bounded and strict (size, no aliases, depth, UTF-8, duplicate keys):
    # every message is one line naming the file.
    raw = load_yaml_file(path, error=ConfigError, what="parameter file")
    try:
        return parameters_from_dict(raw, str(path))
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
