"""``ctl`` without DDS: timeouts and counts validated before ROS starts, options
after the command, unique test ids, and the echo's account of samples it did not receive."""

from __future__ import annotations

import pytest

from rig_sim.apps import ctl


@pytest.mark.parametrize("argv", [
    ["--timeout", "inf", "status"], ["--timeout", "-1", "status"], ["--timeout", "0", "status"],
    ["--timeout", "nan", "status"], ["status", "--timeout", "1e9"], ["echo", "/rig/status", "--count", "-1"],
    ["echo", "/rig/status", "--count", "x"],
])
def test_timeouts_and_counts_are_validated(argv: list[str], capsys: pytest.CaptureFixture) -> None:
    """Main: --timeout inf waited forever, -1/0/nan said no rig was running, --count -1 streamed forever."""
    with pytest.raises(SystemExit) as exc:
        ctl.main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "is invalid: allowed" in err and "Traceback" not in err, err


def test_options_anywhere_on_the_line() -> None:
    """Main: ``ctl echo X --timeout 3`` was rejected (only before the command)."""
    p = ctl._parser()
    assert p.parse_args(["echo", "/rig/status", "--timeout", "3"]).timeout == 3.0
    assert p.parse_args(["--timeout", "4", "echo", "/rig/status"]).timeout == 4.0
    assert p.parse_args(["start", "f.yaml", "--timeout", "2.5", "--wait"]).timeout == 2.5
    assert not hasattr(p.parse_args(["status"]), "timeout")  # main() then takes the default, 10 s


def test_every_start_gets_its_own_test_id() -> None:
    """Main: every ctl-started test was 'sine' (a second test with the same id confused the suspension)."""
    ids = {ctl.unique_test_id("sine") for _ in range(3)}
    assert all(i.startswith("sine-") for i in ids)
    a = ctl.unique_test_id("sine")
    while (b := ctl.unique_test_id("sine")) == a:
        pass
    assert b > a  # later starts sort later


def block(first: int, n: int = 50, start_ns: int = 1_700_000_000_000_000_000, dt: float = 1e-3) -> dict:
    stamp = start_ns + round(first * dt * 1e9)
    return {"header": {"stamp": {"sec": stamp // 10**9, "nanosec": stamp % 10**9}}, "first_index": first,
            "count": n, "sample_period": dt}


def test_echo_says_which_samples_it_did_not_receive() -> None:
    gaps = ctl.BlockGaps()
    assert [gaps.add(block(k * 50)) for k in range(3)] == ["", "", ""]
    assert gaps.add(block(250)) == "samples 150 .. 249 not received (100 samples)"
    assert gaps.add(block(200)) == ""  # late, not missing twice
    assert gaps.add(block(0, start_ns=1_800_000_000_000_000_000)) == ""  # the next test starts from its own index
    assert gaps.add({"state_name": "running"}) == ""  # not a block
    assert (gaps.missing, gaps.gaps) == (100, 1)


def test_status_says_what_the_recorder_has_written() -> None:
    """The rig's status names per consumer what it received and, where that differs, what it holds (the bag)."""
    rigstatus = pytest.importorskip("rig_interfaces.msg").RigStatus
    msg = rigstatus(state_name="running", test_id="t", consumers=["suspension", "recorder"],
                    consumer_next_index=[5000, 5000], consumer_written_index=[5000, 4300])
    text = ctl.format_status(msg)
    assert "suspension at sample 5000, recorder at sample 5000 (4300 written)" in text, text
