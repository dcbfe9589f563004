"""The processes of a ``session``: started together, watched together, stopped together.

Each child runs in its own process group (a terminal's Ctrl-C reaches it once, forwarded by the session, not
twice), starts with SIGINT / SIGTERM blocked until it has installed its own handlers (``nodeutil``), and gets a
SIGTERM from the kernel when the session dies, even by SIGKILL (``PR_SET_PDEATHSIG``): it then ends cleanly, the
recorder closes its bag. A stop signal is forwarded once; a second one only counts (a third exits at once, 130).
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import time
from pathlib import Path

from rig_sim.nodes import nodeutil

#: prctl option: the signal the kernel sends this process when its parent dies
_PR_SET_PDEATHSIG = 1


def _child_setup(ours: bool, mask: set):
    """``preexec_fn``: die with the session (SIGTERM, a clean end); our nodes block the stop signals until ready,
    any other child gets the session's signal ``mask`` as it was before the launch blocked them."""
    parent = os.getpid()  # the session: the child compares its own parent with it

    def setup() -> None:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM))
        if ours:
            nodeutil.block_stop_signals()
        else:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        if os.getppid() != parent:  # the session died before prctl: end as if it had been in time
            os.kill(os.getpid(), signal.SIGTERM)

    return setup


class Children:
    """The named child processes of a session, their logs in ``logs`` (``<name>.log``)."""

    def __init__(self, logs: Path) -> None:
        self.logs = logs
        self.procs: dict[str, subprocess.Popen] = {}
        self._forwarded = False

    def launch(self, name: str, argv: list[str], ours: bool = True) -> None:
        """Start ``argv`` as child ``name`` (stdout and stderr to its log); nothing once a stop was asked."""
        if nodeutil.stop_requested():
            return
        # the stop signals wait while the child starts: one arriving now is forwarded once it is in ``procs``
        # (before, a Ctrl-C during its start never reached it, and the session waited for it to end by itself)
        old = signal.pthread_sigmask(signal.SIG_BLOCK, nodeutil.STOP_SIGNALS)
        try:
            with open(self.logs / f"{name}.log", "w") as out:
                self.procs[name] = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT,
                                                    start_new_session=True, preexec_fn=_child_setup(ours, old))
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)

    def forward(self, signum: int, frame: object) -> None:
        """Signal handler of the session: count the signal; the first goes on to every running child."""
        nodeutil._on_signal(signum, frame)
        if self._forwarded:
            return
        self._forwarded = True
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signum)

    def wait_for(self, name: str) -> tuple[str, int] | None:
        """Wait until child ``name`` exits; (other child, its code) if another one exited first (None: it did)."""
        main = self.procs.get(name)
        while main is not None and main.poll() is None:
            for other, p in self.procs.items():
                # a clean exit is a child done with its part (the recorder closes its bag at the test's end,
                # before the rig has flushed and left); a failed one ends the session
                if other != name and p.poll() is not None and p.returncode != 0 and not nodeutil.stop_requested():
                    return other, p.returncode
            time.sleep(0.05)
        return None

    def wait_all(self, names: tuple[str, ...], timeout_s: float) -> None:
        """Wait up to ``timeout_s`` [s] for the children ``names`` to end by themselves."""
        deadline = time.monotonic() + timeout_s
        for name in names:
            p = self.procs.get(name)
            while p is not None and p.poll() is None and time.monotonic() < deadline:
                time.sleep(0.05)

    def stop_all(self, timeout_s: float = 10.0, keep: tuple[str, ...] = ()) -> None:
        """SIGINT to every child still running but those in ``keep``; killed if not ended after ``timeout_s`` [s]."""
        running = [p for n, p in self.procs.items() if p.poll() is None and n not in keep]
        for p in running:
            p.send_signal(signal.SIGINT)
        for p in running:
            try:
                p.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    def codes(self) -> dict[str, int | None]:
        """Exit code of every child (None: still running)."""
        return {n: p.poll() for n, p in self.procs.items()}

    def reason(self, name: str) -> str:
        """Why child ``name`` ended: its last error line (or last line) of the log, one line."""
        try:
            lines = [ln.strip() for ln in (self.logs / f"{name}.log").read_text(errors="replace").splitlines()
                     if ln.strip()]
        except OSError:
            return "no log"
        errors = [ln for ln in lines if "error" in ln.lower() or "[ERROR]" in ln or "FAULT" in ln]
        return (errors or lines or ["no output"])[-1][:300]
