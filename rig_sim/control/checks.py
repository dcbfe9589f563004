"""One validator for the settings dataclasses of rig control (identification, iteration, random control).

A setting is described once by a ``Field`` (name, range, integer or real, unit, what 0 means) and checked by
``check_fields``; the error is the project's one-line ``ParameterError`` naming the field and its range, e.g.
``gain=3.0 is invalid: allowed 0 < gain <= 2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rig_sim.errors import ParameterError


@dataclass(frozen=True)
class Field:
    """A numeric setting: ``lo`` .. ``hi`` (``lo_open`` / ``hi_open``: that bound itself excluded; ``hi`` None: no
    upper bound), ``integer``,
    ``unit`` for the message, ``note`` appended to it (e.g. what 0 means)."""

    name: str
    lo: float
    hi: float | None = None
    integer: bool = False
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ""
    note: str = ""

    def allowed(self) -> str:
        """The allowed range as the user reads it."""
        unit = f" {self.unit}" if self.unit else ""
        kind = "an integer " if self.integer else ""
        if self.hi is None:
            text = f"{kind}{'>' if self.lo_open else '>='} {self.lo:g}{unit}"
        elif self.lo_open or self.hi_open:
            text = (f"{kind}{self.lo:g} {'<' if self.lo_open else '<='} {self.name.rsplit('.', 1)[-1]} "
                    f"{'<' if self.hi_open else '<='} {self.hi:g}{unit}")
        else:
            text = f"{kind}{self.lo:g} .. {self.hi:g}{unit}"
        return f"{text} ({self.note})" if self.note else text

    def ok(self, v) -> bool:
        """Whether ``v`` is inside the range (an int for an integer field; finite otherwise)."""
        if self.integer:
            if isinstance(v, bool) or not isinstance(v, int):
                return False
        elif isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            return False
        above = v > self.lo if self.lo_open else v >= self.lo
        return above and (self.hi is None or (v < self.hi if self.hi_open else v <= self.hi))


def check_fields(obj, fields: tuple[Field, ...], prefix: str = "") -> None:
    """Raise ``ParameterError(prefix + name, value, range)`` for the first field of ``obj`` outside its range."""
    for fd in fields:
        v = getattr(obj, fd.name)
        if not fd.ok(v):
            raise ParameterError(prefix + fd.name, v, fd.allowed())
