"""``session`` refuses what it cannot do before any process starts: one
line on stderr, exit 2, no node started (no node log written)."""

from __future__ import annotations

import contextlib
import io
import signal
import socket
import subprocess
import uuid
from pathlib import Path

import pytest

from rig_sim.apps.session import main


@pytest.fixture(autouse=True)
def _signals():
    """session.main installs its signal handlers: put pytest's back afterwards."""
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    yield
    for sig, handler in saved.items():
        signal.signal(sig, handler)


def session(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """``session --no-summary ARGS`` run in this process (each refusal here comes before any process starts)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["--no-summary", *args])
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def assert_refused(res: subprocess.CompletedProcess, *words: str) -> None:
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    err = res.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and err.startswith("session: error: "), err
    for w in words:
        assert w in err, err


def no_node_started(bag: Path) -> None:
    logs = bag.parent / f"{bag.name}_logs"
    assert not any(logs.glob("*.log")) if logs.exists() else True, sorted(logs.iterdir())


def test_an_existing_output_is_refused_before_any_node_starts(tmp_path: Path) -> None:
    """Main: the recorder exited 2 at once, the rig waited 30 s and ran the test unrecorded."""
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "keep.txt").write_text("recorded before")
    res = session("--output", str(bag), timeout=20.0)
    assert_refused(res, str(bag), "exists already", "--output")
    no_node_started(bag)
    assert (bag / "keep.txt").read_text() == "recorded before"


@pytest.mark.parametrize(("args", "words"), [
    (["--block-size", "0"], ["--block-size 0", "1 .. 10000"]),
    (["--real-time-factor", "nan"], ["--real-time-factor nan", "0 .. 1000"]),
    (["--real-time-factor", "-1"], ["--real-time-factor -1.0"]),
    (["--foxglove", "70000"], ["--foxglove 70000", "1 .. 65535"]),
    (["--keep-live"], ["--keep-live", "--foxglove"]),
])
def test_bad_options_are_refused_before_any_node_starts(tmp_path: Path, args: list[str], words: list[str]) -> None:
    bag = tmp_path / "bag"
    assert_refused(session("--output", str(bag), *args, timeout=20.0), *words)
    no_node_started(bag)


def test_a_busy_foxglove_port_is_one_line_before_the_test(tmp_path: Path) -> None:
    """a busy port showed only as session exit 1 after the test."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        bag = tmp_path / "bag"
        res = session("--output", str(bag), "--foxglove", str(port), timeout=20.0)
    assert_refused(res, f"--foxglove {port}", f"ws://127.0.0.1:{port}", "choose another")
    no_node_started(bag)


@pytest.fixture
def read_only_dir(tmp_path: Path):
    """A read-only tmpfs (root writes anywhere else)."""
    mnt = tmp_path / f"ro-{uuid.uuid4().hex[:6]}"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(mnt)]).returncode != 0:
        pytest.skip("cannot mount a read-only tmpfs here")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_a_read_only_output_is_one_line_exit_2(read_only_dir: Path) -> None:
    """Item 9: main raised a traceback (OSError from mkdir)."""
    bag = read_only_dir / "bag"
    assert_refused(session("--output", str(bag), timeout=20.0), "Read-only file system", str(read_only_dir))


def test_a_test_too_large_for_memory_is_refused_before_its_track_is_made(tmp_path: Path, monkeypatch) -> None:
    """Item 8: the command track (and the pre-flight's copy) of a 4e7-sample test on a 2 GB machine is refused with
    the bytes it needs and the machine's memory, before the pre-flight makes it."""
    from rig_sim import memory

    monkeypatch.setattr(memory, "machine_bytes", lambda: (4_000_000_000, 2_000_000_000))
    bag = tmp_path / "bag"
    res = session("--output", str(bag), "--set", "duration=40000", "--set", "start_delay=0")
    assert_refused(res, "duration=40000", "this machine's memory (4.0 GB, 2.0 GB available now)", "11.5 GB")
    no_node_started(bag)
