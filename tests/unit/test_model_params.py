"""Parameters: the Table 1 Logan loads in SI, and bad values are refused with the field named."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from rig_sim.errors import ParameterError
from rig_sim.model.params import (
    SENSOR_NAMES,
    CornerParams,
    default_vehicle_path,
    load_vehicle,
    vehicle_from_dict,
)


def test_logan_table1_values_in_si():
    v = load_vehicle()
    f = v.front
    assert v.mass == 1060.0 and v.wheelbase == pytest.approx(2.630)
    assert (v.cg_x, v.cg_y, v.cg_z) == pytest.approx((0.9724, 0.0111, 0.3702))
    assert (f.ms, f.mu, f.ks, f.cs, f.kt) == (328.0, 22.5, 30000.0, 1350.0, 210000.0)
    assert (f.A, f.B, f.C) == pytest.approx((0.658, 0.262, 0.31))
    assert f.alpha == pytest.approx(math.radians(74.0)) and f.theta0 == pytest.approx(math.radians(3.0))
    assert set(SENSOR_NAMES) == set(v.sensors)
    assert v.sensors["acc_hub_fl"].body == "unsprung" and v.sensors["disp_strut_fr"].corner == "FR"
    assert v.body_mass == pytest.approx(1060.0 - 45.0 - 60.0)


def test_every_yaml_value_has_unit_and_source():
    data = yaml.safe_load(default_vehicle_path().read_text())
    for sec in ("body", "front", "rear", "kinematics"):
        for key, entry in data[sec].items():
            assert {"value", "unit", "source"} <= set(entry), (sec, key)
            assert ("deg" == entry["unit"]) == key.endswith("_deg"), (sec, key)


@pytest.mark.parametrize(("field", "value"), [("ms", -1.0), ("mu", 0.0), ("ks", -5.0), ("kt", 0.0), ("cs", -1.0),
                                              ("A", -0.1), ("C", 0.0), ("theta0", math.radians(60)),
                                              ("alpha", math.radians(190)), ("ms", float("nan"))])
def test_bad_corner_field_named(field, value):
    p = load_vehicle().front
    with pytest.raises(ParameterError) as exc:
        p.replace(**{field: value})
    assert exc.value.field == field and field in str(exc.value)


def test_impossible_strut_triangle():
    p = load_vehicle().front
    # strut collinear with the arm: angle at o = alpha + theta0 = 0 -> no triangle, no lever
    with pytest.raises(ParameterError, match="alpha"):
        p.replace(alpha=math.radians(1.0), theta0=math.radians(-1.0))
    # A = B and a tiny angle: w and p coincide, zero-length strut
    with pytest.raises(ParameterError, match="B"):
        p.replace(A=0.3, B=0.3, alpha=math.radians(6.0), theta0=0.0)


def test_batch_validation_names_field_and_value():
    p = load_vehicle().front
    batch = CornerParams.stack([p, p.replace(ms=300.0)])
    assert batch.batch_size == 2 and batch.item(1).ms == 300.0
    with pytest.raises(ParameterError, match=r"mu=-2\.0"):
        batch.replace(mu=np.array([22.5, -2.0]))


def test_front_overrides_and_vehicle_errors():
    v = load_vehicle()
    v2 = v.with_front_overrides(ks=25000.0, cs=5500.0)
    assert v2.front.ks == 25000.0 and v.front.ks == 30000.0
    with pytest.raises(ParameterError, match="ks"):
        v.with_front_overrides(ks=-1.0)
    with pytest.raises(ParameterError, match="inertia_roll"):
        v.replace(inertia_roll=0.0)
    with pytest.raises(ParameterError, match="cg_x"):
        v.replace(cg_x=3.0)


def test_yaml_units_checked_and_deg_converted():
    data = yaml.safe_load(default_vehicle_path().read_text())
    data["front"]["ks"]["unit"] = "kN/m"
    with pytest.raises(ParameterError, match=r"front\.ks\.unit"):
        vehicle_from_dict(data)
    data = yaml.safe_load(default_vehicle_path().read_text())
    data["front"]["alpha"] = data["front"].pop("alpha_deg")  # degrees without the _deg key
    with pytest.raises(ParameterError, match="alpha"):
        vehicle_from_dict(data)
    data = yaml.safe_load(default_vehicle_path().read_text())
    del data["front"]["mu"]
    with pytest.raises(ParameterError):
        vehicle_from_dict(data)
