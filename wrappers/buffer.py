"""The latent buffer: partially denoised chunks kept from earlier decisions, one buffer per env."""

from __future__ import annotations

import torch


class LatentBuffer:
    """Fixed-capacity store of latents tagged with decision step, grid index and timestep.

    When full, the entry with the oldest decision step goes first; among equals, the one with the
    highest noise level. Inserting a whole chain at once keeps exactly what inserting its latents one
    by one (in solver order) would keep. Each entry also holds the last position of the solver's x0
    prediction at that latent (``tail``), used by the time-aligned ``shift`` extension at no extra
    network call.

    Example::

        >>> buf = LatentBuffer(capacity=3, horizon=4, latent_dim=2)
        >>> buf.insert(torch.zeros(5, 4, 2), grid_index=torch.arange(5, 0, -1),
        ...            timestep=torch.arange(50, 0, -10), tail=torch.zeros(5, 2), step=0)
        >>> sorted(buf.grid_index.tolist())  # the three least noisy latents of the chain are kept
        [1, 2, 3]
    """

    def __init__(self, capacity: int, horizon: int, latent_dim: int) -> None:
        if capacity < 1:
            raise ValueError(f"buffer capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.shape = (horizon, latent_dim)
        self.clear()

    def clear(self) -> None:
        """Drop every entry (an env reset)."""
        self.latents = torch.empty((0, *self.shape))
        self.tail = torch.empty((0, self.shape[1]))
        self.grid_index = torch.empty(0, dtype=torch.long)
        self.timestep = torch.empty(0, dtype=torch.long)
        self.step = torch.empty(0, dtype=torch.long)

    def __len__(self) -> int:
        return len(self.grid_index)

    @property
    def nbytes(self) -> int:
        """Memory held by the stored latents (and their tails), in bytes."""
        return self.latents.element_size() * (self.latents.numel() + self.tail.numel())

    def insert(
        self, latents: torch.Tensor, grid_index: torch.Tensor, timestep: torch.Tensor, tail: torch.Tensor, step: int
    ) -> None:
        """Add latents [n, T_p, L] made at decision ``step`` (>= every stored step), evicting as needed."""
        if len(self) and step < int(self.step.max()):
            raise ValueError(f"decision step {step} is older than stored steps (max {int(self.step.max())})")
        n = len(grid_index)
        steps = torch.full((n,), step, dtype=torch.long)
        if n >= self.capacity:  # the new chain alone fills the buffer: keep its least noisy latents
            keep = torch.topk(-grid_index, self.capacity).indices
            self._set(latents[keep], tail[keep], grid_index[keep], timestep[keep], steps[keep])
            return
        cat = (
            torch.cat([self.latents, latents]),
            torch.cat([self.tail, tail]),
            torch.cat([self.grid_index, grid_index]),
            torch.cat([self.timestep, timestep]),
            torch.cat([self.step, steps]),
        )
        if len(cat[2]) > self.capacity:
            # priority: newer decision first, then lower noise; keep the top `capacity`
            key = cat[4] * (int(cat[2].max()) + 1) - cat[2]
            keep = torch.topk(key, self.capacity, sorted=False).indices
            cat = tuple(c[keep] for c in cat)
        self._set(*cat)

    def _set(self, latents, tail, grid_index, timestep, step) -> None:
        self.latents, self.tail, self.grid_index, self.timestep, self.step = latents, tail, grid_index, timestep, step
