"""Franka Kitchen through the CLI: expert demos into the zarr layout, a tiny training, an eval with p1-p4.

The checkpoint is a tiny one trained in the test (the pipeline is what is checked, not the policy).
"""

from __future__ import annotations

import json

import pytest
from cli_helpers import run_ok

from checkpoints import load_policy
from falcon_cli.dataset import read_episodes

pytest.importorskip("gymnasium_robotics")


def test_collect_train_eval(tmp_path):
    data = tmp_path / "kitchen.zarr"
    run_ok(["collect", "kitchen", "--episodes", "1", "--out", str(data), "--workers", "1"])
    arrays, ends, attrs = read_episodes(data, ("obs", "action"))
    assert arrays["obs"].shape == (int(ends[-1]), 60) and arrays["action"].shape == (int(ends[-1]), 9)
    assert attrs["env"] == "kitchen" and attrs["seeds"] == [0] and abs(arrays["action"]).max() <= 1.0
    ckpt = tmp_path / "ckpt"
    tiny = ["--steps", "20", "--batch-size", "16", "--down-dims", "16,32,64", "--embed-dim", "16", "--threads", "1"]
    run_ok(["train", "kitchen", "--data", str(data), "--out", str(ckpt), *tiny])
    assert load_policy(ckpt).config["env"] == "kitchen"
    out = tmp_path / "eval.json"
    args = ["eval", "kitchen", "--ckpt", str(ckpt), "--episodes", "1", "--solver", "ddim", "--steps", "2"]
    result = run_ok([*args, "--workers", "1", "--threads", "1", "--json", str(out)])
    (episode,) = json.loads(out.read_text())["runs"][0]["episodes"]
    assert episode["steps"] == 280 and {"p1", "p2", "p3", "p4"} <= set(episode)  # a 20-step policy does nothing
    text = " ".join(result.output.split())
    assert all(f"│ {k} " in text for k in ("p1", "p2", "p3")) and "p4 (95% CI)" in text


def test_the_summary_and_the_report_carry_p1_to_p4():
    from falcon_cli.summary import progress_keys

    assert progress_keys({"p3": 1, "p1": 1, "p4": 0, "p2": 1, "pa": 0, "seed": 1}) == ["p1", "p2", "p3", "p4"]
