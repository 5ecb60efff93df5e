"""``falcon bench quality ENV --ckpt A --ckpt B ...``: does Falcon's reuse grow as the policy trains longer?

The paper's checkpoints were trained for days on GPUs, ours for under an hour on a CPU; if reuse pays more on a
better-trained policy, part of the gap to the paper's speedups is policy quality, not the sampler. This command
answers it for a ladder of checkpoints of one env (the same recipe at more or fewer training steps, given in order
of training): the same sampler, plain and Falcon with the same parameters (the bundled checkpoint's recommended ones,
or ``--params-from``'s), on the same validation seeds for every rung. Per rung the summary records the training
(steps, minutes, final loss) and, plain and with Falcon, success, NFE per decision, NFE speedup, reuse rate and the
policy's wall-clock per env step. It is committed as ``benchmarks/quality_<env>.json``; ``BENCHMARKS.md``'s "Policy
quality" section (``<!-- quality:all -->``) renders from every such file.
"""

from __future__ import annotations

import datetime
import json
from pathlib import Path
from typing import Annotated

import typer

from ..common import falcon_params, load_checked, slug, solver_steps
from ..options import Address, Backend, Seed, SolverName, Steps, Threads, Workers
from ..registry import VALIDATION_SEED_START, get_task
from ..runner import RunSpec, run_arm, use_backend
from ..summary import summarize
from ..ui import console, progress_bar
from .arms import SMOKE_EPISODES, SMOKE_HORIZON, SMOKE_STEPS, smoke_extra
from .report import machine_description, success_cell, upsert_block
from .run import summary_options, summary_outputs

KEPT = (
    "success_rate", "success_ci95", "nfe_mean", "speedup", "nfe_per_step", "policy_ms_per_step", "reuse_rate",
    "decisions",
)  # fmt: skip
TREND_TOL = 0.05  # relative change below which two rungs count as equal


def training_record(config: dict) -> dict:
    """A rung's training as its checkpoint records it: steps (this run's, plus those of the checkpoint it continued
    with ``--init``, where it did), minutes and the final loss (EMA of the batch loss).

    >>> training_record({"training": {"steps": 2500, "minutes": 21.0, "final_loss_ema": 0.0071}})
    {'steps': 2500, 'minutes': 21.0, 'final_loss': 0.0071}
    >>> training_record({"training": {"steps": 3000, "minutes": 12.8, "final_loss_ema": 0.0067},
    ...                  "init": {"steps": 6000}})["steps"]
    9000
    """
    t = config.get("training", {})
    steps = t.get("steps")
    if steps is not None and config.get("init", {}).get("steps"):
        steps += config["init"]["steps"]
    return {"steps": steps, "minutes": t.get("minutes"), "final_loss": t.get("final_loss_ema")}


def trend(values: list[float], tol: float = TREND_TOL) -> str:
    """How a measure moves along the ladder: ``rises`` / ``falls`` (every change in that direction or within ``tol``
    of the previous rung, and the last rung beyond ``tol`` of the first), ``flat`` (last within ``tol`` of the first,
    no change beyond it), else ``mixed``.

    >>> trend([1.5, 1.9, 2.4]), trend([2.4, 2.3, 1.6]), trend([2.0, 2.05, 1.98]), trend([1.5, 2.5, 1.6])
    ('rises', 'falls', 'flat', 'mixed')
    """
    steps = [(b - a) / abs(a) if a else b - a for a, b in zip(values, values[1:], strict=False)]
    total = (values[-1] - values[0]) / abs(values[0]) if values[0] else values[-1] - values[0]
    if all(abs(s) <= tol for s in steps) and abs(total) <= tol:
        return "flat"
    if all(s >= -tol for s in steps) and total > tol:
        return "rises"
    if all(s <= tol for s in steps) and total < -tol:
        return "falls"
    return "mixed"


def quality_verdict(summary: dict) -> str:
    """In words, computed from one env's ladder: how NFE speedup, reuse rate and wall-clock speedup move from the
    least to the most trained rung, beside plain success."""
    rungs = summary["rungs"]
    first, last = rungs[0], rungs[-1]

    def along(key: str, arm: str = "falcon") -> list[float]:
        return [r[arm][key] for r in rungs]

    speed, reuse = along("speedup"), along("reuse_rate")
    wall = [r["wall_speedup"] for r in rungs]
    ratio = (last["training"]["steps"] or 0) / max(1, first["training"]["steps"] or 0)
    return (
        f"{summary['env']}, {summary['solver']}-{summary['steps']}: from {first['name']} to {last['name']} "
        f"({ratio:.1f}x the training steps, loss {first['training']['final_loss']:.4f} -> "
        f"{last['training']['final_loss']:.4f}) Falcon's NFE speedup {trend(speed)} ({speed[0]:.2f}x -> "
        f"{speed[-1]:.2f}x), its reuse rate {trend(reuse)} ({reuse[0]:.0%} -> {reuse[-1]:.0%}), its wall-clock "
        f"speedup {trend(wall)} ({wall[0]:.2f}x -> {wall[-1]:.2f}x); plain success {first['plain']['success_rate']:.0%}"
        f" -> {last['plain']['success_rate']:.0%}, Falcon's {first['falcon']['success_rate']:.0%} -> "
        f"{last['falcon']['success_rate']:.0%}."
    )


def params_text(params: dict) -> str:
    """Falcon's parameters as a report writes them.

    >>> params_text({"epsilon": 0.2, "k_min": 10, "shift": True})
    'epsilon 0.2, k_min 10, shift true'
    """
    return ", ".join(f"{k} {json.dumps(v)}" for k, v in params.items())


QUALITY_HEADER = [
    "env", "rung", "training steps", "minutes", "final loss", "plain success", "Falcon success", "NFE / decision",
    "NFE speedup", "reuse", "wall speedup",
]  # fmt: skip


def quality_markdown(summaries: list[dict]) -> list[str]:
    """The "Policy quality" section: every env's ladder, one row per rung, and the computed sentence per env."""
    if not summaries:
        return []
    lines = [
        "## Policy quality: does reuse grow with training?",
        "",
        "The same sampler on a ladder of checkpoints of one env (the same recipe at more or fewer training steps), on "
        "the same validation seeds: plain, and Falcon with the same parameters on every rung. Wall speedup: the plain "
        "arm's policy wall-clock per env step over Falcon's. Generated by `falcon bench quality`:",
        "",
    ]
    lines += [
        f"- `{s['command']}` ({s['date']}, {s['machine']}; Falcon: {params_text(s['falcon'])})" for s in summaries
    ]
    lines += ["", "| " + " | ".join(QUALITY_HEADER) + " |", "|" + "---|" * len(QUALITY_HEADER)]
    for s in summaries:
        for r in s["rungs"]:
            t, p, f = r["training"], r["plain"], r["falcon"]
            lines.append(
                "| " + " | ".join([
                    s["env"], r["name"], str(t["steps"]), f"{t['minutes']:g}" if t["minutes"] is not None else "-",
                    f"{t['final_loss']:.4f}" if t["final_loss"] is not None else "-", success_cell(p),
                    success_cell(f), f"{f['nfe_mean']:.1f}", f"{f['speedup']:.2f}x", f"{f['reuse_rate']:.0%}",
                    f"{r['wall_speedup']:.2f}x",
                ]) + " |"
            )  # fmt: skip
    return [*lines, "", *(f"- {quality_verdict(s)}" for s in summaries)]


def render_quality(text: str, summaries: Path) -> str:
    """``text`` with the "Policy quality" block rendered from ``summaries``' ``quality_*.json``; unchanged when there
    are none."""
    found = [json.loads(p.read_text()) for p in sorted(summaries.glob("quality_*.json"))]
    return upsert_block(text, "quality", "all", quality_markdown(found)) if found else text


def quality(
    env: Annotated[str, typer.Argument(help="The env of every checkpoint of the ladder.")],
    ckpt: Annotated[
        list[Path], typer.Option(help="A checkpoint of the ladder (repeat; in order of training, least first).")
    ],
    solver: SolverName = "ddpm",
    steps: Steps = None,
    params_from: Path | None = typer.Option(
        None, help="Checkpoint whose recommended Falcon parameters every rung uses (default: the bundled one)."
    ),
    episodes: Annotated[int, typer.Option(min=1, help="Episodes per arm and rung, on seeds from --seed.")] = 50,
    seed: Seed = VALIDATION_SEED_START,
    out: Path = typer.Option(Path("results/quality"), help="Folder for the episode logs."),
    summaries: Path = typer.Option(Path("benchmarks"), help="Folder for quality_<env>.json (committed)."),
    md: Path | None = typer.Option(None, help="Report whose quality section to update (default: BENCHMARKS.md)."),
    workers: Workers = 2,
    threads: Threads = None,
    backend: Backend = "local",
    address: Address = None,
    smoke: bool = typer.Option(
        False,
        help=f"{SMOKE_EPISODES} episodes with a {SMOKE_HORIZON}-step horizon, each solver at 4 steps, in one process: "
        "checks the pipeline.",
    ),
) -> None:
    """Plain and Falcon (same parameters) on every checkpoint of a training ladder: reuse and speedup vs training."""
    use_backend(backend, address, workers, threads)
    from checkpoints import bundled

    if len(ckpt) < 2:
        raise typer.BadParameter(f"a ladder needs at least two checkpoints, got {len(ckpt)}", param_hint="--ckpt")
    [env], summaries, md = summary_outputs([env], out, summaries, md, smoke)
    if smoke:
        episodes, workers, threads = SMOKE_EPISODES, 1, threads or 1
    task = get_task(env)
    source = load_checked(env, params_from or bundled(env))
    policies = [load_checked(env, c) for c in ckpt]
    n = solver_steps(solver, policies[0], steps or (SMOKE_STEPS.get(solver) if smoke else None))
    params = falcon_params(source, solver, {})
    seeds = list(range(seed, seed + episodes))
    command = " ".join(
        ["falcon bench quality", env, *(f"--ckpt {c}" for c in ckpt), f"--solver {solver}"]
        + ([f"--steps {steps}"] if steps else [])
        + ([f"--params-from {params_from}"] if params_from else [])
        + [f"--episodes {episodes}", f"--seed {seed}"]
        + summary_options(out, summaries, md, workers, threads, smoke)
    )
    log = out / f"quality_{slug(env)}.jsonl"
    extra = smoke_extra(SMOKE_HORIZON if smoke else None)
    rungs = []
    with progress_bar() as progress:
        for path, policy in zip(ckpt, policies, strict=True):
            arms = {}
            for arm, falcon in (("plain", None), ("falcon", params)):
                spec = RunSpec(solver, n, falcon, f"{env} {path.name} {solver}-{n} {arm}", dict(extra))
                eps = run_arm(env, str(path), spec, seeds, workers, log, True, None, progress, threads)
                s = summarize(eps, n, task.modes)
                arms[arm] = {k: s[k] for k in KEPT}
            rungs.append({
                "name": path.name, "checkpoint": str(path), "training": training_record(policy.config), **arms,
                "wall_speedup": arms["plain"]["policy_ms_per_step"] / arms["falcon"]["policy_ms_per_step"],
            })  # fmt: skip
    summary = {
        "env": env,
        "command": command,
        "date": datetime.date.today().isoformat(),
        "machine": machine_description(),
        "solver": solver,
        "steps": n,
        "falcon": params,
        "seeds": [seeds[0], seeds[-1]],
        "smoke": smoke,
        "rungs": rungs,
    }
    path = summaries / f"quality_{slug(env)}.json"
    path.write_text(json.dumps(summary, indent=1) + "\n")
    text = md.read_text() if md.exists() else "# Falcon benchmarks\n"
    md.write_text(render_quality(text, summaries))
    console.print(quality_verdict(summary))
    console.print(f"wrote {path} and {md}")


__all__ = ["quality", "quality_markdown", "quality_verdict", "render_quality", "training_record", "trend"]
