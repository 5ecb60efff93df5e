"""Checkpoints trained here from our scripted experts, and ``load_policy`` that turns them into policies."""

from __future__ import annotations

from pathlib import Path

from .policy import CheckpointError, UnetPolicy, load_our_policy, save_policy

BUNDLED = Path(__file__).parent


def load_policy(path: str | Path) -> UnetPolicy:
    """Load a checkpoint as a policy following the Falcon protocol (format detected from the files)."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint not found: {path}")
    return load_our_policy(path)


def bundled(env: str) -> Path:
    """Path of the checkpoint bundled for ``env``."""
    return BUNDLED / env


__all__ = ["CheckpointError", "UnetPolicy", "bundled", "load_policy", "save_policy"]
