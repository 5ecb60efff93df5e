"""Demonstrations in Diffusion Policy's zarr replay-buffer layout (``data/*``, ``meta/episode_ends``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def append_episodes(path: str | Path, episodes: list[dict], keys: tuple[str, ...], attrs: dict | None = None) -> int:
    """Append episodes (dicts of per-step arrays under ``keys``) to the zarr at ``path``; return the total."""
    import zarr  # imported when demos are written or read, not with the CLI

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
    import zarr

    root = zarr.open_group(str(path), mode="r")
    return {k: root["data"][k][:] for k in keys}, root["meta"]["episode_ends"][:], dict(root.attrs)


def window_indices(episode_ends: np.ndarray, horizon: int, pad_before: int, pad_after: int) -> np.ndarray:
    """Index windows [W, horizon] into the flat step arrays, edge-padded as Diffusion Policy's SequenceSampler.

    Args:
        episode_ends: the cumulative episode lengths (``meta/episode_ends``).
        horizon: the window length T_p.
        pad_before: how many steps a window may start before its episode (repeating the first step): T_o - 1.
        pad_after: how many steps it may run past the end (repeating the last step): T_a - 1.

    Example::

        >>> window_indices(np.array([3]), 2, 1, 0).tolist()
        [[0, 0], [0, 1], [1, 2]]
    """
    out = []
    start = 0
    for end in episode_ends:
        length = int(end) - start
        for s in range(-pad_before, length - horizon + pad_after + 1):
            out.append(start + np.clip(np.arange(s, s + horizon), 0, length - 1))
        start = int(end)
    return np.asarray(out, dtype=np.int64)
