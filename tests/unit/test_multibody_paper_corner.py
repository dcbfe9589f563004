"""The paper's corner built in MuJoCo (rig_sim.multibody.paper_corner) equals run_test: the multibody set-up
(input interpolation, RK4, outputs) is right, so the Macpherson twin measures modelling, not set-up."""

import numpy as np
import pytest

from rig_sim.engine.run import run_test
from rig_sim.engine.simulator import BlowUp
from rig_sim.model.params import load_vehicle
from rig_sim.multibody.paper_corner import paper_corner
from rig_sim.multibody.simulate import simulate
from rig_sim.rig.description import TestSpec

CHANNELS = ("zs", "theta", "theta_dot", "zs_ddot", "theta_ddot", "zu", "d", "v")


@pytest.mark.parametrize("profile, extra", [("step", {"duration": 2.0}),
                                            ("iso_shaping", {"duration": 3.0, "seed": 1})])
def test_paper_corner_equals_run_test(profile: str, extra: dict) -> None:
    veh = load_vehicle()
    spec = TestSpec(profile=profile, model="corner", **extra)
    ref = run_test(spec, veh)
    tr = simulate([paper_corner(veh.front, spec.sample_period)], ref.actuator["displacement"][0],
                  spec.sample_period)[0]
    for ch in CHANNELS:
        r = ref.suspension["fl"][ch]
        rel = np.max(np.abs(tr.outputs[ch] - r)) / np.max(np.abs(r))
        assert rel <= 1e-6, (ch, rel)
        assert np.max(np.abs(r)) > 0  # the test moved the corner


def test_a_different_corner_is_not_equal() -> None:
    """The comparison can fail: ks 10 % stiffer in MuJoCo only moves zs by far more than 1e-6."""
    veh = load_vehicle()
    spec = TestSpec(profile="step", model="corner", duration=2.0)
    ref = run_test(spec, veh)
    tw = paper_corner(veh.front.replace(ks=1.1 * float(veh.front.ks)), spec.sample_period)
    tr = simulate([tw], ref.actuator["displacement"][0], spec.sample_period)[0]
    r = ref.suspension["fl"]["zs"]
    assert np.max(np.abs(tr.outputs["zs"] - r)) / np.max(np.abs(r)) > 1e-2


def test_blow_up_is_reported_with_time_and_state_never_nan() -> None:
    """A post jump of 1 km in one sample: the run stops with BlowUp (time, finite state), no NaN returned."""
    veh = load_vehicle()
    zr = np.zeros(200)
    zr[100:] = 1e3
    with pytest.raises(BlowUp) as info:
        simulate([paper_corner(veh.front)], zr, 0.001)
    err = info.value
    assert 0.1 <= err.t <= 0.2 and np.all(np.isfinite(err.state))
    assert "blew up at t=" in str(err) and "\n" not in str(err)
