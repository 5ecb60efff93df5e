"""The model card's score tables are rendered from committed summaries, never typed by hand."""

from __future__ import annotations

import json

from falcon_cli.model_card import (
    CARD,
    README,
    committed_scores,
    render,
    render_card,
    render_readme,
    summarize,
    summarize_tuned,
    table,
    tasks_table,
    tuned_table,
)


def _result(env: str, solver: str, success: float, nfe: float, latency: float) -> dict:
    def summary(s, n, lat):
        return {
            "episodes": 50,
            "mean_score": s,
            "success_rate": s,
            "success_ci95": [s - 0.1, min(1.0, s + 0.05)],
            "nfe_mean": n,
            "nfe_std": 3.0,
            "speedup": 100 / n,
            "latency_ms_p50": lat,
            "latency_ms_p95": 2 * lat,
            "latency_ms_mean": lat,
            "wall_s": 99.0,  # not kept
        }

    falcon = {"epsilon": 0.2, "delta": 0.1, "k_min": 10, "buffer_size": 50, "kappa": 1, "shift": True}
    return {
        "env": env,
        "seeds": [100000, 100049],
        "action_steps": 8,
        "runs": [
            {"solver": solver, "steps": 100, "falcon": None, "summary": summary(1.0, 100.0, 400.0)},
            {"solver": solver, "steps": 100, "falcon": falcon, "summary": summary(success, nfe, latency)},
        ],
    }


def test_summary_keeps_the_measures_and_renders_a_table():
    scores = summarize(
        "lift", [_result("lift", "ddpm", 0.98, 40.0, 160.0)], "falcon eval lift ...", "cpu", "2026-12-17"
    )
    assert [r["arm"] for r in scores["rows"]] == ["plain", "Falcon (epsilon 0.2, shift)"]
    assert "wall_s" not in scores["rows"][0]["summary"]
    lines = table(scores)
    assert lines[2] == "| DDPM-100 | plain | 1.000 | 100% (90%-100%) | 100.0 | 1.00x | 1.00x | 400 / 800 ms |"
    falcon_row = "| DDPM-100 | Falcon (epsilon 0.2, shift) | 0.980 | 98% (88%-100%) | 40.0 ± 3.0 | 2.50x | 2.50x |"
    assert lines[3] == falcon_row + " 160 / 320 ms |"
    assert "`falcon eval lift ...`" in lines[-1] and "2026-12-17" in lines[-1]


def test_the_table_shows_the_progress_measures_below_the_success_one():
    result = _result("kitchen", "ddpm", 0.9, 20.0, 100.0)
    progress = ({"p1": 1.0, "p2": 1.0, "p3": 0.98}, {"p1": 1.0, "p2": 0.96})  # plain, Falcon (no p3: "-")
    for run, measured in zip(result["runs"], progress, strict=True):
        run["summary"].update(measured, p4=run["summary"]["success_rate"])
    scores = summarize("kitchen", [result], "cmd", "cpu", "2026-12-18")
    assert "p4" not in scores["rows"][0]["summary"]  # the success rate is p4 already
    lines = table(scores, "p4")
    assert lines[0].startswith("| solver | arm | mean score | p1 | p2 | p3 | p4 (95% CI) |")
    assert lines[2].startswith("| DDPM-100 | plain | 1.000 | 100% | 100% | 98% | 100% (90%-100%) |")
    assert lines[3].startswith("| DDPM-100 | Falcon (epsilon 0.2, shift) | 0.900 | 100% | 96% | - | 90% (80%-95%) |")
    blockpush = table(summarize("lift", [_result("lift", "ddim", 0.9, 12.0, 50.0)], "cmd", "cpu"), "p2")
    assert blockpush[0].startswith("| solver | arm | mean score | p2 (95% CI) |")  # no p1 in these summaries


def test_render_replaces_only_marked_blocks():
    scores = summarize("lift", [_result("lift", "ddim", 0.9, 12.0, 50.0)], "cmd", "cpu", "2026-12-17")
    card = "# card\n<!-- scores:lift -->\nold table\n<!-- /scores:lift -->\nkept\n"
    new, missing = render(card, {"lift": scores, "can": scores}, {})
    assert "old table" not in new and "| DDIM-100 | plain |" in new and new.endswith("<!-- /scores:lift -->\nkept\n")
    assert missing == ["can"]
    assert render(new, {"lift": scores}, {})[0] == new  # idempotent


def test_the_committed_card_is_rendered_from_the_committed_summaries():
    """Fails when a score table was edited by hand or a scores.json changed without `model_card render`."""
    scores = committed_scores()
    card = CARD.read_text()
    new, _ = render_card(card, scores)
    assert new == card
    readme = README.read_text()
    frontiers = [json.loads(p.read_text()) for p in sorted((README.parent / "benchmarks").glob("frontier_*.json"))]
    assert "<!-- results:overview -->" in readme and render_readme(readme, scores, frontiers) == readme
    if frontiers:  # the README's frontier sentence names every env measured
        block = readme.split("<!-- results:frontier -->")[1].split("<!-- /results:frontier -->")[0]
        assert all(s["env"] in block for s in frontiers) and "above the plain frontier on" in block
    for env, s in scores.items():
        assert s["env"] == env and s["rows"] and json.dumps(s)  # well-formed


def test_mode_tables_show_counts_entropy_and_the_jsd():
    res = _result("blockpush", "ddpm", 0.8, 30.0, 40.0)
    for run in res["runs"]:
        run["summary"]["modes"] = {"labels": ["1-1", "1-2"], "counts": [3, 7], "no_mode": 0, "entropy_bits": 0.88}
    res["modes_plain_vs_falcon"] = {"jsd_bits": 0.0321, "jsd_ci95": [0.007, 0.139], "permutation_p": 0.223}
    scores = summarize("blockpush", [res], "cmd", "cpu", "2026-12-17")
    card = "".join(f"<!-- {k}:blockpush -->\n<!-- /{k}:blockpush -->\n" for k in ("scores", "modes"))
    new, _ = render(card, {"blockpush": scores}, {"blockpush": "p2"})
    assert "| solver | arm | mean score | p2 (95% CI) |" in new
    assert "| DDPM-100 plain | 3 | 7 | 0 | 0.88 bits |  |" in new
    assert "| DDPM-100 Falcon | 3 | 7 | 0 | 0.88 bits | 0.032 bits (0.007-0.139), p = 0.22 |" in new


def test_a_family_of_task_checkpoints_renders_one_row_per_task(tmp_path):
    scores = {}
    for t, s, n in (("hammer-v3", 0.92, 8.9), ("button-press-v3", 1.0, 5.9)):
        env = f"metaworld/{t}"
        scores[env] = summarize(env, [_result(env, "ddim", s, n, 20.0)], "cmd", "cpu", "d")
    (tmp_path / "metaworld" / "hammer-v3").mkdir(parents=True)
    config = {"training": {"steps": 3806, "final_loss_ema": 0.011940}}
    (tmp_path / "metaworld" / "hammer-v3" / "config.json").write_text(json.dumps(config))
    lines = tasks_table("metaworld", scores, {"metaworld/hammer-v3": 3.25}, tmp_path)
    assert lines[0].startswith("| task | training steps (final loss) | DDIM-100 success | + Falcon success |")
    assert lines[2].startswith("| button-press-v3 | - | 100% (90%-100%) | 100% (90%-100%) | 5.9 ± 3.0 | 16.95x |")
    hammer = "| hammer-v3 | 3806 (0.0119) | 100% (90%-100%) | 92% (82%-97%) | 8.9 ± 3.0 | 11.24x | 20.00x | 3.25 |"
    assert lines[3] == hammer
    card = "<!-- tasks:metaworld -->\nold\n<!-- /tasks:metaworld -->\n"
    new, missing = render(card, scores, {}, {}, tmp_path)
    assert "old" not in new and "| hammer-v3 |" in new and missing == []
    assert render("no block\n", scores, {}, {}, tmp_path)[1] == sorted(scores, key=list(scores).index)


def test_a_tuned_checkpoint_gets_a_row_against_the_reference_and_the_hand_tuned_default(tmp_path):
    best = {
        "kind": "warm start",
        "solver": "ddim",
        "steps": 16,
        "action_steps": 2,
        "warm": {"steps": 2, "source": "chunk"},
    }
    tuning = {"best": best, "reference": "ddpm-100 plain, T_a 2", "trials": 40, "result": {"success_rate": 0.9}}
    (tmp_path / "blockpush").mkdir()
    (tmp_path / "blockpush" / "config.json").write_text(json.dumps({"tuning": tuning}))

    def one_arm(solver, steps, falcon, warm, success, nfe, ms):
        run = _result("blockpush", solver, success, nfe, ms)["runs"][1]
        run["summary"].update(nfe_per_step=nfe / 2, policy_ms_per_step=ms / 2)
        run.update(solver=solver, steps=steps, falcon=falcon, **({"warm_start": warm} if warm else {}))
        return {"env": "blockpush", "seeds": [100000, 100049], "action_steps": 2, "runs": [run]}

    tuned = one_arm("ddim", 16, None, best["warm"], 0.86, 2.2, 10.0)
    hand = one_arm("ddpm", 100, {"epsilon": 0.05, "k_min": 10, "shift": True}, None, 0.80, 27.6, 60.0)
    summary = summarize_tuned("blockpush", tuned, hand, {"tuning": tuning}, "cmd", "cpu")
    assert summary["tuned"]["arm"] == "warm start 2" and summary["hand"]["arm"] == "Falcon (shift)"
    reference = summarize("blockpush", [_result("blockpush", "ddpm", 0.8, 27.6, 60.0)], "c", "cpu")
    lines = tuned_table({"blockpush": summary}, {"blockpush": reference}, tmp_path)
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    assert cells[1:3] == ["ddim-16 warm start 2, T_a 2", "90%, 40 trials"]
    # the reference (DDPM-100 plain) at 100%; the hand-tuned default named with its solver
    assert cells[3:6] == ["86% (76%-91%)", "100% (ddpm-100 plain)", "80% (ddpm-100 Falcon (shift))"]
    assert cells[6:] == ["1.10 / 13.80", "5.0 / 30.0", "no; 6.00x"]  # 14 points below the reference, 6x faster
    reference["rows"][0]["summary"]["success_rate"] = 0.87
    cells = tuned_table({"blockpush": summary}, {"blockpush": reference}, tmp_path)[2].split("|")
    assert cells[-2].strip() == "yes; 6.00x"  # 86% is within 2 points of 87%
    other = one_arm("ddim", 6, None, None, 0.9, 6.0, 12.0)  # not what the config records
    try:
        summarize_tuned("blockpush", other, hand, {"tuning": tuning}, "cmd", "cpu")
    except ValueError as e:
        assert "ran ddim-6 plain, T_a 2, not the checkpoint's tuned configuration" in str(e)
    else:
        raise AssertionError("a result of another configuration was accepted")
    tuning["best"] = {**best, "steps": 8}  # tuned again: the test-seed rows measured ddim-16, not this
    (tmp_path / "blockpush" / "config.json").write_text(json.dumps({"tuning": tuning}))
    cells = [c.strip() for c in tuned_table({"blockpush": summary}, {"blockpush": reference}, tmp_path)[2].split("|")]
    assert cells[2] == "ddim-8 warm start 2, T_a 2" and cells[4:9] == ["-"] * 5
    assert cells[9] == "test seeds not run yet: `bash scripts/tuned.sh blockpush`"
    assert tuned_table({}, {}, tmp_path) == []
