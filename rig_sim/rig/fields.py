"""What a field of a validated dataclass may hold: unit, meaning, range or choices -- kept on the field itself.

``dataclasses.field(metadata={"spec": FieldSpec(...)})`` (built by :func:`spec_field`) is the one place of a parameter's
range: the dataclass's ``validate()`` checks it with :meth:`FieldSpec.check`, and the nodes' parameter tables, their
``--help`` and their ROS parameter descriptors are generated from it (``rig_sim.nodes.nodeutil.params_of``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from rig_sim.errors import ParameterError, one_of

INF = math.inf


@dataclass(frozen=True)
class FieldSpec:
    """Unit (``"Hz"``, ``"-"``), one-line meaning, and the allowed values of one field.

    Numbers: ``lo`` .. ``hi`` (``-inf`` / ``inf``: unbounded), each end closed unless ``lo_open`` / ``hi_open``;
    ``integer``: only integers. Strings (or a few numbers): ``choices``; ``string``: any text. ``applies``: the
    profiles the field is checked for, when not every test uses it (the dataclass's ``validate`` applies that).
    """

    unit: str
    doc: str
    lo: float = -INF
    hi: float = INF
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False
    choices: tuple = ()
    string: bool = False
    applies: tuple[str, ...] = ()

    @property
    def numeric(self) -> bool:
        """True for a number with a range (not a choice)."""
        return not (self.choices or self.string)

    @property
    def closed(self) -> bool:
        """True when the range is closed and finite at both ends (a ROS descriptor range says it exactly)."""
        return self.numeric and math.isfinite(self.lo) and math.isfinite(self.hi) and not (self.lo_open or
                                                                                          self.hi_open)

    def text(self, name: str = "x") -> str:
        """The allowed values in words, e.g. ``"0 < x <= 1 s"``, ``"> 0 Hz"``, ``"one of servo, ideal"``."""
        if self.choices:
            return one_of(list(self.choices))
        if self.string:
            return "a string"
        unit = "" if self.unit in ("", "-") else f" {self.unit}"
        kind = "an integer" if self.integer else "a finite number"
        lo, hi = self.lo, self.hi
        lo_op, hi_op = ("<" if self.lo_open else "<="), ("<" if self.hi_open else "<=")
        if math.isfinite(lo) and math.isfinite(hi):
            return f"{_num(lo)} {lo_op} {name} {hi_op} {_num(hi)}{unit}"
        if math.isfinite(lo):
            return f"{kind} {'>' if self.lo_open else '>='} {_num(lo)}{unit}"
        if math.isfinite(hi):
            return f"{kind} {'<' if self.hi_open else '<='} {_num(hi)}{unit}"
        return kind + unit

    def check(self, name: str, value: Any) -> Any:
        """``value`` (a float for a float field) if allowed, else ``ParameterError`` naming ``name`` and the range."""
        if self.choices:
            if value not in self.choices or isinstance(value, bool):
                raise ParameterError(name, value, self.text(name.rsplit(".", 1)[-1]))
            return value
        if self.string:
            if not isinstance(value, str):
                raise ParameterError(name, value, "a string")
            return value
        if self.integer:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(name, value, self.text(name.rsplit(".", 1)[-1]))
            v: float = value
        else:
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise ParameterError(name, value, "a finite number") from None
            if not math.isfinite(v):
                raise ParameterError(name, value, "a finite number")
        below = v <= self.lo if self.lo_open else v < self.lo
        above = v >= self.hi if self.hi_open else v > self.hi
        if below or above:
            raise ParameterError(name, value, self.text(name.rsplit(".", 1)[-1]))
        return v


def _num(x: float) -> str:
    """2**32 - 1 as digits, 0.5 as 0.5, 1.0 as 1."""
    return str(int(x)) if float(x).is_integer() else repr(float(x))


def spec_field(default: Any, unit: str, doc: str, **limits: Any) -> Any:
    """A dataclass field with ``default`` and its :class:`FieldSpec` (``limits``: lo, hi, lo_open, ... choices)."""
    return dataclasses.field(default=default, metadata={"spec": FieldSpec(unit, doc, **limits)})


def field_specs(cls: type) -> dict[str, FieldSpec]:
    """name -> FieldSpec of every field of the dataclass ``cls`` that has one, in field order."""
    return {f.name: f.metadata["spec"] for f in dataclasses.fields(cls) if "spec" in f.metadata}
