"""Checkpoints trained here from our scripted experts, and ``load_policy`` that turns them into policies."""

from __future__ import annotations

import hashlib
import json
import tempfile
from functools import lru_cache
from pathlib import Path

from .policy import CheckpointError, DiffusionPolicy, load_our_policy, save_policy

BUNDLED = Path(__file__).parent
OUR_FILES = ("config.json", "model.safetensors")  # our format: a directory of these two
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
    if path.is_file() and path.name not in OUR_FILES:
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
    files = [p / n for n in OUR_FILES if (p / n).is_file()] if p.is_dir() else [p]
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


def checkpoint_files(ckpt: str | Path) -> dict[str, bytes]:
    """A checkpoint's files by name: our directory's ``config.json`` and ``model.safetensors`` (either file's path
    names the directory too), or an original ``.ckpt``. What ``--backend ray``'s driver puts in the object store:
    bytes, not a loaded policy, so no pickled network goes through it and the driver does not load the checkpoint a
    second time to put it there (a second or more when it has not imported torch yet).

    >>> sorted(checkpoint_files("checkpoints/pusht"))
    ['config.json', 'model.safetensors']
    """
    path = Path(ckpt)
    if path.name in OUR_FILES:
        path = path.parent
    if not path.is_dir():
        return {path.name: path.read_bytes()}
    return {name: (path / name).read_bytes() for name in OUR_FILES}


def policy_from_files(files: dict[str, bytes]) -> DiffusionPolicy:
    """The policy that ``load_policy`` makes of a checkpoint's files (``checkpoint_files``), written to a
    temporary folder for the load and removed after it.

    >>> policy_from_files(checkpoint_files("checkpoints/pusht")).config["env"]
    'pusht'
    """
    with tempfile.TemporaryDirectory() as tmp:
        for name, data in files.items():
            (Path(tmp) / name).write_bytes(data)
        return load_policy(Path(tmp) if OUR_FILES[0] in files else Path(tmp) / next(iter(files)))


def bundled(env: str) -> Path:
    """Path of the checkpoint bundled for ``env``."""
    return BUNDLED / env


__all__ = [
    "CheckpointError",
    "DiffusionPolicy",
    "bundled",
    "checkpoint_digest",
    "checkpoint_files",
    "load_policy",
    "policy_from_files",
    "save_policy",
]
