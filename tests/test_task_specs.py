"""Each task declared once beside its env: the Gymnasium registration, the CLI lookup, the DP loader's task map,
help texts and the paper's figures all read the same ``TaskSpec``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import typer

import envs
from envs import task_spec, task_specs
from envs.task_spec import TaskSpec
from falcon_cli.registry import cli_name, env_name, envs_help, eval_envs, get_task

ROOT = Path(__file__).resolve().parents[1]


def test_every_spec_registers_its_env_with_its_horizon():
    for spec in [*task_specs().values(), task_spec("metaworld/hammer-v3")]:
        gs = gym.spec(spec.env_id)
        assert gs.max_episode_steps == spec.max_steps, spec.name
        assert gs.entry_point == spec.entry_point
        assert dict(gs.kwargs) == dict(spec.register_kwargs)


@pytest.mark.parametrize("name", ["pusht", "blockpush"])
def test_spec_dims_are_the_envs(name):
    """The declared dims are what the env gives and takes (the 2D envs are cheap to build)."""
    spec = task_spec(name)
    env = gym.make(spec.env_id, **spec.env_kwargs)
    obs, _ = env.reset(seed=0)
    assert spec.obs_from_env(obs).shape == (spec.obs_dim,)
    assert env.action_space.shape == (spec.action_dim,)
    env.close()
    wrapped = spec.make_env()  # what falcon eval acts on: the policy's observations at reset and at every step
    obs, _ = wrapped.reset(seed=0)
    assert obs.shape == (spec.obs_dim,) and wrapped.observation_space.shape == (spec.obs_dim,)
    assert wrapped.step(wrapped.action_space.sample())[0].shape == (spec.obs_dim,)
    with pytest.raises(ValueError, match="protocol must be"):
        spec.make_env("fixed-horizon")


def test_the_paper_protocol_env_runs_past_success():
    """``make_env("paper")`` applies the task's paper_env_kwargs (robomimic's envs do not end at success there)."""
    spec = task_spec("lift")
    ours, paper = spec.make_env(), spec.make_env("paper")
    assert ours.unwrapped.terminate_on_success and not paper.unwrapped.terminate_on_success
    assert paper.reset(seed=0)[0].shape == (spec.obs_dim,)
    ours.close(), paper.close()


def test_import_envs_imports_no_simulator():
    code = (
        "import sys, envs; envs.task_specs(); envs.task_spec('metaworld/hammer-v3');"
        "bad = [m for m in ('pymunk', 'shapely', 'robosuite', 'metaworld', 'mujoco') if m in sys.modules];"
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, timeout=60)


def test_the_cli_registry_is_a_lookup_over_the_specs():
    assert eval_envs() == list(task_specs())
    assert get_task("lift") is task_specs()["lift"]
    assert (
        envs_help(with_expert=True)
        == envs_help()
        == ("pusht, blockpush, lift, can, square, transport, tool_hang, kitchen, metaworld")
    )
    assert env_name("metaworld", "hammer-v3") == "metaworld/hammer-v3" and cli_name("metaworld/hammer-v3") == (
        "metaworld --task hammer-v3"
    )
    with pytest.raises(typer.BadParameter, match="unknown env 'nope'"):
        get_task("nope")
    with pytest.raises(KeyError):
        task_spec("nope")


def test_an_env_without_an_expert_is_refused_where_one_is_needed(monkeypatch):
    import dataclasses

    from envs import robomimic

    monkeypatch.setitem(robomimic.TASKS, "tool_hang", dataclasses.replace(robomimic.TASKS["tool_hang"], expert=None))
    assert "tool_hang" in envs_help() and "tool_hang" not in envs_help(with_expert=True)
    get_task("tool_hang")  # evaluating needs no expert
    with pytest.raises(typer.BadParameter, match="tool_hang has no scripted expert; envs with one: pusht, "):
        get_task("tool_hang", need_expert=True)
    with pytest.raises(LookupError, match="no scripted expert"):
        task_spec("tool_hang").expert_episode  # noqa: B018


def test_experts_resolve_lazily_and_pickle():
    import pickle

    fn = task_spec("lift").expert_episode
    assert fn.args == ("lift",) and pickle.loads(pickle.dumps(fn)).func is fn.func
    assert task_spec("pusht").expert_episode.__name__ == "expert_episode"


def test_dp_task_names_map_to_our_envs():
    from checkpoints.dp_loader import dp_task_env

    assert dp_task_env("square_lowdim") == ("square", "state")
    assert dp_task_env("pusht_lowdim") == ("pusht", "keypoints")
    assert dp_task_env("kitchen_lowdim") == ("kitchen", "state")  # DP's kitchen checkpoints: falcon/Kitchen-v0
    assert dp_task_env("tool_hang_lowdim") == ("tool_hang", "state")
    names = [n for s in task_specs().values() for n in s.dp_tasks]
    assert len(names) == len(set(names))  # one env per DP task


def test_paper_figures_live_in_the_spec():
    assert task_spec("lift").paper_figure("ddpm", 100)["speedup"] == 7.78
    assert task_spec("lift").paper_figure("ddpm", 50) == {}
    assert task_spec("blockpush").paper_figure("ddpm", 100)["plain_success"] == 0.94
    assert task_spec("metaworld/pick-place-v3").paper == {}


def test_blockpush_outcome_and_modes_from_the_spec():
    spec = task_spec("blockpush")
    info = {"entries": [(1, 0), (0, 1)]}
    out = spec.outcome([0.0, 0.49, 0.51], info)
    assert out["p2"] and out["mode"] == "2-1" == spec.mode_of(info) and out["mode"] in spec.modes
    assert spec.success_name == "p2" and spec.score([0.0, 0.49, 0.49]) == pytest.approx(0.49)


def test_a_new_task_is_one_spec():
    """What adding an env takes: a spec (here a toy one) is all the lookups need."""
    spec = TaskSpec(
        name="toy",
        env_id="falcon/Toy-v0",
        entry_point="gymnasium.envs.classic_control:CartPoleEnv",
        obs_dim=4,
        action_dim=1,
        max_steps=20,
        success_rule="never",
        paper={"ddpm": {"steps": 100, "speedup": 3.0}},
    )
    envs._register(spec)
    env = gym.make("falcon/Toy-v0")
    assert env.spec.max_episode_steps == 20 and spec.obs_from_env(np.zeros(4)).shape == (4,)
    assert spec.paper_figure("ddpm", 100)["speedup"] == 3.0 and not spec.has_expert
    with pytest.raises(TypeError):
        spec.env_kwargs["x"] = 1  # specs are read-only
