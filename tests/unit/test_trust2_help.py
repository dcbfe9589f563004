"""``--help`` of the foxglove node exits 0 at once with its parameter table."""

from __future__ import annotations

import subprocess
import sys


def test_foxglove_help_exits_0_without_starting_anything(tmp_path) -> None:
    proc = subprocess.run([sys.executable, "-m", "rig_sim.nodes.foxglove_node", "--help"], capture_output=True,
                          text=True, timeout=60, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "parameters (-p NAME:=VALUE)" in proc.stdout and "port" in proc.stdout and "[0, 65535]" in proc.stdout
    assert "exit codes:" in proc.stdout and "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == []
