"""The schema of our checkpoint's ``config.json``, checked before any tensor is allocated, and the weights checked
against it before they are loaded.

A config is data a user may have edited or received: every field is checked for type and range (``"false"`` is not
a bool, a 1-element normalizer is not 20 dims), the network's sizes are bounded so that a config alone cannot ask
for gigabytes, and the schedule must be the one the net was trained with when the training record names it. Each
refusal is one ``CheckpointError`` line naming the file, the field and the value.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import torch

from .policy import CheckpointError

MAX_DIM = 4096  # obs / action / embedding / channel sizes
MAX_STEPS = 1024  # obs_steps, horizon
MAX_TRAIN_TIMESTEPS = 10_000
MAX_LAYERS = 64
MAX_PARAMETERS = 200_000_000  # the net a config may describe (our checkpoints: 1-4M; DP's largest: ~260M floats x 4 B)
BETA_SCHEDULES = ("linear", "scaled_linear", "squaredcos_cap_v2")
MODELS = ("ConditionalUnet1D", "TransformerForDiffusion")


class _Checker:
    """Reads fields of one config with checks; every failure names the file and the field."""

    def __init__(self, where: Path | str) -> None:
        self.where = where

    def fail(self, field: str, message: str) -> CheckpointError:
        return CheckpointError(f"{self.where}: {field} {message}")

    def get(self, d: Any, key: str, field: str) -> Any:
        if not isinstance(d, dict):
            raise self.fail(field.rsplit(".", 1)[0] or field, f"must be an object, got {type(d).__name__}")
        if key not in d:
            raise self.fail(field, "is missing")
        return d[key]

    def int(self, d: dict, key: str, field: str, low: int = 1, high: int = MAX_DIM, default: Any = None) -> int:
        v = d.get(key, default) if default is not None else self.get(d, key, field)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(field, f"must be an integer, got {v!r}")
        if not low <= v <= high:
            raise self.fail(field, f"must be in [{low}, {high}], got {v}")
        return v

    def bool(self, d: dict, key: str, field: str, default: bool | None = None) -> bool:
        v = d.get(key, default) if default is not None else self.get(d, key, field)
        if not isinstance(v, bool):
            raise self.fail(field, f"must be true or false, got {v!r}")
        return v

    def choice(self, d: dict, key: str, field: str, choices: tuple[str, ...], default: str | None = None) -> str:
        v = d.get(key, default) if default is not None else self.get(d, key, field)
        if v not in choices:
            raise self.fail(field, f"must be one of {', '.join(choices)}, got {v!r}")
        return v

    def reals(self, d: dict, key: str, field: str, n: int, nonzero: bool = False) -> None:
        v = self.get(d, key, field)
        if not isinstance(v, list) or len(v) != n:
            got = f"{len(v)} values" if isinstance(v, list) else repr(type(v).__name__)
            raise self.fail(field, f"must be a list of {n} numbers, got {got}")
        for x in v:
            if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x) or (nonzero and x == 0):
                raise self.fail(field, f"must hold finite{' nonzero' if nonzero else ''} numbers, got {x!r}")


def _unet_parameters(action_dim: int, cond: int, embed: int, dims: list[int], kernel: int) -> int:
    """A generous upper bound of a ConditionalUnet1D's parameter count (to refuse a config before building it)."""
    total, prev = 0, action_dim
    for d in dims:
        total += 2 * (prev * d * kernel + d * d * kernel) + 4 * d * (embed + cond) + prev * d
        prev = d
    return total * 3 + embed * embed * 8


def validate_config(config: Any, where: Path | str = "config.json") -> None:
    """Check every field a policy is built from; raise ``CheckpointError`` naming the first bad one.

    >>> import json
    >>> cfg = json.loads(open("checkpoints/pusht/config.json").read())
    >>> validate_config(cfg)
    >>> cfg["scheduler"]["clip_sample"] = "false"
    >>> validate_config(cfg, "pusht/config.json")
    Traceback (most recent call last):
    ...
    checkpoints.policy.CheckpointError: pusht/config.json: scheduler.clip_sample must be true or false, got 'false'
    """
    c = _Checker(where)
    if not isinstance(config, dict):
        raise c.fail("the config", f"must be a JSON object, got {type(config).__name__}")
    obs_steps = c.int(config, "obs_steps", "obs_steps", high=MAX_STEPS)
    horizon = c.int(config, "horizon", "horizon", high=MAX_STEPS)
    action_steps = c.int(config, "action_steps", "action_steps", high=horizon)
    obs_dim = c.int(config, "obs_dim", "obs_dim")
    action_dim = c.int(config, "action_dim", "action_dim")
    start = c.int(config, "action_start", "action_start", low=0, high=horizon, default=obs_steps - 1)
    if start + action_steps > horizon:
        raise c.fail("action_start", f"+ action_steps ({start} + {action_steps}) exceeds the horizon {horizon}")
    sched = c.get(config, "scheduler", "scheduler")
    k = c.int(sched, "num_train_timesteps", "scheduler.num_train_timesteps", low=2, high=MAX_TRAIN_TIMESTEPS)
    c.choice(sched, "beta_schedule", "scheduler.beta_schedule", BETA_SCHEDULES)
    c.bool(sched, "clip_sample", "scheduler.clip_sample", default=True)
    c.choice(sched, "prediction_type", "scheduler.prediction_type", ("epsilon",), default="epsilon")
    record = config.get("training")
    trained = record.get("num_train_timesteps") if isinstance(record, dict) else None
    if trained is not None and trained != k:
        raise c.fail("scheduler.num_train_timesteps", f"is {k}, but the net was trained with {trained}")
    norm = c.get(config, "normalizer", "normalizer")
    for part, n in (("obs", obs_dim), ("action", action_dim)):
        block = c.get(norm, part, f"normalizer.{part}")
        c.reals(block, "scale", f"normalizer.{part}.scale", n, nonzero=True)
        c.reals(block, "offset", f"normalizer.{part}.offset", n)
    model = c.get(config, "model", "model")
    kind = c.choice(model, "type", "model.type", MODELS, default="ConditionalUnet1D")
    if kind == "TransformerForDiffusion":
        layers = c.int(model, "n_layer", "model.n_layer", high=MAX_LAYERS)
        heads = c.int(model, "n_head", "model.n_head", high=MAX_DIM)
        emb = c.int(model, "n_emb", "model.n_emb")
        if emb % heads:
            raise c.fail("model.n_emb", f"({emb}) must be a multiple of model.n_head ({heads})")
        params = layers * 16 * emb * emb
    else:
        embed = c.int(model, "diffusion_step_embed_dim", "model.diffusion_step_embed_dim")
        dims = c.get(model, "down_dims", "model.down_dims")
        if not isinstance(dims, list) or not 1 <= len(dims) <= 8:
            raise c.fail("model.down_dims", f"must be a list of 1 to 8 sizes, got {dims!r}")
        if not all(isinstance(d, int) and not isinstance(d, bool) and 1 <= d <= MAX_DIM for d in dims):
            raise c.fail("model.down_dims", f"must hold integers in [1, {MAX_DIM}], got {dims!r}")
        kernel = c.int(model, "kernel_size", "model.kernel_size", high=31)
        groups = c.int(model, "n_groups", "model.n_groups", high=MAX_DIM)
        if any(d % groups for d in dims):
            raise c.fail("model.n_groups", f"({groups}) must divide every down dim {dims}")
        c.bool(model, "cond_predict_scale", "model.cond_predict_scale")
        params = _unet_parameters(action_dim, obs_dim * obs_steps, embed, dims, kernel)
    if params > MAX_PARAMETERS:
        raise c.fail("model", f"describes a net of about {params:,} parameters (limit {MAX_PARAMETERS:,})")


def check_weights(state: dict[str, torch.Tensor], expected: dict[str, torch.Tensor], where: Path | str) -> None:
    """Every weight present, no stray ones, each with the shape the config's net expects (``expected``: its state
    dict, e.g. built on the meta device) and a floating or integer dtype, all finite."""
    missing = [k for k in expected if k not in state]
    unexpected = [k for k in state if k not in expected]
    if missing or unexpected:
        raise CheckpointError(f"{where} does not match its config: missing {missing[:3]}, unexpected {unexpected[:3]}")
    for name, want in expected.items():
        got = state[name]
        if tuple(got.shape) != tuple(want.shape):
            raise CheckpointError(
                f"{where}: weight {name} has shape {tuple(got.shape)}, the config's net needs {tuple(want.shape)}"
            )
        if got.is_floating_point() != want.is_floating_point():
            raise CheckpointError(f"{where}: weight {name} is {got.dtype}, the config's net needs {want.dtype}")
        if got.is_floating_point() and not torch.isfinite(got).all():
            raise CheckpointError(f"{where}: weight {name} holds NaN or inf")
