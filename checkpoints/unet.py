"""Diffusion Policy's ConditionalUnet1D (FiLM on the timestep embedding and the flattened observations).

Module names and layout follow the original so its state dicts load key for key.
"""

from __future__ import annotations

import math

import torch
from torch import nn


class SinusoidalPosEmb(nn.Module):
    """Sinusoidal timestep embedding [B] -> [B, dim]."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.dim = dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        half = self.dim // 2
        scale = math.log(10000) / (half - 1)
        freqs = torch.exp(torch.arange(half, device=x.device) * -scale)
        emb = x[:, None].float() * freqs[None, :]
        return torch.cat((emb.sin(), emb.cos()), dim=-1)


class Conv1dBlock(nn.Module):
    """Conv1d -> GroupNorm -> Mish."""

    def __init__(self, inp: int, out: int, kernel_size: int, n_groups: int = 8) -> None:
        super().__init__()
        self.block = nn.Sequential(
            nn.Conv1d(inp, out, kernel_size, padding=kernel_size // 2), nn.GroupNorm(n_groups, out), nn.Mish()
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.block(x)


class _ToChannel(nn.Module):
    """[B, C] -> [B, C, 1] (the original's einops Rearrange; no parameters)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.unsqueeze(-1)


class ConditionalResidualBlock1D(nn.Module):
    """Two conv blocks with FiLM (scale and bias, or bias only) from the conditioning vector in between."""

    def __init__(
        self,
        inp: int,
        out: int,
        cond_dim: int,
        kernel_size: int = 3,
        n_groups: int = 8,
        cond_predict_scale: bool = False,
    ) -> None:
        super().__init__()
        self.blocks = nn.ModuleList(
            [Conv1dBlock(inp, out, kernel_size, n_groups), Conv1dBlock(out, out, kernel_size, n_groups)]
        )
        self.out_channels = out
        self.cond_predict_scale = cond_predict_scale
        channels = out * 2 if cond_predict_scale else out
        self.cond_encoder = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, channels), _ToChannel())
        self.residual_conv = nn.Conv1d(inp, out, 1) if inp != out else nn.Identity()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        out = self.blocks[0](x)
        embed = self.cond_encoder(cond)
        if self.cond_predict_scale:
            embed = embed.reshape(embed.shape[0], 2, self.out_channels, 1)
            out = embed[:, 0] * out + embed[:, 1]
        else:
            out = out + embed
        out = self.blocks[1](out)
        return out + self.residual_conv(x)


class Downsample1d(nn.Module):
    def __init__(self, dim: int) -> None:
        super().__init__()
        self.conv = nn.Conv1d(dim, dim, 3, 2, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(x)


class Upsample1d(nn.Module):
    def __init__(self, dim: int) -> None:
        super().__init__()
        self.conv = nn.ConvTranspose1d(dim, dim, 4, 2, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(x)


class ConditionalUnet1D(nn.Module):
    """1D temporal UNet noise predictor: ``forward(sample [B, T, C], timestep [B], global_cond [B, G])``.

    Example::

        >>> net = ConditionalUnet1D(input_dim=2, global_cond_dim=40, down_dims=(64, 128, 256))
        >>> net(torch.zeros(3, 16, 2), torch.tensor([0, 5, 99]), torch.zeros(3, 40)).shape
        torch.Size([3, 16, 2])
    """

    def __init__(
        self,
        input_dim: int,
        global_cond_dim: int | None = None,
        diffusion_step_embed_dim: int = 256,
        down_dims: tuple[int, ...] = (256, 512, 1024),
        kernel_size: int = 3,
        n_groups: int = 8,
        cond_predict_scale: bool = False,
    ) -> None:
        super().__init__()
        all_dims = [input_dim, *down_dims]
        start_dim = down_dims[0]
        dsed = diffusion_step_embed_dim
        self.diffusion_step_encoder = nn.Sequential(
            SinusoidalPosEmb(dsed), nn.Linear(dsed, dsed * 4), nn.Mish(), nn.Linear(dsed * 4, dsed)
        )
        cond_dim = dsed + (global_cond_dim or 0)
        in_out = list(zip(all_dims[:-1], all_dims[1:], strict=True))
        mid = all_dims[-1]

        def block(a: int, b: int) -> ConditionalResidualBlock1D:
            return ConditionalResidualBlock1D(a, b, cond_dim, kernel_size, n_groups, cond_predict_scale)

        self.mid_modules = nn.ModuleList([block(mid, mid), block(mid, mid)])
        self.down_modules = nn.ModuleList()
        for i, (d_in, d_out) in enumerate(in_out):
            last = i >= len(in_out) - 1
            self.down_modules.append(
                nn.ModuleList(
                    [block(d_in, d_out), block(d_out, d_out), Downsample1d(d_out) if not last else nn.Identity()]
                )
            )
        self.up_modules = nn.ModuleList()
        for i, (d_in, d_out) in enumerate(reversed(in_out[1:])):
            last = i >= len(in_out) - 1
            self.up_modules.append(
                nn.ModuleList(
                    [block(d_out * 2, d_in), block(d_in, d_in), Upsample1d(d_in) if not last else nn.Identity()]
                )
            )
        self.final_conv = nn.Sequential(
            Conv1dBlock(start_dim, start_dim, kernel_size), nn.Conv1d(start_dim, input_dim, 1)
        )

    def forward(
        self, sample: torch.Tensor, timestep: torch.Tensor, global_cond: torch.Tensor | None = None
    ) -> torch.Tensor:
        x = sample.transpose(1, 2)
        timestep = timestep.expand(x.shape[0]) if timestep.ndim == 1 and len(timestep) == 1 else timestep
        feature = self.diffusion_step_encoder(timestep)
        if global_cond is not None:
            feature = torch.cat([feature, global_cond], dim=-1)
        skips = []
        for resnet, resnet2, down in self.down_modules:
            x = resnet2(resnet(x, feature), feature)
            skips.append(x)
            x = down(x)
        for m in self.mid_modules:
            x = m(x, feature)
        for resnet, resnet2, up in self.up_modules:
            x = torch.cat((x, skips.pop()), dim=1)
            x = up(resnet2(resnet(x, feature), feature))
        return self.final_conv(x).transpose(1, 2)
