"""Start a 4-poster session: rig, suspension and recorder as three separate processes.

``ros2 launch`` is not available on every install (it is not on PyPI); this starter runs the same
executables that ``ros2 run rig_sim <name>`` runs, forwards Ctrl-C / SIGTERM to all of them, and
ends when the test has ended and the bag is closed::

    session --test config/tests/step.yaml --output bags/step_01 [--set amplitude=0.02] [--no-record]

The test YAML is turned into a ROS parameters file for the rig (written next to the bag as
``rig_params.yaml``), so the run is reproducible with ``rig --ros-args --params-file rig_params.yaml``.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any

import yaml

from rig_sim import memory
from rig_sim.apps.children import Children
from rig_sim.bag.errors import one_line_warnings
from rig_sim.errors import ParameterError
from rig_sim.model.params import load_vehicle
from rig_sim.nodes import nodeutil
from rig_sim.paths import config_dir
from rig_sim.rig import preflight
from rig_sim.rig.description import TestSpec, apply_overrides, load_test

EXIT_FAULT = nodeutil.EXIT_FAULT
_EPILOG = ("defaults: --test config/tests/step.yaml, --output bags/<test>_<date>, --block-size 50 [samples], "
           "--real-time-factor 1.0 [-] (0 = as fast as possible), --vehicle the Logan.\n"
           "Ctrl-C / SIGTERM: forwarded once to every process; each ends cleanly (the bag is closed).\n\nexit codes:\n"
           + "\n".join(f"  {code:>3}  {text}" for code, text in nodeutil.EXIT_CODES.items() if code != 130))


def _executable(name: str) -> list[str]:
    """The installed executable next to this one (``<prefix>/lib/rig_sim/<name>``), else ``python -m``."""
    here = Path(sys.argv[0]).resolve().parent
    if (here / name).is_file() and os.access(here / name, os.X_OK):
        return [str(here / name)]
    module = {"rig": "rig_node", "suspension": "suspension_node", "recorder": "recorder_node",
              "foxglove": "foxglove_node"}[name]
    return [sys.executable, "-m", f"rig_sim.nodes.{module}"]


def rig_parameters(spec: TestSpec, extra: dict[str, Any]) -> dict[str, Any]:
    """ROS parameters of the rig node for ``spec`` (test fields + rig parameters + ``extra``)."""
    params = {k: v for k, v in spec.to_dict().items() if k not in ("parameters_yaml", "start_stamp")}
    params.update({k: v for k, v in vars(spec.rig()).items()})
    params.update(extra)
    return params


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="session", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter, epilog=_EPILOG)
    parser.add_argument("--test", default=str(config_dir() / "tests" / "step.yaml"), help="test YAML file")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a test field")
    parser.add_argument("--output", default=None, help="bag directory to create (default bags/<test>_<date>); an "
                        "existing one is refused")
    parser.add_argument("--no-record", action="store_true", help="run rig + suspension only")
    parser.add_argument("--block-size", type=int, default=50, help="samples per message [1, 10000]")
    parser.add_argument("--real-time-factor", type=float, default=1.0, help="1 = real time, 0 = as fast as possible "
                        "[0, 1000]")
    parser.add_argument("--vehicle", default="", help="vehicle YAML (default: the Logan)")
    parser.add_argument("--foxglove", nargs="?", type=int, const=8765, default=None, metavar="PORT",
                        help="also start the foxglove node: live view on ws://127.0.0.1:PORT (default 8765); the URL "
                        "is printed, a busy port is refused before the test")
    parser.add_argument("--keep-live", action="store_true", help="with --foxglove: keep the live view up after the "
                        "test (and its summary) until Ctrl-C")
    parser.add_argument("--no-summary", action="store_true",
                        help="skip the one-page test summary written after the bag is closed")
    parser.add_argument(preflight.OPT_IN_FLAG, action="store_true", help=preflight.OPT_IN_HELP)
    return parser


def _option_error(args: argparse.Namespace) -> str:
    """The first command-line value out of range, in words ("" = none); before anything starts."""
    if not 1 <= args.block_size <= 10000:
        return f"--block-size {args.block_size} is invalid: allowed 1 .. 10000 samples"
    if not 0.0 <= args.real_time_factor <= 1000.0:  # also refuses nan
        return f"--real-time-factor {args.real_time_factor} is invalid: allowed 0 .. 1000 (0 = as fast as possible)"
    if args.foxglove is not None and not 1 <= args.foxglove <= 65535:
        return f"--foxglove {args.foxglove} is invalid: allowed a TCP port 1 .. 65535"
    if args.keep_live and args.foxglove is None:
        return "--keep-live keeps the live view up: it needs --foxglove [PORT]"
    return ""


def _port_error(host: str, port: int) -> str:
    """Why the foxglove node could not listen on ``host:port`` ("" = it can)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError as exc:
            return f"--foxglove {port}: ws://{host}:{port} cannot be served: {exc.strerror or exc} (another live " \
                   "view or program has the port? choose another: --foxglove PORT)"
    return ""


def _prepare(args: argparse.Namespace, spec: TestSpec) -> tuple[Path, Path, Path]:
    """(bag, logs folder, rig parameters file), written before any process starts.

    Raises:
        FileExistsError: the bag exists (a recording is never overwritten).
        OSError: the logs folder or the parameters file cannot be written (read-only, no space, ...).
    """
    stamp = datetime.now().strftime("%Y%m%d_%H%M%S")
    bag = Path(args.output or f"bags/{spec.test_id or spec.profile}_{stamp}")
    if not args.no_record and (bag.exists() or bag.is_symlink()):
        raise FileExistsError(f"--output {bag} exists already: a recording is never overwritten (choose another "
                              "--output, or remove it)")
    logs = bag.parent / f"{bag.name}_logs"
    logs.mkdir(parents=True, exist_ok=True)
    consumers = ["suspension"] if args.no_record else ["suspension", "recorder"]
    params = rig_parameters(spec, {"autostart": True, "exit_on_finish": True, "consumers": consumers,
                                   "block_size": args.block_size, "real_time_factor": args.real_time_factor,
                                   "vehicle": args.vehicle, "autostart_wait": 30.0,
                                   "preflight": "allow" if args.run_into_limits else "refuse"})
    params_file = logs / "rig_params.yaml"
    params_file.write_text(yaml.safe_dump({"rig": {"ros__parameters": params}}, sort_keys=False))
    return bag, logs, params_file


def _launch_all(kids: Children, args: argparse.Namespace, bag: Path, params_file: Path) -> None:
    vehicle = ["-p", f"vehicle:={args.vehicle}"] if args.vehicle else []
    if args.foxglove is not None:
        kids.launch("foxglove", [*_executable("foxglove"), "--ros-args", "-p", f"port:={args.foxglove}"], ours=False)
    # the suspension leaves only once the recorder has subscribed to its outputs and acknowledged every sample
    consumers_of_suspension = ["-p", "consumers:=['recorder']"] if not args.no_record else []
    kids.launch("suspension", [*_executable("suspension"), "--ros-args", "-p", "exit_on_finish:=true",
                               *consumers_of_suspension, *vehicle])
    if not args.no_record:
        kids.launch("recorder", [*_executable("recorder"), "--ros-args", "-p", f"output:={bag}",
                                 "-p", "stop_on_finish:=true"])
    kids.launch("rig", [*_executable("rig"), "--ros-args", "--params-file", str(params_file)])


def _keep_live(kids: Children, url: str) -> None:
    """Leave the foxglove node up (the test is over) until Ctrl-C / SIGTERM or until it ends by itself."""
    fox = kids.procs.get("foxglove")
    if fox is None or fox.poll() is not None or nodeutil.stop_requested():
        return
    print(f"session: the live view stays up on {url} (--keep-live); Ctrl-C to end", flush=True)
    while fox.poll() is None and not nodeutil.stop_requested():
        time.sleep(0.1)


def _finish(kids: Children, args: argparse.Namespace, bag: Path) -> int:
    """Print the exit codes, write the summary, return the session's exit code."""
    codes = {n: c for n, c in kids.codes().items() if c is not None}  # (a kept live view is still up)
    print(f"session: exit codes {codes}" + ("" if args.no_record else f"; bag: {bag}"), flush=True)
    if not args.no_record and not args.no_summary and codes.get("recorder") == 0:
        from analysis.summary import run_after_test

        run_after_test(bag, log=lambda m: print(f"session: {m}", flush=True))
    if codes.get("rig") == EXIT_FAULT:
        print("session: the test ended in a FAULT (see rig.log)", file=sys.stderr)
        return EXIT_FAULT
    if codes.get("recorder") == nodeutil.EXIT_IO:
        print("session: the recorder hit an I/O error (see recorder.log)", file=sys.stderr)
        return nodeutil.EXIT_IO
    if codes.get("rig") == nodeutil.EXIT_USAGE:
        print(f"session: the rig refused the test: {kids.reason('rig')}", file=sys.stderr)
        return nodeutil.EXIT_USAGE
    if nodeutil.stop_requested():
        print("session: stopped by a signal; every process ended cleanly" if all(c == 0 for c in codes.values())
              else "session: stopped by a signal", flush=True)
    return 0 if all(c == 0 for c in codes.values()) else 1


def main(argv: list[str] | None = None) -> int:
    """Command line of ``session``."""
    args = _parser().parse_args(argv)
    nodeutil.install_signal_handlers()  # until the processes run: a signal only sets the stop flag
    one_line_warnings("session")  # a damaged bag's BagWarning (the summary): one line
    try:
        spec = apply_overrides(load_test(args.test), args.set)
        # refused here, before any process starts or any bag is opened
        vehicle = load_vehicle(args.vehicle or None)
        memory.check("duration", spec.duration, memory.track_bytes(spec.duration, spec.sample_period), "a duration",
                     " for the command track")  # before the pre-flight makes it
        preflight.gate(spec, vehicle, args.run_into_limits, lambda m: print(f"session: {m}", flush=True))
        problem = _option_error(args) or (_port_error("127.0.0.1", args.foxglove) if args.foxglove else "")
        if problem:
            print(f"session: error: {problem}", file=sys.stderr)
            return 2
        bag, logs, params_file = _prepare(args, spec)
    except ParameterError as exc:
        print(f"session: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # an existing bag, a read-only folder, no space: nothing was started
        text = f"{exc.filename}: {exc.strerror}" if exc.strerror and exc.filename else str(exc)
        print(f"session: error: {text}", file=sys.stderr)
        return 2
    kids = Children(logs)
    if nodeutil.stop_requested():
        print("session: stopped before anything was started", file=sys.stderr)
        return nodeutil.EXIT_OK
    signal.signal(signal.SIGINT, kids.forward)
    signal.signal(signal.SIGTERM, kids.forward)
    _launch_all(kids, args, bag, params_file)
    print(f"session: {spec.profile} test '{spec.test_id}' ({spec.duration} s) on rig + suspension"
          f"{'' if args.no_record else ' + recorder'}; logs in {logs}", flush=True)
    url = f"ws://127.0.0.1:{args.foxglove}"
    if args.foxglove is not None:
        print(f"session: live view: {url} (Foxglove: Open connection -> Foxglove WebSocket; layout "
              f"{config_dir() / 'foxglove' / 'rig_live.json'})", flush=True)
    early = kids.wait_for("rig")
    if early is not None:  # a child ended before the test did: nothing would record or compute it
        name, code = early
        print(f"session: {name} exited early (exit code {code}): {kids.reason(name)}; ending the session",
              file=sys.stderr, flush=True)
        kids.stop_all()
        print(f"session: exit codes {kids.codes()}", flush=True)
        return code if code in (nodeutil.EXIT_USAGE, nodeutil.EXIT_IO) else nodeutil.EXIT_ERROR
    kids.wait_all(("recorder", "suspension"), 30.0)
    kids.stop_all(keep=("foxglove",) if args.keep_live else ())
    code = _finish(kids, args, bag)
    if args.keep_live:
        _keep_live(kids, url)
        kids.stop_all()
    return code


if __name__ == "__main__":
    sys.exit(main())
