"""ROS 2 nodes of rig_sim: thin adapters of the pure core to topics, parameters and services."""

import os as _os
import sys as _sys

# A SIGINT / SIGTERM that arrives while one of our executables is still importing (session start-up) must
# not print a KeyboardInterrupt traceback: route it to the stop flag, which main() checks before starting.
if _os.path.basename(_sys.argv[0] if _sys.argv else "") in ("rig", "suspension", "recorder", "player", "session") \
        and _os.path.basename(_os.path.dirname(_sys.argv[0])) == "rig_sim":
    from rig_sim.nodes.nodeutil import install_signal_handlers as _install

    _install()
