from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cableroute.envs  # noqa: F401  (registers the environments)
from cableroute.envs import ENV_ID

pytestmark = pytest.mark.slow


def make(**kw):
    return gym.make(ENV_ID, scenario="default", width=96, height=72, **kw).unwrapped


def test_registered_env_passes_gymnasium_check_env():
    env = make()
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()


def test_same_seed_same_observation_and_info():
    env = make()
    try:
        obs1, info1 = env.reset(seed=3)
        obs2, info2 = env.reset(seed=3)
        np.testing.assert_array_equal(obs1["rgb"], obs2["rgb"])
        np.testing.assert_array_equal(info1["nodes"], info2["nodes"])
        obs3, info3 = env.reset(seed=4)
        assert not np.array_equal(info1["nodes"], info3["nodes"])
    finally:
        env.close()


def test_failed_grasp_is_reported_not_raised():
    env = make()
    try:
        env.reset(seed=0)
        action = {
            "kind": 1,
            "pick": np.array([0.45, -0.35], np.float32),
            "place": np.array([0.0, 0.0], np.float32),
            "use_holder": 0,
            "holder": np.zeros(2, np.float32),
        }
        _, reward, terminated, _, info = env.step(action)
        assert info["grasp"]["success"] is False and "no cable" in info["grasp"]["message"]
        assert reward == 0.0 and not terminated
    finally:
        env.close()


def test_env_spec_pickles():
    spec = gym.spec(ENV_ID)
    assert pickle.loads(pickle.dumps(spec)).id == ENV_ID
