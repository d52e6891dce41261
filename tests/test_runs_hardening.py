"""Issue 13: SIGKILL at any moment, one writer per run folder, relocatable run folders,
unusable output places and files that are not what their names say, bad input that creates
nothing. Runs are tiny (2 seeds, 12 simulated seconds)."""
import errno
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from manip import cli
from manip.runs import folders

HERE = Path(__file__).parent
TRAIN = ["train", "gating-somatic", "--seeds", "2", "--sim-seconds", "10", "--set", "test_seconds=2",
         "--set", "checkpoint_every=2", "--set", "trace_seconds=2", "--quiet"]
# MANIP_TEST_KILL_AT points: "write:N" dies with the N-th atomic write's temporary file complete, before
# its rename; "after:N" just after the rename (the state of a kill anywhere until the next write: an
# epoch, the final figures). The tiny run writes config.json (1), seeds.json (2), then per checkpoint
# checkpoint.pt, metrics.npz, summary.json (3-17), then the last checkpoint, metrics, the two traces
# and the final summary (18-22), then its figures.
KILL_POINTS = ["write:1", "after:1", "after:2", "write:3", "after:3", "after:4", "after:5", "write:10", "after:16",
               "write:18", "after:18", "after:19", "write:21", "after:22"]


def one_line_error(stderr: str) -> bool:
    lines = stderr.strip().splitlines()
    return len(lines) == 1 and lines[0].startswith("manip: error: ") and "Traceback" not in stderr


def same_run(a: Path, b: Path) -> None:
    """Run folders a and b hold the same results bit for bit (wall times aside) and the same files."""
    assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir())
    sa, sb = json.loads((a / "summary.json").read_text()), json.loads((b / "summary.json").read_text())
    assert sa["status"] == sb["status"] == "complete"
    assert sa["per_seed"] == sb["per_seed"]
    for name in ("metrics.npz", "trace_learn.npz", "trace_test.npz"):
        with np.load(a / name) as x, np.load(b / name) as y:
            assert x.files == y.files
            for k in x.files:
                np.testing.assert_array_equal(x[k], y[k])
    ca, cb = (torch.load(p / "checkpoint.pt", weights_only=True) for p in (a, b))
    assert _equal(ca["sim"], cb["sim"]) and _equal(ca["recorder"], cb["recorder"])


def _equal(x, y) -> bool:
    """Checkpoint contents equal bit for bit (tensors, dicts of them, plain values)."""
    if isinstance(x, dict):
        return isinstance(y, dict) and x.keys() == y.keys() and all(_equal(x[k], y[k]) for k in x)
    if isinstance(x, torch.Tensor):
        return isinstance(y, torch.Tensor) and torch.equal(x, y)
    return x == y


@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    """The reference run and one killed-then-resumed run per kill point (tests/kill_harness.py)."""
    folder = tmp_path_factory.mktemp("kill")
    r = subprocess.run([sys.executable, "-W", "ignore", HERE / "kill_harness.py", folder, *KILL_POINTS],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    trials = [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")]
    return trials[0], trials[1:]


def test_sigkill_at_any_write_resumes_exactly_or_refuses(killed):
    ref, trials = killed
    assert ref["killed"] == 0 and ref["writes"] >= 22
    assert [t["spec"] for t in trials] == KILL_POINTS
    resumed = refused = 0
    for t in trials:
        run = Path(t["run"])
        assert t["killed"] == -signal.SIGKILL, t
        if t["resumed"] == 0:
            same_run(Path(ref["run"]), run)
            resumed += 1
        else:  # only a run killed before its first checkpoint may be refused, and in one line
            assert t["resumed"] == 2 and one_line_error(t["stderr"]), t
            assert not (run / "checkpoint.pt").exists()
            assert "no checkpoint.pt" in t["stderr"] or "config.json: not found" in t["stderr"], t
            refused += 1
    assert refused == 4 and resumed == len(KILL_POINTS) - 4  # killed before the first checkpoint.pt: refused


def test_killed_run_shows_running_and_the_lock_is_free(killed):
    """What a kill leaves: summary.json says "running" (the last checkpoint's), no lock is held."""
    folder = Path(killed[0]["run"]).parent / "fresh"
    env = dict(os.environ, MANIP_TEST_KILL_AT="after:5", PYTHONWARNINGS="ignore")
    r = subprocess.run([sys.executable, "-m", "manip", *TRAIN, "--out", folder], env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == -signal.SIGKILL
    assert json.loads((folder / "summary.json").read_text())["status"] == "running"
    with folders.lock(folder):  # a killed holder leaves no stuck lock
        pass


def test_sigkill_at_a_random_moment(tmp_path, killed):
    """A real `python -m manip train` killed by another process at a random time (seeded)."""
    run = tmp_path / "run"
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    p = subprocess.Popen([sys.executable, "-m", "manip", *TRAIN, "--out", run], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(random.Random(13).uniform(2.0, 6.0))
    p.kill()
    p.wait()
    r = subprocess.run([sys.executable, "-m", "manip", "train", "--resume", run, "--quiet"], env=env,
                       capture_output=True, text=True, timeout=300)
    if r.returncode == 0:
        same_run(Path(killed[0]["run"]), run)
    else:  # killed before the first checkpoint, or before the run folder was made (the imports take seconds)
        assert r.returncode == 2 and one_line_error(r.stderr) and \
            ("no checkpoint.pt" in r.stderr or ("not a folder" in r.stderr and not run.exists())), r.stderr


def test_one_writer_per_run_folder(killed, tmp_path, cli):
    run = tmp_path / "run"
    shutil.copytree(killed[0]["run"], run)
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time; from manip.runs import folders\n"
                               "with folders.lock(sys.argv[1]):\n print('held', flush=True); time.sleep(60)", run],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        for args in (["train", "--resume", run], ["eval", run, "--test-seconds", "1"]):
            r = cli(*args, "--quiet")
            assert r.returncode == 2 and one_line_error(r.stderr) and "another process" in r.stderr, r.stderr
            assert f"pid {holder.pid}" in r.stderr
        assert not (run / "eval-unknown").exists()
    finally:
        holder.kill()
        holder.wait()
    r = cli("eval", run, "--test-seconds", "1", "--quiet")  # the killed holder's lock is gone
    assert r.returncode == 0, r.stderr


def _text_files(folder: Path):
    for p in folder.rglob("*"):
        if p.is_file() and p.suffix in (".json", ".md", ".html", ".txt", ".csv"):
            yield p


def test_moved_run_folder_and_report_work(killed, tmp_path, cli):
    """Train, eval and report in one place; copy all to another; nothing names the old place and
    eval, report, plot, render and --resume work there."""
    old = tmp_path / "old"
    old.mkdir()
    shutil.copytree(killed[0]["run"], old / "run")
    assert cli("eval", old / "run", "--test-seconds", "1", "--quiet").returncode == 0
    assert cli("report", old / "run", old / "run" / "eval-unknown", "--out", old / "report").returncode == 0
    new = tmp_path / "elsewhere" / "new"
    shutil.copytree(old, new)
    shutil.rmtree(old)
    texts = list(_text_files(new))
    assert len(texts) >= 7
    for p in texts:
        assert str(old) not in p.read_text(errors="replace"), p
    md = (new / "report" / "report.md").read_text()
    links = [line[line.index("](") + 2:-1] for line in md.splitlines() if line.startswith("![")]
    assert len(links) >= 7 and all((new / "report" / link).is_file() for link in links)
    assert "manip eval ../run --objects unknown" in md
    assert cli("eval", new / "run", "--test-seconds", "1", "--out", new / "eval2", "--quiet").returncode == 0
    assert json.loads((new / "eval2" / "config.json").read_text())["trained_run"] == "../run"
    r = cli("report", new / "run", new / "eval2", "--out", new / "report2")
    assert r.returncode == 0, r.stderr
    assert "manip eval ../run --objects unknown" in (new / "report2" / "report.md").read_text()
    assert cli("plot", new / "run").returncode == 0
    r = cli("render", new / "run", "--seconds", "0.5", "--size", "64x48", "--quiet")
    assert r.returncode == 0 and (new / "run" / "test.mp4").stat().st_size > 0, r.stderr
    before = json.loads((new / "run" / "summary.json").read_text())["per_seed"]
    assert cli("train", "--resume", new / "run", "--quiet").returncode == 0
    assert json.loads((new / "run" / "summary.json").read_text())["per_seed"] == before


def _main(argv, capsys):
    """cli.main in this process: (exit code, stderr)."""
    code = cli.main([str(a) for a in argv])
    return code, capsys.readouterr().err


def test_out_of_space_keeps_the_last_good_file(tmp_path, monkeypatch):
    path = tmp_path / "summary.json"
    folders.write_json(path, {"v": 1})

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(folders.os, "fsync", full)
    with pytest.raises(folders.InputError, match="No space left on device"):
        folders.write_json(path, {"v": 2})
    assert json.loads(path.read_text()) == {"v": 1} and [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_out_of_space_in_a_run_is_one_line_and_resumable(tmp_path, monkeypatch, capsys):
    """The disk fills up at the 3rd checkpoint: one line, exit 2; once there is space, --resume
    finishes the run."""
    real, count = os.fsync, [0]

    def fills_up(fd):
        count[0] += 1
        if count[0] == 9:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd)
    monkeypatch.setattr(folders.os, "fsync", fills_up)
    code, err = _main([*TRAIN, "--out", tmp_path / "run"], capsys)
    assert code == 2 and one_line_error(err) and "No space left on device" in err
    assert not [p for p in (tmp_path / "run").iterdir() if p.name.endswith(folders.TEMP_SUFFIX)]
    monkeypatch.setattr(folders.os, "fsync", real)
    code, err = _main(["train", "--resume", tmp_path / "run", "--quiet"], capsys)
    assert code == 0, err


@pytest.mark.parametrize("failure", [errno.EROFS, errno.EACCES])
def test_unwritable_output_folder_creates_nothing(tmp_path, monkeypatch, capsys, failure):
    """A read-only file system or a folder we may not write in (simulated: tests run as root)."""
    def refuse(*a, **k):
        raise OSError(failure, os.strerror(failure))
    monkeypatch.setattr(folders.os, "access", lambda *a: False)
    code, err = _main([*TRAIN, "--out", tmp_path / "ro" / "run"], capsys)
    assert code == 2 and one_line_error(err) and "cannot write in" in err
    monkeypatch.setattr(folders.os, "access", lambda *a: True)
    monkeypatch.setattr(Path, "mkdir", refuse)
    code, err = _main([*TRAIN, "--out", tmp_path / "ro" / "run"], capsys)
    assert code == 2 and one_line_error(err) and os.strerror(failure) in err
    assert list(tmp_path.iterdir()) == []


def _damaged(killed, tmp_path, name, content: bytes):
    run = tmp_path / "run"
    shutil.copytree(killed[0]["run"], run)
    (run / name).write_bytes(content)
    return run


@pytest.mark.parametrize("name,content,commands", [
    ("checkpoint.pt", b"this is text, not a checkpoint\n", ("resume", "eval")),
    ("checkpoint.pt", b"", ("resume", "eval")),
    ("config.json", (HERE.parent / "README.md").read_bytes()[:300], ("resume", "eval", "plot", "report", "render")),
    ("config.json", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", ("resume", "eval", "plot", "report", "render")),
    ("config.json", b"[1, 2, 3]", ("resume", "eval", "plot", "report", "render")),
    ("summary.json", b'{"status": "complete"}', ("eval", "plot", "report", "render")),
    ("seeds.json", b'{"root_seed": 1, "members": []}', ("resume",)),
])
def test_files_that_are_not_what_their_name_says(killed, tmp_path, capsys, name, content, commands):
    run = _damaged(killed, tmp_path, name, content)
    before = sorted(p.name for p in run.iterdir())
    argv = {"resume": ["train", "--resume", run, "--quiet"], "eval": ["eval", run, "--quiet"], "plot": ["plot", run],
            "report": ["report", run, "--out", tmp_path / "report"],
            "render": ["render", run, "--out", tmp_path / "v.mp4", "--quiet"]}
    for c in commands:
        code, err = _main(argv[c], capsys)
        assert code == 2 and one_line_error(err) and name in err, (c, err)
        assert sorted(p.name for p in run.iterdir()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def _tree(folder: Path) -> set:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


# Bad input to every command that writes: exit 2, one line, nothing created anywhere.
BAD = [
    [*TRAIN, "--object", "a$b=1,2,3"], [*TRAIN, "--object", "alpha=1,2,1e999"], [*TRAIN, "--object", " =1,2,3"],
    [*TRAIN, "--object", "alpha", "--object", "alpha"], [*TRAIN, "--set", "threads=-1"],
    [*TRAIN, "--set", "epoch=nan"], [*TRAIN, "--set", "sigma"], [*TRAIN, "--set", "hidden=1.5"],
    [*TRAIN, "--set", "objects=alpha"], [*TRAIN, "--set", "gate_input=eyes"], [*TRAIN, "--seeds", "0"],
    [*TRAIN, "--sim-seconds", "inf"], [*TRAIN, "--seed", "-3"], ["train", "estimation-cart", "--set", "kp=1,2"],
    ["train", "estimation-cart", "--set", "sensor_noise=loud"], ["train", "estimation-arm", "--set", "M_range=5,1"],
    ["train", "gating-visual", "--object", "alpha", "--object", "beta", "--object", "gamma", "--object", "alpha'",
     "--object", "beta'", "--object", "gamma'", "--object", "x=1,1,1", "--object", "y=1,1,1", "--object", "z=1,1,1",
     "--object", "w=1,1,1"],
    ["train", "--resume", "nowhere"], ["train", "--resume", "."], ["train", "frobnicate"],
    ["eval", "nowhere"], ["eval", "."], ["plot", "nowhere"], ["report", "nowhere", "--out", "rep"],
    ["report", ".", "--out", "rep"], ["render", "nowhere", "--out", "v.mp4"],
    ["render", "--model", "cart", "--object", "alpha", "--size", "641x480", "--out", "v.mp4"],
    ["render", "--model", "cart", "--object", "alpha", "--size", "0x0", "--out", "v.mp4"],
    ["render", "--model", "tank", "--object", "alpha", "--out", "v.mp4"],
    ["simulate", "--object", "alpha", "--seconds", "1e999", "--out", "sim"],
    ["simulate", "--object", "alpha=1,2,3,4", "--out", "sim"], ["simulate", "--object", "", "--out", "sim"],
]


@pytest.mark.parametrize("argv", BAD, ids=[" ".join(a[:2] + a[-2:]) for a in BAD])
def test_bad_input_creates_nothing(tmp_path, monkeypatch, capsys, argv):
    monkeypatch.chdir(tmp_path)
    code, err = _main(argv, capsys)
    assert code == 2 and one_line_error(err), err
    assert _tree(tmp_path) == set()


def test_bad_input_in_a_real_process(tmp_path, cli):
    """The same, through `python -m manip`: no traceback reaches stderr."""
    for argv in ([*TRAIN, "--object", "a$b=1,2,3", "--out", "run"], ["report", "nowhere", "--out", "rep"]):
        r = cli(*argv, cwd=tmp_path)
        assert r.returncode == 2 and one_line_error(r.stderr), r.stderr
    assert _tree(tmp_path) == set()
