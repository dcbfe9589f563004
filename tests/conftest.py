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


def _modules(items: list[pytest.Item]) -> list[list[pytest.Item]]:
    """The items grouped by test module, each group in collection order (a module's fixtures are set up once only
    while its tests run one after another)."""
    groups: dict[Path, list[pytest.Item]] = {}
    for item in items:
        groups.setdefault(Path(str(item.fspath)), []).append(item)
    return list(groups.values())


def _heavy(module: list[pytest.Item]) -> bool:
    """A module of live (DDS) tests or one with a ``slow`` test: seconds per test, mostly waiting on processes."""
    return any(item.get_closest_marker("slow") is not None or LIVE in Path(str(item.fspath)).resolve().parents
               for item in module)


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Order the run for ``make test``'s workers (``-n N --dist worksteal``): xdist hands each worker one
    contiguous 1/N of this order, and a worker that runs out takes the last half of what another has left.

    So the order is N parts of equal test count, one per worker, each holding every N-th heavy module (live or
    ``slow``: seconds per test, mostly waiting on processes and DDS) spread between its unit modules (CPU-bound,
    fractions of a second): each worker always has waiting and computing work beside the other's, and every part
    ends in short unit tests, so no long test starts last while the other worker idles. Modules stay whole (their
    fixtures are made once). Without xdist, N = 1."""
    workers = max(int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")), 1)
    modules = _modules(items)
    # the modules with a slow test first, then the larger ones (a live test's count is the best estimate of its
    # time that collection knows); each to the part with the fewest heavy tests so far
    heavy = sorted((m for m in modules if _heavy(m)),
                   key=lambda m: (not any(i.get_closest_marker("slow") is not None for i in m), -len(m)))
    light = [m for m in modules if not _heavy(m)]
    parts: list[list[list[pytest.Item]]] = [[] for _ in range(workers)]
    for m in heavy:
        min(parts, key=lambda p: sum(map(len, p))).append(m)
    fill: list[list[list[pytest.Item]]] = [[] for _ in range(workers)]
    for m in light:  # to the part with the fewest tests so far: the parts' sizes match xdist's split
        k = min(range(workers), key=lambda j: sum(map(len, parts[j])) + sum(map(len, fill[j])))
        fill[k].append(m)
    order: list[pytest.Item] = []
    for hs, ls in zip(parts, fill):
        spread = int(0.8 * len(ls))  # the last fifth of the unit modules: the part's short tail
        for j, m in enumerate(hs):
            order += m
            for g in ls[j * spread // len(hs):(j + 1) * spread // len(hs)]:
                order += g
        for g in ls[spread if hs else 0:]:
            order += g
    assert len(order) == len(items)
    items[:] = order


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

