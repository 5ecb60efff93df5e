"""The checkpoints kept in training (``checkpoints/ENV/in_training``): each loads as a policy for its env, is within
the 10 MB limit, and carries the joined training log of its stages, so a later stage can continue it with
``falcon train ENV --init`` on a machine that keeps neither the demos nor ``results/``."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from checkpoints import bundled, load_policy
from envs import task_spec
from falcon_cli.common import IN_TRAINING

ROOT = Path(__file__).resolve().parents[1]
STAGED = sorted(p.parent.name for p in (ROOT / "checkpoints").glob(f"*/{IN_TRAINING}"))


def test_the_in_training_checkpoints_are_the_three_below_their_targets():
    assert STAGED == ["kitchen", "tool_hang", "transport"]


@pytest.mark.parametrize("env", STAGED)
def test_an_in_training_checkpoint_loads_for_its_env_with_its_training_log(env):
    path = bundled(env) / IN_TRAINING
    assert not (bundled(env) / "config.json").exists()  # not the env's default until it reaches its target
    policy = load_policy(path)
    spec = task_spec(env)
    assert (policy.obs_dim, policy.action_dim) == (spec.obs_dim, spec.action_dim)
    assert (path / "model.safetensors").stat().st_size <= 10 * 2**20
    with open(path / "train_log.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["stage", "step", "loss", "lr", "elapsed_s"]
    steps = [int(r["step"]) for r in rows]
    assert steps == sorted(steps) and int(rows[-1]["stage"]) >= 2
