"""falcon/Kitchen-v0: DP's 60-dim observation, the task bookkeeping behind p1-p4, seeding, the protocols."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import envs
from envs.kitchen import DEFAULT_TASKS, GOAL_OFFSET, kitchen_outcome

pytest.importorskip("gymnasium_robotics")


def _complete(env: gym.Env, *tasks: str) -> None:
    """Put the named tasks' joints at their goals (privileged: the MuJoCo state)."""
    import mujoco
    from gymnasium_robotics.envs.franka_kitchen.kitchen_env import OBS_ELEMENT_GOALS, OBS_ELEMENT_INDICES

    sim = env.unwrapped.sim
    for task in tasks:
        sim.data.qpos[OBS_ELEMENT_INDICES[task]] = OBS_ELEMENT_GOALS[task]
    mujoco.mj_forward(sim.model, sim.data)


def test_the_env_passes_gymnasiums_checker_and_has_the_kitchen_lowdim_layout():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("falcon/Kitchen-v0")
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=100000)
    sim = env.unwrapped.sim
    assert obs.shape == (60,) and env.action_space.shape == (9,) and info["completed"] == 0
    assert np.abs(obs[:30] - sim.data.qpos[:30]).max() < 0.05  # joint positions, with the observation noise
    goal = obs[GOAL_OFFSET:]
    assert goal[22] == pytest.approx(-0.75) and goal[11] == pytest.approx(-0.88)  # microwave, bottom burner knob
    assert np.count_nonzero(goal) == 1 + 5 + 2 + 2  # microwave 1, kettle 7 (two of its zeros), burner 2, light 2
    assert env.spec.max_episode_steps == envs.task_spec("kitchen").max_steps == 280


def test_tasks_are_counted_once_in_the_order_done_and_the_score_is_the_fraction():
    task = envs.task_spec("kitchen")
    env = gym.make(task.env_id)
    env.reset(seed=100000)
    _complete(env, "kettle")
    rewards = []
    obs, r, terminated, truncated, info = env.step(np.zeros(9, np.float32))
    rewards.append(r)
    assert r == pytest.approx(0.25) and info["tasks_completed"] == ["kettle"] and not terminated
    _complete(env, "microwave")
    for _ in range(2):  # done tasks stay done and are not rewarded again
        obs, r, terminated, truncated, info = env.step(np.zeros(9, np.float32))
        rewards.append(r)
    assert rewards == [0.25, 0.25, 0.0] and info["tasks_completed"] == ["kettle", "microwave"]
    assert task.score(rewards) == 0.5
    assert kitchen_outcome([0.0, *rewards], info) == {
        "p1": True, "p2": True, "p3": False, "p4": False, "tasks": ["kettle", "microwave"], "task_steps": [1, 2],
    }  # fmt: skip
    _complete(env, *DEFAULT_TASKS)
    obs, r, terminated, truncated, info = env.step(np.zeros(9, np.float32))
    assert terminated and info["is_success"] and info["completed"] == 4 and r == pytest.approx(0.5)


def test_the_paper_protocol_runs_the_full_horizon_past_success():
    env = envs.task_spec("kitchen").make_env(protocol="paper")
    env.reset(seed=100000)
    _complete(env, *DEFAULT_TASKS)
    obs, r, terminated, truncated, info = env.step(np.zeros(9, np.float32))
    assert info["is_success"] and not terminated and not truncated


def test_seeds_set_the_observation_noise_and_nothing_else():
    env = gym.make("falcon/Kitchen-v0")
    a, _ = env.reset(seed=100000)
    state = env.unwrapped.sim.data.qpos.copy()
    b, _ = env.reset(seed=100000)
    c, _ = env.reset(seed=100001)
    assert np.array_equal(a, b) and not np.array_equal(a, c) and np.abs(a - c).max() < 0.05
    assert np.array_equal(state, env.unwrapped.sim.data.qpos)  # the same start state


def test_bad_tasks_and_actions_are_refused_in_one_line():
    with pytest.raises(ValueError, match="tasks must be distinct names from"):
        gym.make("falcon/Kitchen-v0", tasks=["microwave", "oven door"])
    env = gym.make("falcon/Kitchen-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="9 finite numbers"):
        env.step(np.full(9, np.nan))


def test_the_expert_does_its_first_task_and_records_the_demo_layout():
    """The scripted expert (waypoints and IK on the MuJoCo state) carries the kettle within its first 60 steps."""
    from envs.kitchen_expert import EXPERT_ORDER, expert_episode

    ep = expert_episode(100000, max_steps=60)
    assert EXPERT_ORDER[0] == "kettle" and ep["tasks"][:1] == ["kettle"] and ep["completed"] >= 1
    assert ep["obs"].shape == (60, 60) and ep["action"].shape == (60, 9) and not ep["success"]
    assert np.abs(ep["action"]).max() <= 1.0 and ep["first_success"] == -1


def test_the_expert_refuses_a_task_it_has_no_plan_for():
    from envs.kitchen import KitchenEnv
    from envs.kitchen_expert import KitchenExpert

    env = KitchenEnv(tasks=("microwave", "slide cabinet"))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="no plan for \\['slide cabinet'\\]"):
        KitchenExpert(env)


def test_dart_noise_perturbs_what_runs_and_records_the_experts_actions():
    from envs.kitchen_expert import expert_episode

    clean, noisy = expert_episode(100000, max_steps=20), expert_episode(100000, max_steps=20, noise=0.1)
    assert clean["obs"].shape == noisy["obs"].shape and not np.allclose(clean["obs"], noisy["obs"])
    assert np.abs(noisy["action"]).max() <= 1.0  # the expert's own (clipped) actions, not the perturbed ones


def test_a_joint_move_with_a_margin_picks_a_configuration_away_from_the_joint_limits():
    """From where the kettle leaves the arm, the nearest configuration for the burner's approach has the wrist (joint
    5) next to its limit; asked for a 0.5 rad margin the expert takes another one that reaches the same pose."""
    import mujoco

    from envs.kitchen import KitchenEnv
    from envs.kitchen_expert import ArmIK, burner_plan

    env = KitchenEnv()
    env.reset(seed=0)
    env.sim.data.qpos[:7] = [-1.33, -1.49, 1.47, -1.97, 2.7, 1.41, 2.26]  # the arm after the kettle (seed 0)
    mujoco.mj_forward(env.sim.model, env.sim.data)
    ik = ArmIK(env.sim)
    approach = burner_plan(env.sim)[0]
    assert approach.joint and approach.margin == 0.5
    near = ik.configuration(approach.pos(), approach.rot())
    inside = ik.configuration(approach.pos(), approach.rot(), margin=approach.margin)
    assert ik.margin(near) < 0.5 <= ik.margin(inside)
    for q in (near, inside):
        ik.scratch.qpos[:7] = q
        mujoco.mj_kinematics(ik.model, ik.scratch)
        assert np.linalg.norm(ik.scratch.site_xpos[ik.site] - approach.pos()) < 0.005
    env.close()


def test_a_perturbed_expert_still_turns_the_light_on():
    """Under DART noise the light switch's push is slower; the push aims far enough past the lever (0.15 m) that the
    lever still reaches its goal (seed 1012 missed it with a 0.10 m aim, with the burner's margin in place)."""
    from envs.kitchen_expert import expert_episode

    ep = expert_episode(1012, noise=0.1)
    assert "light switch" in ep["tasks"] and ep["success"]


def test_a_line_servo_moves_the_joints_together_and_a_clipped_one_does_not():
    """``servo(line=True)`` scales the whole step down to ``max_step`` (every joint the same fraction of its way);
    without it each joint is clipped on its own, so the small errors are made up first."""
    from envs.kitchen import KitchenEnv
    from envs.kitchen_expert import STEP_RAD, ArmIK

    env = KitchenEnv()
    env.reset(seed=0)
    ik = ArmIK(env.sim)
    q = ik.data.qpos[:7].copy()
    delta = np.array([2.0, 1.0, -0.5, 0.1, 0.0, 0.0, 0.05])
    sag = ik.data.qfrc_bias[:7] / ik.kp  # the feed-forward both add
    step = 0.05  # a third of the action's range: the action (step + sag, in units of STEP_RAD) is not clipped at 1
    line = ik.servo(q + delta, 0.0, max_step=step, line=True)[:7] * STEP_RAD - sag
    clipped = ik.servo(q + delta, 0.0, max_step=step)[:7] * STEP_RAD - sag
    np.testing.assert_allclose(line, delta * step / 2.0, atol=1e-6)
    np.testing.assert_allclose(clipped, np.clip(delta, -step, step), atol=1e-6)
    env.close()


def test_the_experts_swing_to_the_microwave_stays_inside_the_joint_limits():
    """Between the light switch and the microwave the arm turns its base ~3 rad in one joint move; moving the joints
    together along the line keeps every joint >= 0.2 rad inside the env's bounds (clipped joint by joint, the wrist
    ran ahead and joint 6 swung 0.15 rad past its bound in seed 0)."""
    from envs.kitchen import KitchenEnv
    from envs.kitchen_expert import KitchenExpert

    env = KitchenEnv(terminate_on_success=False)
    env.reset(seed=0)
    expert = KitchenExpert(env)
    bounds = env.sim.robot_env.robot_pos_bound[:7]
    margins = []
    for _ in range(200):
        env.step(expert.act())
        q = env.sim.data.qpos[:7]
        margins.append(np.minimum(q - bounds[:, 0], bounds[:, 1] - q).min())
    assert env.progress()["tasks_completed"] == ["kettle", "bottom burner", "light switch"]
    assert min(margins[10:]) >= 0.2  # the first steps leave the start posture, 0.09 rad from joint 2's bound
    env.close()


def test_the_experts_pull_opens_the_microwave_well_past_its_goal():
    """The hand keeps its orientation along the handle's arc (turning it with the door ran the wrist into joint 6's
    bound at about -0.58 rad, where the bar slipped out: the door stopped 0.17 rad short of the goal, inside the
    task's 0.3 only just), so the door opens to within 0.05 of the goal or past it (aimed at -1.0, it stops near -0.88,
    well inside 0.3), clean and under DART noise (seed 1016 was a perturbed demo that missed the microwave before)."""
    import mujoco

    from envs.demo_recorder import Perturbed
    from envs.kitchen import KitchenEnv
    from envs.kitchen_expert import KitchenExpert

    for seed, noise in ((0, 0.0), (1016, 0.2)):
        kitchen = KitchenEnv(terminate_on_success=False)
        env = Perturbed(kitchen, noise, 0.3, seed) if noise else kitchen
        env.reset(seed=seed)
        expert = KitchenExpert(kitchen)
        sim = kitchen.sim
        door = sim.model.jnt_qposadr[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, "microwave")]
        for _ in range(280):
            env.step(expert.act())
        assert kitchen.progress()["is_success"], (seed, kitchen.progress())
        assert -1.05 < sim.data.qpos[door] < -0.7, (seed, sim.data.qpos[door])
        env.close()


def test_the_microwave_trace_finds_the_grasp_and_sorts_the_misses():
    """``scripts/kitchen_trace.py``: following the expert, the first open-to-close after the light switch is its
    microwave grasp, on the handle (within millimetres, the arm swung round); a checkpoint's episode gives the same
    record (DDIM-2 on the in-training checkpoint: its outcome is not asserted, rollouts differ between CPUs); the
    classification's examples run."""
    import doctest
    import importlib.util as iu
    from pathlib import Path

    from checkpoints import bundled
    from envs.kitchen import KitchenEnv
    from envs.kitchen_expert import KitchenExpert

    path = Path(__file__).parents[1] / "scripts" / "kitchen_trace.py"
    spec = iu.spec_from_file_location("kitchen_trace", path)
    probe = iu.module_from_spec(spec)
    spec.loader.exec_module(probe)
    assert doctest.testmod(probe).failed == 0
    env = KitchenEnv(terminate_on_success=False)
    obs, _ = env.reset(seed=0)
    expert = KitchenExpert(env)
    row = probe.follow(env, obs, lambda _: expert.act())
    env.close()
    grasp = row["grasp"]
    assert len(row["tasks"]) == 4 and grasp is not None and 190 < grasp["step"] < 230, row
    assert np.linalg.norm(grasp["offset"]) < 0.01 and len(grasp["joints"]) == 7 and grasp["base"] > 1.0, row
    assert probe.classify(grasp) == "on the handle"
    row = probe.trace((str(bundled("kitchen") / "in_training"), 200001, "ddim", 2))
    assert row["seed"] == 200001 and set(row["tasks"]) <= {"kettle", "bottom burner", "light switch", "microwave"}


def test_the_trace_finds_the_same_close_in_recorded_demos(tmp_path):
    """``demo_closes``: per demo, the arm's joints at the first open-to-close of the recorded gripper after the light
    switch is within 0.3 of its goal; a demo without that close is skipped. ``door_shortfall``: per demo, how near
    the microwave door came to its goal."""
    import importlib.util as iu
    from pathlib import Path

    from falcon_cli.dataset import append_episodes

    path = Path(__file__).parents[1] / "scripts" / "kitchen_trace.py"
    spec = iu.spec_from_file_location("kitchen_trace", path)
    probe = iu.module_from_spec(spec)
    spec.loader.exec_module(probe)
    episodes = []
    for lit_at in (3, None):  # the light switch done from step 3, or never
        obs = np.zeros((10, 60), np.float32)
        obs[:, :7] = np.arange(10)[:, None]  # the joints read the step number
        if lit_at is not None:
            obs[lit_at:, 17:19] = [-0.69, -0.05]
            obs[7:, 22] = -0.5  # the microwave door opened to -0.5: 0.25 from its goal
        action = np.zeros((10, 9), np.float32)
        action[:, 7] = [-1, 1, -1, -1, 1, 1, -1, -1, 1, -1]  # closes at steps 2 (before the light), 6 and 9
        episodes.append({"obs": obs, "action": action})
    append_episodes(tmp_path / "demos.zarr", episodes, ("obs", "action"))
    joints = probe.demo_closes(tmp_path / "demos.zarr")
    assert joints.shape == (1, 7) and (joints[0] == 6).all()
    np.testing.assert_allclose(probe.door_shortfall(tmp_path / "demos.zarr"), [0.25, 0.75], atol=1e-6)
