"""Every test in tests/live talks over Fast DDS: marked ``dds`` here, so ``-m "not dds"`` is exactly tests/unit."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if HERE in Path(str(item.fspath)).resolve().parents:
            item.add_marker(pytest.mark.dds)


@dataclass(frozen=True)
class LiveRecording:
    """A bag recorded live: ``suspension``, ``recorder`` and ``rig`` as processes over Fast DDS, a 2 s heave step
    of the full vehicle in blocks of ``block`` samples; ``logs`` holds each node's log."""

    bag: Path
    logs: Path
    test_id: str
    block: int


@pytest.fixture(scope="session")
def live_recording(tmp_path_factory: pytest.TempPathFactory) -> LiveRecording:
    """One live session for every test that needs *a* live recording and not a session of its own (on its own
    ROS domain, claimed for the session); made once per test worker, at the first test that asks for it."""
    import rosproc
    from domains import claim_domain

    domain, fd = claim_domain()
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    root = tmp_path_factory.mktemp("live_recording")
    rec = LiveRecording(bag=root / "bag", logs=root, test_id="live-rec-step", block=50)
    procs = [rosproc.start("suspension", {"exit_on_finish": True}, log=root / "suspension.log", env=env),
             rosproc.start("recorder", {"output": str(rec.bag), "stop_on_finish": True, "flush_interval": 0.5},
                           log=root / "recorder.log", env=env),
             rosproc.start("rig", {"profile": "step", "mode": "heave", "duration": 2.0, "autostart": True,
                                   "exit_on_finish": True, "test_id": rec.test_id, "block_size": rec.block,
                                   "consumers": ["suspension", "recorder"], "autostart_wait": 60.0},
                           log=root / "rig.log", env=env)]
    try:
        code = rosproc.wait_exit(procs[1], 120.0)
    finally:
        rosproc.stop_all(procs)
        os.close(fd)
    assert code == 0, f"the shared live recording failed (recorder exit {code}):\n{(root / 'recorder.log').read_text()}"
    return rec
