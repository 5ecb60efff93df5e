"""``falcon train``: a Diffusion-Policy-style noise predictor (ConditionalUnet1D or TransformerForDiffusion) on
expert demos, sized for a CPU.

The CLI glue only: the objective is ``DiffusionPolicy.compute_loss``, the optimizer, LR schedule, EMA and model
configs are in ``checkpoints.training``, the window sampler is ``falcon_cli.dataset.window_indices``."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

import numpy as np
import torch
import typer

from checkpoints.policy import DiffusionPolicy, LinearNormalizer, build_net, save_policy
from checkpoints.training import EMA, arch_of, lr_schedule, make_optimizer, model_config

from .dataset import read_episodes, window_indices
from .options import MetaWorldTask
from .registry import cli_name, env_name, envs_help, get_task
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


def train(
    env: str = typer.Argument(..., help=f"Env the demos come from ({envs_help(with_expert=True)})."),
    task_name: MetaWorldTask = None,
    data: Path | None = typer.Option(None, help="Zarr replay buffer from `falcon collect` (default: data/ENV.zarr)."),
    out: Path | None = typer.Option(None, help="Checkpoint directory to write (default: results/ENV_ckpt)."),
    steps: int = typer.Option(20000, help="Gradient steps (training stops earlier at --minutes)."),
    minutes: float = typer.Option(90.0, help="Wall-clock budget in minutes."),
    batch_size: int = typer.Option(256),
    lr: float = typer.Option(1e-4),
    arch: str = typer.Option(
        "unet", help="Noise predictor: unet (ConditionalUnet1D) or transformer (Diffusion Policy's DP-T)."
    ),
    down_dims: str = typer.Option("64,128,256", help="UNet widths per level."),
    kernel_size: int = typer.Option(5, help="UNet kernel size."),
    embed_dim: int = typer.Option(64, help="UNet diffusion-step embedding size."),
    layers: int = typer.Option(6, help="Transformer decoder layers."),
    heads: int = typer.Option(4, help="Transformer attention heads."),
    emb: int = typer.Option(128, help="Transformer token width."),
    attn_dropout: float = typer.Option(0.3, help="Transformer attention dropout (Diffusion Policy: 0.3)."),
    obs_steps: int = typer.Option(2),
    horizon: int = typer.Option(16),
    action_steps: int = typer.Option(8),
    save_every: int = typer.Option(2000, help="Write the EMA checkpoint every N steps."),
    seed: int = typer.Option(0),
    threads: int = typer.Option(0, help="torch threads (0: all cores)."),
    episodes: int = typer.Option(0, help="Use only the first N demos (0: all)."),
    abs_action: bool = typer.Option(
        False,
        help="Learn absolute actions (blockpush: the commanded effector xy = target + delta, as Diffusion Policy's "
        "*_abs tasks); `falcon eval` then runs the env with abs_action.",
    ),
    init: Path | None = typer.Option(
        None, help="Continue from this checkpoint of ours (its weights, architecture and normalizer; fresh optimizer)."
    ),
) -> None:
    """Train a chunked diffusion policy (DDPM 100 steps, squaredcos_cap_v2, epsilon, clip, EMA)."""
    env = env_name(env, task_name)
    task = get_task(env)
    if abs_action and task.abs_from_data is None:
        raise typer.BadParameter(f"--abs-action is not available for {env} (its env takes delta actions only)")
    data = data or Path(f"data/{env}.zarr")
    if not data.exists():
        raise typer.BadParameter(f"dataset not found: {data} (make it with `falcon collect {cli_name(env)}`)")
    out = out or Path(f"results/{env}_ckpt")
    if threads:
        torch.set_num_threads(threads)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    demos = load_demos(data, task, episodes, abs_action)
    start_policy = load_init(init, env, abs_action) if init is not None else None
    norms = normalizers(demos, start_policy)
    nobs, nact = norms[0].normalize(demos.obs), norms[1].normalize(demos.action)
    windows = torch.from_numpy(window_indices(demos.ends, horizon, obs_steps - 1, action_steps - 1))
    if start_policy is not None:
        model = dict(start_policy.config["model"])
    else:
        try:
            model = model_config(arch, down_dims, kernel_size, embed_dim, layers, heads, emb, attn_dropout)
        except ValueError as e:
            raise typer.BadParameter(str(e)) from None
    config = checkpoint_config(env, task, data, demos, norms, model, obs_steps, horizon, action_steps, abs_action)
    if start_policy is not None:
        config["init"] = {"from": str(init), "steps": start_policy.config.get("training", {}).get("steps")}
    policy = DiffusionPolicy(config, build_training_net(config, start_policy))
    n_params = sum(p.numel() for p in policy.net.parameters())
    ema = EMA(policy.net)
    opt = make_optimizer(policy.net, arch_of(config["model"]), lr)
    sched = lr_schedule(opt, steps)
    out.mkdir(parents=True, exist_ok=True)
    log = (out / "train_log.csv").open("w")
    log.write("step,loss,lr,elapsed_s\n")
    console.print(
        f"{len(demos.ends)} demos, {len(windows)} windows, {n_params / 1e6:.2f}M parameters, "
        f"{torch.get_num_threads()} threads"
    )
    t0 = time.time()

    def save(step: int, running: float | None, final: bool) -> None:
        training = {
            "steps": step,
            "batch_size": batch_size,
            "lr": lr,
            "seed": seed,
            "minutes": round((time.time() - t0) / 60, 1),
            "parameters": n_params,
            "final_loss_ema": running,
            "finished": final,
            "num_train_timesteps": config["scheduler"]["num_train_timesteps"],  # loading checks the schedule
        }
        save_checkpoint(out, config, ema.model, training)

    def batch() -> tuple[torch.Tensor, torch.Tensor]:
        return sample_batch(nobs, nact, windows, obs_steps, batch_size, rng)

    step, running = train_loop(policy, ema, opt, sched, batch, steps, minutes, save_every, log, save, t0)
    save(step, running, True)
    log.close()
    console.print(f"saved {out} after {step} steps in {(time.time() - t0) / 60:.1f} min, loss {running:.4f}")
    (out / "train_summary.json").write_text(json.dumps(config["training"], indent=1))
