"""TestSpec mirrors TestDescription.msg; validation names field and allowed values; YAML round trip."""

from __future__ import annotations

import dataclasses
import re

import pytest

from rig_sim.errors import ParameterError
from rig_sim.paths import config_dir, interfaces_dir
from rig_sim.rig.description import RigParameters, TestSpec, load_test


def _msg_fields() -> list[str]:
    names = []
    for line in (interfaces_dir() / "msg" / "TestDescription.msg").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) >= 2 and "=" not in parts[1]:
            names.append(parts[1])
    return names


def test_fields_are_exactly_the_message_fields():
    assert [f.name for f in dataclasses.fields(TestSpec)] == _msg_fields()


def test_defaults_are_the_paper_heave_test():
    s = TestSpec().validate()
    got = (s.profile, s.mode, s.amplitude, s.sample_period, s.model)
    assert got == ("step", "heave", 0.0125, 0.001, "full_vehicle")


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"profile": "square"}, "profile"),
        ({"road_class": "Z"}, "road_class"),
        ({"duration": -1.0}, "duration"),
        ({"profile": "sweep", "frequency": 5.0, "frequency_end": 5.0}, "frequency_end"),
        ({"mode": "yaw"}, "mode"),
        ({"coherence": 1.5}, "coherence"),
        ({"profile": "iso_psd", "speed": 0.0}, "speed"),
        ({"sample_period": 0.0}, "sample_period"),
        ({"start_delay": 10.0}, "start_delay"),
        ({"profile": "sine", "frequency": 600.0}, "frequency"),
        ({"seed": -3}, "seed"),
        ({"profile": "drive_file"}, "drive_file"),
        ({"parameters_yaml": "velocity_limit: -1"}, "parameters_yaml.velocity_limit"),
        ({"parameters_yaml": "warp_drive: 9"}, "parameters_yaml.warp_drive"),
        ({"amplitude": float("nan")}, "amplitude"),
    ],
)
def test_bad_values_raise_naming_field_and_allowed(changes, field):
    with pytest.raises(ParameterError) as err:
        TestSpec(**changes).validate()
    assert err.value.field == field
    assert field in str(err.value) and "allowed" in str(err.value)


def test_unknown_key_in_dict_is_an_error():
    with pytest.raises(ParameterError, match="amplitud"):
        TestSpec.from_dict({"amplitud": 0.01})


def test_dict_round_trip_and_parameters_mapping():
    s = TestSpec.from_dict({"profile": "sine", "frequency": 2, "parameters": {"servo_bandwidth": 40}})
    assert isinstance(s.frequency, float)
    assert s.rig().servo_bandwidth == 40.0
    assert TestSpec.from_dict(s.to_dict()) == s


def test_rig_parameter_defaults_live_in_one_place():
    assert TestSpec().rig() == RigParameters()
    assert RigParameters(stroke_limit=0.2).to_yaml().strip() == "stroke_limit: 0.2"


def test_every_shipped_test_yaml_loads():
    files = sorted((config_dir() / "tests").glob("*.yaml"))
    assert {f.stem for f in files} >= {"step", "sine", "sweep", "bounce", "iso_road", "iso_psd"}
    for f in files:
        s = load_test(f)
        assert s.test_id == f.stem


def test_test_yamls_repeat_no_default():
    """One fact in one file: a test YAML sets only what differs from the TestSpec defaults."""
    default = TestSpec().to_dict()
    for f in sorted((config_dir() / "tests").glob("*.yaml")):
        text = f.read_text()
        for key, value in default.items():
            m = re.search(rf"^\s*{key}:\s*(\S+)", text, re.M)
            if m and key not in ("drive_file", "profile"):
                assert str(value) != m.group(1).strip('"'), f"{f.name}: {key} repeats the default {value}"
