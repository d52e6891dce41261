"""Video: short cart and arm clips come back from the MP4 with the expected frames, size and
fps; bad input raises InputError; offscreen EGL works whatever MUJOCO_GL was at import.

No speed is asserted here (render_benchmark is for that); MUJOCO_GL is set by manip.video.
"""
import os
import subprocess
import sys
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest

from manip import InputError
from manip.video import render_benchmark, write_video

DT = 0.002  # [s] sample period
NAMES = ["alpha", "beta", "gamma"]


def _cart_run(seconds=2.0):
    t = np.arange(round(seconds / DT)) * DT
    q = 3.0 * np.sin(2 * np.pi * 0.25 * t)[:, None]              # [m]
    qd = 3.0 * np.sin(2 * np.pi * 0.25 * t - 0.4)[:, None]
    obj = (t >= seconds / 2).astype(int)                         # alpha, then beta
    return q, qd, obj


def _arm_run(seconds=2.0):
    t = np.arange(round(seconds / DT)) * DT
    q = np.stack([1.5 * np.sin(2 * np.pi * 0.3 * t), 1.2 + 0.8 * np.sin(2 * np.pi * 0.5 * t)], axis=1)  # [rad]
    return q, q + 0.2, (t >= seconds / 2).astype(int) * 2       # alpha, then gamma


def _read(path):
    """(frames as an array, metadata) through imageio's ffmpeg plugin."""
    with imageio.get_reader(path, format="FFMPEG") as r:
        meta = r.get_meta_data()
        frames = np.stack(list(r.iter_data()))
    return frames, meta


def _changed_pixels(a, b, level=40):
    return int((np.abs(a.astype(int) - b.astype(int)).max(axis=2) > level).sum())


@pytest.mark.parametrize("model, run, size", [("cart", _cart_run, (640, 480)), ("arm", _arm_run, (320, 240))])
def test_clip_reads_back(tmp_path, model, run, size):
    q, qd, obj = run(2.0)
    captions = [f"g = {k / len(q):.2f}" for k in range(len(q))]
    out = tmp_path / f"{model}.mp4"
    res = write_video(model, out, q, qd, obj, NAMES, captions, fps=30, size=size, sample_dt=DT, progress=False)
    assert res["frames"] == 60 and res["fps"] == 30 and (res["width"], res["height"]) == size
    assert res["seconds"] == pytest.approx(2.0, abs=1 / 30) and res["render_fps"] > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]  # no temporary file left

    frames, meta = _read(out)
    assert abs(len(frames) - 2.0 * 30) <= 1
    assert frames.shape[1:] == (size[1], size[0], 3)
    assert meta["fps"] == pytest.approx(30) and tuple(meta["size"]) == size and meta["codec"] == "h264"
    assert _changed_pixels(frames[0], frames[len(frames) // 2]) > 200  # the plant moved
    assert frames[len(frames) // 2].mean() > 1  # not a black picture


def test_frame_count_follows_duration(tmp_path):
    """fps 30 at 2 ms samples: 16.7 samples a frame; 7 s must still be 210 frames, not 206."""
    q, qd, obj = _cart_run(7.0)
    res = write_video("cart", tmp_path / "c.mp4", q, qd, obj, NAMES, fps=30, size=(64, 48), progress=False)
    assert res["frames"] == 210 and res["seconds"] == pytest.approx(7.0)
    frames, _ = _read(tmp_path / "c.mp4")
    assert len(frames) == 210


@pytest.mark.parametrize("change, word", [
    ({"model": "crane"}, "crane"),
    ({"qpos": np.zeros((100, 2))}, "qpos"),
    ({"qpos_desired": np.zeros((99, 1))}, "qpos_desired"),
    ({"qpos": np.full((100, 1), np.nan)}, "non-finite"),
    ({"obj": np.full(100, 3)}, "obj"),
    ({"obj": np.zeros(100)}, "obj"),
    ({"object_names": []}, "object_names"),
    ({"captions": ["x"] * 5}, "captions"),
    ({"size": (641, 480)}, "size"),
    ({"size": (640,)}, "size"),
    ({"size": (8, 8)}, "size"),
    ({"fps": 0}, "fps"),
    ({"fps": 29.97}, "fps"),
    ({"fps": 1000}, "fps"),
    ({"sample_dt": -0.002}, "sample_dt"),
    ({"out": "clip.avi"}, "mp4"),
])
def test_bad_input(tmp_path, change, word):
    existing = tmp_path / "clip.mp4"
    existing.write_bytes(b"old")
    kw = dict(model="cart", out=existing, qpos=np.zeros((100, 1)), qpos_desired=np.zeros((100, 1)),
              obj=np.zeros(100, int), object_names=NAMES, progress=False)
    kw.update(change)
    if isinstance(kw["out"], str):
        kw["out"] = tmp_path / kw["out"]
    with pytest.raises(InputError, match=word):
        write_video(**kw)
    assert existing.read_bytes() == b"old" and len(list(tmp_path.iterdir())) == 1


def test_render_benchmark_positive():
    assert render_benchmark("cart", (160, 120), frames=5) > 0
    assert render_benchmark("arm", (160, 120), frames=5) > 0


def _python(code, **env):
    """Run ``code`` in a fresh interpreter with MUJOCO_GL unset (plus ``env``)."""
    e = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    e.update(env, PYTHONWARNINGS="ignore")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=e,
                          cwd=Path(__file__).resolve().parent.parent)


_CLIP = """
import numpy as np
from pathlib import Path
from manip.errors import InputError
from manip.video import write_video
try:
    r = write_video("arm", Path({out!r}), np.zeros((100, 2)), np.ones((100, 2)), np.zeros(100, int), ["a"],
                    size=(64, 48), progress=False)
    print("frames", r["frames"])
except InputError as e:
    print("InputError:", e)
"""


def test_egl_whatever_mujoco_gl_was_at_import(tmp_path):
    """mujoco reads MUJOCO_GL at `import mujoco`, before manip.video can set it: still EGL."""
    code = "import mujoco\n" + _CLIP.format(out=str(tmp_path / "a.mp4"))
    p = _python(code)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "frames 6", p.stdout + p.stderr


def test_no_egl_is_one_clear_line(tmp_path):
    """With no EGL vendor library (glvnd finds none), the error says what to install."""
    p = _python(_CLIP.format(out=str(tmp_path / "a.mp4")), __EGL_VENDOR_LIBRARY_FILENAMES="/nonexistent.json")
    assert p.returncode == 0, p.stderr
    if not p.stdout.startswith("InputError:"):
        pytest.skip("this libEGL ignores __EGL_VENDOR_LIBRARY_FILENAMES (not glvnd)")
    msg = p.stdout.strip()
    assert "\n" not in msg and "MUJOCO_GL=egl" in msg and "libegl1" in msg and "libgl1-mesa-dri" in msg
    assert not (tmp_path / "a.mp4").exists()
