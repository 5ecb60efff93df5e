"""PushT end to end through the CLI: tiny training, eval --compare on the bundled checkpoint, resume, plots, errors."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from cli_helpers import run_ok as _ok
from cli_helpers import runner

from checkpoints import CheckpointError, bundled, load_policy
from envs.pusht_expert import expert_episode
from falcon_cli.dataset import append_episodes
from falcon_cli.main import app

FAST = ["--solver", "ddim", "--steps", "8", "--workers", "1"]


def test_tiny_training_run_gives_a_loadable_checkpoint(tmp_path):
    data = tmp_path / "demos.zarr"
    append_episodes(
        data, [expert_episode(s) for s in (0, 1)], ("state", "keypoint", "action"), {"seeds": [0, 1], "expert": "test"}
    )
    out = tmp_path / "ckpt"
    _ok(
        [
            "train",
            "pusht",
            "--data",
            str(data),
            "--out",
            str(out),
            "--steps",
            "20",
            "--batch-size",
            "16",
            "--down-dims",
            "16,32,64",
            "--embed-dim",
            "16",
        ]
    )
    policy = load_policy(out)
    assert (policy.obs_dim, policy.action_dim, policy.horizon) == (20, 2, 16)
    assert policy.config["data"]["episodes"] == 2 and policy.config["training"]["steps"] == 20
    assert (out / "train_log.csv").read_text().count("\n") >= 1


def test_eval_compare_on_bundled_checkpoint(tmp_path):
    out = tmp_path / "eval.json"
    result = _ok(["eval", "pusht", "--episodes", "2", "--compare", "--json", str(out), *FAST])
    assert "NFE speedup" in result.output
    report = json.loads(out.read_text())
    plain, falcon = report["runs"]
    assert plain["falcon"] is None and falcon["falcon"]["epsilon"] > 0
    assert [e["seed"] for e in plain["episodes"]] == [100000, 100001] == [e["seed"] for e in falcon["episodes"]]
    assert plain["summary"]["nfe_mean"] == 8.0
    for key in ("mean_score", "success_rate", "nfe_mean", "nfe_std", "speedup", "latency_ms_p50", "latency_ms_p95"):
        assert key in falcon["summary"]
    decisions = falcon["episodes"][0]["decisions"]
    assert decisions[0]["nfe"] == 8 and all(d["nfe"] == d["nfe_denoise"] + d["nfe_score"] for d in decisions)


def test_eval_warm_start_runs_beside_plain_and_refuses_what_it_cannot_do(tmp_path):
    """``--warm-start K``: the warm-start arm instead of Falcon's (K solver steps after a first full chain, no scoring
    call), with ``--compare`` beside plain on the same seeds; K above the solver's steps, or Falcon asked for too,
    is a one-line error with exit code 2."""
    out = tmp_path / "warm.json"
    result = _ok(["eval", "pusht", "--episodes", "1", "--warm-start", "2", "--compare", "--json", str(out), *FAST])
    assert "ddim-8 warm start 2" in result.output and "Falcon parameters" not in result.output
    plain, warm = json.loads(out.read_text())["runs"]
    assert "warm_start" not in plain and warm["warm_start"] == {"steps": 2, "source": "chunk"}
    assert plain["falcon"] is None and warm["falcon"] is None
    decisions = warm["episodes"][0]["decisions"]
    assert [d["nfe"] for d in decisions[:3]] == [8, 2, 2] and decisions[1]["source_step"] == 0
    assert all(d["nfe_score"] == 0 for d in decisions)
    assert warm["summary"]["nfe_mean"] < plain["summary"]["nfe_mean"] == 8.0
    for args, words in (
        (["--warm-start", "9"], "at most the solver's 8 steps, got 9"),
        (["--warm-start", "2", "--falcon"], "--warm-start replaces Falcon"),
    ):
        bad = runner.invoke(app, ["eval", "pusht", "--episodes", "1", *FAST, *args])
        assert bad.exit_code == 2 and words in " ".join(bad.output.replace("│", " ").split()), bad.output


def test_resume_keeps_finished_episodes(tmp_path):
    out = tmp_path / "eval.json"
    _ok(["eval", "pusht", "--episodes", "2", "--no-falcon", "--json", str(out), *FAST])
    log = tmp_path / "eval.json.episodes.jsonl"
    first = log.read_text().splitlines()
    assert len(first) == 2
    log.write_text(first[0] + "\n" + first[1][: len(first[1]) // 2])  # as if killed while writing episode 2
    _ok(["eval", "pusht", "--episodes", "2", "--no-falcon", "--json", str(out), "--resume", *FAST])
    lines = []
    for x in log.read_text().splitlines():
        try:
            lines.append(json.loads(x))
        except json.JSONDecodeError:
            pass  # the line cut by the interruption stays behind, unreadable
    assert [rec["episode"]["seed"] for rec in lines] == [100000, 100001]
    report = json.loads(out.read_text())
    assert report["runs"][0]["episodes"][0] == json.loads(first[0])["episode"]


def test_plots_are_written(tmp_path):
    div = tmp_path / "div.png"
    _ok(
        [
            "plot",
            "diversity",
            "pusht",
            "--rollouts",
            "2",
            "--solver",
            "ddim",
            "--steps",
            "8",
            "--out",
            str(div),
            "--workers",
            "1",
        ]
    )
    assert div.stat().st_size > 10_000
    measures = json.loads(div.with_suffix(".json").read_text())["arms"]
    assert len(measures) == 3 and all(0 <= m["share_left"] <= 1 for m in measures)
    starts = tmp_path / "starts.png"
    _ok(["plot", "starts", "pusht", "--solver", "ddim", "--steps", "8", "--out", str(starts)])
    assert starts.stat().st_size > 10_000


def test_wrong_env_and_corrupt_checkpoints_are_refused(tmp_path):
    other = tmp_path / "other"
    shutil.copytree(bundled("pusht"), other)
    cfg = json.loads((other / "config.json").read_text())
    cfg["env"] = "blockpush"
    (other / "config.json").write_text(json.dumps(cfg))
    result = runner.invoke(app, ["eval", "pusht", "--ckpt", str(other), "--episodes", "1", *FAST])
    assert result.exit_code == 2 and "made for env 'blockpush'" in " ".join(result.output.split())
    broken = tmp_path / "broken"
    shutil.copytree(bundled("pusht"), broken)
    weights = (broken / "model.safetensors").read_bytes()
    (broken / "model.safetensors").write_bytes(weights[: len(weights) // 2])
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        load_policy(broken)
    (broken / "config.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        load_policy(broken)
    with pytest.raises(CheckpointError, match="not found"):
        load_policy(tmp_path / "nope")


def test_bundled_checkpoint_is_small_and_records_falcon_defaults():
    path = bundled("pusht")
    assert (path / "model.safetensors").stat().st_size <= 10 * 2**20
    policy = load_policy(path)
    rec = policy.recommended_falcon()
    assert set(rec) == {"ddpm", "ddim", "dpmsolver++"}
    assert np.isfinite(policy.config["training"]["final_loss_ema"])
