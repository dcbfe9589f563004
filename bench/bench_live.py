"""Benchmark (not a test): rig + suspension + recorder live over Fast DDS at 1 kHz sampling.

Prints: real-time factor achieved, lost samples, input-to-output latency p50/p99, CPU per node,
and the speed-up of the as-fast-as-possible mode (real_time_factor 0, back-pressure).

    source tools/env.sh && python bench/bench_live.py [--duration 60] [--afap-duration 20] [--block-size 50]

Latency: for each block of sensor frames, (time the listener received it) - (wall-clock time of the
block's last sample, i.e. its stamp: the rig stamps sample 0 with the wall clock at the start of the
test). So it includes the rig's release of the block (once its last sample is due), DDS twice and
the suspension's integration. Targets on a 2-core machine: RTF 1.0 with 0 lost samples, all nodes
together <= 1 core, p99 <= one block + 5 ms, as-fast-as-possible >= 3x real time.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(90 + os.getpid() % 10))

import rclpy  # noqa: E402
import rosproc  # noqa: E402

from rig_interfaces.msg import ActuatorState, RigStatus, SensorFrame  # noqa: E402
from rig_sim.nodes import qos  # noqa: E402
from rig_sim.nodes.convert import stamp_ns  # noqa: E402

CLK_TCK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process [s] (from /proc)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except FileNotFoundError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def run(duration: float, rtf: float, block: int, record: bool, workdir: Path) -> dict:
    """One live session; returns the measured figures."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench_listener", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    sensor_rx: list[tuple[int, int, int]] = []  # (first_index, count, receive ns)
    act_rx: list[tuple[int, int, int]] = []
    status: list = []
    start_ns: list[int] = []

    def on_sensors(msg: SensorFrame) -> None:
        sensor_rx.append((msg.first_index, msg.count, time.time_ns()))
        if msg.first_index == 0:
            start_ns.append(stamp_ns(msg.header.stamp))

    node.create_subscription(SensorFrame, qos.TOPIC_SENSORS, on_sensors, qos.STREAM)
    node.create_subscription(ActuatorState, qos.TOPIC_ACTUATOR,
                             lambda m: act_rx.append((m.first_index, m.count, time.time_ns())), qos.STREAM)
    node.create_subscription(RigStatus, qos.TOPIC_STATUS, status.append, qos.LATCHED)
    tag = f"rtf{rtf:g}"
    consumers = ["suspension", "recorder"] if record else ["suspension"]
    procs = {"suspension": rosproc.start("suspension", {}, log=workdir / f"{tag}-suspension.log")}
    if record:
        procs["recorder"] = rosproc.start("recorder", {"output": str(workdir / f"bag_{tag}"), "stop_on_finish": True},
                                          log=workdir / f"{tag}-recorder.log")
    procs["rig"] = rosproc.start("rig", {"profile": "iso_shaping", "road_class": "C", "speed": 20.0,
                                         "duration": duration, "start_delay": 0.5, "autostart": True,
                                         "exit_on_finish": True, "real_time_factor": rtf, "block_size": block,
                                         "consumers": consumers, "autostart_wait": 60.0, "test_id": f"bench-{tag}"},
                                 log=workdir / f"{tag}-rig.log")
    n_expected = int(round(duration / 0.001)) + 1
    cpu0: dict[str, float] = {}
    t_first = None
    try:
        deadline = time.monotonic() + 60 + 20 * duration
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
            if t_first is None and act_rx:
                t_first = time.monotonic()
                cpu0 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
                cpu_listener0 = time.process_time()
            done = any(s.state_name in ("finished", "fault") for s in status)
            if done and sum(c for _, c, _ in sensor_rx) >= n_expected:
                break
        t_last = time.monotonic()
        cpu1 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
        cpu_listener = time.process_time() - cpu_listener0
        if record:
            rosproc.wait_exit(procs["recorder"], 30.0)
    finally:
        for p in procs.values():
            rosproc.stop(p)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    wall = t_last - t_first
    received = sum(c for _, c, _ in sensor_rx)
    lat = []
    if start_ns:
        s0 = start_ns[0]
        lat = [(rx - (s0 + (first + count - 1) * 1_000_000)) / 1e6 for first, count, rx in sensor_rx]
    act_to_sens = []
    act_by_index = {first: rx for first, _, rx in act_rx}
    for first, _, rx in sensor_rx:
        if first in act_by_index:
            act_to_sens.append((rx - act_by_index[first]) / 1e6)
    out = {
        "duration_s": duration, "rtf_set": rtf, "wall_s": wall, "rtf": duration / wall if wall > 0 else float("nan"),
        "expected": n_expected, "received": received, "lost": n_expected - received,
        "latency_p50_ms": float(np.percentile(lat, 50)) if lat else float("nan"),
        "latency_p99_ms": float(np.percentile(lat, 99)) if lat else float("nan"),
        "dds_p50_ms": float(np.percentile(act_to_sens, 50)) if act_to_sens else float("nan"),
        "dds_p99_ms": float(np.percentile(act_to_sens, 99)) if act_to_sens else float("nan"),
        "cpu": {n: (cpu1[n] - cpu0[n]) / wall for n in procs},
        "cpu_listener": cpu_listener / wall,
        "status": status[-1].state_name if status else "?",
    }
    if record:
        from analysis.reader import open_bag

        with open_bag(workdir / f"bag_{tag}") as bag:
            out["recorded"] = len(bag.read("/suspension/sensors"))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=60.0, help="real-time test length [s]")
    parser.add_argument("--afap-duration", type=float, default=20.0, help="as-fast-as-possible test length [s]")
    parser.add_argument("--block-size", type=int, default=50)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        rt = run(args.duration, 1.0, args.block_size, True, work)
        fast = run(args.afap_duration, 0.0, args.block_size, True, work)
    block_ms = args.block_size * 1.0
    print(f"live 4-poster benchmark, block {args.block_size} samples ({block_ms:.0f} ms), 1 kHz, "
          f"{os.cpu_count()} cores, full-vehicle model, ISO C road")
    print(f"  real time  : {rt['duration_s']:.0f} s test in {rt['wall_s']:.2f} s wall -> RTF {rt['rtf']:.3f} "
          f"(target 1.0); status {rt['status']}")
    print(f"  lost       : {rt['lost']} of {rt['expected']} samples at the listener; recorded "
          f"{rt.get('recorded', '?')} (target 0 lost)")
    print(f"  latency    : sample->output p50 {rt['latency_p50_ms']:.1f} ms, p99 {rt['latency_p99_ms']:.1f} ms "
          f"(target p99 <= {block_ms + 5:.0f} ms); actuator->sensor msg p50 {rt['dds_p50_ms']:.1f} ms, "
          f"p99 {rt['dds_p99_ms']:.1f} ms")
    total = sum(rt["cpu"].values())
    print("  CPU        : " + ", ".join(f"{n} {100 * c:.0f} %" for n, c in rt["cpu"].items())
          + f" = {100 * total:.0f} % of one core (target <= 100 %); listener {100 * rt['cpu_listener']:.0f} %")
    print(f"  AFAP       : {fast['duration_s']:.0f} s test in {fast['wall_s']:.2f} s -> {fast['rtf']:.2f}x real time "
          f"(target >= 3x); lost {fast['lost']}, recorded {fast.get('recorded', '?')}; CPU "
          + ", ".join(f"{n} {100 * c:.0f} %" for n, c in fast["cpu"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
