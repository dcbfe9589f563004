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
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any

import yaml

from rig_sim.errors import ParameterError
from rig_sim.model.params import load_vehicle
from rig_sim.nodes import nodeutil
from rig_sim.paths import config_dir
from rig_sim.rig import preflight
from rig_sim.rig.description import TestSpec, apply_overrides, load_test

EXIT_FAULT = nodeutil.EXIT_FAULT
#: children that install the stop flag (rig_sim.nodes.nodeutil) and so may start with the stop signals blocked
_OUR_NODES = ("rig", "suspension", "recorder", "player")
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


def main(argv: list[str] | None = None) -> int:
    """Command line of ``session``."""
    parser = argparse.ArgumentParser(prog="session", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter, epilog=_EPILOG)
    parser.add_argument("--test", default=str(config_dir() / "tests" / "step.yaml"), help="test YAML file")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a test field")
    parser.add_argument("--output", default=None, help="bag directory (default bags/<test>_<date>)")
    parser.add_argument("--no-record", action="store_true", help="run rig + suspension only")
    parser.add_argument("--block-size", type=int, default=50, help="samples per message")
    parser.add_argument("--real-time-factor", type=float, default=1.0, help="1 = real time, 0 = as fast as possible")
    parser.add_argument("--vehicle", default="", help="vehicle YAML (default: the Logan)")
    parser.add_argument("--foxglove", nargs="?", type=int, const=8765, default=None, metavar="PORT",
                        help="also start the foxglove node: live view on ws://127.0.0.1:PORT (default 8765)")
    parser.add_argument("--no-summary", action="store_true",
                        help="skip the one-page test summary written after the bag is closed")
    parser.add_argument(preflight.OPT_IN_FLAG, action="store_true", help=preflight.OPT_IN_HELP)
    args = parser.parse_args(argv)
    nodeutil.install_signal_handlers()  # until the processes run: a signal only sets the stop flag
    try:
        spec = apply_overrides(load_test(args.test), args.set)
        # refused here, before any process starts or any bag is opened
        vehicle = load_vehicle(args.vehicle or None)
        preflight.gate(spec, vehicle, args.run_into_limits, lambda m: print(f"session: {m}", flush=True))
    except ParameterError as exc:
        print(f"session: error: {exc}", file=sys.stderr)
        return 2
    stamp = datetime.now().strftime("%Y%m%d_%H%M%S")
    bag = Path(args.output or f"bags/{spec.test_id or spec.profile}_{stamp}")
    logs = bag.parent / f"{bag.name}_logs"
    logs.mkdir(parents=True, exist_ok=True)
    consumers = ["suspension"] if args.no_record else ["suspension", "recorder"]
    params = rig_parameters(spec, {"autostart": True, "exit_on_finish": True, "consumers": consumers,
                                   "block_size": args.block_size, "real_time_factor": args.real_time_factor,
                                   "vehicle": args.vehicle, "autostart_wait": 30.0,
                                   "preflight": "allow" if args.run_into_limits else "refuse"})
    params_file = logs / "rig_params.yaml"
    params_file.write_text(yaml.safe_dump({"rig": {"ros__parameters": params}}, sort_keys=False))

    procs: dict[str, subprocess.Popen] = {}

    def launch(name: str, ros_args: list[str]) -> None:
        if nodeutil.stop_requested():
            return  # stopped while starting up: start nothing more
        out = open(logs / f"{name}.log", "w")
        # own process group: a terminal's Ctrl-C reaches the children once, through ``forward``, not twice
        # our nodes start with SIGINT/SIGTERM blocked: a forwarded signal waits until they can end cleanly
        procs[name] = subprocess.Popen([*_executable(name), "--ros-args", *ros_args], stdout=out,
                                       stderr=subprocess.STDOUT, start_new_session=True,
                                       preexec_fn=nodeutil.block_stop_signals if name in _OUR_NODES else None)

    def forward(signum: int, _frame: object) -> None:
        nodeutil._on_signal(signum, _frame)
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signum)

    if nodeutil.stop_requested():
        print("session: stopped before anything was started", file=sys.stderr)
        return nodeutil.EXIT_OK
    signal.signal(signal.SIGINT, forward)
    signal.signal(signal.SIGTERM, forward)
    vehicle = ["-p", f"vehicle:={args.vehicle}"] if args.vehicle else []
    if args.foxglove is not None:
        launch("foxglove", ["-p", f"port:={args.foxglove}"])
    # the suspension leaves only once the recorder has subscribed to its outputs and acknowledged every sample
    consumers_of_suspension = ["-p", "consumers:=['recorder']"] if not args.no_record else []
    launch("suspension", ["-p", "exit_on_finish:=true", *consumers_of_suspension, *vehicle])
    if not args.no_record:
        launch("recorder", ["-p", f"output:={bag}", "-p", "stop_on_finish:=true"])
    launch("rig", ["--params-file", str(params_file)])
    print(f"session: {spec.profile} test '{spec.test_id}' ({spec.duration} s) on rig + suspension"
          f"{'' if args.no_record else ' + recorder'}; logs in {logs}", flush=True)
    rig_code = procs["rig"].wait() if "rig" in procs else 0
    deadline = time.monotonic() + 30.0
    for name in ("recorder", "suspension"):
        p = procs.get(name)
        while p is not None and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
    codes = {n: p.returncode for n, p in procs.items()}
    print(f"session: exit codes {codes}" + ("" if args.no_record else f"; bag: {bag}"), flush=True)
    if not args.no_record and not args.no_summary and codes.get("recorder") == 0:
        from analysis.summary import run_after_test

        run_after_test(bag, log=lambda m: print(f"session: {m}", flush=True))
    if rig_code == EXIT_FAULT:
        print("session: the test ended in a FAULT (see rig.log)", file=sys.stderr)
        return EXIT_FAULT
    if codes.get("recorder") == nodeutil.EXIT_IO:
        print("session: the recorder hit an I/O error (see recorder.log)", file=sys.stderr)
        return nodeutil.EXIT_IO
    if nodeutil.stop_requested():
        print("session: stopped by a signal; every process ended cleanly" if all(c == 0 for c in codes.values())
              else "session: stopped by a signal", flush=True)
    return 0 if all(c == 0 for c in codes.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
