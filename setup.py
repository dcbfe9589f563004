"""ament_python package rig_sim (the repository root is the package)."""

from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "rig_sim"


def config_files() -> list[tuple[str, list[str]]]:
    """Install config/<sub>/* to share/rig_sim/config/<sub>/ (one copy in the repo, installed once)."""
    out = []
    for folder in sorted({str(Path(p).parent) for p in glob("config/**/*", recursive=True) if Path(p).is_file()}):
        out.append((f"share/{PACKAGE}/{folder}", sorted(str(p) for p in Path(folder).glob("*") if p.is_file())))
    return out


#: the executables' text (lib/rig_sim/<name>), in place of setuptools' entry-point wrapper: that one imports
#: importlib.metadata and reads the installed metadata before any rig_sim code runs, so a Ctrl-C in the first few
#: tenths of a second printed a KeyboardInterrupt traceback. Here a SIGINT or SIGTERM that comes while the program
#: is still being imported ends it at once with exit 0 (nothing has started yet); then the handlers it had are
#: back, and main installs its own.
LAUNCHER = """# rig_sim launcher of %(name)r (setup.py LAUNCHER)
import signal
import sys


def _stopped_while_starting(signum, frame):
    raise SystemExit(0)


_before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
for _s, _h in _before.items():
    if _h is not signal.SIG_IGN:  # a signal the parent made us ignore stays ignored
        signal.signal(_s, _stopped_while_starting)
import importlib  # noqa: E402

_module, _, _function = "%(ep)s".partition("=")[2].strip().partition(":")
_main = getattr(importlib.import_module(_module), _function)
for _s, _h in _before.items():
    signal.signal(_s, _h)
sys.exit(_main())
"""

try:  # setuptools < 80 (colcon-common-extensions pins it) writes the wrappers through easy_install's ScriptWriter
    from setuptools.command.easy_install import ScriptWriter

    ScriptWriter.template = LAUNCHER
except ImportError:  # a later setuptools: its own wrapper
    pass


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["rig_sim", "rig_sim.*", "analysis", "analysis.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
        *config_files(),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="rig_sim developers",
    maintainer_email="rig_sim@example.org",
    description="Vehicle 4-poster test-rig simulator: Macpherson geometry model, MCAP logs, sensitivity analysis",
    license="Apache-2.0",
    # colcon-common-extensions pins setuptools < 80, which ignores tests_require (ROS_ENV.md, pitfall 4)
    extras_require={"test": ["pytest"]},
    entry_points={
        "console_scripts": [
            "rig = rig_sim.nodes.rig_node:main",
            "suspension = rig_sim.nodes.suspension_node:main",
            "recorder = rig_sim.nodes.recorder_node:main",
            "player = rig_sim.nodes.player_node:main",
            "session = rig_sim.apps.session:main",
            "batch = rig_sim.apps.batch:main",
            "foxglove = rig_sim.nodes.foxglove_node:main",
        ],
    },
)
