"""Vehicle and suspension parameters (SI units), their validation and the YAML loader.

The front corners follow the modified Macpherson geometry model of Shojaeefard et al. (VSD 55:6, 2017,
Section 3, Fig. 6); the rear (twist-beam) corners are linear quarter-car corners. Every field is SI
(m, kg, N/m, N s/m, rad). Degrees appear only in YAML keys that end in ``_deg`` and are converted on load.

A :class:`CornerParams` may hold numpy arrays of shape (N,) instead of floats (one entry per Monte Carlo
parameter set): ``CornerParams.stack([...])`` builds one, and :class:`rig_sim.model.corner.MacphersonCorner`
then evaluates all N corners at once.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rig_sim.errors import ParameterError, one_of, read_yaml_file
from rig_sim.layout import POST_LABELS as CORNERS
from rig_sim.layout import SENSOR_CHANNELS as SENSOR_NAMES
from rig_sim.paths import config_dir

Scalar = float | np.ndarray
#: the tyre models: a linear spring that also pulls (the paper's), or a unilateral one that leaves its pad
TYRES = ("linear", "unilateral")
STANDARD_GRAVITY = 9.81  # m/s^2: the static tyre load a unilateral tyre can lose, and VehicleParams' default


def _bad_elements(value: Scalar, ok: np.ndarray) -> object | None:
    """Return the first offending element of ``value`` where ``ok`` is False (None if all fine)."""
    arr = np.asarray(value, dtype=float)
    okb = np.asarray(ok, dtype=bool) & np.isfinite(arr)
    if np.all(okb):
        return None
    bad = arr[~okb] if arr.ndim else arr
    return float(bad.ravel()[0])


def _check_positive(name: str, value: Scalar, unit: str, allow_zero: bool = False) -> None:
    arr = np.asarray(value, dtype=float)
    ok = arr >= 0.0 if allow_zero else arr > 0.0
    bad = _bad_elements(arr, ok)
    if bad is not None:
        raise ParameterError(name, bad, f"finite and {'>= 0' if allow_zero else '> 0'} {unit}")


def _check_range(name: str, value: Scalar, lo: float, hi: float, unit: str) -> None:
    arr = np.asarray(value, dtype=float)
    bad = _bad_elements(arr, (arr > lo) & (arr < hi))
    if bad is not None:
        raise ParameterError(name, bad, f"finite, {lo:g} < {name} < {hi:g} {unit}")


@dataclass(frozen=True)
class CornerParams:
    """One front Macpherson corner, the paper's modified geometry model (Table 1, Fig. 6).

    Attributes (SI): ``ms`` corner sprung mass [kg]; ``mu`` unsprung mass [kg]; ``ks`` strut spring rate
    (along the strut) [N/m]; ``cs`` strut damping (along the strut) [N s/m]; ``kt`` tyre vertical rate [N/m];
    ``A`` = |ow|, arm pivot o to strut top mount w [m]; ``B`` = |op|, pivot to the point p where the strut line
    meets the control arm [m]; ``C`` = |oq|, control-arm length, pivot to lower ball joint q [m];
    ``alpha`` angle of ow above the lateral (y) axis [rad]; ``theta0`` static control-arm angle below the
    y axis [rad] (arm points outward and down by theta0 at static equilibrium); ``tyre``: "linear" (a spring that
    also pulls, the paper's; default) or "unilateral" (its load never drops below 0: the wheel lifts off).

    Numeric fields may be numpy arrays of shape (N,) for a batch of N parameter sets (see :meth:`stack`).
    """

    ms: Scalar
    mu: Scalar
    ks: Scalar
    cs: Scalar
    kt: Scalar
    A: Scalar
    B: Scalar
    C: Scalar
    alpha: Scalar
    theta0: Scalar
    tyre: str = "linear"

    @property
    def tyre_min_force(self) -> Scalar:
        """Lower bound of the tyre force change from static [N]: -(ms + mu) g for a unilateral tyre (the static
        load, gone when the wheel lifts off), -inf for a linear one."""
        if self.tyre == "unilateral":
            return -(np.asarray(self.ms, dtype=float) + np.asarray(self.mu, dtype=float)) * STANDARD_GRAVITY
        return -np.inf + 0.0 * np.asarray(self.ms, dtype=float)

    def validate(self) -> CornerParams:
        """Raise :class:`ParameterError` naming the first bad field; return ``self`` if all are valid.

        Rules: masses, spring rates and lengths > 0; damping >= 0; 0 < alpha < pi;
        -pi/4 < theta0 < pi/4; the strut triangle o-w-p must be a real triangle: the included angle
        phi = alpha + theta0 (Eq. 8) must lie in (5 deg, 175 deg) so that the strut is not collinear with
        the arm (else the strut has no lever about o), and the static strut length l0 (Eq. 7) must be
        >= 0.05 m.
        """
        for name, unit in (("ms", "kg"), ("mu", "kg"), ("ks", "N/m"), ("kt", "N/m"), ("A", "m"), ("B", "m"),
                           ("C", "m")):
            _check_positive(name, getattr(self, name), unit)
        _check_positive("cs", self.cs, "N s/m", allow_zero=True)
        if self.tyre not in TYRES:
            raise ParameterError("tyre", self.tyre, one_of(list(TYRES)))
        _check_range("alpha", self.alpha, 0.0, math.pi, "rad")
        _check_range("theta0", self.theta0, -math.pi / 4, math.pi / 4, "rad")
        phi = np.asarray(self.alpha, dtype=float) + np.asarray(self.theta0, dtype=float)
        bad = _bad_elements(phi, (phi > math.radians(5.0)) & (phi < math.radians(175.0)))
        if bad is not None:
            raise ParameterError("alpha", np.asarray(self.alpha).ravel()[0] if np.ndim(self.alpha) else self.alpha,
                                 "alpha + theta0 (strut-triangle angle at o) in (5, 175) deg, "
                                 f"got {math.degrees(bad):.2f} deg")
        A = np.asarray(self.A, dtype=float)
        B = np.asarray(self.B, dtype=float)
        l0 = np.sqrt(np.maximum(A**2 + B**2 - 2 * A * B * np.cos(phi), 0.0))
        bad = _bad_elements(l0, l0 >= 0.05)
        if bad is not None:
            raise ParameterError("B", self.B, f"A, B, alpha giving a strut o-w-p triangle with static strut "
                                              f"length >= 0.05 m (got {bad:.4f} m)")
        return self

    def replace(self, **kw: Any) -> CornerParams:
        """Return a validated copy with some fields replaced (SI units)."""
        return dataclasses.replace(self, **kw).validate()

    @property
    def batch_size(self) -> int | None:
        """N if any field is an array of shape (N,), else None (a single corner)."""
        sizes = {np.size(getattr(self, f.name)) for f in _numeric_fields(self) if np.ndim(getattr(self, f.name))}
        if not sizes:
            return None
        if len(sizes) > 1 and not sizes <= {1, max(sizes)}:
            raise ParameterError("CornerParams", sorted(sizes), "all array fields of the same length N")
        return max(sizes)

    @classmethod
    def stack(cls, items: list[CornerParams]) -> CornerParams:
        """Stack N parameter sets into one ``CornerParams`` whose fields are float arrays of shape (N,)."""
        if not items:
            raise ParameterError("items", items, "a non-empty list of CornerParams")
        tyres = {p.tyre for p in items}
        if len(tyres) > 1:
            raise ParameterError("tyre", sorted(tyres), "one tyre model for all sets of a batch")
        return cls(**{f.name: np.array([float(getattr(p, f.name)) for p in items])
                      for f in _numeric_fields(cls)}, tyre=items[0].tyre).validate()

    def item(self, i: int) -> CornerParams:
        """The i-th parameter set of a batch, as floats."""
        return CornerParams(**{f.name: float(np.broadcast_to(getattr(self, f.name), (self.batch_size or 1,))[i])
                               for f in _numeric_fields(self)}, tyre=self.tyre)


def _numeric_fields(obj) -> list:
    """The numeric fields of a CornerParams (all but ``tyre``)."""
    return [f for f in dataclasses.fields(obj) if f.name != "tyre"]


@dataclass(frozen=True)
class LinearCornerParams:
    """A linear (quarter-car) corner, used for the rear twist-beam corners.

    ``ms`` corner sprung mass [kg] (used only for a stand-alone quarter car; the full vehicle takes the body
    mass from :class:`VehicleParams`); ``mu`` unsprung mass [kg]; ``ks`` wheel rate (spring rate referred to
    the wheel centre, motion ratio included) [N/m]; ``cs`` wheel damping [N s/m]; ``kt`` tyre rate [N/m];
    ``tyre``: "linear" | "unilateral" (as :class:`CornerParams`; in the full vehicle a unilateral tyre loses at
    most its static load, :meth:`VehicleParams.static_tyre_loads`).
    """

    ms: float
    mu: float
    ks: float
    cs: float
    kt: float
    tyre: str = "linear"

    def validate(self) -> LinearCornerParams:
        """Raise :class:`ParameterError` naming the first bad field; return ``self`` if valid."""
        for name, unit in (("ms", "kg"), ("mu", "kg"), ("ks", "N/m"), ("kt", "N/m")):
            _check_positive(name, getattr(self, name), unit)
        _check_positive("cs", self.cs, "N s/m", allow_zero=True)
        if self.tyre not in TYRES:
            raise ParameterError("tyre", self.tyre, one_of(list(TYRES)))
        return self

    def replace(self, **kw: Any) -> LinearCornerParams:
        """Return a validated copy with some fields replaced."""
        return dataclasses.replace(self, **kw).validate()


@dataclass(frozen=True)
class SensorPosition:
    """Where a DAQ channel sits, in the vehicle frame.

    Vehicle frame: origin at the midpoint of the front wheel centres, ``x`` rearward [m], ``y`` to the left [m].
    ``body`` is ``"sprung"`` (on the body) or ``"unsprung"`` (on a wheel); ``corner`` is the corner it belongs
    to (``"FL"``.. ``"RR"``) for unsprung sensors and strut displacement sensors, else None; ``quantity`` is
    ``"acceleration"`` (vertical, + up, gravity removed) or ``"displacement"`` (the corner's d).
    """

    x: float
    y: float
    body: str = "sprung"
    corner: str | None = None
    quantity: str = "acceleration"

    def validate(self, name: str = "sensor") -> SensorPosition:
        """Raise :class:`ParameterError` if a field is invalid."""
        if not (math.isfinite(self.x) and math.isfinite(self.y)):
            raise ParameterError(f"{name}.x/y", (self.x, self.y), "finite coordinates [m]")
        if self.body not in ("sprung", "unsprung"):
            raise ParameterError(f"{name}.body", self.body, "'sprung' or 'unsprung'")
        if self.corner is not None and self.corner not in CORNERS:
            raise ParameterError(f"{name}.corner", self.corner, f"{one_of(CORNERS)} or None")
        if self.quantity not in ("acceleration", "displacement"):
            raise ParameterError(f"{name}.quantity", self.quantity, "'acceleration' or 'displacement'")
        if (self.body == "unsprung" or self.quantity == "displacement") and self.corner is None:
            raise ParameterError(f"{name}.corner", None, "a corner for unsprung or displacement sensors")
        return self


@dataclass(frozen=True)
class KinematicsParams:
    """3-D hard-point data the 2-D paper model does not give (see ``rig_sim.model.kinematics``).

    ``top_mount_x``: strut top mount w rearward of the lower ball joint q [m] (sets the caster);
    ``static_camber`` [rad] (+ top of wheel outboard).
    """

    top_mount_x: float
    static_camber: float

    def validate(self) -> KinematicsParams:
        """Raise :class:`ParameterError` if a field is out of range."""
        _check_range("top_mount_x", self.top_mount_x, -0.3, 0.3, "m")
        _check_range("static_camber", self.static_camber, -0.2, 0.2, "rad")
        return self


@dataclass(frozen=True)
class VehicleParams:
    """A whole vehicle on the 4-poster rig (SI units, vehicle frame: x rearward from front axle, y left, z up).

    ``mass`` total mass [kg]; ``wheelbase`` [m]; ``cg_x``, ``cg_y``, ``cg_z`` centre of gravity of the whole
    vehicle [m] (``cg_z`` is not used by the vertical-only rig model); ``track_front``, ``track_rear`` [m];
    ``inertia_pitch``, ``inertia_roll``: sprung-body inertias about its own CG [kg m^2]; ``front``: front
    corner (geometry model); ``rear``: rear linear corner; ``front_strut_x``, ``front_strut_y``: front strut
    top position (left corner; right mirrored) where the front corner's body displacement zs is taken [m];
    ``rear_spring_x``, ``rear_spring_y``: rear body attachment of the rear wheel rate (left; right mirrored)
    [m]; ``kinematics``: 3-D data for camber/caster/kingpin; ``sensors``: the 9 DAQ channels;
    ``gravity`` [m/s^2] (kept for the engine; the model works about static equilibrium, see docs/model.md).
    """

    name: str
    mass: float
    wheelbase: float
    cg_x: float
    cg_y: float
    cg_z: float
    track_front: float
    track_rear: float
    inertia_pitch: float
    inertia_roll: float
    front: CornerParams
    rear: LinearCornerParams
    front_strut_x: float
    front_strut_y: float
    rear_spring_x: float
    rear_spring_y: float
    kinematics: KinematicsParams
    sensors: dict[str, SensorPosition] = field(default_factory=dict)
    gravity: float = STANDARD_GRAVITY

    @property
    def body_mass(self) -> float:
        """Sprung (body) mass [kg]: total mass minus the four unsprung masses."""
        return float(self.mass - 2 * float(self.front.mu) - 2 * self.rear.mu)

    def static_tyre_loads(self) -> dict[str, float]:
        """Static vertical load of each tyre [N] (corner name -> load): the vehicle's weight shared by the axles
        as the CG divides the wheelbase and left / right as its lateral offset divides the track (a rigid
        vehicle; the four-spring share of a warped body is not modelled)."""
        w = self.mass * self.gravity
        front = w * (self.wheelbase - self.cg_x) / self.wheelbase
        rear = w - front
        out = {}
        for axle, load, track in (("F", front, self.track_front), ("R", rear, self.track_rear)):
            left = load * (0.5 + self.cg_y / track)
            out[f"{axle}L"], out[f"{axle}R"] = left, load - left
        return out

    def liftoff_loads(self, model: str = "full_vehicle") -> dict[str, float]:
        """The load [N] each tyre of ``model`` loses when it leaves its pad, as the model carries it (corner name
        -> load; the tyre is off its pad while its force change kt (zr - zu) <= -load). Full vehicle: the axle's
        mean of :meth:`static_tyre_loads` (both corners of an axle share one parameter set); corner: the front
        corner's (ms + mu) g (:attr:`CornerParams.tyre_min_force`), at FL only, the post the corner stands on."""
        if model == "corner":
            return {"FL": (float(self.front.ms) + float(self.front.mu)) * STANDARD_GRAVITY}
        if model != "full_vehicle":
            raise ParameterError("model", model, "full_vehicle or corner")
        loads = self.static_tyre_loads()
        out = {}
        for a in ("F", "R"):
            out[f"{a}L"] = out[f"{a}R"] = 0.5 * (loads[f"{a}L"] + loads[f"{a}R"])
        return out

    def validate(self) -> VehicleParams:
        """Validate every field (and the nested corners); raise :class:`ParameterError` on the first bad one."""
        if not isinstance(self.name, str) or not self.name:
            raise ParameterError("name", self.name, "a non-empty string")
        self.front.validate()
        if self.front.batch_size is not None:
            raise ParameterError("front", "batch", "a single CornerParams (floats) in a VehicleParams")
        self.rear.validate()
        self.kinematics.validate()
        for name, unit in (("mass", "kg"), ("wheelbase", "m"), ("track_front", "m"), ("track_rear", "m"),
                           ("inertia_pitch", "kg m^2"), ("inertia_roll", "kg m^2"), ("gravity", "m/s^2")):
            _check_positive(name, getattr(self, name), unit)
        if self.body_mass <= 0:
            raise ParameterError("mass", self.mass, f"> 2 (front.mu + rear.mu) = {self.mass - self.body_mass:g} kg")
        _check_range("cg_x", self.cg_x, 0.0, self.wheelbase, "m (between the axles)")
        _check_range("cg_y", self.cg_y, -self.track_front / 2, self.track_front / 2, "m")
        _check_range("front_strut_y", self.front_strut_y, 0.0, self.track_front, "m")
        _check_range("rear_spring_y", self.rear_spring_y, 0.0, self.track_rear, "m")
        for name in ("cg_z", "front_strut_x", "rear_spring_x"):
            if not math.isfinite(getattr(self, name)):
                raise ParameterError(name, getattr(self, name), "finite [m]")
        missing = [s for s in SENSOR_NAMES if s not in self.sensors]
        if missing:
            raise ParameterError("sensors", missing, f"all of {SENSOR_NAMES}")
        for sname, s in self.sensors.items():
            s.validate(sname)
        return self

    def replace(self, **kw: Any) -> VehicleParams:
        """Return a validated copy with some fields replaced."""
        return dataclasses.replace(self, **kw).validate()

    def with_front_overrides(self, **kw: Any) -> VehicleParams:
        """Return a validated copy whose front corners have some fields replaced (Monte Carlo sampling)."""
        return self.replace(front=self.front.replace(**kw))


# ----------------------------------------------------------------------------------------------- YAML loader

_UNITS = {
    "mass": "kg", "ms": "kg", "mu": "kg",
    "wheelbase": "m", "cg_x": "m", "cg_y": "m", "cg_z": "m", "track_front": "m", "track_rear": "m",
    "A": "m", "B": "m", "C": "m", "x": "m", "y": "m", "top_mount_x": "m",
    "front_strut_x": "m", "front_strut_y": "m", "rear_spring_x": "m", "rear_spring_y": "m",
    "ks": "N/m", "kt": "N/m", "cs": "N s/m",
    "inertia_pitch": "kg m^2", "inertia_roll": "kg m^2", "gravity": "m/s^2",
    "alpha": "rad", "theta0": "rad", "static_camber": "rad",
}


def _value(key: str, entry: Any, where: str) -> tuple[str, float]:
    """Decode one YAML entry ``{value, unit, source}`` into (SI key, SI value); ``_deg`` keys -> rad."""
    if not isinstance(entry, dict) or "value" not in entry or "unit" not in entry or "source" not in entry:
        raise ParameterError(f"{where}{key}", entry, "a mapping with value, unit and source")
    value = entry["value"]
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise ParameterError(f"{where}{key}", value, "a number")
    unit = entry["unit"]
    if key.endswith("_deg"):
        if unit != "deg":
            raise ParameterError(f"{where}{key}.unit", unit, "'deg' for a _deg key")
        key = key[:-4]
        value = math.radians(value)
        unit = "rad"
    expected = _UNITS.get(key)
    if expected is None:
        raise ParameterError(f"{where}{key}", entry, f"a known key, {one_of(sorted(_UNITS))}")
    if unit != expected:
        raise ParameterError(f"{where}{key}.unit", unit, f"'{expected}'")
    return key, float(value)


def _section(data: dict, name: str) -> dict:
    sec = data.get(name)
    if not isinstance(sec, dict):
        raise ParameterError(name, sec, "a mapping in the vehicle YAML")
    return sec


def _decode(sec: dict, where: str) -> dict[str, float]:
    return dict(_value(k, v, where) for k, v in sec.items())


def _tyre(entry: Any, where: str) -> str:
    """A corner's tyre model from ``<where>.tyre: {value: linear | unilateral, unit: "-", source}`` (linear if
    absent)."""
    if entry is None:
        return "linear"
    if not isinstance(entry, dict) or entry.get("value") not in TYRES or "source" not in entry:
        raise ParameterError(f"{where}.tyre", entry, f"a mapping with value {one_of(list(TYRES))}, unit and source")
    return str(entry["value"])


def default_vehicle_path() -> Path:
    """Path of the default vehicle file, ``config/vehicles/logan.yaml``."""
    return config_dir() / "vehicles" / "logan.yaml"


def vehicle_from_dict(data: dict) -> VehicleParams:
    """Build and validate a :class:`VehicleParams` from the decoded YAML mapping (format: logan.yaml)."""
    if not isinstance(data, dict):
        raise ParameterError("vehicle", type(data).__name__, "a mapping")
    body = _decode(_section(data, "body"), "body.")
    front_sec, rear_sec = dict(_section(data, "front")), dict(_section(data, "rear"))
    tyre, rear_tyre = _tyre(front_sec.pop("tyre", None), "front"), _tyre(rear_sec.pop("tyre", None), "rear")
    front = _decode(front_sec, "front.")
    rear = _decode(rear_sec, "rear.")
    kin = _decode(_section(data, "kinematics"), "kinematics.")
    sensors: dict[str, SensorPosition] = {}
    for sname, sdata in _section(data, "sensors").items():
        if not isinstance(sdata, dict):
            raise ParameterError(f"sensors.{sname}", sdata, "a mapping")
        xy = _decode({k: v for k, v in sdata.items() if k in ("x", "y")}, f"sensors.{sname}.")
        if set(xy) != {"x", "y"}:
            raise ParameterError(f"sensors.{sname}", sdata, "x and y entries")
        sensors[sname] = SensorPosition(x=xy["x"], y=xy["y"], body=sdata.get("body", "sprung"),
                                        corner=sdata.get("corner"), quantity=sdata.get("quantity", "acceleration"))
    try:
        vp = VehicleParams(
            name=str(data.get("name", "")),
            front=CornerParams(**front, tyre=tyre),
            rear=LinearCornerParams(**rear, tyre=rear_tyre),
            kinematics=KinematicsParams(**kin),
            sensors=sensors,
            **body,
        )
    except TypeError as exc:  # missing or unexpected key
        raise ParameterError("vehicle", str(exc), "exactly the keys of config/vehicles/logan.yaml") from exc
    return vp.validate()


def load_vehicle(path: str | Path | None = None) -> VehicleParams:
    """Load and validate a vehicle YAML (default ``config/vehicles/logan.yaml``).

    A missing, empty or non-YAML file (syntax error, tag) raises ``ParameterError`` naming the file.
    """
    p = Path(path) if path is not None else default_vehicle_path()
    data = read_yaml_file(p, "vehicle file")
    if not isinstance(data, dict):
        raise ParameterError("vehicle file", str(p), "a YAML mapping in the layout of config/vehicles/logan.yaml")
    return vehicle_from_dict(data)
