"""Checkpoints trained here from our scripted experts, and ``load_policy`` that turns them into policies."""

from __future__ import annotations

from pathlib import Path

from .policy import CheckpointError, DiffusionPolicy, load_our_policy, save_policy

BUNDLED = Path(__file__).parent


def load_policy(path: str | Path) -> DiffusionPolicy:
    """Load a checkpoint as a policy following the Falcon protocol, detecting the format: our directory
    (``config.json`` + ``model.safetensors``) or an original Diffusion Policy ``.ckpt`` (read without unpickling
    anything but tensors and config containers).

    Example::

        >>> policy = load_policy("checkpoints/pusht")
        >>> policy = load_policy("epoch=0550-test_mean_score=0.969.ckpt")
    """
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint not found: {path}")
    if path.is_file() and path.name not in ("config.json", "model.safetensors"):
        from .dp_loader import load_dp_policy

        return load_dp_policy(path)
    return load_our_policy(path)


def bundled(env: str) -> Path:
    """Path of the checkpoint bundled for ``env``."""
    return BUNDLED / env


__all__ = ["CheckpointError", "DiffusionPolicy", "bundled", "load_policy", "save_policy"]
