"""The foxglove node (``ros2 run rig_sim foxglove``): a live view of the rig in Foxglove, one message per sample.

Subscribes to the rig's topics and serves them with the Foxglove SDK's WebSocket server (the Foxglove WebSocket
protocol; in Foxglove: *Open connection* -> *Foxglove WebSocket* -> ``ws://127.0.0.1:8765``; layout:
``config/foxglove/rig_live.json``). The port takes clients asking for either subprotocol name, ``foxglove.websocket.v1``
(Lichtblick, older Foxglove Studio) or the SDK's ``foxglove.sdk.v1`` (``rig_sim.nodes.foxglove_compat``). The
block streams are unpacked so that every sample is one message
(a Foxglove plot then shows every sample, not ``[0]`` of a block):

- ``/rig/actuator_state``: one message per sample: ``t`` [s], ``index``, ``fl`` .. ``rr`` with the PostBlock
  fields (command_displacement, displacement [m], velocity [m/s], acceleration [m/s^2], flags);
- ``/suspension/sensors``: one message per sample: ``t``, ``index``, the seven accelerometers [m/s^2] and the two
  string pots [m];
- ``/suspension/state``: one message per sample: ``t``, ``index``, heave [m], pitch, roll [rad], per corner state;
- ``/rig/status``: each RigStatus (state, reason, fault post and limit, ...); ``/rig/test``: the TestDescription.

Field names (and so Foxglove message paths such as ``/suspension/sensors.acc_seat`` or
``/rig/actuator_state.fl.displacement``) are the .msg field names; units are those of the .msg files (SI). Each
message's log time is the sample's stamp (``header.stamp + k * sample_period``). The JSON schemas are derived from
the message classes, never written by hand. The latched topics (status, test description) are sent again to a
client when it subscribes, as a ROS late joiner would get them.

Parameters: ``host`` (127.0.0.1: loopback only by default), ``port`` (8765; 0 picks a free one, logged),
``message_backlog`` (messages buffered per client before the oldest is dropped), ``topics`` (which of the above).
"""

from __future__ import annotations

import json
import sys
import threading
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
from rclpy.node import Node

from rig_sim import topics
from rig_sim.layout import BODY_ACC_CHANNELS, POSTS
from rig_sim.nodes import nodeutil, qos, teardown
from rig_sim.nodes.convert import from_ros
from rig_sim.nodes.foxglove_compat import SUBPROTOCOLS, CompatFront
from rig_sim.nodes.nodeutil import Param
from rig_sim.nodes.typeutil import message_class

#: block fields that describe the block, not a sample
_BLOCK_META = ("header", "first_index", "sample_period", "count")
_JSON_TYPES = {"double": "number", "float": "number", "boolean": "boolean", "string": "string"}
DEFAULT_TOPICS = [topics.ACTUATOR, topics.SENSORS, topics.STATE, topics.STATUS, topics.TEST]
PARAMETERS: list[Param] = [
    Param("host", "127.0.0.1", "address the WebSocket server binds to (127.0.0.1: this machine only; 0.0.0.0: every "
          "interface)", None),
    Param("port", 8765, "WebSocket port (0: a free port, logged)", (0, 65535)),
    Param("message_backlog", 16384, "messages buffered per client before the oldest is dropped [-]", (16, 10_000_000)),
    Param("topics", DEFAULT_TOPICS, f"rig topics to serve, any of {DEFAULT_TOPICS}", None),
]
SUMMARY = __doc__.split("\n\n")[0]


def _json_type(ros_type: str) -> dict[str, Any]:
    if ros_type in _JSON_TYPES:
        return {"type": _JSON_TYPES[ros_type]}
    if ros_type.startswith(("int", "uint", "octet", "char", "byte")):
        return {"type": "integer"}
    if ros_type.startswith("string"):
        return {"type": "string"}
    return {}


def _schema_of(cls: type, per_sample: bool) -> dict[str, Any]:
    """JSON schema of ``cls`` as published: per-sample (sequences become scalars, block meta dropped) or whole."""
    props: dict[str, Any] = {}
    for name, t in cls.get_fields_and_field_types().items():
        if per_sample and name in _BLOCK_META:
            continue
        if t.startswith("sequence<"):
            inner = t[len("sequence<"):-1]
            props[name] = _json_type(inner) if per_sample else {"type": "array", "items": _json_type(inner)}
        elif "/" in t:
            pkg, name_t = t.split("/")[0], t.split("/")[-1]
            sub = message_class(f"{pkg}/msg/{name_t}")
            props[name] = _schema_of(sub, per_sample)
        else:
            props[name] = _json_type(t)
    if per_sample:
        props = {"t": {"type": "number", "description": "sample time [s] since the epoch"},
                 "index": {"type": "integer", "description": "sample index since the test started"}, **props}
    return {"type": "object", "properties": props}


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


def samples(block: dict[str, Any]) -> Iterator[tuple[int, dict[str, Any]]]:
    """(stamp [ns], per-sample dict) for every sample of a block message given as a dict (``convert.from_ros``)."""
    n = int(block["count"])
    st = block["header"]["stamp"]
    t0 = int(st["sec"]) * 1_000_000_000 + int(st["nanosec"])
    period_ns = block["sample_period"] * 1e9
    first = int(block["first_index"])
    columns: list[tuple[tuple[str, ...], list]] = []

    def collect(d: dict[str, Any], path: tuple[str, ...]) -> None:
        for k, v in d.items():
            if not path and k in _BLOCK_META:
                continue
            if isinstance(v, dict):
                collect(v, (*path, k))
            elif isinstance(v, np.ndarray) and v.shape == (n,):
                columns.append(((*path, k), v.tolist()))
            # per-block scalars of nested messages (geometry_model) are left out of the samples

    collect(block, ())
    for k in range(n):
        ns = t0 + int(round(k * period_ns))
        out: dict[str, Any] = {"t": ns / 1e9, "index": first + k}
        for path, vals in columns:
            d = out
            for p in path[:-1]:
                d = d.setdefault(p, {})
            d[path[-1]] = vals[k]
        yield ns, out


#: the layout file (``config/foxglove/rig_live.json``), generated by :func:`layout_json` (test: no drift)
LAYOUT_FILE = "foxglove/rig_live.json"
_STATUS_COLORS = {"idle": "#9e9e9e", "settling": "#f0b400", "running": "#1e88e5", "finished": "#2e7d32",
                  "fault": "#c62828"}


def layout_json() -> str:
    """The Foxglove layout of the live view (Foxglove SDK ``foxglove.layouts``): posts, the seven accelerometers,
    the two string pots and the rig status. Message paths use the per-sample channels above."""
    import foxglove.layouts as fl

    def plot(title: str, paths: list[tuple[str, str]], y_label: str) -> fl.PlotPanel:
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=v, label=lab, enabled=True, timestamp_method="receiveTime")
                   for v, lab in paths],
            show_legend=True, x_axis_val="timestamp", y_axis_label=y_label, is_synced=True,
            following_view_width=10.0))

    act, sen = topics.ACTUATOR, topics.SENSORS
    posts = plot("Posts: measured displacement [m] and the FL command",
                 [(f"{act}.{p}.displacement", f"post {p.upper()}") for p in POSTS]
                 + [(f"{act}.fl.command_displacement", "command FL")], "displacement [m]")
    body = plot("Body accelerometers [m/s^2]", [(f"{sen}.{c}", c) for c in BODY_ACC_CHANNELS], "acceleration [m/s^2]")
    hub = plot("Hub accelerometer FL [m/s^2]", [(f"{sen}.acc_hub_fl", "acc_hub_fl")], "acceleration [m/s^2]")
    pots = plot("String pots: suspension relative displacement [m]",
                [(f"{sen}.disp_strut_fl", "disp_strut_fl"), (f"{sen}.disp_strut_fr", "disp_strut_fr")],
                "displacement [m]")
    status = fl.IndicatorPanel(title="Rig status", config=fl.IndicatorConfig(
        path=f"{topics.STATUS}.state_name", style="background", font_size=28,
        rules=[fl.IndicatorRule(raw_value=k, operator="=", color=c, label=k.upper())
               for k, c in _STATUS_COLORS.items()],
        fallback_color="#9e9e9e", fallback_label="no status"))
    reason = fl.RawMessagesPanel(title="Rig status message (reason, fault post / limit)",
                                 config=fl.RawMessagesConfig(topic_path=topics.STATUS, expansion="all"))

    def split(direction: str, *items: tuple[float, Any]) -> fl.SplitContainer:
        return fl.SplitContainer(direction=direction, items=[fl.SplitItem(proportion=p, content=c) for p, c in items])

    layout = fl.Layout(content=split("column",
                                     (1.0, split("row", (2.0, posts), (1.0, split("column", (1.0, status),
                                                                                   (2.0, reason))))),
                                     (1.0, split("row", (2.0, body), (1.0, hub))),
                                     (1.0, pots)))
    return json.dumps(json.loads(layout.to_json()), indent=2) + "\n"


def write_layout(path: str | None = None) -> str:
    """Write :func:`layout_json` to ``path`` (default ``config/foxglove/rig_live.json`` of this checkout)."""
    from pathlib import Path

    from rig_sim.paths import config_dir

    out = Path(path) if path else config_dir() / LAYOUT_FILE
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(layout_json(), encoding="utf-8")
    return str(out)


class FoxgloveNode(Node):
    """ROS topics in, Foxglove WebSocket channels out (see the module doc)."""

    def __init__(self) -> None:
        super().__init__("foxglove")
        import foxglove

        nodeutil.declare(self, PARAMETERS)
        wanted = list(self.get_parameter("topics").value)
        unknown = [t for t in wanted if t not in DEFAULT_TOPICS]
        if unknown:
            raise ValueError(f"parameter topics: {unknown} not served; allowed: {DEFAULT_TOPICS}")
        self._lock = threading.Lock()
        self._latched: dict[str, dict[str, Any]] = {}
        self._channels: dict[str, Any] = {}
        for topic in wanted:
            msgtype = topics.RECORDED[topic][0]
            per_sample = topic in topics.STREAMS
            self._channels[topic] = foxglove.Channel(
                topic, schema=_schema_of(message_class(msgtype), per_sample), message_encoding="json",
                metadata={"ros_type": msgtype, "per_sample": str(per_sample).lower()})
        node = self

        class _Listener:
            def on_subscribe(self, client: Any, channel: Any) -> None:
                node._resend_latched(client, channel)

            def on_unsubscribe(self, client: Any, channel: Any) -> None:
                """Nothing to do (the SDK stops sending that channel to that client)."""

        # the SDK's server on a loopback port of its own; the user's port is the front that takes both subprotocols
        self.server = foxglove.start_server(
            name="rig_sim", host="127.0.0.1", port=0, server_listener=_Listener(),
            message_backlog_size=int(self.get_parameter("message_backlog").value))
        try:
            self.front = CompatFront(str(self.get_parameter("host").value), int(self.get_parameter("port").value),
                                     int(self.server.port))
        except OSError:
            self.server.stop()
            raise
        self.port = self.front.port
        for topic in wanted:
            msgtype = topics.RECORDED[topic][0]
            profile = qos.STREAM if topic in topics.STREAMS else qos.LATCHED
            cb = self._on_block(topic) if topic in topics.STREAMS else self._on_message(topic)
            self.create_subscription(message_class(msgtype), topic, cb, profile)
        self.get_logger().info(f"Foxglove WebSocket server on ws://{self.get_parameter('host').value}:{self.port} "
                               f"(subprotocols {', '.join(SUBPROTOCOLS)}), channels {wanted}")

    def _on_block(self, topic: str) -> Callable[[Any], None]:
        ch = self._channels[topic]

        def cb(msg: Any) -> None:
            if not ch.has_sinks():  # nobody listening: do no per-sample work
                return
            for ns, sample in samples(from_ros(msg)):
                ch.log(json.dumps(sample).encode(), log_time=ns)

        return cb

    def _on_message(self, topic: str) -> Callable[[Any], None]:
        ch = self._channels[topic]

        def cb(msg: Any) -> None:
            d = _jsonable(from_ros(msg))
            hdr = d.get("header") or {}
            st = hdr.get("stamp") or d.get("start_stamp") or {}
            ns = int(st.get("sec", 0)) * 1_000_000_000 + int(st.get("nanosec", 0))
            with self._lock:
                self._latched[topic] = (ns, d)
            ch.log(json.dumps(d).encode(), log_time=ns or None)

        return cb

    def _resend_latched(self, client: Any, channel: Any) -> None:
        """A client subscribing to a latched channel gets its last message at once (ROS transient-local)."""
        with self._lock:
            last = self._latched.get(channel.topic)
        if last is not None:
            ns, d = last
            self._channels[channel.topic].log(json.dumps(d).encode(), log_time=ns or None, sink_id=client.id)

    def close(self) -> None:
        """Stop the WebSocket server (the front, then the SDK's)."""
        self.front.stop()
        self.server.stop()


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run rig_sim foxglove``; exit codes in ``rig_sim.nodes.nodeutil``."""
    nodeutil.exit_if_help("foxglove", SUMMARY, PARAMETERS, args)
    nodeutil.install_signal_handlers()
    if nodeutil.stop_requested():
        sys.exit(nodeutil.EXIT_OK)
    nodeutil.init_ros(args)
    # a bad parameter, a busy port, a host that is no address here (OSError), an SDK refusal (RuntimeError): one line
    node = nodeutil.create_node("foxglove", FoxgloveNode, usage_errors=(RuntimeError,))
    try:
        nodeutil.spin_while(node, lambda: True, timeout=0.1)
    finally:
        node.close()
        teardown.leave(node, nodeutil.EXIT_OK)
    sys.exit(nodeutil.EXIT_OK)


if __name__ == "__main__":
    main()
