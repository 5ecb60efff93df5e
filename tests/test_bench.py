"""`falcon bench --smoke` and `falcon bench ablate --smoke`: the five arms, their NFE relations, the reports."""

from __future__ import annotations

import json
import math

from cli_helpers import run_ok as _ok

from falcon_cli.bench.arms import SMOKE_STEPS


def test_bench_smoke_runs_five_arms_and_writes_the_reports(tmp_path):
    out = tmp_path / "bench"
    _ok(["bench", "pusht", "--smoke", "--solvers", "ddim", "--out", str(out), "--workers", "1"])
    report = json.loads((out / "bench.json").read_text())
    res = report["results"]["pusht"]["ddim"]
    assert set(res) >= {"plain", "Falcon", "Falcon shift", "equal-NFE", "warm start"}
    rec = res[res["recommended"]]["summary"]
    k = res["equal_nfe_steps"]
    assert k == min(SMOKE_STEPS["ddim"], math.ceil(rec["nfe_mean"]))  # equal NFE, at most the plain steps
    assert res["plain"]["summary"]["nfe_mean"] == SMOKE_STEPS["ddim"] and res["equal-NFE"]["summary"]["nfe_mean"] == k
    assert res["Falcon"]["spec"]["falcon"]["shift"] is False and res["Falcon shift"]["spec"]["falcon"]["shift"]
    warm = json.loads((out / "bench_pusht.episodes.jsonl").read_text().splitlines()[-1])["episode"]
    assert [d["nfe"] for d in warm["decisions"]] == [SMOKE_STEPS["ddim"]] + [k] * (len(warm["decisions"]) - 1)
    md = (out / "BENCHMARKS.md").read_text()
    assert "`falcon bench pusht --episodes 2" in md and "--smoke`" in md and "| warm start" in md and "Checks:" in md
    assert (out / "bench_pusht.png").stat().st_size > 10_000
    # a rerun resumes from the episode log instead of running the episodes again
    lines = len((out / "bench_pusht.episodes.jsonl").read_text().splitlines())
    _ok(["bench", "pusht", "--smoke", "--solvers", "ddim", "--out", str(out), "--workers", "1"])
    assert len((out / "bench_pusht.episodes.jsonl").read_text().splitlines()) == lines


def test_ablate_smoke_epsilon_and_selection(tmp_path):
    out = tmp_path / "abl"
    base = ["bench", "ablate", "pusht", "--smoke", "--solver", "ddim", "--out", str(out), "--workers", "1"]
    _ok([*base, "--param", "epsilon", "--values", "0,10"])
    rows = json.loads((out / "ablate_pusht_epsilon.json").read_text())["rows"]
    assert [r["label"] for r in rows] == ["plain", "epsilon=0", "epsilon=10"]
    assert rows[1]["summary"]["speedup"] < 1.0  # no candidate ever: full chains plus the scoring call
    assert rows[2]["summary"]["speedup"] > 1.0  # every scored latent is a candidate
    _ok([*base, "--param", "selection"])
    rows = json.loads((out / "ablate_pusht_selection.json").read_text())["rows"]
    assert [r["label"] for r in rows] == ["plain", "adaptive", "K/2", "K/5"]
    assert rows[2]["spec"]["warm"] == {"steps": 8, "source": "chain"} and rows[3]["spec"]["warm"]["steps"] == 3
    assert (out / "ablate_pusht_selection.png").stat().st_size > 10_000
    assert rows[3]["summary"]["nfe_mean"] < rows[2]["summary"]["nfe_mean"] < 16  # K/5 restarts lower than K/2
    result = json.loads((out / "ablate_pusht_selection.json").read_text())
    assert result["command"].startswith("falcon bench ablate pusht --param selection --values adaptive,K/2,K/5")
    assert result["png"].endswith("ablate_pusht_selection.png")


def test_ablation_tables_go_into_the_benchmark_report():
    from falcon_cli.bench import ablation_markdown

    def row(label, success, nfe, latency):
        return {
            "label": label,
            "summary": {
                "success_rate": success,
                "success_ci95": [success - 0.1, success],
                "mean_score": success,
                "nfe_mean": nfe,
                "speedup": 100 / nfe,
                "latency_ms_mean": latency,
            },
        }

    abl = {
        "env": "lift",
        "solver": "ddpm",
        "steps": 100,
        "param": "score_stride",
        "command": "falcon bench ablate lift --param score_stride",
        "png": "results/bench/ablate_lift_score_stride.png",
        "rows": [row("plain", 1.0, 100, 200.0), row("score_stride=2", 0.9, 50, 80.0)],
    }
    lines = ablation_markdown([abl])
    assert lines[0] == "## Ablations" and "### lift, ddpm-100: score_stride" in lines
    assert "![ablation of score_stride](ablate_lift_score_stride.png)" in lines
    assert "| score_stride=2 | 90% (80%-90%) | 0.900 | 50.0 | 2.00x | 2.50x | 0.0 |" in lines
    assert ablation_markdown([]) == []


def test_steps_option_and_the_papers_figures_at_the_same_steps():
    import pytest
    import typer

    from falcon_cli.bench import paper_figure, parse_steps

    assert parse_steps("") == {"ddpm": 100, "ddim": 16, "dpmsolver++": 16}
    assert parse_steps("ddim=10, dpmsolver=20") == {"ddpm": 100, "ddim": 10, "dpmsolver++": 20}
    for bad in ("ddim", "ddim=0", "euler=4", "ddim=x"):
        with pytest.raises(typer.BadParameter):
            parse_steps(bad)
    assert paper_figure("square", "ddpm", 100)["speedup"] == 2.70
    assert paper_figure("metaworld/hammer-v3", "ddim", 10)["speedup"] == 3.25
    assert paper_figure("metaworld/hammer-v3", "ddim", 16) == {}  # the paper's MetaWorld figures are DDIM-10
    assert paper_figure("pusht", "ddpm", 100) == {}
