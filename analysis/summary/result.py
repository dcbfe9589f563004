"""The one-test summary's result: :class:`TestSummary`, every number the page shows (``summary.json``)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

__all__ = ["TestSummary"]


@dataclass
class TestSummary:
    """Everything :func:`write_summary` shows; ``to_dict`` is ``summary.json``."""

    bag: str
    test: dict[str, Any]
    rig_parameters: dict[str, Any]
    status: list[dict[str, Any]]
    final_state: str
    fault: dict[str, str] | None
    samples: int
    sample_rate_hz: float
    duration_s: float
    channels: list[dict[str, Any]]
    comfort: dict[str, Any] | None
    step: list[dict[str, Any]]
    resonances: list[dict[str, Any]]
    frf_method: str
    notes: list[str] = field(default_factory=list)
    # arrays for figures and CSV (not in summary.json)
    arrays: dict[str, Any] = field(default_factory=dict, repr=False)
    modes: list[dict[str, Any]] = field(default_factory=list)  # named modes (summary.modes.ModeShape)
    tyre: list[dict[str, Any]] = field(default_factory=list)  # dynamic tyre load per corner (summary.tyre)
    test_rows: list[list[str]] = field(default_factory=list)  # [field, value, unit] of the test's profile
    mimo: list[dict[str, Any]] = field(default_factory=list)  # four-post H1 summary (summary.mimo), if made

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN -> None)."""
        d = asdict(self)
        d.pop("arrays")
        return _clean(d)


def _clean(o: Any) -> Any:
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, (float, np.floating)):
        return None if not math.isfinite(float(o)) else float(o)
    if isinstance(o, np.integer):
        return int(o)
    return o
