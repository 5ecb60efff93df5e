"""``falcon collect``: expert demonstrations for an env, in parallel, into a zarr replay buffer."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from functools import partial
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import typer

from .dataset import append_episodes
from .registry import TEST_SEED_START, env_name, get_task
from .ui import console, progress_bar


def run_expert(episode_fn: Callable[[int], dict], seeds: list[int], workers: int, label: str) -> list[dict]:
    """Run ``episode_fn`` over ``seeds`` on ``workers`` processes with a progress bar (results in seed order)."""
    out: list[dict] = []
    with progress_bar() as bar:
        task = bar.add_task(label, total=len(seeds))
        if workers <= 1:
            for s in seeds:
                out.append(episode_fn(s))
                bar.advance(task)
        else:
            with get_context("spawn").Pool(workers) as pool:
                for r in pool.imap(episode_fn, seeds, chunksize=1):
                    out.append(r)
                    bar.advance(task)
    return out


def collect(
    env: str = typer.Argument(..., help="Env to collect demos for (pusht, blockpush, lift, can, square, metaworld)."),
    task_name: str | None = typer.Option(
        None, "--task", help="MetaWorld task (with env metaworld), e.g. button-press-v3."
    ),
    episodes: int = typer.Option(200, help="Number of demos to keep."),
    out: Path | None = typer.Option(None, help="Zarr replay buffer to create or append to (default: data/ENV.zarr)."),
    seed: int | None = typer.Option(
        None, help="First reset seed (default: 0, or after the last seed already in --out)."
    ),
    workers: int = typer.Option(2, help="Parallel processes."),
    keep_failed: bool = typer.Option(False, help="Also keep episodes the expert failed."),
    noise: float = typer.Option(
        0.0,
        help="DART-style perturbation (blockpush): std in metres added to the executed action on --noise-prob of the "
        "steps; the recorded action stays the expert's, so demos show recoveries from off-nominal states.",
    ),
    noise_prob: float = typer.Option(0.3, help="Fraction of steps perturbed when --noise > 0."),
) -> None:
    """Collect scripted-expert demos in Diffusion Policy's zarr layout (appendable, seeded, below the test seeds)."""
    env = env_name(env, task_name)
    task = get_task(env, need_expert=True)
    episode_fn = task.expert_episode
    if noise > 0:
        if "noise" not in inspect.signature(episode_fn).parameters:
            raise typer.BadParameter(f"--noise is not supported by the {env} expert (only blockpush's oracle)")
        episode_fn = partial(episode_fn, noise=noise, noise_prob=noise_prob)
    out = out or Path(f"data/{env}.zarr")
    attrs_seeds: list[int] = []
    attrs: dict = {}
    if out.exists():
        from .dataset import read_episodes

        _, _, attrs = read_episodes(out, task.data_keys[:1])
        if attrs.get("env", env) != env:
            raise typer.BadParameter(f"{out} holds {attrs['env']} demos; give another --out for {env}")
        attrs_seeds = list(attrs.get("seeds", []))
    start = seed if seed is not None else (max(attrs_seeds) + 1 if attrs_seeds else 0)
    kept: list[dict] = []
    tried = 0
    while len(kept) < episodes:
        need = episodes - len(kept)
        seeds = list(range(start + tried, start + tried + need))
        if seeds[-1] >= TEST_SEED_START:
            raise typer.BadParameter(f"demo seeds would reach the test seeds ({TEST_SEED_START}+); use a lower --seed")
        results = run_expert(episode_fn, seeds, workers, f"{env} expert demos")
        tried += need
        kept += [r for r in results if r["success"] or keep_failed]
        successes = sum(r["success"] for r in results)
        console.print(
            f"expert success {successes}/{len(results)} ({successes / len(results):.0%}), mean steps "
            f"{np.mean([r['steps'] for r in results]):.0f}"
        )
        if successes == 0 and not keep_failed:
            raise typer.Exit(code=1)
    kept = kept[:episodes]
    new_attrs = {"env": env, "expert": task.expert_name, "seeds": attrs_seeds + [r["seed"] for r in kept]}
    if noise > 0:
        batch = {
            "seeds": [kept[0]["seed"], kept[-1]["seed"]],
            "episodes": len(kept),
            "noise": noise,
            "prob": noise_prob,
        }
        new_attrs["perturbed"] = list(attrs.get("perturbed", [])) + [batch]
    total = append_episodes(out, kept, task.data_keys, new_attrs)
    console.print(
        f"wrote {len(kept)} episodes ({sum(len(r['action']) for r in kept)} steps) to {out}; {total} episodes in all"
    )


def expert(
    env: str = typer.Argument(
        ..., help="Env whose expert to measure (pusht, blockpush, lift, can, square, metaworld)."
    ),
    task_name: str | None = typer.Option(
        None, "--task", help="MetaWorld task (with env metaworld), e.g. button-press-v3."
    ),
    episodes: int = typer.Option(100, help="Episodes (test seeds from --seed)."),
    seed: int = typer.Option(TEST_SEED_START, help="First test seed."),
    workers: int = typer.Option(2, help="Parallel processes."),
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
    if "mode" in results[0]:
        names = ["1-1", "1-2", "2-1", "2-2"]  # first block -> its target
        counts = np.bincount([r["mode"] for r in results], minlength=4)
        console.print(
            "modes (first block-target): "
            + ", ".join(f"{n} {c / len(results):.0%}" for n, c in zip(names, counts, strict=True))
        )
    failed = [r["seed"] for r in results if not r["success"]]
    if failed:
        console.print(f"failed seeds: {failed}")
