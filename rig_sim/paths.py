"""Where rig_sim's data files live, with or without a ROS install.

The YAML files (vehicles, tests, campaigns) live once, in the repository's ``config/``
folder; ``colcon build`` installs them to ``<prefix>/share/rig_sim/config``.
"""

from __future__ import annotations

import os
from pathlib import Path

_PKG_DIR = Path(__file__).resolve().parent


def config_dir() -> Path:
    """Return the folder holding ``vehicles/``, ``tests/`` and ``campaigns/``.

    Order: ``$RIG_SIM_CONFIG_DIR``; the source tree (``<repo>/config``); the install share
    folder next to the site-packages this package was installed into
    (``<prefix>/lib/python3.X/site-packages/rig_sim`` -> ``<prefix>/share/rig_sim/config``).
    """
    env = os.environ.get("RIG_SIM_CONFIG_DIR")
    if env:
        return Path(env)
    source = _PKG_DIR.parent / "config"
    if (source / "vehicles").is_dir():
        return source
    for parent in _PKG_DIR.parents:
        candidate = parent / "share" / "rig_sim" / "config"
        if (candidate / "vehicles").is_dir():
            return candidate
    raise FileNotFoundError(
        "rig_sim config folder not found: set RIG_SIM_CONFIG_DIR or run from the source tree / a colcon install"
    )


def interfaces_dir() -> Path:
    """Return the ``rig_interfaces`` folder holding ``msg/`` and ``srv/`` (source tree or install share)."""
    source = _PKG_DIR.parent / "rig_interfaces"
    if (source / "msg").is_dir():
        return source
    for parent in _PKG_DIR.parents:
        candidate = parent / "share" / "rig_interfaces"
        if (candidate / "msg").is_dir():
            return candidate
        # colcon isolated install: install/rig_sim/lib/... -> install/rig_interfaces/share/rig_interfaces
        candidate = parent / "rig_interfaces" / "share" / "rig_interfaces"
        if (candidate / "msg").is_dir():
            return candidate
    raise FileNotFoundError("rig_interfaces msg/ folder not found (source tree or install share)")
