"""Checkpoints trained here from our scripted experts, and ``load_policy`` that turns them into policies."""

from __future__ import annotations

import hashlib
import json
from functools import lru_cache
from pathlib import Path

from .policy import CheckpointError, DiffusionPolicy, load_our_policy, save_policy

BUNDLED = Path(__file__).parent
SAMPLER_KEYS = ("falcon", "tuning")  # config.json's sampler recommendations: not part of the checkpoint's identity


def load_policy(path: str | Path) -> DiffusionPolicy:
    """Load a checkpoint as a policy following the Falcon protocol, detecting the format: our directory
    (``config.json`` + ``model.safetensors``) or an original Diffusion Policy ``.ckpt`` (read without unpickling
    anything but tensors and config containers).

    Example::

        >>> policy = load_policy("checkpoints/pusht")
        >>> policy = load_policy("epoch=0550-test_mean_score=0.969.ckpt")  # doctest: +SKIP
    """
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint not found: {path}")
    if path.is_file() and path.name not in ("config.json", "model.safetensors"):
        from .dp_loader import load_dp_policy

        return load_dp_policy(path)
    return load_our_policy(path)


def checkpoint_digest(path: str | Path) -> str:
    """A short content hash of a checkpoint (our directory's ``config.json`` + ``model.safetensors``, or the file),
    so results and resumable logs know which weights made them, whatever the path. The sampler recommendations in
    ``config.json`` (``falcon``, ``tuning``: what ``falcon tune --write`` stores) are left out: every run names its
    sampler in full, so writing a tuned configuration must not orphan the study and the logs that found it.

    >>> len(checkpoint_digest("checkpoints/pusht"))
    16
    """
    p = Path(path).resolve()
    files = [p / n for n in ("config.json", "model.safetensors") if (p / n).is_file()] if p.is_dir() else [p]
    if not files or not all(f.is_file() for f in files):
        raise CheckpointError(f"checkpoint not found: {path}")
    return _digest(tuple((str(f), f.stat().st_mtime_ns, f.stat().st_size) for f in files))


@lru_cache(maxsize=64)
def _digest(files: tuple[tuple[str, int, int], ...]) -> str:
    h = hashlib.sha256()
    for name, _, _ in files:
        h.update(Path(name).name.encode())
        if Path(name).name == "config.json":
            config = {k: v for k, v in json.loads(Path(name).read_text()).items() if k not in SAMPLER_KEYS}
            h.update(json.dumps(config, sort_keys=True).encode())
            continue
        with open(name, "rb") as fh:
            for block in iter(lambda fh=fh: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()[:16]


def bundled(env: str) -> Path:
    """Path of the checkpoint bundled for ``env``."""
    return BUNDLED / env


__all__ = ["CheckpointError", "DiffusionPolicy", "bundled", "checkpoint_digest", "load_policy", "save_policy"]
