"""Errors raised by rig_sim for bad input and numerical failure."""

from __future__ import annotations


class ParameterError(ValueError):
    """A parameter is out of its allowed range or otherwise invalid.

    The message always names the field, the offending value and what is allowed.
    """

    def __init__(self, field: str, value: object, allowed: str) -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field}={value!r} is invalid: allowed {allowed}")


class SimulationError(RuntimeError):
    """The integration blew up (non-finite or runaway state); nothing non-finite is written out."""
