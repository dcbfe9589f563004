"""Test description: ``TestSpec`` (mirrors ``rig_interfaces/msg/TestDescription.msg``) and ``RigParameters``.

One fact in one place: every default of a test lives in the ``TestSpec`` dataclass below, every default
of the rig (servo, limits, tapers, sensor model) in ``RigParameters``. The YAML files in ``config/tests/``
only override what differs from these defaults.

``TestSpec.parameters_yaml`` carries the ``RigParameters`` overrides as YAML text (the message has no
nested fields for them); ``TestSpec.rig()`` parses and validates it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import yaml

from rig_sim.errors import ParameterError, one_of, parse_yaml, read_yaml_file
from rig_sim.rig.fields import field_specs, spec_field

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


@dataclass(frozen=True)
class RigParameters:
    """Rig-node parameters not in the message; passed as ``TestSpec.parameters_yaml`` overrides.

    Each field carries its unit, meaning and range (``rig_sim.rig.fields.FieldSpec``): ``validate`` checks them and
    the rig node's parameter table is generated from them. The limits make a measured post value whose magnitude
    exceeds one a fault (the test aborts), never a clip; they apply to both actuators. The taper fades the iso
    roads in over distance (speed * taper metres), so the rear posts fade in one wheelbase later.
    """

    servo_bandwidth: float = spec_field(30.0, "Hz", "post servo natural frequency f_n (omega_n = 2 pi f_n)",
                                        lo=0.0, lo_open=True)
    servo_damping: float = spec_field(0.7, "-", "post servo damping ratio", lo=0.0, lo_open=True)
    stroke_limit: float = spec_field(0.1, "m", "post stroke limit, |displacement|", lo=0.0, lo_open=True)
    velocity_limit: float = spec_field(2.0, "m/s", "post velocity limit", lo=0.0, lo_open=True)
    acceleration_limit: float = spec_field(200.0, "m/s^2", "post acceleration limit", lo=0.0, lo_open=True)
    ramp_fraction: float = spec_field(0.5, "-", "the step's minimum-jerk ramp: peak rates as a fraction of the "
                                      "limits", lo=0.0, hi=1.0, lo_open=True)
    taper: float = spec_field(0.5, "s", "half-cosine fade-in of sine, sweep and roads", lo=0.0)
    psd_n_min: float = spec_field(0.011, "cycles/m", "lowest spatial frequency of the iso_psd road (ISO 8608: "
                                  "0.011)", lo=0.0, lo_open=True)
    psd_n_max: float = spec_field(2.83, "cycles/m", "highest spatial frequency of the iso_psd road (ISO 8608: "
                                  "2.83), > psd_n_min", lo=0.0, lo_open=True)
    sensor_noise_acc: float = spec_field(0.0, "m/s^2", "accelerometer white-noise standard deviation", lo=0.0)
    sensor_noise_disp: float = spec_field(0.0, "m", "displacement sensor white-noise standard deviation", lo=0.0)
    sensor_bias_acc: float = spec_field(0.0, "m/s^2", "accelerometer bias")
    sensor_bias_disp: float = spec_field(0.0, "m", "displacement sensor bias")
    sensor_lowpass: float = spec_field(0.0, "Hz", "DAQ anti-alias low-pass cut-off, 0 = off", lo=0.0)
    sensor_lowpass_order: int = spec_field(2, "-", "anti-alias Butterworth order", choices=(1, 2))
    sensor_seed: int = spec_field(-1, "-", "sensor noise seed, -1 = from the test seed", lo=-1, integer=True)
    actuator: str = spec_field("servo", "-", "post dynamics: servo (2nd-order servo, a real rig) or ideal "
                               "(measured = commanded motion, the road at the tyre as in the paper's model)",
                               choices=ACTUATORS)
    road_tracks: str = spec_field("left_right", "-", "which track of a measured road (profile measured) drives "
                                  "which post", choices=ROAD_TRACKS)
    tyre_contact_length: float = spec_field(0.0, "m", "contact-patch length of the measured road's tyre "
                                            "enveloping filter, 0 = off", lo=0.0)

    def validate(self) -> RigParameters:
        """Raise ``ParameterError`` (field ``parameters_yaml.<name>``) for any bad value; return self."""
        for name, fs in field_specs(RigParameters).items():
            fs.check(f"parameters_yaml.{name}", getattr(self, name))
        if self.psd_n_max <= self.psd_n_min:
            raise ParameterError("parameters_yaml.psd_n_max", self.psd_n_max, f"> psd_n_min ({self.psd_n_min})")
        return self

    @classmethod
    def from_yaml(cls, text: str) -> RigParameters:
        """Parse the YAML mapping ``text`` ("" -> all defaults); unknown keys raise ``ParameterError``."""
        data = parse_yaml(text, "parameters_yaml") if text and text.strip() else {}
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ParameterError("parameters_yaml", text, "a YAML mapping of rig parameters")
        return cls.from_mapping(data)

    @classmethod
    def from_mapping(cls, data: dict[str, Any]) -> RigParameters:
        """Build from a mapping of overrides (decoded YAML, ``--set`` values); validated, ints of float fields and
        YAML 1.1's "2e-5" strings become floats; unknown keys raise ``ParameterError``."""
        known = {f.name: f for f in fields(cls)}
        kw: dict[str, Any] = {}
        for key, value in data.items():
            if key not in known:
                raise ParameterError(f"parameters_yaml.{key}", value, one_of(sorted(known)))
            if known[key].type in ("int", int) and (isinstance(value, bool) or not isinstance(value, int)):
                raise ParameterError(f"parameters_yaml.{key}", value, "an integer")
            if known[key].type in ("float", float) and not isinstance(value, bool):
                # YAML 1.1 reads "2e-5" (no dot) as a string: store every float field as a float
                value = _finite(f"parameters_yaml.{key}", value)
            kw[key] = value
        return cls(**kw).validate()

    def overrides(self) -> dict[str, Any]:
        """The values that differ from the defaults, by name."""
        default = RigParameters()
        return {f.name: getattr(self, f.name) for f in fields(self)
                if getattr(self, f.name) != getattr(default, f.name)}

    def to_yaml(self) -> str:
        """Only the values that differ from the defaults, as YAML text ("" when all are default)."""
        diff = self.overrides()
        return yaml.safe_dump(diff, sort_keys=True) if diff else ""


@functools.lru_cache(maxsize=256)
def _rig_of_text(text: str) -> RigParameters:
    """The rig parameters of a ``parameters_yaml`` text, parsed once per process (RigParameters is frozen, so copies
    of a spec -- ``dataclasses.replace``, one per campaign run -- share the object)."""
    return RigParameters.from_yaml(text)


@dataclass
class TestSpec:
    """One rig test; fields are exactly those of ``TestDescription.msg`` (same names, SI units).

    Profiles (see ``rig_sim.rig.profiles``): step, sine, sweep, bounce, iso_shaping (paper Eq 29),
    iso_psd (ISO 8608 PSD), drive_file (CSV t, fl, fr, rl, rr). The profile starts after ``start_delay`` [s]
    at rest; the test lasts ``duration`` [s] in total, sampled every ``sample_period`` [s].
    """

    __test__ = False  # not a pytest test class

    test_id: str = spec_field("", "-", "unique id of the test", string=True)
    profile: str = spec_field("step", "-", "test profile", choices=PROFILES)
    mode: str = spec_field("heave", "-", "post phasing", choices=MODES)
    amplitude: float = spec_field(0.0125, "m", "displacement amplitude (step height, sine amplitude)", lo=-1.0,
                                  hi=1.0)
    frequency: float = spec_field(1.0, "Hz", "sine / sweep start / bounce frequency, < Nyquist", lo=0.0,
                                  lo_open=True, applies=("sine", "sweep", "bounce"))
    frequency_end: float = spec_field(20.0, "Hz", "sweep end frequency, > frequency and < Nyquist", lo=0.0,
                                      lo_open=True, applies=("sweep",))
    sweep_type: str = spec_field("log", "-", "sweep law", choices=SWEEP_TYPES)
    road_class: str = spec_field("C", "-", "ISO 8608 road class", choices=ROAD_CLASSES)
    speed: float = spec_field(20.0, "m/s", "vehicle speed over the road", lo=0.0, hi=100.0, lo_open=True,
                              applies=("iso_shaping", "iso_psd", "measured"))
    coherence: float = spec_field(0.0, "-", "left/right road coherence, 0 independent .. 1 identical", lo=0.0,
                                  hi=1.0)
    seed: int = spec_field(0, "-", "random seed of the road (uint32)", lo=0, hi=2**32 - 1, integer=True)
    duration: float = spec_field(5.0, "s", "test duration, start delay included", lo=0.0, lo_open=True)
    start_delay: float = spec_field(0.5, "s", "time at rest before the profile starts, < duration", lo=0.0)
    sample_period: float = spec_field(0.001, "s", "sample period of the rig (0.001 = 1 kHz)", lo=0.0, hi=0.1,
                                      lo_open=True)
    drive_file: str = spec_field("", "-", "CSV of t, fl, fr, rl, rr [s, m] (profile drive_file), or the road "
                                 "file of profile measured", string=True)
    model: str = spec_field("full_vehicle", "-", "vehicle model the test is meant for", choices=MODELS)
    start_stamp: float = spec_field(0.0, "s", "builtin_interfaces/Time of sample 0 as seconds; filled by the rig "
                                    "when the test starts", lo=0.0)
    parameters_yaml: str = spec_field("", "-", "every other parameter of the rig (RigParameters) as YAML text",
                                      string=True)

    @property
    def n_samples(self) -> int:
        """Number of samples: t = 0, T, ..., up to and including ``duration`` (rounded to the grid)."""
        return round(self.duration / self.sample_period) + 1

    def __setattr__(self, name: str, value: Any) -> None:
        if name == "parameters_yaml":  # the typed rig parameters follow their text (parsed again on first use)
            object.__setattr__(self, "_rig", None)
        object.__setattr__(self, name, value)

    def rig(self) -> RigParameters:
        """The rig parameters, typed: defaults overridden by ``parameters_yaml``, parsed once (at the edge that
        built this spec, or on the first call) and then passed on as the object."""
        rig = self.__dict__.get("_rig")
        if rig is None:
            text = self.parameters_yaml
            rig = _rig_of_text(text) if isinstance(text, str) else RigParameters.from_yaml(text)
            object.__setattr__(self, "_rig", rig)
        return rig

    @property
    def actuator(self) -> str:
        """Post dynamics of the test, ``servo`` or ``ideal`` (``RigParameters.actuator``, recorded in
        ``parameters_yaml`` of the test description)."""
        return self.rig().actuator

    def validate(self) -> TestSpec:
        """Check every field; raise ``ParameterError`` naming field, value and what is allowed. Return self."""
        specs = field_specs(TestSpec)
        for name, fs in specs.items():
            if not fs.applies or self.profile in fs.applies:
                fs.check(name, getattr(self, name))
        dt = self.sample_period
        dur, delay = self.duration, self.start_delay
        if delay >= dur:
            raise ParameterError("start_delay", self.start_delay, f"0 <= start_delay < duration ({dur} s)")
        if dur / dt + 1 > MAX_SAMPLES:
            raise ParameterError("duration", self.duration, f"duration / sample_period <= {MAX_SAMPLES}")
        nyquist = 0.5 / dt
        if self.profile in specs["frequency"].applies and self.frequency >= nyquist:
            raise ParameterError("frequency", self.frequency, f"0 < frequency < Nyquist {nyquist} Hz")
        if self.profile in specs["frequency_end"].applies:
            if self.frequency_end <= self.frequency:
                raise ParameterError("frequency_end", self.frequency_end, f"> frequency ({self.frequency} Hz)")
            if self.frequency_end >= nyquist:
                raise ParameterError("frequency_end", self.frequency_end, f"< Nyquist {nyquist} Hz")
        if self.profile == "drive_file" and not self.drive_file:
            raise ParameterError("drive_file", self.drive_file, "a CSV path (t, fl, fr, rl, rr) for profile drive_file")
        if self.profile == "measured" and not self.drive_file:
            raise ParameterError("road_file", self.drive_file, "a .csv or .crg road for profile measured")
        self.rig()  # validates the rig parameters
        return self

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of every field (message field order)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TestSpec:
        """Build from a mapping of field names; unknown keys raise ``ParameterError``; validated.

        ``parameters_yaml`` may be given as YAML text or as a mapping (``parameters`` is accepted as an alias), the
        rig parameters also typed as ``rig`` (a ``RigParameters``; the text is then its YAML unless given);
        numbers given as int for float fields are converted.
        """
        if not isinstance(data, dict):
            raise ParameterError("test", data, "a mapping of TestDescription fields")
        data = _road_file_alias(dict(data))
        if "parameters" in data:
            if "parameters_yaml" in data:
                raise ParameterError("parameters", data["parameters"], "either parameters or parameters_yaml, not both")
            data["parameters_yaml"] = data.pop("parameters")
        rig = data.pop("rig", None)
        if rig is not None and not isinstance(rig, RigParameters):
            raise ParameterError("rig", rig, "a RigParameters")
        if isinstance(data.get("parameters_yaml"), dict):
            rig = RigParameters.from_mapping(data["parameters_yaml"])
            data["parameters_yaml"] = yaml.safe_dump(data["parameters_yaml"], sort_keys=True)
        elif rig is not None and "parameters_yaml" not in data:
            data["parameters_yaml"] = rig.to_yaml()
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
        out = cls(**kw)
        if rig is not None:
            object.__setattr__(out, "_rig", rig.validate())
        return out.validate()

    def replace(self, **changes: Any) -> TestSpec:
        """A validated copy with ``changes`` applied (same conversions as ``from_dict``); the typed rig parameters
        go along unless ``changes`` holds new ones (``rig`` or ``parameters_yaml``)."""
        d = self.to_dict()
        if "rig" in changes:
            d.pop("parameters_yaml")
        elif "parameters_yaml" not in changes and self.__dict__.get("_rig") is not None:
            d["rig"] = self._rig
        d.update(changes)
        return TestSpec.from_dict(d)


#: parameters of the rig node that belong to the node, not to a test (rig_sim/nodes/rig_node.py declares them);
#: a test file that is a ROS parameters file may carry them, ``load_test`` ignores them.
RIG_NODE_ONLY = ("block_size", "real_time_factor", "consumers", "window_blocks", "autostart", "autostart_wait",
                 "exit_on_finish", "vehicle", "on_consumer_lost", "consumer_timeout", "preflight")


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
    rig = spec.rig().overrides()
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
