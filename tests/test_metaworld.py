"""MetaWorld v3 envs over metaworld 3.1.1 and the expert demos from metaworld's scripted policies."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401

pytest.importorskip("metaworld", reason="metaworld is not installed (extra 'metaworld')")

from envs.metaworld import MAX_STEPS, MetaWorldEnv, task_names  # noqa: E402
from envs.metaworld_expert import EXPERT_TASKS, expert_episode, scripted_policy  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def test_import_envs_does_not_import_metaworld():
    code = "import sys, gymnasium as gym, envs; gym.spec('falcon/MetaWorld-v0'); assert 'metaworld' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, timeout=60)


@pytest.mark.parametrize("task", ["button-press-v3", "door-open-v3", "pick-place-v3"])
def test_construction_spaces_and_obs_dims(task):
    env = gym.make("falcon/MetaWorld-v0", task=task)
    try:
        assert env.spec.max_episode_steps == MAX_STEPS == env.unwrapped.max_steps == 500
        assert env.observation_space.shape == (39,) and env.observation_space.dtype == np.float32
        assert env.action_space.shape == (4,) and env.action_space.dtype == np.float32
        assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
        obs, info = env.reset(seed=0)
        assert obs.shape == (39,) and obs.dtype == np.float32 and np.isfinite(obs).all()
        assert info["is_success"] is False
        assert np.array_equal(obs, env.unwrapped.raw_obs.astype(np.float32))
        assert np.array_equal(obs[:18], obs[18:36])  # frame stack: at reset the previous frame is the current one
        assert np.abs(obs[36:]).max() > 0  # MT1 shows the goal position
        obs, reward, terminated, truncated, info = env.step(np.zeros(4, dtype=np.float32))
        assert obs.shape == (39,) and env.observation_space.contains(obs)
        assert type(reward) is float and not terminated and not truncated and info["is_success"] is False
    finally:
        env.close()


def test_reset_seed_is_reproducible_whatever_ran_before():
    env, fresh = MetaWorldEnv("pick-place-v3"), MetaWorldEnv("pick-place-v3")
    try:
        first, _ = env.reset(seed=11)
        actions = np.random.default_rng(0).uniform(-1, 1, size=(15, 4))
        run1 = [env.step(a)[0] for a in actions]
        env.reset(seed=12)
        env.step(actions[0])
        again, _ = env.reset(seed=11)
        run2 = [env.step(a)[0] for a in actions]
        other, _ = env.reset(seed=12)
        fresh_obs, _ = fresh.reset(seed=11)
        assert np.array_equal(first, again) and np.array_equal(first, fresh_obs)
        assert np.array_equal(np.stack(run1), np.stack(run2))
        assert np.abs(first[4:6] - other[4:6]).max() > 1e-3  # the object starts elsewhere
        assert np.abs(first[36:] - other[36:]).max() > 1e-3  # and the goal is elsewhere
        assert not np.array_equal(env.reset()[0], env.reset()[0])  # unseeded resets draw new scenes
    finally:
        env.close()
        fresh.close()


def test_seeds_vary_the_button_position():
    env = MetaWorldEnv("button-press-v3")
    try:
        buttons = np.stack([env.reset(seed=s)[0][4:7] for s in range(100000, 100010)])
        assert len(np.unique(buttons[:, 0])) == 10
    finally:
        env.close()


def test_check_env_passes():
    env = MetaWorldEnv("button-press-v3")
    try:
        with warnings.catch_warnings():  # check_env's notes on the unbounded Box are expected
            warnings.simplefilter("ignore")
            check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()


def test_bad_task_mode_and_action_are_rejected():
    with pytest.raises(ValueError, match=r"unknown MetaWorld task 'button-press-v2'.*task_names\(\)"):
        MetaWorldEnv("button-press-v2")
    with pytest.raises(ValueError, match="headless"):
        MetaWorldEnv(render_mode="human")
    assert len(task_names()) == 50 and set(EXPERT_TASKS) <= set(task_names())
    env = MetaWorldEnv("button-press-v3")
    try:
        env.reset(seed=0)
        with pytest.raises(ValueError, match="4 finite"):
            env.step(np.zeros(3))
        with pytest.raises(ValueError, match="4 finite"):
            env.step(np.array([np.nan, 0, 0, 0]))
    finally:
        env.close()


@pytest.mark.filterwarnings("ignore:Constant")  # the scripted policy notes when its moves exceed [-1, 1]
def test_terminates_on_success_unless_told_not_to():
    for terminate in (True, False):
        env = MetaWorldEnv("button-press-v3", terminate_on_success=terminate)
        policy = scripted_policy("button-press-v3")
        try:
            env.reset(seed=100000)
            for _ in range(200):
                _, reward, terminated, truncated, info = env.step(policy.get_action(env.raw_obs))
                assert terminated == (terminate and info["is_success"]) and not truncated
                if info["is_success"]:
                    break
            assert info["is_success"] and reward > 0.0
        finally:
            env.close()


def test_truncates_at_max_steps():
    env = MetaWorldEnv("button-press-v3", max_steps=7)
    try:
        for _ in range(2):  # and again after a reset
            env.reset(seed=0)
            flags = [env.step(np.zeros(4))[3] for _ in range(7)]
            assert flags == [False] * 6 + [True]
    finally:
        env.close()
    env = MetaWorldEnv("button-press-v3")  # metaworld's own horizon, without a TimeLimit
    try:
        env.reset(seed=0)
        flags = [env.step(np.zeros(4))[2:4] for _ in range(500)]
        assert flags[-1] == (False, True) and not any(any(f) for f in flags[:-1])
    finally:
        env.close()


def test_expert_succeeds_within_bounds():
    ep = expert_episode("button-press-v3", 100000, extra_steps=10)
    assert ep["success"] and ep["steps"] == ep["first_success"] + 10 < MAX_STEPS
    assert ep["obs"].shape == (ep["steps"], 39) and ep["obs"].dtype == np.float32
    assert ep["action"].shape == (ep["steps"], 4) and ep["action"].dtype == np.float32
    assert np.abs(ep["action"]).max() <= 1.0
    assert ep["max_reward"] >= ep["final_reward"] > 0.0
    assert np.array_equal(ep["obs"][0], MetaWorldEnv("button-press-v3").reset(seed=100000)[0])
    with pytest.raises(ValueError, match="no scripted MetaWorld policy"):
        expert_episode("button-press-v2", 0)
