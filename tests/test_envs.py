"""The Gymnasium environments (manip.envs): gymnasium's own checker, the episode against `manip
simulate`, the native vector environment against gymnasium's SyncVectorEnv, switches and their
info, schedules, contexts, the sensing model, and the PD-policy example."""
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import manip  # noqa: F401  registers the environments
from manip.errors import InputError
from manip.physics import sensors
from manip.physics.payloads import named_object
from manip.runs.simulate import SimulateConfig, feedback_rollout
from manip.show.palette import object_colour

IDS = {"arm": "manip/PayloadArm-v0", "cart": "manip/PayloadCart-v0"}


@pytest.mark.parametrize("model", ["arm", "cart"])
def test_env_checker_passes(model):
    env = gymnasium.make(IDS[model], sensor_noise="realistic")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    # the one remark: our action space is in physical units [N m or N], not normalised to [-1, 1]
    assert [str(w.message) for w in caught if "normalized space" not in str(w.message)] == []


@pytest.mark.parametrize("model", ["arm", "cart"])
def test_fixed_schedule_episode_is_manip_simulate(model):
    """The same objects in order, 1 s each, the same seed, zero action with the feedback on:
    the episode's trajectory is manip simulate's (to 1e-12; in fact bit for bit)."""
    objs = tuple(named_object(n) for n in ("alpha", "beta", "gamma"))
    sig = feedback_rollout(SimulateConfig(model=model, objects=objs, seconds=3.0, seed=7))
    env = gymnasium.make(IDS[model], objects=objs, schedule="fixed", hold=1.0, episode_seconds=3.0)
    obs, info = env.reset(seed=7)
    nd = len(obs) // 3
    rows, desired, command, payloads = [obs], [info["desired"]], [], [info["payload"]]
    truncated = False
    for _ in range(len(sig.t)):
        obs, _, terminated, truncated, info = env.step(np.zeros(nd))
        rows.append(obs)
        desired.append(info["desired"])
        command.append(info["command"])
        payloads.append(info["payload"])
    assert truncated and not terminated
    rows = np.array(rows)
    pos, vel, acc = rows[:-1, :nd], rows[:-1, nd:2 * nd], rows[1:, 2 * nd:]
    for ours, theirs in ((pos, sig.actual[..., 2]), (vel, sig.actual[..., 1]), (acc, sig.actual[..., 0]),
                         (np.array(desired[:-1]), sig.desired), (np.array(command), sig.u_fb)):
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12)
    held = [(p["M"], p["B"], p["K"]) for p in payloads[:-1]]  # the payload each step acted on
    assert held == [objs[i].params for i in sig.obj]


def _flat(d, pre=""):
    out = {}
    for k, v in d.items():
        out.update(_flat(v, f"{pre}{k}.") if isinstance(v, dict) else {pre + k: v})
    return out


def _assert_same_returns(a, b, k):
    """Two vector environments' reset or step returns equal bit for bit, info and dtypes included."""
    for x, y in zip(a[:-1], b[:-1]):
        np.testing.assert_array_equal(x, y)
    fa, fb = _flat(a[-1]), _flat(b[-1])
    assert fa.keys() == fb.keys()
    for key in fa:
        assert fa[key].dtype == fb[key].dtype and np.array_equal(fa[key], fb[key]), (k, key)


def test_vector_env_is_sync_vector_env_bit_for_bit():
    """Native vector (N copies in one MjModel) against gymnasium's SyncVectorEnv over N single
    environments: observations, rewards, ends and infos equal, through switches, autoresets (which
    take the make_vec settings again) and partial resets, after a reset with options and with
    options of their own."""
    kw = dict(sensor_noise="realistic", hold=0.1, episode_seconds=0.3)
    native = gymnasium.make_vec(IDS["arm"], 3, vectorization_mode="vector_entry_point", **kw)
    sync = gymnasium.make_vec(IDS["arm"], 3, vectorization_mode="sync", **kw)
    assert native.metadata["autoreset_mode"] == sync.metadata["autoreset_mode"]
    rng = np.random.default_rng(0)
    ends = 0
    first = {"hold": 0.06, "sensor_noise": "encoder", "episode_seconds": 0.2}  # this episode only; then kw again
    for a, b in ((native.reset(seed=11, options=dict(first)), sync.reset(seed=11, options=dict(first))),):
        np.testing.assert_array_equal(a[0], b[0])
    partial = {200: (np.array([False, True, False]), {}),  # unseeded: from its own np_random; the make_vec settings
               300: (np.array([True, False, True]), {"hold": 0.2, "schedule": "fixed", "feedback": False})}
    for k in range(500):
        if k in partial:
            mask, opts = partial[k]
            a, b = (env.reset(options={"reset_mask": mask.copy(), **opts}) for env in (native, sync))
        else:
            act = rng.normal(0, 2, (3, 2))
            a, b = native.step(act), sync.step(act)
            ends += int(a[3].sum())
        _assert_same_returns(a, b, k)
    assert ends >= 6  # every member was truncated and reset at least twice


@pytest.mark.parametrize("bad", [np.nan, 1e7])
def test_refused_command_step_returns_its_own_values(bad):
    """A command out of bounds (a NaN action, or |u| >= 1e6) is refused and ends the episode; that
    step returns its own values: the measured q, q' of the state the plant stayed at, q'' = 0, the
    reward of that state, a NaN command; terminated, not truncated."""
    env = gymnasium.make(IDS["arm"], sensor_noise="realistic")
    env.reset(seed=2)
    for _ in range(30):
        obs, _, _, _, info = env.step(np.full(2, 0.5))
    q = env.unwrapped._ep.plant.qpos[0].copy()
    obs2, reward, terminated, truncated, info2 = env.step(np.array([bad, 0.0]))
    assert terminated and not truncated
    np.testing.assert_array_equal(obs2[:4], obs[:4])  # the plant did not step: the same measured state
    assert np.all(obs2[4:] == 0.0) and np.all(obs[4:] != 0.0)
    assert reward == -np.sum((info["desired"][:, 2] - q) ** 2)
    assert np.all(np.isnan(info2["command"])) and np.all(np.isfinite(info["command"]))
    assert env.observation_space.contains(obs2)


def test_switches_and_info():
    """A switch every hold: info says so at the step the new payload takes over, time since the
    switch restarts at 0, the payload is the plant's own (set through Plant.set_payloads), and
    a random schedule never repeats the object before."""
    env = gymnasium.make(IDS["arm"], hold=0.05, episode_seconds=1.0)
    obs, info = env.reset(seed=3)
    plant = env.unwrapped._ep.plant
    T = 25
    objects, k = [info["object"]], 0
    while True:
        obs, _, terminated, truncated, info = env.step(np.zeros(2))
        k += 1
        assert info["switched"] == (k % T == 0)  # at the last step too: the next hold has begun
        assert info["time_since_switch"] == pytest.approx((k % T) * 0.002 if k >= T else k * 0.002)
        np.testing.assert_array_equal(plant.payloads()[0], [info["payload"][p] for p in "MBK"])
        if info["switched"]:
            objects.append(info["object"])
            assert info["hold"] == len(objects) - 1
            assert env.unwrapped.objects[info["object"]].params == tuple(info["payload"].values())
        if terminated or truncated:
            break
    assert k == 500 and len(objects) == 21  # 20 holds and the one begun at the end
    assert all(a != b for a, b in zip(objects, objects[1:]))
    assert len(set(objects)) > 3


def test_schedules_ranges_and_context():
    env = gymnasium.make(IDS["cart"], hold=0.02, episode_seconds=0.2, schedule="fixed", objects="fig6")
    _, info = env.reset(seed=0)
    seen = [info["object"]]
    for _ in range(99):
        _, _, _, _, info = env.step(np.zeros(1))
        seen.append(info["object"])
    assert seen[::10] == [0, 1, 2, 0, 1, 2, 0, 1, 2, 0]
    _, info = env.reset(seed=0, options={"schedule": "none"})  # options hold for that episode only
    assert {env.step(np.zeros(1))[4]["object"] for _ in range(99)} == {0}
    _, info = env.reset(seed=0, options={"ranges": ((2.0, 3.0), (1.0, 1.5), (0.0, 0.5))})
    drawn = [tuple(info["payload"].values())]
    for _ in range(99):
        info = env.step(np.zeros(1))[4]
        if info["switched"]:
            drawn.append(tuple(info["payload"].values()))
    assert len(drawn) == 10 and len(set(drawn)) == 10
    assert all(2 <= m <= 3 and 1 <= b <= 1.5 and 0 <= k <= 0.5 for m, b, k in drawn)
    feats = env.unwrapped.get_context_features()
    assert set(feats) == {"M", "B", "K"} and all(f.lower <= f.default_value <= f.upper for f in feats.values())
    ctx = env.unwrapped.sample_context()
    _, info = env.reset(seed=1, options={"context": ctx})
    assert tuple(info["payload"].values()) == (ctx["M"], ctx["B"], ctx["K"]) and info["object"] == -1
    assert not any(env.step(np.zeros(1))[4]["switched"] for _ in range(99))
    _, info = env.reset(options={"context": {"M": 2.5}})
    assert info["payload"] == {"M": 2.5, "B": feats["B"].default_value, "K": feats["K"].default_value}
    for bad in ({"context": {"M": 99.0}}, {"context": {"Q": 1.0}}, {"schedule": "sometimes"}, {"hold": -1.0},
                {"sensor_noise": "loud"}, {"model": "arm"}, {"colour": 1}):
        with pytest.raises(InputError):
            env.reset(options=bad)
    with pytest.raises(InputError):
        env.step(np.zeros(3))


@pytest.mark.parametrize("setting", ["realistic", "encoder"])
def test_observation_is_what_the_sensors_measure(setting):
    """realistic: white noise of the preset's std on the true q, q' (the plant stays exact);
    encoder: q on the encoder's count, q' derived (zero at the reset, as the controller's filter)."""
    env = gymnasium.make(IDS["arm"], sensor_noise=setting, episode_seconds=2.0)
    obs, _ = env.reset(seed=5)
    plant = env.unwrapped._ep.plant
    err = [obs[:4] - np.concatenate([plant.qpos[0], plant.qvel[0]])]
    spec = sensors.parse(setting, "arm")
    if setting == "encoder":
        assert obs[2] == obs[3] == 0.0
    for _ in range(999):
        obs = env.step(np.zeros(2))[0]
        err.append(obs[:4] - np.concatenate([plant.qpos[0], plant.qvel[0]]))
        if setting == "encoder":
            np.testing.assert_allclose(obs[:2] / spec.count, np.rint(obs[:2] / spec.count), atol=1e-6)
    err = np.array(err)
    if setting == "realistic":
        np.testing.assert_allclose(err[:, :2].std(axis=0), spec.std[0], rtol=0.1)
        np.testing.assert_allclose(err[:, 2:].std(axis=0), spec.std[1], rtol=0.1)
    else:
        assert np.abs(err[:, :2]).max() <= spec.count / 2 + 1e-12


def test_same_seed_same_episode_and_pd_example(example):
    """The PD-policy example with the built-in gains is the built-in feedback, bit for bit, under
    noise too; another seed is another episode."""
    pd = example("pd_rollout")
    a, holds = pd.rollout("arm", "realistic", seed=4, seconds=1.6)
    b, _ = pd.rollout("arm", "realistic", seed=4, seconds=1.6, policy=False)
    c, _ = pd.rollout("arm", "realistic", seed=5, seconds=1.6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert [h for h, _, _ in holds] == [0, 1] and all(r > 0 for _, _, r in holds)
    stiff, _ = pd.rollout("arm", "off", seed=4, seconds=1.6, gain=4.0)
    soft, _ = pd.rollout("arm", "off", seed=4, seconds=1.6, gain=1.0)
    assert stiff.sum() > soft.sum()  # stiffer feedback tracks better: a larger (less negative) return



def _held(env1, action, skip):
    """One step of frame_skip=skip made from a frame_skip=1 environment: the action held for skip
    plant steps or until the episode ends, the rewards summed in order, switched if any plant step
    switched. Returns (obs, reward, terminated, truncated, info), plant steps taken."""
    total, switched = 0.0, False
    for i in range(skip):
        obs, r, terminated, truncated, info = env1.step(action)
        total = r if i == 0 else total + r
        switched |= info["switched"]
        if terminated or truncated:
            break
    return (obs, total, terminated, truncated, {**info, "switched": switched}), i + 1


def _assert_same_step(a, b):
    """Two steps' (obs, reward, terminated, truncated, info) equal bit for bit."""
    for x, y in zip(a[:4], b[:4]):
        np.testing.assert_array_equal(x, y)
    fa, fb = _flat(a[4]), _flat(b[4])
    assert fa.keys() == fb.keys()
    for key in fa:
        np.testing.assert_array_equal(fa[key], fb[key], err_msg=key)


def test_frame_skip_holds_the_action_for_its_plant_steps():
    """frame_skip=7 against frame_skip=1 with each action held for 7 steps, bit for bit under noise:
    observation and info after the last plant step, reward the sum, switched if a hold ended at any
    plant step and time_since_switch from that plant step (holds of 25 plant steps end inside the
    skips); the episode's 250 plant steps end inside the 36th step, which holds its action for 5."""
    kw = dict(sensor_noise="realistic", hold=0.05, episode_seconds=0.5)
    env1 = gymnasium.make(IDS["arm"], **kw)
    env7 = gymnasium.make(IDS["arm"], frame_skip=7, **kw)
    assert env7.unwrapped.dt == 7 * env1.unwrapped.dt and env7.metadata["render_fps"] == 500 / 7
    (o7, i7), (o1, i1) = env7.reset(seed=9), env1.reset(seed=9)
    _assert_same_step((o7, 0, 0, 0, i7), (o1, 0, 0, 0, i1))
    rng = np.random.default_rng(1)
    k, taken, inside = 0, [], 0
    while True:
        action = rng.normal(0, 3, 2)
        ours = env7.step(action)
        theirs, n = _held(env1, action, 7)
        _assert_same_step(ours, theirs)
        k += n
        taken.append(n)
        info = ours[4]
        assert info["switched"] == (k // 25 > (k - n) // 25)
        assert info["time_since_switch"] == pytest.approx((k % 25 if k >= 25 else k) * 0.002)
        inside += info["switched"] and k % 25 != 0
        if ours[2] or ours[3]:
            break
    assert ours[3] and not ours[2]
    assert taken == [7] * 35 + [5] and inside >= 5


def test_episode_that_diverges_inside_a_skip_ends_the_step_there():
    """A push of 1e5 N (actions are not clipped) on the cart without feedback leaves the state
    bound after a few plant steps: the step of frame_skip=10 ends there, terminated, with what
    frame_skip=1 gives at that plant step and the rewards before it summed."""
    env1, env10 = (gymnasium.make(IDS["cart"], feedback=False, frame_skip=s) for s in (1, 10))
    env1.reset(seed=0)
    env10.reset(seed=0)
    push = np.array([1e5])
    ours = env10.step(push)
    theirs, n = _held(env1, push, 10)
    _assert_same_step(ours, theirs)
    assert ours[2] and not ours[3] and 1 < n < 10


@pytest.mark.parametrize("bad", [0, -3, 1.5, True, "2", None, np.float64(2.0)])
def test_frame_skip_is_validated(bad):
    with pytest.raises(InputError, match=r"frame_skip=.*: expected an integer >= 1"):
        gymnasium.make(IDS["arm"], frame_skip=bad)


def test_fixed_settings_size_and_render_mode_are_validated():
    for kw, match in ((dict(width=8), r"width=8: expected an integer number of pixels in 16\.\.4096"),
                      (dict(height=480.0), r"height=480\.0: expected an integer"),
                      (dict(render_mode="ansi"), r"render_mode='ansi': expected None or 'rgb_array'")):
        with pytest.raises(InputError, match=match), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # gymnasium's own remark on an undeclared render mode
            gymnasium.make(IDS["cart"], **kw)
    env = gymnasium.make(IDS["cart"], frame_skip=2)
    for opt in ({"frame_skip": 3}, {"width": 320}, {"height": 100}):
        with pytest.raises(InputError, match=r"reset option \w+=\d+: fixed when the environment is made"):
            env.reset(options=opt)
    env.reset(options={"frame_skip": 2})  # the value it was made with changes nothing
    with pytest.warns(UserWarning, match="without a render mode"):
        assert env.unwrapped.render() is None
    with pytest.raises(InputError, match="render before reset"):
        gymnasium.make(IDS["cart"], render_mode="rgb_array").unwrapped.render()


def test_render_frames_show_the_plant_and_the_payloads_colour():
    """rgb_array: no GL context until the first render(); frames of the settings' size, light and
    not uniform, that move with the plant; the payload drawn in its object's colour (the same state
    rendered as object 0 and as object 1 differs, away from the text, towards their colours)."""
    env = gymnasium.make(IDS["arm"], render_mode="rgb_array", width=200, height=150, frame_skip=10)
    frames = env.unwrapped._frames
    env.reset(seed=0)
    assert frames._scene is None
    f0 = env.render()
    assert f0.shape == (150, 200, 3) and f0.dtype == np.uint8 and frames._scene is not None
    assert 100 < f0.mean() < 250 and f0.std() > 10
    for _ in range(10):
        env.step(np.zeros(2))
    assert (np.abs(env.render().astype(int) - f0).sum(axis=2) > 30).sum() > 50  # the arm moved
    ep = env.unwrapped._ep
    ep.obj[0] = 0
    a = env.render().astype(float)
    ep.obj[0] = 1
    b = env.render().astype(float)
    changed = np.abs(a - b).sum(axis=2) > 30
    changed[:40, :100] = False  # the object's name at the top left
    assert changed.sum() > 20
    towards = (b[changed].mean(axis=0) - a[changed].mean(axis=0)) @ (object_colour(1) - object_colour(0))
    assert towards > 0
    env.close()
    assert frames._scene is None


def test_vector_env_frame_skip_and_frames_are_sync_vector_env():
    """The native vector environment with frame_skip=4 (holds of 25 plant steps, episodes of 105:
    both end inside skips) against SyncVectorEnv, bit for bit, members out of step after a partial
    reset; render() gives the same tuple of frames, a member that ended inside a skip drawn where
    it ended."""
    kw = dict(sensor_noise="realistic", hold=0.05, episode_seconds=0.21, frame_skip=4, render_mode="rgb_array",
              width=64, height=48)
    native = gymnasium.make_vec(IDS["arm"], 3, vectorization_mode="vector_entry_point", **kw)
    sync = gymnasium.make_vec(IDS["arm"], 3, vectorization_mode="sync", **kw)
    assert native.metadata["render_fps"] == sync.metadata["render_fps"] == 125
    for a, b in ((native.reset(seed=5), sync.reset(seed=5)),):
        np.testing.assert_array_equal(a[0], b[0])
    rng = np.random.default_rng(2)
    ends = 0
    for k in range(70):
        if k == 10:
            a, b = (env.reset(options={"reset_mask": np.array([False, True, False])}) for env in (native, sync))
        else:
            act = rng.normal(0, 2, (3, 2))
            a, b = native.step(act), sync.step(act)
            ends += int(a[3].sum())
        _assert_same_returns(a, b, k)
        if k % 9 == 0 or (k != 10 and a[3].any()):
            ra, rb = native.render(), sync.render()
            assert len(ra) == 3 and all(np.array_equal(x, y) for x, y in zip(ra, rb)), k
    assert ends >= 6
    native.close()
    sync.close()
