"""The Gymnasium environments: registered on import, checked by Gymnasium's own checker in
every task and observation mode, seeded, and refusing bad actions."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import clearbench  # noqa: F401  (registers the environments)

IDS = ["clearbench/PickPlace-v0", "clearbench/Pour-v0", "clearbench/Lift-v0"]
MODES = ["state", "rgbd", "pointcloud"]


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("obs_mode", MODES)
def test_check_env_and_a_random_rollout(env_id, obs_mode, small):
    env = gymnasium.make(env_id, obs_mode=obs_mode, **small)
    check_env(env.unwrapped, skip_render_check=True)
    env.action_space.seed(7)
    obs, info = env.reset(seed=7)
    assert env.observation_space.contains(obs)
    steps = 0
    while steps < 200:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        steps += 1
        assert env.observation_space.contains(obs), f"step {steps}"
        assert np.isfinite(reward) and 0.0 <= reward <= 5.0
        assert isinstance(info["success"], bool)
        if terminated or truncated:
            obs, info = env.reset()
    env.close()


def test_joint_position_control_passes_the_checker(small):
    env = gymnasium.make("clearbench/Lift-v0", control_mode="pd_joint_pos", **small)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=2)
    target = np.concatenate([obs["qpos"][:8], [-1.0]])
    target[2] -= 0.3  # lower the shoulder
    for _ in range(10):
        obs, *_ = env.step(target)
    assert obs["qpos"][2] < target[2] + 0.15


@pytest.mark.parametrize("obs_mode", MODES)
def test_the_same_seed_gives_the_same_observations(obs_mode, small):
    def rollout():
        env = gymnasium.make("clearbench/PickPlace-v0", obs_mode=obs_mode, **small)
        env.action_space.seed(3)
        obs, _ = env.reset(seed=11, options={"episode": 5})
        seen = [obs]
        for _ in range(15):
            seen.append(env.step(env.action_space.sample())[0])
        return seen

    first, second = rollout(), rollout()
    for a, b in zip(first, second):
        assert a.keys() == b.keys()
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_the_seed_picks_the_benchmark_episode(small):
    env = gymnasium.make("clearbench/PickPlace-v0", **small)
    _, info = env.reset(seed=0)
    assert info["episode"] == 0 and info["instance"].startswith("water_cup")
    _, info = env.reset()
    assert info["episode"] == 1
    _, info = env.reset(seed=0, options={"episode": 20})
    assert info["instance"].startswith("wine_cup")


def test_bad_actions_raise_and_leave_the_episode_going(small):
    env = gymnasium.make("clearbench/Lift-v0", **small).unwrapped
    with pytest.raises(Exception, match="reset"):
        env.step(np.zeros(7))
    env.reset(seed=1)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(6))
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([0, 0, np.nan, 0, 0, 0, 1.0]))
    with pytest.raises(ValueError, match="obs_mode"):
        gymnasium.make("clearbench/Lift-v0", obs_mode="sonar")
    obs, *_ = env.step(np.zeros(7))
    assert env.observation_space.contains(obs)


def test_make_vec_steps_in_parallel_and_autoresets(small):
    envs = gymnasium.make_vec("clearbench/Lift-v0", num_envs=2, max_steps=3)
    assert isinstance(envs.unwrapped, clearbench.ClearbenchVecEnv)
    obs, infos = envs.reset(seed=5)
    assert obs["qpos"].shape == (2, 10)
    assert list(infos["episode_seed"]) != [0, 0]
    for step in range(3):
        obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
        assert rewards.shape == (2,)
    assert truncated.all()
    # The next step resets both (next-step autoreset) and ignores the actions.
    obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
    assert (rewards == 0).all() and not truncated.any()
    assert list(infos["elapsed_steps"]) == [0, 0]
    with pytest.raises(ValueError, match="shape"):
        envs.step(np.zeros((3, 7)))
