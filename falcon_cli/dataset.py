"""Demonstrations in Diffusion Policy's zarr replay-buffer layout (``data/*``, ``meta/episode_ends``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import zarr


def append_episodes(path: str | Path, episodes: list[dict], keys: tuple[str, ...], attrs: dict | None = None) -> int:
    """Append episodes (dicts of per-step arrays under ``keys``) to the zarr at ``path``; return the total."""
    root = zarr.open_group(str(path), mode="a", zarr_format=2)
    data = root.require_group("data")
    meta = root.require_group("meta")
    if "episode_ends" in meta:
        ends = meta["episode_ends"][:]
    else:
        ends = np.zeros(0, dtype=np.int64)
    n0 = int(ends[-1]) if len(ends) else 0
    new_ends = n0 + np.cumsum([len(ep[keys[0]]) for ep in episodes]).astype(np.int64)
    for key in keys:
        chunk = np.concatenate([ep[key] for ep in episodes]) if episodes else None
        if chunk is None:
            continue
        if key in data:
            arr = data[key]
            arr.resize((n0 + len(chunk), *arr.shape[1:]))
            arr[n0:] = chunk
        else:
            arr = data.create_array(
                key, shape=chunk.shape, dtype=chunk.dtype, chunks=(min(len(chunk), 4096), *chunk.shape[1:])
            )
            arr[:] = chunk
    all_ends = np.concatenate([ends, new_ends])
    if "episode_ends" in meta:
        meta["episode_ends"].resize(all_ends.shape)
        meta["episode_ends"][:] = all_ends
    else:
        meta.create_array("episode_ends", shape=all_ends.shape, dtype=np.int64)[:] = all_ends
    if attrs:
        root.attrs.update(attrs)
    return len(all_ends)


def read_episodes(path: str | Path, keys: tuple[str, ...]) -> tuple[dict[str, np.ndarray], np.ndarray, dict]:
    """Read ``data/<key>`` arrays, ``meta/episode_ends`` and the root attributes."""
    if not Path(path).exists():
        raise FileNotFoundError(f"dataset not found: {path} (make it with `falcon collect`)")
    root = zarr.open_group(str(path), mode="r")
    return {k: root["data"][k][:] for k in keys}, root["meta"]["episode_ends"][:], dict(root.attrs)
