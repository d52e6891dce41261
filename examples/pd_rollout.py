"""A PD policy rolled out in the Gymnasium environment (README, "Bring your own estimator").

The built-in feedback is switched off (feedback=False: the action is the whole command) and the
policy is a PD law on what the sensors measure, tracking info["desired"], while the payload
switches every 1.5 s. Printed: per hold the object and the tracking RMSE, and the return.

    python examples/pd_rollout.py [--model arm|cart] [--sensor-noise realistic] [--seed 0] [--gain 1.0]

With --gain 1 the policy is the built-in feedback law itself, so the episode is bit for bit the
one the environment runs with feedback=True and zero actions (tests/test_envs.py checks it).
"""
import argparse

import gymnasium as gym
import numpy as np

import manip  # noqa: F401  registers manip/PayloadArm-v0 and manip/PayloadCart-v0
from manip.physics.feedback import GAINS


def pd_policy(kp, kd):
    """action = Kp (x_d - q) + Kd (x_d' - q') on the measured q, q' of the observation [N m or N]."""
    def act(obs, info):
        nd = len(kp)
        q, qd, xd = obs[:nd], obs[nd:2 * nd], info["desired"]  # xd (nd, 3): x_d'', x_d', x_d
        return kp * (xd[:, 2] - q) + kd * (xd[:, 1] - qd)
    return act


def rollout(model="arm", sensor_noise="off", seed=0, seconds=6.0, gain=1.0, policy=True):
    """One episode; returns (rewards per step, [(hold, object index, tracking RMSE), ...]).
    ``policy`` False: the built-in feedback with zero actions instead."""
    kp, kd = (gain * np.array(g) for g in GAINS[model])
    env = gym.make(f"manip/Payload{model.title()}-v0", feedback=not policy, sensor_noise=sensor_noise,
                   episode_seconds=seconds)
    obs, info = env.reset(seed=seed)
    act = pd_policy(kp, kd) if policy else (lambda obs, info: np.zeros(env.action_space.shape))
    rewards, holds, sq = [], [], []
    while True:
        hold, obj = info["hold"], info["object"]
        obs, reward, terminated, truncated, info = env.step(act(obs, info))
        rewards.append(reward)
        sq.append(-reward)
        if info["switched"] or terminated or truncated:  # a hold ended: its tracking error
            holds.append((hold, obj, float(np.sqrt(np.mean(sq)))))
            sq = []
        if terminated or truncated:
            break
    env.close()
    return np.array(rewards), holds


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default="arm")
    p.add_argument("--sensor-noise", default="off")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--gain", type=float, default=1.0,
                   help="the policy's gains as a multiple of the built-in feedback's")
    a = p.parse_args(argv)
    rewards, holds = rollout(a.model, a.sensor_noise, a.seed, gain=a.gain)
    names = [o.name for o in gym.make(f"manip/Payload{a.model.title()}-v0").unwrapped.objects]
    for h, o, rmse in holds:
        print(f"hold {h}: {names[o]:8s} tracking RMSE {rmse:.4f}")
    print(f"return {rewards.sum():.6g} over {len(rewards)} steps")


if __name__ == "__main__":
    main()
