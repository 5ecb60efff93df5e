"""BlockPush end to end through the CLI: collect, a tiny training, smoke eval --compare with the mode report, plot.

The checkpoint here is a tiny one trained in the test (the pipeline is what is checked, not the policy).
"""

from __future__ import annotations

import json

import pytest
from cli_helpers import run_ok as _ok
from cli_helpers import runner

from checkpoints import bundled, load_policy
from falcon_cli.dataset import read_episodes
from falcon_cli.main import app

FAST = ["--solver", "ddim", "--steps", "8", "--workers", "1"]
TINY = ["--steps", "20", "--batch-size", "16", "--down-dims", "16,32,64", "--embed-dim", "16", "--threads", "1"]


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> str:
    """Three oracle demos through `falcon collect`."""
    data = tmp_path_factory.mktemp("bp") / "bp.zarr"
    result = runner.invoke(app, ["collect", "blockpush", "--episodes", "3", "--out", str(data), "--workers", "1"])
    assert result.exit_code == 0, result.output
    arrays, ends, attrs = read_episodes(data, ("obs", "action"))
    assert arrays["obs"].shape == (int(ends[-1]), 16) and arrays["action"].shape == (int(ends[-1]), 2)
    assert len(ends) == 3 and attrs["env"] == "blockpush"
    return str(data)


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory, data) -> str:
    """A 20-step `falcon train` of a tiny UNet on the three demos."""
    out = tmp_path_factory.mktemp("bp") / "ckpt"
    result = runner.invoke(app, ["train", "blockpush", "--data", data, "--out", str(out), *TINY])
    assert result.exit_code == 0, result.output
    return str(out)


def test_abs_action_training_learns_effector_positions_and_evals_in_abs_mode(tmp_path, data):
    import torch

    out = tmp_path / "abs"
    _ok(["train", "blockpush", "--data", data, "--out", str(out), "--abs-action", *TINY])
    policy = load_policy(out)
    assert policy.config["abs_action"] is True
    arrays, _, _ = read_episodes(data, ("obs", "action"))
    target = arrays["obs"][:, 8:10] + arrays["action"]  # the commanded effector xy after each action
    norm = policy.action_normalizer.normalize(torch.from_numpy(target))
    assert norm.min() == pytest.approx(-1, abs=1e-3) and norm.max() == pytest.approx(1, abs=1e-3)
    result = _ok(["eval", "blockpush", "--ckpt", str(out), "--episodes", "1", "--no-falcon", *FAST])
    assert "p2" in result.output
    refused = runner.invoke(app, ["train", "pusht", "--data", data, "--out", str(tmp_path / "p"), "--abs-action"])
    assert refused.exit_code != 0 and "not available" in " ".join(refused.output.split())


def test_eval_compare_reports_modes_and_jsd(tmp_path, ckpt):
    out = tmp_path / "eval.json"
    result = _ok(["eval", "blockpush", "--ckpt", ckpt, "--episodes", "2", "--compare", "--json", str(out), *FAST])
    text = " ".join(result.output.split())
    assert "mode entropy (bits)" in text and "p2 (95% CI)" in text
    assert "Jensen-Shannon" in text or "JSD is undefined" in text
    report = json.loads(out.read_text())
    plain, falcon = report["runs"]
    for run in (plain, falcon):
        s = run["summary"]
        assert s["modes"]["labels"] == ["1-1", "1-2", "2-1", "2-2"]
        assert sum(s["modes"]["counts"]) + s["modes"]["no_mode"] == 2
        assert 0.0 <= s["modes"]["entropy_bits"] <= 2.0 and 0.0 <= s["p1"] <= 1.0
        for e in run["episodes"]:
            assert e["score"] in (0.0, 0.49, 0.51, 1.0)  # the sum of distinct step rewards
            assert e["p1"] == (e["score"] > 0.4) and e["success"] == e["p2"] == (e["score"] > 0.9)
            assert (e["mode"] is None) == (not e["entries"])
    assert set(report["modes_plain_vs_falcon"]) == {"jsd_bits", "jsd_ci95", "permutation_p"}


def test_modes_plot_from_an_eval_json(tmp_path, ckpt):
    out = tmp_path / "eval.json"
    _ok(["eval", "blockpush", "--ckpt", ckpt, "--episodes", "2", "--compare", "--json", str(out), *FAST])
    png = tmp_path / "modes.png"
    _ok(["plot", "modes", "blockpush", "--from-json", str(out), "--out", str(png)])
    assert png.stat().st_size > 10_000
    arms = json.loads(png.with_suffix(".json").read_text())["arms"]
    assert [a["label"] for a in arms] == ["scripted expert", "ddim-8", "ddim-8 + Falcon"]
    assert sum(arms[0]["counts"]) == 2  # the oracle reaches a mode on every seed


def test_pusht_checkpoint_is_refused_by_blockpush_eval(ckpt):
    assert load_policy(ckpt).config["env"] == "blockpush"
    result = runner.invoke(app, ["eval", "blockpush", "--ckpt", str(bundled("pusht")), "--episodes", "1", *FAST])
    assert result.exit_code == 2 and "made for env 'pusht'" in " ".join(result.output.split())


def test_eval_action_steps_override_decides_every_t_a_steps(tmp_path, ckpt):
    out = tmp_path / "eval.json"
    _ok(["eval", "blockpush", "--ckpt", ckpt, "--episodes", "1", "--action-steps", "3", "--json", str(out), *FAST])
    report = json.loads(out.read_text())
    assert report["action_steps"] == 3 and load_policy(ckpt).action_steps == 8
    (episode,) = report["runs"][0]["episodes"]
    steps = [d["step"] for d in episode["decisions"]]
    assert steps == list(range(0, episode["steps"], 3))
    refused = runner.invoke(
        app, ["eval", "blockpush", "--ckpt", ckpt, "--episodes", "1", "--action-steps", "16", *FAST]
    )
    assert refused.exit_code == 2 and "--action-steps 16" in " ".join(refused.output.split())


def test_convert_records_a_default_action_steps(tmp_path, ckpt):
    out = tmp_path / "converted"
    _ok(["convert", ckpt, str(out), "--action-steps", "2", "--half"])
    policy, original = load_policy(out), load_policy(ckpt)
    assert policy.action_steps == 2 and original.action_steps == 8
    assert policy.horizon == original.horizon and policy.config["env"] == "blockpush"
    refused = runner.invoke(app, ["convert", ckpt, str(tmp_path / "bad"), "--action-steps", "0"])
    assert refused.exit_code == 2 and not (tmp_path / "bad").exists()


def test_bundled_checkpoint_is_small_abs_action_and_runs_compare(tmp_path):
    """The shipped BlockPush policy: absolute actions, T_a 2, its Falcon defaults; a 1-episode smoke eval --compare."""
    path = bundled("blockpush")
    assert (path / "model.safetensors").stat().st_size <= 10 * 2**20
    policy = load_policy(path)
    assert policy.config["env"] == "blockpush" and policy.config["abs_action"] is True
    assert (policy.obs_dim, policy.action_dim, policy.horizon, policy.action_steps) == (16, 2, 16, 2)
    assert set(policy.recommended_falcon()) == {"ddpm", "ddim", "dpmsolver++"}
    assert policy.config["data"]["episodes"] == 2000
    out = tmp_path / "eval.json"
    _ok(["eval", "blockpush", "--episodes", "1", "--compare", "--json", str(out), *FAST])
    plain, falcon = json.loads(out.read_text())["runs"]
    assert plain["summary"]["nfe_mean"] == 8.0 and falcon["falcon"] is not None
    for run in (plain, falcon):
        (ep,) = run["episodes"]
        assert [d["step"] for d in ep["decisions"]] == list(range(0, ep["steps"], 2))
        assert ep["score"] in (0.0, 0.49, 0.51, 1.0) and ep["steps"] <= 350
