"""Parameter declaration with descriptors, checks shared by the nodes, and a
set-parameters callback that rejects bad values with a reason.

Each node declares its parameters once, through :class:`ParameterSet`, and
reads them once. A bad value at start-up raises
:class:`crane_twin.errors.ConfigError` naming the parameter and the allowed
values (the node's ``main`` prints it as one line and exits 2); a bad value
set at run time is rejected by the callback with the same message.
"""
from __future__ import annotations

import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

from crane_twin.errors import ConfigError
from crane_twin.runtime.rates import STEP_RATE_HZ, allowed_rates

__all__ = ["ParameterSet", "check_rate", "check_positive", "check_choice", "rate_reason"]


def rate_reason(name, value):
    """None if ``value`` [Hz] divides the 10 kHz step rate, else the reason."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1 or STEP_RATE_HZ % value:
        rates = ", ".join(str(r) for r in allowed_rates())
        return (f"parameter '{name}' = {value!r}: must be a rate in Hz that divides the "
                f"{STEP_RATE_HZ} Hz integration rate; allowed: {rates}")
    return None


def check_rate(name, value):
    reason = rate_reason(name, value)
    if reason:
        raise ConfigError(reason)
    return value


def check_positive(name, value, allow_zero=False, meaning=""):
    ok = math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"parameter '{name}' = {value!r}: must be a finite number {bound}{meaning}")
    return value


def check_choice(name, value, choices):
    if value not in choices:
        raise ConfigError(f"parameter '{name}' = {value!r}: allowed values are {', '.join(map(str, choices))}")
    return value


def _first_line(error):
    return str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__


class ParameterSet:
    """Declares a node's parameters with descriptors and validates changes.

    Parameters
    ----------
    node : rclpy.node.Node
    """

    def __init__(self, node):
        self.node = node
        self._checks = {}
        node.add_on_set_parameters_callback(self._on_set)

    def declare(self, name, default, description, *, read_only=True, check=None, int_range=None,
                float_range=None, constraints=""):
        """Declare ``name`` and return its (validated) value.

        Parameters
        ----------
        check : callable(name, value), optional
            Raises ConfigError for a bad value; used at start-up and on every change.
        int_range, float_range : (from, to), optional
            Range in the descriptor (rclpy enforces it on changes; checked here at start-up too).
        """
        descriptor = ParameterDescriptor(description=description, read_only=read_only,
                                         additional_constraints=constraints)
        if int_range is not None:
            descriptor.integer_range = [IntegerRange(from_value=int_range[0], to_value=int_range[1], step=0)]
        if float_range is not None:
            descriptor.floating_point_range = [FloatingPointRange(from_value=float(float_range[0]),
                                                                  to_value=float(float_range[1]), step=0.0)]

        def full_check(n, v):
            rng = int_range or float_range
            if rng is not None and isinstance(v, (int, float)) and not isinstance(v, bool):
                if not (rng[0] <= v <= rng[1]) or (isinstance(v, float) and not math.isfinite(v)):
                    raise ConfigError(f"parameter '{n}' = {v!r}: allowed range is [{rng[0]}, {rng[1]}]")
            if check is not None:
                check(n, v)

        self._checks[name] = full_check
        try:
            value = self.node.declare_parameter(name, default, descriptor).value
        except InvalidParameterValueException as error:
            # rclpy runs our set-parameters callback (and the descriptor's
            # range) on the start-up value: keep the reason, drop the wrapping.
            text = _first_line(error)
            reason = text.split("Reason: ", 1)[-1]
            if reason.endswith(f": {name}"):
                reason = reason[: -len(name) - 2]
            if not reason.startswith("parameter '"):
                rng = int_range or float_range
                reason = f"parameter '{name}': {reason}" + (
                    f"; allowed range is [{rng[0]}, {rng[1]}]" if rng is not None else "")
            raise ConfigError(reason) from None
        except InvalidParameterTypeException as error:
            text = _first_line(error)
            if text.endswith(f": {name}"):
                text = text[: -len(name) - 2]
            raise ConfigError(f"parameter '{name}': {text}") from None
        full_check(name, value)
        return value

    def _on_set(self, params):
        for p in params:
            check = self._checks.get(p.name)
            if check is None:
                continue
            try:
                check(p.name, p.value)
            except ConfigError as error:
                return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)
