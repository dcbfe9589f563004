"""Benchmark (not a test): rig + suspension + recorder live over Fast DDS at 1 kHz sampling.

Prints: real-time factor achieved, lost samples, input-to-output latency p50/p99/max over the whole run and in
steady state (blocks due after the first second), the first output's delay, CPU per node, the speed-up of the
as-fast-as-possible mode (real_time_factor 0, back-pressure), and the per-block timeline of the chain: for each
stage (rig release, rig work, DDS, the suspension's queue / convert / integrate / build / publish, DDS, listener)
the first block's time and p50/p99/max [ms]. The timeline joins the DDS source and reception timestamps of what the
listener receives with the nodes' own per-block marks (``rig_sim.nodes.timing``, written because the benchmark
sets ``RIG_SIM_TIMELINE``).

    source tools/env.sh && python bench/bench_live.py [--duration 60] [--afap-duration 20] [--block-size 50]

Every clock starts at the rig's test start stamp (``/rig/test`` ``start_stamp``: the wall clock of sample 0),
never at the first message the listener receives. RTF: test time of the last actuator sample / (its receive
time - start stamp). Latency: for each block of sensor frames, (time the listener received it) - (wall-clock
time of the block's last sample: start stamp + index * 1 ms). The test is started (``/rig/start_test``) only
once the listener is matched with the rig and the suspension, so no block reaches it late by discovery; a
run that receives nothing (the rig refused the test, a node died) reports NaN figures and why, exit 1.
The latency includes the rig's release of the block (once its last sample is due), DDS twice and
the suspension's integration. Targets on a 2-core machine: RTF 1.0 with 0 lost samples, all nodes
together <= 1 core, first output and p99 <= one block + 5 ms, as-fast-as-possible >= 5x real time.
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

from rig_interfaces.msg import ActuatorState, RigStatus, SensorFrame, TestDescription  # noqa: E402
from rig_interfaces.srv import StartTest  # noqa: E402
from rig_sim import topics  # noqa: E402
from rig_sim.nodes import qos  # noqa: E402
from rig_sim.nodes.convert import stamp_ns  # noqa: E402
from rig_sim.nodes.timing import TIMELINE_VARIABLE, read_timeline  # noqa: E402

CLK_TCK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process [s] (from /proc)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except FileNotFoundError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


#: name of the benchmark's listener node
LISTENER_NODE = "bench_listener"
#: the steady-state figures leave out the blocks due in the first second of a test [s]
STEADY_AFTER_S = 1.0


def live_figures(start_ns: int | None, n_expected: int, period_ns: int, act_rx: list[tuple[int, int, int]],
                 sensor_rx: list[tuple[int, int, int]]) -> dict:
    """Figures of one live run from what the listener received; every clock starts at the rig's start stamp.

    start_ns: the test's ``start_stamp`` [ns] (wall clock of sample 0, from ``/rig/test``), None if never seen;
    act_rx / sensor_rx: (first_index, count, receive wall time [ns], ...) of each ActuatorState / SensorFrame block
    (further items, such as the DDS timestamps, are not used here).
    RTF = test time of the last actuator sample received / (its receive time - start stamp), so a listener that
    discovers the rig late does not shorten the wall time (the former clock started at the first message
    received). Latency of a block = receive time - stamp of its last sample (start + (first + count - 1) T).
    First output: the latency of the sensor block holding sample 0 (or the lowest index received). Steady state:
    the blocks whose last sample is due at least ``STEADY_AFTER_S`` after the start stamp.
    Missing data gives NaN figures and ``lost`` = every sample, never an exception.
    """
    act_rx = [tuple(r[:3]) for r in act_rx]
    sensor_rx = [tuple(r[:3]) for r in sensor_rx]
    received = sum(c for _, c, _ in sensor_rx)
    nan = float("nan")
    out = {"expected": n_expected, "received": received, "lost": n_expected - received,
           "actuator_received": sum(c for _, c, _ in act_rx), "wall_s": nan, "rtf": nan,
           "latency_p50_ms": nan, "latency_p99_ms": nan, "latency_max_ms": nan, "first_block_delay_ms": nan,
           "first_output_delay_ms": nan, "steady_p50_ms": nan, "steady_p99_ms": nan, "steady_max_ms": nan,
           "dds_p50_ms": nan, "dds_p99_ms": nan}
    if start_ns is None:
        return out

    def due(first: int, count: int) -> int:
        return start_ns + (first + count - 1) * period_ns

    if act_rx:
        first, count, rx = max(act_rx, key=lambda r: r[0] + r[1])
        wall = (rx - start_ns) / 1e9
        out["wall_s"] = wall
        out["rtf"] = (first + count - 1) * period_ns / 1e9 / wall if wall > 0 else nan
        f0, c0, rx0 = min(act_rx, key=lambda r: r[0])
        out["first_block_delay_ms"] = (rx0 - due(f0, c0)) / 1e6
    if sensor_rx:
        lat = [(rx - due(first, count)) / 1e6 for first, count, rx in sensor_rx]
        out["latency_p50_ms"] = float(np.percentile(lat, 50))
        out["latency_p99_ms"] = float(np.percentile(lat, 99))
        out["latency_max_ms"] = float(np.max(lat))
        out["first_output_delay_ms"] = lat[int(np.argmin([first for first, _, _ in sensor_rx]))]
        steady = [v for v, (first, count, _) in zip(lat, sensor_rx)
                  if due(first, count) - start_ns >= STEADY_AFTER_S * 1e9]
        if steady:
            out["steady_p50_ms"], out["steady_p99_ms"] = (float(v) for v in np.percentile(steady, (50, 99)))
            out["steady_max_ms"] = float(np.max(steady))
    act_by_index = {first: rx for first, _, rx in act_rx}
    act_to_sens = [(rx - act_by_index[first]) / 1e6 for first, _, rx in sensor_rx if first in act_by_index]
    if act_to_sens:
        out["dds_p50_ms"] = float(np.percentile(act_to_sens, 50))
        out["dds_p99_ms"] = float(np.percentile(act_to_sens, 99))
    return out


#: the per-block timeline of the chain: (label, from mark, to mark). Marks: "due" (the block's last sample is due:
#: start stamp + index * T), "rig.*" and "suspension.*" (the nodes' ``rig_sim.nodes.timing`` files: received = DDS
#: reception, taken = the executor hands the block to the callback), "sens.src" / "sens.rx" / "sens.cb" (the
#: SensorFrame's DDS source and reception timestamps at the listener, and its callback)
TIMELINE = (
    ("rig release: due -> rig begins the block", "due", "rig.begun"),
    ("rig: step + build + publish", "rig.begun", "rig.published"),
    ("DDS rig -> suspension", "rig.published", "suspension.received"),
    ("suspension: DDS -> callback", "suspension.received", "suspension.taken"),
    ("suspension: held before processing", "suspension.taken", "suspension.started"),
    ("suspension: convert", "suspension.started", "suspension.converted"),
    ("suspension: integrate + sensor model", "suspension.converted", "suspension.integrated"),
    ("suspension: build messages", "suspension.integrated", "suspension.built"),
    ("suspension: publish", "suspension.built", "suspension.published"),
    ("DDS suspension -> listener", "sens.src", "sens.rx"),
    ("listener: DDS -> callback", "sens.rx", "sens.cb"),
    ("total: due -> listener callback", "due", "sens.cb"),
)


def timeline(start_ns: int | None, period_ns: int, sensor_rx: list[tuple], nodes: dict[str, dict]) -> dict:
    """Per stage of :data:`TIMELINE`: (first block, p50, p99, max) [ms] over the whole run and in steady state.

    sensor_rx: (first_index, count, callback ns, DDS source ns, DDS reception ns) per SensorFrame at the listener;
    nodes: node name -> ``rig_sim.nodes.timing.read_timeline`` columns. A stage whose marks are missing is left out.
    """
    if start_ns is None or not sensor_rx:
        return {}
    rows = {name: {int(f): j for j, f in enumerate(cols["first_index"])} for name, cols in nodes.items()}
    blocks = []
    for first, count, cb, src, rx in sorted(sensor_rx):
        marks = {"due": start_ns + (first + count - 1) * period_ns, "sens.src": src, "sens.rx": rx, "sens.cb": cb}
        for name, cols in nodes.items():
            j = rows[name].get(int(first))
            if j is not None:
                marks.update({f"{name}.{k}": int(v[j]) for k, v in cols.items() if k != "first_index"})
        blocks.append(marks)
    steady = [m for m in blocks if m["due"] - start_ns >= STEADY_AFTER_S * 1e9]
    out = {}
    for label, a, b in TIMELINE:
        every = [(m[b] - m[a]) / 1e6 for m in blocks if a in m and b in m]
        calm = [(m[b] - m[a]) / 1e6 for m in steady if a in m and b in m]
        if every:
            first = (blocks[0][b] - blocks[0][a]) / 1e6 if a in blocks[0] and b in blocks[0] else float("nan")
            out[label] = {"first": first, "all": _p50_p99_max(every), "steady": _p50_p99_max(calm)}
    return out


def _p50_p99_max(values: list[float]) -> tuple[float, float, float]:
    if not values:
        return (float("nan"),) * 3
    p50, p99 = np.percentile(values, (50, 99))
    return float(p50), float(p99), float(np.max(values))


def run(duration: float, rtf: float, block: int, record: bool, workdir: Path, rig_params: dict | None = None,
        start_timeout: float = 90.0) -> dict:
    """One live session; returns the measured figures (``error`` says why figures are missing, if they are).

    The test is started through ``/rig/start_test`` only once the listener is matched with the rig's and the
    suspension's publishers and every consumer has subscribed to the actuator stream: no block reaches the
    listener late through discovery, and the listener is not one of the rig's consumers (it never gates the
    as-fast-as-possible mode). rig_params: extra rig parameters (tests); start_timeout: give up [s] when the
    chain is not matched this long after the rig started.
    """
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(LISTENER_NODE, context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    # (first_index, count, callback ns, DDS source ns, DDS reception ns)
    sensor_rx: list[tuple[int, int, int, int, int]] = []
    act_rx: list[tuple[int, int, int, int, int]] = []
    status: list = []
    tests: list = []
    tag = f"rtf{rtf:g}"
    test_id = f"bench-{tag}"
    subs = [node.create_subscription(SensorFrame, topics.SENSORS, lambda m, i: sensor_rx.append(_rx(m, i)),
                                     qos.STREAM),
            node.create_subscription(ActuatorState, topics.ACTUATOR, lambda m, i: act_rx.append(_rx(m, i)),
                                     qos.STREAM),
            node.create_subscription(RigStatus, topics.STATUS, status.append, qos.LATCHED),
            node.create_subscription(TestDescription, topics.TEST, tests.append, qos.LATCHED)]
    client = node.create_client(StartTest, topics.SERVICE_START)
    consumers = ["suspension", "recorder"] if record else ["suspension"]
    timeline_dir = workdir / f"timeline-{tag}"
    os.environ[TIMELINE_VARIABLE] = str(timeline_dir)  # the nodes write their per-block marks there
    procs = {"suspension": rosproc.start("suspension", {}, log=workdir / f"{tag}-suspension.log")}
    if record:
        procs["recorder"] = rosproc.start("recorder", {"output": str(workdir / f"bag_{tag}"), "stop_on_finish": True},
                                          log=workdir / f"{tag}-recorder.log")
    params = {"profile": "iso_shaping", "road_class": "C", "speed": 20.0, "duration": duration, "start_delay": 0.5,
              "autostart": False, "exit_on_finish": True, "real_time_factor": rtf, "block_size": block,
              "consumers": consumers, "test_id": test_id}
    params.update(rig_params or {})
    procs["rig"] = rosproc.start("rig", params, log=workdir / f"{tag}-rig.log")
    n_expected = int(round(duration / 0.001)) + 1
    t_rig = time.monotonic()
    cpu0 = {n: cpu_seconds(p.pid) for n, p in procs.items()}  # replaced at the test start
    t_cpu0, cpu_listener0 = t_rig, time.process_time()
    error = ""
    started = False
    rig_exit_t = None
    n_rx, last_rx_t = 0, t_rig
    try:
        # start only once the whole chain is matched: the listener hears the rig and the suspension, every
        # consumer (and the listener) subscribes to the actuator stream, the start service is up
        matched = rosproc.spin_until(
            executor, lambda: (all(s.get_publisher_count() > 0 for s in subs)
                               and node.count_subscribers(topics.ACTUATOR) >= len(consumers) + 1
                               and client.service_is_ready()) or procs["rig"].poll() is not None, start_timeout)
        if not matched or procs["rig"].poll() is not None:
            error = (f"the rig exited (code {procs['rig'].returncode}) before the test started"
                     if procs["rig"].poll() is not None else f"the chain was not matched within {start_timeout:.0f} s")
        else:
            request = StartTest.Request()
            request.test.test_id = test_id  # every other field left empty: the rig's parameters
            future = client.call_async(request)
            rosproc.spin_until(executor, future.done, 30.0)
            reply = future.result() if future.done() else None
            if reply is None or not reply.accepted:
                error = f"start refused: {reply.message}" if reply is not None else "no reply from /rig/start_test"
        t_request = time.monotonic()
        deadline = t_rig + start_timeout + 20 * duration
        while not error and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
            now = time.monotonic()
            if not started and tests:
                started = True
                cpu0 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
                t_cpu0, cpu_listener0 = now, time.process_time()
            if not started and now - t_request > 30.0:
                error = "no test description within 30 s of the accepted start request"
                break
            done = any(s.state_name in ("finished", "fault") and s.test_id == test_id for s in status)
            if done and sum(r[1] for r in sensor_rx) >= n_expected:
                break
            if rig_exit_t is None and procs["rig"].poll() is not None:
                rig_exit_t = now
            received = len(act_rx) + len(sensor_rx)
            if received != n_rx:
                n_rx, last_rx_t = received, now
            if rig_exit_t is not None and now - max(rig_exit_t, last_rx_t) > 30.0:
                error = f"the rig exited (code {procs['rig'].returncode}) and no more data arrived for 30 s"
                break
        else:
            error = error or "timed out"
        t_end = time.monotonic()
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
    os.environ.pop(TIMELINE_VARIABLE, None)
    start_ns = stamp_ns(tests[-1].start_stamp) if tests else None
    out = live_figures(start_ns, n_expected, 1_000_000, act_rx, sensor_rx)
    nodes = {f.stem: read_timeline(f) for f in sorted(timeline_dir.glob("*.csv"))} if timeline_dir.is_dir() else {}
    out["timeline"] = timeline(start_ns, 1_000_000, sensor_rx, nodes)
    cpu_wall = t_end - t_cpu0
    if not act_rx and not error:
        error = "no ActuatorState received"
    out.update({
        "duration_s": duration, "rtf_set": rtf, "error": error,
        "cpu": {n: (cpu1[n] - cpu0[n]) / cpu_wall if cpu_wall > 0 else float("nan") for n in procs},
        "cpu_listener": cpu_listener / cpu_wall if cpu_wall > 0 else float("nan"),
        "status": status[-1].state_name if status else "?",
    })
    if record and (workdir / f"bag_{tag}").exists():
        from analysis.reader import open_bag

        try:
            with open_bag(workdir / f"bag_{tag}") as bag:
                out["recorded"] = len(bag.read("/suspension/sensors")) if "/suspension/sensors" in bag.topics else 0
        except Exception as exc:  # a benchmark reports what it could not read
            out["recorded"] = f"unreadable ({exc})"
    return out


def _rx(msg, info: dict) -> tuple[int, int, int, int, int]:
    return msg.first_index, msg.count, time.time_ns(), info["source_timestamp"], info["received_timestamp"]


def print_timeline(tl: dict) -> None:
    """The per-block timeline table: first block, whole run and steady state [ms]."""
    if not tl:
        print("  timeline   : none (no sensor block or no start stamp)")
        return
    print(f"  timeline [ms]{'':34s} first   whole run p50/p99/max    steady (> {STEADY_AFTER_S:g} s) p50/p99/max")
    for label, v in tl.items():
        a, c = v["all"], v["steady"]
        print(f"    {label:44s} {v['first']:7.1f}   {a[0]:7.2f} {a[1]:7.2f} {a[2]:7.1f}    {c[0]:7.2f} {c[1]:7.2f} "
              f"{c[2]:7.1f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=60.0, help="real-time test length [s]")
    parser.add_argument("--afap-duration", type=float, default=20.0, help="as-fast-as-possible test length [s]")
    parser.add_argument("--block-size", type=int, default=50)
    args = parser.parse_args()
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        rt = run(args.duration, 1.0, args.block_size, True, work)
        fast = run(args.afap_duration, 0.0, args.block_size, True, work)
    load1 = os.getloadavg()
    block_ms = args.block_size * 1.0
    print(f"live 4-poster benchmark, block {args.block_size} samples ({block_ms:.0f} ms), 1 kHz, "
          f"{os.cpu_count()} cores, full-vehicle model, ISO C road; load average (1/5/15 min) "
          + "/".join(f"{v:.2f}" for v in load0) + " at the start, " + "/".join(f"{v:.2f}" for v in load1)
          + " at the end")
    print(f"  real time  : {rt['duration_s']:.0f} s test in {rt['wall_s']:.2f} s wall -> RTF {rt['rtf']:.3f} "
          f"(target 1.0); status {rt['status']}")
    print(f"  lost       : {rt['lost']} of {rt['expected']} samples at the listener; recorded "
          f"{rt.get('recorded', '?')} (target 0 lost)")
    print(f"  latency    : sample->output p50 {rt['latency_p50_ms']:.1f} ms, p99 {rt['latency_p99_ms']:.1f} ms, "
          f"max {rt['latency_max_ms']:.0f} ms (target p99 <= {block_ms + 5:.0f} ms); actuator->sensor msg p50 "
          f"{rt['dds_p50_ms']:.1f} ms, p99 {rt['dds_p99_ms']:.1f} ms")
    print(f"  first      : first output {rt['first_output_delay_ms']:.1f} ms after its last input sample was due "
          f"(target <= {block_ms + 5:.0f} ms); first actuator block {rt['first_block_delay_ms']:.1f} ms")
    print(f"  steady     : after the first {STEADY_AFTER_S:g} s p50 {rt['steady_p50_ms']:.1f} ms, p99 "
          f"{rt['steady_p99_ms']:.1f} ms, max {rt['steady_max_ms']:.0f} ms")
    total = sum(rt["cpu"].values())
    print("  CPU        : " + ", ".join(f"{n} {100 * c:.0f} %" for n, c in rt["cpu"].items())
          + f" = {100 * total:.0f} % of one core (target <= 100 %); listener {100 * rt['cpu_listener']:.0f} %")
    print(f"  AFAP       : {fast['duration_s']:.0f} s test in {fast['wall_s']:.2f} s -> {fast['rtf']:.2f}x real time "
          f"(target >= 5x); lost {fast['lost']}, recorded {fast.get('recorded', '?')}; CPU "
          + ", ".join(f"{n} {100 * c:.0f} %" for n, c in fast["cpu"].items()))
    print_timeline(rt["timeline"])
    for name, r in (("real time", rt), ("AFAP", fast)):
        if r["error"]:
            print(f"  {name} run incomplete: {r['error']} (figures above are NaN where nothing arrived)")
    return 1 if rt["error"] or fast["error"] else 0


if __name__ == "__main__":
    sys.exit(main())
