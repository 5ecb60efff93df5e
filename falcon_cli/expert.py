"""``falcon expert ENV``: the scripted expert measured on test seeds (success, rewards, steps, modes)."""

from __future__ import annotations

import numpy as np
import typer

from .common import run_expert
from .options import MetaWorldTask, Seed, Workers
from .registry import TEST_SEED_START, env_name, envs_help, get_task
from .ui import console


def expert(
    env: str = typer.Argument(..., help=f"Env whose expert to measure ({envs_help(with_expert=True)})."),
    task_name: MetaWorldTask = None,
    episodes: int = typer.Option(100, help="Episodes (test seeds from --seed)."),
    seed: Seed = TEST_SEED_START,
    workers: Workers = 2,
) -> None:
    """Measure the scripted expert on test seeds: success rate, mean final reward, steps."""
    env = env_name(env, task_name)
    task = get_task(env, need_expert=True)
    results = run_expert(task.expert_episode, list(range(seed, seed + episodes)), workers, f"{env} expert")
    succ = np.array([r["success"] for r in results])
    console.print(
        f"{task.expert_name} on seeds {seed}-{seed + episodes - 1}: success {succ.sum()}/{len(succ)} "
        f"({succ.mean():.0%}), mean final reward {np.mean([r['final_reward'] for r in results]):.3f}, "
        f"mean max reward {np.mean([r['max_reward'] for r in results]):.3f}, "
        f"mean steps {np.mean([r['steps'] for r in results]):.1f}"
    )
    if task.modes and "mode" in results[0]:
        names = task.modes  # the expert's intended mode, an index into them
        counts = np.bincount([r["mode"] for r in results], minlength=len(names))
        console.print(
            "modes (first block-target): "
            + ", ".join(f"{n} {c / len(results):.0%}" for n, c in zip(names, counts, strict=True))
        )
    if "completed" in results[0] and task.success_name[1:].isdigit():  # Kitchen: p1-p4, at least k tasks done
        done = np.array([r["completed"] for r in results])
        n = int(task.success_name[1:])
        console.print("tasks done: " + ", ".join(f"p{k} {np.mean(done >= k):.0%}" for k in range(1, n + 1)))
    failed = [r["seed"] for r in results if not r["success"]]
    if failed:
        console.print(f"failed seeds: {failed}")
