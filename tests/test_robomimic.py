"""RoboMimic envs over robosuite 1.5.2 and the scripted Lift / Can / Square experts."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401
from envs.robomimic import SUITE_TASKS, TASKS, RoboMimicEnv
from envs.robomimic_expert import EXPERTS, LiftExpert, _expm, _rotvec, down_rotation, expert_episode, nearest_yaw

if importlib.util.find_spec("robosuite") is None:  # find_spec does not import it (nor do the envs modules)
    pytest.skip("robosuite is not installed (extra 'robomimic')", allow_module_level=True)

ROOT = Path(__file__).resolve().parents[1]
IDS = {"lift": "Lift", "can": "Can", "square": "Square", "transport": "Transport", "tool_hang": "ToolHang"}
DIMS = {"lift": (19, 7, 400), "can": (23, 7, 400), "square": (23, 7, 400), "transport": (59, 14, 700)}
DIMS["tool_hang"] = (53, 7, 700)


def test_import_envs_does_not_import_robosuite():
    code = "import sys, gymnasium as gym, envs; gym.spec('falcon/Lift-v0'); assert 'robosuite' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, timeout=60)


@pytest.mark.parametrize("task", sorted(IDS))
def test_construction_spaces_and_obs_dims(task):
    obs_dim, act_dim, max_steps = DIMS[task]
    env = gym.make(f"falcon/{IDS[task]}-v0")
    try:
        assert env.spec.max_episode_steps == max_steps == TASKS[task].max_steps
        assert env.observation_space.shape == (obs_dim,) and env.observation_space.dtype == np.float32
        assert env.action_space.shape == (act_dim,)
        assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
        obs, info = env.reset(seed=0)
        assert obs.shape == (obs_dim,) and obs.dtype == np.float32 and np.isfinite(obs).all()
        assert info["is_success"] is False
        obs, reward, terminated, truncated, info = env.step(np.zeros(act_dim, dtype=np.float32))
        assert obs.shape == (obs_dim,) and env.observation_space.contains(obs)
        assert reward == 0.0 and not terminated and not truncated and info["is_success"] is False
        # the robot keys sit at the end, in Diffusion Policy's order: eef pos, eef quat (unit, xyzw), gripper qpos
        raw = env.unwrapped.raw_obs
        n_arms = act_dim // 7
        robot = obs[obs_dim - 9 * n_arms :]
        expected = [raw[f"robot{i}_{k}"] for i in range(n_arms) for k in ("eef_pos", "eef_quat", "gripper_qpos")]
        assert np.allclose(robot, np.concatenate(expected), atol=1e-6)
        assert np.isclose(np.linalg.norm(obs[obs_dim - 9 * n_arms + 3 : obs_dim - 9 * n_arms + 7]), 1.0, atol=1e-5)
        # the object part holds the same numbers as robosuite's object-state (robomimic's order, not robosuite 1.5's)
        assert np.allclose(np.sort(obs[: obs_dim - 9 * n_arms]), np.sort(raw["object-state"]), atol=1e-6)
    finally:
        env.close()


def test_object_layout_follows_robomimic_datasets():
    env = RoboMimicEnv("can")
    try:
        env.reset(seed=3)
        obs, *_ = env.step(np.zeros(7))
        raw = env.raw_obs
        expected = [raw[k] for k in ("Can_pos", "Can_quat", "Can_to_robot0_eef_pos", "Can_to_robot0_eef_quat")]
        assert np.allclose(obs[:14], np.concatenate(expected), atol=1e-6)
        assert np.allclose(obs[:3], env.sim_env.sim.data.body_xpos[env.sim_env.obj_body_id["Can"]], atol=1e-6)
    finally:
        env.close()


@pytest.mark.parametrize("task", ["lift", "square"])
def test_reset_seed_is_reproducible_whatever_ran_before(task):
    env, fresh = RoboMimicEnv(task), RoboMimicEnv(task)
    try:
        first, _ = env.reset(seed=11)
        actions = np.random.default_rng(0).uniform(-1, 1, size=(15, 7))
        run1 = [env.step(a)[0] for a in actions]
        env.reset(seed=12)
        again, _ = env.reset(seed=11)
        run2 = [env.step(a)[0] for a in actions]
        other, _ = env.reset(seed=12)
        fresh_obs, _ = fresh.reset(seed=11)
        assert np.array_equal(first, again) and np.array_equal(first, fresh_obs)
        assert np.array_equal(np.stack(run1), np.stack(run2))
        assert np.abs(first[:3] - other[:3]).max() > 1e-3  # the object starts elsewhere
    finally:
        env.close()
        fresh.close()


def test_check_env_passes():
    env = RoboMimicEnv("lift")
    try:
        with warnings.catch_warnings():  # check_env's notes on render and the unbounded Box are expected
            warnings.simplefilter("ignore")
            check_env(env)
    finally:
        env.close()


def test_bad_task_and_action_are_rejected():
    with pytest.raises(ValueError, match="unknown RoboMimic task"):
        RoboMimicEnv("stack")
    env = RoboMimicEnv("lift")
    try:
        env.reset(seed=0)
        with pytest.raises(ValueError, match="7 finite"):
            env.step(np.zeros(6))
        with pytest.raises(ValueError, match="7 finite"):
            env.step(np.array([np.nan, 0, 0, 0, 0, 0, 0]))
    finally:
        env.close()


def test_only_tasks_with_sub_goals_report_milestones():
    assert {n: t.milestones for n, t in SUITE_TASKS.items() if t.milestones} == {
        "transport": ("trash_in_trash_bin", "payload_in_target_bin"),
        "tool_hang": ("frame_is_assembled",),
    }
    for name in ("lift", "can", "square"):
        assert TASKS[name].outcome is None and "p1" not in TASKS[name].success_rule
    assert "p1: frame_is_assembled held" in TASKS["tool_hang"].success_rule
    env = RoboMimicEnv("lift")
    try:
        assert env.reset(seed=0)[1] == {"is_success": False}
        assert env.step(np.zeros(7))[4] == {"is_success": False}
    finally:
        env.close()


def test_terminate_on_success_ends_the_episode_at_first_success():
    for terminate in (False, True):
        env = RoboMimicEnv("lift", terminate_on_success=terminate)
        try:
            env.reset(seed=100000)
            expert = LiftExpert(env)
            for _ in range(100):
                _, reward, terminated, _, info = env.step(expert.act())
                assert terminated == (terminate and info["is_success"])
                if info["is_success"]:
                    break
            assert info["is_success"] and reward == 1.0
        finally:
            env.close()


@pytest.mark.parametrize(("task", "seed"), [("lift", 100001), ("can", 100014), ("square", 100000)])
def test_expert_succeeds_smoothly(task, seed):
    ep = expert_episode(task, seed, extra_steps=10)
    obs_dim = TASKS[task].obs_dim
    assert ep["success"] and ep["max_reward"] == 1.0 and ep["final_reward"] == 1.0
    assert ep["steps"] == ep["first_success"] + 10 < TASKS[task].max_steps
    assert ep["obs"].shape == (ep["steps"], obs_dim) and ep["obs"].dtype == np.float32
    assert ep["action"].shape == (ep["steps"], 7) and ep["action"].dtype == np.float32
    assert np.abs(ep["action"]).max() <= 1.0
    assert np.abs(np.diff(ep["action"][:, :6], axis=0)).max() < 0.5  # no bang-bang jumps in the arm action
    switches = int((np.diff(ep["action"][:, 6]) != 0).sum())
    assert set(np.unique(ep["action"][:, 6])) <= {-1.0, 1.0} and switches == (1 if task == "lift" else 2)


def test_expert_registry_and_unknown_task():
    assert sorted(EXPERTS) == ["can", "lift", "square"]
    with pytest.raises(ValueError, match="no scripted expert"):
        expert_episode("transport", 0)


def test_rotation_helpers():
    for v in ([0.3, -0.2, 0.1], [0.0, 0.0, 3.0], [1e-8, 0.0, 0.0]):
        assert np.allclose(_rotvec(_expm(np.array(v))), v, atol=1e-7)
    rot = down_rotation(0.7)
    assert np.allclose(rot.T @ rot, np.eye(3)) and np.isclose(np.linalg.det(rot), 1.0)
    assert np.allclose(rot[:, 2], [0, 0, -1]) and np.allclose(rot[:2, 0], [np.cos(0.7), np.sin(0.7)])
    assert np.isclose(nearest_yaw(1.5, 0.1, np.pi / 2), 0.1 + np.pi / 2)
    assert np.isclose(nearest_yaw(-3.0, 0.0, np.pi), -np.pi)
