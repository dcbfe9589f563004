"""A node's last step: destroy it and shut rclpy down, in bounded time (:func:`leave`)."""

from __future__ import annotations

import os
import sys
from typing import Any

__all__ = ["TEARDOWN_S", "leave"]

#: [s] the longest a node's DDS teardown may take once its own work is done (bag closed, samples acknowledged)
TEARDOWN_S = 10.0


def leave(node: Any, code: int) -> None:
    """Destroy ``node`` and shut rclpy down; if that does not return within :data:`TEARDOWN_S`, end the process with
    ``code`` anyway (one line on stderr). Fast DDS's participant deletion can wait for ever, at 100 % of a core, on
    a discovery callback blocked behind a lock (eProsima/Fast-DDS #6513; seen after a SIGKILLed session: a recorder
    that had closed its bag spun on). A Python timer gives the process its own exit code; faulthandler's C thread,
    which needs no GIL, ends it (exit 1) a few seconds later if the hung call holds the GIL."""
    import faulthandler
    import threading

    import rclpy

    def give_up() -> None:
        prog = os.path.basename(sys.argv[0] or "rig_sim")
        sys.stderr.write(f"{prog}: warning: DDS teardown did not end within {TEARDOWN_S:g} s; leaving without it\n")
        sys.stderr.flush()
        sys.stdout.flush()
        os._exit(code)

    timer = threading.Timer(TEARDOWN_S, give_up)
    timer.daemon = True
    timer.start()
    with open(os.devnull, "w") as sink:
        faulthandler.dump_traceback_later(TEARDOWN_S + 5.0, exit=True, file=sink)
        try:
            node.destroy_node()
            rclpy.try_shutdown()
        finally:
            faulthandler.cancel_dump_traceback_later()
            timer.cancel()
