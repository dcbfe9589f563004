"""``python -m rig_sim.cli``: the offline CLI, kept at this name for users; the code is :mod:`rig_sim.apps.cli`."""

import sys

from rig_sim.apps.cli import main

if __name__ == "__main__":
    sys.exit(main())
