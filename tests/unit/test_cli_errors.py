"""Bad input to the command-line tools: one clear line naming the input, exit status 2, never a traceback.

Cases: a test file that is not YAML or carries a YAML tag, a missing vehicle file, ...; an empty test file (it
must not run the default step test silently). Each case runs the tool's ``main`` in-process (the
exception would escape it) and, for the executables, once as a subprocess (stderr must be one line).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from rig_sim.apps import batch, cli
from rig_sim.errors import ParameterError
from rig_sim.model.params import load_vehicle
from rig_sim.paths import config_dir
from rig_sim.rig.description import TestSpec, apply_overrides, load_test

STEP = str(config_dir() / "tests" / "step.yaml")

#: name -> (file content, words the one-line message must contain)
BAD_TEST_FILES = {
    "not_yaml": (b"[1,2\n", ("syntax error", "line 2")),
    "python_tag": (b"profile: !!python/object/apply:os.system ['echo pwned']\n", ("tag", "line 1")),
    "custom_tag": (b"amplitude: !metres 0.01\n", ("tag", "!metres")),
    "not_utf8": (b"profile: st\xffep\n", ("UTF-8",)),
    "empty": (b"", ("empty",)),
    "only_comments": (b"# a test file somebody forgot to fill\n\n", ("empty",)),
    "bad_parameters_yaml": (b"parameters_yaml: '[1,2'\n", ("parameters_yaml", "syntax error")),
    "empty_ros_parameters": (b"# a params file with nothing in it\nrig:\n  ros__parameters:\n",
                             ("ros__parameters", "empty")),
}


@pytest.fixture
def bad_file(tmp_path, request) -> tuple[Path, tuple[str, ...]]:
    content, words = BAD_TEST_FILES[request.param]
    path = tmp_path / f"{request.param}.yaml"
    path.write_bytes(content)
    return path, words


def _one_line_error(err: str, *words: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got:\n{err}"
    assert "Traceback" not in err
    for w in words:
        assert w.lower() in lines[0].lower(), f"{w!r} not in {lines[0]!r}"
    return lines[0]


@pytest.mark.parametrize("bad_file", sorted(BAD_TEST_FILES), indirect=True)
def test_load_test_refuses_bad_file(bad_file):
    path, words = bad_file
    with pytest.raises(ParameterError) as info:
        load_test(path)
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w.lower() in msg.lower()


@pytest.mark.parametrize("bad_file", sorted(BAD_TEST_FILES), indirect=True)
def test_cli_run_bad_test_file_is_one_line_exit_2(bad_file, tmp_path, capsys):
    path, words = bad_file
    out = tmp_path / "out"
    assert cli.main(["run", "--test", str(path), "-o", str(out)]) == 2
    line = _one_line_error(capsys.readouterr().err, *words)
    assert line.startswith("error:")
    assert not (out / f"{path.stem}.csv").exists(), "nothing may run on a bad test file"


@pytest.mark.parametrize("bad_file", sorted(BAD_TEST_FILES), indirect=True)
def test_batch_bad_test_file_is_one_line_exit_2(bad_file, tmp_path, capsys):
    path, words = bad_file
    out = tmp_path / "bag"
    assert batch.main(["--test", str(path), "-o", str(out)]) == 2
    _one_line_error(capsys.readouterr().err, *words)
    assert not out.exists(), "no bag may be written for a bad test file"


def test_empty_test_file_does_not_run_the_default_step(tmp_path):
    """Item 10: an empty file used to give TestSpec() -- the 5 s default step -- without a word."""
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    with pytest.raises(ParameterError, match="empty"):
        load_test(empty)
    # an explicit empty mapping is a deliberate "every default" and still loads
    explicit = tmp_path / "defaults.yaml"
    explicit.write_text("{}\n")
    assert load_test(explicit).profile == TestSpec().profile


def test_missing_test_file(tmp_path, capsys):
    assert cli.main(["run", "--test", str(tmp_path / "nope.yaml"), "-o", str(tmp_path)]) == 2
    _one_line_error(capsys.readouterr().err, "test file", "nope.yaml", "existing")


def test_test_file_is_a_folder(tmp_path, capsys):
    (tmp_path / "dir.yaml").mkdir()
    assert cli.main(["run", "--test", str(tmp_path / "dir.yaml"), "-o", str(tmp_path / "o")]) == 2
    _one_line_error(capsys.readouterr().err, "dir.yaml", "folder")


@pytest.mark.parametrize("content, words", [(None, ("vehicle file", "existing")),
                                            (b"body: [1,2\n", ("vehicle file", "syntax error")),
                                            (b"body: !!python/name:os.system\n", ("vehicle file", "tag")),
                                            (b"", ("vehicle file", "mapping"))],
                         ids=["missing", "not_yaml", "tag", "empty"])
def test_bad_vehicle_file(tmp_path, capsys, content, words):
    path = tmp_path / "car.yaml"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(ParameterError):
        load_vehicle(path)
    assert cli.main(["modes", "--vehicle", str(path)]) == 2
    _one_line_error(capsys.readouterr().err, *words)
    assert cli.main(["run", "--test", STEP, "--vehicle", str(path), "-o", str(tmp_path / "o")]) == 2
    _one_line_error(capsys.readouterr().err, *words)
    assert batch.main(["--vehicle", str(path), "-o", str(tmp_path / "bag")]) == 2
    _one_line_error(capsys.readouterr().err, *words)
    import signal

    from rig_sim.apps import session  # refused before any node starts or any bag is opened

    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:  # session.main installs its stop flag for SIGINT/SIGTERM: not left behind in pytest's process
        assert session.main(["--test", STEP, "--vehicle", str(path), "--output", str(tmp_path / "sbag")]) == 2
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
    _one_line_error(capsys.readouterr().err, *words)
    assert not (tmp_path / "sbag").exists() and not (tmp_path / "sbag_logs").exists()


@pytest.mark.parametrize("value, word", [("[1", "syntax error"), ("!!python/name:os.system", "tag")])
def test_set_value_not_yaml(tmp_path, capsys, value, word):
    with pytest.raises(ParameterError, match="--set amplitude"):
        apply_overrides(TestSpec(), [f"amplitude={value}"])
    assert cli.main(["run", "--test", STEP, "--set", f"amplitude={value}", "-o", str(tmp_path / "o")]) == 2
    _one_line_error(capsys.readouterr().err, "--set amplitude", word)
    assert batch.main(["--set", f"amplitude={value}", "-o", str(tmp_path / "bag")]) == 2
    _one_line_error(capsys.readouterr().err, "--set amplitude", word)


def test_cli_output_is_a_file(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("not a folder")
    assert cli.main(["run", "--test", STEP, "--set", "duration=1.0", "-o", str(target)]) == 2
    _one_line_error(capsys.readouterr().err, "--output", "existing file")
    assert target.read_text() == "not a folder"


@pytest.mark.parametrize("tool", ["rig_sim.cli", "rig_sim.apps.batch"])
def test_executable_prints_one_line_not_a_traceback(tmp_path, tool):
    bad = tmp_path / "tagged.yaml"
    bad.write_text("profile: !!python/object/apply:os.system ['echo pwned']\n")
    args = ["run", "--test", str(bad), "-o", str(tmp_path / "o")] if tool == "rig_sim.cli" else \
        ["--test", str(bad), "-o", str(tmp_path / "o")]
    proc = subprocess.run([sys.executable, "-m", tool, *args], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    _one_line_error(proc.stderr, "tagged.yaml", "tag")
    assert "pwned" not in proc.stdout


@pytest.mark.parametrize("args, words", [(["--block-size", "0"], ("--block-size", ">= 1")),
                                         (["--block-size", "-5"], ("--block-size", ">= 1")),
                                         (["--start-stamp", "-5"], ("--start-stamp", ">= 0"))])
def test_batch_bad_numbers(tmp_path, capsys, args, words):
    """--block-size 0 raised ValueError from range(), -5 wrote a bag without samples, a negative stamp raised."""
    out = tmp_path / "bag"
    assert batch.main([*args, "-o", str(out)]) == 2
    _one_line_error(capsys.readouterr().err, *words)
    assert not out.exists()
