"""Simulating one job: the chunk's design rows -> corner parameter sets (impossible geometry reported) -> one
compiled ``run_batch`` call whose blown-up sets come back as ``faults`` (the others are unaffected: each set is
integrated on its own)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .jobs import Failure, Job

if TYPE_CHECKING:
    from rig_sim.engine.run import BatchResult
    from rig_sim.model.params import CornerParams, VehicleParams

__all__ = ["Simulated", "simulate_job", "vehicle"]


@functools.lru_cache(maxsize=4)
def vehicle(path: str) -> VehicleParams:
    """The vehicle file ``path``, loaded once per worker process."""
    from rig_sim.model.params import load_vehicle

    return load_vehicle(path)


@dataclass(frozen=True)
class Simulated:
    """A simulated job: the batch (None if no set could run), which rows ran, and the rows that failed."""

    batch: BatchResult | None
    valid: tuple[bool, ...]
    failures: tuple[Failure, ...]


def corner_of(front: CornerParams, names: tuple[str, ...], row: np.ndarray) -> CornerParams:
    """``front`` with the design row's values (``<field>_deg`` columns in degrees -> radians); validated."""
    vals = {}
    for nm, v in zip(names, row):
        vals[nm[:-4] if nm.endswith("_deg") else nm] = math.radians(float(v)) if nm.endswith("_deg") else float(v)
    return front.replace(**vals)


def simulate_job(job: Job) -> Simulated:
    """Corner parameter sets of the job's rows, run in one ``run_batch`` call (``on_fault="keep"``).

    A row with impossible geometry (``ParameterError`` / ``ValueError`` of the corner) and a set that blew up
    are failures with their exact parameters; an invalid row's slot is filled with the first valid set, so the
    batch keeps its size (the corner model is element-wise: the other sets do not change).
    """
    from rig_sim.engine import run as engine
    from rig_sim.errors import ParameterError
    from rig_sim.model.corner import MacphersonCorner

    veh = vehicle(job.vehicle_path)
    rows = np.asarray(job.X, dtype=float)
    failures: dict[int, Failure] = {}

    def fail(j: int, err: str, msg: str) -> None:
        params = {nm: float(v) for nm, v in zip(job.names, rows[j])}
        failures.setdefault(job.first + j, Failure(job.first + j, job.road, err, msg, params))

    items: list[CornerParams | None] = []
    for j in range(rows.shape[0]):
        try:
            p = corner_of(veh.front, job.names, rows[j])
            MacphersonCorner(p, veh.kinematics)
            items.append(p)
        except (ParameterError, ValueError) as exc:
            items.append(None)
            fail(j, type(exc).__name__, str(exc))
    valid = [p is not None for p in items]
    batch = None
    if any(valid):
        filler = next(p for p in items if p is not None)
        batch = engine.run_batch(job.spec, [p if p is not None else filler for p in items], veh, chunk=job.chunk,
                                 channels=job.bag.outputs, on_fault="keep")
        for i, exc in sorted(batch.faults.items()):
            if valid[i]:
                fail(i, "SimulationError", str(exc))
                valid[i] = False
        if not any(valid):
            batch = None
    return Simulated(batch, tuple(valid), tuple(failures[k] for k in sorted(failures)))
