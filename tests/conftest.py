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


LIVE = ROOT / "tests" / "live"


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The longest tests first -- those marked ``slow``, then the live (DDS) ones, then the unit tests -- each group
    in its collection order. ``make test`` splits them over its workers in this order (``--dist worksteal``: a
    worker that runs out takes half of what another has left), so a long test never starts last and holds the run
    while the other worker idles; and the live tests, which mostly wait on processes and DDS, run beside the
    CPU-bound unit tests."""
    def rank(item: pytest.Item) -> int:
        if item.get_closest_marker("slow") is not None:
            return 0
        return 1 if LIVE in Path(str(item.fspath)).resolve().parents else 2

    items.sort(key=rank)  # stable: the order within each group is kept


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

