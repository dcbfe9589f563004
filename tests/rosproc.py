"""Helpers for tests that start rig_sim's executables as separate processes (as `ros2 run` would)."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
LIB = ROOT / "install" / "rig_sim" / "lib" / "rig_sim"


def ros_args(params: dict[str, Any]) -> list[str]:
    """``--ros-args -p name:=value ...`` for ``params``."""
    out = ["--ros-args"]
    for k, v in params.items():
        if isinstance(v, bool):
            v = "true" if v else "false"
        elif isinstance(v, (list, tuple)):
            v = "[" + ",".join(f"'{x}'" if isinstance(x, str) else str(x) for x in v) + "]"
        out += ["-p", f"{k}:={v}"]
    return out


def start(executable: str, params: dict[str, Any] | None = None, extra: list[str] | None = None,
          log: Path | None = None, env: dict[str, str] | None = None) -> subprocess.Popen:
    """Start ``install/rig_sim/lib/rig_sim/<executable>`` with ROS parameters; output to ``log``; environment
    ``env`` (default: this process's, so the test's ``ROS_DOMAIN_ID``)."""
    cmd = [str(LIB / executable), *(extra or []), *ros_args(params or {})]
    out = open(log, "w") if log else subprocess.DEVNULL
    return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env or os.environ.copy())


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
    """Send ``sig`` and wait; kill after ``timeout``. Returns the exit code."""
    stop_all([proc], sig, timeout)
    return proc.returncode


def stop_all(procs: Iterable[subprocess.Popen], sig: int = signal.SIGINT, timeout: float = 10.0) -> None:
    """Send ``sig`` to every process first, then wait for each (each killed ``timeout`` s after its signal): a node
    that waits on the way out for readers to acknowledge (some of them already gone) then waits beside the others,
    not after them."""
    procs = list(procs)
    sent = time.monotonic()
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(sig)
    _reap(procs, sent + timeout)


def _reap(procs: Iterable[subprocess.Popen], deadline: float) -> None:
    """Wait for each of ``procs`` until ``deadline`` (``time.monotonic()``); kill one still running then."""
    for proc in procs:
        try:
            proc.wait(timeout=max(deadline - time.monotonic(), 0.01))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def stop_hurried(procs: Iterable[subprocess.Popen], timeout: float = 10.0) -> None:
    """Stop ``procs`` as a second Ctrl-C does, for a teardown whose way out is not under test: SIGINT to each, and
    to one still running 0.2 s later (its handler has counted the first by then) a second one, so that the node
    does not wait on the way out for readers' acknowledgements (a reader of a SIGKILLed process stays matched
    until DDS gives it up, seconds later); killed ``timeout`` s after the first signal."""
    procs = [p for p in procs if p.poll() is None]
    sent = time.monotonic()
    for proc in procs:
        proc.send_signal(signal.SIGINT)
    for proc in procs:
        try:
            proc.wait(timeout=max(sent + 0.2 - time.monotonic(), 0.01))
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGINT)  # the first one has been taken by now: this one counts as the second
    _reap(procs, sent + timeout)  # (a third would make a node leave at once, exit 130)


def wait_exit(proc: subprocess.Popen, timeout: float) -> int | None:
    """Wait up to ``timeout`` s for ``proc`` to exit by itself."""
    deadline = time.monotonic() + timeout
    while proc.poll() is None:  # polled at least once: wait_exit(p, 0) is "has it exited?"
        if time.monotonic() >= deadline:
            return None
        time.sleep(0.05)
    return proc.returncode


@contextmanager
def listener(name: str) -> Iterator[tuple[Any, Any]]:
    """(node, executor) of a node ``name`` in its own rclpy context in this test process (on the domain that
    ``ROS_DOMAIN_ID`` names); node, executor and context are shut down on leaving, also after a failure."""
    import rclpy
    import rclpy.executors

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node(name, context=context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        try:
            yield node, executor
        finally:
            executor.shutdown()
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)

def spin_until(executor, cond, timeout: float) -> bool:
    """Spin ``executor`` until ``cond()`` is true or ``timeout`` [s] passes; return ``cond()``."""
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
    return cond()


def call(node, executor, srv_type, name: str, request, timeout: float = 30.0):
    """Call service ``name`` of type ``srv_type`` from ``node`` and spin ``executor`` for the answer.

    Waits up to ``timeout`` [s] for the service to appear and again for its answer; fails the test (assert
    naming the service) if either does not come. Returns the response."""
    client = node.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=timeout), f"service {name} not available"
    future = client.call_async(request)
    executor.spin_until_future_complete(future, timeout_sec=timeout)
    assert future.result() is not None, f"no answer from {name}"
    return future.result()


def actuator_state_msg(first: int, count: int, start_ns: int, fill: float = 0.0, arrays: dict | None = None,
                       sample_period: float = 1e-3):
    """A ``rig_interfaces/ActuatorState`` block of samples ``first`` .. ``first + count - 1`` of a test that started
    at ``start_ns`` [ns], as the rig publishes it: every post array (``rig_sim.streams.POST_ARRAYS``, (4, count)
    [SI]) is ``fill`` unless given in ``arrays`` (name -> (4, count)); flags 0; ``sample_period`` [s]."""
    import numpy as np

    from rig_interfaces.msg import ActuatorState
    from rig_sim import streams
    from rig_sim.nodes.convert import to_ros

    block = type("Block", (), {"first_index": first, "sample_period": sample_period, "count": count})()
    for name in streams.POST_ARRAYS:
        setattr(block, name, np.asarray((arrays or {}).get(name, np.full((4, count), fill)), dtype=float))
    block.flags = np.zeros((4, count), dtype=np.uint8)
    return to_ros(ActuatorState(), streams.actuator_state_dict(block, start_ns))


def wait_test_elapsed(test_id: str, seconds: float, timeout: float = 90.0) -> bool:
    """Until the rig's latched/2 Hz status says test ``test_id`` has run ``seconds`` [s] (a listener of its own
    on the domain ``ROS_DOMAIN_ID`` names); True if it did within ``timeout`` [s]."""
    from rig_interfaces.msg import RigStatus
    from rig_sim import topics
    from rig_sim.nodes import qos

    with listener("elapsed_probe") as (node, executor):
        seen: list = []
        node.create_subscription(RigStatus, topics.STATUS, lambda s: seen.append(
            s.test_id == test_id and s.elapsed >= seconds), qos.LATCHED)
        return spin_until(executor, lambda: any(seen), timeout)
