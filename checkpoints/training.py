"""How our noise predictors are trained: their ``model`` configs, Diffusion Policy's optimizers, the warmup + cosine
learning-rate schedule and the EMA of the weights that is saved. The objective itself is
``DiffusionPolicy.compute_loss``."""

from __future__ import annotations

import copy
import math

import torch


def model_config(
    arch: str, down_dims: str, kernel_size: int, embed_dim: int, layers: int, heads: int, emb: int, attn_dropout: float
) -> dict:
    """The ``model`` section of a checkpoint config for ``arch``.

    Args:
        arch: ``unet`` (ConditionalUnet1D) or ``transformer`` (TransformerForDiffusion).
        down_dims: the UNet widths per level, comma-separated (``"64,128,256"``).
        kernel_size: the UNet kernel size.
        embed_dim: the UNet diffusion-step embedding size.
        layers: the transformer's decoder layers.
        heads: the transformer's attention heads.
        emb: the transformer's token width.
        attn_dropout: the transformer's attention dropout.

    Raises:
        ValueError: for an unknown ``arch``.

    Example::

        >>> model_config("unet", "16,32", 5, 16, 0, 0, 0, 0.0)["down_dims"]
        [16, 32]
    """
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
    raise ValueError(f"unknown --arch {arch!r}; choose unet or transformer")


def arch_of(model: dict) -> str:
    """The arch (``unet`` | ``transformer``) of a checkpoint config's ``model`` section."""
    return "transformer" if model["type"] == "TransformerForDiffusion" else "unet"


def make_optimizer(net: torch.nn.Module, arch: str, lr: float) -> torch.optim.Optimizer:
    """Diffusion Policy's optimizers: AdamW(0.95, 0.999, wd 1e-6) for the UNet; for the transformer AdamW(0.9,
    0.95) with weight decay 1e-3 on the linear and attention weights only (not biases, norms, embeddings).

    Args:
        net: the noise predictor to optimize.
        arch: ``unet`` or ``transformer`` (see ``arch_of``).
        lr: the peak learning rate.
    """
    if arch == "unet":
        return torch.optim.AdamW(net.parameters(), lr=lr, betas=(0.95, 0.999), weight_decay=1e-6)
    decay = [p for n, p in net.named_parameters() if n.endswith("weight") and p.ndim == 2 and "emb" not in n]
    ids = {id(p) for p in decay}
    rest = [p for p in net.parameters() if id(p) not in ids]
    groups = [{"params": decay, "weight_decay": 1e-3}, {"params": rest, "weight_decay": 0.0}]
    return torch.optim.AdamW(groups, lr=lr, betas=(0.9, 0.95))


def lr_factor(step: int, steps: int, warmup: int = 500) -> float:
    """The learning-rate multiplier at (0-based) ``step`` of ``steps``: linear warmup over ``warmup`` steps, then a
    cosine decay to 0 at ``steps``.

    Example::

        >>> lr_factor(0, 1000), lr_factor(499, 1000), lr_factor(1000, 1000)
        (0.002, 1.0, 0.0)
    """
    if step < warmup:
        return (step + 1) / warmup
    return 0.5 * (1 + math.cos(math.pi * min(1.0, (step - warmup) / max(1, steps - warmup))))


def lr_schedule(opt: torch.optim.Optimizer, steps: int, warmup: int = 500) -> torch.optim.lr_scheduler.LambdaLR:
    """``lr_factor`` as a scheduler on ``opt``, stepped once per optimizer step.

    Args:
        opt: the optimizer whose learning rates it scales.
        steps: the planned number of gradient steps (the cosine reaches 0 there).
        warmup: the linear warmup steps.
    """
    return torch.optim.lr_scheduler.LambdaLR(opt, lambda step: lr_factor(step, steps, warmup))


class EMA:
    """Diffusion Policy's EMA: decay = 1 - (1 + step)^-0.75, capped at 0.9999.

    Args:
        model: the net to follow; its copy (``ema.model``, in eval mode, no gradients) is what is saved.
        power: the decay's warmup power.
        max_decay: the decay's cap.
    """

    def __init__(self, model: torch.nn.Module, power: float = 0.75, max_decay: float = 0.9999) -> None:
        self.model = copy.deepcopy(model).eval().requires_grad_(False)
        self.power, self.max_decay, self.step = power, max_decay, 0

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        """Move the averaged weights towards ``model``'s (after an optimizer step); copy its buffers."""
        self.step += 1
        decay = min(self.max_decay, max(0.0, 1 - (1 + self.step) ** -self.power))
        for e, p in zip(self.model.parameters(), model.parameters(), strict=True):
            e.mul_(decay).add_(p.detach(), alpha=1 - decay)
        for e, b in zip(self.model.buffers(), model.buffers(), strict=True):
            e.copy_(b)
