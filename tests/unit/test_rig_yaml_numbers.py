"""YAML 1.1 reads ``2e-5`` (exponent, no dot) as a string: every float field of a test must still be a float."""

import pytest

from rig_sim.errors import ParameterError
from rig_sim.rig.description import RigParameters, TestSpec, apply_overrides


def test_exponent_without_dot_is_a_number_in_test_and_rig_fields():
    spec = apply_overrides(TestSpec(), ["amplitude=2e-3", "sensor_noise_disp=2e-5", "servo_bandwidth=30"])
    assert spec.amplitude == pytest.approx(0.002) and isinstance(spec.amplitude, float)
    rig = spec.rig()
    assert isinstance(rig.sensor_noise_disp, float) and rig.sensor_noise_disp == pytest.approx(2e-5)
    assert isinstance(rig.servo_bandwidth, float)


def test_non_numeric_text_in_a_float_field_is_refused_with_its_name():
    with pytest.raises(ParameterError, match="amplitude"):
        apply_overrides(TestSpec(), ["amplitude=abc"])
    with pytest.raises(ParameterError, match="sensor_noise_acc"):
        RigParameters.from_yaml("sensor_noise_acc: fast")
