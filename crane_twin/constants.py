"""Numbers the whole package shares, defined once: time units, the step, the locations.

The bottom layer: it imports nothing of crane_twin, and every layer may
import it (``test/test_layers.py``).
"""

__all__ = ["NS", "STEP_NS", "STEP_RATE_HZ", "LOCATIONS", "SV_LOCATIONS", "COMFORT_BLOCK_S"]

#: Nanoseconds per second: every stamp and duration of a run is an integer of ns.
NS = 1_000_000_000
#: The RK4 step [ns]: the paper's constant 1e-4 s.
STEP_NS = 100_000
#: Steps per second [Hz]; every output rate divides it.
STEP_RATE_HZ = NS // STEP_NS
#: The four points whose accelerations are published and evaluated, in the paper's order.
LOCATIONS = ("seat_mount", "seat", "backrest", "feet")
#: The locations of ISO 2631-1's seat value (SV): seat, backrest, feet.
SV_LOCATIONS = ("seat", "backrest", "feet")

#: The comfort node's evaluation block [s of simulation time] (config/nodes.yaml
#: comfort.block_s), which the in-process reproduction of its report uses too:
#: 50 ms, where each block costs ~0.4 ms of Python whatever its length.
COMFORT_BLOCK_S = 0.05
