"""``falcon bench ablate ENV --param P``: score and NFE speedup against one Falcon parameter (the paper's
ablations), or adaptive vs fixed restarts; its JSON joins BENCHMARKS.md when it sits in the bench's folder."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from ..common import falcon_params, load_checked, slug, solver_key, solver_steps
from ..options import Address, Backend, Seed, SolverName, Steps, Threads, Workers
from ..registry import TEST_SEED_START, get_task
from ..runner import RunSpec, run_arm, use_backend
from ..summary import summarize
from ..ui import console, progress_bar
from .arms import SMOKE_EPISODES, SMOKE_HORIZON
from .plots import plot_ablation
from .run import common_options

ABLATE_PARAMS = ("epsilon", "delta", "k_min", "kappa", "buffer_size", "score_stride", "max_scored", "selection")


def ablate(
    env: str = typer.Argument(..., help="Env with a bundled checkpoint."),
    param: str = typer.Option(..., help=" | ".join(ABLATE_PARAMS)),
    values: str = typer.Option(
        "", help="Comma-separated values (selection: adaptive,K/2,K/5; default: a sweep around the checkpoint's)."
    ),
    solver: SolverName = "ddpm",
    steps: Steps = None,
    episodes: Annotated[int, typer.Option(min=1, help="Episodes per value, on test seeds from --seed.")] = 30,
    seed: Seed = TEST_SEED_START,
    out: Path = typer.Option(Path("results/bench"), help="Folder for the JSON, log and PNG."),
    workers: Workers = 2,
    threads: Threads = None,
    backend: Backend = "local",
    address: Address = None,
    smoke: bool = typer.Option(
        False, help=f"{SMOKE_EPISODES} episodes of {SMOKE_HORIZON} steps per value, in one process."
    ),
) -> None:
    """Score and NFE speedup against one Falcon parameter (the paper's ablations), or adaptive vs fixed starts."""
    use_backend(backend, address, workers, threads)
    from checkpoints import bundled

    if param not in ABLATE_PARAMS:
        raise typer.BadParameter(f"--param must be one of {', '.join(ABLATE_PARAMS)}")
    key = solver_key(solver)
    ckpt = bundled(env)
    policy = load_checked(env, ckpt)
    n = solver_steps(key, policy, steps)
    rec = falcon_params(policy, key, {})
    defaults = {
        "epsilon": "0.01,0.03,0.05,0.1,0.2",
        "delta": "0,0.05,0.1,0.2,0.5",
        "k_min": "0,10,30,50,70",
        "kappa": "0,0.5,1,5,20",
        "buffer_size": "5,10,20,50,100",
        "score_stride": "1,2,4,8",
        "max_scored": "0,1,2,4,8",
        "selection": "adaptive,K/2,K/5",
    }
    vals = [v.strip() for v in (values or defaults[param]).split(",") if v.strip()]
    episodes, extra = (SMOKE_EPISODES, {"max_steps": SMOKE_HORIZON}) if smoke else (episodes, {})
    workers, threads = (1, threads or 1) if smoke else (workers, threads)
    seeds = list(range(seed, seed + episodes))
    out.mkdir(parents=True, exist_ok=True)
    log = out / f"ablate_{slug(env)}_{param}.episodes.jsonl"
    specs = [RunSpec(key, n, None, "plain", extra)]
    for v in vals:
        if param == "selection":
            if v == "adaptive":
                specs.append(RunSpec(key, n, rec, v, extra))
            else:
                frac = int(v.split("/")[1])
                specs.append(RunSpec(key, n, None, v, extra, {"steps": max(1, n // frac), "source": "chain"}))
        else:
            cast = int if param in ("k_min", "buffer_size", "score_stride", "max_scored") else float
            specs.append(RunSpec(key, n, {**rec, param: cast(v)}, f"{param}={v}", extra))
    rows = []
    modes = get_task(env).modes
    with progress_bar() as progress:
        for spec in specs:
            eps = run_arm(env, str(ckpt), spec, seeds, workers, log, True, None, progress, threads)
            rows.append({"label": spec.label, "spec": spec.__dict__, "summary": summarize(eps, n, modes)})
    png = out / f"ablate_{slug(env)}_{param}.png"
    command = " ".join(
        ["falcon bench ablate", env, f"--param {param}", f"--values {','.join(vals)}", f"--solver {solver}"]
        + [f"--episodes {len(seeds)}", f"--seed {seed}"]
        + ([f"--steps {steps}"] if steps else [])
        + common_options(out, workers, threads, smoke)
    )
    result = {
        "env": env,
        "solver": key,
        "steps": n,
        "param": param,
        "seeds": [seeds[0], seeds[-1]],
        "command": command,
        "png": str(png),
        "rows": rows,
    }
    (out / f"ablate_{slug(env)}_{param}.json").write_text(json.dumps(result, indent=1))
    plot_ablation(png, env, key, n, param, rows, len(seeds))
    table = Table(title=f"falcon bench ablate {env} --param {param}")
    for h in ("value", "score", "success", "NFE", "NFE speedup"):
        table.add_column(h, justify="right")
    for r in rows:
        s = r["summary"]
        table.add_row(
            r["label"],
            f"{s['mean_score']:.3f}",
            f"{s['success_rate']:.0%}",
            f"{s['nfe_mean']:.1f}",
            f"{s['speedup']:.2f}x",
        )
    console.print(table)
    console.print(f"wrote {png} and {png.with_suffix('.json')}")
