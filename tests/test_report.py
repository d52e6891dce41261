"""`manip reproduce --quick`: every experiment, the eval, videos and the report, at tiny budgets."""
import json

import imageio.v2 as iio


def test_reproduce_quick_writes_report_with_every_table_and_videos(cli, tmp_path):
    out = tmp_path / "rep"
    r = cli("reproduce", "--quick", "--quiet", "--out", out)
    assert r.returncode == 0, r.stderr
    md = (out / "report.md").read_text()
    for title in ("## gating-somatic", "## gating-visual", "## gating-both", "## gating-somatic on unknown objects",
                  "## estimation-cart", "## estimation-arm", "## estimation-arm-learned",
                  "## The Psi equations (eqns 12–17) against MuJoCo"):
        assert title + "\n" in md, title
    assert md.count("| claim") >= 7 and "| psi32 | 17 |" in md
    assert "manip train gating-both --seeds 2 --seed 0 --sim-seconds 4" in md
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 10 and "<table>" in page
    # the report's numbers are the runs' numbers
    s = json.loads((out / "gating-visual" / "summary.json").read_text())
    n_ok = sum(r["assessment"]["success"] for r in s["per_seed"] if "assessment" in r)
    assert f"{n_ok}/2 seeds |" in md.split("## gating-both")[0].split("## gating-visual")[1]
    videos = json.loads((out / "reproduce.json").read_text())["videos"]
    assert len(videos) == 7
    for run, video in videos.items():
        if video.startswith("no video"):
            continue
        reader = iio.get_reader(video)
        assert reader.get_meta_data()["fps"] == 30 and reader.count_frames() == 60
