"""`falcon bench quality`: plain and Falcon with the same parameters along a ladder of checkpoints, and the report
section it renders."""

from __future__ import annotations

import json
import shutil

from cli_helpers import run_ok as _ok
from typer.testing import CliRunner

from checkpoints import bundled
from falcon_cli.bench.arms import SMOKE_STEPS
from falcon_cli.bench.quality import quality_markdown, quality_verdict, trend
from falcon_cli.common import falcon_params
from falcon_cli.main import app


def _rung(name: str, steps: int, loss: float, speedup: float, reuse: float, wall: float) -> dict:
    arm = {"success_rate": 0.9, "success_ci95": [0.8, 0.95], "nfe_mean": 100 / speedup, "speedup": speedup}
    return {
        "name": name, "training": {"steps": steps, "minutes": steps / 100, "final_loss": loss},
        "plain": {**arm, "speedup": 1.0, "reuse_rate": 0.0}, "falcon": {**arm, "reuse_rate": reuse},
        "wall_speedup": wall,
    }  # fmt: skip


def test_verdict_reads_the_trend_off_the_ladder():
    summary = {
        "env": "lift", "solver": "ddpm", "steps": 100, "command": "falcon bench quality lift", "date": "d",
        "machine": "m", "falcon": {}, "rungs": [
            _rung("lift_2500", 2500, 0.008, 2.0, 0.6, 1.7), _rung("lift", 5000, 0.005, 2.5, 0.7, 1.7),
            _rung("lift_10000", 10000, 0.004, 3.1, 0.8, 2.4),
        ],
    }  # fmt: skip
    text = quality_verdict(summary)
    assert "4.0x the training steps" in text and "NFE speedup rises (2.00x -> 3.10x)" in text
    assert "reuse rate rises (60% -> 80%)" in text and "wall-clock speedup rises (1.70x -> 2.40x)" in text
    lines = quality_markdown([summary])
    assert lines[0].startswith("## Policy quality") and sum(line.startswith("| lift |") for line in lines) == 3
    assert trend([3.0, 2.0]) == "falls" and trend([1.0, 1.01]) == "flat" and trend([1.0, 2.0, 1.0]) == "mixed"


def test_quality_smoke_runs_each_rung_with_the_same_parameters(tmp_path):
    second = tmp_path / "pusht_more"
    shutil.copytree(bundled("pusht"), second)
    config = json.loads((second / "config.json").read_text())
    config["training"]["steps"] *= 2
    (second / "config.json").write_text(json.dumps(config))
    out = tmp_path / "q"
    args = ["bench", "quality", "pusht", "--ckpt", str(bundled("pusht")), "--ckpt", str(second), "--smoke"]
    _ok([*args, "--solver", "ddim", "--out", str(out)])
    summary = json.loads((out / "quality_pusht.json").read_text())
    assert [r["name"] for r in summary["rungs"]] == ["pusht", "pusht_more"]
    steps = [r["training"]["steps"] for r in summary["rungs"]]
    assert steps[1] == 2 * steps[0] and summary["steps"] == SMOKE_STEPS["ddim"] and summary["seeds"][0] == 200000
    from checkpoints import load_policy

    assert summary["falcon"] == falcon_params(load_policy(bundled("pusht")), "ddim", {})
    for rung in summary["rungs"]:
        assert rung["plain"]["reuse_rate"] == 0.0 and rung["falcon"]["decisions"] == 4  # 2 episodes x 2 decisions
    md = (out / "BENCHMARKS.md").read_text()
    assert "<!-- quality:all -->" in md and "| pusht | pusht_more |" in md and "2.0x the training steps" in md


def test_quality_needs_a_ladder():
    result = CliRunner().invoke(app, ["bench", "quality", "pusht", "--ckpt", str(bundled("pusht"))])
    assert result.exit_code == 2 and "at least two checkpoints" in result.output and "Traceback" not in result.output
