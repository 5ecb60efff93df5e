"""MetaWorld through the CLI: `--task` names the env for collect, train and eval; a smoke eval --compare.

The checkpoint is a tiny one trained in the test (the pipeline is what is checked, not the policy).
"""

from __future__ import annotations

import json

import pytest
from cli_helpers import run_ok, runner

from checkpoints import bundled, load_policy
from falcon_cli.bench.arms import SMOKE_STEPS
from falcon_cli.dataset import read_episodes
from falcon_cli.main import app
from falcon_cli.registry import METAWORLD_TASKS

pytest.importorskip("metaworld")
TASK = "button-press-v3"


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory) -> str:
    tmp = tmp_path_factory.mktemp("mw")
    data = tmp / "mw.zarr"
    run_ok(["collect", "metaworld", "--task", TASK, "--episodes", "2", "--out", str(data), "--workers", "1"])
    arrays, ends, attrs = read_episodes(data, ("obs", "action"))
    assert arrays["obs"].shape == (int(ends[-1]), 39) and arrays["action"].shape == (int(ends[-1]), 4)
    assert attrs["env"] == f"metaworld/{TASK}" and attrs["seeds"] == [0, 1]
    assert abs(arrays["action"]).max() <= 1.0
    out = tmp / "ckpt"
    tiny = ["--steps", "10", "--batch-size", "16", "--down-dims", "16,32,64", "--embed-dim", "16", "--threads", "1"]
    run_ok(["train", "metaworld", "--task", TASK, "--data", str(data), "--out", str(out), *tiny])
    return str(out)


def test_eval_metaworld_task_compare(tmp_path, ckpt):
    assert load_policy(ckpt).config["env"] == f"metaworld/{TASK}"
    out = tmp_path / "eval.json"
    args = ["eval", "metaworld", "--task", TASK, "--ckpt", ckpt, "--episodes", "1", "--compare", "--json", str(out)]
    run_ok([*args, "--solver", "ddim", "--steps", "4", "--workers", "1", "--threads", "1"])
    report = json.loads(out.read_text())
    assert report["env"] == f"metaworld/{TASK}" and [r["falcon"] is None for r in report["runs"]] == [True, False]
    for run in report["runs"]:
        (episode,) = run["episodes"]
        assert episode["seed"] == 100_000 and 1 <= episode["steps"] <= 500
        assert episode["success"] == (episode["steps"] < 500)  # episodes end on success, else at 500 steps


def test_checkpoint_of_another_task_is_refused(ckpt):
    result = runner.invoke(app, ["eval", "metaworld", "--task", "drawer-open-v3", "--ckpt", ckpt, "--episodes", "1"])
    assert result.exit_code == 2 and "made for env 'metaworld/button-press-v3'" in " ".join(result.output.split())


def test_task_option_errors():
    result = runner.invoke(app, ["collect", "metaworld", "--episodes", "1"])
    assert result.exit_code == 2 and "metaworld needs --task" in result.output
    result = runner.invoke(app, ["collect", "pusht", "--task", TASK, "--episodes", "1"])
    assert result.exit_code == 2 and "--task is for metaworld only" in result.output
    result = runner.invoke(app, ["eval", "metaworld", "--task", "no-such-task-v3", "--episodes", "1"])
    assert result.exit_code == 2 and "unknown MetaWorld task" in " ".join(result.output.split())
    result = runner.invoke(app, ["eval", "metaworld", "--task", TASK, "--all", "--episodes", "1"])
    assert result.exit_code == 2 and "either --task T or --all" in result.output


def test_eval_all_bundled_tasks_one_table(tmp_path):
    """`--all` runs every bundled task and sums them up beside the paper's DDIM-10 + Falcon speedups."""
    out = tmp_path / "mw.json"
    args = ["eval", "metaworld", "--all", "--episodes", "1", "--solver", "ddim", "--steps", "2", "--compare"]
    result = run_ok([*args, "--workers", "1", "--threads", "1", "--json", str(out)])
    text = " ".join(result.output.split())
    assert "falcon eval metaworld --all" in text and "4.71x" in text  # button-press, the paper's Table 9
    for task in METAWORLD_TASKS:
        assert (bundled(f"metaworld/{task}") / "config.json").exists()
        report = json.loads((tmp_path / f"mw_{task}.json").read_text())
        assert report["env"] == f"metaworld/{task}" and len(report["runs"]) == 2


def test_bench_smoke_on_a_bundled_metaworld_task(tmp_path):
    from falcon_cli.bench import bundled_envs

    assert {f"metaworld/{t}" for t in METAWORLD_TASKS} <= set(bundled_envs())
    out = tmp_path / "bench"
    run_ok(["bench", f"metaworld/{TASK}", "--smoke", "--solvers", "ddim", "--out", str(out), "--workers", "1"])
    res = json.loads((out / "bench.json").read_text())["results"][f"metaworld/{TASK}"]["ddim"]
    assert res["plain"]["summary"]["nfe_mean"] == SMOKE_STEPS["ddim"]
    assert res["equal-NFE"]["summary"]["nfe_mean"] == res["equal_nfe_steps"]
    assert (out / f"bench_metaworld-{TASK}.episodes.jsonl").exists() and (out / f"bench_metaworld-{TASK}.png").exists()
    assert f"## metaworld/{TASK}" in (out / "BENCHMARKS.md").read_text()
