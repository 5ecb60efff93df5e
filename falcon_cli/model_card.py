"""The model card's score tables, generated from committed summaries instead of transcribed by hand.

``summarize`` turns `falcon eval --compare --json` results (git-ignored, with every episode) into a small
``checkpoints/ENV/scores.json`` (committed: the command, seeds, date, machine and each arm's summary measures);
``render`` writes each env's table into ``checkpoints/README.md`` between ``<!-- scores:ENV -->`` and
``<!-- /scores:ENV -->`` (and its mode table between ``<!-- modes:ENV -->`` markers); a family of one-task
checkpoints (``metaworld/T``) gets one row per task between ``<!-- tasks:metaworld -->`` markers.
``bash scripts/modelcard.sh ENV`` runs the evals, then both. A checkpoint tuned by ``falcon tune --write`` also
gets ``checkpoints/ENV/tuned.json`` (``tuned``: its tuned configuration and the hand-tuned default it replaced,
DDPM-100 + Falcon, run on the same test seeds the same day), one row of the ``<!-- tuned:all -->`` table
(``bash scripts/tuned.sh ENV`` runs both evals, then renders).

Usage::

    python -m falcon_cli.model_card summarize ENV RESULT.json [RESULT.json ...] --command "falcon eval ..."
    python -m falcon_cli.model_card tuned ENV TUNED.json HAND.json --command "falcon eval ..."
    python -m falcon_cli.model_card render [--check]
"""

from __future__ import annotations

import argparse
import datetime
import json
import re
import sys
from pathlib import Path

CARD = Path(__file__).resolve().parents[1] / "checkpoints" / "README.md"
BENCHMARKS = CARD.parents[1] / "BENCHMARKS.md"  # its protocol and frontier sections (``benchmarks/*.json``)
README = CARD.parents[1] / "README.md"  # its results overview (``<!-- results:overview -->``) renders from the same
SCORES = "scores.json"
TUNED = "tuned.json"
KEPT = (  # the summary measures a table (or a later reader) needs; the rest stays in the raw results
    "episodes",
    "mean_score",
    "success_rate",
    "success_ci95",
    "p1",  # the progress measures below the success one (BlockPush p1; Kitchen p1-p3, p4 being its success)
    "p2",
    "p3",
    "nfe_mean",
    "nfe_std",
    "nfe_score_mean",
    "speedup",
    "latency_ms_p50",
    "latency_ms_p95",
    "latency_ms_mean",
    "reuse_rate",
    "nfe_per_step",  # the tuned-vs-hand-tuned table compares compute per env step (T_a differs between them)
    "policy_ms_per_step",
    "modes",
)
PAPER_DEFAULTS = {"epsilon": 0.05, "delta": 0.1, "k_min": 10, "buffer_size": 50, "kappa": 1, "shift": False}
LABELS = {"ddpm": "DDPM", "ddim": "DDIM", "dpmsolver++": "DPM-Solver++"}


def arm_label(falcon: dict | None) -> str:
    """How a table names an arm: ``plain``, or Falcon with the parameters that differ from the paper's defaults.

    >>> arm_label(None), arm_label({"epsilon": 0.2, "k_min": 10, "shift": True, "delta": 0.1})
    ('plain', 'Falcon (epsilon 0.2, shift)')
    >>> arm_label({"epsilon": 0.05, "k_min": 10, "shift": False})
    'Falcon (paper defaults)'
    """
    if falcon is None:
        return "plain"
    diff = []
    for key, default in PAPER_DEFAULTS.items():
        value = falcon.get(key, default)
        if value != default:
            diff.append(("shift" if value else "no shift") if key == "shift" else f"{key} {value:g}")
    if falcon.get("score_stride", 1) != 1:
        diff.append(f"score_stride {falcon['score_stride']}")
    return f"Falcon ({', '.join(diff) if diff else 'paper defaults'})"


def summarize(env: str, results: list[dict], command: str, machine: str, date: str | None = None) -> dict:
    """The committed summary of ``falcon eval --json`` results of one checkpoint: one row per (solver, arm)."""
    rows = []
    for res in results:
        if res["env"] != env:
            raise ValueError(f"a result for {res['env']!r} given for {env!r}")
        for run in res["runs"]:
            vs_plain = res.get("modes_plain_vs_falcon") if run["falcon"] is not None else None
            warm = run.get("warm_start")
            rows.append(
                {
                    "solver": run["solver"],
                    "steps": run["steps"],
                    "arm": f"warm start {warm['steps']}" if warm else arm_label(run["falcon"]),
                    "falcon": run["falcon"],
                    **({"warm_start": warm} if warm else {}),
                    "action_steps": res.get("action_steps"),
                    "seeds": res["seeds"],
                    "summary": {k: run["summary"][k] for k in KEPT if k in run["summary"]},
                    **({"modes_vs_plain": vs_plain} if vs_plain else {}),
                }
            )
    return {
        "env": env,
        "command": command,
        "date": date or datetime.date.today().isoformat(),
        "machine": machine,
        "rows": rows,
    }


def table(scores: dict, success_name: str = "success") -> list[str]:
    """The markdown score table of one checkpoint's summary (wall-clock speedup against its solver's plain arm)."""
    rows = scores["rows"]
    progress = [k for k in ("p1", "p2", "p3") if k != success_name and any(k in r["summary"] for r in rows)]
    succ = success_name if success_name in ("p2", "p3", "p4") else "success"
    head = ["solver", "arm", "mean score", *progress, f"{succ} (95% CI)", "NFE / decision"]
    head += ["NFE speedup", "wall-clock speedup", "latency p50 / p95"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    plain = {(r["solver"], r["steps"]): r["summary"] for r in rows if r["falcon"] is None}
    for r in rows:
        s = r["summary"]
        base = plain.get((r["solver"], r["steps"]))
        lo, hi = s["success_ci95"]
        nfe = f"{s['nfe_mean']:.1f}" + (f" ± {s['nfe_std']:.1f}" if r["falcon"] is not None else "")
        cells = [
            f"{LABELS.get(r['solver'], r['solver'])}-{r['steps']}",
            r["arm"],
            f"{s['mean_score']:.3f}",
            *(f"{s[k]:.0%}" if k in s else "-" for k in progress),
            f"{s['success_rate']:.0%} ({lo:.0%}-{hi:.0%})",
            nfe,
            f"{s['speedup']:.2f}x",
            f"{base['latency_ms_mean'] / s['latency_ms_mean']:.2f}x" if base else "-",
            f"{s['latency_ms_p50']:.0f} / {s['latency_ms_p95']:.0f} ms",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", f"Generated from `{scores['env']}/{SCORES}` ({scores['date']}, {scores['machine']}): "]
    lines[-1] += f"`{scores['command']}`."
    return lines


def modes_table(scores: dict) -> list[str]:
    """Mode counts per arm (episodes without a mode: ``none``), entropy, and Falcon's JSD from plain with its
    bootstrap 95% CI and permutation p-value; empty when the env has no modes."""
    rows = [r for r in scores["rows"] if "modes" in r["summary"]]
    if not rows:
        return []
    labels = rows[0]["summary"]["modes"]["labels"]
    head = ["solver, arm", *labels, "none", "entropy", "JSD plain vs Falcon (95% CI), p"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        m = r["summary"]["modes"]
        arm = "plain" if r["falcon"] is None else "Falcon"
        jsd = ""
        if r.get("modes_vs_plain"):
            c = r["modes_vs_plain"]
            lo, hi = c["jsd_ci95"]
            jsd = f"{c['jsd_bits']:.3f} bits ({lo:.3f}-{hi:.3f}), p = {c['permutation_p']:.2f}"
        name = f"{LABELS.get(r['solver'], r['solver'])}-{r['steps']} {arm}"
        cells = [name, *(str(c) for c in m["counts"]), str(m["no_mode"]), f"{m['entropy_bits']:.2f} bits", jsd]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _training(env: str, root: Path) -> str:
    """``steps (final loss)`` from the checkpoint's ``config.json`` training record, or ``-``."""
    path = root / env / "config.json"
    rec = json.loads(path.read_text()).get("training", {}) if path.exists() else {}
    if "steps" not in rec:
        return "-"
    loss = rec.get("final_loss_ema")
    return f"{rec['steps']}" + (f" ({loss:.4f})" if loss is not None else "")


def tasks_table(family: str, scores_by_env: dict[str, dict], papers: dict[str, float], root: Path) -> list[str]:
    """One row per task of a family of one-task checkpoints (``metaworld/T``): plain vs Falcon of each task's
    summary, its training record and the paper's speedup (``papers``: env -> figure); empty when none is committed.

    Each task's summary must hold one plain and one Falcon arm of the same solver and steps.
    """
    envs = sorted(e for e in scores_by_env if e.startswith(f"{family}/"))
    if not envs:
        return []
    first = scores_by_env[envs[0]]["rows"][0]
    name = f"{LABELS.get(first['solver'], first['solver'])}-{first['steps']}"
    head = ["task", "training steps (final loss)", f"{name} success", "+ Falcon success", "Falcon NFE / decision"]
    head += ["NFE speedup", "wall-clock speedup", f"paper ({name} + Falcon)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    commands = set()
    for env in envs:
        scores = scores_by_env[env]
        task = env.split("/", 1)[1]
        commands.add((scores["date"], scores["machine"], scores["command"].replace(task, "T")))  # one line for all
        plain = [r["summary"] for r in scores["rows"] if r["falcon"] is None]
        falcon = [r["summary"] for r in scores["rows"] if r["falcon"] is not None]
        if len(plain) != 1 or len(falcon) != 1:
            raise ValueError(f"{env}: a task row needs one plain and one Falcon arm, got {len(scores['rows'])} rows")
        p, f = plain[0], falcon[0]

        def success(s: dict) -> str:
            lo, hi = s["success_ci95"]
            return f"{s['success_rate']:.0%} ({lo:.0%}-{hi:.0%})"

        paper = papers.get(env)
        cells = [
            env.split("/", 1)[1],
            _training(env, root),
            success(p),
            success(f),
            f"{f['nfe_mean']:.1f} ± {f['nfe_std']:.1f}",
            f"{f['speedup']:.2f}x",
            f"{p['latency_ms_mean'] / f['latency_ms_mean']:.2f}x",
            f"{paper:.2f}" if paper else "-",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    for date, machine, command in sorted(commands):
        lines.append(f"Generated from `{family}/TASK/{SCORES}` ({date}, {machine}): `{command}`.")
    return lines


def overview_table(scores_by_env: dict[str, dict], papers: dict[str, float]) -> list[str]:
    """One row per bundled checkpoint: the base solver the paper reports for it (DDPM-100; MetaWorld DDIM-10),
    plain vs the recommended Falcon arm, for the README's front page."""
    head = ["env", "solver", "success plain", "success Falcon", "NFE speedup", "wall-clock speedup", "paper's speedup"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for env, scores in scores_by_env.items():
        rows = scores["rows"]
        solver, steps = ("ddim", 10) if env.startswith("metaworld/") else ("ddpm", 100)
        plain = [r["summary"] for r in rows if (r["solver"], r["steps"]) == (solver, steps) and r["falcon"] is None]
        falcon = [r["summary"] for r in rows if (r["solver"], r["steps"]) == (solver, steps) and r["falcon"]]
        if not plain or not falcon:
            continue
        p, f = plain[0], falcon[0]
        paper = papers.get(env)
        cells = [
            env,
            f"{LABELS.get(solver, solver)}-{steps}",
            f"{p['success_rate']:.0%}",
            f"{f['success_rate']:.0%}",
            f"{f['speedup']:.2f}x",
            f"{p['latency_ms_mean'] / f['latency_ms_mean']:.2f}x",
            f"{paper:.2f}x" if paper else "-",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _matches(row: dict, best: dict) -> bool:
    """Whether a summary row ran the tuned configuration ``best`` (a ``tuning.best`` record)."""
    return (row["solver"], row["steps"], row["action_steps"]) == (
        best["solver"],
        best["steps"],
        best["action_steps"],
    ) and (
        (row["falcon"] is not None) == (best.get("falcon") is not None) and row.get("warm_start") == best.get("warm")
    )


def summarize_tuned(env: str, tuned: dict, hand: dict, config: dict, command: str, machine: str) -> dict:
    """``tuned.json`` of one checkpoint: the test-seed rows of its tuned configuration (``config["tuning"]``) and of
    the hand-tuned default it replaced, from two one-arm `falcon eval --json` results on the same seeds; a
    ``ValueError`` when a result ran something else.

    >>> run = {"solver": "ddim", "steps": 6, "falcon": None, "summary": {"success_rate": 0.9}}
    >>> res = {"env": "blockpush", "seeds": [100000, 100049], "action_steps": 2, "runs": [run]}
    >>> hand = {**res, "runs": [{**run, "solver": "ddpm", "steps": 100, "falcon": {"epsilon": 0.05}}]}
    >>> cfg = {"tuning": {"best": {"kind": "plain", "solver": "ddim", "steps": 6, "action_steps": 2}}}
    >>> out = summarize_tuned("blockpush", res, hand, cfg, "falcon eval blockpush", "here")
    >>> out["tuned"]["arm"], out["hand"]["arm"], out["hand"]["solver"]
    ('plain', 'Falcon (paper defaults)', 'ddpm')
    >>> summarize_tuned("blockpush", hand, res, cfg, "c", "m")
    Traceback (most recent call last):
    ValueError: the tuned result ran ddpm-100 Falcon, T_a 2, not the checkpoint's tuned configuration
    """
    best = (config.get("tuning") or {}).get("best")
    if not best:
        raise ValueError(f"{env}: the checkpoint's config.json has no tuning record (run falcon tune {env} --write)")
    one = {}
    for name, res in (("tuned", tuned), ("hand", hand)):
        rows = summarize(env, [res], command, machine)["rows"]
        if len(rows) != 1:
            raise ValueError(f"the {name} result must hold one arm, got {len(rows)}")
        one[name] = rows[0]
    t, h = one["tuned"], one["hand"]
    if not _matches(t, best):
        kind = "warm start" if t.get("warm_start") else "Falcon" if t["falcon"] is not None else "plain"
        ran = f"{t['solver']}-{t['steps']} {kind}, T_a {t['action_steps']}"
        raise ValueError(f"the tuned result ran {ran}, not the checkpoint's tuned configuration")
    if h["falcon"] is None or t["seeds"] != h["seeds"]:
        raise ValueError("the hand-tuned result must be a Falcon arm on the tuned result's seeds")
    date = datetime.date.today().isoformat()
    return {"env": env, "command": command, "date": date, "machine": machine, "tuned": t, "hand": h}


def _reference(tuning: dict, scores: dict | None) -> dict | None:
    """The tuning reference's test-seed summary (its plain arm in ``scores.json``), or None."""
    name = tuning.get("reference", "").split(" ")[0]  # "ddpm-100 plain, T_a 2" -> "ddpm-100"
    solver, _, steps = name.rpartition("-")
    for r in (scores or {}).get("rows", []):
        if r["falcon"] is None and not r.get("warm_start") and (r["solver"], str(r["steps"])) == (solver, steps):
            return r["summary"]
    return None


def _trials(tuning: dict) -> str:
    """``200 trials`` (``, 60 configurations`` where they differ: studies before 2026-12-23 ran TPE's repeats of a
    configuration as trials of their own)."""
    n = tuning.get("configurations")
    return f"{tuning['trials']} trials" + (f", {n} configurations" if n and n != tuning["trials"] else "")


def tuned_table(tuned_by_env: dict[str, dict], scores_by_env: dict[str, dict], root: Path) -> list[str]:
    """One row per tuned checkpoint: its tuned configuration (and validation record) against the reference and the
    hand-tuned default on the test seeds, in compute per env step; empty when none is tuned.

    The targets (issue: ``falcon tune``) are read off the last two columns: success within 2 points of the
    reference, and compute per env step at most 1.1x the hand-tuned default's. A checkpoint tuned again since its
    ``tuned.json`` was written shows its new configuration with the test columns empty until ``scripts/tuned.sh``
    reruns them (the old rows measured another configuration).
    """
    if not tuned_by_env:
        return []
    from .tune.record import best_of

    head = ["env", "tuned configuration", "validation: success, trials", "test: success (95% CI)"]
    head += ["test: reference", "test: hand-tuned + Falcon", "NFE / env step, tuned / hand"]
    head += ["ms / env step, tuned / hand", "within 2 points; speed vs hand"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    footers = []
    for env, tuned in sorted(tuned_by_env.items()):
        tuning = json.loads((root / env / "config.json").read_text())["tuning"]
        t, h = tuned["tuned"]["summary"], tuned["hand"]["summary"]
        ref = _reference(tuning, scores_by_env.get(env))
        val = tuning.get("result", {})
        label = best_of({"tuning": tuning}).label
        record = f"{val['success_rate']:.0%}, {_trials(tuning)}" if val else "-"
        if not _matches(tuned["tuned"], tuning["best"]):  # retuned since its test-seed check: those rows are stale
            cells = [env, label, record, *["-"] * 5, f"test seeds not run yet: `bash scripts/tuned.sh {env}`"]
            lines.append("| " + " | ".join(cells) + " |")
            continue
        lo, hi = t["success_ci95"]
        ok = "-" if ref is None else "yes" if t["success_rate"] >= ref["success_rate"] - 0.02 - 1e-9 else "no"
        cells = [
            env,
            label,
            record,
            f"{t['success_rate']:.0%} ({lo:.0%}-{hi:.0%})",
            f"{ref['success_rate']:.0%} ({tuning['reference'].split(',')[0]})" if ref else "-",
            f"{h['success_rate']:.0%} ({tuned['hand']['solver']}-{tuned['hand']['steps']} {tuned['hand']['arm']})",
            f"{t['nfe_per_step']:.2f} / {h['nfe_per_step']:.2f}",
            f"{t['policy_ms_per_step']:.1f} / {h['policy_ms_per_step']:.1f}",
            f"{ok}; {h['policy_ms_per_step'] / t['policy_ms_per_step']:.2f}x",
        ]
        lines.append("| " + " | ".join(cells) + " |")
        footers.append(f"`{env}/{TUNED}` ({tuned['date']}, {tuned['machine']}): `{tuned['command']}`")
    lines += ["", "Generated from " + "; ".join(footers) + "."]
    return lines


def render_readme(readme: str, scores_by_env: dict[str, dict], frontiers: list[dict] | None = None) -> str:
    """``readme`` with its ``<!-- results:overview -->`` block rendered from the committed scores and its
    ``<!-- results:frontier -->`` block (where it has one) from the committed frontier summaries."""
    body = "\n".join(overview_table(scores_by_env, _papers(scores_by_env))) + "\n"
    readme = _block("results", "overview").sub(lambda m: m.group(1) + body + m.group(3), readme)
    if frontiers:
        from .bench.report import frontier_verdict

        envs = ", ".join(s["env"] for s in frontiers)
        text = (
            f"Against every plain solver configuration at the same compute per env step (the compute frontier, "
            f"measured so far on {envs}; `BENCHMARKS.md`): {frontier_verdict(frontiers)}\n"
        )
        readme = _block("results", "frontier").sub(lambda m: m.group(1) + text + m.group(3), readme)
    return readme


def _block(kind: str, env: str) -> re.Pattern:
    return re.compile(rf"(<!-- {kind}:{re.escape(env)} -->\n)(.*?)(<!-- /{kind}:{re.escape(env)} -->)", re.S)


def render(
    card: str,
    scores_by_env: dict[str, dict],
    success_names: dict[str, str],
    papers: dict[str, float] | None = None,
    root: Path = CARD.parent,
    tuned_by_env: dict[str, dict] | None = None,
) -> tuple[str, list[str]]:
    """``card`` with every env's marked blocks (``scores``, and ``modes`` where the env has modes), every
    family's ``tasks`` block and the ``tuned:all`` block replaced by the generated tables; also the envs that have
    no block at all."""
    missing = []
    lines = tuned_table(tuned_by_env or {}, scores_by_env, root)
    body = "\n".join(lines) + "\n" if lines else ""
    card = _block("tuned", "all").sub(lambda m: m.group(1) + body + m.group(3), card)
    families = {env.split("/", 1)[0] for env in scores_by_env if "/" in env}
    for family in sorted(families):
        body = "\n".join(tasks_table(family, scores_by_env, papers or {}, root)) + "\n"
        card = _block("tasks", family).sub(lambda m, body=body: m.group(1) + body + m.group(3), card)
    for env, scores in scores_by_env.items():
        if "/" in env and _block("tasks", env.split("/", 1)[0]).search(card):
            continue  # a row of its family's table
        bodies = {"scores": table(scores, success_names.get(env, "success")), "modes": modes_table(scores)}
        if not _block("scores", env).search(card):
            missing.append(env)
        for kind, lines in bodies.items():
            body = "\n".join(lines) + "\n" if lines else ""
            card = _block(kind, env).sub(lambda m, body=body: m.group(1) + body + m.group(3), card)
    return card, missing


def committed_scores(root: Path = CARD.parent, name: str = SCORES) -> dict[str, dict]:
    """Every ``scores.json`` (or ``name``: ``tuned.json``) beside a bundled checkpoint, by env name."""
    out = {}
    for path in sorted(root.rglob(name)):
        scores = json.loads(path.read_text())
        out[scores["env"]] = scores
    return out


def _success_names(envs: list[str]) -> dict[str, str]:
    from envs import task_spec

    return {env: task_spec(env).success_name for env in envs}


def _papers(scores_by_env: dict[str, dict]) -> dict[str, float]:
    """The paper's Falcon speedup for each env's solver and steps, where the paper has one."""
    from envs import task_spec

    out = {}
    for env, scores in scores_by_env.items():
        row = scores["rows"][0]
        fig = task_spec(env).paper_figure(row["solver"], row["steps"])
        if "speedup" in fig:
            out[env] = fig["speedup"]
    return out


def render_card(card: str, scores: dict[str, dict]) -> tuple[str, list[str]]:
    """The card rendered from ``scores`` with the envs' own success names and paper figures."""
    return render(
        card, scores, _success_names(list(scores)), _papers(scores), tuned_by_env=committed_scores(name=TUNED)
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m falcon_cli.model_card", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("summarize", help="write checkpoints/ENV/scores.json from falcon eval --json results")
    s.add_argument("env")
    s.add_argument("results", nargs="+", type=Path)
    s.add_argument("--command", required=True, help="the command that produced the results")
    t = sub.add_parser("tuned", help="write checkpoints/ENV/tuned.json: the tuned configuration vs the hand-tuned one")
    t.add_argument("env")
    t.add_argument("tuned", type=Path, help="falcon eval ENV --json (no --solver: the tuned configuration)")
    t.add_argument("hand", type=Path, help="falcon eval ENV --solver ddpm --falcon --json, the same seeds")
    t.add_argument("--command", required=True, help="the commands that produced the results")
    r = sub.add_parser(
        "render",
        help="write the tables from committed summaries: the card, README's overview, BENCHMARKS.md's sections",
    )
    r.add_argument("--check", action="store_true", help="only check that the card is up to date (exit 1 if not)")
    args = parser.parse_args(argv)
    if args.cmd == "summarize":
        from .bench.report import machine_description

        results = [json.loads(p.read_text()) for p in args.results]
        scores = summarize(args.env, results, args.command, machine_description())
        out = CARD.parent / args.env / SCORES
        out.write_text(json.dumps(scores, indent=1) + "\n")
        print(f"wrote {out}")
        return 0
    if args.cmd == "tuned":
        from .bench.report import machine_description

        tuned, hand = (json.loads(p.read_text()) for p in (args.tuned, args.hand))
        config = json.loads((CARD.parent / args.env / "config.json").read_text())
        try:
            out_json = summarize_tuned(args.env, tuned, hand, config, args.command, machine_description())
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        out = CARD.parent / args.env / TUNED
        out.write_text(json.dumps(out_json, indent=1) + "\n")
        print(f"wrote {out}")
        return 0
    scores = committed_scores()
    card = CARD.read_text()
    new, missing = render_card(card, scores)
    for env in missing:
        print(f"{env}: no <!-- scores:{env} --> block in {CARD.name}; its table stays as written", file=sys.stderr)
    readme = README.read_text()
    frontiers = [json.loads(p.read_text()) for p in sorted((BENCHMARKS.parent / "benchmarks").glob("frontier_*.json"))]
    new_readme = render_readme(readme, scores, frontiers)
    from .bench.report import render_committed

    bench = BENCHMARKS.read_text()
    new_bench = render_committed(bench, BENCHMARKS.parent / "benchmarks")
    if args.check:
        ok = new == card and new_readme == readme and new_bench == bench
        print("model card up to date" if ok else "model card, README overview or BENCHMARKS.md out of date: run render")
        return 0 if ok else 1
    CARD.write_text(new)
    README.write_text(new_readme)
    BENCHMARKS.write_text(new_bench)
    print(f"rendered {len(scores) - len(missing)} score table(s) into {CARD}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
