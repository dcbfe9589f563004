"""``python -m rig_sim`` is ``python -m rig_sim.cli``."""

import sys

from rig_sim.apps.cli import main

sys.exit(main())
