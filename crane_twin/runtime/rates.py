"""The integration rate and the output rates allowed by it, without importing the model.

Kept apart from :mod:`crane_twin.runtime.pipeline` so that nodes that only
check rates (comfort, recorder) do not load the compiled model at start-up.
Both it and the model's step come from :mod:`crane_twin.constants`, so they agree by construction.
"""
from crane_twin.constants import STEP_RATE_HZ

__all__ = ["STEP_RATE_HZ", "allowed_rates"]


def allowed_rates():
    """Output rates [Hz] that divide the integration rate (``STEP_RATE_HZ``)."""
    return [r for r in range(1, STEP_RATE_HZ + 1) if STEP_RATE_HZ % r == 0]
