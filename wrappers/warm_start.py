"""Training-free warm-start baselines that start every decision at one fixed grid index (no scoring).

``source="chunk"``: the previous clean chunk moved forward by the executed steps (the freed tail holds the last
action), noised to the start timestep: the warm start of RTI-DP and BID. ``source="chain"``: the previous decision's
own latent at the start index, unchanged: Falcon's reuse with a fixed instead of an adaptive start (the paper's
selection ablation). Both run ``steps`` network calls per decision after the first, which is a full chain.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch


@dataclass(frozen=True)
class WarmStartConfig:
    """Start each decision after the first at grid index ``steps`` (remaining solver steps) from ``source``.

    Example::

        >>> WarmStartConfig(steps=30).source
        'chunk'
    """

    steps: int
    source: str = "chunk"

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise ValueError(f"warm start needs steps >= 1, got {self.steps}")
        if self.source not in ("chunk", "chain"):
            raise ValueError(f"source must be 'chunk' or 'chain', got {self.source!r}")

    def to_dict(self) -> dict:
        """Plain dict, for result files."""
        return asdict(self)


def shifted_chunk(clean: torch.Tensor, shift: int) -> torch.Tensor:
    """The clean chunk [T_p, L] moved ``shift`` positions earlier, its freed tail holding the last position."""
    if shift <= 0:
        return clean.clone()
    shift = min(shift, clean.shape[0] - 1)
    return torch.cat([clean[shift:], clean[-1:].expand(shift, -1)])


def noised(clean: torch.Tensor, alpha_bar: float, noise: torch.Tensor) -> torch.Tensor:
    """``sqrt(abar) x0 + sqrt(1 - abar) z``: a latent of ``clean`` at the noise level ``alpha_bar``."""
    ab = torch.as_tensor(alpha_bar, dtype=clean.dtype)
    return ab.sqrt() * clean + (1 - ab).sqrt() * noise
