"""DART-style perturbation of the executed actions (``envs.demo_recorder.Perturbed``): how often, how much, seeded,
validated; the ToolHang expert's noisy demos record the expert's own actions."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from envs.demo_recorder import Perturbed, record_demo


class _Recorder(gym.Env):
    """Records the actions it is stepped with."""

    action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self) -> None:
        self.executed: list[np.ndarray] = []

    def reset(self, *, seed=None, options=None):
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.executed.append(np.array(action))
        return np.zeros(1, np.float32), 0.0, False, False, {"is_success": False}


def _run(std: float, prob: float, seed: int, n: int = 2000) -> np.ndarray:
    env = Perturbed(_Recorder(), std, prob, seed)
    env.reset(seed=seed)
    for _ in range(n):
        env.step(np.full(3, 0.9))
    return np.array(env.unwrapped.executed)


def test_perturbs_about_prob_of_the_steps_by_about_std_and_clips_to_the_action_range():
    executed = _run(0.1, 0.3, seed=0)
    moved = np.any(executed != np.float32(0.9), axis=1)
    assert 0.26 < moved.mean() < 0.34
    assert executed.max() <= 1.0 and executed.min() >= -1.0
    below = executed[moved][executed[moved] < 0.9] - 0.9  # the unclipped half of the noise
    assert 0.07 < np.sqrt(np.mean(below**2)) < 0.13


def test_is_seeded_and_validated():
    assert np.array_equal(_run(0.1, 0.3, seed=5, n=50), _run(0.1, 0.3, seed=5, n=50))
    assert not np.array_equal(_run(0.1, 0.3, seed=5, n=50), _run(0.1, 0.3, seed=6, n=50))
    with pytest.raises(ValueError, match="got std=0.1, prob=1.5"):
        Perturbed(_Recorder(), 0.1, 1.5, seed=0)


def test_a_perturbed_demo_records_the_experts_actions_not_the_executed_ones():
    env = Perturbed(_Recorder(), 0.1, 0.5, seed=0)
    obs, _ = env.reset(seed=0)
    ep = record_demo(env, obs, lambda: np.full(3, 0.5, np.float32), seed=0, max_steps=40, extra_steps=10)
    assert np.array_equal(ep["action"], np.full((40, 3), 0.5, np.float32))
    executed = np.array(env.unwrapped.executed)
    assert executed.shape == (40, 3) and 10 < np.any(executed != np.float32(0.5), axis=1).sum() < 30


def test_tool_hang_noisy_demo_runs_perturbed_and_records_the_experts_clean_actions():
    pytest.importorskip("robosuite", reason="robosuite is not installed (extra 'robomimic')")
    from envs.tool_hang_expert import expert_episode

    clean = expert_episode("tool_hang", 4, max_steps=30)
    noisy = expert_episode("tool_hang", 4, max_steps=30, noise=0.2, noise_prob=0.5)
    assert np.array_equal(clean["obs"][0], noisy["obs"][0])  # the same reset
    assert not np.allclose(clean["obs"][-1], noisy["obs"][-1])  # the perturbations moved the arm
    assert noisy["action"].shape == (30, 7) and np.abs(noisy["action"]).max() <= 1.0
    again = expert_episode("tool_hang", 4, max_steps=30, noise=0.2, noise_prob=0.5)
    assert np.array_equal(again["action"], noisy["action"])  # seeded


def test_tool_hang_tool_only_noise_leaves_the_frame_phase_clean_and_perturbs_the_tool_phase():
    pytest.importorskip("robosuite", reason="robosuite is not installed (extra 'robomimic')")
    from envs.tool_hang_expert import expert_episode

    clean = expert_episode("tool_hang", 4, max_steps=420)
    tool_only = expert_episode("tool_hang", 4, max_steps=420, noise=0.2, noise_prob=0.5, noise_tool_only=True)
    differs = np.flatnonzero(np.any(clean["obs"] != tool_only["obs"], axis=1))
    assert len(differs) > 0  # the tool's approach was perturbed
    assert differs[0] > 200  # not before: the frame stands after step 200 and the tool phase starts after that
