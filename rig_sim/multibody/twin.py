"""``Twin``: one compiled MuJoCo corner and what the runner needs to read it (sensor slices, static values)."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

#: sensors every twin defines (name -> MJCF sensor element, object type, object, component read)
SENSORS = {
    "acc_zs": ("framelinacc", "site", "body", 2),  # sprung-mass vertical acceleration minus gravity [m/s^2]
    "theta_ddot": ("frameangacc", "site", "arm", 0),  # arm angular acceleration about x [rad/s^2]
    "zq": ("framepos", "site", "q", 2),  # ball joint q height in the corner frame [m]
    "zq_dot": ("framelinvel", "site", "q", 2),  # its vertical velocity [m/s]
    "tyre_force": ("actuatorfrc", None, "tyre", 0),  # vertical tyre load on the wheel [N] (+ compression)
}


@dataclass
class Twin:
    """A compiled corner model (``mujoco.MjModel``) with the facts its runner needs.

    ``name``: what it is (for tables and messages); ``zq0`` static height of q [m]; ``tyre_static`` static tyre
    load [N] (0 when the model works about equilibrium without gravity); ``strut_joint``: name of the strut slide
    joint (None for the paper corner, whose strut is a tendon); ``strut_limits`` (compression, extension) [m] of
    the strut travel from static, None = unlimited; ``closure``: the model closes a loop (ball joint q) and
    has the sensors ``gap_arm``/``gap_knuckle`` (the two sides of that joint); ``xml``: its MJCF text.
    """

    name: str
    model: mujoco.MjModel
    xml: str
    zq0: float
    tyre_static: float = 0.0
    strut_joint: str | None = None
    strut_limits: tuple[float, float] | None = None
    closure: bool = False
    info: dict = field(default_factory=dict)

    def sensor(self, name: str) -> slice:
        """Slice of ``name``'s values in ``sensordata``."""
        s = self.model.sensor(name)
        a = int(s.adr[0])
        return slice(a, a + int(s.dim[0]))

    def qpos_index(self, joint: str) -> int:
        """Index of a (1-DOF) joint's position in qpos."""
        return int(self.model.joint(joint).qposadr[0])

    def dof_index(self, joint: str) -> int:
        """Index of a (1-DOF) joint's velocity in qvel."""
        return int(self.model.joint(joint).dofadr[0])


def add_sensors(sensor_el, closure: bool) -> None:
    """The sensors of :data:`SENSORS` (and both sides of a closed loop's joint) into ``<sensor>``."""
    from rig_sim.multibody.mjcf import sub

    for name, (tag, objtype, obj, _) in SENSORS.items():
        if objtype is None:
            sub(sensor_el, tag, name=name, actuator=obj)
        else:
            sub(sensor_el, tag, name=name, objtype=objtype, objname=obj)
    if closure:
        sub(sensor_el, "framepos", name="gap_arm", objtype="site", objname="q")
        sub(sensor_el, "framepos", name="gap_knuckle", objtype="site", objname="q_k")


def compile_xml(xml: str, what: str) -> mujoco.MjModel:
    """``MjModel.from_xml_string``; a compile error becomes a one-line ``ParameterError`` naming ``what``."""
    from rig_sim.errors import ParameterError

    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise ParameterError(what, "MJCF", f"a model MuJoCo compiles ({str(exc).splitlines()[0]})") from exc


def read_component(twin: Twin, sens: np.ndarray, name: str) -> np.ndarray:
    """The component of sensor ``name`` that :data:`SENSORS` reads, from sensordata rows (..., nsensordata)."""
    comp = SENSORS[name][3]
    return sens[..., twin.sensor(name)][..., comp]
