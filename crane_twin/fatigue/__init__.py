"""Fatigue of the crane's structure: rainflow counting, load spectra, damage-equivalent loads.

ROS-free numerics (:mod:`~crane_twin.fatigue.rainflow`,
:mod:`~crane_twin.fatigue.evaluate`) and the readers of load histories from
bags and ``simulate`` folders (:mod:`~crane_twin.fatigue.sources`).
"""
from crane_twin.fatigue.evaluate import SCHEMA, evaluate_signals, signal_figures
from crane_twin.fatigue.rainflow import N_REF, SLOPES, CycleError, count_cycles, damage_equivalent_range

__all__ = ["SCHEMA", "N_REF", "SLOPES", "CycleError", "count_cycles", "damage_equivalent_range", "evaluate_signals",
           "signal_figures"]
