"""``falcon train``: a Diffusion-Policy-style noise predictor (ConditionalUnet1D or TransformerForDiffusion) on
expert demos, sized for a CPU."""

from __future__ import annotations

import copy
import json
import math
import time
from pathlib import Path

import numpy as np
import torch
import typer

from checkpoints.policy import LinearNormalizer, build_net, net_cond, save_policy
from wrappers import make_alphas_cumprod

from .dataset import read_episodes
from .registry import env_name, get_task
from .ui import console, progress_bar


def window_indices(episode_ends: np.ndarray, horizon: int, pad_before: int, pad_after: int) -> np.ndarray:
    """Index windows [W, horizon] into the flat step arrays, edge-padded as Diffusion Policy's SequenceSampler."""
    out = []
    start = 0
    for end in episode_ends:
        length = int(end) - start
        for s in range(-pad_before, length - horizon + pad_after + 1):
            out.append(start + np.clip(np.arange(s, s + horizon), 0, length - 1))
        start = int(end)
    return np.asarray(out, dtype=np.int64)


def model_config(
    arch: str, down_dims: str, kernel_size: int, embed_dim: int, layers: int, heads: int, emb: int, attn_dropout: float
) -> dict:
    """The ``model`` section of a checkpoint config for ``arch`` (unet | transformer)."""
    if arch == "unet":
        return {
            "type": "ConditionalUnet1D",
            "down_dims": [int(d) for d in down_dims.split(",")],
            "kernel_size": kernel_size,
            "n_groups": 8,
            "diffusion_step_embed_dim": embed_dim,
            "cond_predict_scale": True,
            "obs_as_global_cond": True,
        }
    if arch == "transformer":
        return {
            "type": "TransformerForDiffusion",
            "n_layer": layers,
            "n_head": heads,
            "n_emb": emb,
            "p_drop_emb": 0.0,
            "p_drop_attn": attn_dropout,
            "causal_attn": True,
            "time_as_cond": True,
            "obs_as_cond": True,
        }
    raise typer.BadParameter(f"unknown --arch {arch!r}; choose unet or transformer")


def optimizer(net: torch.nn.Module, arch: str, lr: float) -> torch.optim.Optimizer:
    """Diffusion Policy's optimizers: AdamW(0.95, 0.999, wd 1e-6) for the UNet; for the transformer AdamW(0.9,
    0.95) with weight decay 1e-3 on the linear and attention weights only (not biases, norms, embeddings)."""
    if arch == "unet":
        return torch.optim.AdamW(net.parameters(), lr=lr, betas=(0.95, 0.999), weight_decay=1e-6)
    decay = [p for n, p in net.named_parameters() if n.endswith("weight") and p.ndim == 2 and "emb" not in n]
    ids = {id(p) for p in decay}
    rest = [p for p in net.parameters() if id(p) not in ids]
    groups = [{"params": decay, "weight_decay": 1e-3}, {"params": rest, "weight_decay": 0.0}]
    return torch.optim.AdamW(groups, lr=lr, betas=(0.9, 0.95))


class EMA:
    """Diffusion Policy's EMA: decay = 1 - (1 + step)^-0.75, capped at 0.9999."""

    def __init__(self, model: torch.nn.Module, power: float = 0.75, max_decay: float = 0.9999) -> None:
        self.model = copy.deepcopy(model).eval().requires_grad_(False)
        self.power, self.max_decay, self.step = power, max_decay, 0

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        self.step += 1
        decay = min(self.max_decay, max(0.0, 1 - (1 + self.step) ** -self.power))
        for e, p in zip(self.model.parameters(), model.parameters(), strict=True):
            e.mul_(decay).add_(p.detach(), alpha=1 - decay)
        for e, b in zip(self.model.buffers(), model.buffers(), strict=True):
            e.copy_(b)


def train(
    env: str = typer.Argument(..., help="Env the demos come from (pusht, blockpush, lift, can, square, metaworld)."),
    task_name: str | None = typer.Option(
        None, "--task", help="MetaWorld task (with env metaworld), e.g. button-press-v3."
    ),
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
    out = out or Path(f"results/{env}_ckpt")
    if threads:
        torch.set_num_threads(threads)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    arrays, ends, attrs = read_episodes(data, task.data_keys)
    if episodes:
        ends = ends[:episodes]
        arrays = {k: v[: int(ends[-1])] for k, v in arrays.items()}
    obs = torch.from_numpy(task.obs_from_data(arrays).astype(np.float32))
    actions = task.abs_from_data(arrays) if abs_action else arrays["action"]
    act = torch.from_numpy(actions.astype(np.float32))
    obs_norm, act_norm = LinearNormalizer.fit(obs), LinearNormalizer.fit(act)
    start_policy = None
    if init is not None:
        from checkpoints import load_policy

        start_policy = load_policy(init)
        if start_policy.config.get("env") != env:
            raise typer.BadParameter(f"--init {init} was trained on {start_policy.config.get('env')!r}, not {env!r}")
        if bool(start_policy.config.get("abs_action")) != abs_action:
            raise typer.BadParameter(f"--init {init} and --abs-action disagree on the action space")
        obs_norm = LinearNormalizer.from_dict(start_policy.config["normalizer"]["obs"])
        act_norm = LinearNormalizer.from_dict(start_policy.config["normalizer"]["action"])
    nobs, nact = obs_norm.normalize(obs), act_norm.normalize(act)
    windows = torch.from_numpy(window_indices(ends, horizon, obs_steps - 1, action_steps - 1))
    config = {
        "env": env,
        "obs_type": task.obs_type,
        "obs_dim": obs.shape[1],
        "action_dim": act.shape[1],
        "obs_steps": obs_steps,
        "horizon": horizon,
        "action_steps": action_steps,
        "action_start": obs_steps - 1,
        "abs_action": abs_action,
        "model": (
            dict(start_policy.config["model"])
            if start_policy is not None
            else model_config(arch, down_dims, kernel_size, embed_dim, layers, heads, emb, attn_dropout)
        ),
        "scheduler": {
            "num_train_timesteps": 100,
            "beta_schedule": "squaredcos_cap_v2",
            "clip_sample": True,
            "prediction_type": "epsilon",
        },
        "normalizer": {"obs": obs_norm.to_dict(), "action": act_norm.to_dict()},
        "data": {
            "path": str(data),
            "episodes": len(ends),
            "steps": int(ends[-1]),
            "expert": attrs.get("expert"),
            "seeds": [min(attrs.get("seeds", [0]) or [0]), max(attrs.get("seeds", [0]) or [0])],
        },
    }
    if start_policy is not None:
        config["init"] = {"from": str(init), "steps": start_policy.config.get("training", {}).get("steps")}
    net = build_net(config)
    if start_policy is not None:
        net.load_state_dict(start_policy.net.state_dict())
    n_params = sum(p.numel() for p in net.parameters())
    ema = EMA(net)
    arch = "transformer" if config["model"]["type"] == "TransformerForDiffusion" else "unet"
    opt = optimizer(net, arch, lr)
    warmup = 500

    def lr_at(step: int) -> float:
        if step < warmup:
            return (step + 1) / warmup
        return 0.5 * (1 + math.cos(math.pi * min(1.0, (step - warmup) / max(1, steps - warmup))))

    sched = torch.optim.lr_scheduler.LambdaLR(opt, lr_at)
    ac = make_alphas_cumprod(100, "squaredcos_cap_v2")
    out.mkdir(parents=True, exist_ok=True)
    log = (out / "train_log.csv").open("w")
    log.write("step,loss,lr,elapsed_s\n")
    console.print(
        f"{len(ends)} demos, {len(windows)} windows, {n_params / 1e6:.2f}M parameters, "
        f"{torch.get_num_threads()} threads"
    )
    t0 = time.time()
    running = None
    step = 0

    def save(final: bool) -> None:
        config["training"] = {
            "steps": step,
            "batch_size": batch_size,
            "lr": lr,
            "seed": seed,
            "minutes": round((time.time() - t0) / 60, 1),
            "parameters": n_params,
            "final_loss_ema": running,
            "finished": final,
        }
        save_policy(out, config, ema.model)

    net.train()  # dropout on (the transformer's); the EMA copy that is saved stays in eval mode
    bar = progress_bar("train {task.description}")
    with bar:
        task_id = bar.add_task("", total=steps)
        for step in range(1, steps + 1):
            idx = windows[torch.from_numpy(rng.integers(0, len(windows), batch_size))]
            o = net_cond(config, nobs[idx[:, :obs_steps]])
            x0 = nact[idx]
            t = torch.randint(0, 100, (batch_size,))
            noise = torch.randn_like(x0)
            a = ac[t][:, None, None]
            xt = a.sqrt() * x0 + (1 - a).sqrt() * noise
            loss = torch.nn.functional.mse_loss(net(xt, t, o), noise)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            ema.update(net)
            running = loss.item() if running is None else 0.99 * running + 0.01 * loss.item()
            if step % 50 == 0:
                log.write(f"{step},{running:.5f},{sched.get_last_lr()[0]:.3e},{time.time() - t0:.1f}\n")
                log.flush()
                bar.update(task_id, completed=step, description=f"loss {running:.4f}")
            if step % save_every == 0:
                save(False)
            if time.time() - t0 > minutes * 60:
                console.print(f"time budget of {minutes} min reached at step {step}")
                break
    save(True)
    log.close()
    console.print(f"saved {out} after {step} steps in {(time.time() - t0) / 60:.1f} min, loss {running:.4f}")
    (out / "train_summary.json").write_text(json.dumps(config["training"], indent=1))
