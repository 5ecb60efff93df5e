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


def test_a_spread_grasp_holds_the_tool_off_its_grip_centre_and_still_hangs_it():
    env = RoboMimicEnv("tool_hang")
    try:
        env.reset(seed=3)
        expert = ToolHangExpert(env, grasp_spread=0.02, seed=3)
        assert abs(expert.grasp_along - 0.0195) < 1e-4  # the draw of the class doctest
        info: dict = {}
        held = None  # the hand in the tool's frame, as recorded after the lift
        for _ in range(TASKS["tool_hang"].max_steps):
            _, _, terminated, _, info = env.step(expert.act())
            if held is None and expert.phase == "t_carry":
                held = expert.memo["held"][0]
            if terminated or info["is_success"]:
                break
        assert held is not None and abs(held[0] - expert.grasp_along) < 0.004  # along the grip, where it was drawn
        assert info["is_success"]
    finally:
        env.close()
    with pytest.raises(ValueError, match="grasp_spread must be in"):
        ToolHangExpert(env, grasp_spread=0.05)


def test_collect_records_the_grasp_spread_and_tool_only_noise_and_refuses_them_where_unsupported(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    import falcon_cli.collect as collect
    from falcon_cli.dataset import read_episodes
    from falcon_cli.main import app

    given = []  # the expert options each batch ran with

    def fake_expert(episode_fn, seeds, workers, label):
        given.append(episode_fn.keywords)
        ep = {"obs": np.zeros((4, 53), np.float32), "action": np.zeros((4, 7), np.float32), "steps": 4}
        return [{**ep, "seed": s, "success": True} for s in seeds]

    monkeypatch.setattr(collect, "run_expert", fake_expert)
    runner = CliRunner()
    out = tmp_path / "th.zarr"
    args = ["collect", "tool_hang", "--episodes", "2", "--out", str(out), "--seed", "5"]
    result = runner.invoke(app, [*args, "--grasp-spread", "0.02"])
    assert result.exit_code == 0, result.output
    assert given == [{"grasp_spread": 0.02}]
    assert read_episodes(out, ("obs",))[2]["grasp_spread"] == [{"seeds": [5, 6], "episodes": 2, "spread": 0.02}]
    result = runner.invoke(app, [*args[:-2], "--noise", "0.1", "--noise-tool-only"])  # appends from seed 7
    assert result.exit_code == 0, result.output
    assert given[-1] == {"noise": 0.1, "noise_prob": 0.3, "noise_tool_only": True}
    batch = {"seeds": [7, 8], "episodes": 2, "noise": 0.1, "prob": 0.3, "phases": "tool"}
    assert read_episodes(out, ("obs",))[2]["perturbed"] == [batch]
    for bad, message in [
        (["--grasp-spread", "0.05"], "must be in (0, 0.03]"),
        (["--noise-tool-only"], "needs --noise > 0"),
    ]:
        result = runner.invoke(app, [*args, *bad])
        assert result.exit_code == 2 and message in result.output, result.output
    pusht = ["collect", "pusht", "--episodes", "1", "--out", str(tmp_path / "p.zarr")]
    result = runner.invoke(app, [*pusht, "--grasp-spread", "0.02"])
    assert result.exit_code == 2 and "not supported by the pusht expert" in result.output
    result = runner.invoke(app, [*pusht, "--noise", "1", "--noise-tool-only"])
    assert result.exit_code == 2 and "not supported by the pusht expert" in result.output
