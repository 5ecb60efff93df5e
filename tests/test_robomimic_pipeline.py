"""RoboMimic through the CLI: collect into the zarr layout, a smoke eval --compare on the bundled Lift checkpoint."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest
from cli_helpers import run_ok as _ok

from checkpoints import bundled, load_policy
from falcon_cli.dataset import read_episodes

if importlib.util.find_spec("robosuite") is None:
    pytest.skip("robosuite is not installed (extra 'robomimic')", allow_module_level=True)


def test_collect_lift_writes_the_replay_buffer_layout(tmp_path):
    out = tmp_path / "lift.zarr"
    result = _ok(["collect", "lift", "--episodes", "1", "--out", str(out), "--workers", "1"])
    assert "expert success 1/1" in result.output
    arrays, ends, attrs = read_episodes(out, ("obs", "action"))
    assert arrays["obs"].shape == (int(ends[-1]), 19) and arrays["action"].shape == (int(ends[-1]), 7)
    assert attrs["env"] == "lift" and attrs["seeds"] == [0]
    assert np.abs(arrays["action"]).max() <= 1.0


def test_lift_smoke_eval_compare_on_the_bundled_checkpoint(tmp_path):
    policy = load_policy(bundled("lift"))
    assert (policy.obs_dim, policy.action_dim) == (19, 7)
    assert (bundled("lift") / "model.safetensors").stat().st_size <= 10 * 2**20
    out = tmp_path / "eval.json"
    args = ["eval", "lift", "--episodes", "1", "--compare", "--solver", "ddim", "--steps", "8", "--workers", "1"]
    _ok([*args, "--json", str(out)])
    plain, falcon = json.loads(out.read_text())["runs"]
    assert plain["summary"]["nfe_mean"] == 8.0 and falcon["falcon"] is not None
    for run in (plain, falcon):
        ep = run["episodes"][0]
        assert ep["score"] in (0.0, 1.0) and ep["success"] == (ep["score"] == 1.0)
        assert ep["steps"] <= 400 and (not ep["success"] or ep["steps"] < 400)  # ends at success


@pytest.mark.parametrize("env,obs_dim", [("can", 23), ("square", 23)])
def test_bundled_can_and_square_checkpoints(env, obs_dim):
    """Small enough to ship, made for their env, with the tuned DDPM epsilon the model card states."""
    policy = load_policy(bundled(env))
    assert policy.config["env"] == env and (policy.obs_dim, policy.action_dim) == (obs_dim, 7)
    assert (bundled(env) / "model.safetensors").stat().st_size <= 10 * 2**20
    rec = policy.recommended_falcon()
    assert rec["ddpm"]["epsilon"] == 0.1 and rec["ddpm"]["shift"] is False
    assert rec["ddim"]["epsilon"] == 0.05 and policy.config["data"]["episodes"] == 200
