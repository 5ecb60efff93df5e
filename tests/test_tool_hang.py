"""RoboMimic ToolHang: the scripted expert's milestones (frame in the stand, tool on the bar), its demo's shape, and
collect -> train -> eval on a tiny run.

The checkpoint is a tiny one trained in the test (the pipeline is what is checked, not the policy).
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from cli_helpers import collect_train_eval

if importlib.util.find_spec("robosuite") is None:
    pytest.skip("robosuite is not installed (extra 'robomimic')", allow_module_level=True)

from envs.robomimic import TASKS, RoboMimicEnv  # noqa: E402
from envs.tool_hang_expert import ToolHangExpert, expert_episode  # noqa: E402


def test_the_expert_stands_the_frame_in_the_tube_before_it_picks_the_tool():
    env = RoboMimicEnv("tool_hang")
    try:
        _, info = env.reset(seed=3)
        assert info["milestones"] == []
        expert = ToolHangExpert(env)
        sim_env = env.sim_env
        first = None  # the env step the frame first stood in the stand
        for t in range(1, 401):
            _, _, _, _, info = env.step(expert.act())
            if first is None and sim_env._check_frame_assembled():
                first = t
            if expert.phase == "t_approach":
                break
        assert expert.phase == "t_approach"  # the frame is let go and the hand is up, clear of it
        assert sim_env._check_frame_assembled() and not sim_env._check_tool_on_frame()
        steps = {"frame_is_assembled": first}
        assert first is not None and 0 < first < t
        assert info == {"is_success": False, "milestones": ["frame_is_assembled"], "milestone_steps": steps}
        outcome = TASKS["tool_hang"].outcome([0.0], info)  # p1 in falcon eval, and when
        assert outcome == {"p1": True, "milestones": ["frame_is_assembled"], "milestone_steps": steps}
        tip = expert.site("frame_tip_site")
        assert np.linalg.norm(tip[:2] - expert.tube) < 0.003 and tip[2] < expert.base_top + 0.015
        env.step(expert.act())
        env.raw_obs["frame_is_assembled"] = np.array([False])  # as if knocked over later: it stays reached
        assert env._info(False)["milestones"] == ["frame_is_assembled"]
        assert env._info(False)["milestone_steps"] == steps  # the first step it held, not a later one
        _, info = env.reset(seed=3)
        assert info["milestones"] == [] and info["milestone_steps"] == {}  # a reset starts the latch again
    finally:
        env.close()


def test_an_expert_demo_hangs_the_tool_with_smooth_actions_and_four_gripper_switches():
    ep = expert_episode("tool_hang", 4)
    assert ep["success"] and ep["steps"] == ep["first_success"] + 10 < TASKS["tool_hang"].max_steps
    assert ep["obs"].shape == (ep["steps"], 53) and ep["action"].shape == (ep["steps"], 7)
    assert np.abs(ep["action"]).max() <= 1.0
    assert np.abs(np.diff(ep["action"][:, :6], axis=0)).max() < 0.5  # no bang-bang jumps in the arm action
    grip = ep["action"][:, 6]
    assert set(np.unique(grip)) <= {-1.0, 1.0} and int((np.diff(grip) != 0).sum()) == 4  # frame: close, open; tool
    again = expert_episode("tool_hang", 4)
    assert np.array_equal(again["action"], ep["action"])  # seeded: the same seed, the same demo


def test_the_expert_is_registered_and_refuses_other_tasks():
    assert TASKS["tool_hang"].expert == "envs.tool_hang_expert:expert_episode"
    with pytest.raises(ValueError, match="plays tool_hang"):
        expert_episode("square", 0)


def test_collect_train_eval(tmp_path):
    collect_train_eval(tmp_path, "tool_hang", 53, 7, max_steps=700)


def test_the_tool_phase_probe_reads_the_tool_on_the_table_at_reset():
    import importlib.util as iu
    from pathlib import Path

    path = Path(__file__).parents[1] / "scripts" / "tool_hang_phases.py"
    spec = iu.spec_from_file_location("tool_hang_phases", path)
    probe = iu.module_from_spec(spec)
    spec.loader.exec_module(probe)
    env = RoboMimicEnv("tool_hang")
    try:
        env.reset(seed=3)
        for _ in range(30):  # the tool settles on the table
            env.step(np.zeros(7))
        state = probe.tool_state(env.sim_env)
        assert abs(state["tool_z"] - 0.815) < 0.005 and not state["held"] and not state["on_frame"]
        assert state["ring_dist_mm"] > 100 and state["grip_tool_mm"] > 100  # far from the bar and the hand
    finally:
        env.close()
