"""analysis.progress: plain progress lines off a terminal (a line per 10 %, no carriage return)."""

from __future__ import annotations

import io

from analysis.progress import Lines, bar


def test_a_line_per_ten_percent_and_none_with_a_carriage_return() -> None:
    out = io.StringIO()
    p = bar(200, 0, "campaign", "run", file=out)  # StringIO is no terminal
    assert isinstance(p, Lines)
    for _ in range(200):
        p.update(1)
    p.close()
    lines = out.getvalue().splitlines()
    assert [int(x.split(":")[1].split("%")[0]) for x in lines] == list(range(10, 101, 10))
    assert "\r" not in out.getvalue() and lines[-1].startswith("campaign: 100 % (200/200 run")


def test_resumed_work_starts_from_its_share_and_a_heartbeat_when_stuck() -> None:
    out = io.StringIO()
    p = Lines(10, 5, "metrics", "bag", out, heartbeat_s=0.0)  # every update is due
    p.update(1)
    p.close()
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("metrics:  60 % (6/10 bag") and len(lines) == 2
