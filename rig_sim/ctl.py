"""``python -m rig_sim.ctl``: the operator console, kept at this name for users; code in :mod:`rig_sim.apps.ctl`."""

import sys

from rig_sim.apps.ctl import main

if __name__ == "__main__":
    sys.exit(main())
