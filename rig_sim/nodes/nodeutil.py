"""Plumbing shared by every rig_sim executable: ``--help``, signals, guarded callbacks and exit codes.

No rclpy import at module level: ``--help`` and the signal flag work before (and without) ROS.

Exit codes of the executables (rig, suspension, recorder, player, session) -- README "When things go wrong":

====  ======================================================================================
0     ended normally: the test finished, the bag is closed, or a SIGINT / SIGTERM stopped it cleanly
1     an unexpected error (see the log)
2     bad command line or parameters (the message names the parameter and its allowed range)
3     the test ended in a FAULT (limit breach, abort, a lost consumer, a consumer's I/O error)
4     recorder: an I/O error (e.g. disk full); what was written before it is closed and readable
130   a third SIGINT / SIGTERM while the clean shutdown of the first was still running (immediate exit)
====  ======================================================================================
"""

from __future__ import annotations

import functools
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

EXIT_OK = 0
EXIT_ERROR = 1
EXIT_USAGE = 2
EXIT_FAULT = 3
EXIT_IO = 4
EXIT_FORCED = 130
#: exit code -> meaning (printed by ``--help``)
EXIT_CODES = {
    EXIT_OK: "ended normally (test finished / bag closed / stopped cleanly by SIGINT or SIGTERM)",
    EXIT_ERROR: "unexpected error (see the log)",
    EXIT_USAGE: "bad command line or parameter value",
    EXIT_FAULT: "the test ended in a FAULT (limit, abort, lost consumer, consumer I/O error)",
    EXIT_IO: "I/O error while writing the bag (recorder); what was written is closed and readable",
    EXIT_FORCED: "a third SIGINT/SIGTERM during the clean shutdown: immediate exit",
}


# --------------------------------------------------------------------------------------------- --help
class Param(NamedTuple):
    """One ROS parameter of an executable: name, default, description with unit, allowed values.

    allowed: ``(lo, hi)`` numeric range, a tuple of allowed strings, or None (free). spec: the
    ``rig_sim.rig.fields.FieldSpec`` of a parameter that is a field of the core's dataclasses (:func:`params_of`):
    its range is the core's, checked by :func:`refusal`.
    """

    name: str
    default: Any
    text: str
    allowed: Any = None
    spec: Any = None

    def allowed_text(self) -> str:
        """The allowed values in words."""
        if self.spec is not None and not self.spec.choices:
            return self.spec.text(self.name) + (f" (checked for {', '.join(self.spec.applies)})"
                                                if self.spec.applies else "")
        a = self.allowed
        if isinstance(a, tuple) and len(a) == 2 and not isinstance(a[0], str) and not isinstance(self.default, bool):
            return f"[{a[0]}, {a[1]}]"
        if isinstance(a, tuple) and a:
            return "one of " + ", ".join(map(str, a))
        if isinstance(self.default, bool):
            return "true or false"
        if isinstance(self.default, list):
            return "list"
        return "any"


def help_text(prog: str, summary: str, params: Sequence[Param], exit_codes: bool = True) -> str:
    """The ``--help`` text: usage, summary, one line per parameter (default, allowed values), exit codes."""
    lines = [f"usage: {prog} [--help] [--ros-args -p NAME:=VALUE ... --params-file FILE.yaml]", "", summary.strip(),
             "", "parameters (-p NAME:=VALUE):"]
    width = max((len(p.name) for p in params), default=4)
    for p in params:
        default = repr(p.default) if isinstance(p.default, str) else str(p.default).lower() if isinstance(
            p.default, bool) else str(p.default)
        lines.append(f"  {p.name:<{width}}  {p.text}; default {default}; allowed {p.allowed_text()}")
    if exit_codes:
        lines += ["", "exit codes:"] + [f"  {code:>3}  {text}" for code, text in EXIT_CODES.items()]
    return "\n".join(lines) + "\n"


def wants_help(argv: Sequence[str] | None) -> bool:
    """True when ``-h``/``--help`` is on the command line before any ``--ros-args``."""
    args = list(sys.argv[1:] if argv is None else argv)
    if "--ros-args" in args:
        args = args[:args.index("--ros-args")]
    return "-h" in args or "--help" in args


def exit_if_help(prog: str, summary: str, params: Sequence[Param], argv: Sequence[str] | None) -> None:
    """Print :func:`help_text` and exit 0 when asked for help -- before ROS starts anything."""
    if wants_help(argv):
        sys.stdout.write(help_text(prog, summary, params))
        sys.stdout.flush()
        raise SystemExit(EXIT_OK)


def descriptor(p: Param):
    """The rclpy ParameterDescriptor of ``p`` (description, range or allowed strings)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    d = ParameterDescriptor(name=p.name, description=p.text)
    a = p.allowed
    if p.spec is not None and p.spec.numeric:
        # the core's range; ROS ranges are closed, so an open end (> 0) is refused by refusal(), and an unbounded one
        # is +-inf (a float) or the int64 limit
        if p.spec.integer:
            lo, hi = max(p.spec.lo, -2**63), min(p.spec.hi, 2**63 - 1)
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(p.spec.lo), to_value=float(p.spec.hi),
                                                         step=0.0)]
        d.additional_constraints = p.allowed_text()
        return d
    if isinstance(a, tuple) and len(a) == 2 and not isinstance(a[0], str) and not isinstance(p.default, bool):
        lo, hi = a
        if isinstance(p.default, int):
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
            d.additional_constraints = f"integer in [{lo}, {hi}]"
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
            d.additional_constraints = f"number in [{lo}, {hi}]"
    elif isinstance(a, tuple) and a:
        d.additional_constraints = "one of: " + ", ".join(map(str, a))
    return d


#: longest string parameter value [characters] (an id, a path, a YAML text), and most list entries [-]: a 20 MB
#: test id would be repeated in every status and log line
MAX_TEXT = 4096
MAX_ITEMS = 1000


def declare(node: Any, params: Sequence[Param]) -> None:
    """Declare every parameter of ``params`` on ``node``; values outside a string choice are refused at set time.

    Then: a parameter given on the command line or in a params file that ``params`` does not have is warned about,
    with the closest valid name (ROS would ignore it without a word); a string longer than :data:`MAX_TEXT` or a list
    longer than :data:`MAX_ITEMS` raises ``ParameterError``."""
    for p in params:
        node.declare_parameter(p.name, p.default, descriptor(p))
    warn_unknown(node, params)
    check_sizes(node, params)


def warn_unknown(node: Any, params: Sequence[Param]) -> list[str]:
    """Warn (once each) about overrides of parameters this node does not have; returns the warning lines."""
    import difflib

    known = [p.name for p in params]
    given = getattr(node, "_parameter_overrides", {}) or {}
    lines = []
    for name in sorted(set(given) - set(known) - {"use_sim_time", "start_type_description_service"}):
        close = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
        hint = f"; did you mean '{close[0]}'?" if close else f"; this node's parameters: {', '.join(known)}"
        lines.append(f"unknown parameter '{name}' ignored{hint}")
        node.get_logger().warning(lines[-1])
    return lines


def check_sizes(node: Any, params: Sequence[Param]) -> None:
    """Raise ``ParameterError`` for a string parameter longer than MAX_TEXT or a list longer than MAX_ITEMS."""
    from rig_sim.errors import ParameterError

    for p in params:
        value = node.get_parameter(p.name).value
        if isinstance(value, str) and len(value) > MAX_TEXT:
            raise ParameterError(p.name, f"<{len(value)} characters>", f"at most {MAX_TEXT} characters")
        if isinstance(value, (list, tuple)) and len(value) > MAX_ITEMS:
            raise ParameterError(p.name, f"<{len(value)} items>", f"at most {MAX_ITEMS} items")
        if isinstance(value, (list, tuple)) and any(isinstance(v, str) and len(v) > MAX_TEXT for v in value):
            raise ParameterError(p.name, "<a string of the list too long>", f"at most {MAX_TEXT} characters each")


def check_choices(node: Any, params: Sequence[Param]) -> None:
    """Raise ``ParameterError`` when a string parameter's value is not one of its allowed strings, or a core
    field's value is outside its range (:func:`refusal`)."""
    from rig_sim.errors import ParameterError, one_of

    for p in params:
        value = node.get_parameter(p.name).value
        if isinstance(p.allowed, tuple) and p.allowed and isinstance(p.allowed[0], str):
            if value not in p.allowed:
                raise ParameterError(p.name, value, one_of(list(p.allowed)))
        reason = refusal(p, value)
        if reason:
            raise ParameterError(p.name, value, reason)


def refusal(p: Param, value: Any) -> str:
    """What is allowed, when ``value`` is outside the core's range of ``p``, else "". A field the core checks only
    for some profiles (``speed`` for roads) is held to its range here too: the range is the field's whatever the
    profile, and a value outside it would only make every later test of such a profile refused at its start."""
    if p.spec is None:
        return ""  # not a core field
    from rig_sim.errors import ParameterError

    try:
        p.spec.check(p.name, value)
    except ParameterError as exc:
        return exc.allowed
    return ""


def params_of(cls: type, exclude: Sequence[str] = ()) -> list[Param]:
    """The parameter table of the fields of the core dataclass ``cls`` (e.g. ``RigParameters``): default, meaning
    with unit, range or choices, all from the field's ``FieldSpec`` -- one range per field, the core's."""
    from rig_sim.rig.fields import field_specs

    defaults = cls()
    out = []
    for name, fs in field_specs(cls).items():
        if name in exclude:
            continue
        unit = "" if fs.unit in ("", "-") else f" [{fs.unit}]"
        allowed = tuple(fs.choices) if fs.choices else (fs.lo, fs.hi) if fs.closed else None
        out.append(Param(name, getattr(defaults, name), fs.doc + unit, allowed, fs))
    return out


# --------------------------------------------------------------------------------------------- signals
class _Signals:
    """SIGINT / SIGTERM only set a flag: the main loop ends at its next turn and cleans up (no traceback)."""

    received: int | None = None
    count: int = 0


def _on_signal(signum: int, _frame: object) -> None:
    _Signals.received = signum
    _Signals.count += 1
    if _Signals.count >= 3:  # the user insists: leave now
        os._exit(EXIT_FORCED)


def install_signal_handlers() -> None:
    """Route SIGINT and SIGTERM to the stop flag (call before ``rclpy.init(signal_handler_options=NO)``)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _on_signal)
    # ``session`` starts its children with these signals blocked, so one that arrives while the interpreter is
    # still starting stays pending (no traceback from site.py or an import); it is delivered here, to the flag
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


#: the signals that stop an executable cleanly
STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def block_stop_signals() -> None:
    """``preexec_fn`` of a child: SIGINT / SIGTERM stay pending until it installs its handlers (see above)."""
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)


def stop_requested() -> bool:
    """True once a SIGINT or SIGTERM has arrived."""
    return _Signals.received is not None


def init_ros(args: Sequence[str] | None) -> None:
    """``rclpy.init`` (with :func:`use_dds_profile`) without rclpy's own signal handlers (ours only set the flag)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rig_sim.bag.errors import one_line_warnings

    one_line_warnings(os.path.basename(sys.argv[0] or "rig_sim"))  # a damaged bag's BagWarning: one line
    use_dds_profile()
    install_signal_handlers()
    try:
        rclpy.init(args=None if args is None else list(args), signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # RCLError (no OSError): a --params-file missing or not YAML, a malformed -p NAME:=
        prog = os.path.basename(sys.argv[0] or "rig_sim")
        text = " ".join(str(exc).split()) or type(exc).__name__
        sys.stderr.write(f"{prog}: error: the ROS arguments were refused: {text[:400]}\n")
        raise SystemExit(EXIT_USAGE) from None


def create_node(prog: str, factory: Callable[[], Any], usage_errors: tuple[type[BaseException], ...] = ()) -> Any:
    """``factory()``; a bad parameter (out of range, wrong type, not allowed) -> one line on stderr, exit 2."""
    import rclpy
    from rclpy.exceptions import ParameterException

    try:
        return factory()
    except (ParameterException, ValueError, OSError, *usage_errors) as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        sys.stderr.write(f"{prog}: error: {text}\n")
        rclpy.try_shutdown()
        raise SystemExit(EXIT_USAGE) from None


def loop_executor(node: Any) -> Any:
    """The executor of ``node``'s main loop: one SingleThreadedExecutor per node, made at the first call.

    ``rclpy.spin_once(node)`` uses the global executor and adds and removes the node on every call, i.e. on every
    block; a persistent executor does neither (CPU per callback handed over: docs/performance.md, "Live chain").
    """
    executor = getattr(node, "rig_sim_executor", None)  # held here: a node refers to its executor only weakly
    if executor is None:
        from rclpy.executors import SingleThreadedExecutor

        executor = node.rig_sim_executor = SingleThreadedExecutor(context=node.context)
    if node not in executor.get_nodes():  # first call, or the node was spun elsewhere since
        executor.add_node(node)
    return executor


def spin_once(node: Any, timeout: float = 0.05) -> None:
    """Handle at most one ready callback of ``node`` (waiting up to ``timeout`` [s]) on its :func:`loop_executor`."""
    loop_executor(node).spin_once(timeout_sec=timeout)


def spin_while(node: Any, keep_going: Callable[[], bool], timeout: float = 0.05) -> None:
    """Spin ``node`` while ``keep_going()``, ROS is up and no stop signal has arrived."""
    import rclpy

    while rclpy.ok() and not stop_requested() and keep_going():
        spin_once(node, timeout)


# --------------------------------------------------------------------------------------------- guards
def guarded(node: Any, what: str, callback: Callable[..., None]) -> Callable[..., None]:
    """A subscription (or timer) callback that logs (ERROR) and drops what it cannot handle instead of dying."""

    @functools.wraps(callback)
    def run(*msg: Any) -> None:
        try:
            callback(*msg)
        except Exception as exc:  # any client may send anything: never let it kill the node
            node.get_logger().error(f"{what}: message ignored, it could not be handled: {type(exc).__name__}: {exc}"
                                    f" ({_where(exc)})")

    return run


def guarded_service(node: Any, what: str, callback: Callable[[Any, Any], Any],
                    refuse: Callable[[Any, str], Any]) -> Callable[[Any, Any], Any]:
    """A service callback that answers ``refuse(response, reason)`` to a request it cannot handle."""

    @functools.wraps(callback)
    def run(request: Any, response: Any) -> Any:
        try:
            return callback(request, response)
        except Exception as exc:  # a bad request is refused with a reason, never raised
            reason = f"{what}: request refused: {type(exc).__name__}: {exc}"
            node.get_logger().error(f"{reason} ({_where(exc)})")
            return refuse(response, reason)

    return run


def _where(exc: BaseException) -> str:
    tb = traceback.extract_tb(exc.__traceback__)
    if not tb:
        return "no traceback"
    f = tb[-1]
    return f"at {os.path.basename(f.filename)}:{f.lineno}"


# --------------------------------------------------------------------------------------------- DDS
#: the Fast DDS profile of every rig_sim process, under ``rig_sim.paths.config_dir()`` (why: in the file)
DDS_PROFILE = "dds/fastdds.xml"
#: the variables Fast DDS reads a profile file from (2.x, 3.x); a user's own choice is never overridden
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def use_dds_profile(environ: Any = None) -> str | None:
    """Point Fast DDS at ``config/dds/fastdds.xml`` (participant announcements every 0.25 s instead of 3 s, so
    a participant whose first discovery answer was lost is found within 0.25 s), unless a profile file is set.

    Call before ``rclpy.init`` (Fast DDS reads the variable when the first participant is created); children
    inherit it. Returns the file now in use, or None when the user's own profile (or none) stays.
    """
    env = os.environ if environ is None else environ
    if any(env.get(v) for v in PROFILE_VARIABLES):
        return None
    from rig_sim.paths import config_dir

    try:
        path = config_dir() / DDS_PROFILE
    except FileNotFoundError:
        return None
    if not path.is_file():
        return None
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(path)
    return str(path)


# --------------------------------------------------------------------------------------------- one rig per domain
#: a rig names itself on the first line of its test description's ``parameters_yaml`` -- a YAML comment, so every
#: reader of the rig parameters skips it -- and in its status's ``header.frame_id``
RIG_TAG = "# rig: "


def new_rig_id(node_name: str) -> str:
    """A rig's identity for this run: ``<node name>#<run id>`` (8 hex digits, new at every start of the node)."""
    import uuid

    return f"{node_name}#{uuid.uuid4().hex[:8]}"


def tag_rig(parameters_yaml: str, rig_id: str) -> str:
    """``parameters_yaml`` with the rig's identity on its first line (an empty map stays a map: ``{}``)."""
    body = parameters_yaml.split("\n", 1)[1] if parameters_yaml.startswith(RIG_TAG) else parameters_yaml
    return f"{RIG_TAG}{rig_id}\n{body if body.strip() else '{}' + chr(10)}"


def rig_of_description(parameters_yaml: str) -> str:
    """The identity of the rig that published a test description (from its ``parameters_yaml``; "" if untagged)."""
    first = str(parameters_yaml).split("\n", 1)[0]
    return first[len(RIG_TAG):].strip() if first.startswith(RIG_TAG) else ""


def rig_of_status(frame_id: str) -> str:
    """The identity of the rig that published a status (its ``header.frame_id``; "" for an untagged one)."""
    return frame_id if "#" in frame_id else ""


def present(consumer: str, node_names: set[str]) -> bool:
    """Whether a node name of the graph stands for ``consumer`` (``suspension``; ``test_listener`` for ``listener``)."""
    return any(n == consumer or n.endswith("_" + consumer) for n in node_names)


def flush(node: Any, publishers: Sequence[Any], timeout_s: float, subscribers: Sequence[str] = (),
          topics: Sequence[str] | None = None) -> list[str]:
    """On the way out of a node: wait, at most ``timeout_s`` [s] in all, until

    1. each node named in ``subscribers`` subscribes to each of ``topics`` (default: every publisher's topic), as
       this node's DDS graph shows it -- so it has discovered this node and its reliable readers are matched --,
    2. every matched reliable reader has acknowledged everything the ``publishers`` sent.

    Without step 1, a reader whose discovery is still under way is not waited for, and leaving takes the data it
    was about to fetch from the publisher's history with it. Returns what is still missing (empty: all
    delivered). A second SIGINT / SIGTERM ends the wait.
    """
    from rclpy.duration import Duration

    deadline = time.monotonic() + timeout_s
    missing: list[str] = []

    def subscribed(name: str, topic: str) -> bool:
        return present(name, {i.node_name for i in node.get_subscriptions_info_by_topic(topic)})

    for topic in (topics if topics is not None else [p.topic_name for p in publishers]):
        for name in subscribers:
            while not subscribed(name, topic) and time.monotonic() < deadline and _Signals.count < 2:
                time.sleep(0.02)
            if not subscribed(name, topic):
                missing.append(f"{name} never subscribed to {topic}")
    for pub in publishers:
        acked = False
        # in slices: wait_for_all_acked is one blocking call, and a signal handler only runs between calls
        while not acked and _Signals.count < 2:
            left = deadline - time.monotonic()
            acked = pub.wait_for_all_acked(Duration(seconds=min(max(left, 0.0), 0.1)))
            if left <= 0.0:
                break
        if not acked:
            missing.append(f"{pub.topic_name}: not acknowledged by every reader")
    return missing
