"""Every shipped test file is a valid rig parameters file and a valid test description."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from rig_sim.rig.description import RIG_NODE_ONLY, RigParameters, TestSpec, load_test, unwrap_ros_parameters
from rig_sim.rig.profiles import command_track

CONFIG = Path(__file__).resolve().parents[2] / "config"


@pytest.mark.parametrize("path", sorted((CONFIG / "tests").glob("*.yaml")), ids=lambda p: p.stem)
def test_test_file_is_a_ros_params_file_and_a_valid_test(path: Path) -> None:
    data = yaml.safe_load(path.read_text())
    assert list(data) == ["rig"] and "ros__parameters" in data["rig"], "rig --params-file needs this layout"
    spec = load_test(path)
    assert spec.test_id == path.stem
    track = command_track(spec, 2.63)
    assert track.n == spec.n_samples and abs(track.displacement).max() > 0, "the test moves the posts"


def test_ros_params_split_into_test_rig_and_node_parameters() -> None:
    data = {"rig": {"ros__parameters": {"profile": "sine", "servo_bandwidth": 50.0, "block_size": 10}}}
    out = unwrap_ros_parameters(data)
    assert out == {"profile": "sine", "parameters": {"servo_bandwidth": 50.0}}
    spec = TestSpec.from_dict(out)
    assert spec.rig().servo_bandwidth == 50.0 and spec.rig() != RigParameters()


def test_node_only_keys_are_the_rig_node_parameters() -> None:
    rig_node = pytest.importorskip("rig_sim.nodes.rig_node")
    declared = {name for name, *_ in rig_node.NODE_PARAMETERS} - {"test_id"}
    assert declared == set(RIG_NODE_ONLY)
