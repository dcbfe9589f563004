"""The campaign report's reading aids: summary box, contents, one convergence figure, real alt texts, the paper's
tables in the campaign's input names, the live test's summary linked, plain-text terminal tables."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from test_analysis_report import NAMES, NoFigures, _campaign

from analysis import paper as P
from analysis import report as R
from analysis import stats as S
from analysis.campaign_report import overall_bootstrap


@pytest.fixture(scope="module")
def page(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Path]:
    d = tmp_path_factory.mktemp("rep")
    live = d / "session" / "step_summary" / "summary.html"
    live.parent.mkdir(parents=True)
    live.write_text("<html></html>")
    X, Y = _campaign(200)
    ob = overall_bootstrap(X, Y, NAMES, B=200, seed=0)
    with pytest.MonkeyPatch.context() as mp:  # the page's text is checked here, its figures in test_analysis_report
        mp.setattr(R, "F", NoFigures())
        out = R.build_report(d / "campaign" / "report" / "report.html", X, Y, NAMES,
                             list(P.DEFAULT_OUTPUT_MAP.values()), n_boot=100, overall=ob,
                             design={"sampler": "lhs", "N (design size)": 200}, seeds={"design": 7},
                             live_summary=live,
                             extra_tables=[S.Table(["output", "input", "paper"], [["d", "a", "cs > b > a"]], "roads")])
    return out.read_text(), live


def test_summary_box_ranking_top_three_with_cis_and_paper(page: tuple[str, Path]) -> None:
    text, _ = page
    box = re.search(r"<div class='box'>(.*?)</div>", text, re.S)
    assert box and text.index("class='box'") < text.index("<h2")  # at the top
    b = box.group(1)
    assert "Ranking" in b and " &gt; " in b
    top = re.search(r"Top three.*?</li>", b, re.S).group(0)
    assert len(re.findall(r"\[\d\.\d{3}, \d\.\d{3}\]", top)) == 3  # three CIs
    assert "Against the paper" in b and "Kendall" in b


def test_contents_one_convergence_figure_and_alt_texts(page: tuple[str, Path]) -> None:
    text, _ = page
    nav = re.search(r"<nav>(.*?)</nav>", text, re.S).group(1)
    anchors = re.findall(r"href='#(\w+)'", nav)
    assert len(anchors) >= 8 and all(f"id='{a}'" in text for a in anchors)
    alts = re.findall(r'<img alt="([^"]*)"', text)
    assert alts and all(len(a) > 30 and a != "figure" for a in alts)
    assert sum("against the number of runs" in a for a in alts) == 1  # one convergence figure, all outputs


def test_paper_tables_use_the_campaigns_input_names(page: tuple[str, Path]) -> None:
    text, _ = page
    assert "<td>A</td>" in text and "<th>A</th>" in text
    assert "<td>a</td>" not in text and "<th>a</th>" not in text  # never a/b/c beside A/B/C
    assert "<td>cs &gt; B &gt; A</td>" in text  # rankings written as chains too


def test_live_summary_linked_relative_and_provenance_keys(page: tuple[str, Path]) -> None:
    text, _live = page
    assert "href='../../session/step_summary/summary.html'" in text
    assert "seed_sampler" not in text and "<td>sampler</td>" in text and "<td>seed_design</td>" in text


def test_text_table_is_aligned_plain_text() -> None:
    X, Y = _campaign(60)
    t = overall_bootstrap(X, Y, NAMES, B=50, seed=0)
    out = R.text_table(t, ".3f")
    assert not re.search(r"(?m)^\s*\|", out) and " | " not in out and "---" not in out and "**" not in out
    lines = out.splitlines()
    assert lines[0] == t.title
    body = lines[1:]
    assert len(body) == len(t.rows) + 1
    # numbers right-aligned under their header: every numeric cell ends where the header's column ends
    ends = [m.end() for m in re.finditer(r"\S+(?: \S+)*", body[0])]
    for line in body[1:]:
        cells = [m.end() for m in re.finditer(r"\S+", line)]
        assert cells[-1] == ends[-1] and cells[1] == ends[1], line
