"""Variants of the parameter file and of the load case, by dotted path.

A variant is a mapping ``{path: value}``. A path names

- any numeric leaf of ``config/crane.yaml`` by its dotted key
  (``seat.support_stiffness``, ``cycle.slew_mid_velocity``), or one element of
  an array leaf (``seat.support_stiffness[2]``, ``seat.inertia[0][1]``);
- one axis of the load case (table :data:`CASE_AXES`): ``case.damping``
  (0 = D0, 1 = D1), ``case.friction`` (1, 2), ``case.offset`` (0, 10, 20 cm),
  ``case.load`` (F loaded, E empty). A case axis replaces that field of
  every case of ``--cases``, so ``--cases D1-F2-d20-F --vary case.friction=1,2``
  runs D1-F1-d20-F and D1-F2-d20-F.

A value is a number, or a factor of the file's value as the string ``"x0.5"``;
a factor on a whole array leaf scales every element, a plain number must
name one element. A choice leaf (``cycle.profile.slew.shape``: ``quintic``,
``s_curve``) takes a list of its choices, as a case axis does. The changed tree goes through
:func:`crane_twin.model.parameters.parameters_from_dict`, the validation of
the file itself, so a variant is valid exactly when the equivalent file is.
"""
from __future__ import annotations

import copy
import difflib
import re
from dataclasses import dataclass

import numpy as np

from crane_twin.cases import parse_case
from crane_twin.design.specs import Spec, parse_factor, parse_spec
from crane_twin.errors import ConfigError
from crane_twin.model.parameters import SCHEMA, CraneParameters, parameters_from_dict

__all__ = ["CASE_AXES", "VaryAxis", "numeric_paths", "parse_vary", "check_path", "apply_assignments",
           "resolve_variant", "variant_case"]

#: Case axes: path -> (LoadCase field, {accepted spelling: value}, canonical values, meaning).
CASE_AXES = {
    "case.damping": ("seat_damping", {"0": 0, "1": 1, "d0": 0, "d1": 1}, (0, 1),
                     "seat dampers: 0 = D0 (removed), 1 = D1 (Table 2)"),
    "case.friction": ("friction_set", {"1": 1, "2": 2, "f1": 1, "f2": 2}, (1, 2),
                      "friction set of Table 3: 1 well lubricated, 2 poorly greased"),
    "case.offset": ("offset_cm", {"0": 0, "10": 10, "20": 20, "d0": 0, "d10": 10, "d20": 20}, (0, 10, 20),
                    "load centre-of-gravity offset d [cm]"),
    "case.load": ("loaded", {"f": "F", "e": "E"}, ("F", "E"), "F loaded (970 kg log), E empty grab"),
}

_PATH = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*)((?:\[[^\]]*\])*)$")
_HELP = ("a numeric leaf of config/crane.yaml by its dotted path (seat.support_stiffness), one element "
         "as path[i], a choice leaf (cycle.profile.slew.shape), or a case axis (" + ", ".join(CASE_AXES) + ")")


def _leaves(schema, prefix=""):
    for name, spec in schema.items():
        key = f"{prefix}.{name}" if prefix else name
        if isinstance(spec, dict):
            yield from _leaves(spec, key)
        else:
            yield key, spec


#: Dotted path -> shape of every numeric leaf of the schema; choice leaves (``friction.reading``,
#: ``cycle.profile.*.shape``) are in ``_STRINGS`` with their choices.
_NUMERIC = {key: spec[0] for key, spec in _leaves(SCHEMA) if not (spec[0] and isinstance(spec[0][0], str))}
_STRINGS = {key: spec[0] for key, spec in _leaves(SCHEMA) if spec[0] and isinstance(spec[0][0], str)}


def numeric_paths() -> list:
    """Every numeric leaf's dotted path, in the schema's order."""
    return list(_NUMERIC)


@dataclass(frozen=True)
class Target:
    """What a path points at: a leaf, optionally one element of it."""

    path: str                 # normalised: "seat.inertia[0][1]"
    leaf: str                 # "seat.inertia"
    index: tuple = ()         # (0, 1)
    shape: tuple = ()         # the leaf's shape

    @property
    def is_case(self) -> bool:
        return self.leaf in CASE_AXES

    @property
    def is_choice(self) -> bool:
        """A choice (string) leaf of the file, varied over a list of its choices."""
        return self.leaf in _STRINGS

    @property
    def scalar(self) -> bool:
        """The target is one number (a scalar leaf or one element)."""
        return len(self.index) == len(self.shape)


def _nearest(name):
    pool = list(_NUMERIC) + list(_STRINGS) + list(CASE_AXES)
    near = difflib.get_close_matches(name, pool, n=4, cutoff=0.5)
    if not near:  # a section name, or far off: the leaves of the closest section
        section = difflib.get_close_matches(name.split(".")[0], sorted({p.split(".")[0] for p in pool}), n=1, cutoff=0.4)
        near = [p for p in pool if section and p.split(".")[0] == section[0]][:6]
    return near


def check_path(path: str) -> Target:
    """Parse and check a path.

    Raises
    ------
    ConfigError
        Unknown path (the message lists the nearest valid ones), an index on a
        case axis, a choice leaf or a scalar, or an index out of range.
    """
    text = str(path).strip()
    match = _PATH.match(text)
    if not match:
        raise ConfigError(f"path {text!r} is not a dotted path; a path is {_HELP}")
    leaf, brackets = match.groups()
    if leaf in _STRINGS:
        if brackets:
            raise ConfigError(f"{leaf} is a choice ({', '.join(_STRINGS[leaf])}) and takes no index")
        return Target(leaf, leaf)
    if leaf not in _NUMERIC and leaf not in CASE_AXES:
        near = _nearest(leaf)
        hint = f"; nearest valid paths: {', '.join(near)}" if near else ""
        raise ConfigError(f"unknown path {leaf!r}{hint} (a path is {_HELP})")
    if leaf in CASE_AXES:
        if brackets:
            raise ConfigError(f"{leaf} is a case axis and takes no index")
        return Target(leaf, leaf)
    shape = _NUMERIC[leaf]
    index = []
    for group in re.findall(r"\[([^\]]*)\]", brackets):
        for part in group.split(","):
            try:
                index.append(int(part))
            except ValueError:
                raise ConfigError(f"{text}: index {part!r} is not an integer") from None
    if len(index) > len(shape):
        raise ConfigError(f"{text}: {leaf} has shape {shape or 'scalar'}, so at most {len(shape)} indices")
    for i, (k, n) in enumerate(zip(index, shape)):
        if not 0 <= k < n:
            raise ConfigError(f"{text}: index {k} out of range for axis {i} of {leaf} (0 to {n - 1}; shape {shape})")
    normal = leaf + "".join(f"[{k}]" for k in index)
    return Target(normal, leaf, tuple(index), shape)


@dataclass(frozen=True)
class VaryAxis:
    """One ``--vary PATH=SPEC``.

    Attributes
    ----------
    target : Target
        The checked path.
    spec : Spec or None
        The parsed SPEC of a numeric parameter axis (None for a case axis or a choice leaf).
    choices : tuple
        A case axis's canonical values or a choice leaf's chosen values (empty for a numeric axis).
    """

    target: Target
    spec: Spec | None = None
    choices: tuple = ()

    @property
    def path(self) -> str:
        return self.target.path

    @property
    def column(self) -> str:
        """The results' column of this axis: the path, ``path (x)`` for factors of an array leaf."""
        if self.spec is not None and self.spec.factor and not self.target.scalar:
            return f"{self.path} (x)"
        return self.path

    @property
    def discrete(self) -> bool:
        return self.spec is None or not self.spec.is_range

    def grid(self) -> list:
        """The axis's grid values (numbers, factor strings, or case values)."""
        return list(self.choices) if self.spec is None else self.spec.grid()

    def sample(self, u: float):
        """The value at ``u`` in [0, 1) for a Latin hypercube."""
        if self.spec is None:
            return self.choices[min(int(u * len(self.choices)), len(self.choices) - 1)]
        return self.spec.sample(u)


def _case_choices(target, spec_text):
    field, spellings, canonical, meaning = CASE_AXES[target.leaf]
    out = []
    for entry in spec_text.split(","):
        key = entry.strip().lower()
        if key not in spellings:
            raise ConfigError(f"{target.leaf}={spec_text}: {entry.strip()!r} is not allowed; "
                              f"values: {', '.join(map(str, canonical))} ({meaning}); a case axis takes a list")
        value = spellings[key]
        if value not in out:
            out.append(value)
    return tuple(out)


def parse_vary(text: str) -> VaryAxis:
    """Parse ``PATH=SPEC`` (see :mod:`crane_twin.design.specs` for SPEC).

    Raises
    ------
    ConfigError
        No ``=``, an unknown path (nearest valid ones listed), a SPEC that
        does not parse, or plain values for a whole array leaf.
    """
    text = str(text)
    if "=" not in text:
        raise ConfigError(f"--vary {text!r}: expected PATH=SPEC, e.g. seat.support_stiffness[2]=4e3:16e3:7")
    path, spec_text = (part.strip() for part in text.split("=", 1))
    target = check_path(path)
    if target.is_case:
        return VaryAxis(target, choices=_case_choices(target, spec_text))
    if target.is_choice:
        allowed = _STRINGS[target.leaf]
        chosen = tuple(dict.fromkeys(v.strip() for v in spec_text.split(",")))
        bad = [v for v in chosen if v not in allowed]
        if bad:
            raise ConfigError(f"--vary {text}: {bad[0]!r} is not a choice of {target.leaf}; allowed: "
                              f"{', '.join(allowed)} (a list, e.g. {target.leaf}={','.join(allowed)})")
        return VaryAxis(target, choices=chosen)
    spec = parse_spec(spec_text)
    if not spec.factor and not target.scalar:
        shape = target.shape[len(target.index):]
        raise ConfigError(f"--vary {text}: {target.path} is an array of shape {shape}; give one element "
                          f"({target.path}[0] ...) a value, or scale the whole array by factors (x0.5,x2)")
    return VaryAxis(target, spec)


def _set(raw, target, value):
    node = raw
    for part in target.leaf.split("."):
        node = node[part]
    if target.is_choice:
        if value not in _STRINGS[target.leaf]:
            raise ConfigError(f"{target.path}: {value!r} is not allowed; choices: {', '.join(_STRINGS[target.leaf])}")
        node["value"] = value
        return
    current = np.array(node["value"], dtype=float)
    factor = parse_factor(value) if isinstance(value, str) else None
    if isinstance(value, str) and factor is None:
        raise ConfigError(f"{target.path}: value {value!r} is neither a number nor a factor like x0.5")
    if target.index:
        old = current[target.index]
    else:
        old = current
    if factor is not None:
        new = old * factor
    else:
        if not target.scalar:
            raise ConfigError(f"{target.path}: an array of shape {np.shape(old)}; give one element or a factor")
        new = float(value)
    if target.index:
        current[target.index] = new
        node["value"] = current.tolist()
    else:
        node["value"] = np.asarray(new, dtype=float).tolist()


def apply_assignments(raw: dict, assignments: dict) -> dict:
    """A copy of the parameter tree ``raw`` with the assignments made.

    Parameters
    ----------
    raw : dict
        A parameter tree in ``crane.yaml``'s layout (``CraneParameters.raw``).
    assignments : dict
        ``{path: number | "x<factor>"}``; case axes (``case.*``) are skipped
        here (:func:`variant_case` applies them).

    Returns
    -------
    dict
        The changed tree (not validated; see :func:`resolve_variant`).
    """
    out = copy.deepcopy(raw)
    for path, value in assignments.items():
        target = check_path(path)
        if not target.is_case:
            _set(out, target, value)
    return out


def resolve_variant(base_raw, assignments: dict, source: str = "<variant>") -> CraneParameters:
    """The validated parameters of a variant.

    Parameters
    ----------
    base_raw : dict or CraneParameters
        The base parameter tree.
    assignments : dict
        As for :func:`apply_assignments`.
    source : str
        Recorded as the parameters' source.

    Raises
    ------
    ConfigError
        An unknown path, or the variant's parameters fail the file's
        validation (the message is the validation's reason).
    """
    if isinstance(base_raw, CraneParameters):
        base_raw = base_raw.raw
    return parameters_from_dict(apply_assignments(base_raw, assignments), source)


def variant_case(case, assignments: dict):
    """The load case ``case`` with the case axes of ``assignments`` applied.

    Returns
    -------
    LoadCase
    """
    base = parse_case(case)
    fields = {"seat_damping": int(base.seat_damping), "friction_set": base.friction_set,
              "offset_cm": base.offset_cm, "loaded": "F" if base.loaded else "E"}
    for path, value in assignments.items():
        if path in CASE_AXES:
            field, spellings, canonical, meaning = CASE_AXES[path]
            key = str(value).strip().lower()
            if key not in spellings:
                raise ConfigError(f"{path}: {value!r} is not allowed; values: {', '.join(map(str, canonical))} ({meaning})")
            fields[field] = spellings[key]
    return parse_case(f"D{fields['seat_damping']}-F{fields['friction_set']}-d{fields['offset_cm']}-{fields['loaded']}")
