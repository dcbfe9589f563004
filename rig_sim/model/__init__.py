"""Physics of the 4-poster rig's vehicle (no ROS): the paper's modified Macpherson corner, its kinematics, a
linear quarter car, the full 7-DOF vehicle and linear analysis. SI units throughout. The nonlinear models'
equations and outputs are written once, compiled with numba: ``corner_eqs`` and ``vehicle_eqs``.

The names below are imported on first use (PEP 562): a process that needs only the parameters
(``rig_sim.model.params``: the rig node, the recorder, the analysis) then does not import numba and the compiled
models, about a second of CPU per process.

See docs/model.md for the equations, the sign decisions and the assumed values.
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name -> the module that defines it
_HOME = {
    "MacphersonCorner": "rig_sim.model.corner",
    "FullVehicle": "rig_sim.model.full_vehicle",
    "QuarterCar": "rig_sim.model.quarter_car",
    "CornerParams": "rig_sim.model.params",
    "KinematicsParams": "rig_sim.model.params",
    "LinearCornerParams": "rig_sim.model.params",
    "SensorPosition": "rig_sim.model.params",
    "VehicleParams": "rig_sim.model.params",
    "load_vehicle": "rig_sim.model.params",
}

__all__ = sorted(_HOME)


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'rig_sim.model' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value
