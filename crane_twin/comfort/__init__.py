"""Operator comfort: ISO 2631-1:1997 and BS 6841:1987 weightings and indices.

numpy and the compiled core's SOS kernel, no ROS; scipy only to design a
rate whose weightings the package does not ship (it ships 1 kHz), for warm
starts and to resample irregular records.  The online comfort node and the
offline analysis both call this package; see docs/comfort.md.

- :mod:`.weighting`  analog weightings and their digital realisation
- :mod:`.filters`    running the sections (the core's SOS kernel)
- :mod:`.metrics`    per-channel indices, accumulated block by block
- :mod:`.presets`    locations, axes, weightings and factors per standard
- :mod:`.combine`    PV, SV and T15 (paper eqs. 3.1-3.4, 4.1)
- :mod:`.guidance`   comfort scale and health guidance
- :mod:`.timebase`   sample checks and :func:`regularize` for time-stamped data
- :mod:`.evaluator`  :class:`ComfortEvaluator` (streaming) and :func:`evaluate` (batch)
"""
from crane_twin.comfort.evaluator import SCHEMA, ComfortEvaluator, evaluate
from crane_twin.comfort.guidance import comfort_scale, health_guidance
from crane_twin.comfort.presets import AXES, LOCATION_PRESETS, LOCATIONS, STANDARDS, SV_LOCATIONS, resolve_presets
from crane_twin.comfort.timebase import check_samples, regularize
from crane_twin.comfort.weighting import (
                                        ERROR_BOUND,
                                        WEIGHTING_NAMES,
                                        WEIGHTINGS,
                                        DigitalWeighting,
                                        analog_response,
                                        design,
                                        error_table,
)

__all__ = [
    "SCHEMA", "ComfortEvaluator", "evaluate", "comfort_scale", "health_guidance", "AXES",
    "LOCATION_PRESETS", "LOCATIONS", "STANDARDS", "SV_LOCATIONS", "resolve_presets",
    "check_samples", "regularize", "ERROR_BOUND", "WEIGHTING_NAMES", "WEIGHTINGS",
    "DigitalWeighting", "analog_response", "design", "error_table",
]
