"""Video: short cart and arm clips come back from the MP4 with the expected frames, size and
fps; bad input raises InputError; offscreen EGL works whatever MUJOCO_GL was at import.

No speed is asserted here (render_benchmark is for that); MUJOCO_GL is set by manip.show.video.
"""
import os
import subprocess
import sys
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest

from manip import InputError
from manip.show.video import render_benchmark, write_video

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
from manip.show.video import write_video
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


# ---- what a frame shows; side by side; a run's figures -----------------------------------------
def _tiny_scheme1_run(path):
    """One seed, 2 s of learning, 2 s of test: the run folder `manip render` reads."""
    import dataclasses

    from manip import scheme1

    cfg = dataclasses.replace(scheme1.EXPERIMENTS["gating-somatic"], seeds=1, sim_seconds=2.0, test_seconds=2.0,
                              trace_seconds=2.0)
    return scheme1.train(cfg, path, quiet=True)


def _tiny_scheme2_run(path):
    import dataclasses

    from manip import scheme2

    cfg = dataclasses.replace(scheme2.EXPERIMENTS["estimation-cart"], seeds=1, sim_seconds=2.0, test_holds=1,
                              test_hold=0.6)
    return scheme2.train(cfg, path, quiet=True)


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    return {"scheme1": _tiny_scheme1_run(base / "s1"), "scheme2": _tiny_scheme2_run(base / "s2")}


def _band_variance(frame):
    """Pixel variance [grey levels^2] of the scene band (top 60 %) and of the chart band (bottom 30 %)."""
    h = frame.shape[0]
    grey = frame.astype(float).mean(axis=2)
    return grey[: int(0.6 * h)].var(), grey[int(0.7 * h):].var()


@pytest.mark.parametrize("scheme", ["scheme1", "scheme2"])
def test_render_run_frame_shows_scene_and_chart(tiny_runs, tmp_path, scheme):
    from manip.show.render import render_run

    out, info = render_run(tiny_runs[scheme], tmp_path / "v.mp4", seconds=0.5, size=(480, 360), progress=False)
    frames, _ = _read(out)
    assert frames.shape[1:] == (360, 480, 3) and (info["width"], info["height"]) == (480, 360)
    scene_var, chart_var = _band_variance(frames[len(frames) // 2])
    assert scene_var > 50 and chart_var > 50  # floor grid, plant, chart lines and labels: not a uniform colour
    assert frames[len(frames) // 2].mean() > 128  # a light picture, not a black void


def test_every_test_object_gets_a_chart_label_colour(tiny_runs, tmp_path):
    """estimation-cart tests nine objects, one more than the palette has colours: the whole test
    phase renders (colours repeat)."""
    from manip.show.render import render_run

    out, info = render_run(tiny_runs["scheme2"], tmp_path / "all.mp4", fps=5, size=(320, 300), progress=False)
    assert info["frames"] == len(_read(out)[0]) >= 9 * 0.6 * 5


@pytest.mark.parametrize("scheme", ["scheme1", "scheme2"])
def test_side_by_side_is_twice_as_wide_and_both_halves_move(tiny_runs, tmp_path, scheme):
    from manip.show.render import render_run

    out, info = render_run(tiny_runs[scheme], tmp_path / "sbs.mp4", seconds=0.5, size=(320, 240), progress=False,
                           side_by_side=True)
    frames, meta = _read(out)
    assert tuple(meta["size"]) == (640, 240) and frames.shape[1:] == (240, 640, 3) and info["width"] == 640
    first, last = frames[0], frames[-1]
    assert _changed_pixels(first[:, :320], last[:, :320]) > 50  # the left half moves
    assert _changed_pixels(first[:, 320:], last[:, 320:]) > 50  # and the right half


def test_side_by_side_needs_what_it_compares(tiny_runs, tmp_path, cli):
    import shutil

    run = tmp_path / "eval-like"
    shutil.copytree(tiny_runs["scheme1"], run)
    (run / "trace_learn.npz").unlink()
    r = cli("render", run, "--side-by-side", "--quiet")
    assert r.returncode == 2 and "trace_learn.npz" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = cli("render", "--model", "cart", "--object", "alpha", "--side-by-side", "--quiet")
    assert r.returncode == 2 and "RUN" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def _has_unit(label: str) -> bool:
    return "[" in label and "]" in label.split("[", 1)[1]


@pytest.mark.parametrize("scheme", ["scheme1", "scheme2"])
def test_every_figure_axis_has_labels_with_units(tiny_runs, monkeypatch, scheme):
    """Walk the matplotlib figures before they are saved: every axes with data has an x and a y
    label with a unit in brackets (on itself or, for shared axes, on an axes sharing it)."""
    from manip.show import figures

    seen = []
    save = figures._save
    monkeypatch.setattr(figures, "_save", lambda fig, path, **kw: (seen.append((Path(path).name, fig)),
                                                                   save(fig, path, **kw)))
    figures.run_figures(tiny_runs[scheme])
    assert len(seen) >= 3
    for name, fig in seen:
        for ax in fig.axes:
            if not (ax.lines or ax.patches or ax.collections):
                continue
            xlabels = [a.get_xlabel() for a in ax.get_shared_x_axes().get_siblings(ax)]
            assert any(_has_unit(x) for x in xlabels), (name, xlabels)
            ylabels = [a.get_ylabel() for a in ax.get_shared_y_axes().get_siblings(ax)]
            assert any(_has_unit(y) for y in ylabels), (name, ylabels)


@pytest.mark.parametrize("model", ["cart", "arm"])
def test_scene_wrapper_names_everything_and_keeps_the_physics(model):
    """models/scenes/<model>_scene.xml: compiles, every element named, a units header, and the
    included model's bodies, joints and actuators unchanged (the scene adds geoms only)."""
    import mujoco

    from manip.physics.plant import load_spec
    from manip.show.video import scene_file

    path = scene_file(model)
    scene, plain = mujoco.MjModel.from_xml_path(str(path)), load_spec(model).compile()
    assert "Units: SI" in path.read_text()
    for kind, count in (("geom", scene.ngeom), ("body", scene.nbody), ("light", scene.nlight), ("camera", scene.ncam)):
        for i in range(1 if kind == "body" else 0, count):
            assert getattr(scene, kind)(i).name, f"{path.name}: unnamed {kind} {i}"
    assert (scene.nbody, scene.njnt, scene.nu) == (plain.nbody, plain.njnt, plain.nu)
    np.testing.assert_array_equal(scene.body_mass, plain.body_mass)
    np.testing.assert_array_equal(scene.dof_damping, plain.dof_damping)
    np.testing.assert_array_equal(scene.actuator_biasprm, plain.actuator_biasprm)
