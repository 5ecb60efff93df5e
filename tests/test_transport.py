"""RoboMimic Transport: the two-arm scripted expert's first milestones, and collect -> train -> eval on a tiny run.

The checkpoint is a tiny one trained in the test (the pipeline is what is checked, not the policy).
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from cli_helpers import collect_train_eval

if importlib.util.find_spec("robosuite") is None:
    pytest.skip("robosuite is not installed (extra 'robomimic')", allow_module_level=True)

from envs.robomimic import (
    TASKS,  # noqa: E402
    RoboMimicEnv,  # noqa: E402
)
from envs.transport_expert import TransportExpert, expert_episode  # noqa: E402


def test_the_expert_sets_the_lid_aside_and_bins_the_trash_first():
    env = RoboMimicEnv("transport")
    try:
        env.reset(seed=100000)
        expert = TransportExpert(env)
        transport = env.sim_env.transport
        start_bin = np.array(transport.lid_handle_pos)
        actions, reached = [], []
        for _ in range(180):
            actions.append(expert.act())
            _, _, _, _, info = env.step(actions[-1])
            reached.append(info["milestones"])
        lid = np.array(transport.lid_handle_pos)
        assert lid[0] < start_bin[0] - 0.3 and lid[2] < start_bin[2] - 0.1  # off the bin, down on the table
        assert transport.trash_in_trash_bin and not transport.payload_in_target_bin
        assert reached[0] == [] and reached[-1] == ["trash_in_trash_bin"]  # info latches the milestones (p1)
        first = 1 + next(t for t, r in enumerate(reached) if r)  # env steps since the reset when first held
        assert info["milestone_steps"] == {"trash_in_trash_bin": first}
        assert expert.phases[0].startswith("h_") and expert.phases[1] == "wait"  # robot0 on to the hammer
        actions = np.asarray(actions)
        assert actions.shape == (180, 14) and np.abs(actions).max() <= 1.0
        assert np.abs(np.diff(actions[:, [0, 1, 2, 7, 8, 9]], axis=0)).max() < 0.5  # smooth, no bang-bang
        # each arm's wrist stays inside its range (the yaw choices account for it)
        for arm in expert.arms:
            assert abs(float(env.sim_env.sim.data.qpos[arm.wrist_index])) < 2.85
    finally:
        env.close()


def test_the_expert_picks_the_trash_again_when_it_is_not_in_the_trash_bin():
    env = RoboMimicEnv("transport")
    try:
        env.reset(seed=100000)
        expert = TransportExpert(env)
        transport, sim = env.sim_env.transport, env.sim_env.sim
        arm = expert.arms[1]
        while not (arm.phase == "wait" and arm.phase_steps >= 15):  # the drop has settled
            env.step(expert.act())
        assert transport.trash_in_trash_bin and "retries" not in arm.memo
        # as if the cube had slipped out on the way: put it back on the target bin's floor
        trash = transport.objects["trash"]
        quat = np.array(sim.data.get_joint_qpos(trash.joints[0]))[3:]
        sim.data.set_joint_qpos(trash.joints[0], np.concatenate([transport.target_bin_pos + [0.0, 0.0, 0.03], quat]))
        sim.forward()
        for _ in range(30):
            env.step(expert.act())
        assert arm.memo["retries"] == 1 and arm.phase in ("approach", "descend")
        for _ in range(200):
            env.step(expert.act())
            if arm.phase == "wait" and arm.phase_steps > 20:
                break
        assert transport.trash_in_trash_bin and arm.memo["retries"] == 1  # binned on the second pick
    finally:
        env.close()


def test_the_expert_is_registered_and_refuses_other_tasks():
    assert TASKS["transport"].expert == "envs.transport_expert:expert_episode"
    with pytest.raises(ValueError, match="plays transport"):
        expert_episode("lift", 0)


def test_collect_train_eval(tmp_path):
    arrays = collect_train_eval(tmp_path, "transport", 59, 14, max_steps=700)
    assert abs(arrays["action"]).max() <= 1.0
