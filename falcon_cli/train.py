"""``falcon train``: a Diffusion-Policy-style noise predictor (ConditionalUnet1D or TransformerForDiffusion) on
expert demos, sized for a CPU.

The command only; the run's steps are in ``falcon_cli.training_run`` (imported, with torch, when it runs, so
``falcon --help`` stays fast)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer

from .options import MetaWorldTask
from .registry import cli_name, env_name, envs_help, get_task
from .ui import console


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
    import numpy as np
    import torch

    from checkpoints.policy import DiffusionPolicy
    from checkpoints.training import EMA, arch_of, lr_schedule, make_optimizer, model_config

    from .dataset import window_indices
    from .training_run import (
        build_training_net,
        checkpoint_config,
        load_demos,
        load_init,
        normalizers,
        sample_batch,
        save_checkpoint,
        train_loop,
    )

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
