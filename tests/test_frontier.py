"""`falcon bench frontier`: the grid of configurations, the plain frontier, the verdicts, the committed summaries."""

from __future__ import annotations

import json
from pathlib import Path

from cli_helpers import run_ok as _ok

from falcon_cli.bench.frontier import (
    MEASURES,
    add_verdicts,
    frontier_success,
    grid,
    plain_frontier,
    replan_steps,
    tally,
    to_confirm,
)
from falcon_cli.bench.report import (
    blocks,
    frontier_overview,
    protocol_markdown,
    render_committed,
    render_frontier_overview,
    upsert_block,
    write_markdown,
)
from falcon_cli.summary import wilson

ROOT = Path(__file__).resolve().parents[1]


def _row(label: str, kind: str, success: int, nfe: float, ms: float, n: int = 20) -> dict:
    return {
        "label": label,
        "kind": kind,
        "steps": int(label.rsplit("-", 1)[1]) if "-" in label else 16,  # ddim-4: 4 solver steps
        "summary": {
            "episodes": n,
            "success_rate": success / n,
            "success_ci95": list(wilson(success, n)),
            "nfe_mean": nfe * 8,
            "nfe_per_step": nfe,
            "policy_ms_per_step": ms,
            "latency_ms_p50": ms * 8,
            "latency_ms_p95": ms * 9,
            "reuse_rate": 0.5 if kind != "plain" else 0.0,
            "wall_s": 10.0,
        },
    }


def _rows() -> list[dict]:
    return [
        _row("ddim-1", "plain", 4, 0.125, 1.0),
        _row("ddim-4", "plain", 14, 0.5, 4.0),
        _row("ddim-8", "plain", 12, 1.0, 8.0),  # worse than a cheaper plain point: not on the frontier
        _row("ddim-16", "plain", 18, 2.0, 16.0),
        _row("falcon above", "Falcon", 20, 0.6, 30.0),  # 100%: above ddim-4's 70% (NFE) and ddim-16's 90% (wall)
        _row("falcon on", "Falcon", 15, 0.5, 4.0),
        _row("warm below", "warm start", 2, 1.5, 12.0),
    ]


def test_the_plain_frontier_is_the_best_plain_success_at_no_more_compute():
    rows = _rows()
    assert [r["label"] for r in plain_frontier(rows, "nfe")] == ["ddim-1", "ddim-4", "ddim-16"]
    assert frontier_success(rows, "nfe", 0.9) == 0.7 and frontier_success(rows, "nfe", 0.1) == 0.0
    assert frontier_success(rows, "wall", 100.0) == 0.9


def test_verdicts_per_measure_and_the_points_to_confirm():
    rows = _rows()
    add_verdicts(rows)
    by = {r["label"]: r["verdict"] for r in rows}
    assert by["falcon above"] == {"nfe": "above", "wall": "above"}  # 100% vs 90% at 30 ms: CI half-width ~0.08
    assert by["falcon on"] == {"nfe": "on", "wall": "on"}
    assert by["warm below"] == {"nfe": "below", "wall": "below"}
    assert by["ddim-8"] == {"nfe": "-", "wall": "-"} and by["ddim-4"]["nfe"] == "frontier"
    assert tally(rows, "nfe") == {"above": 1, "on": 1, "below": 1}
    assert to_confirm(rows) == {"falcon above", "falcon on", "ddim-1", "ddim-4", "ddim-16"}
    rows[4]["summary"].update(success_rate=0.6, success_ci95=list(wilson(12, 20)))  # within 70%, not 90%
    add_verdicts(rows)
    assert rows[4]["verdict"]["nfe"] == "on" and rows[4]["verdict"]["wall"] == "below"


def test_the_overview_tallies_every_env_and_sits_before_their_sections():
    rows = _rows()
    for r in rows:
        r["steps"] = int(r["label"].split("-")[1]) if r["kind"] == "plain" else 16
    add_verdicts(rows)
    flat = json.loads(json.dumps(rows))  # another env, where one plain step already succeeds every time
    flat[0]["summary"].update(success_rate=1.0, success_ci95=list(wilson(20, 20)))
    add_verdicts(flat)
    summaries = [
        {"env": "pusht", "rows": rows, "tally": {m: tally(rows, m) for m in MEASURES}, "episode_seconds": 7200},
        {"env": "lift", "rows": flat, "tally": {m: tally(flat, m) for m in MEASURES}, "episode_seconds": 3600},
    ]
    lines = frontier_overview(summaries)
    table = {line.split(" | ")[0].strip("| "): line for line in lines if line.startswith("| ")}
    assert " | 1 / 1 / 1 | " in table["pusht"] and "| 90% | ddim-16 (2.00 NFE / step) |" in table["pusht"]
    assert "falcon above: 100% (84%-100%), +30 points, 0.60 NFE / step (above)" in table["pusht"]
    assert "| 100% | ddim-1 (0.12 NFE / step) |" in table["lift"] and table["lift"].endswith("| 1.0 |")
    assert lines[-3].startswith("Falcon is above the plain frontier on 1 of 2 envs by NFE per env step (pusht)")
    assert lines[-3].endswith("success on 1 (lift): there the frontier leaves little room.")
    assert lines[-1] == (
        "The 2 envs' runs took 3.0 episode-hours together (on a 2-core machine with 2 workers, about 1.5 hours of "
        "wall-clock)."
    )
    md = upsert_block("# r\n", "frontier", "pusht", ["section"])
    md = render_frontier_overview(md, summaries)
    assert md.index("## Frontier: overview") < md.index("<!-- frontier:pusht -->")
    assert render_frontier_overview(md, summaries) == md and render_frontier_overview("# r\n", []) == "# r\n"


def test_the_grid_covers_plain_falcon_and_warm_start_at_two_replanning_rates():
    from checkpoints import bundled, load_policy

    policy = load_policy(bundled("pusht"))
    points = grid(policy)
    kinds = [p.kind for p in points]
    assert kinds.count("plain") == 8 + 8 + 4 + 4 and kinds.count("Falcon") == 9 and kinds.count("warm start") == 6
    assert len({p.label for p in points}) == len(points)
    assert {p.action_steps for p in points} == {policy.action_steps, replan_steps(policy.action_steps)} == {8, 2}
    falcon = [p for p in points if p.kind == "Falcon" and p.solver == "ddpm"]
    eps = {p.setting: p.falcon["epsilon"] for p in falcon}
    assert eps["looser"] == 2 * eps["recommended"] == 4 * eps["tighter"]
    assert len(grid(policy, smoke=True)) < 8


def test_frontier_smoke_writes_summary_plot_and_section(tmp_path):
    out = tmp_path / "fr"
    _ok(["bench", "frontier", "pusht", "--smoke", "--out", str(out), "--workers", "1"])
    summary = json.loads((out / "frontier_pusht.json").read_text())
    assert summary["smoke"] and set(summary["tally"]) == set(MEASURES)
    seeds = {r["label"]: r["summary"]["episodes"] for r in summary["rows"]}
    confirmed = {r["label"] for r in summary["rows"] if r["summary"]["episodes"] == 3}
    assert set(seeds.values()) <= {2, 3} and confirmed  # the frontier's plain points at least
    assert all(set(r["verdict"]) == set(MEASURES) for r in summary["rows"])
    assert (out / "frontier_pusht.png").stat().st_size > 10_000
    md = (out / "BENCHMARKS.md").read_text()
    assert "## Frontier: pusht" in blocks(md, "frontier")["pusht"] and "| ddim-1 plain, T_a 8 | 3 |" in md
    assert md.index("## Frontier: overview") < md.index("## Frontier: pusht")
    # the report keeps the section when `falcon bench` regenerates the rest of it
    report = {"command": "c", "date": "d", "machine": "m", "torch": "t", "threads": 1, "workers": 1, "seeds": [0]}
    write_markdown(out / "BENCHMARKS.md", {**report, "results": {}, "plots": {}})
    assert blocks((out / "BENCHMARKS.md").read_text(), "frontier") == blocks(md, "frontier")


def test_upserted_blocks_replace_in_place():
    text = upsert_block("# r\n\nmiddle\n", "frontier", "lift", ["one"])
    text = upsert_block(text, "frontier", "can", ["two"])
    text = upsert_block(text, "frontier", "lift", ["three"])
    assert (
        text.index("three") < text.index("two")
        and "one" not in text
        and list(blocks(text, "frontier"))
        == [
            "lift",
            "can",
        ]
    )


def test_the_committed_report_sections_are_rendered_from_the_committed_summaries():
    """Fails when a frontier or protocol section of BENCHMARKS.md was edited by hand or its JSON changed (fix:
    ``python -m falcon_cli.model_card render``)."""
    md = (ROOT / "BENCHMARKS.md").read_text()
    assert render_committed(md, ROOT / "benchmarks") == md
    rendered = blocks(md, "frontier")
    assert set(rendered) == {json.loads(p.read_text())["env"] for p in (ROOT / "benchmarks").glob("frontier_*.json")}
    assert len(blocks(md, "protocol")) == int(any((ROOT / "benchmarks").glob("protocol_*.json")))
    protocols = [json.loads(p.read_text()) for p in sorted((ROOT / "benchmarks").glob("protocol_*.json"))]
    if protocols:
        lines = protocol_markdown(protocols)
        assert blocks(md, "protocol")["all"] == upsert_block("", "protocol", "all", lines).lstrip("\n")


def test_variants_add_falcon_points_on_every_base_solver():
    """``--variant`` (issue 18's levers) adds Falcon points with the recommended parameters and the variant's."""
    import pytest
    import typer

    from checkpoints import bundled, load_policy
    from falcon_cli.bench.frontier import parse_bases, parse_variant, variant_points

    policy = load_policy(bundled("pusht"))
    points = variant_points(policy, [parse_variant("max_scored=2"), parse_variant("recent_only=true,action_steps=2")])
    assert [(p.solver, p.action_steps) for p in points] == [
        ("ddpm", 8), ("ddim", 8), ("dpmsolver++", 8), ("ddpm", 2), ("ddim", 2), ("dpmsolver++", 2),
    ]  # fmt: skip
    assert all(p.falcon["max_scored"] == 2 for p in points[:3]) and all(p.falcon["recent_only"] for p in points[3:])
    assert points[0].falcon["epsilon"] == policy.recommended_falcon()["ddpm"]["epsilon"]
    assert "max_scored=2" in points[0].label
    assert len({p.label for p in points + grid(policy)}) == len(points) + len(grid(policy))  # all distinct
    few = variant_points(policy, [parse_variant("base=dpmsolver-4"), parse_variant("base=ddim-2,max_scored=1")])
    assert [(p.solver, p.steps, p.label.split(" (")[0]) for p in few] == [
        ("dpmsolver++", 4, "dpmsolver++-4 Falcon recommended"), ("ddim", 2, "ddim-2 Falcon max_scored=1"),
    ]  # fmt: skip
    assert few[0].falcon == {**policy.recommended_falcon()["dpmsolver++"], **few[0].falcon}
    two = parse_bases("ddim-16,dpmsolver++-16")
    only = variant_points(policy, [parse_variant("max_scored=2"), parse_variant("base=ddim-8")], two)
    assert [(p.solver, p.steps) for p in only] == [("ddim", 16), ("dpmsolver++", 16), ("ddim", 8)]
    assert {(p.solver, p.steps) for p in grid(policy, bases=two) if p.kind == "Falcon"} == set(two)
    with pytest.raises(typer.BadParameter, match="SOLVER-STEPS"):
        parse_bases(" , ")
    for text, words in (
        ("speed=2", "KEY one of"), ("max_scored=-1", "max_scored must be >= 0"), ("", "at least one"),
        ("base=ddim", "SOLVER-STEPS"), ("base=heun-4", "SOLVER-STEPS"),
    ):  # fmt: skip
        with pytest.raises(typer.BadParameter, match=words):
            variant_points(policy, [parse_variant(text)])


def test_confirmation_follows_the_frontier_when_it_moves():
    """A plain point that confirms lower lets a dearer one onto the frontier: that one gets the seeds too."""
    from falcon_cli.bench.frontier import confirmed_rows

    def rows_for(labels: set[str]) -> list[dict]:
        cheap = _row("ddim-4", "plain", 45 if "ddim-4" in labels else 20, 0.5, 4.0, 50 if "ddim-4" in labels else 20)
        dear = _row("ddpm-10", "plain", 50 if "ddpm-10" in labels else 20, 1.2, 14.0, 50 if "ddpm-10" in labels else 20)
        rows = [_row("ddim-1", "plain", 0, 0.125, 1.0), cheap, dear]
        add_verdicts(rows)
        return rows

    calls = []

    def rerun(labels: set[str]) -> list[dict]:
        calls.append(set(labels))
        return rows_for(labels)

    rows = confirmed_rows(rows_for(set()), rerun)
    assert calls == [{"ddim-1", "ddim-4"}, {"ddim-1", "ddim-4", "ddpm-10"}]  # ddim-4 at 90%: ddpm-10 makes it
    assert {r["label"]: r["summary"]["episodes"] for r in rows} == {"ddim-1": 20, "ddim-4": 50, "ddpm-10": 50}


def test_the_levers_record_lists_every_point_tried_and_computes_the_choice(tmp_path):
    """ "What we tried" (issue 18): every non-plain point with its margins, best first; the choice is the point above
    by both measures with the largest margin, and none when no point is above by both."""
    from falcon_cli.bench.report import chosen_lever, levers_markdown, render_levers

    rows = _rows()
    add_verdicts(rows)
    summary = {"env": "pusht", "rows": rows, "seeds": {"first": 200000}, "tally": {m: tally(rows, m) for m in MEASURES}}
    lines = levers_markdown([summary])
    table = [line for line in lines if line.startswith("| pusht |")]
    assert [line.split(" | ")[1] for line in table] == ["falcon above", "falcon on", "warm below"]
    assert "| +30 | +10 | above | above |" in table[0]  # 100% vs ddim-4's 70% (NFE) and ddim-16's 90% (wall)
    assert "Choice: **falcon above** (100% (84%-100%), +30 points at 0.60 NFE per env step). Not yet" in "\n".join(
        lines
    )
    assert (
        "All envs together: Falcon is above the plain frontier on 1 of 1 envs by NFE per env step (pusht)"
        in "\n".join(lines)
    )
    test = json.loads(json.dumps(summary))  # the same point on the test seeds, where it does worse
    test["rows"][4]["summary"].update(success_rate=0.7, success_ci95=list(wilson(14, 20)))
    add_verdicts(test["rows"])
    text = "\n".join(levers_markdown([summary], tests={"pusht": test}))
    assert (
        "On the test seeds (20 from 200000, the committed frontier): 70% (48%-85%) at 0.60 NFE per env step, " in text
    )
    assert "+0 points, verdict on (NFE) / below (wall-clock)." in text
    rows[4]["verdict"]["wall"] = "on"
    assert chosen_lever(rows) is None
    assert "Choice: none" in "\n".join(levers_markdown([summary]))
    assert render_levers("# r\n", tmp_path) == "# r\n"  # no lever summaries: unchanged
    (tmp_path / "frontier_pusht.json").write_text(json.dumps(summary))
    md = render_levers("# r\n", tmp_path)
    assert md.count("<!-- levers:all -->") == 1 and render_levers(md, tmp_path) == md
