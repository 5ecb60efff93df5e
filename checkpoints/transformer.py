"""Diffusion Policy's TransformerForDiffusion (the "DP-T" noise predictor), in its low-dim, obs-as-cond form.

Why: on BlockPush, Diffusion Policy's CNN reaches p2 0.11 while its transformer reaches 0.94 (Diffusion Policy,
Table 4), and Falcon's BlockPush figures come from the transformer. The encoder turns the diffusion-step token and
one token per observation step into a memory; a causal decoder over the action tokens cross-attends to it.
With ``causal_attn``, action token ``t`` sees action tokens ``<= t`` and observation tokens ``<= t`` (plus the
step token), as in the original. Module names follow the original so its state dicts load key for key.
"""

from __future__ import annotations

import torch
from torch import nn

from .unet import SinusoidalPosEmb


def _additive(mask: torch.Tensor) -> torch.Tensor:
    """Boolean "may attend" mask -> additive float mask (0 where allowed, -inf elsewhere)."""
    return torch.zeros(mask.shape).masked_fill(~mask, float("-inf"))


class TransformerForDiffusion(nn.Module):
    """Noise predictor ``eps(x_t, t, obs)`` for action chunks [B, T_p, D_a] given observations [B, T_o, D_o].

    Example::

        >>> net = TransformerForDiffusion(input_dim=2, output_dim=2, horizon=5, n_obs_steps=3, cond_dim=16,
        ...                               n_layer=2, n_head=4, n_emb=64)
        >>> net(torch.zeros(1, 5, 2), torch.tensor([10]), torch.zeros(1, 3, 16)).shape
        torch.Size([1, 5, 2])
    """

    def __init__(
        self,
        input_dim: int,
        output_dim: int,
        horizon: int,
        n_obs_steps: int,
        cond_dim: int,
        n_layer: int = 8,
        n_head: int = 4,
        n_emb: int = 256,
        p_drop_emb: float = 0.0,
        p_drop_attn: float = 0.3,
        causal_attn: bool = True,
    ) -> None:
        super().__init__()
        self.horizon, self.n_obs_steps = horizon, n_obs_steps
        t_cond = 1 + n_obs_steps  # the diffusion-step token, then one token per observation step
        self.input_emb = nn.Linear(input_dim, n_emb)
        self.pos_emb = nn.Parameter(torch.zeros(1, horizon, n_emb))
        self.drop = nn.Dropout(p_drop_emb)
        self.time_emb = SinusoidalPosEmb(n_emb)
        self.cond_obs_emb = nn.Linear(cond_dim, n_emb)
        self.cond_pos_emb = nn.Parameter(torch.zeros(1, t_cond, n_emb))
        self.encoder = nn.Sequential(nn.Linear(n_emb, 4 * n_emb), nn.Mish(), nn.Linear(4 * n_emb, n_emb))
        layer = nn.TransformerDecoderLayer(
            d_model=n_emb,
            nhead=n_head,
            dim_feedforward=4 * n_emb,
            dropout=p_drop_attn,
            activation="gelu",
            batch_first=True,
            norm_first=True,
        )
        self.decoder = nn.TransformerDecoder(layer, num_layers=n_layer)
        if causal_attn:
            t = torch.arange(horizon)
            self.register_buffer("mask", _additive(t[:, None] >= t[None, :]), persistent=False)
            s = torch.arange(t_cond)
            self.register_buffer("memory_mask", _additive(t[:, None] >= s[None, :] - 1), persistent=False)
        else:
            self.mask = self.memory_mask = None
        self.ln_f = nn.LayerNorm(n_emb)
        self.head = nn.Linear(n_emb, output_dim)
        self._init_weights()

    def _init_weights(self) -> None:
        """The original's initialisation: N(0, 0.02) weights, zero biases, zero-mean position embeddings."""
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.normal_(m.weight, 0.0, 0.02)
                if m.bias is not None:
                    nn.init.zeros_(m.bias)
            elif isinstance(m, nn.MultiheadAttention):
                for w in (m.in_proj_weight, m.q_proj_weight, m.k_proj_weight, m.v_proj_weight):
                    if w is not None:
                        nn.init.normal_(w, 0.0, 0.02)
                for b in (m.in_proj_bias, m.bias_k, m.bias_v):
                    if b is not None:
                        nn.init.zeros_(b)
            elif isinstance(m, nn.LayerNorm):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)
        nn.init.normal_(self.pos_emb, 0.0, 0.02)
        nn.init.normal_(self.cond_pos_emb, 0.0, 0.02)

    def forward(self, sample: torch.Tensor, timestep: torch.Tensor | int, cond: torch.Tensor) -> torch.Tensor:
        """``sample`` [B, T_p, D_a], ``timestep`` [B] or scalar, ``cond`` [B, T_o, D_o] -> noise [B, T_p, D_a]."""
        timesteps = torch.as_tensor(timestep, device=sample.device)
        if timesteps.ndim == 0:
            timesteps = timesteps[None]
        timesteps = timesteps.expand(sample.shape[0])
        memory = torch.cat([self.time_emb(timesteps)[:, None], self.cond_obs_emb(cond)], dim=1)
        memory = self.encoder(self.drop(memory + self.cond_pos_emb[:, : memory.shape[1]]))
        x = self.drop(self.input_emb(sample) + self.pos_emb[:, : sample.shape[1]])
        x = self.decoder(tgt=x, memory=memory, tgt_mask=self.mask, memory_mask=self.memory_mask)
        return self.head(self.ln_f(x))
