"""The environments under the clients RL users already have (test-only dependencies: README,
"Dependencies, and why"): Stable-Baselines3's check_env, make_vec_env (which asks every
environment for render_mode="rgb_array") and PPO on both ids, and gymnasium's RecordVideo
(through moviepy) writing an MP4 of an episode with switches, at render_fps."""
import warnings

import gymnasium
import imageio.v2 as imageio
import numpy as np
import pytest
import torch
from gymnasium.wrappers import RecordVideo
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.env_util import make_vec_env

import manip  # noqa: F401  registers the environments

IDS = {"arm": "manip/PayloadArm-v0", "cart": "manip/PayloadCart-v0"}
# SB3's two remarks on the spaces, conventions the environments do not follow on purpose: the action
# is a torque [N m] or force [N] in physical units, and the spaces are float64 like the plant
CONVENTIONS = ("symmetric and normalized Box action space", "action space has dtype float64")


@pytest.fixture
def one_thread():
    """torch on one thread while PPO trains (the suite runs a worker per core), restored after."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.mark.parametrize("model", ["arm", "cart"])
def test_sb3_check_env_reports_no_error(model):
    """SB3's check_env, render included: no error, and no remark but the two conventions."""
    env = gymnasium.make(IDS[model], render_mode="rgb_array", width=64, height=48, frame_skip=10)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=False)
    remarks = [str(w.message) for w in caught]
    assert remarks and all(any(c in r for c in CONVENTIONS) for r in remarks), remarks


@pytest.mark.parametrize("model", ["arm", "cart"])
def test_make_vec_env_and_ppo_train(model, one_thread, tmp_path, monkeypatch):
    """make_vec_env(ID, n_envs=4) makes rgb_array environments without a GL context, and PPO trains
    on them without one: 2048 steps, 20 episodes of 100 steps (2 s at frame_skip=10) recorded by
    SB3's Monitor, the policy's weights moved. The VecEnv's render() then tiles the 4 frames of
    640x480, the default size."""
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path))  # SB3's logger makes a folder; not in /tmp for each run
    venv = make_vec_env(IDS[model], n_envs=4, seed=0, env_kwargs=dict(frame_skip=10, episode_seconds=2.0, hold=0.5))
    assert venv.render_mode == "rgb_array"
    ppo = PPO("MlpPolicy", venv, n_steps=128, batch_size=128, n_epochs=2, seed=0, device="cpu")
    before = [p.detach().clone() for p in ppo.policy.parameters()]
    ppo.learn(2048)
    assert ppo.num_timesteps == 2048
    assert all(e.unwrapped._frames._scene is None for e in venv.envs)
    episodes = list(ppo.ep_info_buffer)
    assert len(episodes) == 20 and all(e["l"] == 100 and np.isfinite(e["r"]) and e["r"] < 0 for e in episodes)
    assert any(not torch.equal(a, p) for a, p in zip(before, ppo.policy.parameters()))
    image = venv.render()
    assert image.shape == (960, 1280, 3) and 100 < image.mean() < 250
    venv.close()


def test_record_video_writes_the_episode_at_render_fps(tmp_path):
    """RecordVideo on the arm with frame_skip=10: an MP4 at render_fps = 50 frames/s, one frame at the
    reset and one per step, of an episode with two switches; frames neither black nor blank, and the
    scene below the text moves from frame to frame."""
    env = gymnasium.make(IDS["arm"], render_mode="rgb_array", frame_skip=10, hold=0.4, episode_seconds=1.0,
                         width=240, height=180)
    assert env.metadata["render_fps"] == 50
    env = RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda e: e == 0, disable_logger=True)
    env.reset(seed=0)
    switches, done = 0, False
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(2))
        switches += info["switched"]
        done = terminated or truncated
    env.close()
    assert switches == 2  # at 0.4 and 0.8 s
    (video,) = (tmp_path / "videos").glob("*.mp4")
    with imageio.get_reader(video, format="FFMPEG") as reader:
        fps = reader.get_meta_data()["fps"]
        frames = np.array([f for f in reader]).astype(int)  # not list(): its length is inf
    assert fps == 50
    assert frames.shape == (51, 180, 240, 3)
    assert frames.mean() > 100 and frames.reshape(51, -1).std(axis=1).min() > 10
    scene = frames[:, 50:]  # below the time and the object's name
    moved = (np.abs(np.diff(scene, axis=0)).sum(axis=3) > 60).sum(axis=(1, 2))
    assert (moved > 20).sum() >= 40
