"""Control and watch the live rig without the ``ros2`` CLI (it is not on PyPI, so not in the venv).

    python -m rig_sim.ctl status                     # the rig's status (state, %, margins, consumers), once
    python -m rig_sim.ctl status --watch             # ... every time it changes (2 Hz while a test runs)
    python -m rig_sim.ctl start config/tests/sine.yaml [--set amplitude=0.02] [--test-id ID] [--wait]
    python -m rig_sim.ctl stop [--reason "operator"] # ramp the posts to 0, status finished
    python -m rig_sim.ctl abort [--reason "..."]     # freeze the posts, status fault
    python -m rig_sim.ctl echo /suspension/sensors [--count 5]

Options may come before or after the command (``ctl echo /rig/status --timeout 3``). ``start`` gives each test a
unique id (``<test>-<date>T<time>``, or ``--test-id``), waits for the test's first status and says how it began;
``--wait`` follows it to its end. ``echo`` of a block stream says which samples it did not receive.

Uses the environment's ``ROS_DOMAIN_ID`` / ``ROS_AUTOMATIC_DISCOVERY_RANGE`` like every node. Exit codes:
0 done, 1 no answer (no rig / topic in this domain within ``--timeout``), 2 bad input or the request was refused,
3 the started test ended in a FAULT (its reason printed).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from datetime import datetime
from typing import Any

import numpy as np

from rig_sim.errors import ParameterError
from rig_sim.nodes import nodeutil
from rig_sim.rig import preflight


def format_status(msg: Any) -> str:
    """One RigStatus as a few human-readable lines (units in the text)."""
    lines = [f"rig: {msg.state_name}  test {msg.test_id or '-'}  {msg.reason}"]
    if msg.duration > 0:
        lines.append(f"  elapsed {msg.elapsed:.2f} of {msg.duration:g} s ({msg.percent:.0f} %), {msg.samples} samples")
        lines.append(f"  margins: stroke {msg.stroke_margin * 1e3:.1f} mm, velocity {msg.velocity_margin:.3f} m/s, "
                     f"acceleration {msg.acceleration_margin:.1f} m/s^2")
    if msg.fault_post or msg.fault_limit:
        lines.append(f"  fault: post {msg.fault_post or '-'}, limit {msg.fault_limit or '-'}")
    if len(msg.consumers):
        written = list(msg.consumer_written_index) or list(msg.consumer_next_index)  # what each holds (the bag)
        lines.append("  consumers: " + ", ".join(f"{c} at sample {i}" + (f" ({w} written)" if w != i else "")
                                                 for c, i, w in zip(msg.consumers, msg.consumer_next_index, written)))
    return "\n".join(lines)


def format_message(data: dict[str, Any]) -> str:
    """A decoded message dict as one line; long numeric arrays shortened to size, min and max."""

    def short(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: short(x) for k, x in v.items()}
        if isinstance(v, np.ndarray):
            if v.size <= 6:
                return v.tolist()
            return f"<{v.size} values, {np.min(v):.6g} .. {np.max(v):.6g}>"
        if isinstance(v, (list, tuple)) and len(v) > 6:
            return f"<{len(v)} items>"
        return v

    return str(short(data))


class _Ctl:
    """A short-lived ROS node for one command."""

    def __init__(self) -> None:
        import rclpy

        nodeutil.init_ros(None)
        self.rclpy = rclpy
        self.node = rclpy.create_node("rig_ctl")

    def spin_until(self, cond, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not cond() and time.monotonic() < deadline and not nodeutil.stop_requested():
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
        return bool(cond())

    def call(self, srv_type: Any, name: str, request: Any, timeout: float) -> Any:
        client = self.node.create_client(srv_type, name)
        if not self.spin_until(client.service_is_ready, timeout):
            return None
        future = client.call_async(request)
        self.spin_until(future.done, timeout)
        return future.result() if future.done() else None

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def _status(ctl: _Ctl, args: argparse.Namespace) -> int:
    from rig_interfaces.msg import RigStatus
    from rig_sim import topics
    from rig_sim.nodes import qos

    got: list = []
    ctl.node.create_subscription(RigStatus, topics.STATUS, got.append, qos.LATCHED)
    if not ctl.spin_until(lambda: bool(got), args.timeout):
        print(f"ctl: no rig status within {args.timeout} s (is the rig running, with the same ROS_DOMAIN_ID?)",
              file=sys.stderr)
        return 1
    print(format_status(got[-1]), flush=True)
    if args.watch:
        shown = len(got)
        while not nodeutil.stop_requested() and ctl.rclpy.ok():
            ctl.rclpy.spin_once(ctl.node, timeout_sec=0.1)
            for msg in got[shown:]:
                print(format_status(msg), flush=True)
            shown = len(got)
    return 0


def _start(ctl: _Ctl, args: argparse.Namespace) -> int:
    import dataclasses

    from rig_interfaces.msg import TestDescription
    from rig_interfaces.srv import StartTest
    from rig_sim import streams, topics
    from rig_sim.model.params import load_vehicle
    from rig_sim.nodes.convert import to_ros
    from rig_sim.rig.description import apply_overrides, load_test

    try:
        spec = apply_overrides(load_test(args.file), args.set)
    except ParameterError as exc:
        print(f"ctl: error: {exc}", file=sys.stderr)
        return 2
    # an id the user gives (--test-id, or --set test_id=...) is used as given; a file's id is made unique, so two
    # starts of the same file are two tests
    given = args.test_id or ("" if not any(kv.split("=", 1)[0].strip() == "test_id" for kv in args.set)
                             else spec.test_id)
    spec = dataclasses.replace(spec, test_id=given or unique_test_id(spec.test_id or spec.profile))
    statuses = _watch_status(ctl)
    request = StartTest.Request(test=to_ros(TestDescription(), {**spec.to_dict(), "start_stamp": streams.time_dict(0)}))
    if args.run_into_limits:  # the rig's pre-flight lets this one start (then back to refusing)
        preflight.gate(spec, load_vehicle(), True, lambda m: print(f"ctl: {m}", flush=True))
        _set_rig_preflight(ctl, "allow", args.timeout)
    answer = ctl.call(StartTest, topics.SERVICE_START, request, args.timeout)
    if args.run_into_limits:
        _set_rig_preflight(ctl, "refuse", args.timeout)
    if answer is None:
        print(f"ctl: no answer from {topics.SERVICE_START} within {args.timeout} s (is the rig running?)",
              file=sys.stderr)
        return 1
    print(f"ctl: {answer.message}" + (f" (test id {answer.test_id})" if answer.test_id else ""), flush=True)
    if not answer.accepted:
        return 2
    return _follow(ctl, statuses, answer.test_id or spec.test_id, args.timeout, args.wait)


def unique_test_id(base: str) -> str:
    """``<base>-<local date>T<time to the ms>``: a new id for every start (two tests never share one)."""
    return f"{base}-{datetime.now().strftime('%Y%m%dT%H%M%S.%f')[:-3]}"


def _watch_status(ctl: _Ctl) -> list:
    """Every RigStatus from now on (a list that fills while the node spins)."""
    from rig_interfaces.msg import RigStatus
    from rig_sim import topics
    from rig_sim.nodes import qos

    got: list = []
    ctl.node.create_subscription(RigStatus, topics.STATUS, got.append, qos.profile({**topics.QOS["latched"],
                                                                                    "depth": 100}))
    return got


def _follow(ctl: _Ctl, statuses: list, test_id: str, timeout: float, to_end: bool) -> int:
    """After a start: the test's first status (and with ``to_end`` its last); 3 if it ended in a FAULT."""
    def of_test() -> list:
        return [s for s in statuses if s.test_id == test_id and s.state_name != "idle"]

    if not ctl.spin_until(lambda: bool(of_test()), timeout):
        print(f"ctl: no status of test {test_id} within {timeout} s (it was accepted; ctl status shows it)",
              file=sys.stderr)
        return 1
    ended = ("finished", "fault")
    if to_end:
        shown = 0
        while not nodeutil.stop_requested() and ctl.rclpy.ok() and of_test()[-1].state_name not in ended:
            ctl.rclpy.spin_once(ctl.node, timeout_sec=0.1)
            for msg in of_test()[shown:]:
                print(f"ctl: {msg.state_name} {msg.elapsed:.1f} of {msg.duration:g} s ({msg.percent:.0f} %)",
                      flush=True)
            shown = len(of_test())
    last = of_test()[-1]
    if last.state_name == "fault":
        print(f"ctl: test {test_id} ended in FAULT: {last.reason}", file=sys.stderr)
        return nodeutil.EXIT_FAULT
    print(f"ctl: test {test_id} {last.state_name}: {last.reason}", flush=True)
    return 0


def _set_rig_preflight(ctl: _Ctl, value: str, timeout: float) -> None:
    """Set the rig's ``preflight`` parameter (refuse | allow) through its set_parameters service."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    value_msg = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    ctl.call(SetParameters, "/rig/set_parameters", SetParameters.Request(
        parameters=[Parameter(name="preflight", value=value_msg)]), timeout)


def _stop(ctl: _Ctl, args: argparse.Namespace) -> int:
    from rig_interfaces.srv import StopTest
    from rig_sim import topics

    name = topics.SERVICE_STOP if args.command == "stop" else topics.SERVICE_ABORT
    answer = ctl.call(StopTest, name, StopTest.Request(reason=args.reason), args.timeout)
    if answer is None:
        print(f"ctl: no answer from {name} within {args.timeout} s (is the rig running?)", file=sys.stderr)
        return 1
    print(f"ctl: {answer.message}", flush=True)
    return 0 if answer.success else 2


def _echo(ctl: _Ctl, args: argparse.Namespace) -> int:
    from rclpy.qos import DurabilityPolicy

    from rig_sim import topics
    from rig_sim.nodes import qos
    from rig_sim.nodes.convert import from_ros
    from rig_sim.nodes.typeutil import message_class

    types: list[str] = []

    def found() -> bool:
        types[:] = dict(ctl.node.get_topic_names_and_types()).get(args.topic, [])
        return bool(types)

    if not ctl.spin_until(found, args.timeout):
        print(f"ctl: topic {args.topic} not seen within {args.timeout} s", file=sys.stderr)
        return 1
    infos = ctl.node.get_publishers_info_by_topic(args.topic)
    latched = any(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    # our own topics with their own QoS (a stream's history is 1000 blocks deep: a depth-1 reader dropped blocks)
    known = topics.RECORDED.get(args.topic)
    profile = qos.profile(known[1]) if known else qos.LATCHED if latched else qos.OTHER
    got: list = []
    ctl.node.create_subscription(message_class(types[0]), args.topic, got.append, profile)
    printed, gaps = 0, BlockGaps()
    while not nodeutil.stop_requested() and ctl.rclpy.ok() and (args.count <= 0 or printed < args.count):
        ctl.rclpy.spin_once(ctl.node, timeout_sec=0.1)
        batch, got[:] = list(got), []  # printed messages are not kept (a long echo of a stream)
        for msg in batch:
            if args.count > 0 and printed >= args.count:
                break
            data = from_ros(msg)
            missing = gaps.add(data)
            if missing:
                print(f"ctl: echo {args.topic}: {missing}", file=sys.stderr, flush=True)
            print(f"{args.topic} [{types[0]}] {format_message(data)}", flush=True)
            printed += 1
    if gaps.missing:
        print(f"ctl: echo {args.topic}: {gaps.missing} samples not received in {gaps.gaps} gap(s)", file=sys.stderr)
    return 0


class BlockGaps:
    """Which samples of a block stream an echo did not receive (``first_index`` / ``count`` of each block)."""

    def __init__(self) -> None:
        self.next: dict[int, int] = {}  # test start stamp [ms] -> next sample index expected
        self.missing = 0
        self.gaps = 0

    def add(self, data: dict[str, Any]) -> str:
        """Note a message; a line saying which samples are missing before it ("" = none, or not a block)."""
        if not {"first_index", "count", "sample_period", "header"} <= data.keys():
            return ""
        st = data["header"]["stamp"]
        first, n = int(data["first_index"]), int(data["count"])
        start = int(st["sec"]) * 1_000_000_000 + int(st["nanosec"]) - round(first * float(data["sample_period"]) * 1e9)
        key = start // 1_000_000  # the test's start stamp to the ms (every block of a test gives the same)
        expected = self.next.get(key, first)
        self.next[key] = max(expected, first + n)
        if first <= expected:
            return ""
        self.missing += first - expected
        self.gaps += 1
        return f"samples {expected} .. {first - 1} not received ({first - expected} samples)"


def _seconds(text: str) -> float:
    """argparse type of ``--timeout``: a finite number of seconds in (0, 86400]."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 < value <= 86400.0:  # also refuses nan and inf
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: allowed a number of seconds > 0 and <= 86400")
    return value


def _count(text: str) -> int:
    """argparse type of ``--count``: an integer >= 0 (0 = until Ctrl-C)."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: allowed an integer >= 0 (0 = until Ctrl-C)")
    return value


def _parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--timeout", type=_seconds, default=argparse.SUPPRESS,
                        help="wait this long [s] for the rig / topic (default 10)")
    parser = argparse.ArgumentParser(prog="python -m rig_sim.ctl", description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawTextHelpFormatter,
                                     parents=[common])
    sub = parser.add_subparsers(dest="command", required=True)
    st = sub.add_parser("status", help="print the rig's status", parents=[common])
    st.add_argument("--watch", action="store_true", help="keep printing every status until Ctrl-C")
    s = sub.add_parser("start", help="start the test of a test YAML file", parents=[common])
    s.add_argument("file", help="test YAML file (config/tests/*.yaml)")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a test field")
    s.add_argument("--test-id", default="", help="the test's id (default: <test>-<date>T<time>, unique)")
    s.add_argument("--wait", action="store_true", help="follow the test to its end (exit 3 if it faults)")
    s.add_argument(preflight.OPT_IN_FLAG, action="store_true", help=preflight.OPT_IN_HELP)
    for name in ("stop", "abort"):
        p = sub.add_parser(name, help=f"{name} the running test", parents=[common])
        p.add_argument("--reason", default=f"{name} requested by ctl", help="why (recorded in the rig status)")
    e = sub.add_parser("echo", help="print the messages of a topic", parents=[common])
    e.add_argument("topic", help="topic name, e.g. /rig/status or /suspension/sensors")
    e.add_argument("--count", type=_count, default=0, help="stop after this many messages (0 = until Ctrl-C)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Command line of ``python -m rig_sim.ctl``."""
    args = _parser().parse_args(argv)
    args.timeout = getattr(args, "timeout", 10.0)
    try:
        ctl = _Ctl()
    except Exception as exc:  # rclpy.init: a bad --ros-args / environment (RCLError is no OSError)
        print(f"ctl: error: ROS could not start: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}",
              file=sys.stderr)
        return 2
    try:
        return {"status": _status, "start": _start, "stop": _stop, "abort": _stop, "echo": _echo}[args.command](
            ctl, args)
    except OSError as exc:  # e.g. a test file that cannot be read
        print(f"ctl: error: {exc}", file=sys.stderr)
        return 2
    finally:
        ctl.close()


if __name__ == "__main__":
    sys.exit(main())
