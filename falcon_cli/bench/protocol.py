"""``falcon bench protocol [ENV ...]``: how much of the gap to the paper's NFE speedup is its evaluation protocol?

The checkpoint's recommended Falcon arm runs twice on the same seeds: in our protocol (an episode ends at success)
and in the paper's (Diffusion Policy's runner: the task's full horizon, NFE averaged over every decision of it).
Up to the first success the two runs are the same episode, so success must agree seed by seed (checked here);
what differs is the NFE of the decisions after success. The plain solver needs no run: its NFE is its step count
in either protocol, and its success agrees the same way. The summary is committed as
``benchmarks/protocol_<env>.json``; ``BENCHMARKS.md``'s "Paper protocol" section renders from every such file.
"""

from __future__ import annotations

import datetime
import json
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from ..common import falcon_params, load_checked, slug, solver_steps
from ..options import Address, Backend, Seed, SolverName, Steps, Threads, Workers
from ..registry import TEST_SEED_START, get_task
from ..runner import RunSpec, run_arm, use_backend
from ..summary import summarize
from ..ui import console, progress_bar
from .arms import SMOKE_EPISODES, SMOKE_HORIZON, SMOKE_STEPS, smoke_extra
from .report import machine_description
from .run import summary_options, summary_outputs

KEPT = ("success_rate", "success_ci95", "nfe_mean", "nfe_std", "speedup", "nfe_per_step", "reuse_rate", "decisions")


def after_success(episodes: list[dict]) -> dict:
    """NFE and reuse of the decisions made at or after each episode's first success, and their share.

    >>> eps = [{"success_step": 8, "decisions": [{"step": 0, "nfe": 16, "source_step": None},
    ...         {"step": 8, "nfe": 4, "source_step": 0}, {"step": 16, "nfe": 6, "source_step": 8}]}]
    >>> after_success(eps)
    {'share': 0.6666666666666666, 'nfe_mean': 5.0, 'reuse_rate': 1.0, 'before_nfe_mean': 16.0}
    """
    before, after = [], []
    for e in episodes:
        cut = e.get("success_step")
        for d in e["decisions"]:
            (after if cut is not None and d["step"] >= cut else before).append(d)
    n = len(before) + len(after)

    def mean(ds: list[dict], f) -> float | None:
        return float(np.mean([f(d) for d in ds])) if ds else None

    return {
        "share": len(after) / n if n else 0.0,
        "nfe_mean": mean(after, lambda d: d["nfe"]),
        "reuse_rate": mean(after, lambda d: d["source_step"] is not None),
        "before_nfe_mean": mean(before, lambda d: d["nfe"]),
    }


def gap_explained(ours: float, paper_protocol: float, paper: float | None) -> float | None:
    """The share of the gap from our speedup to the paper's that the paper's protocol closes (None: no gap).

    >>> gap_explained(2.0, 3.0, 4.0), gap_explained(2.0, 1.5, 4.0), gap_explained(3.0, 3.5, 2.5)
    (0.5, -0.25, None)
    """
    if paper is None or paper <= ours:
        return None
    return (paper_protocol - ours) / (paper - ours)


def protocol(
    envs: list[str] | None = typer.Argument(None, help="Envs (default: every env with a bundled checkpoint)."),
    solver: SolverName = "ddpm",
    steps: Steps = None,
    episodes: Annotated[int, typer.Option(min=1, help="Episodes per protocol, on test seeds from --seed.")] = 50,
    seed: Seed = TEST_SEED_START,
    out: Path = typer.Option(Path("results/protocol"), help="Folder for the episode logs."),
    summaries: Path = typer.Option(Path("benchmarks"), help="Folder for protocol_<env>.json (committed)."),
    md: Path | None = typer.Option(None, help="Report whose protocol sections to update (default: BENCHMARKS.md)."),
    workers: Workers = 2,
    threads: Threads = None,
    backend: Backend = "local",
    address: Address = None,
    smoke: bool = typer.Option(
        False,
        help=f"{SMOKE_EPISODES} episodes with a {SMOKE_HORIZON}-step horizon, DDPM at {SMOKE_STEPS['ddpm']} steps, "
        "in one process: "
        "checks the pipeline.",
    ),
) -> None:
    """The recommended Falcon arm in our protocol and the paper's, on the same seeds, beside the paper's speedup."""
    use_backend(backend, address, workers, threads)
    from checkpoints import bundled

    from .report import protocol_markdown, upsert_block

    envs, summaries, md = summary_outputs(envs, out, summaries, md, smoke)
    if smoke:
        episodes, workers, threads = SMOKE_EPISODES, 1, threads or 1
    seeds = list(range(seed, seed + episodes))
    command = " ".join(
        ["falcon bench protocol", *envs, f"--solver {solver}"]
        + ([f"--steps {steps}"] if steps else [])
        + [f"--episodes {episodes}", f"--seed {seed}"]
        + summary_options(out, summaries, md, workers, threads, smoke)
    )
    for env in envs:
        task = get_task(env)
        ckpt = bundled(env)
        policy = load_checked(env, ckpt)
        n = solver_steps(solver, policy, steps or (SMOKE_STEPS.get(solver) if smoke else None))
        params = falcon_params(policy, solver, {})
        log = out / f"protocol_{slug(env)}.jsonl"
        runs = {}
        with progress_bar() as progress:
            for name in ("success", "paper"):
                spec = RunSpec(solver, n, params, f"{env} {solver}-{n} Falcon, {name} protocol")
                spec.extra = smoke_extra(SMOKE_HORIZON if smoke else None, name)
                eps = run_arm(env, str(ckpt), spec, seeds, workers, log, True, None, progress, threads)
                runs[name] = eps
        rows = {}
        for name, eps in runs.items():
            s = summarize(eps, n, task.modes)
            rows[name] = {k: s[k] for k in KEPT}
        rows["paper"]["after_success"] = after_success(runs["paper"])
        agree = sum(a["success"] == b["success"] for a, b in zip(runs["success"], runs["paper"], strict=True))
        paper = task.paper_figure(solver, n).get("speedup")
        summary = {
            "env": env,
            "checkpoint": str(ckpt),
            "command": command,
            "date": datetime.date.today().isoformat(),
            "machine": machine_description(),
            "solver": solver,
            "steps": n,
            "falcon": params,
            "horizon": SMOKE_HORIZON if smoke else task.max_steps,
            "action_steps": policy.action_steps,
            "seeds": [seeds[0], seeds[-1]],
            "smoke": smoke,
            "success_agrees": agree,
            "rows": rows,
            "paper_speedup": paper,
            "gap_explained": gap_explained(rows["success"]["speedup"], rows["paper"]["speedup"], paper),
        }
        path = summaries / f"protocol_{slug(env)}.json"
        path.write_text(json.dumps(summary, indent=1) + "\n")
        committed = [json.loads(f.read_text()) for f in sorted(summaries.glob("protocol_*.json"))]
        text = md.read_text() if md.exists() else "# Falcon benchmarks\n"
        md.write_text(upsert_block(text, "protocol", "all", protocol_markdown(committed)))
        s, p = rows["success"], rows["paper"]
        console.print(
            f"{env} {solver}-{n} Falcon: NFE speedup {s['speedup']:.2f}x ending at success, {p['speedup']:.2f}x over "
            f"the {summary['horizon']}-step horizon" + (f" (paper: {paper:.2f}x)" if paper else "")
            + f"; success agrees on {agree}/{len(seeds)} seeds"
        )  # fmt: skip
        if agree != len(seeds):
            console.print(f"[bold red]warning:[/] success differs between the protocols on {len(seeds) - agree} seeds")
        console.print(f"wrote {path} and {md}")


__all__ = ["after_success", "gap_explained", "protocol"]
