"""The Foxglove layout in config/foxglove/ is the generated one, and every message path in it exists."""

from __future__ import annotations

import json
import re

import pytest

pytest.importorskip("foxglove")
from rig_sim import topics
from rig_sim.nodes.foxglove_node import LAYOUT_FILE, _schema_of, layout_json
from rig_sim.nodes.typeutil import message_class
from rig_sim.paths import config_dir


def _paths(node: object) -> list[str]:
    out: list[str] = []
    if isinstance(node, dict):
        for k, v in node.items():
            if k in ("value", "path", "topicPath") and isinstance(v, str) and v.startswith("/"):
                out.append(v)
            else:
                out += _paths(v)
    elif isinstance(node, list):
        for v in node:
            out += _paths(v)
    return out


def test_layout_file_is_the_generated_one() -> None:
    assert (config_dir() / LAYOUT_FILE).read_text(encoding="utf-8") == layout_json(), \
        "regenerate: python -c 'from rig_sim.nodes.foxglove_node import write_layout; write_layout()'"


def test_layout_shows_posts_seven_accelerometers_two_pots_and_status() -> None:
    paths = _paths(json.loads(layout_json()))
    joined = "\n".join(paths)
    for p in ("fl", "fr", "rl", "rr"):
        assert f"/rig/actuator_state.{p}.displacement" in paths
    accs = set(re.findall(r"/suspension/sensors\.(acc_\w+)", joined))
    assert len(accs) == 7
    assert {"disp_strut_fl", "disp_strut_fr"} <= set(re.findall(r"/suspension/sensors\.(disp_\w+)", joined))
    assert "/rig/status.state_name" in paths
    # every path names a field of the channel's schema as the node publishes it
    for path in paths:
        topic = next(t for t in topics.RECORDED if path == t or path.startswith(t + "."))
        schema = _schema_of(message_class(topics.RECORDED[topic][0]), topic in topics.STREAMS)
        for part in path[len(topic) + 1:].split(".") if path != topic else []:
            assert part in schema["properties"], (path, part)
            schema = schema["properties"][part]
