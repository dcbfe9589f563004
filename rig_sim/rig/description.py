"""Test description: ``TestSpec`` (mirrors ``rig_interfaces/msg/TestDescription.msg``) and ``RigParameters``.

One fact in one place: every default of a test lives in the ``TestSpec`` dataclass below, every default
of the rig (servo, limits, tapers, sensor model) in ``RigParameters``. The YAML files in ``config/tests/``
only override what differs from these defaults.

``TestSpec.parameters_yaml`` carries the ``RigParameters`` overrides as YAML text (the message has no
nested fields for them); ``TestSpec.rig()`` parses and validates it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from rig_sim.errors import ParameterError, parse_yaml, read_yaml_file

PROFILES = ("step", "sine", "sweep", "bounce", "iso_shaping", "iso_psd", "drive_file", "measured")
#: measured road tracks to posts (rig_sim.rig.measured): left/right, or the left or right track on all four
ROAD_TRACKS = ("left_right", "left", "right")
MODES = ("heave", "pitch", "roll", "warp")
SWEEP_TYPES = ("log", "linear")
ROAD_CLASSES = ("A", "B", "C", "D", "E", "F", "G", "H")
MODELS = ("full_vehicle", "corner")
ACTUATORS = ("servo", "ideal")
MAX_SAMPLES = 50_000_000  # refuse tests that would need more than this many samples (memory guard)


def _finite(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a finite number") from None
    if not math.isfinite(v):
        raise ParameterError(name, value, "a finite number")
    return v


def _positive(name: str, value: Any) -> float:
    v = _finite(name, value)
    if v <= 0.0:
        raise ParameterError(name, value, "> 0")
    return v


def _non_negative(name: str, value: Any) -> float:
    v = _finite(name, value)
    if v < 0.0:
        raise ParameterError(name, value, ">= 0")
    return v


@dataclass(frozen=True)
class RigParameters:
    """Rig-node parameters not in the message; passed as ``TestSpec.parameters_yaml`` overrides.

    servo_bandwidth [Hz]: natural frequency f_n of each post's 2nd-order servo (omega_n = 2 pi f_n).
    servo_damping [-]: damping ratio of the servo.
    stroke_limit [m], velocity_limit [m/s], acceleration_limit [m/s^2]: post limits; a measured value whose
    magnitude exceeds one is a fault (the test aborts), never a clip.
    ramp_fraction [-]: the step rises with the fastest minimum-jerk ramp whose peak velocity and acceleration
    are at most this fraction of the limits.
    taper [s]: half-cosine amplitude fade-in of sine / sweep (in time) and of the iso roads (in distance,
    over speed * taper metres, so the rear posts fade in one wheelbase later).
    psd_n_min, psd_n_max [cycles/m]: spatial band of the ``iso_psd`` road (ISO 8608: 0.011 .. 2.83).
    sensor_noise_acc [m/s^2], sensor_noise_disp [m]: white-noise standard deviation of the DAQ channels.
    sensor_bias_acc [m/s^2], sensor_bias_disp [m]: constant offset of the DAQ channels.
    sensor_lowpass [Hz]: anti-alias low-pass cut-off (0: off); sensor_lowpass_order: 1 or 2 (Butterworth).
    sensor_seed: seed of the sensor noise (-1: derived from the test seed).
    actuator: post dynamics, ``servo`` (the 2nd-order servo above: a real rig) or ``ideal`` (the measured post
    motion is the commanded one, i.e. the road at the tyre, as in the paper's model); the limits apply to both.
    road_tracks: which track of a measured road (``profile: measured``) drives which post (``ROAD_TRACKS``).
    tyre_contact_length [m]: contact-patch length of the measured road's tyre enveloping filter (0: off).
    """

    servo_bandwidth: float = 30.0
    servo_damping: float = 0.7
    stroke_limit: float = 0.1
    velocity_limit: float = 2.0
    acceleration_limit: float = 200.0
    ramp_fraction: float = 0.5
    taper: float = 0.5
    psd_n_min: float = 0.011
    psd_n_max: float = 2.83
    sensor_noise_acc: float = 0.0
    sensor_noise_disp: float = 0.0
    sensor_bias_acc: float = 0.0
    sensor_bias_disp: float = 0.0
    sensor_lowpass: float = 0.0
    sensor_lowpass_order: int = 2
    sensor_seed: int = -1
    actuator: str = "servo"
    road_tracks: str = "left_right"
    tyre_contact_length: float = 0.0

    def validate(self) -> RigParameters:
        """Raise ``ParameterError`` (field ``parameters_yaml.<name>``) for any bad value; return self."""
        p = "parameters_yaml."
        for name in ("servo_bandwidth", "servo_damping", "stroke_limit", "velocity_limit", "acceleration_limit"):
            _positive(p + name, getattr(self, name))
        rf = _finite(p + "ramp_fraction", self.ramp_fraction)
        if not 0.0 < rf <= 1.0:
            raise ParameterError(p + "ramp_fraction", self.ramp_fraction, "0 < ramp_fraction <= 1")
        for name in ("taper", "sensor_noise_acc", "sensor_noise_disp", "sensor_lowpass", "tyre_contact_length"):
            _non_negative(p + name, getattr(self, name))
        _finite(p + "sensor_bias_acc", self.sensor_bias_acc)
        _finite(p + "sensor_bias_disp", self.sensor_bias_disp)
        n0 = _positive(p + "psd_n_min", self.psd_n_min)
        n1 = _positive(p + "psd_n_max", self.psd_n_max)
        if n1 <= n0:
            raise ParameterError(p + "psd_n_max", self.psd_n_max, f"> psd_n_min ({n0})")
        if self.sensor_lowpass_order not in (1, 2):
            raise ParameterError(p + "sensor_lowpass_order", self.sensor_lowpass_order, "1 or 2")
        if not isinstance(self.sensor_seed, int) or self.sensor_seed < -1:
            raise ParameterError(p + "sensor_seed", self.sensor_seed, "an integer >= -1")
        if self.actuator not in ACTUATORS:
            raise ParameterError(p + "actuator", self.actuator, f"one of {list(ACTUATORS)}")
        if self.road_tracks not in ROAD_TRACKS:
            raise ParameterError(p + "road_tracks", self.road_tracks, f"one of {list(ROAD_TRACKS)}")
        return self

    @classmethod
    def from_yaml(cls, text: str) -> RigParameters:
        """Parse the YAML mapping ``text`` ("" -> all defaults); unknown keys raise ``ParameterError``."""
        data = parse_yaml(text, "parameters_yaml") if text and text.strip() else {}
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ParameterError("parameters_yaml", text, "a YAML mapping of rig parameters")
        known = {f.name: f for f in fields(cls)}
        kw: dict[str, Any] = {}
        for key, value in data.items():
            if key not in known:
                raise ParameterError(f"parameters_yaml.{key}", value, f"one of {sorted(known)}")
            if known[key].type in ("int", int) and (isinstance(value, bool) or not isinstance(value, int)):
                raise ParameterError(f"parameters_yaml.{key}", value, "an integer")
            if known[key].type in ("float", float) and not isinstance(value, bool):
                # YAML 1.1 reads "2e-5" (no dot) as a string: store every float field as a float
                value = _finite(f"parameters_yaml.{key}", value)
            kw[key] = value
        return cls(**kw).validate()

    def to_yaml(self) -> str:
        """Only the values that differ from the defaults, as YAML text ("" when all are default)."""
        default = RigParameters()
        diff = {f.name: getattr(self, f.name) for f in fields(self)
                if getattr(self, f.name) != getattr(default, f.name)}
        return yaml.safe_dump(diff, sort_keys=True) if diff else ""


@dataclass
class TestSpec:
    """One rig test; fields are exactly those of ``TestDescription.msg`` (same names, SI units).

    Profiles (see ``rig_sim.rig.profiles``): step, sine, sweep, bounce, iso_shaping (paper Eq 29),
    iso_psd (ISO 8608 PSD), drive_file (CSV t, fl, fr, rl, rr). The profile starts after ``start_delay`` [s]
    at rest; the test lasts ``duration`` [s] in total, sampled every ``sample_period`` [s].
    """

    __test__ = False  # not a pytest test class

    test_id: str = ""
    profile: str = "step"
    mode: str = "heave"
    amplitude: float = 0.0125
    frequency: float = 1.0
    frequency_end: float = 20.0
    sweep_type: str = "log"
    road_class: str = "C"
    speed: float = 20.0
    coherence: float = 0.0
    seed: int = 0
    duration: float = 5.0
    start_delay: float = 0.5
    sample_period: float = 0.001
    drive_file: str = ""
    model: str = "full_vehicle"
    start_stamp: float = 0.0  # builtin_interfaces/Time as seconds [s]; filled by the rig when the test starts
    parameters_yaml: str = field(default="")

    @property
    def n_samples(self) -> int:
        """Number of samples: t = 0, T, ..., up to and including ``duration`` (rounded to the grid)."""
        return round(self.duration / self.sample_period) + 1

    def rig(self) -> RigParameters:
        """The rig parameters: defaults overridden by ``parameters_yaml``."""
        return RigParameters.from_yaml(self.parameters_yaml)

    @property
    def actuator(self) -> str:
        """Post dynamics of the test, ``servo`` or ``ideal`` (``RigParameters.actuator``, recorded in
        ``parameters_yaml`` of the test description)."""
        return self.rig().actuator

    def validate(self) -> TestSpec:
        """Check every field; raise ``ParameterError`` naming field, value and what is allowed. Return self."""
        if not isinstance(self.test_id, str):
            raise ParameterError("test_id", self.test_id, "a string")
        if self.profile not in PROFILES:
            raise ParameterError("profile", self.profile, f"one of {list(PROFILES)}")
        if self.mode not in MODES:
            raise ParameterError("mode", self.mode, f"one of {list(MODES)}")
        if self.sweep_type not in SWEEP_TYPES:
            raise ParameterError("sweep_type", self.sweep_type, f"one of {list(SWEEP_TYPES)}")
        if self.road_class not in ROAD_CLASSES:
            raise ParameterError("road_class", self.road_class, f"one of {list(ROAD_CLASSES)} (ISO 8608)")
        if self.model not in MODELS:
            raise ParameterError("model", self.model, f"one of {list(MODELS)}")
        amp = _finite("amplitude", self.amplitude)
        if abs(amp) > 1.0:
            raise ParameterError("amplitude", self.amplitude, "|amplitude| <= 1 m")
        dt = _positive("sample_period", self.sample_period)
        if dt > 0.1:
            raise ParameterError("sample_period", self.sample_period, "0 < sample_period <= 0.1 s")
        dur = _positive("duration", self.duration)
        delay = _non_negative("start_delay", self.start_delay)
        if delay >= dur:
            raise ParameterError("start_delay", self.start_delay, f"0 <= start_delay < duration ({dur} s)")
        if dur / dt + 1 > MAX_SAMPLES:
            raise ParameterError("duration", self.duration, f"duration / sample_period <= {MAX_SAMPLES}")
        nyquist = 0.5 / dt
        if self.profile in ("sine", "sweep", "bounce"):
            f0 = _positive("frequency", self.frequency)
            if f0 >= nyquist:
                raise ParameterError("frequency", self.frequency, f"0 < frequency < Nyquist {nyquist} Hz")
        if self.profile == "sweep":
            f1 = _positive("frequency_end", self.frequency_end)
            if f1 <= self.frequency:
                raise ParameterError("frequency_end", self.frequency_end, f"> frequency ({self.frequency} Hz)")
            if f1 >= nyquist:
                raise ParameterError("frequency_end", self.frequency_end, f"< Nyquist {nyquist} Hz")
        if self.profile in ("iso_shaping", "iso_psd", "measured"):
            sp = _positive("speed", self.speed)
            if sp > 100.0:
                raise ParameterError("speed", self.speed, "0 < speed <= 100 m/s")
        coh = _finite("coherence", self.coherence)
        if not 0.0 <= coh <= 1.0:
            raise ParameterError("coherence", self.coherence, "0 <= coherence <= 1")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 2**32:
            raise ParameterError("seed", self.seed, "an integer 0 .. 2**32-1 (uint32)")
        if self.profile == "drive_file" and not self.drive_file:
            raise ParameterError("drive_file", self.drive_file, "a CSV path (t, fl, fr, rl, rr) for profile drive_file")
        if self.profile == "measured" and not self.drive_file:
            raise ParameterError("road_file", self.drive_file, "a .csv or .crg road for profile measured")
        st = _finite("start_stamp", self.start_stamp)
        if st < 0.0:
            raise ParameterError("start_stamp", self.start_stamp, ">= 0 s")
        if not isinstance(self.parameters_yaml, str):
            raise ParameterError("parameters_yaml", self.parameters_yaml, "YAML text")
        self.rig()  # validates the rig parameters
        return self

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of every field (message field order)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TestSpec:
        """Build from a mapping of field names; unknown keys raise ``ParameterError``; validated.

        ``parameters_yaml`` may be given as YAML text or as a mapping (``parameters`` is accepted as an alias);
        numbers given as int for float fields are converted.
        """
        if not isinstance(data, dict):
            raise ParameterError("test", data, "a mapping of TestDescription fields")
        data = _road_file_alias(dict(data))
        if "parameters" in data:
            if "parameters_yaml" in data:
                raise ParameterError("parameters", data["parameters"], "either parameters or parameters_yaml, not both")
            data["parameters_yaml"] = data.pop("parameters")
        if isinstance(data.get("parameters_yaml"), dict):
            data["parameters_yaml"] = yaml.safe_dump(data["parameters_yaml"], sort_keys=True)
        known = {f.name: f for f in fields(cls)}
        kw: dict[str, Any] = {}
        for key, value in data.items():
            if key not in known:
                raise ParameterError(key, value, f"a TestDescription field: {sorted(known)}")
            default = known[key].default
            if isinstance(default, float) and isinstance(value, (int, str)) and not isinstance(value, bool):
                # ints, and "2e-3" (a string in YAML 1.1: no dot) become floats; anything else is refused
                value = _finite(key, value)
            if isinstance(default, str) and value is None:
                value = ""
            kw[key] = value
        return cls(**kw).validate()

    def replace(self, **changes: Any) -> TestSpec:
        """A validated copy with ``changes`` applied (same conversions as ``from_dict``)."""
        d = self.to_dict()
        d.update(changes)
        return TestSpec.from_dict(d)


#: parameters of the rig node that belong to the node, not to a test (rig_sim/nodes/rig_node.py declares them);
#: a test file that is a ROS parameters file may carry them, ``load_test`` ignores them.
RIG_NODE_ONLY = ("block_size", "real_time_factor", "consumers", "window_blocks", "autostart", "autostart_wait",
                 "exit_on_finish", "vehicle", "on_consumer_lost", "consumer_timeout")


def unwrap_ros_parameters(data: dict, where: str = "test file") -> dict:
    """A ROS 2 parameters file (``rig: {ros__parameters: {...}}`` or ``/**: ...``) -> a TestSpec mapping.

    Rig parameters (``RigParameters`` fields) move into ``parameters``; node-only keys are dropped.
    A plain mapping of TestSpec fields is returned unchanged.
    """
    node = next((k for k in ("rig", "/rig", "/**") if isinstance(data.get(k), dict)), None)
    if node is None:
        return data
    if set(data) != {node} or "ros__parameters" not in data[node]:
        raise ParameterError(where, sorted(data), f"a ROS parameters file with one node '{node}: ros__parameters:'")
    if data[node]["ros__parameters"] is None:  # an empty block: never run the default test by accident
        raise ParameterError(f"{where}: {node}.ros__parameters", None, "at least one parameter; the block is empty "
                                                                        "(write '{}' to run every default)")
    params = dict(data[node]["ros__parameters"])
    rig_fields = {f.name for f in fields(RigParameters)}
    out: dict = {k: v for k, v in params.items() if k not in rig_fields and k not in RIG_NODE_ONLY}
    rig = {k: v for k, v in params.items() if k in rig_fields}
    if rig:
        out["parameters"] = rig
    return out


def _road_file_alias(data: dict) -> dict:
    """``road_file`` (a test file's name for the road of ``profile: measured``) -> ``drive_file``, the message field
    that carries every file a test drives."""
    if "road_file" in data:
        if data.get("drive_file"):
            raise ParameterError("road_file", data["road_file"], "either road_file or drive_file, not both")
        data = {k: v for k, v in data.items() if k != "road_file"} | {"drive_file": data["road_file"]}
    return data


def load_test(path: str | Path) -> TestSpec:
    """Load a test YAML (a mapping of ``TestSpec`` fields; missing fields keep the defaults).

    A relative ``drive_file`` is resolved against the YAML file's folder. ``test_id`` defaults to the file stem.
    A missing, empty or non-YAML file (syntax error, tag) raises ``ParameterError``.
    """
    path = Path(path)
    data = read_yaml_file(path, "test file")
    if data is None:  # empty or only comments: never run the default test by accident
        raise ParameterError("test file", str(path), "a YAML mapping of TestDescription fields; the file is empty "
                                                      "(write '{}' to run every default)")
    if not isinstance(data, dict):
        raise ParameterError("test file", str(path), "a YAML mapping of TestDescription fields")
    data = _road_file_alias(unwrap_ros_parameters(data, str(path)))
    data.setdefault("test_id", path.stem)
    drive = data.get("drive_file")
    if drive and not Path(drive).is_absolute():
        data["drive_file"] = str((path.parent / drive).resolve())
    return TestSpec.from_dict(data)


def apply_overrides(spec: TestSpec, sets: list[str]) -> TestSpec:
    """Apply command-line ``key=value`` overrides (``--set``): TestSpec fields or RigParameters names.

    Values are parsed as YAML (``0.02``, ``true``, ``C``); an unknown key raises ``ParameterError``.
    """
    spec_fields = {f.name for f in fields(TestSpec)}
    rig_fields = {f.name for f in fields(RigParameters)}
    changes: dict = {}
    rig = yaml.safe_load(spec.parameters_yaml) if spec.parameters_yaml.strip() else {}
    rig = rig or {}
    for item in sets:
        if "=" not in item:
            raise ParameterError("--set", item, "key=value")
        key, text = item.split("=", 1)
        key = "drive_file" if key.strip() == "road_file" else key.strip()
        value = parse_yaml(text, f"--set {key}") if text.strip() else ""
        if key in spec_fields:
            changes[key] = value
        elif key in rig_fields:
            rig[key] = value
        else:
            raise ParameterError("--set", key, f"a TestSpec field {sorted(spec_fields)} or rig parameter "
                                                f"{sorted(rig_fields)}")
    if rig:
        changes["parameters_yaml"] = yaml.safe_dump(rig, sort_keys=True)
    return spec.replace(**changes) if changes else spec
