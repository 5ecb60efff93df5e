"""`--protocol paper`: Diffusion Policy's runner (the task's full horizon, decisions after success counted) against
ours (an episode ends at success): the same episode up to the first success, then only the NFE differs."""

from __future__ import annotations

import json

import numpy as np
from cli_helpers import run_ok as _ok

from checkpoints import bundled
from falcon_cli.bench.arms import SMOKE_HORIZON, SMOKE_STEPS
from falcon_cli.runner import RunSpec, run_episode

DECISION = ("step", "nfe", "start_index", "source_step")


def _episode(env: str, spec: RunSpec, seed: int = 100000) -> dict:
    return run_episode((env, str(bundled(env)), spec.__dict__, seed, 1, None))


def test_paper_protocol_runs_the_full_horizon_and_agrees_until_success():
    falcon = {"epsilon": 0.05, "delta": 0.1, "k_min": 10, "buffer_size": 50, "kappa": 1.0, "shift": True}
    ours = _episode("lift", RunSpec("ddim", 8, falcon))
    paper = _episode("lift", RunSpec("ddim", 8, falcon, extra={"protocol": "paper"}))
    assert ours["success"] and paper["success"] and ours["success_step"] == paper["success_step"]
    assert ours["steps"] == ours["actions"] == ours["success_step"] < 400  # ended at success
    assert paper["steps"] == paper["actions"] == 400  # robomimic's envs never end: the full horizon
    assert len(paper["decisions"]) == 50 and paper["score"] == ours["score"] == 1.0

    def rows(decisions):
        return [[d[k] for k in DECISION] for d in decisions]

    assert rows(paper["decisions"][: len(ours["decisions"])]) == rows(ours["decisions"])


def test_a_done_env_is_frozen_while_the_policy_runs_to_the_horizon():
    """PushT is done at success in Diffusion Policy's env too: the runner stops stepping it, not the policy."""
    # the block on the goal (the state's block position is its body's, 31.8 / 13.2 px from the reported pose)
    solved = [100.0, 100.0, 256 - 31.81980515, 256 - 13.18019485, np.pi / 4]
    extra = {"reset_to_state": solved, "max_steps": 24}
    ours = _episode("pusht", RunSpec("ddim", 2, None, extra=extra))
    paper = _episode("pusht", RunSpec("ddim", 2, None, extra={**extra, "protocol": "paper"}))
    assert ours["success"] and ours["steps"] == ours["actions"] == 1 and len(ours["decisions"]) == 1
    assert paper["success"] and paper["steps"] == 1 and paper["actions"] == 24 and len(paper["decisions"]) == 3
    assert paper["success_step"] == ours["success_step"] == 1


def test_protocol_command_smoke_writes_the_summary_and_its_section(tmp_path):
    out = tmp_path / "proto"
    _ok(["bench", "protocol", "pusht", "--smoke", "--solver", "ddim", "--out", str(out), "--workers", "1"])
    summary = json.loads((out / "protocol_pusht.json").read_text())
    horizon, steps = SMOKE_HORIZON, SMOKE_STEPS["ddim"]
    assert summary["success_agrees"] == 2 and summary["horizon"] == horizon and summary["steps"] == steps
    assert set(summary["rows"]) == {"success", "paper"} and summary["rows"]["paper"]["decisions"] == 2 * horizon // 8
    assert "nfe_per_step" in summary["rows"]["paper"] and summary["command"].startswith("falcon bench protocol pusht")
    md = (out / "BENCHMARKS.md").read_text()
    assert "<!-- protocol:all -->" in md and "## Paper protocol" in md and f"| pusht | ddim-{steps} Falcon |" in md


def test_eval_records_the_protocol(tmp_path):
    path = tmp_path / "e.json"
    args = ["eval", "pusht", "--solver", "ddim", "--steps", "2", "--no-falcon", "--episodes", "1", "--workers", "1"]
    out = _ok([*args, "--protocol", "paper", "--json", str(path)]).output
    assert "paper protocol, 300 steps" in out
    record = json.loads(path.read_text())
    assert record["protocol"] == "paper"
    episode = record["runs"][0]["episodes"][0]
    assert episode["actions"] == 300 and record["runs"][0]["summary"]["nfe_per_step"] == 2 * 38 / 300
