"""Physics of the 4-poster rig's vehicle (no ROS): the paper's modified Macpherson corner, its kinematics, a
linear quarter car, the full 7-DOF vehicle and linear analysis. SI units throughout. The nonlinear models'
equations and outputs are written once, compiled with numba: ``corner_eqs`` and ``vehicle_eqs``.

See docs/model.md for the equations, the sign decisions and the assumed values.
"""

from rig_sim.model.corner import MacphersonCorner
from rig_sim.model.full_vehicle import FullVehicle
from rig_sim.model.params import (
    CornerParams,
    KinematicsParams,
    LinearCornerParams,
    SensorPosition,
    VehicleParams,
    load_vehicle,
)
from rig_sim.model.quarter_car import QuarterCar

__all__ = [
    "CornerParams",
    "FullVehicle",
    "KinematicsParams",
    "LinearCornerParams",
    "MacphersonCorner",
    "QuarterCar",
    "SensorPosition",
    "VehicleParams",
    "load_vehicle",
]
