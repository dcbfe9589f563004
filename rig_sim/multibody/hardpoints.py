"""3-D hard points, link masses and strut limits of the Macpherson twin, from the vehicle YAML's ``multibody``
section (config/vehicles/logan.yaml: every value with unit and source).

Corner frame of ``rig_sim.model.kinematics``: origin at the arm pivot o, x rearward, y outboard, z up, at static
equilibrium. Points: o (arm pivot), ``arm_axis`` (its hinge direction), q (lower ball joint), s (the point of the
knuckle on the strut axis where it meets the arm statically -- the modified model's p), w (top mount), the wheel
centre and the tyre contact patch. The static geometry must be Table 1's: :func:`check_table1` derives A, B, C,
alpha, theta0 and l0 (front view, Eqs 7-8) from the points and names the point that disagrees.

:meth:`MultibodyParams.for_corner` re-derives q, s and w from another ``CornerParams`` (a Monte Carlo design),
moving what is rigid with the knuckle (wheel centre, contact, knuckle cg) with q and keeping the arm and rod
centres of mass at their fractions of o-q and s-w.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rig_sim.errors import ParameterError, read_yaml_file
from rig_sim.model.params import CornerParams, KinematicsParams, default_vehicle_path

POINTS = ("o", "arm_axis", "q", "s", "w", "wheel_centre", "contact")
BODIES = ("arm", "knuckle", "rod")
LIMITS = ("strut_compression", "strut_extension")
#: agreement the hard points must have with Table 1 (m for lengths, rad for angles)
TABLE1_TOL = 1e-6
_WHERE = "multibody"


@dataclass(frozen=True)
class LinkBody:
    """A link's mass [kg], centre of mass ``cg`` (3,) [m, corner frame] and principal inertia (3,) about it
    [kg m^2] (axes of the corner frame)."""

    mass: float
    cg: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class MultibodyParams:
    """Hard points (name -> (3,) [m]; ``arm_axis`` a direction), link bodies, strut limits [m] from static."""

    points: dict
    bodies: dict
    strut_compression: float
    strut_extension: float

    def point(self, name: str) -> np.ndarray:
        """Hard point ``name`` (3,) [m]."""
        return np.asarray(self.points[name], dtype=float)

    def for_corner(self, p: CornerParams, kin: KinematicsParams) -> MultibodyParams:
        """The same linkage with q, s, w re-derived from ``p`` (A, B, C, alpha, theta0) and ``kin.top_mount_x``."""
        q, s, w = table1_points(p, kin)
        dq = q - self.point("q")
        pts = dict(self.points, q=q, s=s, w=w)
        for name in ("wheel_centre", "contact"):
            pts[name] = self.point(name) + dq
        arm, knuckle, rod = (self.bodies[b] for b in BODIES)
        f_arm = _fraction(arm.cg, self.point("o"), self.point("q"))
        f_rod = _fraction(rod.cg, self.point("s"), self.point("w"))
        bodies = {"arm": dataclasses.replace(arm, cg=self.point("o") + f_arm * (q - self.point("o"))),
                  "knuckle": dataclasses.replace(knuckle, cg=knuckle.cg + dq),
                  "rod": dataclasses.replace(rod, cg=s + f_rod * (w - s))}
        return dataclasses.replace(self, points=pts, bodies=bodies)


def _fraction(cg: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    return float(np.dot(cg - a, ab) / np.dot(ab, ab))


def table1_points(p: CornerParams, kin: KinematicsParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, s, w) [m] of the paper's static geometry (Fig. 6, Eq. 4 at theta = 0), w behind q by top_mount_x."""
    C, B, A = float(p.C), float(p.B), float(p.A)
    th0, al = float(p.theta0), float(p.alpha)
    q = np.array([0.0, C * math.cos(th0), -C * math.sin(th0)])
    s = np.array([0.0, B * math.cos(th0), -B * math.sin(th0)])
    w = np.array([float(kin.top_mount_x), A * math.cos(al), A * math.sin(al)])
    return q, s, w


def check_table1(mb: MultibodyParams, p: CornerParams, kin: KinematicsParams) -> None:
    """Raise ``ParameterError`` naming the hard point whose static geometry differs from Table 1 (A, B, C, alpha,
    theta0, l0 in the front view; w's x = top_mount_x) by more than ``TABLE1_TOL``."""
    o, q, s, w = (mb.point(n) for n in ("o", "q", "s", "w"))
    if np.linalg.norm(o) > TABLE1_TOL:
        raise ParameterError(f"{_WHERE}.hard_points.o", o.tolist(), "the origin [0, 0, 0] (the corner frame)")
    qf, sf, wf = q[1:], s[1:], w[1:]
    got = {"C": (np.linalg.norm(qf), p.C, "q"), "theta0": (-math.atan2(qf[1], qf[0]), p.theta0, "q"),
           "B": (np.linalg.norm(sf), p.B, "s"), "A": (np.linalg.norm(wf), p.A, "w"),
           "alpha": (math.atan2(wf[1], wf[0]), p.alpha, "w"), "top_mount_x": (w[0], kin.top_mount_x, "w")}
    phi = float(p.alpha) + float(p.theta0)
    l0 = math.sqrt(float(p.A) ** 2 + float(p.B) ** 2 - 2 * float(p.A) * float(p.B) * math.cos(phi))
    got["l0"] = (float(np.linalg.norm(wf - sf)), l0, "s")
    for key, (mine, table, point) in got.items():
        if not abs(mine - float(table)) <= TABLE1_TOL:
            raise ParameterError(f"{_WHERE}.hard_points.{point}", np.round(mb.point(point), 7).tolist(),
                                 f"a point giving {key} = {float(table):.7g} (Table 1 / front, kinematics) within "
                                 f"{TABLE1_TOL:g}; it gives {mine:.7g}")
    if abs(q[0]) > TABLE1_TOL or abs(s[0]) > TABLE1_TOL:
        raise ParameterError(f"{_WHERE}.hard_points.{'q' if abs(q[0]) > TABLE1_TOL else 's'}", "x != 0",
                             "x = 0: q and s lie on the arm, in the plane of the pivot o")


def _vector(entry: object, where: str, unit: str, n: int = 3) -> np.ndarray:
    if not isinstance(entry, dict) or not {"value", "unit", "source"} <= set(entry):
        raise ParameterError(where, entry, "a mapping with value, unit and source")
    if entry["unit"] != unit:
        raise ParameterError(f"{where}.unit", entry["unit"], f"'{unit}'")
    v = entry["value"]
    ok = isinstance(v, list) and len(v) == n and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                     for x in v)
    if not ok or not all(math.isfinite(x) for x in v):
        raise ParameterError(where, v, f"a list of {n} finite numbers [{unit}]")
    return np.array(v, dtype=float)


def _scalar(entry: object, where: str, unit: str) -> float:
    """A positive number ``{value, unit, source}``."""
    if isinstance(entry, dict) and "value" in entry:
        entry = dict(entry, value=[entry["value"]])  # checked as a 1-vector: the same messages
    v = float(_vector(entry, where, unit, 1)[0])
    if not v > 0:
        raise ParameterError(where, v, f"> 0 {unit}")
    return v


def multibody_from_dict(data: dict) -> MultibodyParams:
    """Decode the ``multibody`` section of a vehicle YAML (layout: config/vehicles/logan.yaml)."""
    sec = data.get(_WHERE) if isinstance(data, dict) else None
    if not isinstance(sec, dict):
        raise ParameterError(_WHERE, sec, "a 'multibody' mapping in the vehicle file (see config/vehicles/logan.yaml)")
    hp, bd, lim = (sec.get(k) for k in ("hard_points", "bodies", "limits"))
    for key, val, names in (("hard_points", hp, POINTS), ("bodies", bd, BODIES), ("limits", lim, LIMITS)):
        if not isinstance(val, dict) or set(val) != set(names):
            raise ParameterError(f"{_WHERE}.{key}", sorted(val) if isinstance(val, dict) else val,
                                 f"exactly the keys {list(names)}")
    points = {k: _vector(hp[k], f"{_WHERE}.hard_points.{k}", "1" if k == "arm_axis" else "m") for k in POINTS}
    if not np.linalg.norm(points["arm_axis"]) > 0:
        raise ParameterError(f"{_WHERE}.hard_points.arm_axis", points["arm_axis"].tolist(), "a non-zero direction")
    points["arm_axis"] = points["arm_axis"] / np.linalg.norm(points["arm_axis"])
    bodies = {}
    for b in BODIES:
        e, w = bd[b], f"{_WHERE}.bodies.{b}"
        if not isinstance(e, dict) or set(e) != {"mass", "cg", "inertia"}:
            raise ParameterError(w, e, "a mapping with mass, cg and inertia")
        inertia = _vector(e["inertia"], f"{w}.inertia", "kg m^2")
        if not np.all(inertia > 0):
            raise ParameterError(f"{w}.inertia", inertia.tolist(), "three principal inertias > 0 kg m^2")
        bodies[b] = LinkBody(mass=_scalar(e["mass"], f"{w}.mass", "kg"), cg=_vector(e["cg"], f"{w}.cg", "m"),
                             inertia=inertia)
    limits = {k: _scalar(lim[k], f"{_WHERE}.limits.{k}", "m") for k in LIMITS}
    return MultibodyParams(points=points, bodies=bodies, **limits)


def load_multibody(path: str | Path | None = None, vehicle=None) -> MultibodyParams:
    """The ``multibody`` section of the vehicle YAML (default config/vehicles/logan.yaml), checked against the
    file's Table 1 geometry (``vehicle``: its ``VehicleParams``, loaded from the same file when None)."""
    from rig_sim.model.params import load_vehicle

    p = Path(path) if path is not None else default_vehicle_path()
    mb = multibody_from_dict(read_yaml_file(p, "vehicle file"))
    veh = vehicle if vehicle is not None else load_vehicle(p)
    check_table1(mb, veh.front, veh.kinematics)
    return mb
