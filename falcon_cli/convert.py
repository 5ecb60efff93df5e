"""``falcon convert SRC DST``: any checkpoint we can load, written in our safetensors + JSON format."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .common import check_action_steps
from .ui import console


def convert(
    src: Annotated[Path, typer.Argument(help="A Diffusion Policy .ckpt (or one of our checkpoints).")],
    dst: Annotated[Path, typer.Argument(help="Directory to write config.json + model.safetensors to.")],
    half: Annotated[
        bool, typer.Option(help="Store the weights as float16 (half the size; computed in float32).")
    ] = False,
    action_steps: Annotated[
        int | None,
        typer.Option(
            help="Record this T_a (actions executed per chunk) as the checkpoint's default; the network is unchanged."
        ),
    ] = None,
) -> None:
    """Convert a checkpoint to our safetensors + JSON format (read without running pickled code)."""
    import torch

    from checkpoints import CheckpointError, load_policy, save_policy

    try:
        policy = load_policy(src)
    except CheckpointError as e:
        console.print(f"[bold red]error:[/] {e}")
        raise typer.Exit(code=2) from None
    config = {k: v for k, v in policy.config.items() if k != "format"}
    if action_steps is not None:
        config["action_steps"] = check_action_steps(policy, action_steps)
    save_policy(dst, config, policy.net, torch.float16 if half else torch.float32)
    console.print(
        f"wrote {dst} (env {policy.config.get('env')!r}, obs_dim {policy.obs_dim}, "
        f"action_dim {policy.action_dim}, horizon {policy.horizon})"
    )
