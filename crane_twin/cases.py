"""The paper's 24 load cases, named ``Dx-Fy-dz-L`` (paper Fig. 4).

``Dx``  seat damping: D0 off, D1 nominal (Table 2)
``Fy``  friction set: F1 well lubricated, F2 poorly greased (Table 3)
``dz``  load centre-of-gravity offset from the grapple axis: 0, 10, 20 cm
``L``   F loaded (970 kg log), E empty grab (the cycle run in reverse)
"""
from dataclasses import dataclass
from itertools import product

from crane_twin.errors import UnknownCaseError

__all__ = ["LoadCase", "CASE_NAMES", "DEFAULT_CASE", "parse_case", "all_cases"]


@dataclass(frozen=True)
class LoadCase:
    """One load case of the paper's study.

    Attributes
    ----------
    name : str
        Canonical name, e.g. ``"D1-F2-d20-F"``.
    seat_damping : bool
        True for D1 (Table 2 dampers), False for D0 (seat dampers removed).
    friction_set : int
        1 or 2 (Table 3).
    offset_cm : int
        Load centre-of-gravity offset d from the grapple axis [cm]: 0, 10 or 20.
    loaded : bool
        True for F (log in the grapple), False for E (empty grab).
    """

    name: str
    seat_damping: bool
    friction_set: int
    offset_cm: int
    loaded: bool

    @property
    def offset_m(self) -> float:
        """Load CoG offset d from the grapple axis [m]."""
        return self.offset_cm / 100.0


def _name(damping, friction, offset, loaded):
    return f"D{int(damping)}-F{friction}-d{offset}-{'F' if loaded else 'E'}"


# Fixed order: D, then F, then d, then L (loaded first), as the paper lists them.
CASE_NAMES = tuple(
    _name(damping, friction, offset, loaded)
    for damping, friction, offset, loaded in product((False, True), (1, 2), (0, 10, 20), (True, False))
)
DEFAULT_CASE = "D1-F2-d20-F"

_CASES = {
    _name(damping, friction, offset, loaded):
        LoadCase(_name(damping, friction, offset, loaded), damping, friction, offset, loaded)
    for damping, friction, offset, loaded in product((False, True), (1, 2), (0, 10, 20), (True, False))
}


def parse_case(name) -> LoadCase:
    """Return the :class:`LoadCase` called ``name``.

    Parameters
    ----------
    name : str or LoadCase
        A case name such as ``"D1-F2-d20-F"`` (case-insensitive), or a LoadCase
        (returned as is).

    Raises
    ------
    UnknownCaseError
        If ``name`` is not one of :data:`CASE_NAMES`; the message lists them.
    """
    if isinstance(name, LoadCase):
        return name
    parts = str(name).strip().split("-")
    if len(parts) == 4:
        # Canonical spelling: upper case except the 'd' of the offset field.
        key = f"{parts[0].upper()}-{parts[1].upper()}-{parts[2].lower()}-{parts[3].upper()}"
        if key in _CASES:
            return _CASES[key]
    raise UnknownCaseError(
        f"unknown load case {name!r}; valid cases (Dx-Fy-dz-L): {', '.join(CASE_NAMES)}"
    )


def all_cases():
    """All 24 :class:`LoadCase` objects in :data:`CASE_NAMES` order."""
    return [_CASES[name] for name in CASE_NAMES]
