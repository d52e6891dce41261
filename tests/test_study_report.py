"""`manip reproduce --quick`: every experiment, the eval, videos and the report, at tiny budgets."""
import json
import re

import imageio.v2 as iio

from manip import scheme1, scheme2
from manip.ladder import table
from manip.study import report, reproduce


def test_reproduce_quick_writes_report_with_every_table_and_videos(cli, tmp_path):
    out = tmp_path / "rep"
    r = cli("reproduce", "--quick", "--quiet", "--out", out)
    assert r.returncode == 0, r.stderr
    md = (out / "report.md").read_text()
    _check_summary(out, md)
    for title in ("## gating-somatic", "## gating-visual", "## gating-both", "## gating-somatic on unknown objects",
                  "## estimation-cart", "## estimation-arm", "## estimation-arm-learned",
                  "## estimation-cart-history", "## estimation-arm-history",
                  "## estimation-arm with estimator=least-squares, window=0.25",
                  "## Scheme 2: the ladder of estimators", "### cart, sensor noise off", "### arm, sensor noise off",
                  "## The Psi equations (eqns 12–17) against MuJoCo", "## Integrated scheme (Section 7)"):
        assert title + "\n" in md, title
    # Section 7: every rung and hard case of both models in its table, the targets, the figures
    section7 = md.split("## Integrated scheme (Section 7)")[1].split("\n## ")[0]
    for model in ("arm", "cart"):
        assert f"](integrated-{model}.png)" in section7 and (out / f"integrated-{model}.png").exists()
    assert section7.count("| integrated, misleading cue") == 2 and section7.count("| somatic evidence alone") == 2
    assert "| tracking gain ≥ 1.3 × somatic evidence alone's |" in section7
    # the ladder: one row per estimator and model, its figures beside the report, linked relatively
    ladder = md.split("## Scheme 2: the ladder of estimators")[1].split("\n## ")[0]
    for est in ("true", "least-squares", "adaptive", "composite", "supervised", "network", "history"):
        assert ladder.count(f"| {est}") >= 2, est
    for png in ("recognition-cart.png", "recognition-arm.png", "condition.png"):
        assert f"]({png})" in ladder and (out / png).exists()
    assert str(tmp_path) not in md
    assert md.count("| claim") >= 7 and "| psi32 | 17 |" in md
    assert "manip train gating-both --seeds 2 --seed 0 --sim-seconds 4" in md
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 10 and "<table>" in page
    # the report's numbers are the runs' numbers
    s = json.loads((out / "gating-visual" / "summary.json").read_text())
    n_ok = sum(r["assessment"]["success"] for r in s["per_seed"] if "assessment" in r)
    assert f"{n_ok}/2 seeds |" in md.split("## gating-both")[0].split("## gating-visual")[1]
    record = json.loads((out / "reproduce.json").read_text())
    videos = record["videos"]
    # the wall time of every run, the report and the videos, in reproduce.json and in the report
    names = [name for name, _, _ in reproduce.plan(quick=True)]
    hard = {f"integrated-{m}/eval-{case}" for m in ("arm", "cart") for case, _ in reproduce.HARD_CASES}
    assert set(record["wall_seconds_per_run"]) == {*names, *(f"{e}/eval-unknown" for e in reproduce.EVALUATED),
                                                   *hard, "objects-experts", "noise", "report", "videos"}
    assert all(v > 0 for v in record["wall_seconds_per_run"].values())
    assert sum(record["wall_seconds_per_run"].values()) <= record["wall_seconds"]
    timing = md.split("## Where `manip reproduce` spent its time")[1].split("\n## ")[0]
    assert all(f"| {name} |" in timing for name in names)
    # every experiment (--quick runs them all) and the evals; the ladder's rungs have none
    assert len(videos) == len(scheme1.EXPERIMENTS) + len(scheme2.EXPERIMENTS) + len(reproduce.EVALUATED)
    # Section 6's claims, each with its row, and the 6.3 study's sweeps
    claims = md.split("## Discussion claims (Section 6)")[1].split("\n## ")[0]
    for row in ("| 6.2 |", "| 6.3 |", "| 6.4 |"):
        assert row in claims, row
    assert claims.count("| 6.2 |") == 2  # scheme 1 and scheme 2
    assert "## Sweep: gating-somatic over n_experts × objects" in md
    # `manip report` on the reproduction rebuilds the same claims: its runs, their evals, the 6.3 study
    r = cli("report", out, "--out", tmp_path / "again")
    assert r.returncode == 0, r.stderr
    again = (tmp_path / "again" / "report.md").read_text()
    again = again.split("## Discussion claims (Section 6)")[1].split("\n## ")[0]
    assert again.count("| 6.") == claims.count("| 6.") and "unknown objects (Section 4.4)" in again
    for run, video in videos.items():
        if video.startswith("no video"):
            continue
        reader = iio.get_reader(out / video)
        assert reader.get_meta_data()["fps"] == 30 and reader.count_frames() == 30


def _check_summary(out, md):
    """The report opens with its summary: a row per capability and claim, each with a verdict and a
    link to a section of the report (in report.md and report.html), carrying the runs' numbers."""
    assert md.split("\n## ")[1].startswith("Summary\n")  # the first section
    screen = md.split("## Summary\n")[1].split("\n## ")[0]
    assert "\n| capability or claim | headline | verdict | section |\n|---|---|---|---|\n| " in screen
    rows = [line for line in screen.splitlines() if line.startswith("| ") and not line.startswith("| capability")]
    assert 10 <= len(rows) <= 40  # one screen, every capability
    heads = report.anchors(md.split("\n"))
    page = (out / "report.html").read_text()
    for line in rows:
        what, head, verdict, section = (c.strip() for c in line.strip("| ").split(" | "))
        assert verdict, line
        target = re.fullmatch(r"\[(.+)\]\(#(.+)\)", section)
        assert target and heads.get(target.group(1)) == target.group(2), line  # a heading of this report
        assert f'id="{target.group(2)}"' in page and f'<a href="#{target.group(2)}">' in page
    for title in ("gating-visual", "estimation-cart-history", "Scheme 2: the ladder of estimators",
                  "Discussion claims (Section 6)", "Integrated scheme (Section 7)",
                  "The Psi equations (eqns 12–17) against MuJoCo"):
        assert f"](#{report.anchor(title)}) |" in screen, title
    # its numbers are the runs': gating-visual's seeds that succeed, estimation-cart-history's gain
    s = json.loads((out / "gating-visual" / "summary.json").read_text())
    n_ok = sum(r["assessment"]["success"] for r in s["per_seed"] if "assessment" in r)
    row = next(line for line in rows if line.startswith("| Scheme 1, gating-visual "))
    assert f"| {n_ok}/2 seeds succeed" in row and ("| held (" in row) == (2 * n_ok >= 2)
    s = json.loads((out / "estimation-cart-history" / "summary.json").read_text())
    row = next(line for line in rows if line.startswith("| Scheme 2, estimation-cart-history: "))
    assert f"gain {table.fmt(table.row(s)['gain']['median'])}×" in row


def test_summary_links_to_headings_and_counts_repeats():
    md = ["# report", "", "## estimation-cart", "", "## Learned Ψ (Section 5)", "## estimation-cart", "",
          "## Where `manip reproduce` spent its time"]
    assert report.anchors(md) == {"report": "report", "estimation-cart": "estimation-cart",
                                  "Learned Ψ (Section 5)": "learned-ψ-section-5",
                                  "Where `manip reproduce` spent its time": "where-manip-reproduce-spent-its-time"}
    lines = report._summary([("a claim", "3/4 seeds", "held (3/4 seeds)", "Learned Ψ (Section 5)"),
                             ("no section", "1 | 2", "measured", "nowhere")], md)
    assert lines[0] == "## Summary" and lines[4:6] == ["| capability or claim | headline | verdict | section |",
                                                       "|---|---|---|---|"]
    assert "| a claim | 3/4 seeds | held (3/4 seeds) | [Learned Ψ (Section 5)](#learned-ψ-section-5) |" in lines
    assert "| no section | 1 / 2 | measured | nowhere |" in lines  # no heading: no link; a cell keeps the table
