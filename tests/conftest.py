"""Shared pytest set-up: DDS isolation, rig_sim's Fast DDS profile and the colcon install location."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from rig_sim.nodes import nodeutil

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / "install"

from domains import claim_domain  # noqa: E402  (tests/ is on sys.path: this file's folder)


def pytest_configure(config: pytest.Config) -> None:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    # the test's own listeners and every node it starts use the nodes' Fast DDS profile (config/dds/fastdds.xml)
    nodeutil.use_dds_profile()


@pytest.fixture
def ros_domain(monkeypatch: pytest.MonkeyPatch):
    """A ROS_DOMAIN_ID (1..100) private to this test, set in os.environ for subprocesses and rclpy."""
    domain, fd = claim_domain()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    try:
        yield domain
    finally:
        os.close(fd)  # releases the claim


@pytest.fixture
def ros_node(ros_domain: int):
    """(node, executor) of a listener node in this test process, on the test's private ROS domain."""
    pytest.importorskip("rclpy")
    import rosproc

    with rosproc.listener("test_listener") as (node, executor):
        yield node, executor

