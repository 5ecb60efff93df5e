"""Our checkpoint format (safetensors weights + JSON config) and the policy it loads into.

Loading never unpickles: weights are safetensors, everything else is JSON.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file

from wrappers import make_alphas_cumprod

from .transformer import TransformerForDiffusion
from .unet import ConditionalUnet1D

FORMAT = "falcon-policy/1"


class CheckpointError(ValueError):
    """A checkpoint that cannot be loaded (missing, truncated, corrupt, or for another env)."""


class LinearNormalizer:
    """Per-dimension affine map to [-1, 1] (Diffusion Policy's ``limits`` mode): ``y = x * scale + offset``."""

    def __init__(self, scale: torch.Tensor, offset: torch.Tensor) -> None:
        self.scale, self.offset = scale.float(), offset.float()

    @classmethod
    def fit(cls, data: torch.Tensor, eps: float = 1e-4) -> LinearNormalizer:
        lo, hi = data.min(0).values, data.max(0).values
        span = hi - lo
        flat = span < eps
        span = torch.where(flat, torch.full_like(span, 2.0), span)
        scale = 2.0 / span
        offset = torch.where(flat, -lo * scale, -1.0 - lo * scale)
        return cls(scale, offset)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.scale + self.offset

    def unnormalize(self, y: torch.Tensor) -> torch.Tensor:
        return (y - self.offset) / self.scale

    def to_dict(self) -> dict:
        return {"scale": self.scale.tolist(), "offset": self.offset.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> LinearNormalizer:
        return cls(torch.tensor(d["scale"]), torch.tensor(d["offset"]))


class DiffusionPolicy:
    """A Diffusion-Policy-style chunked policy following the Falcon policy protocol: a ConditionalUnet1D (global
    obs conditioning) or a TransformerForDiffusion (one token per obs step), as its config says.

    Example::

        >>> from checkpoints import load_policy
        >>> policy = load_policy("checkpoints/pusht")
        >>> policy.obs_dim, policy.horizon, policy.action_steps
        (20, 16, 8)
    """

    def __init__(self, config: dict, net: torch.nn.Module | None = None) -> None:
        self.config = config
        self.obs_steps = int(config["obs_steps"])
        self.horizon = int(config["horizon"])
        self.action_steps = int(config["action_steps"])
        self.obs_dim = int(config["obs_dim"])
        self.action_dim = int(config["action_dim"])
        self.action_start = int(config.get("action_start", self.obs_steps - 1))
        sched = config["scheduler"]
        self.alphas_cumprod = make_alphas_cumprod(
            sched["num_train_timesteps"],
            sched["beta_schedule"],
            sched.get("beta_start", 1e-4),
            sched.get("beta_end", 0.02),
        )
        self.clip_sample = bool(sched.get("clip_sample", True))
        self.scheduler_config = {
            k: sched[k] for k in ("timestep_spacing", "steps_offset", "set_alpha_to_one") if k in sched
        }
        self.obs_normalizer = LinearNormalizer.from_dict(config["normalizer"]["obs"])
        self.action_normalizer = LinearNormalizer.from_dict(config["normalizer"]["action"])
        self.net = net if net is not None else build_net(config)
        self.net.eval()

    @property
    def env(self) -> str:
        return self.config.get("env", "?")

    def normalize_obs(self, obs: torch.Tensor) -> torch.Tensor:
        return self.obs_normalizer.normalize(obs)

    def unnormalize_action(self, a: torch.Tensor) -> torch.Tensor:
        return self.action_normalizer.unnormalize(a)

    def predict_noise(self, obs: torch.Tensor, latents: torch.Tensor, timesteps: torch.Tensor) -> torch.Tensor:
        return self.net(latents, timesteps, net_cond(self.config, obs))

    def compute_loss(
        self, obs: torch.Tensor, actions: torch.Tensor, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """The DDPM training objective (epsilon prediction) on a batch of demo windows.

        Samples a timestep ``t`` uniformly in ``[0, K)`` and Gaussian noise ``eps`` per window, noises the actions
        with this policy's schedule, ``x_t = sqrt(a_t) x_0 + sqrt(1 - a_t) eps`` (``a = alphas_cumprod``), and
        returns the mean squared error between the net's prediction from ``(x_t, t, obs)`` and ``eps``. The net is
        used in whatever mode it is in (call ``policy.net.train()`` for dropout); gradients flow.

        Args:
            obs: normalized observation windows [B, T_o, D_o].
            actions: normalized action windows [B, T_p, D_a], the clean samples ``x_0``.
            generator: the random generator to draw ``t`` and the noise from (in that order); the global one
                when None.

        Returns:
            The scalar loss.

        Example::

            >>> from checkpoints import load_policy
            >>> policy = load_policy("checkpoints/pusht")
            >>> obs = torch.zeros(4, policy.obs_steps, policy.obs_dim)
            >>> actions = torch.zeros(4, policy.horizon, policy.action_dim)
            >>> loss = policy.compute_loss(obs, actions, generator=torch.Generator().manual_seed(0))
            >>> loss.shape, bool(loss > 0)
            (torch.Size([]), True)
        """
        alphas_cumprod = self.alphas_cumprod.to(actions.device)
        t = torch.randint(0, len(alphas_cumprod), (actions.shape[0],), generator=generator, device=actions.device)
        noise = torch.randn_like(actions, generator=generator)
        a = alphas_cumprod[t][:, None, None]
        noisy = a.sqrt() * actions + (1 - a).sqrt() * noise
        return torch.nn.functional.mse_loss(self.net(noisy, t, net_cond(self.config, obs)), noise)

    def recommended_falcon(self) -> dict[str, Any] | None:
        """The Falcon parameters this checkpoint's model card recommends (per solver), if any."""
        return self.config.get("falcon")


def net_cond(config: dict, obs: torch.Tensor) -> torch.Tensor:
    """The network's conditioning from normalized obs [B, T_o, D_o]: flattened for the UNet (global FiLM
    conditioning), one token per step for the transformer."""
    return obs if config["model"].get("type") == "TransformerForDiffusion" else obs.flatten(1)


def build_net(config: dict) -> torch.nn.Module:
    """The noise predictor a config describes: ``ConditionalUnet1D`` (default) or ``TransformerForDiffusion``."""
    m = config["model"]
    if m.get("type") == "TransformerForDiffusion":
        return TransformerForDiffusion(
            input_dim=config["action_dim"],
            output_dim=config["action_dim"],
            horizon=config["horizon"],
            n_obs_steps=config["obs_steps"],
            cond_dim=config["obs_dim"],
            n_layer=m["n_layer"],
            n_head=m["n_head"],
            n_emb=m["n_emb"],
            p_drop_emb=m.get("p_drop_emb", 0.0),
            p_drop_attn=m.get("p_drop_attn", 0.3),
            causal_attn=m.get("causal_attn", True),
        )
    return ConditionalUnet1D(
        input_dim=config["action_dim"],
        global_cond_dim=config["obs_dim"] * config["obs_steps"],
        diffusion_step_embed_dim=m["diffusion_step_embed_dim"],
        down_dims=tuple(m["down_dims"]),
        kernel_size=m["kernel_size"],
        n_groups=m["n_groups"],
        cond_predict_scale=m["cond_predict_scale"],
    )


def save_policy(path: str | Path, config: dict, net: torch.nn.Module, dtype: torch.dtype = torch.float32) -> Path:
    """Write ``path/model.safetensors`` (weights stored as ``dtype``; float16 halves the file) and
    ``path/config.json``. Loading always computes in float32."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    state = {
        k: v.detach().to(dtype if v.is_floating_point() else v.dtype).contiguous().cpu()
        for k, v in net.state_dict().items()
    }
    save_file(state, str(path / "model.safetensors"))
    (path / "config.json").write_text(json.dumps({"format": FORMAT, **config}, indent=1))
    return path


def load_our_policy(path: str | Path) -> DiffusionPolicy:
    """Load our safetensors + JSON checkpoint directory (or its ``config.json`` / ``model.safetensors``)."""
    path = Path(path)
    if path.is_file():
        path = path.parent
    cfg_path, weights = path / "config.json", path / "model.safetensors"
    if not cfg_path.exists() or not weights.exists():
        raise CheckpointError(f"{path} is not a Falcon checkpoint: expected config.json and model.safetensors")
    try:
        config = json.loads(cfg_path.read_text())
    except json.JSONDecodeError as e:
        raise CheckpointError(f"{cfg_path} is corrupt or truncated: {e}") from e
    if not isinstance(config, dict) or config.get("format") != FORMAT:
        got = config.get("format") if isinstance(config, dict) else type(config).__name__
        raise CheckpointError(f"{cfg_path}: unknown format {got!r}, expected {FORMAT!r}")
    from .config_schema import check_weights, validate_config

    validate_config(config, cfg_path)  # before anything is allocated
    try:
        state = load_file(str(weights))
    except Exception as e:  # safetensors raises its own error types for truncated headers/data
        raise CheckpointError(f"{weights} is corrupt or truncated: {e}") from e
    with torch.device("meta"):  # the shapes the config's net needs, without allocating it
        expected = build_net(config).state_dict()
    check_weights(state, expected, weights)
    net = build_net(config)
    net.load_state_dict(state)
    return DiffusionPolicy(config, net)
