"""`manip reproduce --quick`: every experiment, the eval, videos and the report, at tiny budgets."""
import json
import re

import imageio.v2 as iio
import pytest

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
    assert all(f"manip eval integrated-arm --{case}\n" in md for case in scheme2.SECTION_7_TESTS)  # its flags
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
    hard = {f"integrated-{m}/eval-{case}" for m in ("arm", "cart") for case in scheme2.SECTION_7_TESTS}
    assert set(record["wall_seconds_per_run"]) == {*names, *(f"{e}/eval-unknown" for e in reproduce.EVALUATED),
                                                   *hard, "objects-experts", "noise", "report", "videos"}
    assert all(v > 0 for v in record["wall_seconds_per_run"].values())
    # side by side, one run per core: each run within the whole, and the cores' time at most all of it
    assert max(record["wall_seconds_per_run"].values()) <= record["wall_seconds"]
    assert sum(record["wall_seconds_per_run"].values()) <= record["cores"] * record["wall_seconds"]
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


# ---------------------------------------------- the information limit and objects with shape in the report

def _tiny(root, name, experiment, *sets):
    """A tiny scheme-2 run (1 seed, 2 s of learning, one hold per object, realistic sensing) into root/name."""
    from manip.study.experiments import configure

    cfg, scheme = configure(experiment, ["test_holds=1", "sensor_noise=realistic", *sets], 1, 0, 2.0)
    return scheme.train(cfg, root / name, quiet=True)


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny")
    return {"oe": _tiny(root, "oe", "estimation-arm", "estimator=output-error"),
            "rigid-ls": _tiny(root, "rigid-ls", "estimation-arm-rigid"),
            "rigid": _tiny(root, "rigid", "estimation-arm-rigid-history"),
            "point": _tiny(root, "point", "estimation-arm-history")}


def _section(md, title):
    return md.split(f"## {title}\n")[1].split("\n## ")[0]


def _summary_row(md, start):
    return next(line for line in md.split("## Summary\n")[1].split("\n## ")[0].splitlines() if line.startswith(start))


def test_the_ladder_gives_each_noisy_run_its_efficiency_against_the_bound(tiny_runs, tmp_path):
    md = report.build([tiny_runs["oe"], tiny_runs["rigid-ls"]], tmp_path / "rep", verify_states=20)[0].read_text()
    ladder = _section(md, report.LADDER_TITLE)
    s = json.loads((tiny_runs["oe"] / "summary.json").read_text())
    r = table.row(s)
    assert "efficiency" in r
    cell = ", ".join(f"{p} {table.fmt(r['efficiency']['0.25'][p]['pooled'])} / "
                     f"{table.fmt(r['efficiency']['0.5'][p]['pooled'])}" for p in "MBK")
    row = next(line for line in ladder.splitlines() if line.startswith("| output-error |"))
    assert "efficiency at 0.25 / 0.5 s |" in ladder and row.endswith(f"| {cell} |")
    # per object, one column per run with a bound; objects with shape in their own table, cx, cy in mm
    o = next(iter(r["per_object"]))
    per = " / ".join(table.fmt(r["efficiency"]["0.5"][p]["objects"][o]) for p in "MBK")
    assert f"\n| {o} | {per} |" in ladder
    shaped = ladder.split("### arm, objects with shape, sensor noise realistic")[1].split("\n### ")[0]
    assert "| I at 0.1 / 0.25 / 0.5 s | cx at 0.1 / 0.25 / 0.5 s | cy at 0.1 / 0.25 / 0.5 s |" in shaped
    assert " mm / " in shaped and "\n| alpha-a | " in shaped
    # the summary: the output-error rung's efficiency at 0.5 s, judged against issue 30's target
    row = _summary_row(md, "| Information limit: output-error's efficiency ratio at 0.5 s")
    eff = {p: r["efficiency"]["0.5"][p]["pooled"] for p in "MBK"}
    assert "arm, realistic: " + " / ".join(f"{p} {table.fmt(v)}" for p, v in eff.items()) in row
    met = all(v is not None and v <= 2 for v in eff.values())
    assert f"| {int(met)} of 1 of issue 30's targets met" in row
    assert "## Section 6.3: objects with shape" not in md  # no history run: no section


def test_section_6_3_sets_objects_with_shape_beside_point_masses(tiny_runs, tmp_path):
    md = report.build([tiny_runs["rigid"], tiny_runs["point"]], tmp_path / "rep", verify_states=20)[0].read_text()
    sec = _section(md, report.SHAPE_TITLE)
    assert f'"{report.SHAPE_SENTENCE}"' in sec and "### Sensing realistic" in sec
    shape, point = (json.loads((tiny_runs[k] / "summary.json").read_text()) for k in ("rigid", "point"))
    # the errors and bounds at 0.5 and 1 s are the pooled per-object medians; the point masses' on the same M, B, K
    err, bnd = report._pooled(shape, "error_vs_time", "0.5"), report._pooled(shape, "bound_vs_time", "1")
    rows = {line.split(" | ")[0][2:]: line.split(" | ")[1:] for line in sec.splitlines() if line.startswith("| ")}
    assert rows["cx"][0] == f"{1e3 * err['cx']:.2g} mm" and rows["M"][0] == table.fmt(err["M"], True)
    assert rows["M"][6] == table.fmt(bnd["M"], True)
    assert rows["I"][1] == rows["I"][3] == "—"  # a point mass has no inertia of its own
    same = {n for n, o in point["objects"].items() if (o["M"], o["B"], o["K"]) in
            {(x["M"], x["B"], x["K"]) for x in shape["objects"].values()}}
    assert same and "light" not in same
    assert rows["K"][1] == table.fmt(report._pooled(point, "error_vs_time", "0.5", same)["K"], True)
    # the verdict follows the numbers: recognised later (or never) with shape than as point masses: holds
    rec = [table.quartiles([v["recognition_time"] for o, v in table.per_object(s).items() if objs is None or o in objs])
           ["median"] for s, objs in ((shape, None), (point, same))]
    verdict = ("not judged" if rec == [None, None] else "holds" if rec[0] is None or (rec[1] is not None and
               rec[0] > rec[1]) else "does not hold")
    assert f"Verdict: {verdict} under sensing realistic: recognition " in sec
    row = _summary_row(md, f"| {report.SHAPE_TITLE}, sensing realistic: ")
    assert f"| {verdict} | [{report.SHAPE_TITLE}](#{report.anchor(report.SHAPE_TITLE)}) |" in row
    # a run missing: the section says which one to make
    alone = report.build([tiny_runs["rigid"]], tmp_path / "alone", verify_states=20)[0].read_text()
    want = "make `manip train estimation-arm-history --set sensor_noise=realistic`"
    assert want in _section(alone, report.SHAPE_TITLE)
    alone = report.build([tiny_runs["point"]], tmp_path / "alone2", verify_states=20)[0].read_text()
    assert "make `manip train estimation-arm-rigid-history`" in _section(alone, report.SHAPE_TITLE)
