"""Every command in the README's ``bash`` blocks is run here as written (outputs moved into a temporary folder),
or exempted below with the reason and the test that covers it instead. A command added to the README without
either fails :func:`test_every_readme_command_is_run_or_exempted`."""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"

#: commands (by their start) run here: the README's text, paths under out/ and bags/ moved to the test's folder
RUN: dict[str, str] = {
    "python -m rig_sim.cli modes": "natural frequencies of both models",
    "python -m rig_sim.cli run --test config/tests/step.yaml -o out/step": "one step test offline",
    "python -m rig_sim.cli run --test config/tests/iso_road.yaml --set road_class=D --set speed=10":
        "the README's class D road at 10 m/s: within the limits (the pre-flight lets it run)",
    "install/rig_sim/lib/rig_sim/batch --test config/tests/step.yaml -o bags/step_batch": "the batch bag",
    "python -m analysis summary bags/step_01": "one test's summary page",
    "python -m analysis info bags/step_01": "the bag's metadata (as ros2 bag info)",
    "python -m analysis export bags/step_01 --to mf4": "a bag to MDF4",
}
#: commands not run here, with the reason and where they are covered
EXEMPT: dict[str, str] = {
    "make run": "the whole first run (set-up + live session + 5000-run campaign, minutes): measured in a fresh "
                "clone for the README's times; its parts are the commands below",
    "make test": "this suite itself",
    "python -m rig_sim.cli validate": "the MuJoCo twins, minutes of CPU: tests/unit/test_multibody*.py",
    "install/rig_sim/lib/rig_sim/session": "live (DDS, three processes): tests/live/test_session*.py",
    "install/rig_sim/lib/rig_sim/suspension &": "live node started by hand: tests/live/ (nodes, session)",
    "install/rig_sim/lib/rig_sim/recorder": "live node started by hand: tests/live/ (recorder)",
    "install/rig_sim/lib/rig_sim/rig ": "live node started by hand: tests/live/ (rig modes, session)",
    "install/rig_sim/lib/rig_sim/player": "live replay into a suspension: tests/live/test_player*.py",
    "python -m rig_sim.cli twr": "time waveform replication, several simulated iterations: tests/unit/test_twr.py "
                                 "and bench/bench_twr.py",
    "python -m rig_sim.cli random": "random vibration control with the user's spec file (spec.yaml), tens of "
                                    "frames: tests/unit/test_control_random.py",
    "python -m rig_sim.cli road": "a measured road file the user supplies (roads/measured.crg): the formats tests",
    "python -m rig_sim.cli run --test my_road.yaml": "the user's own test file (my_road.yaml): the measured-road "
                                                     "tests",
    "python -m analysis all config/campaigns/paper_table3.yaml": "the default 5000-run campaign (what make run "
                                                                  "runs): tests/unit/test_campaign*.py at small N",
    "python -m analysis campaign config/campaigns/paper_table3.yaml": "a 1000-run campaign: tests/unit/"
                                                                       "test_campaign*.py at small N",
    "python -m analysis metrics out/c200": "needs the campaign above: tests/unit/test_campaign.py",
    "python -m analysis report out/c200": "needs the campaign above: tests/unit/test_campaign.py, "
                                          "test_analysis_report.py",
    "source /opt/ros/jazzy/setup.bash": "a system ROS 2 install (not on this machine)",
    "pip install rosbags": "a system install's own Python packages",
    "mkdir -p ~/rig_ws/src": "a system install's workspace",
    "colcon build --base-paths": "a system install's build (tools/setup.sh builds the same packages here)",
    "source install/setup.bash": "a system install's environment (tools/env.sh here)",
    "ros2 run rig_sim": "ros2 CLI of a system install (not on PyPI)",
    "ros2 bag record": "ros2 CLI of a system install (our recorder writes the same layout: tests/unit/test_bag*.py)",
}


def readme_commands(text: str | None = None) -> list[str]:
    """The commands of the README's ``bash`` blocks: continuation lines joined, comments and blank lines dropped."""
    text = README.read_text(encoding="utf-8") if text is None else text
    out = []
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        for line in re.sub(r"\\\n\s*", "", block).splitlines():
            if line.strip().startswith("#"):
                continue
            code = re.split(r"\s+#\s", " " + line, maxsplit=1)[0].strip()
            if code:
                out.append(code)
    return out


def _matches(cmd: str, table: dict[str, str]) -> list[str]:
    return [k for k in table if cmd.startswith(k)]


def test_every_readme_command_is_run_or_exempted() -> None:
    cmds = readme_commands()
    assert len(cmds) > 20
    unknown = [c for c in cmds if not _matches(c, RUN) and not _matches(c, EXEMPT)]
    assert not unknown, f"README commands neither run by this test nor exempted with a reason: {unknown}"
    both = [c for c in cmds if _matches(c, RUN) and _matches(c, EXEMPT)]
    assert not both, both
    stale = [k for k in RUN if not any(c.startswith(k) for c in cmds)]
    assert not stale, f"RUN entries no longer in the README: {stale}"


def test_the_parser_sees_continuations_and_comments() -> None:
    text = "```bash\npython -m a b \\\n    --c d   # why\n# only a comment\n\nmake run\n```\n"
    assert readme_commands(text) == ["python -m a b --c d", "make run"]


def _localised(cmd: str, tmp: Path) -> list[str]:
    """The command's words with out/... and bags/... moved under ``tmp``."""
    words = shlex.split(cmd)
    out = []
    for w in words:
        out.append(str(tmp / w) if w.startswith(("out/", "bags/")) else w)
    if out[0] == "python":
        out[0] = sys.executable
    return out


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding bags/step_01 (the bag the README's live session writes), made by batch in this process
    (the README's batch command is run as written with the others)."""
    from rig_sim.apps.batch import main as batch_main

    tmp = tmp_path_factory.mktemp("readme")
    assert batch_main(["--test", str(ROOT / "config/tests/step.yaml"), "--set", "duration=2", "-o",
                       str(tmp / "bags" / "step_01"), "--no-summary"]) == 0
    return tmp


#: one Python running the commands in turn, each as its own process would run it: ``python -m MODULE ARGS`` through
#: runpy.run_module (module ``__main__``, its sys.argv), an installed launcher ``PATH ARGS`` (its shebang is this
#: Python) through runpy.run_path; [[words...], ...] -> a JSON file of {"code", "stdout", "stderr"} per command
_DRIVER = """
import contextlib, io, json, runpy, sys, traceback
commands, report = json.loads(sys.argv[1]), sys.argv[2]
results = []
for words in commands:
    out, err, code = io.StringIO(), io.StringIO(), 0
    sys.argv = words[2:] if words[1:2] == ["-m"] else list(words)
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            if words[1:2] == ["-m"]:
                runpy.run_module(words[2], run_name="__main__", alter_sys=True)
            else:
                runpy.run_path(words[0], run_name="__main__")
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except BaseException:
            traceback.print_exc()
            code = 1
    results.append({"code": code, "stdout": out.getvalue(), "stderr": err.getvalue()})
with open(report, "w") as fh:
    json.dump(results, fh)
"""


def _runs_in_this_python(words: list[str]) -> bool:
    """``python -m ...``, or an executable whose ``#!`` line names this Python (what the driver can run as is)."""
    if words[:2] == [sys.executable, "-m"]:
        return True
    exe = ROOT / words[0]
    first = exe.read_text(encoding="utf-8").splitlines()[0] if exe.is_file() else ""
    return first == f"#!{sys.executable}"


@pytest.fixture(scope="module")
def readme_runs(workdir: Path) -> dict[str, dict]:
    """prefix -> {"code", "stdout", "stderr"} of every RUN command, run as written (outputs moved) in ONE Python:
    starting a Python with numpy, scipy, matplotlib and numba and their first use (numba's cache load, or its
    recompile after a source change; matplotlib's fonts) is paid once, not per command; each entry point's own
    process (exit codes, one-line errors, --help) is tested in test_cli_errors.py and test_nodes_trust_unit.py."""
    cmds = [next(c for c in readme_commands() if c.startswith(prefix)) for prefix in RUN]
    words = [_localised(c, workdir) for c in cmds]
    assert all(_runs_in_this_python(w) for w in words), cmds
    report = workdir / "readme_runs.json"
    r = subprocess.run([sys.executable, "-c", _DRIVER, json.dumps(words), str(report)], capture_output=True,
                       text=True, cwd=ROOT, timeout=600)
    assert r.returncode == 0 and report.exists(), r.stderr[-2000:]
    return dict(zip(RUN, json.loads(report.read_text()), strict=True))


@pytest.mark.slow  # the fixture runs every command in one Python: a few seconds of work each
@pytest.mark.parametrize("prefix", list(RUN))
def test_readme_command_runs_as_written(prefix: str, readme_runs: dict[str, dict]) -> None:
    r = readme_runs[prefix]
    assert r["code"] == 0, (prefix, r["stdout"][-2000:], r["stderr"][-2000:])
    assert "Traceback" not in r["stderr"]


def test_the_shared_process_driver_reports_exit_codes_and_tracebacks(tmp_path: Path) -> None:
    """The one-process driver fails a command as its own process would: a non-zero exit, an exception's traceback;
    a launcher gets its own argv."""
    (tmp_path / "boom.py").write_text("raise ValueError('boom')\n")
    (tmp_path / "two.py").write_text("import sys\nprint('out')\nsys.exit(2)\n")
    launcher = tmp_path / "launcher"
    launcher.write_text(f"#!{sys.executable}\nimport sys\nprint(sys.argv[1:])\nsys.exit(3)\n")
    words = [[sys.executable, "-m", m] for m in ("two", "boom", "two")] + [[str(launcher), "a", "b"]]
    assert all(_runs_in_this_python(w) for w in words) and not _runs_in_this_python(["make", "run"])
    report = tmp_path / "r.json"
    r = subprocess.run([sys.executable, "-c", _DRIVER, json.dumps(words), str(report)], capture_output=True,
                       text=True, cwd=tmp_path, timeout=60)
    assert r.returncode == 0, r.stderr
    two, boom, again, launched = json.loads(report.read_text())
    assert two == again == {"code": 2, "stdout": "out\n", "stderr": ""}
    assert boom["code"] == 1 and "Traceback" in boom["stderr"] and "ValueError: boom" in boom["stderr"]
    assert launched == {"code": 3, "stdout": "['a', 'b']\n", "stderr": ""}
