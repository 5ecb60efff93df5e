"""The steps of one ``falcon train`` run: demos, normalizers, the checkpoint's config, the training loop, saving.

The objective is ``DiffusionPolicy.compute_loss``, the optimizer, LR schedule, EMA and model configs are in
``checkpoints.training``, the window sampler is ``falcon_cli.dataset.window_indices``; the command is
``falcon_cli.train`` (which imports this module, and torch, only when it runs)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

import numpy as np
import torch
import typer

from checkpoints.policy import DiffusionPolicy, LinearNormalizer, build_net, save_policy
from checkpoints.training import EMA

from .dataset import read_episodes
from .ui import console, progress_bar

if TYPE_CHECKING:
    from envs import TaskSpec

SCHEDULER = {
    "num_train_timesteps": 100,
    "beta_schedule": "squaredcos_cap_v2",
    "clip_sample": True,
    "prediction_type": "epsilon",
}
"""The noise schedule every checkpoint trained here records (and ``DiffusionPolicy`` trains and samples with)."""


@dataclass
class Demos:
    """A task's demos as float32 tensors, before normalization.

    Args:
        obs: policy observations [N, D_o] (the task's ``obs_from_data``).
        action: actions [N, D_a] (absolute ones with ``--abs-action``).
        ends: the cumulative episode lengths.
        attrs: the demo file's root attributes (``expert``, ``seeds``).
    """

    obs: torch.Tensor
    action: torch.Tensor
    ends: np.ndarray
    attrs: dict


def load_demos(data: Path, task: TaskSpec, episodes: int, abs_action: bool) -> Demos:
    """Read the demos at ``data`` as ``task`` observes them.

    Args:
        data: the zarr replay buffer.
        task: the task spec (its ``data_keys``, ``obs_from_data`` and ``abs_from_data``).
        episodes: keep only the first N demos (0: all).
        abs_action: learn absolute actions (``task.abs_from_data``) instead of the recorded ones.
    """
    arrays, ends, attrs = read_episodes(data, task.data_keys)
    if episodes:
        ends = ends[:episodes]
        arrays = {k: v[: int(ends[-1])] for k, v in arrays.items()}
    obs = torch.from_numpy(task.obs_from_data(arrays).astype(np.float32))
    actions = task.abs_from_data(arrays) if abs_action else arrays["action"]
    return Demos(obs, torch.from_numpy(actions.astype(np.float32)), ends, attrs)


def load_init(init: Path, env: str, abs_action: bool) -> DiffusionPolicy:
    """The ``--init`` checkpoint to continue from, refused (a usage error) if made for another env or action space.

    Args:
        init: our checkpoint directory (or a Diffusion Policy ``.ckpt``).
        env: the env being trained.
        abs_action: whether absolute actions are being learned.
    """
    from checkpoints import load_policy

    start_policy = load_policy(init)
    if start_policy.config.get("env") != env:
        raise typer.BadParameter(f"--init {init} was trained on {start_policy.config.get('env')!r}, not {env!r}")
    if bool(start_policy.config.get("abs_action")) != abs_action:
        raise typer.BadParameter(f"--init {init} and --abs-action disagree on the action space")
    return start_policy


def normalizers(demos: Demos, start_policy: DiffusionPolicy | None) -> tuple[LinearNormalizer, LinearNormalizer]:
    """The (obs, action) normalizers: fitted to the demos, or the ``--init`` checkpoint's when continuing.

    Args:
        demos: the training demos.
        start_policy: the ``--init`` policy, or None for a fresh run.
    """
    if start_policy is not None:
        norm = start_policy.config["normalizer"]
        return LinearNormalizer.from_dict(norm["obs"]), LinearNormalizer.from_dict(norm["action"])
    return LinearNormalizer.fit(demos.obs), LinearNormalizer.fit(demos.action)


def checkpoint_config(
    env: str,
    task: TaskSpec,
    data: Path,
    demos: Demos,
    norms: tuple[LinearNormalizer, LinearNormalizer],
    model: dict,
    obs_steps: int,
    horizon: int,
    action_steps: int,
    abs_action: bool,
) -> dict:
    """The checkpoint config of the run (``training`` is added when saving).

    Args:
        env: the env name.
        task: its task spec (for ``obs_type``).
        data: the demo file, recorded with its size, expert and seed range.
        demos: the demos read from it.
        norms: the (obs, action) normalizers.
        model: the ``model`` section (``checkpoints.training.model_config`` or the ``--init`` checkpoint's).
        obs_steps: T_o.
        horizon: T_p.
        action_steps: T_a.
        abs_action: whether the actions are absolute.
    """
    obs_norm, act_norm = norms
    seeds = demos.attrs.get("seeds", [0]) or [0]
    return {
        "env": env,
        "obs_type": task.obs_type,
        "obs_dim": demos.obs.shape[1],
        "action_dim": demos.action.shape[1],
        "obs_steps": obs_steps,
        "horizon": horizon,
        "action_steps": action_steps,
        "action_start": obs_steps - 1,
        "abs_action": abs_action,
        "model": model,
        "scheduler": dict(SCHEDULER),
        "normalizer": {"obs": obs_norm.to_dict(), "action": act_norm.to_dict()},
        "data": {
            "path": str(data),
            "episodes": len(demos.ends),
            "steps": int(demos.ends[-1]),
            "expert": demos.attrs.get("expert"),
            "seeds": [min(seeds), max(seeds)],
        },
    }


def build_training_net(config: dict, start_policy: DiffusionPolicy | None) -> torch.nn.Module:
    """A fresh net for ``config`` (initialized from the global torch RNG), with the ``--init`` weights if given."""
    net = build_net(config)
    if start_policy is not None:
        net.load_state_dict(start_policy.net.state_dict())
    return net


def sample_batch(
    nobs: torch.Tensor,
    nact: torch.Tensor,
    windows: torch.Tensor,
    obs_steps: int,
    batch_size: int,
    rng: np.random.Generator,
) -> tuple[torch.Tensor, torch.Tensor]:
    """A batch of random windows: normalized (obs [B, T_o, D_o], actions [B, T_p, D_a]).

    Args:
        nobs: normalized observations [N, D_o].
        nact: normalized actions [N, D_a].
        windows: the step indices of each window [W, T_p] (``window_indices``).
        obs_steps: T_o, the obs steps at the start of a window that condition it.
        batch_size: B.
        rng: picks the windows (with replacement).
    """
    idx = windows[torch.from_numpy(rng.integers(0, len(windows), batch_size))]
    return nobs[idx[:, :obs_steps]], nact[idx]


def train_loop(
    policy: DiffusionPolicy,
    ema: EMA,
    opt: torch.optim.Optimizer,
    sched: torch.optim.lr_scheduler.LRScheduler,
    batch: Callable[[], tuple[torch.Tensor, torch.Tensor]],
    steps: int,
    minutes: float,
    save_every: int,
    log: TextIO,
    save: Callable[[int, float | None, bool], None],
    t0: float,
) -> tuple[int, float | None]:
    """Take up to ``steps`` gradient steps on ``policy.compute_loss``; return (steps taken, running loss).

    Args:
        policy: the policy around the net being trained (put in train mode here).
        ema: the EMA of its weights, updated after every step.
        opt: the net's optimizer.
        sched: its LR schedule, stepped after every step.
        batch: draws a normalized (obs, actions) batch.
        steps: the most steps to take.
        minutes: stop after the first step past this wall-clock budget.
        save_every: call ``save(step, running, False)`` every N steps.
        log: gets ``step,loss,lr,elapsed_s`` every 50 steps (the loss a 0.99 running average).
        save: writes the intermediate checkpoints.
        t0: the run's start (``time.time()``), for the budget and the log.
    """
    running = None
    step = 0
    policy.net.train()  # dropout on (the transformer's); the EMA copy that is saved stays in eval mode
    bar = progress_bar("train {task.description}")
    with bar:
        task_id = bar.add_task("", total=steps)
        for step in range(1, steps + 1):
            loss = policy.compute_loss(*batch())
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            ema.update(policy.net)
            running = loss.item() if running is None else 0.99 * running + 0.01 * loss.item()
            if step % 50 == 0:
                log.write(f"{step},{running:.5f},{sched.get_last_lr()[0]:.3e},{time.time() - t0:.1f}\n")
                log.flush()
                bar.update(task_id, completed=step, description=f"loss {running:.4f}")
            if step % save_every == 0:
                save(step, running, False)
            if time.time() - t0 > minutes * 60:
                console.print(f"time budget of {minutes} min reached at step {step}")
                break
    return step, running


def save_checkpoint(out: Path, config: dict, model: torch.nn.Module, training: dict) -> None:
    """Write the checkpoint ``out`` (``model``'s weights, ``config`` with its ``training`` section set)."""
    config["training"] = training
    save_policy(out, config, model)
