"""Convergence guard: is a result a property of the crane or of the RK4 step?

:func:`check_convergence` repeats a case at half the step (same output
rates, the anti-alias filters designed for the finer input rate) and
compares the comfort indices: SV_RMS and every location's PV_RMS and PV_VDV.
A largest relative change above ``tolerance`` (2 %) marks the result
unconverged. Why it matters: with Table 3's bristle stiffness taken
literally (config/paper_literal.yaml), RK4 at 1e-4 s turns an unresolved
pre-sliding mode into friction chatter that looks like a result
(docs/analysis.md, "Convergence").
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

__all__ = ["ConvergenceCheck", "check_convergence", "compared_indices", "DEFAULT_TOLERANCE", "ABSOLUTE_FLOOR"]

#: Largest relative change of an index at half the step still called converged.
DEFAULT_TOLERANCE = 0.02
#: Index size [m/s² | m/s^1.75] below which changes count relative to it, not
#: to the index: a crane at rest has indices of ~1e-14 (rounding), whose
#: relative changes mean nothing; 1e-3 is far below what a person perceives
#: (ISO 2631-1 Annex C: about 0.015 m/s² weighted).
ABSOLUTE_FLOOR = 1e-3


@dataclass(frozen=True)
class ConvergenceCheck:
    """What halving the step changed.

    Attributes
    ----------
    converged : bool
        ``max_change <= tolerance``.
    max_change : float
        Largest relative change |x(h/2) - x(h)| / max(|x(h)|, 1e-3) over the
        indices [-] (:data:`ABSOLUTE_FLOOR`).
    index : str
        The index that moved most, e.g. ``"pv_rms.seat_mount"`` or ``"sv_rms"``.
    changes : dict
        Relative change of every compared index.
    step_s, half_step_s : float
        The two RK4 steps [s].
    tolerance : float
        The threshold used [-].
    values, half_step_values : dict
        The indices at ``step_s`` and at ``half_step_s`` [m/s² | m/s^1.75].
    """

    converged: bool
    max_change: float
    index: str
    changes: dict
    step_s: float
    half_step_s: float
    tolerance: float = DEFAULT_TOLERANCE
    values: dict = field(default_factory=dict)
    half_step_values: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """JSON-able dict (a non-finite change, from a non-finite index, becomes None)."""
        out = asdict(self)
        out["max_change"] = _finite(self.max_change)
        out["changes"] = {k: _finite(v) for k, v in self.changes.items()}
        return out

    def warning(self) -> str:
        """One line for the user (empty when converged)."""
        if self.converged:
            return ""
        return (f"not converged: {self.index} changes by {_percent(self.max_change)} when the step is halved "
                f"({self.step_s:g} s -> {self.half_step_s:g} s: {self.values.get(self.index):.4g} -> "
                f"{self.half_step_values.get(self.index):.4g}); tolerance {_percent(self.tolerance)}")


def _finite(x):
    return x if math.isfinite(x) else None


def _percent(x):
    return f"{100 * x:.3g} %" if math.isfinite(x) else "inf %"


def compared_indices(report) -> dict:
    """The indices the guard compares, from a comfort report dict.

    Returns
    -------
    dict
        ``{"sv_rms": ..., "pv_rms.<location>": ..., "pv_vdv.<location>": ...}``
        for the report's locations (indices that are None are left out).
    """
    out = {"sv_rms": report.get("sv_rms")}
    for loc, entry in report.get("locations", {}).items():
        out[f"pv_rms.{loc}"] = entry.get("pv_rms")
        out[f"pv_vdv.{loc}"] = entry.get("pv_vdv")
    return {k: float(v) for k, v in out.items() if v is not None}


def _relative_change(base, half):
    return abs(half - base) / max(abs(base), ABSOLUTE_FLOOR)


def check_convergence(params, case, duration_s=None, *, baseline=None, tolerance=DEFAULT_TOLERANCE,
                      step_ns=None) -> ConvergenceCheck:
    """Repeat a case at half the RK4 step and compare its comfort indices.

    Parameters
    ----------
    params : CraneParameters
    case : str or LoadCase
    duration_s : float or None
        Simulated time [s] of the run judged; default the baseline's
        (``run.duration_s``) or ``crane-twin run``'s 14 s. The indices are
        those at min(13 s, duration), as in ``crane-twin run``.
    baseline : dict, optional
        The comfort report already computed at ``step_ns`` (``report.json`` of
        ``crane-twin run``, :func:`crane_twin.runtime.inprocess.simulated_report`),
        so that it is not computed again. Default: computed here.
    tolerance : float
        Largest relative change called converged (default 0.02).
    step_ns : int or None
        The step judged [ns]; default the model's 1e-4 s. It is halved, so it
        must be a multiple of 4 ns that divides the 1 ms output period.

    Returns
    -------
    ConvergenceCheck
    """
    from crane_twin.cycle import RUN_DURATION_S
    from crane_twin.errors import ConfigError
    from crane_twin.model.simulator import DT_NS
    from crane_twin.runtime.inprocess import simulated_report

    if not (isinstance(tolerance, (int, float)) and math.isfinite(tolerance) and tolerance > 0):
        raise ConfigError(f"tolerance must be a positive relative change such as 0.02, got {tolerance!r}")
    step_ns = DT_NS if step_ns is None else step_ns
    if duration_s is None:
        duration_s = ((baseline or {}).get("run") or {}).get("duration_s") or RUN_DURATION_S
    if baseline is None:
        baseline = simulated_report(params, case, duration_s, step_ns=step_ns)
    half = simulated_report(params, case, duration_s, step_ns=step_ns // 2 if step_ns % 4 == 0 else step_ns / 2)
    values, half_values = compared_indices(baseline), compared_indices(half)
    missing = sorted(set(values) ^ set(half_values))
    if missing:
        raise ConfigError(f"the baseline report and the half-step report differ in their indices {missing}; "
                          "give the report of the same case and locations as baseline")
    changes = {k: _relative_change(values[k], half_values[k]) for k in values}
    index = max(changes, key=lambda k: changes[k])
    return ConvergenceCheck(converged=changes[index] <= tolerance, max_change=changes[index], index=index,
                            changes=changes, step_s=step_ns * 1e-9, half_step_s=step_ns * 0.5e-9,
                            tolerance=float(tolerance), values=values, half_step_values=half_values)
