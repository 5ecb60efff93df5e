"""``falcon collect``: expert demonstrations for an env, in parallel, into a zarr replay buffer."""

from __future__ import annotations

import inspect
from functools import partial
from pathlib import Path

import numpy as np
import typer

from .common import run_expert
from .dataset import append_episodes
from .options import MetaWorldTask, Workers
from .registry import TEST_SEED_START, env_name, envs_help, get_task
from .ui import console


def _needs_support(episode_fn, option: str, env: str, which: str) -> None:
    """Stop with a one-line error when ``env``'s expert takes no ``option`` keyword (``which``: the ones that do)."""
    if option not in inspect.signature(episode_fn).parameters:
        flag = "--" + option.replace("_", "-")
        raise typer.BadParameter(f"{flag} is not supported by the {env} expert (it is for {which})")


def _record_batch(new_attrs: dict, attrs: dict, key: str, kept: list[dict], **fields: object) -> None:
    """Add this run's batch (its seed range, its episode count and ``fields``) to the attrs' list ``key``, after
    the batches the zarr already records."""
    batch = {"seeds": [kept[0]["seed"], kept[-1]["seed"]], "episodes": len(kept), **fields}
    new_attrs[key] = list(attrs.get(key, [])) + [batch]


def collect(
    env: str = typer.Argument(..., help=f"Env to collect demos for ({envs_help(with_expert=True)})."),
    task_name: MetaWorldTask = None,
    episodes: int = typer.Option(200, help="Number of demos to keep."),
    out: Path | None = typer.Option(None, help="Zarr replay buffer to create or append to (default: data/ENV.zarr)."),
    seed: int | None = typer.Option(
        None, help="First reset seed (default: 0, or after the last seed already in --out)."
    ),
    workers: Workers = 2,
    keep_failed: bool = typer.Option(False, help="Also keep episodes the expert failed."),
    noise: float = typer.Option(
        0.0,
        help="DART-style perturbation (blockpush, kitchen, tool_hang): std added to the executed action on "
        "--noise-prob of the steps (blockpush: metres; kitchen, tool_hang: action units); the recorded action stays "
        "the expert's, so demos show recoveries from off-nominal states.",
    ),
    noise_prob: float = typer.Option(0.3, help="Fraction of steps perturbed when --noise > 0."),
    noise_tool_only: bool = typer.Option(
        False, help="tool_hang: perturb only the tool phase's steps (the frame's insertion stays clean)."
    ),
    grasp_spread: float = typer.Option(
        0.0,
        help="tool_hang: the expert grasps the tool up to this far (m) from its grip's centre along it, a uniform "
        "draw per demo, so demos show the hooking from off-centre grasps as a policy makes them.",
    ),
) -> None:
    """Collect scripted-expert demos in Diffusion Policy's zarr layout (appendable, seeded, below the test seeds)."""
    env = env_name(env, task_name)
    task = get_task(env, need_expert=True)
    episode_fn = task.expert_episode
    if noise > 0:
        _needs_support(task.expert_episode, "noise", env, "blockpush, kitchen and tool_hang")
        episode_fn = partial(episode_fn, noise=noise, noise_prob=noise_prob)
    if noise_tool_only:
        if noise <= 0:
            raise typer.BadParameter("--noise-tool-only needs --noise > 0")
        _needs_support(task.expert_episode, "noise_tool_only", env, "tool_hang")
        episode_fn = partial(episode_fn, noise_tool_only=True)
    if grasp_spread:
        _needs_support(task.expert_episode, "grasp_spread", env, "tool_hang")
        from envs.tool_hang_expert import ToolHangExpert  # the one expert that takes it (checked above)

        if not 0.0 < grasp_spread <= ToolHangExpert.MAX_GRASP_SPREAD:
            raise typer.BadParameter(
                f"--grasp-spread must be in (0, {ToolHangExpert.MAX_GRASP_SPREAD}] m, got {grasp_spread}"
            )
        episode_fn = partial(episode_fn, grasp_spread=grasp_spread)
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
        if not kept:  # nothing at all so far (a small top-up batch may fail by chance: keep going)
            raise typer.Exit(code=1)
    kept = kept[:episodes]
    new_attrs = {"env": env, "expert": task.expert_name, "seeds": attrs_seeds + [r["seed"] for r in kept]}
    if noise > 0:
        phases = {"phases": "tool"} if noise_tool_only else {}
        _record_batch(new_attrs, attrs, "perturbed", kept, noise=noise, prob=noise_prob, **phases)
    if grasp_spread:
        _record_batch(new_attrs, attrs, "grasp_spread", kept, spread=grasp_spread)
    total = append_episodes(out, kept, task.data_keys, new_attrs)
    console.print(
        f"wrote {len(kept)} episodes ({sum(len(r['action']) for r in kept)} steps) to {out}; {total} episodes in all"
    )
